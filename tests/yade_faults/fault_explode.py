# A real numerical explosion: a sphere bouncing between two walls with a time step 20x the stable one, so
# every impact multiplies its kinetic energy; yade_scripts/watchdog.py stops it ("explosion: ...").
import json, os, sys
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(sys.argv[0])), '..', '..', 'yade_scripts'))
P = json.load(open(sys.argv[1]))
P.update(_scene='fault_explode', _source=sys.argv[1])
from yade import O, utils, Vector3
from yade.wrapper import (FrictMat, ForceResetter, InsertionSortCollider, Bo1_Sphere_Aabb, Bo1_Wall_Aabb,
                          InteractionLoop, Ig2_Sphere_Sphere_ScGeom, Ig2_Wall_Sphere_ScGeom,
                          Ip2_FrictMat_FrictMat_FrictPhys, Law2_ScGeom_FrictPhys_CundallStrack, NewtonIntegrator)
from watchdog import Watchdog
from sceneio import write_result
mat = O.materials.append(FrictMat(young=1e7, poisson=0.3, density=1000, frictionAngle=0))
O.bodies.append(utils.wall(0.0, axis=2, sense=1, material=mat))
O.bodies.append(utils.wall(0.01, axis=2, sense=-1, material=mat))
b = O.bodies.append(utils.sphere((0, 0, 0.005), 1e-3, material=mat))
O.bodies[b].state.vel = Vector3(0, 0, 0.1)
O.engines = [ForceResetter(), InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Wall_Aabb()]),
             InteractionLoop([Ig2_Sphere_Sphere_ScGeom(), Ig2_Wall_Sphere_ScGeom()], [Ip2_FrictMat_FrictMat_FrictPhys()],
                             [Law2_ScGeom_FrictPhys_CundallStrack()]),
             NewtonIntegrator(damping=0)]
O.dt = 20 * utils.PWaveTimeStep()
wd = Watchdog(P, [b], domain=((-1, -1, -0.01), (1, 1, 0.02)), gravity=0.0)
for _ in range(200000):
    O.step()
    wd.check()
write_result(P, {'note': 'no explosion detected'})
