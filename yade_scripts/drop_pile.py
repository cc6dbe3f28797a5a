"""Drop seed clumps onto a plate and let them come to rest (the clump library's smoke scene).

Seeds start on a loose grid above the plate centre with random orientations; the run ends when
the fastest clump is slower than `rest_speed` (or fails at `max_time`). Reports how many came to
rest on the plate and whether any fell off or was lost.
Run: yade -n -x drop_pile.py params.json
"""
import sys, os, math, time
sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))
from sceneio import read_params, write_result, fail
P = read_params('drop_pile')

import numpy as np
from yade import O, Vector3, utils
import contact_laws, seedclumps

rng = np.random.default_rng(P['seed'])
try:
    T = seedclumps.load_template(P['template'])
except seedclumps.TemplateError as e:
    fail(P, str(e))
C = contact_laws.build(P)

# plate: two facets of the wall material, top at z = 0
h = P['plate_size'] / 2
plate = [O.bodies.append(utils.facet(v, material=C.wall_mat, fixed=True)) for v in
         ([(-h, -h, 0), (h, -h, 0), (h, h, 0)], [(-h, -h, 0), (h, h, 0), (-h, h, 0)])]

reach = float(np.max(np.linalg.norm(T['_spheres'][:, :3], axis=1) + T['_spheres'][:, 3]))
pitch = 2.2 * reach * (1 + 3 * P['size_sd'])
per_layer = max(1, int(math.floor(0.5 * P['plate_size'] / pitch)) ** 2)
side = int(round(math.sqrt(per_layer)))
cids = []
for k in range(P['n_seeds']):
    layer, j = divmod(k, per_layer)
    ix, iy = divmod(j, side)
    pos = Vector3((ix - (side - 1) / 2) * pitch, (iy - (side - 1) / 2) * pitch, (layer + 1) * pitch)
    scale = max(0.5, 1 + P['size_sd'] * rng.standard_normal()) if P['size_sd'] > 0 else 1.0
    cid = seedclumps.add_seed(T, pos, seedclumps.random_orientation(rng), C.seed_mat, scale=scale,
                              density=P['density_seed'],
                              mass_basis=P['mass_basis'])
    C.prepare_clump(cid)
    cids.append(cid)

O.engines = C.engines(gravity=(0, 0, -9.81))
O.dt = C.time_step(P['dt_factor'])
O.trackEnergy = True


def clump_speeds():
    return np.array([O.bodies[c].state.vel.norm() for c in cids])


chunk = max(1, int(round(0.01 / O.dt)))   # check every 10 ms of simulated time
trace = []
t_wall0 = time.time()
while True:
    O.run(chunk, True)
    v = clump_speeds()
    ke = sum(0.5 * O.bodies[c].state.mass * O.bodies[c].state.vel.norm() ** 2 for c in cids)
    trace.append([O.time, float(v.max()), ke])
    if not np.all(np.isfinite(v)):
        fail(P, 'nan: clump velocities are not finite at t=%.3f s' % O.time)
    if len(trace) > 5 and ke > 100 * max(1e-12, trace[0][2]) and ke > 10 * trace[-2][2]:
        fail(P, 'explosion: kinetic energy grew from %.3g to %.3g J' % (trace[-2][2], ke))
    if v.max() < P['rest_speed'] and O.time > 0.05:
        break
    if O.time > P['max_time'] or (P['max_wall_s'] and time.time() - t_wall0 > P['max_wall_s']):
        fail(P, 'not at rest: max speed %.3g m/s after %.2f s' % (v.max(), O.time))

pos = np.array([[O.bodies[c].state.pos[i] for i in range(3)] for c in cids])
on_plate = (np.abs(pos[:, 0]) < h) & (np.abs(pos[:, 1]) < h) & (pos[:, 2] > 0) & (pos[:, 2] < 0.05)
write_result(P, {
    'n_seeds': len(cids), 'n_on_plate': int(on_plate.sum()), 'n_lost': int((~on_plate).sum()),
    'max_speed_m_s': float(clump_speeds().max()), 'rest_time_s': O.time,
    'mass_total_kg': float(sum(O.bodies[c].state.mass for c in cids)),
    'energy_J': {k: float(v) for k, v in O.energy.items()},
    'trace_t_vmax_ke': trace,
    'contact_law': C.describe(),
    'template': T['name'],
})
