"""Analyse one experiment of the two papers - from the papers' own tables, or from a user's run table.

    python -m seeddem.papers.study pb|steepest|bbd|metering-l4|metering-supplementary|metering-speed \\
        [--out results/<experiment>] [--source paper | path/to/runs.csv] [--factors designs/xxx.toml] \\
        [--allow-missing]

``--source paper`` (default) analyses the transcribed tables (seeddem.papers.paperdata) and compares every result
with the printed value. ``--source runs.csv`` analyses a table with one row per run, a column per factor
(actual SI units, named as in the factor file: the scene parameter, or ``dummy_<symbol>``) and the response
column(s); a ``status`` column other than ``done`` marks failed runs, which make the command refuse to fit
(exit 2, naming them) unless ``--allow-missing`` is given. Writes CSV + markdown tables, PNG plots and
``summary.md`` into ``--out``.
"""
import argparse
import csv
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from seeddem import PROJECT_ROOT
from seeddem.stats import doe
from seeddem.reports import plots
from seeddem import stats
from seeddem.reports import tables
from seeddem.papers import paperdata as P
from seeddem.errors import InputError
from seeddem.stats.factors import load_factor_file
from seeddem.io import atomic_write_text

EXPERIMENTS = {
    "pb": "pb_paper1.toml",
    "steepest": "steepest_paper1.toml",
    "bbd": "bbd_paper1.toml",
    "metering-l4": "metering_l4.toml",
    "metering-supplementary": "metering_supplementary.toml",
    "metering-speed": "metering_speed.toml",
}
REL_ERR = "relative_error_pct"


@dataclass
class RunData:
    labels: list
    x: np.ndarray          # actual units, one column per spec factor (dummies included)
    responses: dict        # column -> array
    dropped: list          # labels of runs left out (failed / missing), with --allow-missing
    source: str


# ---------------------------------------------------------------------------------------------- input

def _rows_by_symbol(spec, rows, symbols):
    """Paper rows given per symbol (actual, spec units) -> matrix in spec factor order."""
    idx = [symbols.index(f.symbol) for f in spec.factors]
    return np.array([[r[i] for i in idx] for r in rows], dtype=float)


def paper_runs(experiment, spec):
    """The paper's table for ``experiment`` as :class:`RunData` in the factor file's (SI) columns."""
    src = P.PAPER1 if experiment in ("pb", "steepest", "bbd") else P.PAPER2
    if experiment == "pb":
        coded = np.array(P.TABLE2_PB_DESIGN, float)
        x = np.column_stack([spec.factor(s).to_actual(coded[:, j]) for j, s in enumerate(P.TABLE2_COLUMNS)])
        x = _rows_by_symbol(spec, x.tolist(), list(P.TABLE2_COLUMNS))
        resp = {spec.response: np.array(P.TABLE2_REPOSE_DEG)}
    elif experiment in ("steepest", "bbd"):
        table = P.TABLE4_STEEPEST if experiment == "steepest" else P.TABLE5_BBD
        x = _rows_by_symbol(spec, [r[:3] for r in table], ["D", "H", "F"])
        resp = {spec.response: np.array([r[3] for r in table]), REL_ERR: np.array([P.num(r[4]) for r in table])}
    elif experiment == "metering-l4":
        lv = np.array(P.P2_TABLE8_LEVELS)
        vals = [[f[2] if L == 1 else f[3] for f, L in zip(P.P2_TABLE7_FACTORS, row)] for row in lv]
        vals = [[a, b * 1e-3, c] for a, b, c in vals]          # groove radius mm -> m
        x = _rows_by_symbol(spec, vals, ["A", "B", "C"])
        resp = {spec.response: np.array(P.P2_TABLE8_RATE_G_S)}
    elif experiment == "metering-supplementary":
        rows, y = [], []
        for z in (16, 20):
            for s, r in zip(P.P2_TABLE9_SPEED_RPM, P.P2_TABLE9_RATE_G_S[z]):
                rows.append([z, s])
                y.append(r)
        x = _rows_by_symbol(spec, rows, ["C", "A"])
        resp = {spec.response: np.array(y)}
    elif experiment == "metering-speed":
        x = _rows_by_symbol(spec, [[s] for s in P.P2_TABLE9_SPEED_RPM], ["A"])
        resp = {spec.response: np.array(P.P2_TABLE9_RATE_G_S[20])}
    else:
        raise InputError("experiment", f"must be one of {list(EXPERIMENTS)}, got {experiment!r}")
    labels = [f"paper{i:02d}" for i in range(1, x.shape[0] + 1)]
    return RunData(labels, x, resp, [], src)


def _float_cell(text, column, label):
    try:
        v = float(text)
    except (TypeError, ValueError):
        raise InputError(column, f"run {label}: must be a number, got {text!r}") from None
    if not np.isfinite(v):
        raise InputError(column, f"run {label}: must be a finite number, got {text!r}")
    return v


def load_runs_csv(path, spec, allow_missing=False):
    """A user's run table (CSV) -> :class:`RunData`. Refuses failed/missing runs unless ``allow_missing``."""
    path = Path(path)
    try:
        with open(path, newline="") as fh:
            reader = csv.DictReader(fh)
            header = reader.fieldnames or []
            raw = list(reader)
    except FileNotFoundError:
        raise InputError("source", f"no such file: {path}") from None
    need = list(spec.columns) + list(spec.responses)
    missing = [c for c in need if c not in header]
    if missing:
        raise InputError("source", f"{path}: missing columns {missing} (the factor file {spec.path or ''} "
                         f"needs {need})")
    if not raw:
        raise InputError("source", f"{path}: no runs")
    labels = [r.get("description") or f"row{i + 2}" for i, r in enumerate(raw)]
    failed = []
    for lab, r in zip(labels, raw):
        status = (r.get("status") or "done").strip() if "status" in header else "done"
        blank = [c for c in spec.responses if not (r.get(c) or "").strip()]
        if status != "done" or blank:
            failed.append(f"{lab} ({'status ' + repr(status) if status != 'done' else 'no ' + ', '.join(blank)})")
    if failed and not allow_missing:
        raise InputError("source", f"{path}: {len(failed)} run(s) not done: {', '.join(failed)}; re-run them "
                         "or pass --allow-missing to fit without them")
    bad = {f.split(" (")[0] for f in failed}
    keep = [i for i, lab in enumerate(labels) if lab not in bad]
    x = np.array([[_float_cell(raw[i][c], c, labels[i]) for c in spec.columns] for i in keep], dtype=float)
    resp = {c: np.array([_float_cell(raw[i][c], c, labels[i]) for i in keep]) for c in spec.responses}
    return RunData([labels[i] for i in keep], x.reshape(len(keep), len(spec.columns)), resp, failed, str(path))


# ---------------------------------------------------------------------------------------------- helpers

def _coded(spec, data):
    return np.column_stack([f.to_coded(data.x[:, j]) for j, f in enumerate(spec.factors)])


def _real_idx(spec):
    return [j for j, f in enumerate(spec.factors) if not f.dummy]


def _cmp_rows(items):
    """[(item, printed, computed)] -> rows with an agreement column."""
    rows = []
    for item, printed, computed in items:
        ok = P.matches_printed(computed, printed)
        rows.append([item, printed, computed, "yes" if ok else "NO"])
    return rows


def _write_comparison(out, name, items, title):
    rows = _cmp_rows(items)
    tables.write_table(out / name, ("Quantity", "Printed", "Computed", "Agrees to printed precision"), rows,
                       title, formats={2: lambda v: f"{v:.6g}"})
    bad = [r for r in rows if r[3] == "NO"]
    return rows, bad


# ---------------------------------------------------------------------------------------------- analyses

def analyse_screening(spec, data, out, lines):
    y = data.responses[spec.response]
    coded = _coded(spec, data)
    if not np.all(np.isin(np.round(coded, 9), (-1.0, 1.0))):
        raise InputError("source", "screening runs must sit at the factor levels low/high (coded -1/+1)")
    coded = np.round(coded)
    names, dummies = list(spec.symbols), [f.symbol for f in spec.dummies]
    full = stats.pb_anova(coded, y, names, dummies)
    tables.write_anova(out / "anova_all_factors", full, "Screening ANOVA, all real factors in the model, "
                       "error from the dummy columns")
    sig = tuple(r.source for r in full.rows if r.source in names and np.isfinite(r.p) and r.p < full.alpha)
    red = stats.pb_anova(coded, y, names, dummies, model_terms=sig) if sig else None
    if red is not None:
        tables.write_anova(out / "anova_significant", red, f"Screening ANOVA, model {', '.join(sig)} "
                           "(other columns pooled into the residual)")
    tnames, t, tcrit, tbonf = stats.standardized_effects(full)
    plots.pareto_plot(out / "pareto.png", tnames, t, tcrit, tbonf, dummies=dummies)
    plots.main_effects_plot(out / "main_effects.png", names, coded, y, spec.response)
    lines += [f"Screening of {len(names)} columns ({len(dummies)} dummies), {len(y)} runs.",
              f"Model (all real factors): F = {full.row('Model').f:.2f}, p = {tables.fmt_p(full.row('Model').p)}, "
              f"R² = {full.stats['R²']:.4f}.",
              "Significant factors (p < 0.05): " + (", ".join(
                  f"{s} (effect {full.row(s).effect:+.3g}, p = {tables.fmt_p(full.row(s).p)})" for s in sig)
                  or "none") + "."]
    return full, sig


def analyse_steepest(spec, data, out, lines, effects=None):
    y = data.responses[spec.response]
    real = _real_idx(spec)
    syms = [spec.factors[j].symbol for j in real]
    rows = [[lab] + list(data.x[i, real]) + [y[i]] for i, lab in enumerate(data.labels)]
    header = ["Run"] + syms + [spec.response]
    if spec.target is not None:
        rel = stats.relative_error_pct(y, spec.target)
        header.append(f"{REL_ERR} (vs {spec.target:g})")
        rows = [r + [e] for r, e in zip(rows, rel)]
        best = int(np.argmin(rel))
        lines.append(f"Closest to the target {spec.target:g}: run {data.labels[best]} ({y[best]:.4g}, "
                     f"{rel[best]:.2f} %). Next box: the runs either side of it.")
    tables.write_table(out / "steepest_path", header, rows, "Steepest-ascent runs")
    plots.steepest_path_plot(out / "steepest_path.png", data.x[:, real], y, syms, spec.target, spec.tolerance,
                             spec.response)
    return rows


def _rsm_fit_for(spec, data, y):
    real = _real_idx(spec)
    f = [spec.factors[j] for j in real]
    return stats.rsm_fit(data.x[:, real], y, [v.low for v in f], [v.high for v in f], [v.symbol for v in f])


def analyse_rsm(spec, data, out, lines, rel_err=None):
    """Quadratic fits of the response itself and of |relative error| (the paper's way), ANOVA, optimum,
    target region and plots."""
    y = data.responses[spec.response]
    fit = _rsm_fit_for(spec, data, y)
    an = stats.anova_table(fit)
    tables.write_rsm_report(out / "rsm_response", fit, an, spec.response, spec.response)
    bounds = spec.bounds()
    plots.contour_plots(out, fit, bounds, spec.response, spec.target, spec.tolerance, "contour",
                        points=fit.x_actual)
    plots.surface_plots(out, fit, bounds, spec.response, spec.target, "surface")
    plots.predicted_vs_observed(out / "predicted_vs_observed.png", y, fit.fitted, data.labels, spec.response)
    st = an.stats
    lines += [f"Quadratic fit of {spec.response}: R² = {st['R²']:.4f}, adjusted {st['Adjusted R²']:.4f}, "
              f"predicted {st['Predicted R²']:.4f}, residual SS {fit.rss:.4g} (df {fit.df_resid})"
              + _lof_text(an) + "."]
    region = None
    if spec.target is not None:
        tol = spec.tolerance if spec.tolerance is not None else 0.01 * abs(spec.target)
        region = stats.target_region(fit, bounds, spec.target, tol)
        _write_region(out, spec, region)
        iso = stats.target_region(fit, bounds, spec.target, 0.02 * tol)
        lines += [f"Target region ({spec.response} = {spec.target:g} ± {tol:g}): " + region.statement(),
                  f"Iso-surface {spec.response} = {spec.target:g} (± {0.02 * tol:.2g}): extent "
                  + ", ".join(f"{s} {p:.0f}%" for s, p in zip(iso.symbols, iso.extent_pct)) + " of the ranges."]
    if rel_err is None and spec.target is not None:
        rel_err = stats.relative_error_pct(y, spec.target)
    rel_fit = None
    if rel_err is not None:
        rel_fit = _rsm_fit_for(spec, data, rel_err)
        ran = stats.anova_table(rel_fit)
        tables.write_rsm_report(out / "rsm_relative_error", rel_fit, ran, "phi", "relative error φ (%)")
        xo, yo = stats.rsm_optimum(rel_fit, bounds, "min")
        plots.contour_plots(out, rel_fit, bounds, "relative error %", 0.0, None, "contour_relerr")
        lines += [f"The paper's way - quadratic fit of the relative error φ = |y - target| / target: R² = "
                  f"{ran.stats['R²']:.4f}, residual SS {rel_fit.rss:.4g}" + _lof_text(ran) + ". Its minimum in "
                  f"the box is φ = {yo:.3g} % at " + ", ".join(f"{s} = {v:.4g}" for s, v in zip(rel_fit.symbols, xo))
                  + (" (a negative 'error': the kinked |error| is not a quadratic)." if yo < 0 else ".")]
    return fit, an, rel_fit, region


def _lof_text(an):
    try:
        lof = an.row("Lack of Fit")
        pe = an.row("Pure Error")
    except KeyError:
        return ""
    return (f"; lack of fit F = {lof.f:.3g}, p = {tables.fmt_p(lof.p)} against pure error SS {pe.ss:.4g} "
            f"(df {pe.df})")


def _write_region(out, spec, region):
    syms = list(region.symbols)
    pts = [[float(f"{v:.12g}") for v in row] for row in region.points.tolist()]
    tables.write_table(out / "target_region_points", syms, pts,
                       f"Grid points with predicted {spec.response} in {region.target:g} ± {region.tol:g}")
    rows = [[s, lo, hi, f.low, f.high, p] for s, (lo, hi), p, f in
            zip(syms, region.extent, region.extent_pct, spec.real_factors)]
    rows += [[f"principal axis {i + 1} (coded)", "", "", "", "", sd] for i, sd in enumerate(region.principal_sd_coded)]
    tables.write_table(out / "target_region_extent", ("Factor", "Region min", "Region max", "Box low", "Box high",
                                                       "Extent % of range / sd"), rows, "Target region",
                       note=region.statement())


def analyse_orthogonal(spec, data, out, lines):
    y = data.responses[spec.response]
    coded = np.round(_coded(spec, data))
    levels = ((coded + 3) / 2).astype(int)     # -1 -> 1, +1 -> 2
    goal = spec.goal if spec.goal in ("max", "min") else "max"
    ra = stats.range_analysis(levels, y, goal)
    names = list(spec.symbols)
    lv = [(f.low, f.high) for f in spec.factors]
    h, rows = tables.range_analysis_rows(ra, names, lv)
    tables.write_table(out / "range_analysis", h, rows, "Range analysis (K = sum, k = mean, R = range of k)",
                       formats={j: (lambda v: v if isinstance(v, str) else f"{v:.4g}") for j in range(1, len(h))})
    plots.main_effects_plot(out / "main_effects.png", names, levels, y, spec.response, "Level means (k)")
    alias = ""
    design_rows = np.unique(coded, axis=0)      # the L4's rows (replicate runs repeat them)
    if design_rows.shape == (4, 3):
        prod = design_rows[:, 0] * design_rows[:, 1] * design_rows[:, 2]
        if np.all(prod == prod[0]):
            alias = (f" In L4(2^3) the third column is {'-' if prod[0] < 0 else ''}"
                     f"{names[0]}x{names[1]}: its 'effect' is the {names[0]}{names[1]} interaction, not {names[2]} alone.")
    replicated = ra.R_se is not None and np.all(np.isfinite(ra.R_se))
    lines += ["Range analysis: R = " + ", ".join(f"{n} {r:.4g}" + (f" ± {se:.2g}" if replicated else "")
                                              for n, r, se in zip(names, ra.R, ra.R_se)) +
              f"; order {' > '.join(names[j] for j in ra.order)}; optimum ({goal}) "
              + "".join(f"{names[j]}{int(ra.optimal[j])}" for j in ra.order) + "." + alias
              + (f" Replicates ({ra.replicate_dof} df): " + "; ".join(
                  f"R{names[a]} - R{names[b]} = {d:.3g} ± {se:.2g} ({'' if ok else 'not '}resolved at 2 se)"
                  for a, b, d, se, ok in stats.order_steps(ra)) + "." if replicated else "")]
    return ra


def _line_groups(spec, data):
    """(x column index, [(group label, row indices)]) - x = the factor with most levels."""
    nlev = [len(np.unique(data.x[:, j])) for j in range(data.x.shape[1])]
    xj = int(np.argmax(nlev))
    others = [j for j in range(data.x.shape[1]) if j != xj]
    groups = {}
    for i, row in enumerate(data.x):
        key = tuple(row[j] for j in others)
        groups.setdefault(key, []).append(i)
    out = []
    for key, idx in groups.items():
        lab = ", ".join(f"{spec.factors[j].symbol}={v:g}" for j, v in zip(others, key)) or "all"
        out.append((lab, idx))
    return xj, out


def analyse_lines(spec, data, out, lines):
    y = data.responses[spec.response]
    xj, groups = _line_groups(spec, data)
    xf = spec.factors[xj]
    rows, series, fits = [], {}, {}
    for lab, idx in groups:
        x = data.x[idx, xj]
        fit = stats.linear_fit(x, y[idx]) if len(np.unique(x)) >= 2 else None
        fits[lab] = fit
        series[lab] = (x, y[idx], fit)
        if fit is None:
            continue
        x_t = float(stats.inverse_linear(fit, spec.target)) if spec.target is not None else float("nan")
        rows.append([lab, fit.n, fit.slope, fit.intercept, fit.r, fit.r2, x_t])
        lines.append(f"{lab}: {spec.response} = {fit.slope:.5g}·{xf.symbol} {fit.intercept:+.4g} (R = {fit.r:.4f}, "
                     f"R² = {fit.r2:.4f})" + (f"; reaches {spec.target:g} at {xf.symbol} = {x_t:.2f} {xf.unit}"
                                              f"{' (extrapolated)' if not x.min() <= x_t <= x.max() else ''}"
                                              if spec.target is not None else "") + ".")
    tables.write_table(out / "line_fits", ("Group", "n", "Slope", "Intercept", "R", "R²",
                                           f"{xf.symbol} at target"), rows, f"Linear fits of {spec.response} vs {xf.name}")
    last = [r for r in rows if np.isfinite(r[6])]
    plots.rate_vs_speed_plot(out / "rate_vs_speed.png", series, spec.target, last[-1][6] if last else None,
                             xlabel=f"{xf.name} ({xf.unit})", ylabel=spec.response)
    return fits


# ---------------------------------------------------------------------------------------------- paper checks

def paper_pb(spec, data, out, lines, full, sig):
    items = []
    for src, printed in P.TABLE3_ANOVA.items():
        r = full.row(src)
        for key, val in (("effect", r.effect), ("ss", r.ss), ("contribution_pct", r.contribution_pct),
                         ("F", r.f), ("p", r.p)):
            if printed[key] is not None:
                items.append((f"{src} {key}", printed[key], val))
    rows, bad = _write_comparison(out, "table3_comparison", items, "Table 3 (printed) vs computed from Table 2")
    same = doe.same_runs(doe.plackett_burman(11), P.TABLE2_PB_DESIGN)
    lines += [f"Table 3 from Table 2: {len(rows) - len(bad)} of {len(rows)} printed values reproduced"
              + (f"; not reproduced: {', '.join(r[0] for r in bad)}" if bad else "") + ".",
              "Design-Expert's model = all 8 real factors (8 df), error = the 3 dummy columns (3 df, SS "
              f"{full.row('Residual').ss:.4f}); contribution % = SS / corrected total SS ({full.row('Cor Total').ss:.4f}).",
              f"Table 2 is {'the same set of 12 runs as' if same else 'NOT the same runs as'} the cyclic design "
              f"from the standard generator {doe.PB_GENERATORS[12]} (seeddem.stats.doe.plackett_burman(11)).",
              f"Significant set {', '.join(sig)} vs the paper's {', '.join(P.SIGNIFICANT_FACTORS)}: "
              + ("same." if set(sig) == set(P.SIGNIFICANT_FACTORS) else "DIFFERENT.")]


def paper_steepest(spec, data, out, lines):
    y = data.responses[spec.response]
    rel = stats.relative_error_pct(y, P.num(P.PHYSICAL_REPOSE_MEAN_DEG))
    items = [(f"run {i + 1} relative error %", r[4], v) for i, (r, v) in enumerate(zip(P.TABLE4_STEEPEST, rel))]
    rows, bad = _write_comparison(out, "table4_comparison", items, "Table 4 relative errors, printed vs computed")
    # the textbook path from the screening effects, for comparison with the paper's hand-made one
    pb = P.TABLE3_ANOVA
    eff = np.array([P.num(pb[s]["effect"]) for s in ("D", "H", "F")])
    t1 = {s: (lo, hi) for s, _, lo, hi, _ in P.TABLE1_PB_FACTORS}
    c = np.array([(t1[s][0] + t1[s][1]) / 2 for s in ("D", "H", "F")])
    h = np.array([(t1[s][1] - t1[s][0]) / 2 for s in ("D", "H", "F")])
    path, step = doe.steepest_ascent_path(eff, c, h, lead_step=0.12, n_steps=4, start=[0.24, 0.016, 0.40])
    paper_step = np.array([f.step for f in spec.real_factors])
    tables.write_table(out / "steepest_textbook_path", ("Step", "D", "H", "F"),
                       [[i + 1] + list(p) for i, p in enumerate(path)],
                       "Path of steepest ascent from the Table 3 effects (D step 0.12, same start as Table 4)")
    out_of_range = [f"{s} up to {data.x[:, j].max():g} (Table 1: {t1[s][0]:g}-{t1[s][1]:g})"
                    for j, s in enumerate(("D", "H", "F")) if data.x[:, j].max() > t1[s][1] + 1e-12]
    lines += [f"Table 4 relative errors vs target 25.25°: {len(rows) - len(bad)} of {len(rows)} reproduced"
              + ("; not reproduced: " + "; ".join(f"{r[0]} printed {r[1]}, computed {r[2]:.2f}" for r in bad)
                 if bad else "") + ".",
              f"The paper's path is hand-made: steps D {paper_step[0]:g}, H {paper_step[1]:g}, F {paper_step[2]:+g} "
              f"(coded {paper_step[0] / h[0]:.2f}, {paper_step[1] / h[1]:.2f}, {paper_step[2] / h[2]:+.2f}); "
              f"steepest ascent from the effects (D 3.71, H 1.27, F -0.84) with the same D step would move "
              f"H {step[1]:.4g} and F {step[2]:+.4g} per step - F *down*, since its effect is negative.",
              "Text says the levels 'fell in the range of the low and high levels given in Table 1', but "
              + "; ".join(out_of_range) + "."]


def _bbd_table6_items(fit, an):
    items = []
    key = {"D^2": "D2", "H^2": "H2", "F^2": "F2"}
    for r in an.rows:
        printed = P.TABLE6_ANOVA.get(key.get(r.source, r.source))
        if printed is None:
            continue
        for k, v in (("ss", r.ss), ("ms", r.ms), ("F", r.f), ("p", r.p)):
            if printed[k] is not None:
                items.append((f"{r.source} {k}", printed[k], v))
    items += [("R²", P.TABLE6_R2, an.stats["R²"]), ("Adjusted R²", P.TABLE6_ADJ_R2, an.stats["Adjusted R²"])]
    items += [(f"eq. (1) {n}", P.EQUATION1[t], a) for n, t, a in
              zip(fit.names, P.EQUATION1_TERMS, fit.coef_actual)]
    return items


def paper_bbd(spec, data, out, lines, rel_fit):
    y = data.responses[spec.response]
    rel = data.responses[REL_ERR]
    computed = stats.relative_error_pct(y, P.num(P.PHYSICAL_REPOSE_MEAN_DEG))
    items = [(f"run {i + 1} relative error %", r[4], v) for i, (r, v) in enumerate(zip(P.TABLE5_BBD, computed))]
    rows5, bad5 = _write_comparison(out, "table5_comparison", items, "Table 5 relative errors vs the angles")
    an = stats.anova_table(rel_fit)
    rows6, bad6 = _write_comparison(out, "table6_comparison", _bbd_table6_items(rel_fit, an),
                                    "Table 6 and equation (1), printed vs the least-squares fit of Table 5 as printed")
    eq = [P.num(P.EQUATION1[t]) for t in P.EQUATION1_TERMS]
    chk = stats.compare_published_equation(eq, rel_fit.x_actual, rel, reported_residual_ss=P.num(P.TABLE6_ANOVA["Residual"]["ss"]))
    tables.write_table(out / "equation1_check", ("Quantity", "Value"),
                       [["residual SS of eq. (1) on Table 5", chk.residual_ss], ["max |residual|", chk.max_abs_residual],
                        ["RMS residual", chk.rms_residual], ["R² implied", chk.r2_implied],
                        ["least-squares residual SS (same terms)", chk.ls_residual_ss],
                        ["largest SS explainable by coefficient rounding", chk.rounding_ss_bound],
                        ["reported residual SS (Table 6)", chk.reported_residual_ss],
                        ["consistent", "yes" if chk.consistent else "NO"]],
                       "Equation (1) against its own data (Table 5)", note="\n".join(chk.reasons))
    # forensic: which within-D-level reassignment of the responses reproduces Table 6?
    found, perm_note = _table6_reassignment(rel_fit, rel)
    if found is not None:
        re_fit = stats.rsm_fit(rel_fit.x_actual, rel[found], rel_fit.center - rel_fit.half_range,
                               rel_fit.center + rel_fit.half_range, rel_fit.symbols)
        rows_r, bad_r = _write_comparison(out, "table6_comparison_reassigned",
                                          _bbd_table6_items(re_fit, stats.anova_table(re_fit)),
                                          "Table 6 and equation (1), printed vs the fit of the reassigned Table 5")
        perm_note += (f" With it, {len(rows_r) - len(bad_r)} of {len(rows_r)} Table 6 / eq. (1) values are reproduced"
                      + (f" (not: {', '.join(r[0] for r in bad_r)})" if bad_r else "") + ".")
    opt = np.array([P.OPTIMUM[s] for s in ("D", "H", "F")])
    eq_fit = _with_coefficients(rel_fit, eq)
    xo, yo = stats.rsm_optimum(eq_fit, spec.bounds(), "min")
    ang_fit = _rsm_fit_for(spec, data, y)
    val = np.array(P.VALIDATION_REPOSE_DEG)
    lines += [f"Table 5: {len(rows5) - len(bad5)} of {len(rows5)} relative errors follow from the angles and 25.25°.",
              f"Honest least-squares fit of Table 5's φ: residual SS {rel_fit.rss:.4g} (Table 6: 0.57), R² "
              f"{an.stats['R²']:.4f} (0.9953), pure error SS {an.row('Pure Error').ss:.4g} (0.32), lack of fit F "
              f"{an.row('Lack of Fit').f:.3g}, p {an.row('Lack of Fit').p:.4f} (0.53, 0.7043); "
              f"{len(rows6) - len(bad6)} of {len(rows6)} Table 6 / eq. (1) values reproduced ("
              + ", ".join(r[0] for r in rows6 if r[3] == "yes") + ").",
              f"Equation (1) on its own data: residual SS {chk.residual_ss:.4g}, max |residual| {chk.max_abs_residual:.3g}, "
              f"RMS {chk.rms_residual:.3g}, implied R² {chk.r2_implied:.4f} -> "
              + ("consistent." if chk.consistent else "INCONSISTENT: " + "; ".join(chk.reasons) + "."),
              perm_note,
              f"The paper's optimum D={opt[0]:g}, H={opt[1]:g}, F={opt[2]:g}: eq. (1) predicts φ = "
              f"{eq_fit.predict(opt[None, :])[0]:.3f} % there; the minimum of eq. (1) in the box is φ = {yo:.3f} % at "
              + ", ".join(f"{s}={v:.4g}" for s, v in zip(rel_fit.symbols, xo)) + " - so the reported point is one of "
              "the many with φ ≈ 0, not the minimiser.",
              f"Repose-angle model at the paper's optimum: {ang_fit.predict(opt[None, :])[0]:.2f}° (validation runs "
              f"{', '.join(f'{v:g}' for v in val)}: mean {val.mean():.2f}°, sd {val.std(ddof=1):.2f}°; relative error "
              f"{stats.relative_error_pct(val.mean(), 25.25):.2f} %, printed {P.VALIDATION_ERROR_PCT} %)."]
    return found


def _with_coefficients(fit, coef_actual):
    from dataclasses import replace
    return replace(fit, coef_coded=stats.actual_to_coded_coefficients(coef_actual, fit.terms, fit.center,
                                                                      fit.half_range),
                   coef_actual=np.asarray(coef_actual, float))


def _table6_reassignment(fit, rel):
    key = {"D^2": "D2", "H^2": "H2", "F^2": "F2"}
    names = fit.names[1:]
    printed = [P.TABLE6_ANOVA[key.get(n, n)]["ss"] for n in names]
    tol = [0.5 * 10.0 ** -P.decimals(s) for s in printed]
    z = np.round(fit.x_coded)
    groups = [[i for i in range(len(rel)) if z[i, 0] == lv and np.any(z[i] != 0)] for lv in (-1, 0, 1)]
    found = stats.find_response_reassignments(fit.x_coded, rel, groups, fit.terms, [P.num(s) for s in printed], tol)
    with_eq = []
    for p in found:
        f = stats.rsm_fit(fit.x_actual, rel[p], fit.center - fit.half_range, fit.center + fit.half_range, fit.symbols)
        if all(P.matches_printed(a, P.EQUATION1[t])
               for a, t in zip(f.coef_actual, P.EQUATION1_TERMS)):
            with_eq.append(p)
    moved = lambda p: ", ".join(f"run {i + 1} <- printed run {int(j) + 1}" for i, j in enumerate(p) if i != j)
    note = (f"Forensic check: of the 13 824 reassignments of Table 5's responses among runs with the same D level, "
            f"{len(found)} reproduce every Table 6 sum of squares to printed precision, and {len(with_eq)} of them also "
            "equation (1)" + (f": {moved(with_eq[0])} (seeddem.papers.paperdata.TABLE5_REASSIGNMENT)." if with_eq else "."))
    return (with_eq[0] if with_eq else None), note


def paper_l4(spec, data, out, lines, ra):
    items = []
    names = ("A", "B", "C")
    for key, vals in P.P2_TABLE8_PRINTED.items():
        arr = {"K1": ra.K[0], "K2": ra.K[1], "k1": ra.k[0], "k2": ra.k[1], "R": ra.R}[key]
        items += [(f"{key} {n}", v, arr[j]) for j, (n, v) in enumerate(zip(names, vals))]
    rows, bad = _write_comparison(out, "table8_comparison", items, "Table 8 K/k/R, printed vs computed")
    order = tuple(names[j] for j in ra.order)
    opt = {n: int(ra.optimal[j]) for j, n in enumerate(names)}
    sup = P.P2_TABLE9_RATE_G_S
    lines += [f"Table 8: {len(rows) - len(bad)} of {len(rows)} printed K/k/R values reproduced"
              + (f"; not reproduced: {', '.join(r[0] for r in bad)}" if bad else "")
              + ". The exact R are 0.875, 2.085, 0.535; the printed 0.87, 2.09, 0.53 are differences of the rounded k "
              "(ties at the rounding boundary).",
              f"Order {' > '.join(order)} ({'same as' if order == P.P2_TABLE8_ORDER else 'DIFFERENT from'} the paper); "
              f"optimum B{opt['B']}A{opt['A']}C{opt['C']} ({'same as' if opt == P.P2_TABLE8_OPTIMUM else 'DIFFERENT from'} "
              "the paper's B2A2C1).",
              "Table 9 contradicts C1: at r = 3 mm 20 grooves beat 16 at every speed (" + ", ".join(
                  f"{a:g} vs {b:g}" for a, b in zip(sup[20], sup[16])) + ") - C's column is the AB interaction.",
              f"Same settings, different values: Table 8 run 2 (24.25 r/min, 3 mm, 20) = {P.P2_TABLE8_RATE_G_S[1]:g} vs "
              f"Table 9 {sup[20][0]:g} g/s; run 4 (55.67, 3 mm, 16) = {P.P2_TABLE8_RATE_G_S[3]:g} vs {sup[16][2]:g} g/s."]


def paper_lines(experiment, spec, data, out, lines, fits):
    target = P.P2_TARGET_RATE_G_S
    for lab, fit in fits.items():
        if fit is None:
            continue
        s = float(stats.inverse_linear(fit, target))
        lines.append(f"{lab}: {target:g} g/s at {s:.2f} r/min (paper: {P.P2_TARGET_SPEED_RPM:g} r/min from the Fig. 10 "
                     f"sweep, {100 * (s - P.P2_TARGET_SPEED_RPM) / P.P2_TARGET_SPEED_RPM:+.1f} %); R = {fit.r:.4f} "
                     f"({'>' if fit.r > P.P2_FIG10_MIN_R else '<='} {P.P2_FIG10_MIN_R:g}).")
    if experiment == "metering-speed":
        lines.append("Fig. 10's points are not in the text: the z = 20, r = 3 mm row of Table 9 (3 speeds) is the only "
                     "published data for this line.")


# ---------------------------------------------------------------------------------------------- driver

def run(experiment, out, source="paper", factors=None, allow_missing=False):
    """Analyse ``experiment``; returns the path of ``summary.md``."""
    if experiment not in EXPERIMENTS:
        raise InputError("experiment", f"must be one of {list(EXPERIMENTS)}, got {experiment!r}")
    spec = load_factor_file(factors or PROJECT_ROOT / "designs" / EXPERIMENTS[experiment])
    from_paper = source == "paper"
    data = paper_runs(experiment, spec) if from_paper else load_runs_csv(source, spec, allow_missing)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    lines = []
    if spec.design == "plackett_burman":
        full, sig = analyse_screening(spec, data, out, lines)
        if from_paper:
            paper_pb(spec, data, out, lines, full, sig)
    elif spec.design == "steepest_ascent":
        analyse_steepest(spec, data, out, lines)
        if from_paper:
            paper_steepest(spec, data, out, lines)
    elif spec.design == "box_behnken":
        rel = data.responses.get(REL_ERR) if from_paper else None
        fit, an, rel_fit, region = analyse_rsm(spec, data, out, lines, rel)
        if from_paper:
            paper_bbd(spec, data, out, lines, rel_fit)
    elif spec.design == "orthogonal_l4":
        ra = analyse_orthogonal(spec, data, out, lines)
        if from_paper:
            paper_l4(spec, data, out, lines, ra)
    else:
        fits = analyse_lines(spec, data, out, lines)
        if from_paper:
            paper_lines(experiment, spec, data, out, lines, fits)
    return _write_summary(out, experiment, spec, data, lines)


def _write_summary(out, experiment, spec, data, lines):
    files = sorted(p.name for p in out.iterdir() if p.is_file() and p.suffix in (".md", ".csv", ".png")
                   and p.name != "summary.md")
    text = [f"# {experiment}: {spec.name} ({spec.design})", "",
            f"Data: {data.source}; {len(data.labels)} runs; factor file {spec.path}.", ""]
    if data.dropped:
        text += [f"**Fitted without {len(data.dropped)} failed/missing run(s):** {', '.join(data.dropped)}.", ""]
    text += [f"- {s}" for s in lines] + ["", "Files: " + ", ".join(files), ""]
    return atomic_write_text(out / "summary.md", "\n".join(text))


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m seeddem.papers.study", description=__doc__.split("\n\n")[0])
    ap.add_argument("experiment", choices=list(EXPERIMENTS))
    ap.add_argument("--out", default=None, help="output directory (default results/<experiment>)")
    ap.add_argument("--source", default="paper", help="'paper' (default) or a runs CSV")
    ap.add_argument("--factors", default=None, help="factor file (default designs/<experiment's file>)")
    ap.add_argument("--allow-missing", action="store_true", help="fit without failed/missing runs")
    a = ap.parse_args(argv)
    out = a.out or PROJECT_ROOT / "results" / a.experiment
    try:
        path = run(a.experiment, out, a.source, a.factors, a.allow_missing)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
