# Seeds thrown out of the domain: 10 spheres launched at 5 m/s in random directions, no walls, no gravity;
# yade_scripts/watchdog.py fails the run ("escaped: ...").
import json, os, sys
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(sys.argv[0])), '..', '..', 'yade_scripts'))
P = json.load(open(sys.argv[1]))
P.update(_scene='fault_escape', _source=sys.argv[1])
import numpy as np
from yade import O, utils, Vector3
from yade.wrapper import (FrictMat, ForceResetter, InsertionSortCollider, Bo1_Sphere_Aabb, InteractionLoop,
                          Ig2_Sphere_Sphere_ScGeom, Ip2_FrictMat_FrictMat_FrictPhys,
                          Law2_ScGeom_FrictPhys_CundallStrack, NewtonIntegrator)
from watchdog import Watchdog
from sceneio import write_result
rng = np.random.default_rng(P.get('seed', 1))
mat = O.materials.append(FrictMat(young=1e7, poisson=0.3, density=1000, frictionAngle=0.3))
ids = []
for k in range(10):
    i = O.bodies.append(utils.sphere(Vector3(*(rng.uniform(-0.01, 0.01, 3))), 1e-3, material=mat))
    d = rng.standard_normal(3)
    O.bodies[i].state.vel = Vector3(*(5.0 * d / np.linalg.norm(d)))
    ids.append(i)
O.engines = [ForceResetter(), InsertionSortCollider([Bo1_Sphere_Aabb()]),
             InteractionLoop([Ig2_Sphere_Sphere_ScGeom()], [Ip2_FrictMat_FrictMat_FrictPhys()],
                             [Law2_ScGeom_FrictPhys_CundallStrack()]),
             NewtonIntegrator(damping=0)]
O.dt = 0.5 * utils.PWaveTimeStep()
wd = Watchdog(P, ids, domain=((-0.02, -0.02, -0.02), (0.02, 0.02, 0.02)), gravity=0.0)
while O.time < 0.1:
    O.run(200, True)
    wd.check()
write_result(P, {'note': 'nothing escaped'})
