"""Run-time fault checks for scenes (stdlib + yade + numpy): NaN, kinetic energy without bound, escaped seeds.

    from watchdog import Watchdog
    wd = Watchdog(P, ids=clump_ids, domain=((-0.2, -0.2, -0.05), (0.2, 0.2, 0.3)), gravity=9.81)
    while ...:
        O.run(chunk, True)
        wd.check()              # calls sceneio.fail(P, reason) on a fault: the run is failed, exit 3

Reasons start with the fault class the runner recognises (seeddem.runner.fault_kind; none is retried):

* ``nan: ...``        a position or velocity is not finite;
* ``escaped: ...``    more than ``max_escaped`` bodies are outside the axis-aligned ``domain`` box;
* ``explosion: ...``  the kinetic energy exceeds ``ke_factor`` x the most the scene can supply
  (initial kinetic energy + total mass x gravity x domain height + ``ke_ref``, e.g. a driven wheel's
  share): energy from nowhere, which keeps growing (each impact of a time step too large for the contact
  stiffness multiplies it), so the run is stopped at the first check above the bound.
"""
import math

from sceneio import fail


class Watchdog:
    def __init__(self, P, ids, domain=None, gravity=9.81, ke_ref=0.0, ke_factor=10.0, max_escaped=0):
        from yade import O
        self.P, self.ids, self.domain = P, list(ids), domain
        self.ke_factor, self.max_escaped = ke_factor, max_escaped
        bodies = [O.bodies[i] for i in self.ids]
        mass = sum(b.state.mass for b in bodies)
        ke0 = self.kinetic_energy()
        height = (domain[1][2] - domain[0][2]) if domain else 0.0
        self.ke_bound = max(1e-12, ke0 + mass * abs(gravity) * height + ke_ref)
        self.history = []

    def kinetic_energy(self):
        from yade import O
        ke = 0.0
        for i in self.ids:
            s = O.bodies[i].state
            ke += 0.5 * s.mass * s.vel.squaredNorm()
            w = s.ori.conjugate() * s.angVel
            ke += 0.5 * sum(s.inertia[k] * w[k] ** 2 for k in range(3))
        return ke

    def check(self):
        from yade import O
        P = self.P
        for i in self.ids:
            s = O.bodies[i].state
            if not all(math.isfinite(s.pos[k]) and math.isfinite(s.vel[k]) for k in range(3)):
                fail(P, 'nan: body %d has a non-finite position or velocity at t=%.4g s (step %d)'
                     % (i, O.time, O.iter))
        if self.domain:
            lo, hi = self.domain
            out = []
            for i in self.ids:
                p = O.bodies[i].state.pos
                if any(p[k] < lo[k] or p[k] > hi[k] for k in range(3)):
                    out.append((i, p))
            if len(out) > self.max_escaped:
                i, p = out[0]
                fail(P, 'escaped: %d of %d seeds left the domain [%s]-[%s] m by t=%.4g s (first: body %d at '
                     '(%.3g, %.3g, %.3g) m)' % (len(out), len(self.ids), ', '.join('%g' % v for v in lo),
                                              ', '.join('%g' % v for v in hi), O.time, i, p[0], p[1], p[2]),
                     n_escaped=len(out))
        ke = self.kinetic_energy()
        if not math.isfinite(ke):
            fail(P, 'nan: kinetic energy is not finite at t=%.4g s' % O.time)
        self.history.append(ke)
        if ke > self.ke_factor * self.ke_bound:
            h = self.history[-4:]
            fail(P, 'explosion: kinetic energy grew without bound to %.3g J, %.3g x the %.3g J the scene can supply '
                 '(last checks: %s J) at t=%.4g s, step %d: time step too large for the contact stiffness?'
                 % (ke, ke / self.ke_bound, self.ke_bound, ', '.join('%.3g' % v for v in h), O.time, O.iter))
        return ke
