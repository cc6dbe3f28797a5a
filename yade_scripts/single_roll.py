"""Single-body rolling test: a sphere and a seed clump launched rolling on a plate (rolling friction mu_r).

Both bodies first settle on the plate (an infinite plane of the wall material) for `settle_time`, then get
the speed v0 along +x and the spin v0/h about +y (h: height of the centre above the plate), i.e. rolling
without slip. The sphere is the template's volume-equivalent sphere (same mass). Reported:
  * sphere: deceleration (straight-line fit of vx(t) while it rolls), the analytic constant-torque
    value mu_r g / (1 + I/(m r^2)) = mu_r g / 1.4 (EDEM's M = mu_r r Fn on a solid sphere), stop time,
    distance; with mu_r = 0 it must keep its speed;
  * seed clump: the same numbers plus how high its centre rose (tumbling) -- a seed is not round, so it
    stops by its shape even with mu_r = 0.
'stopped': slower than `stop_speed` and staying within 0.1 mm (the rolling spring has no damping, so a
stopped body may keep rocking by microns).
Run: yade -n -x single_roll.py params.json
"""
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))
from sceneio import read_params, write_result, fail  # noqa: E402
P = read_params('single_roll')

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
    if P['pose'] == 'random':
        return seedclumps.random_orientation(rng)
    ext = (SPH[:, :3] + SPH[:, 3:4]).max(axis=0) - (SPH[:, :3] - SPH[:, 3:4]).min(axis=0)
    a = np.zeros(3)
    a[int(np.argmin(ext))] = 1.0
    c = np.cross(a, [0.0, 0.0, 1.0])
    if np.linalg.norm(c) < 1e-12:
        return Quaternion(Vector3(1, 0, 0), 0.0)
    return Quaternion(Vector3(*(c / np.linalg.norm(c))), math.acos(float(a[2])))


def _steps(n):
    for _ in range(n):               # O.run(n, True) costs ~40 ms per call; O.step() ~1 us
        O.step()


def roll(body):
    O.reset()
    C = contact_laws.build(P, template=T if body == 'clump' else 'sphere')
    O.bodies.append(utils.wall(0.0, axis=2, sense=1, material=C.wall_mat))
    if body == 'clump':
        ori = start_orientation()
        c = seedclumps.rotation_matrix(ori).dot(SPH[:, :3].T).T
        low = float(np.min(c[:, 2] - SPH[:, 3]))
        bid = seedclumps.add_seed(T, Vector3(0, 0, 1e-5 - low), ori, C.seed_mat, density=P['density_seed'],
                              mass_basis=P['mass_basis'])
    else:
        bid = O.bodies.append(utils.sphere(Vector3(0, 0, R_EQ), R_EQ, material=C.seed_mat))
    C.prepare_clump(bid)
    O.engines = C.engines(gravity=(0, 0, -G))
    O.dt = C.time_step(P['dt_factor'])
    b = O.bodies[bid]
    _steps(max(1, int(P['settle_time'] / O.dt)))
    h = b.state.pos[2]
    z0 = h
    t0 = O.time
    x0 = b.state.pos[0]
    b.state.vel = Vector3(P['v0'], 0, 0)
    w = Vector3(0, P['v0'] / h, 0)
    if b.isClump:
        seedclumps.set_angular_velocity(b, w)
    else:
        b.state.angVel = w
    rec_dt = max(O.dt, P['duration'] / 400.0)
    chunk = max(1, int(round(rec_dt / O.dt)))
    trace = []
    while O.time - t0 < P['duration']:
        _steps(chunk)
        s = b.state
        trace.append((O.time - t0, s.pos[0] - x0, s.vel[0], s.pos[2], s.angVel[1], s.vel.norm()))
        if not math.isfinite(s.vel.norm()):
            fail(P, 'nan: the %s velocity is not finite at t=%.4g s' % (body, O.time))
        if P['max_wall_s'] and time.time() - T_WALL0 > P['max_wall_s']:
            fail(P, 'max_wall_s: %.0f s exceeded' % P['max_wall_s'])
    tr = np.array(trace)
    t, x, vx, z, wy, sp = tr.T
    moving = sp > P['stop_speed']
    # stopped: slower than stop_speed and, from then on, within 0.1 mm (a stopped body may rock on the
    # elastic rolling spring, which has no damping: +-2 mm/s, microns, at modulus_scale 0.001)
    stopped, i_stop = False, len(t) - 1
    for k in range(len(t)):
        if not moving[k] and np.all(np.abs(x[k:] - x[k]) < 1e-4) and np.all(np.abs(z[k:] - z[k]) < 1e-4):
            stopped, i_stop = True, k
            break
    t_stop = float(t[i_stop]) if stopped else None
    # deceleration: fit vx(t) while moving, after the first 5 % (the rolling spring loads up)
    sel = (t > 0.05 * (t_stop or P['duration'])) & (np.arange(len(t)) <= i_stop) & (moving | (np.arange(len(t)) == i_stop))
    a_fit = float(-np.polyfit(t[sel], vx[sel], 1)[0]) if sel.sum() >= 5 else None
    mur = C.walls[C.wall_mat].mur
    out = {'deceleration_fit_m_s2': a_fit, 'deceleration_mean_m_s2': (P['v0'] - float(vx[i_stop])) / float(t[i_stop]),
           'stopped': stopped, 'stop_time_s': t_stop, 'distance_m': float(x[i_stop]),
           'speed_end_m_s': float(sp[-1]), 'rise_max_m': float(z.max() - z0), 'launch_height_m': h,
           'slip_end_m_s': float(vx[-1] - wy[-1] * z[-1]) if body == 'sphere' else None,
           'trace_t_x_vx': [[float(a), float(bx), float(c)] for a, bx, c in zip(t[::8], x[::8], vx[::8])]}
    if body == 'sphere':
        out['radius_m'] = R_EQ
        out['deceleration_analytic_m_s2'] = mur * G / 1.4
    return out, C, mur


res = {}
for body in ('sphere', 'clump'):
    res[body], C, mur = roll(body)
write_result(P, {
    'template': T['name'], 'wall_material': P['wall_material'], 'mur_seed_wall': mur, 'v0_m_s': P['v0'],
    'sphere': res['sphere'], 'seed': res['clump'],
    'protocol': 'settle %.3g s, then v0 %.3g m/s along x with the rolling spin v0/h; vx(t) fitted while moving'
                % (P['settle_time'], P['v0']),
    'contact_law': C.describe(),
})
