"""Response surfaces (linear, 2FI, quadratic; any number of factors): model terms, coded and actual
coefficients, the fit, its ANOVA (partial SS, lack of fit against pure error) and fit statistics."""
import itertools
from dataclasses import dataclass

import numpy as np
from scipy import stats as sps

from seeddem.errors import InputError
from seeddem.stats.anova import Anova, AnovaRow, _matrix, _vector, f_pvalue
from seeddem.stats.orthogonal import linear_fit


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
