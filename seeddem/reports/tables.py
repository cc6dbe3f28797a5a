"""CSV + markdown tables in the layout Design-Expert users know. Every file is written atomically.

* :func:`anova_rows` / :func:`write_anova` - Source | Sum of Squares | df | Mean Square | F-value | p-value |
  (significant / not significant); screening tables add Effect and Contribution %.
* :func:`fit_statistics_rows` - Std. Dev., Mean, C.V. %, R², Adjusted R², Predicted R², Adeq Precision.
* :func:`coefficient_rows` (coded: estimate, df, standard error, 95 % CI, VIF) and
  :func:`actual_equation_rows` / :func:`equation_text` (final equation in actual factors).
* :func:`range_analysis_rows` - K/k/R, order and optimum of an orthogonal test.
* :func:`write_table` - any header + rows as ``<stem>.csv`` (full precision) and ``<stem>.md`` (formatted).

CSV cells keep full precision (``repr`` of floats); markdown cells are rounded for reading.
"""
import csv
import io
import math
from pathlib import Path

import numpy as np
from scipy import stats as sps

from seeddem.io import atomic_write_text

ANOVA_HEADER = ("Source", "Sum of Squares", "df", "Mean Square", "F-value", "p-value", "")
SCREENING_HEADER = ("Source", "Effect", "Sum of Squares", "df", "Mean Square", "F-value", "p-value",
                    "Contribution %", "")
FIT_STAT_KEYS = ("Std. Dev.", "Mean", "C.V. %", "R²", "Adjusted R²", "Predicted R²", "Adeq Precision")


def _finite(v):
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) and math.isfinite(v)


def fmt_number(v):
    """Reading format: '' for missing/NaN, 2 decimals for |v| >= 1, 4 significant digits below."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    if not _finite(v):
        return str(v)
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    a = abs(v)
    if a >= 1e5:
        return f"{v:.4g}"
    if a >= 1 or a == 0:
        return f"{v:.2f}"
    return f"{v:.4g}"


def fmt_p(p):
    """p-value as Design-Expert prints it: '< 0.0001' or four decimals."""
    if p is None or not _finite(p):
        return ""
    return "< 0.0001" if p < 1e-4 else f"{p:.4f}"


def _csv_cell(v):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, (np.integer,)):
        return str(int(v))
    return str(v)


def csv_text(header, rows):
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow([_csv_cell(v) for v in r])
    return buf.getvalue()


def markdown_table(header, rows, formats=None):
    """Pipe table; ``formats`` maps column index -> callable (default :func:`fmt_number` for numbers)."""
    formats = formats or {}

    def cell(j, v):
        if j in formats:
            return formats[j](v)
        if isinstance(v, str):
            return v
        return fmt_number(v)

    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    for r in rows:
        lines.append("| " + " | ".join(cell(j, v).replace("|", "\\|") for j, v in enumerate(r)) + " |")
    return "\n".join(lines) + "\n"


def write_table(stem, header, rows, title=None, formats=None, note=None):
    """Write ``<stem>.csv`` and ``<stem>.md``; returns both paths."""
    stem = Path(stem)
    md = (f"### {title}\n\n" if title else "") + markdown_table(header, rows, formats)
    if note:
        md += f"\n{note}\n"
    return (atomic_write_text(stem.with_suffix(".csv"), csv_text(header, rows)),
            atomic_write_text(stem.with_suffix(".md"), md))


# ---------------------------------------------------------------------------------------------- ANOVA

def significance(p, alpha=0.05):
    """'significant' if p < alpha (for Lack of Fit that is bad news), '' where no test was made."""
    if p is None or not _finite(p):
        return ""
    return "significant" if p < alpha else "not significant"


def anova_rows(anova):
    """(header, rows) of an :class:`seeddem.stats.Anova` (screening or RSM layout)."""
    screening = anova.kind == "screening"
    rows = []
    for r in anova.rows:
        sig = significance(r.p, anova.alpha)
        ms = r.ms if r.source not in ("Cor Total",) else float("nan")
        if screening:
            rows.append([r.source, r.effect, r.ss, r.df, ms, r.f, r.p, r.contribution_pct, sig])
        else:
            rows.append([r.source, r.ss, r.df, ms, r.f, r.p, sig])
    return (SCREENING_HEADER if screening else ANOVA_HEADER), rows


def write_anova(stem, anova, title="ANOVA", note=None):
    header, rows = anova_rows(anova)
    p_col = header.index("p-value")
    return write_table(stem, header, rows, title, formats={p_col: fmt_p}, note=note)


def fit_statistics_rows(stats):
    """Two-column block (statistic, value) in Design-Expert order."""
    return ("Statistic", "Value"), [[k, stats[k]] for k in FIT_STAT_KEYS if k in stats]


def _vif(fit):
    from seeddem.stats import model_matrix
    m = model_matrix(fit.x_coded, fit.terms)
    inv = np.linalg.inv(m.T @ m)
    ss = ((m - m.mean(axis=0)) ** 2).sum(axis=0)
    return np.where(np.arange(m.shape[1]) == 0, np.nan, np.diag(inv) * ss)


def coefficient_rows(fit, alpha=0.05):
    """Coefficients in terms of coded factors: Factor | Coefficient Estimate | df | Standard Error |
    95% CI Low | 95% CI High | VIF."""
    t = sps.t.ppf(1 - alpha / 2, fit.df_resid) if fit.df_resid > 0 else float("nan")
    vif = _vif(fit)
    header = ("Factor", "Coefficient Estimate", "df", "Standard Error", f"{100 * (1 - alpha):.0f}% CI Low",
              f"{100 * (1 - alpha):.0f}% CI High", "VIF")
    rows = [[n, b, 1, se, b - t * se, b + t * se, v]
            for n, b, se, v in zip(fit.names, fit.coef_coded, fit.se_coded, vif)]
    return header, rows


def actual_equation_rows(fit):
    """Final equation in terms of actual factors: Term | Coefficient."""
    return ("Term", "Coefficient (actual factors)"), [[n, a] for n, a in zip(fit.names, fit.coef_actual)]


def equation_text(fit, response="y", coded=False, digits=6):
    coef = fit.coef_coded if coded else fit.coef_actual
    parts = []
    for n, c in zip(fit.names, coef):
        mag = f"{abs(c):.{digits}g}"
        term = mag if n == "Intercept" else f"{mag}·{n}"
        parts.append(("- " if c < 0 else "+ ") + term)
    s = " ".join(parts)
    s = s[2:] if s.startswith("+ ") else "-" + s[2:]
    return f"{response} = {s}"


def write_rsm_report(stem, fit, anova, response="y", title=""):
    """ANOVA, fit statistics and both coefficient tables for one RSM fit; returns the markdown text too."""
    stem = Path(stem)
    write_anova(stem.with_name(stem.name + "_anova"), anova, f"ANOVA for {title or response} (partial SS)")
    h, r = fit_statistics_rows(anova.stats)
    write_table(stem.with_name(stem.name + "_fit_statistics"), h, r, "Fit statistics",
                formats={1: lambda v: f"{v:.4f}" if abs(v) < 10 else f"{v:.2f}"})
    h, r = coefficient_rows(fit)
    write_table(stem.with_name(stem.name + "_coefficients_coded"), h, r, "Coefficients in terms of coded factors")
    h, r = actual_equation_rows(fit)
    write_table(stem.with_name(stem.name + "_coefficients_actual"), h, r,
                "Final equation in terms of actual factors", formats={1: lambda v: f"{v:.6g}"})
    parts = [markdown_table(*anova_rows(anova), formats={5: fmt_p}),
             markdown_table(*fit_statistics_rows(anova.stats),
                            formats={1: lambda v: f"{v:.4f}" if abs(v) < 10 else f"{v:.2f}"}),
             f"Coded: `{equation_text(fit, response, coded=True, digits=4)}`\n\n"
             f"Actual: `{equation_text(fit, response, coded=False, digits=6)}`\n"]
    return "\n".join(parts)


def range_analysis_rows(ra, names, level_values=None):
    """K/k rows per level, R, then order and optimum lines. ``level_values``: per factor, actual value of
    each level (for labelling the optimum)."""
    header = ["Row"] + list(names)
    rows = []
    for i, L in enumerate(ra.levels):
        rows.append([f"K{int(L)}"] + [ra.K[i, j] for j in range(len(names))])
    for i, L in enumerate(ra.levels):
        rows.append([f"k{int(L)}"] + [ra.k[i, j] for j in range(len(names))])
    rows.append(["R"] + list(ra.R))
    if ra.R_se is not None and np.all(np.isfinite(ra.R_se)):
        rows.append([f"se(R), {ra.replicate_dof} df of replicates"] + list(ra.R_se))
    order = " > ".join(names[j] for j in ra.order)
    best = []
    for j, n in enumerate(names):
        lev = int(ra.optimal[j])
        val = "" if level_values is None else f" ({level_values[j][lev - 1]:g})"
        best.append(f"{n}{lev}{val}")
    rows.append(["Order"] + [order] + [""] * (len(names) - 1))
    rows.append([f"Optimum ({ra.goal})"] + [" ".join(best)] + [""] * (len(names) - 1))
    return header, rows
