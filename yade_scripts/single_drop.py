"""Single-seed drop test: paper 2's restitution test (a seed falls 500 mm onto a plate; e = sqrt(H/h0), eq. 5).

A seed clump (or its volume-equivalent sphere) starts `start_gap` above a plate of the wall material,
already moving down at sqrt(2 g (h0 - gap)), so that it hits the plate at sqrt(2 g h0) as if dropped
from h0 = `drop_height` (the free fall above the gap is skipped: no air, no damping, nothing lost).
Each of `n_orientations` drops starts from another orientation, without spin.
Measured per drop:
  * e_rebound = sqrt(H/h0), H = apex of the centre of mass after the impact minus its height at the
    first touch. Once no contact is left, the seed moves up and its centre is more than its reach above
    the plate, nothing can touch again before the apex, so H = z + vz^2/(2g) is exact;
  * e_velocity = vz after the last contact of the impact / |vz at the first touch| (centre of mass);
  * the number of contact events (a tumbling seed hits with several corners), the spin after the impact.
Run: yade -n -x single_drop.py params.json
"""
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))
from sceneio import read_params, write_result, fail  # noqa: E402
P = read_params('single_drop')

import numpy as np  # noqa: E402
from yade import O, Vector3, Quaternion, utils  # noqa: E402
import contact_laws  # noqa: E402
import seedclumps  # noqa: E402

G = 9.81
H0 = P['drop_height']
GAP = P['start_gap']
if GAP >= H0:
    fail(P, 'start_gap: must be below drop_height (%.4g m), got %.4g m' % (H0, GAP))
rng = np.random.default_rng(P['seed'])
try:
    T = seedclumps.load_template(P['template'])
except seedclumps.TemplateError as e:
    fail(P, str(e))
SPH = T['_spheres']
R_EQ = (3.0 * T['mesh']['volume_m3'] / (4.0 * math.pi)) ** (1.0 / 3.0)


def _rot(d, t):
    """Quaternion that turns unit vector d onto unit vector t."""
    d, t = np.asarray(d, float), np.asarray(t, float)
    c = float(np.clip(d.dot(t), -1.0, 1.0))
    ax = np.cross(d, t)
    if np.linalg.norm(ax) < 1e-12:
        if c > 0:
            return Quaternion(Vector3(1, 0, 0), 0.0)
        ax = np.cross(d, [1.0, 0, 0]) if abs(d[0]) < 0.9 else np.cross(d, [0, 1.0, 0])
    ax = ax / np.linalg.norm(ax)
    return Quaternion(Vector3(*ax), math.acos(c))


def orientations(n):
    """'random': uniform rotations. 'stratified': the body directions that point down follow a golden
    spiral over the unit sphere (even coverage, so the mean converges fast), each with a random spin
    about the vertical (irrelevant on a flat plate) and a random phase of the spiral."""
    if P['orientations'] == 'random':
        return [seedclumps.random_orientation(rng) for _ in range(n)]
    phase = rng.random() * 2 * math.pi
    ga = math.pi * (3.0 - math.sqrt(5.0))
    out = []
    for k in range(n):
        z = 1.0 - (2.0 * k + 1.0) / n
        rho = math.sqrt(max(0.0, 1.0 - z * z))
        phi = phase + k * ga
        d = (rho * math.cos(phi), rho * math.sin(phi), z)
        q = _rot(d, (0.0, 0.0, -1.0))
        spin = Quaternion(Vector3(0, 0, 1), rng.random() * 2 * math.pi)
        out.append(spin * q)
    return out


M = {}   # monitor state of the current drop


def _drop_monitor():
    b = O.bodies[M['id']]
    s = b.state
    n = O.interactions.countReal()
    z, vz = s.pos[2], s.vel[2]
    if M['phase'] == 'fall':
        if n > 0:    # the state before this step, the first with a contact force
            M.update(phase='impact', t_touch=O.time - O.dt, z_touch=M['z_prev'], vz_touch=M['vz_prev'],
                     zmax=z, events=1, in_contact=True)
        else:
            M.update(z_prev=z, vz_prev=vz)
        return
    if M['phase'] != 'impact':
        return
    M['zmax'] = max(M['zmax'], z)
    if n > 0 and not M['in_contact']:
        M['events'] += 1
    if n == 0 and M['in_contact']:
        M.update(vz_sep=vz, t_sep=O.time, w_sep=s.angVel.norm(),
                 ke_rot=0.5 * sum(s.inertia[k] * (s.ori.conjugate() * s.angVel)[k] ** 2 for k in range(3)),
                 ke_tr=0.5 * s.mass * s.vel.squaredNorm())
    M['in_contact'] = n > 0
    if n == 0 and vz > 0 and z - M['reach'] > 1e-4:
        M.update(phase='done', H=z - M['z_touch'] + vz * vz / (2 * G), how='cleared')
    elif n == 0 and vz <= 0 and 'vz_sep' in M and M['zmax'] > M['z_touch']:
        M.update(phase='done', H=M['zmax'] - M['z_touch'], how='apex below clearance')
    elif O.time - M['t_touch'] > M['t_give_up']:
        # a very low rebound that never clears the plate (tumbling or resting): the highest centre of mass
        M.update(phase='done', H=max(0.0, M['zmax'] - M['z_touch']), how='no clear rebound')


def drop(ori, body):
    O.reset()
    C = contact_laws.build(P, template=T if body == 'clump' else 'sphere')
    # the plate is an infinite plane (utils.wall): a two-triangle facet plate gives a sphere on the shared
    # diagonal two contacts, i.e. twice the stiffness and damping (e 0.39 instead of 0.50, measured)
    O.bodies.append(utils.wall(0.0, axis=2, sense=1, material=C.wall_mat))
    if body == 'clump':
        c = seedclumps.rotation_matrix(ori).dot(SPH[:, :3].T).T
        low = float(np.min(c[:, 2] - SPH[:, 3]))
        bid = seedclumps.add_seed(T, Vector3(0, 0, GAP - low), ori, C.seed_mat, density=P['density_seed'],
                              mass_basis=P['mass_basis'])
        mem = [O.bodies[m] for m in O.bodies[bid].shape.members.keys()]
        com = O.bodies[bid].state.pos
        reach = max((m.state.pos - com).norm() + m.shape.radius for m in mem)
    else:
        bid = O.bodies.append(utils.sphere(Vector3(0, 0, GAP + R_EQ), R_EQ, material=C.seed_mat))
        reach = R_EQ
    C.prepare_clump(bid)
    v_imp = math.sqrt(2 * G * H0)
    O.bodies[bid].state.vel = Vector3(0, 0, -math.sqrt(2 * G * (H0 - GAP)))
    O.engines = C.engines(gravity=(0, 0, -G))
    O.dt = C.time_step(P['dt_factor'])
    M.clear()
    s0 = O.bodies[bid].state
    M.update(id=bid, phase='fall', reach=reach, t_give_up=0.02 + 2 * math.sqrt(2 * 2 * reach / G),
             z_prev=s0.pos[2], vz_prev=s0.vel[2])
    chunk = 2000
    while M['phase'] != 'done':
        for _ in range(chunk):       # O.step() + Python check: O.run(n, True) costs ~40 ms per call
            O.step()
            _drop_monitor()
            if M['phase'] == 'done':
                break
        if O.time > P['max_time']:
            fail(P, 'no rebound: the drop did not finish within max_time %.3g s (phase %s)'
                 % (P['max_time'], M['phase']), contact_law=C.describe())
        if P['max_wall_s'] and time.time() - T_WALL0 > P['max_wall_s']:
            fail(P, 'max_wall_s: %.0f s exceeded' % P['max_wall_s'])
        if not math.isfinite(O.bodies[bid].state.vel.norm()):
            fail(P, 'nan: the seed velocity is not finite at t=%.4g s' % O.time)
    e_h = math.sqrt(max(M['H'], 0.0) / H0)
    e_v = M.get('vz_sep', float('nan')) / -M['vz_touch']
    rec = {'e_rebound': e_h, 'e_velocity': e_v, 'rebound_height_m': M['H'],
           'impact_speed_m_s': -M['vz_touch'], 'impact_speed_nominal_m_s': v_imp,
           'contact_events': M['events'], 'impact_duration_s': M.get('t_sep', O.time) - M['t_touch'],
           'spin_after_rad_s': M.get('w_sep'), 'rot_energy_fraction_after':
               M['ke_rot'] / (M['ke_rot'] + M['ke_tr']) if M.get('ke_tr') else None,
           'finished': M['how'], 'steps': O.iter}
    if body == 'clump':
        d = ori.conjugate() * Vector3(0, 0, -1)
        rec['down_direction_template'] = [float(d[0]), float(d[1]), float(d[2])]
    return rec, C


T_WALL0 = time.time()
body = P['body']
oris = orientations(P['n_orientations']) if body == 'clump' else [Quaternion(Vector3(1, 0, 0), 0.0)]
drops, steps = [], 0
for q in oris:
    rec, C = drop(q, body)
    drops.append(rec)
    steps += rec['steps']
eh = np.array([d['e_rebound'] for d in drops])
ev = np.array([d['e_velocity'] for d in drops])
wall_pair = C.walls[C.wall_mat]
n = len(drops)
write_result(P, {
    'body': body, 'template': T['name'], 'sphere_radius_m': R_EQ if body == 'sphere' else None,
    'wall_material': P['wall_material'],
    'e_requested': wall_pair.e, 'e_contact': wall_pair.e_contact, 'restitution_basis': C.basis,
    'e_rebound_mean': float(eh.mean()), 'e_rebound_sd': float(eh.std(ddof=1)) if n > 1 else 0.0,
    'e_rebound_se': float(eh.std(ddof=1) / math.sqrt(n)) if n > 1 else 0.0,
    'e_rebound_min': float(eh.min()), 'e_rebound_max': float(eh.max()),
    'e_velocity_mean': float(ev.mean()), 'e_velocity_sd': float(ev.std(ddof=1)) if n > 1 else 0.0,
    'n_drops': n, 'orientations': P['orientations'] if body == 'clump' else None,
    'steps_total': steps,
    'drops': drops,
    'protocol': 'start %.4g m above the plate at the impact speed of a %.4g m fall; e = sqrt(H/h0) of the '
                'centre of mass (paper 2 eq. 5) and the vertical velocity ratio' % (GAP, H0),
    'contact_law': C.describe(),
})
