"""Screening, response-surface and orthogonal-test statistics: small functions over numpy arrays.

Screening (two-level, +-1 coded designs such as Plackett-Burman)
    :func:`pb_effects`, :func:`pb_sum_of_squares`, :func:`pb_anova`, :func:`standardized_effects`
Response surfaces (full quadratic etc., any number of factors)
    :func:`model_terms`, :func:`model_matrix`, :func:`rsm_fit` (coded and actual coefficients),
    :func:`anova_table` (partial / type-III SS, lack of fit vs pure error), :func:`fit_statistics`,
    :func:`rsm_optimum`, :func:`optimum_nearest_centre`, :func:`target_region`, :func:`compare_published_equation`,
    :func:`coded_to_actual_coefficients`, :func:`actual_to_coded_coefficients`
Orthogonal tests and lines
    :func:`range_analysis`, :func:`linear_fit`, :func:`inverse_linear`, :func:`relative_error_pct`

Everything takes and returns plain numbers / numpy arrays and small frozen dataclasses.
"""
import itertools
import math
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize
from scipy import stats as sps

from .errors import InputError, OptimiserFailure


def _vector(name, y):
    y = np.asarray(y, dtype=float).ravel()
    if y.size == 0 or not np.all(np.isfinite(y)):
        raise InputError(name, "must be a non-empty array of finite numbers")
    return y


def _matrix(name, x, n_rows=None):
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or not np.all(np.isfinite(x)):
        raise InputError(name, "must be a 2-D array of finite numbers")
    if n_rows is not None and x.shape[0] != n_rows:
        raise InputError(name, f"must have {n_rows} rows (one per response value), got {x.shape[0]}")
    return x


def f_pvalue(f_value, df_num, df_den):
    """Upper-tail p of an F statistic (NaN where undefined)."""
    if not (df_num > 0 and df_den > 0) or not np.isfinite(f_value):
        return float("nan")
    return float(sps.f.sf(f_value, df_num, df_den))


def relative_error_pct(value, reference):
    """100 |value - reference| / |reference| (elementwise)."""
    return 100.0 * np.abs(np.asarray(value, float) - reference) / abs(reference)


# ---------------------------------------------------------------------------------------------- ANOVA rows

@dataclass(frozen=True)
class AnovaRow:
    source: str
    ss: float
    df: int
    ms: float = float("nan")
    f: float = float("nan")
    p: float = float("nan")
    effect: float = float("nan")           # screening designs only
    contribution_pct: float = float("nan")  # screening designs only


@dataclass(frozen=True)
class Anova:
    rows: tuple
    alpha: float = 0.05
    kind: str = "rsm"        # "screening" or "rsm"
    stats: dict = field(default_factory=dict)

    def row(self, source):
        for r in self.rows:
            if r.source == source:
                return r
        raise KeyError(source)

    @property
    def sources(self):
        return tuple(r.source for r in self.rows)


# ---------------------------------------------------------------------------------------------- screening

def pb_effects(coded, y):
    """Main effect of each +-1 column: mean(y at +1) - mean(y at -1)."""
    y = _vector("y", y)
    x = _matrix("coded", coded, y.size)
    if not np.all(np.isin(x, (-1.0, 1.0))):
        raise InputError("coded", "a two-level screening design must contain only -1 and +1")
    return np.array([y[x[:, j] > 0].mean() - y[x[:, j] < 0].mean() for j in range(x.shape[1])])


def pb_sum_of_squares(coded, y):
    """Sum of squares of each column's contrast, (sum x_j y)^2 / N (= N effect^2 / 4 for balanced columns)."""
    y = _vector("y", y)
    x = _matrix("coded", coded, y.size)
    return (x.T @ y) ** 2 / y.size


def _orthogonal_pm1(x):
    xtx = x.T @ x
    return bool(np.all(np.abs(x.sum(axis=0)) < 1e-9) and np.all(np.abs(xtx - np.diag(np.diag(xtx))) < 1e-9))


def _screening_terms(x, y, names, model):
    """Effects and SS per column: contrasts for a balanced orthogonal design, else least squares of the
    model columns (effect = 2 b, SS = partial SS; non-model columns get NaN)."""
    if _orthogonal_pm1(x):
        return pb_effects(x, y), pb_sum_of_squares(x, y)
    cols = [names.index(t) for t in model]
    m = np.column_stack([np.ones(y.size), x[:, cols]])
    if y.size <= m.shape[1] or np.linalg.matrix_rank(m) < m.shape[1]:
        raise InputError("coded", f"{y.size} runs cannot estimate {len(cols)} effects plus an error term")
    coef, rss = _lstsq(m, y)
    c = np.diag(np.linalg.inv(m.T @ m))
    eff, ss = np.full(x.shape[1], np.nan), np.full(x.shape[1], np.nan)
    eff[cols], ss[cols] = 2 * coef[1:], coef[1:] ** 2 / c[1:]
    return eff, ss


def pb_anova(coded, y, names, dummies=(), model_terms=None, alpha=0.05):
    """Screening ANOVA of a two-level design (Design-Expert layout).

    ``names``: one per column. ``dummies``: names of the dummy columns. ``model_terms``: the real factors
    in the model (default: every non-dummy column). The residual pools every column not in the model
    (dummies + dropped factors); F and p of each model term and of the model use that residual.
    Contribution % = term SS / corrected total SS. Rows: Model, each column (in order), Residual, Cor Total.
    For a balanced orthogonal design (a complete Plackett-Burman) effects are contrasts; for an incomplete
    one (failed runs dropped) they come from least squares of the model terms.
    """
    y = _vector("y", y)
    x = _matrix("coded", coded, y.size)
    names = list(names)
    if len(names) != x.shape[1] or len(set(names)) != len(names):
        raise InputError("names", f"need {x.shape[1]} distinct column names, got {names}")
    if not np.all(np.isin(x, (-1.0, 1.0))):
        raise InputError("coded", "a two-level screening design must contain only -1 and +1")
    for d in dummies:
        if d not in names:
            raise InputError("dummies", f"{d!r} is not a column name ({names})")
    model = [n for n in names if n not in dummies] if model_terms is None else list(model_terms)
    for t in model:
        if t not in names or t in dummies:
            raise InputError("model_terms", f"{t!r} is not a real factor column ({names})")
    effects, ss = _screening_terms(x, y, names, model)
    sst = float(((y - y.mean()) ** 2).sum())
    in_model = np.array([n in model for n in names])
    df_model = int(in_model.sum())
    if _orthogonal_pm1(x):
        ss_model = float(ss[in_model].sum())
    else:
        _, rss = _lstsq(np.column_stack([np.ones(y.size), x[:, in_model]]), y)
        ss_model = sst - rss
    df_res = y.size - 1 - df_model
    ss_res = sst - ss_model
    ms_res = ss_res / df_res if df_res > 0 else float("nan")
    f_model = (ss_model / df_model) / ms_res
    rows = [AnovaRow("Model", ss_model, df_model, ss_model / df_model, f_model, f_pvalue(f_model, df_model, df_res))]
    for j, n in enumerate(names):
        f = ss[j] / ms_res if in_model[j] else float("nan")
        rows.append(AnovaRow(n, float(ss[j]), 1, float(ss[j]), f, f_pvalue(f, 1, df_res) if in_model[j] else
                             float("nan"), float(effects[j]), 100.0 * ss[j] / sst))
    rows.append(AnovaRow("Residual", ss_res, df_res, ms_res))
    rows.append(AnovaRow("Cor Total", sst, y.size - 1))
    adj = 1 - (ss_res / df_res) / (sst / (y.size - 1)) if df_res > 0 else float("nan")
    return Anova(tuple(rows), alpha, "screening",
                 {"Std. Dev.": float(np.sqrt(ms_res)), "Mean": float(y.mean()),
                  "C.V. %": float(100 * np.sqrt(ms_res) / abs(y.mean())), "R²": ss_model / sst, "Adjusted R²": adj,
                  "model_terms": tuple(model), "residual_df": df_res})


def standardized_effects(anova):
    """Pareto-chart data from :func:`pb_anova`: (names, t = effect / s.e.(effect), t critical, Bonferroni t).

    s.e.(effect) = 2 sqrt(MS_residual / N); t^2 equals the term's F.
    """
    res = anova.row("Residual")
    n = anova.row("Cor Total").df + 1
    se = 2.0 * np.sqrt(res.ms / n)
    terms = [r for r in anova.rows if np.isfinite(r.effect)]
    t = np.array([r.effect / se for r in terms])
    t_crit = float(sps.t.ppf(1 - anova.alpha / 2, res.df))
    t_bonf = float(sps.t.ppf(1 - anova.alpha / (2 * max(len(terms), 1)), res.df))
    return tuple(r.source for r in terms), t, t_crit, t_bonf


# ---------------------------------------------------------------------------------------------- RSM

ORDERS = ("linear", "2fi", "quadratic")


def model_terms(n_factors, order="quadratic"):
    """Model terms as index tuples: () intercept, (i,) linear, (i, j) i<j interaction, (i, i) square."""
    if order not in ORDERS:
        raise InputError("order", f"must be one of {list(ORDERS)}, got {order!r}")
    terms = [()] + [(i,) for i in range(n_factors)]
    if order in ("2fi", "quadratic"):
        terms += list(itertools.combinations(range(n_factors), 2))
    if order == "quadratic":
        terms += [(i, i) for i in range(n_factors)]
    return terms


def term_name(term, symbols):
    """'Intercept', 'D', 'DH' (or 'x1*x2' for long symbols), 'D^2'."""
    if not term:
        return "Intercept"
    if len(term) == 2 and term[0] == term[1]:
        return f"{symbols[term[0]]}^2"
    sep = "" if all(len(symbols[i]) == 1 for i in term) else "*"
    return sep.join(symbols[i] for i in term)


def model_matrix(x, terms):
    """Columns prod_{i in term} x_i for each term (the intercept column is ones)."""
    x = _matrix("x", x)
    return np.column_stack([np.prod(x[:, list(t)], axis=1) if t else np.ones(x.shape[0]) for t in terms])


def _conversion(terms, center, half):
    """Check the term set is closed under the coded<->actual change of variables."""
    tset = set(terms)
    for t in terms:
        for sub in ([()] + [(i,) for i in t]):
            if sub not in tset:
                raise InputError("terms", f"model is not hierarchical: term {t} needs {sub}")
    return tset


def coded_to_actual_coefficients(coef_coded, terms, center, half_range):
    """Coefficients of the same polynomial in actual units, z_i = (x_i - c_i) / h_i (quadratic or lower)."""
    b = dict(zip(map(tuple, terms), np.asarray(coef_coded, float)))
    c, h = np.asarray(center, float), np.asarray(half_range, float)
    _conversion(terms, c, h)
    a = {t: 0.0 for t in b}
    for t, v in b.items():
        if not t:
            a[()] += v
        elif len(t) == 1:
            i = t[0]
            a[(i,)] += v / h[i]
            a[()] -= v * c[i] / h[i]
        else:
            i, j = t
            s = v / (h[i] * h[j])
            a[t] += s
            if i == j:
                a[(i,)] -= 2 * s * c[i]
                a[()] += s * c[i] ** 2
            else:
                a[(i,)] -= s * c[j]
                a[(j,)] -= s * c[i]
                a[()] += s * c[i] * c[j]
    return np.array([a[tuple(t)] for t in terms])


def actual_to_coded_coefficients(coef_actual, terms, center, half_range):
    """Inverse of :func:`coded_to_actual_coefficients`: x_i = c_i + h_i z_i."""
    a = dict(zip(map(tuple, terms), np.asarray(coef_actual, float)))
    c, h = np.asarray(center, float), np.asarray(half_range, float)
    _conversion(terms, c, h)
    b = {t: 0.0 for t in a}
    for t, v in a.items():
        if not t:
            b[()] += v
        elif len(t) == 1:
            i = t[0]
            b[(i,)] += v * h[i]
            b[()] += v * c[i]
        else:
            i, j = t
            b[t] += v * h[i] * h[j]
            if i == j:
                b[(i,)] += 2 * v * c[i] * h[i]
                b[()] += v * c[i] ** 2
            else:
                b[(i,)] += v * c[j] * h[i]
                b[(j,)] += v * c[i] * h[j]
                b[()] += v * c[i] * c[j]
    return np.array([b[tuple(t)] for t in terms])


@dataclass(frozen=True)
class RSMFit:
    """Least-squares polynomial fit. Coefficients follow ``terms`` order, coded and actual."""
    symbols: tuple
    terms: tuple
    names: tuple
    center: np.ndarray
    half_range: np.ndarray
    x_actual: np.ndarray
    x_coded: np.ndarray
    y: np.ndarray
    coef_coded: np.ndarray
    coef_actual: np.ndarray
    se_coded: np.ndarray
    fitted: np.ndarray
    residuals: np.ndarray
    leverage: np.ndarray
    rss: float
    df_resid: int

    @property
    def mse(self):
        return self.rss / self.df_resid if self.df_resid > 0 else float("nan")

    def to_coded(self, x_actual):
        return (_matrix("x_actual", x_actual) - self.center) / self.half_range

    def predict_coded(self, x_coded):
        return model_matrix(x_coded, self.terms) @ self.coef_coded

    def predict(self, x_actual):
        """Prediction at actual factor values (rows)."""
        return self.predict_coded(self.to_coded(np.atleast_2d(np.asarray(x_actual, float))))

    def gradient_coded(self, x_coded):
        """d y / d z (coded), rows of points."""
        z = np.atleast_2d(np.asarray(x_coded, float))
        g = np.zeros_like(z)
        for t, b in zip(self.terms, self.coef_coded):
            if len(t) == 1:
                g[:, t[0]] += b
            elif len(t) == 2:
                i, j = t
                if i == j:
                    g[:, i] += 2 * b * z[:, i]
                else:
                    g[:, i] += b * z[:, j]
                    g[:, j] += b * z[:, i]
        return g


def _lstsq(m, y):
    coef, *_ = np.linalg.lstsq(m, y, rcond=None)
    r = y - m @ coef
    return coef, float(r @ r)


def rsm_fit(x_actual, y, low, high, symbols=None, order="quadratic", terms=None):
    """Least-squares polynomial (default full quadratic) in coded units; actual coefficients by exact
    change of variables. ``low``/``high`` define the coding (-1/+1)."""
    y = _vector("y", y)
    x = _matrix("x_actual", x_actual, y.size)
    low, high = np.asarray(low, float).ravel(), np.asarray(high, float).ravel()
    k = x.shape[1]
    if low.size != k or high.size != k or np.any(high <= low):
        raise InputError("low", f"need {k} low/high pairs with low < high")
    symbols = tuple(symbols) if symbols is not None else tuple(f"x{i + 1}" for i in range(k))
    if len(symbols) != k:
        raise InputError("symbols", f"need {k} symbols, got {list(symbols)}")
    terms = tuple(map(tuple, terms)) if terms is not None else tuple(model_terms(k, order))
    center, half = (low + high) / 2, (high - low) / 2
    z = (x - center) / half
    m = model_matrix(z, terms)
    p = m.shape[1]
    if np.linalg.matrix_rank(m) < p:
        raise InputError("x_actual", f"design cannot estimate the {p} model terms (rank-deficient)")
    coef, rss = _lstsq(m, y)
    df = y.size - p
    xtx_inv = np.linalg.inv(m.T @ m)
    lev = np.einsum("ij,jk,ik->i", m, xtx_inv, m)
    mse = rss / df if df > 0 else float("nan")
    se = np.sqrt(np.diag(xtx_inv) * mse)
    return RSMFit(symbols=symbols, terms=terms, names=tuple(term_name(t, symbols) for t in terms),
                  center=center, half_range=half, x_actual=x, x_coded=z, y=y, coef_coded=coef,
                  coef_actual=coded_to_actual_coefficients(coef, terms, center, half), se_coded=se,
                  fitted=m @ coef, residuals=y - m @ coef, leverage=lev, rss=rss, df_resid=df)


def pure_error(x, y, decimals=9):
    """Pure-error SS and df from replicated rows of x (identical after rounding)."""
    x, y = _matrix("x", x), _vector("y", y)
    groups = {}
    for row, v in zip(np.round(x, decimals), y):
        groups.setdefault(tuple(row), []).append(v)
    ss = sum(float(((np.array(g) - np.mean(g)) ** 2).sum()) for g in groups.values())
    df = sum(len(g) - 1 for g in groups.values())
    return ss, df


def line_lack_of_fit(x, y):
    """Lack-of-fit F test of a straight line y = a + b x against the pure error of replicated x values:
    {F, df_lof, df_pe, p, ss_lof, ss_pe}, or None without replicates or without spare levels (<= 2 x values)."""
    x, y = _vector("x", x), _vector("y", y)
    fit = linear_fit(x, y)
    rss = float(((y - fit.predict(x)) ** 2).sum())
    ss_pe, df_pe = pure_error(x[:, None], y)
    df_lof = len(np.unique(np.round(x, 9))) - 2
    if df_pe < 1 or df_lof < 1:
        return None
    ss_lof = max(rss - ss_pe, 0.0)
    F = (ss_lof / df_lof) / (ss_pe / df_pe) if ss_pe > 0 else float("inf")
    return {"F": F, "df_lof": df_lof, "df_pe": df_pe, "p": float(sps.f.sf(F, df_lof, df_pe)),
            "ss_lof": ss_lof, "ss_pe": ss_pe}


def press(fit):
    """Prediction error sum of squares, sum (e_i / (1 - h_ii))^2 (inf if a run has leverage 1)."""
    d = 1.0 - fit.leverage
    if np.any(d <= 1e-12):
        return float("inf")
    return float(((fit.residuals / d) ** 2).sum())


def fit_statistics(fit):
    """Design-Expert fit-statistics block: Std. Dev., Mean, C.V. %, R², Adjusted R², Predicted R²,
    Adeq Precision (range of predictions over their mean standard error, sqrt(p MSE / n)), PRESS."""
    n, p = fit.y.size, len(fit.terms)
    sst = float(((fit.y - fit.y.mean()) ** 2).sum())
    sd = float(np.sqrt(fit.mse))
    pr = press(fit)
    adeq = (fit.fitted.max() - fit.fitted.min()) / np.sqrt(p * fit.mse / n) if fit.df_resid > 0 else float("nan")
    return {"Std. Dev.": sd, "Mean": float(fit.y.mean()), "C.V. %": 100.0 * sd / abs(fit.y.mean()),
            "R²": 1.0 - fit.rss / sst,
            "Adjusted R²": 1.0 - fit.mse / (sst / (n - 1)) if fit.df_resid > 0 else float("nan"),
            "Predicted R²": 1.0 - pr / sst, "Adeq Precision": float(adeq), "PRESS": pr}


def partial_sum_of_squares(fit):
    """Type-III SS of each non-intercept term: RSS(model without the term) - RSS(full model)."""
    m = model_matrix(fit.x_coded, fit.terms)
    out = []
    for j, t in enumerate(fit.terms):
        if not t:
            continue
        _, rss_red = _lstsq(np.delete(m, j, axis=1), fit.y)
        out.append(rss_red - fit.rss)
    return np.array(out)


def anova_table(fit, alpha=0.05):
    """RSM ANOVA (Design-Expert layout, partial SS): Model, terms, Residual, Lack of Fit, Pure Error,
    Cor Total; fit statistics in ``.stats``."""
    n = fit.y.size
    sst = float(((fit.y - fit.y.mean()) ** 2).sum())
    df_model = len(fit.terms) - 1
    ss_model = sst - fit.rss
    ms_res = fit.mse
    rows = [AnovaRow("Model", ss_model, df_model, ss_model / df_model, (ss_model / df_model) / ms_res,
                     f_pvalue((ss_model / df_model) / ms_res, df_model, fit.df_resid))]
    for name, ss in zip(fit.names[1:], partial_sum_of_squares(fit)):
        rows.append(AnovaRow(name, float(ss), 1, float(ss), ss / ms_res, f_pvalue(ss / ms_res, 1, fit.df_resid)))
    rows.append(AnovaRow("Residual", fit.rss, fit.df_resid, ms_res))
    ss_pe, df_pe = pure_error(fit.x_coded, fit.y)
    df_lof = fit.df_resid - df_pe
    if df_pe > 0 and df_lof > 0:
        ms_pe, ms_lof = ss_pe / df_pe, (fit.rss - ss_pe) / df_lof
        rows.append(AnovaRow("Lack of Fit", fit.rss - ss_pe, df_lof, ms_lof, ms_lof / ms_pe,
                             f_pvalue(ms_lof / ms_pe, df_lof, df_pe)))
        rows.append(AnovaRow("Pure Error", ss_pe, df_pe, ms_pe))
    rows.append(AnovaRow("Cor Total", sst, n - 1))
    return Anova(tuple(rows), alpha, "rsm", fit_statistics(fit))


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


# ---------------------------------------------------------------------------------------------- orthogonal tests

@dataclass(frozen=True)
class RangeAnalysis:
    levels: np.ndarray       # the distinct levels (rows of K and k)
    K: np.ndarray            # (n_levels, n_factors) sums of y at each level
    k: np.ndarray            # (n_levels, n_factors) means = K / count
    R: np.ndarray            # (n_factors,) max k - min k
    order: tuple             # factor indices by decreasing R
    optimal: tuple           # best level of each factor
    goal: str


def range_analysis(levels_matrix, y, goal="max"):
    """Range (K/k/R) analysis of an orthogonal array: K_ij = sum of y where factor j is at level i,
    k_ij = K_ij / (number of such runs), R_j = max_i k_ij - min_i k_ij; optimum = level with max (or min) k."""
    if goal not in ("max", "min"):
        raise InputError("goal", f"must be 'max' or 'min', got {goal!r}")
    y = _vector("y", y)
    lv = _matrix("levels_matrix", levels_matrix, y.size)
    levels = np.unique(lv)
    K = np.full((levels.size, lv.shape[1]), np.nan)
    k = np.full_like(K, np.nan)
    for i, L in enumerate(levels):
        for j in range(lv.shape[1]):
            sel = lv[:, j] == L
            if sel.any():
                K[i, j], k[i, j] = y[sel].sum(), y[sel].mean()
    R = np.nanmax(k, axis=0) - np.nanmin(k, axis=0)
    pick = np.nanargmax if goal == "max" else np.nanargmin
    optimal = tuple(levels[pick(k[:, j])].item() for j in range(lv.shape[1]))
    order = tuple(int(i) for i in np.argsort(-R, kind="stable"))
    return RangeAnalysis(levels, K, k, R, order, optimal, goal)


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
