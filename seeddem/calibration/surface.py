"""The Box-Behnken test (`bbd`) and, from its quadratic fit, the optimum and the target region (`optimize`)."""
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from seeddem.stats import doe
from seeddem import stats
from seeddem.papers import study as study_paper
from seeddem.reports import tables
from seeddem.papers import paperdata as P
from seeddem.stats.factors import load_factor_file
from seeddem.calibration.common import (
    DESIGNS, RESPONSE, SEED_BASE, TARGET, TOL, _analyse, _factors_for_csv, _failed, _failed_from_csv, _load_data,
    _log, read_step, run_table, write_factor_file, write_runs_csv, write_step, write_summary, write_table)


def _bbd_doc(sa, levels):
    return {"experiment": {"name": "bbd_sim", "design": "box_behnken", "source": "seeddem.calibration (Table 5 "
                           "layout: levels from the steepest-ascent runs around the best one)",
                           "scene": "cylinder_lift", "label_prefix": "bbd", "center_points": 3},
            "response": {"columns": [RESPONSE], "goal": "target", "target": TARGET, "tolerance": TOL},
            "fixed": dict(sa["fixed"]),
            "factors": [{"symbol": s, "name": sa["factors"][s]["name"], "parameter": sa["factors"][s]["parameter"],
                         "unit": sa["factors"][s].get("unit", "-"), "low": levels[s][0], "high": levels[s][2]}
                        for s in sa["symbols"]]}


def step_bbd(out, fidelity="smoke", source="sim", jobs=1, allow_missing=False, overrides=None, timeout=None,
             prev=None, factors=None, run_overrides=None, log=sys.stderr, **_):
    t0 = time.time()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rec = {"step": "bbd", "fidelity": fidelity if source == "sim" else None, "source": source,
           "overrides": dict(overrides or {})}
    lines = []
    if source == "sim":
        sa = read_step(prev or out.parent / "steepest", "steepest")
        factor_file = out / "factors.toml"
        spec = write_factor_file(factor_file, _bbd_doc(sa, sa["bbd_levels"]),
                                 "Box-Behnken test around the best steepest-ascent run (seeddem.calibration)")
        design = doe.build_design(spec)
        table = write_table(out, spec, design.actual, fidelity, SEED_BASE["bbd"], overrides)
        _log(log, f"bbd: {len(design.labels)} runs at tier {fidelity} -> {out}")
        results, n_sim = run_table(table, out, jobs, timeout, run_overrides, log)
        data_src = write_runs_csv(out, results)
        rec.update(n_runs=len(results), n_simulated=n_sim, failed=_failed(results), runs_csv=str(data_src),
                   steepest_source=sa["source"], steepest_best=sa["best"])
        if sa.get("fidelity") not in (None, fidelity):
            lines.append(f"NOTE: the steepest-ascent step ran at tier {sa['fidelity']!r}, this one at {fidelity!r}.")
    elif source == "paper":
        factor_file = DESIGNS / "bbd_paper1.toml"
        data_src = "paper"
    else:
        factor_file = _factors_for_csv(source, "bbd_paper1.toml", factors)
        data_src = source
        rec.update(failed=_failed_from_csv(source), runs_csv=str(source))
    spec = load_factor_file(factor_file)
    rec.update(factor_file=str(factor_file), data=data_src if data_src == "paper" else str(data_src),
               fixed=dict(spec.fixed))
    rec["wall_time_s"] = time.time() - t0
    body = _analyse("bbd", out, str(data_src), str(factor_file), allow_missing, rec, lines)
    data = _load_data("bbd", spec, str(data_src), allow_missing)
    y = data.responses[RESPONSE]
    fit = study_paper._rsm_fit_for(spec, data, y)
    an = stats.anova_table(fit)
    rec.update(symbols=[f.symbol for f in spec.real_factors], dropped=list(data.dropped), n_analysed=len(y),
               r2=an.stats["R²"], adj_r2=an.stats["Adjusted R²"], pred_r2=an.stats["Predicted R²"],
               coef_actual=dict(zip(fit.names, fit.coef_actual.tolist())))
    rec["wall_time_s"] = time.time() - t0
    lines += [f"{len(y)} runs analysed: repose angle {y.min():.2f}-{y.max():.2f}° "
              f"(target {TARGET:g} ± {TOL:g}°), box " + ", ".join(
                  f"{f.symbol} {f.low:.4g}-{f.high:.4g}" for f in spec.real_factors) + ".",
              f"Quadratic model of the angle: R² {an.stats['R²']:.3f}, adjusted {an.stats['Adjusted R²']:.3f}, "
              f"predicted {an.stats['Predicted R²']:.3f}; significant terms: " + (", ".join(
                  r.source for r in an.rows if r.source not in ("Model", "Residual", "Lack of Fit", "Pure Error",
                                                                "Cor Total") and np.isfinite(r.p) and r.p < 0.05)
                  or "none") + ".",
              "Next: `make optimize` (optimum and target region from this fit)."]
    write_step(out, rec)
    write_summary(out, "bbd", rec, lines, body)
    return rec


def optimum_near_centre(fit, bounds, target, tol):
    """The optimum of paper 1's step: the point predicting ``target`` nearest the design centre
    (:func:`seeddem.stats.optimum_nearest_centre`, started from the grid points within 0.02 tol of it)."""
    return stats.optimum_nearest_centre(fit, bounds, target, 0.02 * tol)


def _prediction_se(fit, x):
    """Standard error of the fitted mean and of a new observation at actual point x."""
    m = stats.model_matrix(fit.to_coded(np.atleast_2d(x)), fit.terms)
    xtx_inv = np.linalg.inv(stats.model_matrix(fit.x_coded, fit.terms).T @ stats.model_matrix(fit.x_coded, fit.terms))
    h = float(m[0] @ xtx_inv @ m[0])
    return math.sqrt(fit.mse * h), math.sqrt(fit.mse * (1 + h))


def _contours_through(out, fit, bounds, x_opt, target, tol, points, symbols, response="repose angle (deg)"):
    import itertools
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from seeddem.io import atomic_savefig
    paths = []
    b = np.asarray(bounds, float)
    k = len(symbols)
    for i, j in itertools.combinations(range(k), 2):
        gi, gj = np.linspace(*b[i], 70), np.linspace(*b[j], 70)
        A, B = np.meshgrid(gi, gj, indexing="xy")
        pts = np.tile(np.asarray(x_opt, float), (A.size, 1))
        pts[:, i], pts[:, j] = A.ravel(), B.ravel()
        Z = fit.predict(pts).reshape(A.shape)
        fig, ax = plt.subplots(figsize=(5.2, 4.4))
        cs = ax.contourf(A, B, Z, levels=16, cmap="viridis")
        fig.colorbar(cs, ax=ax, label=response)
        if Z.min() <= target + tol and Z.max() >= target - tol:
            ax.contourf(A, B, Z, levels=[target - tol, target + tol], colors="none", hatches=["//"])
            lv = [v for v in (target - tol, target + tol) if Z.min() <= v <= Z.max()]
            if lv:
                ax.contour(A, B, Z, levels=lv, colors="r", linestyles="--", linewidths=1)
        if Z.min() <= target <= Z.max():
            ax.contour(A, B, Z, levels=[target], colors="r", linewidths=2)
        ax.plot(points[:, i], points[:, j], "k.", ms=5, label="BBD runs")
        ax.plot([x_opt[i]], [x_opt[j]], marker="*", color="r", mec="k", ms=15, ls="", label="optimum")
        others = [f"{symbols[m]} = {x_opt[m]:.4g}" for m in range(k) if m not in (i, j)]
        ax.set_xlabel(symbols[i])
        ax.set_ylabel(symbols[j])
        ax.set_title(f"{response}; red: {target:g}°, hatched: ± {tol:g}°"
                     + (f"\nslice through the optimum ({', '.join(others)})" if others else ""), fontsize=8)
        ax.legend(fontsize=7, loc="best")
        p = out / f"optimum_contour_{symbols[i]}{symbols[j]}.png"
        atomic_savefig(fig, p, dpi=120, bbox_inches="tight")
        plt.close(fig)
        paths.append(p)
    return paths


def _region_plot(out, region, bounds, x_opt, symbols):
    import itertools
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from seeddem.io import atomic_savefig
    pairs = list(itertools.combinations(range(len(symbols)), 2))
    fig, axes = plt.subplots(1, len(pairs), figsize=(4.2 * len(pairs), 3.8), squeeze=False)
    pts = region.points
    for ax, (i, j) in zip(axes[0], pairs):
        others = [m for m in range(len(symbols)) if m not in (i, j)]
        if pts.shape[0]:
            sc = ax.scatter(pts[:, i], pts[:, j], c=pts[:, others[0]] if others else "tab:blue", s=4, cmap="plasma")
            if others:
                fig.colorbar(sc, ax=ax, label=symbols[others[0]])
        ax.plot([x_opt[i]], [x_opt[j]], marker="*", color="r", mec="k", ms=14, ls="")
        ax.set_xlim(*bounds[i])
        ax.set_ylim(*bounds[j])
        ax.set_xlabel(symbols[i])
        ax.set_ylabel(symbols[j])
    fig.suptitle(f"Target region: predicted angle {region.target:g} ± {region.tol:g}° ({len(pts)} grid points, "
                 f"{100 * region.fraction_of_box:.1f}% of the box); star = optimum", fontsize=9)
    p = out / "target_region.png"
    atomic_savefig(fig, p, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return p


def step_optimize(out, source="sim", allow_missing=False, prev=None, factors=None, log=sys.stderr, **_):
    t0 = time.time()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rec = {"step": "optimize", "source": source, "fidelity": None}
    if source == "sim":                      # the previous step's fit
        bb = read_step(prev or out.parent / "bbd", "bbd")
        factor_file, data_src = bb["factor_file"], bb["data"]
        rec.update(fidelity=bb.get("fidelity"), bbd_source=bb["source"])
    elif source == "paper":
        factor_file, data_src = DESIGNS / "bbd_paper1.toml", "paper"
    else:
        factor_file, data_src = _factors_for_csv(source, "bbd_paper1.toml", factors), source
    spec = load_factor_file(factor_file)
    data = _load_data("bbd", spec, str(data_src), allow_missing)
    y = data.responses[RESPONSE]
    fit = study_paper._rsm_fit_for(spec, data, y)
    an = stats.anova_table(fit)
    bounds = spec.bounds()
    syms = [f.symbol for f in spec.real_factors]
    found = optimum_near_centre(fit, bounds, TARGET, TOL)
    x_opt, y_opt, reached = found.x, found.predicted, found.reached
    if reached:
        what = "Optimum"
    elif found.starts:
        what = f"Approximate point (no optimiser start converged; misses the target by {found.miss:.3g}°)"
    else:
        what = f"Closest point to the target (the box never reaches it; misses by {found.miss:.3g}°)"
    se_mean, se_new = _prediction_se(fit, x_opt)
    region = stats.target_region(fit, bounds, TARGET, TOL)
    study_paper._write_region(out, spec, region)
    rel = stats.relative_error_pct(y, TARGET)
    rel_fit = study_paper._rsm_fit_for(spec, data, rel)
    x_rel, phi_rel = stats.rsm_optimum(rel_fit, bounds, "min")
    y_at_rel = float(fit.predict(x_rel[None, :])[0])
    # the calibrated values, rounded as a paper would report them (4 significant digits)
    x_rep = np.array([float(f"{v:.4g}") for v in x_opt])
    params = dict(spec.fixed)
    params.update({f.parameter: float(v) for f, v in zip(spec.real_factors, x_rep)})
    rows = [[f.symbol, f.name, f.parameter, float(v), float(r), f.low, f.high]
            for f, v, r in zip(spec.real_factors, x_opt, x_rep)]
    tables.write_table(out / "optimum", ("Symbol", "Factor", "Scene parameter", "Optimum", "Reported (4 s.f.)",
                                         "Box low", "Box high"), rows,
                       f"{what}: predicted repose angle {y_opt:.3f}° (target {TARGET:g}°), nearest the design centre",
                       formats={3: lambda v: f"{v:.6g}", 4: lambda v: f"{v:.4g}"})
    _contours_through(out, fit, bounds, x_opt, TARGET, TOL, fit.x_actual, syms)
    _region_plot(out, region, bounds, x_opt, syms)
    tables.write_rsm_report(out / "rsm_response", fit, an, RESPONSE, RESPONSE)
    paper_cmp = []
    if set(syms) == set(P.OPTIMUM):
        opt_p = np.array([P.OPTIMUM[s] for s in syms])
        inside = bool(np.all((opt_p >= bounds[:, 0] - 1e-12) & (opt_p <= bounds[:, 1] + 1e-12)))
        paper_cmp = [f"Paper 1's optimum D={P.OPTIMUM['D']:g}, H={P.OPTIMUM['H']:g}, F={P.OPTIMUM['F']:g}: this "
                     f"fit predicts {fit.predict(opt_p[None, :])[0]:.2f}° there"
                     + ("." if inside else " (outside this box: an extrapolation).")]
    rec.update(factor_file=str(factor_file), data=str(data_src), symbols=syms,
               optimum={s: float(v) for s, v in zip(syms, x_opt)},
               optimum_reported={s: float(v) for s, v in zip(syms, x_rep)},
               predicted_deg=float(y_opt), predicted_se_mean=se_mean, predicted_se_new=se_new, target_reached=reached,
               target_miss_deg=float(found.miss), optimum_search=found.record(),
               parameters=params, factors={f.symbol: {"name": f.name, "parameter": f.parameter, "low": f.low,
                                                      "high": f.high} for f in spec.real_factors},
               region={"n_points": int(len(region.points)), "fraction_of_box": region.fraction_of_box,
                       "extent": {s: list(map(float, e)) for s, e in zip(syms, region.extent)},
                       "statement": region.statement()},
               relerr_minimum={"x": dict(zip(syms, map(float, x_rel))), "phi_pct": float(phi_rel),
                               "angle_deg": y_at_rel},
               r2=an.stats["R²"], n_analysed=len(y), dropped=list(data.dropped))
    rec["wall_time_s"] = time.time() - t0
    lines = [f"Fit of the repose angle on {len(y)} Box-Behnken runs ({data.source}): R² {an.stats['R²']:.3f}, "
             f"adjusted {an.stats['Adjusted R²']:.3f}, residual sd {math.sqrt(fit.mse):.3f}°.",
             ("**Optimum** (predicts the target; of all such points the one nearest the design centre; "
              f"{found.method}, start {found.start + 1} of {len(found.starts)}): " if reached
              else f"**{what}**, not an optimum: ")
             + ", ".join(f"{f.symbol} ({f.parameter}) = {v:.4g}" for f, v in zip(spec.real_factors, x_opt))
             + f" -> predicted {y_opt:.2f}° (s.e. of the mean {se_mean:.2f}°, of one new run {se_new:.2f}°).",
             f"Target region {TARGET:g} ± {TOL:g}°: " + region.statement(),
             "The paper's way (minimum of the quadratic fit of the relative error φ): φ = "
             f"{phi_rel:.3g} % at " + ", ".join(f"{s} = {v:.4g}" for s, v in zip(syms, x_rel))
             + f"; the angle model predicts {y_at_rel:.2f}° there.",
             *paper_cmp,
             "Validation parameters (optimum rounded to 4 significant digits, the others as in the Box-Behnken "
             "step): `" + json.dumps(params, sort_keys=True) + "`."]
    if data.dropped:
        lines.insert(0, f"Fitted without {len(data.dropped)} failed run(s): {', '.join(data.dropped)}.")
    files = sorted(p.name for p in out.iterdir() if p.suffix in (".md", ".csv", ".png") and p.name != "summary.md")
    write_step(out, rec)
    write_summary(out, "optimize", rec, lines, files=files)
    return rec
