"""Two-level screening (+-1 coded designs such as Plackett-Burman): effects, sums of squares, ANOVA."""
import numpy as np
from scipy import stats as sps

from seeddem.errors import InputError
from seeddem.stats.anova import Anova, AnovaRow, _matrix, _vector, f_pvalue
from seeddem.stats.rsm import _lstsq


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
