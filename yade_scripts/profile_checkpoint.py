"""Time YADE's C++ engines on a saved scene: ``yade -jN -n -x profile_checkpoint.py`` with STATE=<checkpoint
state-*.bin.gz> and NSTEPS (default 100) in the environment (``make profile-checkpoint``).

A long run's checkpoint is its exact state at that point (checkpoint.py), so the steps per second at 1 and 2
threads, and the share of each engine, can be measured there without rerunning the hours before it. The
scene's PyRunners are dropped (their functions live in the scene script); their share is in the finished
run's own ``timing``. Prints one PROFILE line per engine; writes nothing.

VERLET (optional, a fraction of the smallest sphere radius; YADE's default is 0.5) sets the collider's Verlet
distance, the margin by which it enlarges the bounds, to see what the potential pairs it keeps cost. The
interactions are then cleared so that the collider rebuilds them at that margin (the contacts' shear history is
lost: a timing only, never a result).
"""
import os
import time

from yade import O, PyRunner

path = os.environ['STATE']
n = int(os.environ.get('NSTEPS', '100'))
O.load(path)
O.engines = [e for e in O.engines if not isinstance(e, PyRunner)]
if os.environ.get('VERLET'):
    from yade import InsertionSortCollider
    for e in O.engines:
        if isinstance(e, InsertionSortCollider):
            e.verletDist = -float(os.environ['VERLET'])
    O.interactions.clear()
O.timingEnabled = True
O.run(20, True)                     # warm-up: the collider rebuilds its lists after a load
for e in O.engines:
    e.execTime = 0
    e.execCount = 0
t0, c0 = time.time(), time.process_time()
O.run(n, True)
wall = time.time() - t0
total = sum(e.execTime for e in O.engines) * 1e-9
print('PROFILE %s (verlet %s): %d steps in %.2f s wall -> %.1f steps/s, CPU %.2f s; t = %.4f s; %d bodies, %d interactions '
      '(%d real)' % (os.path.basename(path), os.environ.get('VERLET', 'as saved'), n, wall, n / wall, time.process_time() - c0, O.time, len(O.bodies),
                     len(O.interactions), O.interactions.countReal()))
for e in O.engines:
    print('PROFILE   %-24s %7.2f s %5.1f %%  %d runs' % (e.label or type(e).__name__, e.execTime * 1e-9,
                                                       100 * e.execTime * 1e-9 / max(total, 1e-9), e.execCount))
