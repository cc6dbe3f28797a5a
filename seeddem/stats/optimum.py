"""Optima of a fitted response surface: minimum/maximum, the point on a target nearest the design centre,
the target region, and checks of a published equation against its own data."""
import itertools
import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from seeddem.errors import InputError, OptimiserFailure
from seeddem.stats.anova import _matrix, _vector
from seeddem.stats.rsm import _lstsq, model_matrix, model_terms


def rsm_optimum(fit, bounds, goal="min", target=None, n_starts=24, seed=0):
    """Best point of a fitted surface inside ``bounds`` (k x 2, actual), multi-start L-BFGS-B in coded units.

    goal 'min' / 'max' / 'target' (minimise (y - target)^2; the solution set is then usually a surface and
    the point returned is only one member of it - see :func:`optimum_nearest_centre`). Only starts that
    converge count; if none does, :class:`OptimiserFailure` is raised rather than a best guess returned.
    Returns (x_actual, y_pred).
    """
    if goal not in ("min", "max", "target"):
        raise InputError("goal", f"must be one of ['min', 'max', 'target'], got {goal!r}")
    if goal == "target" and target is None:
        raise InputError("target", "missing; goal 'target' needs a target value")
    b = np.asarray(bounds, float)
    zl, zh = (b[:, 0] - fit.center) / fit.half_range, (b[:, 1] - fit.center) / fit.half_range
    k = b.shape[0]

    def obj(z):
        v = fit.predict_coded(z[None, :])[0]
        return {"min": v, "max": -v, "target": (v - (target or 0.0)) ** 2}[goal]

    rng = np.random.default_rng(seed)
    starts = [0.5 * (zl + zh)] + [np.where(np.array(c), zh, zl) for c in itertools.product((0, 1), repeat=k)]
    starts += list(zl + rng.random((n_starts, k)) * (zh - zl))
    best, messages = None, []
    for z0 in starts:
        r = optimize.minimize(obj, z0, method="L-BFGS-B", bounds=list(zip(zl, zh)))
        messages.append(str(r.message))
        if r.success and (best is None or r.fun < best.fun):
            best = r
    if best is None:
        raise OptimiserFailure(f"rsm_optimum (goal {goal!r})", messages)
    x = fit.center + best.x * fit.half_range
    return x, float(fit.predict(x[None, :])[0])


#: a point "meets the target" when its prediction is within this of it (response units, e.g. degrees)
TARGET_ACCEPT = 1e-6


@dataclass(frozen=True)
class TargetOptimum:
    """The point predicting the target nearest the design centre, and how it was found.

    ``reached`` is True only for a point an optimiser converged to that meets the target within
    :data:`TARGET_ACCEPT`; otherwise ``x`` is an approximate point, ``miss`` says by how much it misses, and
    ``method`` says what it is. ``starts`` records every start (coded z0, method, converged, message,
    iterations, miss, coded distance from the centre)."""
    x: np.ndarray
    predicted: float
    reached: bool
    miss: float
    method: str
    start: object                 # index into ``starts`` of the start the point came from (None: no start)
    starts: tuple

    def record(self):
        return {"method": self.method, "reached": self.reached, "miss": self.miss, "start": self.start,
                "n_starts": len(self.starts), "n_converged": sum(s["converged"] for s in self.starts),
                "starts": list(self.starts)}


def _min_norm_on_target(fit, z0, zl, zh, target, method):
    """min |z|^2 subject to prediction(z) = target inside the coded box, from z0 (SLSQP or trust-constr)."""
    con_fun = lambda z: fit.predict_coded(z[None, :])[0] - target  # noqa: E731
    if method == "SLSQP":
        r = optimize.minimize(lambda z: float(z @ z), z0, jac=lambda z: 2 * z, method="SLSQP",
                              bounds=list(zip(zl, zh)), constraints=[{"type": "eq", "fun": con_fun}],
                              options={"ftol": 1e-12, "maxiter": 200})
    else:
        with warnings.catch_warnings():      # its quasi-Newton constraint Hessian warns on a quadratic; harmless
            warnings.simplefilter("ignore", UserWarning)
            r = optimize.minimize(lambda z: float(z @ z), z0, jac=lambda z: 2 * z,
                                  hess=lambda z: 2 * np.eye(len(z)), method="trust-constr",
                                  bounds=optimize.Bounds(zl, zh),
                                  constraints=[optimize.NonlinearConstraint(con_fun, 0.0, 0.0)],
                                  options={"gtol": 1e-10, "xtol": 1e-12, "maxiter": 2000})
    miss = abs(float(con_fun(r.x)))
    inside = bool(np.all(r.x >= zl - 1e-9) and np.all(r.x <= zh + 1e-9))
    return r, miss, bool(r.success) and miss <= TARGET_ACCEPT and inside


def optimum_nearest_centre(fit, bounds, target, starts_grid_tol, n_starts=8):
    """The point predicting ``target`` nearest the design centre (coded distance), as :class:`TargetOptimum`.

    Starts: the ``n_starts`` grid points nearest the centre whose prediction is within ``starts_grid_tol`` of
    the target. Each runs SLSQP; a start counts only if it converges onto the target. If none does, every start
    is polished with trust-constr. If that fails too, the grid start nearest the centre is returned as an
    approximate point (``reached`` False, its miss stated). When no grid point is near the target at all, the
    box's closest point to it (:func:`rsm_optimum`) is returned, ``reached`` only if it meets the target."""
    b = np.asarray(bounds, float)
    zl, zh = (b[:, 0] - fit.center) / fit.half_range, (b[:, 1] - fit.center) / fit.half_range
    iso = target_region(fit, bounds, target, starts_grid_tol)
    if iso.points.shape[0] == 0:
        x, yv = rsm_optimum(fit, bounds, "target", target)
        miss = abs(yv - target)
        return TargetOptimum(x, yv, miss <= TARGET_ACCEPT, miss, "closest point of the box (L-BFGS-B on the "
                             "squared miss)", None, ())
    z_iso = fit.to_coded(iso.points)
    order = np.argsort(np.linalg.norm(z_iso, axis=1), kind="stable")[:n_starts]
    starts, accepted = [], []
    for method in ("SLSQP", "trust-constr"):
        for z0 in z_iso[order]:
            r, miss, ok = _min_norm_on_target(fit, z0, zl, zh, target, method)
            starts.append({"z0": [float(v) for v in z0], "method": method, "converged": ok,
                           "message": str(r.message), "iterations": int(getattr(r, "nit", 0) or 0),
                           "miss": miss, "distance": float(np.linalg.norm(r.x))})
            if ok:
                accepted.append((float(r.x @ r.x), len(starts) - 1, r.x))
        if accepted:
            break
    if accepted:
        _, i, z = min(accepted, key=lambda a: a[0])
        x = fit.center + z * fit.half_range
        yv = float(fit.predict(x[None, :])[0])
        return TargetOptimum(x, yv, True, abs(yv - target), starts[i]["method"], i, tuple(starts))
    z0 = z_iso[order[0]]
    x = fit.center + z0 * fit.half_range
    yv = float(fit.predict(x[None, :])[0])
    return TargetOptimum(x, yv, False, abs(yv - target), "grid point nearest the centre (no start converged)",
                         None, tuple(starts))


@dataclass(frozen=True)
class TargetRegion:
    """Parameter combinations whose predicted response lies within target +- tol."""
    target: float
    tol: float
    symbols: tuple
    bounds: np.ndarray
    points: np.ndarray            # actual units, inside the band
    fraction_of_box: float        # share of grid points inside the band
    extent: np.ndarray            # (k, 2) min/max of the points per factor
    extent_pct: np.ndarray        # (max - min) / (high - low) * 100 per factor
    principal_sd_coded: np.ndarray  # sd along principal axes (coded units), descending
    principal_axes: np.ndarray    # columns = unit vectors in coded units, same order
    normal_coded: np.ndarray      # mean unit gradient (the one direction the response pins down)
    thickness_coded: float        # mean band width along the gradient, 2 tol / |grad|, coded units
    dimension: int                # k - 1 for one response: the band is a thickened (k-1)-D surface
    predicted_range: tuple = (float("nan"), float("nan"))  # min/max prediction over the box grid

    def statement(self):
        k = len(self.symbols)
        ext = ", ".join(f"{s} {lo:.4g}-{hi:.4g} ({p:.0f}% of its range)"
                        for s, (lo, hi), p in zip(self.symbols, self.extent, self.extent_pct))
        n = ", ".join(f"{c:+.2f} {s}" for s, c in zip(self.symbols, self.normal_coded))
        lo, hi = self.predicted_range
        cap = ""
        if self.target + self.tol > hi or self.target - self.tol < lo:
            side = "maximum" if self.target + self.tol > hi else "minimum"
            cap = (f" The band reaches the {side} the model predicts in the box ({hi if side == 'maximum' else lo:.4g}),"
                   f" so it is a cap of the box rather than a thin shell.")
        return (f"{len(self.points)} grid points ({100 * self.fraction_of_box:.1f}% of the box) predict "
                f"{self.target:g} ± {self.tol:g}. One response pins down one combination of the {k} factors "
                f"(coded normal {n}; band about {self.thickness_coded:.2f} coded units thick); the solution set "
                f"is a {self.dimension}-D surface: {ext}.{cap}")


def target_region(fit, bounds, target, tol, n_grid=41):
    """Grid the box ``bounds`` (k x 2 actual) and keep the points with |prediction - target| <= tol."""
    b = np.asarray(bounds, float)
    if tol <= 0:
        raise InputError("tol", f"must be a number in (0, inf), got {tol!r}")
    axes = [np.linspace(lo, hi, n_grid) for lo, hi in b]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, b.shape[0])
    pred = fit.predict(grid)
    inside = np.abs(pred - target) <= tol
    pts = grid[inside]
    k = b.shape[0]
    if pts.shape[0] < 2:
        nan = np.full(k, np.nan)
        return TargetRegion(target, tol, fit.symbols, b, pts, float(inside.mean()), np.full((k, 2), np.nan),
                            nan, nan, np.full((k, k), np.nan), nan, float("nan"), k - 1,
                            (float(pred.min()), float(pred.max())))
    z = fit.to_coded(pts)
    w, v = np.linalg.eigh(np.cov(z.T))
    order = np.argsort(w)[::-1]
    g = fit.gradient_coded(z)
    gn = np.linalg.norm(g, axis=1)
    ok = gn > 1e-12
    unit = g[ok] / gn[ok, None]
    normal = unit.mean(axis=0)
    normal /= np.linalg.norm(normal)
    ext = np.column_stack([pts.min(axis=0), pts.max(axis=0)])
    return TargetRegion(target, tol, fit.symbols, b, pts, float(inside.mean()), ext,
                        100 * (ext[:, 1] - ext[:, 0]) / (b[:, 1] - b[:, 0]),
                        np.sqrt(np.clip(w[order], 0, None)), v[:, order], normal,
                        float(np.mean(2 * tol / gn[ok])), k - 1, (float(pred.min()), float(pred.max())))


@dataclass(frozen=True)
class EquationCheck:
    residual_ss: float          # of the published equation on its own data
    max_abs_residual: float
    rms_residual: float
    r2_implied: float           # 1 - residual_ss / corrected total
    ls_residual_ss: float       # least-squares minimum for the same terms (no equation can do better)
    rounding_ss_bound: float    # largest residual SS that rounding the LS coefficients could produce
    reported_residual_ss: float | None
    consistent: bool
    reasons: tuple


def compare_published_equation(coeffs_actual, x_actual, y, terms=None, reported_residual_ss=None,
                               coeff_decimals=2):
    """How well does a published polynomial (actual units) reproduce the data it was fitted to?

    The least-squares fit for the same terms is the best any equation can do. A published least-squares
    equation can differ from it only by rounding of its printed coefficients (``coeff_decimals``); the
    bound is (sqrt(RSS_ls) + sqrt(n) max_i sum_j 0.5e-d |m_ij|)^2. The equation is flagged inconsistent
    if its residual SS exceeds that bound, or if a reported residual SS is below the least-squares minimum.
    """
    y = _vector("y", y)
    x = _matrix("x_actual", x_actual, y.size)
    terms = tuple(map(tuple, terms)) if terms is not None else tuple(model_terms(x.shape[1], "quadratic"))
    coef = np.asarray(coeffs_actual, float).ravel()
    if coef.size != len(terms):
        raise InputError("coeffs_actual", f"need {len(terms)} coefficients (terms {terms}), got {coef.size}")
    m = model_matrix(x, terms)
    r = y - m @ coef
    rss = float(r @ r)
    sst = float(((y - y.mean()) ** 2).sum())
    _, rss_ls = _lstsq(m, y)
    per_row = 0.5 * 10.0 ** (-coeff_decimals) * np.abs(m).sum(axis=1)
    bound = (np.sqrt(rss_ls) + np.sqrt(y.size) * per_row.max()) ** 2
    reasons = []
    if rss > bound * (1 + 1e-9):
        reasons.append(f"residual SS of the equation on its own data is {rss:.4g}, but the least-squares "
                       f"minimum is {rss_ls:.4g} and rounding to {coeff_decimals} decimals allows at most "
                       f"{bound:.4g}")
    if reported_residual_ss is not None and reported_residual_ss < rss_ls * (1 - 1e-3) - 0.5e-2:
        reasons.append(f"reported residual SS {reported_residual_ss:g} is below the least-squares minimum "
                       f"{rss_ls:.4g} that any model with these terms can reach on these data")
    return EquationCheck(rss, float(np.abs(r).max()), float(np.sqrt(rss / y.size)), 1 - rss / sst, rss_ls,
                         float(bound), reported_residual_ss, not reasons, tuple(reasons))


def find_response_reassignments(x_coded, y, groups, terms, printed_ss, tolerance, limit=100000):
    """Which reassignments of the responses *within* each group of runs reproduce published partial SS?

    A forensic check for a published ANOVA that does not follow from its printed table: every candidate
    permutes y only inside each group in ``groups`` (lists of run indices, e.g. the runs sharing a level
    of the dominant factor, so that its SS stays as printed). Returns the permutations (index arrays p
    with y_new = y[p]) whose partial SS of every non-intercept term is within ``tolerance`` (scalar or
    per term) of ``printed_ss`` (one per non-intercept term, in ``terms`` order).
    """
    y = _vector("y", y)
    m = model_matrix(_matrix("x_coded", x_coded, y.size), terms)
    pinv = np.linalg.pinv(m)
    c = np.diag(np.linalg.inv(m.T @ m))[1:]
    target = np.asarray(printed_ss, float)
    tol = np.broadcast_to(np.asarray(tolerance, float), target.shape)
    groups = [list(g) for g in groups]
    n_cand = int(np.prod([math.factorial(len(g)) for g in groups]))
    if n_cand > limit:
        raise InputError("groups", f"{n_cand} candidate reassignments exceed the limit {limit}")
    base = np.arange(y.size)
    perms = []
    for combo in itertools.product(*[itertools.permutations(g) for g in groups]):
        p = base.copy()
        for g, pg in zip(groups, combo):
            p[g] = pg
        perms.append(p)
    perms = np.array(perms)
    coef = y[perms] @ pinv.T
    ss = coef[:, 1:] ** 2 / c
    ok = np.all(np.abs(ss - target) <= tol, axis=1)
    return [perms[i] for i in np.flatnonzero(ok)]
