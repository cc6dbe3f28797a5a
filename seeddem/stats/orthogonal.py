"""Orthogonal tests (range analysis: K, k, R and the optimum level) and straight lines."""
from dataclasses import dataclass

import numpy as np
from scipy import stats as sps

from seeddem.errors import InputError
from seeddem.stats.anova import _matrix, _vector


@dataclass(frozen=True)
class RangeAnalysis:
    levels: np.ndarray       # the distinct levels (rows of K and k)
    K: np.ndarray            # (n_levels, n_factors) sums of y at each level
    k: np.ndarray            # (n_levels, n_factors) means = K / count
    R: np.ndarray            # (n_factors,) max k - min k
    order: tuple             # factor indices by decreasing R
    optimal: tuple           # best level of each factor
    goal: str
    R_se: np.ndarray = None  # (n_factors,) standard error of R from replicate runs (NaN without replicates)
    replicate_dof: int = 0   # degrees of freedom of the pooled replicate variance behind R_se


def range_analysis(levels_matrix, y, goal="max"):
    """Range (K/k/R) analysis of an orthogonal array: k_ij = mean of y where factor j is at level i, K_ij = k_ij
    x (number of such runs) (the sum of y when every row has as many runs), R_j = max_i k_ij - min_i k_ij;
    optimum = level with max (or min) k. Replicate runs of the array's rows: each row enters k through its
    mean, so rows with more fills than others do not tilt the other factors' balance (with equal replicates
    this is the plain mean). R_se: the se of R from the replicates' scatter (NaN without replicates)."""
    if goal not in ("max", "min"):
        raise InputError("goal", f"must be 'max' or 'min', got {goal!r}")
    y = _vector("y", y)
    lv = _matrix("levels_matrix", levels_matrix, y.size)
    design, inverse = np.unique(lv, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    n_row = np.bincount(inverse)
    row_mean = np.bincount(inverse, weights=y) / n_row
    dof = y.size - design.shape[0]             # the replicates' scatter about their rows' means
    s = float(np.sqrt(np.sum((y - row_mean[inverse]) ** 2) / dof)) if dof else float("nan")
    levels = np.unique(lv)
    K, k, var_k = (np.full((levels.size, lv.shape[1]), np.nan) for _ in range(3))
    for i, L in enumerate(levels):
        for j in range(lv.shape[1]):
            rows = design[:, j] == L
            if rows.any():
                k[i, j] = row_mean[rows].mean()
                K[i, j] = k[i, j] * n_row[rows].sum()
                var_k[i, j] = s ** 2 * np.sum(1 / n_row[rows]) / rows.sum() ** 2
    R = np.nanmax(k, axis=0) - np.nanmin(k, axis=0)
    pick = np.nanargmax if goal == "max" else np.nanargmin
    optimal = tuple(levels[pick(k[:, j])].item() for j in range(lv.shape[1]))
    order = tuple(int(i) for i in np.argsort(-R, kind="stable"))
    cols = range(lv.shape[1])
    R_se = np.array([np.sqrt(var_k[np.nanargmax(k[:, j]), j] + var_k[np.nanargmin(k[:, j]), j]) for j in cols])
    return RangeAnalysis(levels, K, k, R, order, optimal, goal, R_se, dof)


def order_steps(ra):
    """[(a, b, R_a - R_b, its se, resolved at 2 se)] for each step a > b of the factor order. A 2-level
    orthogonal array's contrasts are independent, so the se of a difference of ranges adds in quadrature."""
    out = []
    for a, b in zip(ra.order, ra.order[1:]):
        d, se = float(ra.R[a] - ra.R[b]), float(np.hypot(ra.R_se[a], ra.R_se[b]))
        out.append((a, b, d, se, bool(d > 2 * se)))
    return out


@dataclass(frozen=True)
class LinearFit:
    slope: float
    intercept: float
    r: float                 # Pearson correlation
    r2: float
    n: int
    se_slope: float
    se_intercept: float
    residual_sd: float

    def predict(self, x):
        return self.intercept + self.slope * np.asarray(x, float)


def linear_fit(x, y):
    """Ordinary least-squares line y = intercept + slope x, with R, R² and standard errors."""
    x, y = _vector("x", x), _vector("y", y)
    if x.size != y.size or x.size < 2 or np.ptp(x) == 0:
        raise InputError("x", "need at least 2 paired points with distinct x")
    res = sps.linregress(x, y)
    n = x.size
    resid = y - (res.intercept + res.slope * x)
    sd = float(np.sqrt(resid @ resid / (n - 2))) if n > 2 else float("nan")
    return LinearFit(float(res.slope), float(res.intercept), float(res.rvalue), float(res.rvalue ** 2), n,
                     float(res.stderr) if n > 2 else float("nan"),
                     float(res.intercept_stderr) if n > 2 else float("nan"), sd)


def inverse_linear(fit, y_target):
    """x at which the fitted line reaches y_target."""
    if fit.slope == 0:
        raise InputError("slope", "is zero: the line never reaches the target")
    return (np.asarray(y_target, float) - fit.intercept) / fit.slope
