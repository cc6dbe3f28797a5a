"""Single-seed incline test: paper 2's inclinometer (a seed on a plate that tilts until it slides; mu_s = tan).

The plate (an infinite plane of the wall material) stays put and gravity turns instead, at the tilt
rate, which is the same for a plate tilted slowly (no plate acceleration terms). The seed first settles
on the level plate (at least `settle_time`, until it is still for 20 ms; NewtonIntegrator damping 0.5
speeds this up and is switched off 0.05 s before the tilt starts), then gravity is turned quickly to atan(mu_s,wall) - `pre_tilt_margin_deg`,
held for 0.05 s, and turned further at `tilt_rate_deg_s` until the seed moves (centre-of-mass speed above
`slide_speed`). Reported per start orientation: the tilt angle at that moment and what the seed did:
'slide' when its contact points slip as fast as its centre moves, 'tip' (a clump turning over an edge) or
'roll' (a sphere) when they stay put. Also the angle at which the first contact began to slide
(MindlinPhys.isSliding / Coulomb limit), which is where sliding starts before the seed visibly moves.
Run: yade -n -x single_incline.py params.json
"""
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))
from sceneio import read_params, write_result, fail  # noqa: E402
P = read_params('single_incline')

import numpy as np  # noqa: E402
from yade import O, Vector3, Quaternion, utils  # noqa: E402
import contact_laws  # noqa: E402
import seedclumps  # noqa: E402

G = 9.81
rng = np.random.default_rng(P['seed'])
try:
    T = seedclumps.load_template(P['template'])
except seedclumps.TemplateError as e:
    fail(P, str(e))
SPH = T['_spheres']
R_EQ = (3.0 * T['mesh']['volume_m3'] / (4.0 * math.pi)) ** (1.0 / 3.0)
T_WALL0 = time.time()


def start_orientation():
    """'flat': the template axis of the smallest bounding extent points up (the seed lies on its broad
    side), random spin about the vertical. 'random': uniform."""
    if P['pose'] == 'random':
        return seedclumps.random_orientation(rng)
    ext = (SPH[:, :3] + SPH[:, 3:4]).max(axis=0) - (SPH[:, :3] - SPH[:, 3:4]).min(axis=0)
    ax = [0.0, 0.0, 0.0]
    ax[int(np.argmin(ext))] = 1.0
    a = np.array(ax)
    t = np.array([0.0, 0.0, 1.0])
    c = np.cross(a, t)
    q = Quaternion(Vector3(1, 0, 0), 0.0) if np.linalg.norm(c) < 1e-12 else \
        Quaternion(Vector3(*(c / np.linalg.norm(c))), math.acos(float(a.dot(t))))
    return Quaternion(Vector3(0, 0, 1), rng.random() * 2 * math.pi) * q


M = {}


def _gravity(theta):
    return Vector3(G * math.sin(theta), 0.0, -G * math.cos(theta))


def _incline_monitor():
    t = O.time
    ph = M['phase']
    if ph == 'settle':
        b = O.bodies[M['id']]
        v = b.state.vel.norm() + b.state.angVel.norm() * M['reach']
        if v >= 0.2 * P['slide_speed']:
            M['quiet_since'] = None
        elif M.get('quiet_since') is None:
            M['quiet_since'] = t
        if t >= P['settle_time'] and M['quiet_since'] is not None and t - M['quiet_since'] > 0.02:
            O.engines[-1].damping = 0.0
            M.update(phase='relax', t0=t, settle_speed=v)
        elif t > P['settle_time'] + 1.0:
            M.update(phase='done', theta_move=0.0, mode='not settled', during=ph, speed=v)
        return
    if ph == 'relax':       # 0.05 s without numerical damping before the tilt starts
        if t - M['t0'] >= 0.05:
            M['phase'] = 'fast'
        return
    if ph == 'fast':
        M['theta'] = min(M['theta_pre'], M['theta'] + math.radians(P['fast_tilt_rate_deg_s']) * O.dt)
        if M['theta'] >= M['theta_pre']:
            M.update(phase='hold', t_hold=t)
    elif ph == 'hold':
        if t - M['t_hold'] >= 0.05:
            M['phase'] = 'slow'
    elif ph == 'slow':
        M['theta'] += math.radians(P['tilt_rate_deg_s']) * O.dt
    else:
        return
    O.engines[-1].gravity = _gravity(M['theta'])
    b = O.bodies[M['id']]
    s = b.state
    if M.get('theta_first_slip') is None:
        for i in O.interactions:
            if not i.isReal:
                continue
            p = i.phys
            fn = p.normalForce.norm()
            if fn > 0 and p.shearForce.norm() >= 0.999 * p.tangensOfFrictionAngle * fn:
                M['theta_first_slip'] = M['theta']
                break
    v = s.vel.norm()
    if v > P['slide_speed']:
        slips = []
        for i in O.interactions:
            if not i.isReal:
                continue
            cp = i.geom.contactPoint
            vc = s.vel + s.angVel.cross(cp - s.pos)
            n = i.geom.normal
            slips.append((vc - n * vc.dot(n)).norm())
        slip = float(np.mean(slips)) if slips else float('nan')
        mode = 'slide' if slips and slip > 0.5 * v else ('tip' if b.isClump else 'roll')
        M.update(phase='done', theta_move=M['theta'], speed=v, slip_speed=slip, mode=mode,
                 spin=s.angVel.norm(), during=ph, contacts=len(slips))
    elif M['theta'] > math.radians(P['max_angle_deg']):
        M.update(phase='done', theta_move=None, mode='none', during=ph, speed=v)


def tilt(ori, body):
    O.reset()
    C = contact_laws.build(P, template=T if body == 'clump' else 'sphere')
    O.bodies.append(utils.wall(0.0, axis=2, sense=1, material=C.wall_mat))
    if body == 'clump':
        c = seedclumps.rotation_matrix(ori).dot(SPH[:, :3].T).T
        low = float(np.min(c[:, 2] - SPH[:, 3]))
        bid = seedclumps.add_seed(T, Vector3(0, 0, 1e-5 - low), ori, C.seed_mat, density=P['density_seed'],
                              mass_basis=P['mass_basis'])
        reach = float(np.max(np.linalg.norm(c, axis=1) + SPH[:, 3]))
    else:
        bid = O.bodies.append(utils.sphere(Vector3(0, 0, R_EQ + 1e-5), R_EQ, material=C.seed_mat))
        reach = R_EQ
    C.prepare_clump(bid)
    O.engines = C.engines(gravity=(0, 0, -G))
    O.dt = C.time_step(P['dt_factor'], v_ref=0.3)   # slow contacts only: Hertz duration at 0.3 m/s
    O.engines[-1].damping = 0.5                       # settling only (switched off before the tilt)
    mus = C.walls[C.wall_mat].mus
    M.clear()
    M.update(id=bid, phase='settle', theta=0.0, reach=reach,
             theta_pre=max(0.0, math.atan(mus) - math.radians(P['pre_tilt_margin_deg'])))
    chunk = max(1, int(0.01 / O.dt))
    while M['phase'] != 'done':
        for _ in range(chunk):       # O.step() + Python check: O.run(n, True) costs ~40 ms per call
            O.step()
            _incline_monitor()
            if M['phase'] == 'done':
                break
        if P['max_wall_s'] and time.time() - T_WALL0 > P['max_wall_s']:
            fail(P, 'max_wall_s: %.0f s exceeded' % P['max_wall_s'])
        if not math.isfinite(O.bodies[bid].state.vel.norm()):
            fail(P, 'nan: the seed velocity is not finite at t=%.4g s' % O.time)
    deg = lambda x: None if x is None else math.degrees(x)  # noqa: E731
    rec = {'angle_deg': deg(M['theta_move']), 'mode': M['mode'], 'during': M['during'],
           'angle_first_contact_slip_deg': deg(M.get('theta_first_slip')),
           'speed_at_detection_m_s': M['speed'], 'slip_speed_m_s': M.get('slip_speed'),
           'spin_rad_s': M.get('spin'), 'contacts': M.get('contacts'),
           'settle_speed_m_s': M.get('settle_speed'), 'steps': O.iter, 'sim_time_s': O.time}
    return rec, C, mus


body = P['body']
runs = []
for k in range(P['n_orientations'] if body == 'clump' else 1):
    ori = start_orientation()
    rec, C, mus = tilt(ori, body)
    runs.append(rec)
target = math.degrees(math.atan(mus))
slides = [r['angle_deg'] for r in runs if r['mode'] == 'slide']
write_result(P, {
    'body': body, 'template': T['name'], 'wall_material': P['wall_material'],
    'mus_seed_wall': mus, 'angle_target_deg': target,
    'angle_slide_mean_deg': float(np.mean(slides)) if slides else None,
    'angle_error_deg': float(np.mean(slides)) - target if slides else None,
    'n_slide': len(slides), 'n_tip_or_roll': sum(r['mode'] in ('tip', 'roll') for r in runs),
    'n_none': sum(r['mode'] == 'none' for r in runs),
    'runs': runs,
    'protocol': 'gravity turned: settle %.3g s, fast %.3g deg/s to atan(mus) - %.3g deg, hold 0.05 s, then %.3g deg/s; '
                'moving when the centre of mass is faster than %.3g m/s' % (
                    P['settle_time'], P['fast_tilt_rate_deg_s'], P['pre_tilt_margin_deg'],
                    P['tilt_rate_deg_s'], P['slide_speed']),
    'contact_law': C.describe(),
})
