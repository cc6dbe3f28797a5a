"""Cost of the per-contact PyRunner of contact_laws.py on a bed of seed clumps (docs/CONTACT_LAWS.md).

For each law: N clumps fall into a box and settle (pair_fix_period 1; median speed < 5 mm/s or 0.6 s),
the state is kept (O.saveTmp), and from it steps/s are timed with the PyRunner every step, every 10 steps,
and switched off (YADE's law alone without the rolling moment / set-up: the lower bound).
Run: yade -n -j1 -x yade_scripts/bench_contact_laws.py TEMPLATE [N=300] [STEPS=2000] [OUT=bench.json]
"""
import json
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))
import numpy as np  # noqa: E402
from yade import O, Vector3, utils  # noqa: E402
import contact_laws  # noqa: E402
import scene_params  # noqa: E402
import seedclumps  # noqa: E402

TEMPLATE = sys.argv[1]
N = int(sys.argv[2]) if len(sys.argv) > 2 else 300
STEPS = int(sys.argv[3]) if len(sys.argv) > 3 else 2000
OUT = sys.argv[4] if len(sys.argv) > 4 else 'bench_contact_laws.json'
T = seedclumps.load_template(TEMPLATE)
reach = float(np.max(np.linalg.norm(T['_spheres'][:, :3], axis=1) + T['_spheres'][:, 3]))


def steps(n):
    for _ in range(n):
        O.step()


def bed(law):
    O.reset()
    P = scene_params.validate('drop_pile', {'law': law, 'template': TEMPLATE, 'modulus_scale': 0.01})
    C = contact_laws.build(P)
    L = 0.03
    for ax, pos, sense in ((2, 0.0, 1), (0, -L / 2, 1), (0, L / 2, -1), (1, -L / 2, 1), (1, L / 2, -1)):
        O.bodies.append(utils.wall(pos, axis=ax, sense=sense, material=C.wall_mat))
    rng = np.random.default_rng(1)
    pitch = 2.1 * reach
    side = int(L / pitch)
    for k in range(N):
        layer, j = divmod(k, side * side)
        ix, iy = divmod(j, side)
        pos = Vector3((ix - (side - 1) / 2) * pitch, (iy - (side - 1) / 2) * pitch, (layer + 0.6) * pitch)
        C.prepare_clump(seedclumps.add_seed(T, pos, seedclumps.random_orientation(rng), C.seed_mat))
    O.engines = C.engines(gravity=(0, 0, -9.81))
    O.dt = C.time_step(2.0, v_ref=1.0)
    t = time.time()
    cids = [b.id for b in O.bodies if b.isClump]
    while True:
        steps(1000)
        v = [O.bodies[c].state.vel.norm() for c in cids]
        if (O.time > 0.15 and np.median(v) < 5e-3) or O.time > 0.6:
            break
    settle = time.time() - t
    O.saveTmp('bed')
    out = {'law': law, 'clumps': N, 'dt_s': O.dt, 'settle_wall_s': settle, 'settle_steps': O.iter,
           'median_speed_m_s': float(np.median(v))}
    for label, period, dead in (('every step', 1, False), ('every 10 steps', 10, False), ('off', 1, True)):
        O.loadTmp('bed')                 # the same settled bed for every variant
        runner = O.engines[3]
        runner.iterPeriod, runner.dead = period, dead
        C.period = period
        steps(200)
        t = time.time()
        steps(STEPS)
        w = time.time() - t
        out[label] = {'steps_per_s': STEPS / w, 'real_contacts': O.interactions.countReal(),
                      'all_interactions': len(O.interactions)}
        print(law, label, '%.0f steps/s' % (STEPS / w), 'contacts', O.interactions.countReal(), flush=True)
    return out


res = {'template': T['name'], 'n_spheres': len(T['spheres']), 'runs': [bed(law) for law in contact_laws.LAWS]}
for r in res['runs']:
    off = r['off']['steps_per_s']
    for k in ('every step', 'every 10 steps'):
        r[k]['cost_vs_off'] = off / r[k]['steps_per_s']
with open(OUT, 'w') as f:
    json.dump(res, f, indent=1)
print(json.dumps(res, indent=1))
