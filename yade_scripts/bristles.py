"""The metering brush's bristles part under a wedged seed (fluted_wheel.py).

Paper 2 gives no brush model. A rigid strip lets a seed wedged between a groove edge and the strip be
squeezed by the kinematic wheel until it is thrown out or through a wall. Here a seed that touches the wheel
and whose *spring* force on the brush exceeds ``yield_force`` enters the bristles: it loses the brush's
collision bit (no new brush pairs) and its brush contacts are made forceless at every step, until all its
spheres are clear of the strip's cross-section again. Every step, because the collider keeps a pair whose
bounds still overlap: an erased contact comes back, with a fresh stiffness when it touches again.

Only wedged seeds: a falling seed's impact force on the strip grows with the contact stiffness
(F = v sqrt(k m)), so an impact criterion would differ between the tiers, while a wedge's force grows until
the bristles part at any stiffness; and only the spring part, since the dashpot dominates at impact.
"""
import array

import numpy as np
from yade import O, Vector3

import contact_laws

BRUSH_BIT, SEED_BITS = 2, 3        # collision bits: brush facets 2, seeds 1|2, other walls 1 (YADE's default)


def spring_force(law, i):
    """The elastic part of a contact's normal force (N): ViscEl's kn * overlap for the linear law, without
    the dashpot; the whole normal force for hertz_mindlin."""
    return i.phys.Fn if law == 'linear' else i.phys.normalForce.norm()


def disable_contact(law, i):
    """Make a real contact forceless and mark it as set up, so that contact_laws' per-contact runner
    leaves it so."""
    p = i.phys
    if law == 'hertz_mindlin':
        p.kno = p.kso = p.betan = p.betas = p.maxBendPl = p.kr = 0.0
        p.ktw = contact_laws._FLAG
    else:
        p.kn = p.ks = p.cn = p.cs = 0.0
        p.mRtype = contact_laws._LIN_FLAG
    p.normalForce = Vector3(0, 0, 0)
    p.shearForce = Vector3(0, 0, 0)


def segment_distance(p, a, b):
    """Distance of (n, 2) points p from the segment a-b."""
    ab = b - a
    t = np.clip(((p - a) @ ab) / (ab @ ab), 0, 1)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def _members(cid):
    return list(O.bodies[cid].shape.members.keys())


def _other(i, bid):
    return i.id2 if i.id1 == bid else i.id1


def force_stats(a):
    """median, p95, p99, max of an array of forces (N), or None when empty."""
    a = np.frombuffer(a, dtype=float) if len(a) else np.zeros(0)
    return ({'n': int(len(a)), 'median': float(np.median(a)), 'p95': float(np.percentile(a, 95)),
             'p99': float(np.percentile(a, 99)), 'max': float(a.max())} if len(a) else None)


class Bristles:
    """The brush's bristle model. ``check(t, live, in_window)`` every brush_check_interval, ``hold()`` every
    step; ``mark_seed(cid)`` for every new seed."""

    def __init__(self, law, brush_ids, wheel_ids, quad, yield_force, margin=2e-4):
        self.law, self.fy, self.margin = law, float(yield_force), margin
        self.brush, self.wheel = set(brush_ids), set(wheel_ids)
        self.quad = np.asarray(quad, float)     # (x, z) corners of the strip's cross-section (convex)
        self.passing = {}                       # clump id -> time it entered the bristles
        self.passes = []                        # [t, x, z, spring force] of every seed let through
        self.passed = set()
        self.forces = array.array('d')          # brush contact forces at the checks in the window
        self.springs = array.array('d')         # and their spring part
        for b in self.brush:
            O.bodies[b].groupMask = BRUSH_BIT

    @staticmethod
    def mark_seed(cid):
        for m in _members(cid):
            O.bodies[m].groupMask = SEED_BITS

    def _touches_wheel(self, cid):
        for m in _members(cid):
            for i in O.interactions.withBody(m):
                if i.isReal and _other(i, m) in self.wheel:
                    return True
        return False

    def _clear(self, cid):
        """Every sphere of the seed outside the strip's cross-section by its radius + margin."""
        ms = [O.bodies[m] for m in _members(cid)]
        xz = np.array([[b.state.pos[0], b.state.pos[2]] for b in ms])
        r = np.array([b.shape.radius for b in ms])
        q0, q1 = self.quad, np.roll(self.quad, -1, axis=0)
        cross = np.array([(b[0] - a[0]) * (xz[:, 1] - a[1]) - (b[1] - a[1]) * (xz[:, 0] - a[0])
                          for a, b in zip(q0, q1)])
        inside = np.all(cross >= 0, axis=0) | np.all(cross <= 0, axis=0)
        d = np.min([segment_distance(xz, a, b) for a, b in zip(q0, q1)], axis=0)
        return bool(np.all(~inside & (d > r + self.margin)))

    def check(self, t, live, in_window):
        """Record the brush forces; let wedged seeds into the bristles; give the brush back to seeds clear
        of it."""
        wedged = {}
        for fid in self.brush:
            for i in O.interactions.withBody(fid):
                if not i.isReal:
                    continue
                f = spring_force(self.law, i)
                if in_window:
                    self.forces.append(i.phys.normalForce.norm())
                    self.springs.append(f)
                if self.fy > 0 and f > self.fy:
                    cid = O.bodies[_other(i, fid)].clumpId
                    if cid in live and cid not in self.passing and (cid in wedged or self._touches_wheel(cid)):
                        wedged[cid] = max(f, wedged.get(cid, 0.0))
        for cid, f in wedged.items():
            for m in _members(cid):
                O.bodies[m].groupMask = SEED_BITS & ~BRUSH_BIT
            p = O.bodies[cid].state.pos
            self.passing[cid] = t
            self.passed.add(cid)
            self.passes.append([t, p[0], p[2], f])
        for cid in list(self.passing):
            if cid not in live:
                del self.passing[cid]
            elif self._clear(cid):
                self.mark_seed(cid)
                del self.passing[cid]
        self.hold()

    def hold(self):
        """The brush contacts of the seeds in the bristles are forceless."""
        for cid in self.passing:
            for m in _members(cid):
                for i in O.interactions.withBody(m):
                    if i.isReal and _other(i, m) in self.brush:
                        disable_contact(self.law, i)

    def summary(self, t0, t1):
        pa = np.array(self.passes, float).reshape(-1, 4)
        return {
            'brush_yield_force_N': self.fy,                   # 0: a rigid strip
            'n_brush_passes': int(len(pa)),
            'n_brush_passes_window': int(np.count_nonzero((pa[:, 0] >= t0) & (pa[:, 0] < t1))),
            'brush_passes': pa[:50].tolist(),
            'brush_force_window_N': force_stats(self.forces),           # contact force, spring + dashpot
            'brush_spring_force_window_N': force_stats(self.springs),   # its spring part (the criterion)
        }
