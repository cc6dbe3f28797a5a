"""Fill reuse across the runs of a design (issue 8): what starting every run from one settled fill costs.

    python -m seeddem.calibration.fill_reuse [--fidelity smoke] [--fills 3] [--jobs J]
        [--factors designs/adaptive_friction.toml] [--out results/fill-reuse] [--set name=value ...]

A lift run's fill (seeds poured into the cone and settled under gravity) is a fifth to a third of its cost,
and a design's runs differ only in contact parameters. Reusing a fill means: settle it once, save the seed
poses (every lift run writes ``<output>_fill.npz``), and start each run of the design from those poses,
settled again under the run's own parameters for ``refill_min_time`` and to the static criterion before
the lift (``cylinder_lift.py``, ``fill_from``). The packing then carries the history of the source
parameters; this study measures what that does to the repose angle:

* **source fills**: ``fills`` fresh runs at the centre of the design's box (coded 0), seeds 1..n;
* **points**: the 2^(3-1) half fraction at +-0.5 coded of the box (``doe.initial_design``), i.e. runs as far
  from the centre as a screening design's: at each, ``fills`` fresh runs (seeds 1..n) and ``fills`` runs
  that start from the source fills (source k for the k-th);
* per point: fresh and reused mean angle +- sd, their difference with its standard error, CPU per run;
  over all points: the pooled fill-to-fill sd of the fresh runs.

The issue's criterion: fill reuse changes the angle by less than the fill-to-fill sd. A single point's
difference carries the noise of 2 x ``fills`` fills (its sd is 0.8 x the fill sd for 3 + 3), so "every point
within one fill sd" fails most of the time with no effect at all (4 points: ~60 %); the criterion is
therefore judged on the **mean change over the points** (the systematic error reuse introduces, se = its
own), and every point's difference and its significance (|difference| > 2 se) are reported beside it. A failed run is named and
left out; a point without two done runs on either side is reported as incomplete, never averaged.
Writes ``<out>/fill_reuse.csv/.md``, ``fill_reuse.png``, ``fill_reuse.json`` and ``summary.md``.
"""
import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from seeddem import PROJECT_ROOT, RESULTS_DIR
from seeddem.stats import doe
from seeddem.reports import tables
from seeddem.calibration.adaptive import run_params
from seeddem.calibration.common import _jsonable, parse_set
from seeddem.errors import InputError
from seeddem.stats.factors import load_factor_file
from seeddem.io import atomic_write_json, atomic_write_text
from seeddem.runs.study import run_study
from seeddem.runs.runner import TIERS

SCRIPT = "cylinder_lift.py"
FACTORS = PROJECT_ROOT / "designs" / "adaptive_friction.toml"
RESPONSE = "repose_angle_deg"
FILLS = 3


def point_table(fresh, reused):
    """One point's comparison from its fresh and reused angles (lists, deg): means, sds, difference
    reused - fresh and its standard error (None where a side has fewer than two runs)."""
    row = {"n_fresh": len(fresh), "n_reused": len(reused), "complete": len(fresh) >= 2 and len(reused) >= 2}
    for side, a in (("fresh", fresh), ("reused", reused)):
        row[f"{side}_mean"] = statistics.fmean(a) if a else None
        row[f"{side}_sd"] = statistics.stdev(a) if len(a) > 1 else None
    if row["complete"]:
        row["diff"] = row["reused_mean"] - row["fresh_mean"]
        row["diff_se"] = math.sqrt(row["fresh_sd"] ** 2 / len(fresh) + row["reused_sd"] ** 2 / len(reused))
    else:
        row["diff"] = row["diff_se"] = None
    return row


def pooled_sd(groups):
    """Pooled within-group sd of lists of replicate values (groups with < 2 values are skipped)."""
    groups = [g for g in groups if len(g) > 1]
    dof = sum(len(g) - 1 for g in groups)
    if not dof:
        return None
    return math.sqrt(sum((len(g) - 1) * statistics.variance(g) for g in groups) / dof)


def verdict(rows, fill_sd):
    """Over the complete points: {mean change, its se, criterion met (|mean change| < fill sd), mean change
    significant (> 2 se), points within one fill sd, any point significant}; None when nothing is complete."""
    done = [r for r in rows if r["complete"]]
    if not done or fill_sd is None:
        return None
    mean = statistics.fmean(r["diff"] for r in done)
    se = math.sqrt(sum(r["diff_se"] ** 2 for r in done)) / len(done)
    return {"mean_change_deg": mean, "mean_change_se_deg": se, "criterion_met": abs(mean) < fill_sd,
            "mean_change_significant": abs(mean) > 2 * se,
            "points_within_fill_sd": sum(abs(r["diff"]) < fill_sd for r in done), "n_points": len(done),
            "any_point_significant": any(abs(r["diff"]) > 2 * r["diff_se"] for r in done)}


def _angles(results, names):
    return [results[n].result[RESPONSE] for n in names if results.get(n) is not None and results[n].ok]


def study(out=None, fidelity="smoke", fills=FILLS, jobs=1, factors=FACTORS, overrides=None, timeout=None,
          log=sys.stderr, run_study_fn=run_study):
    t0 = time.time()
    if fills < 2:
        raise InputError("fills", f"must be an integer in [2, inf] (an sd needs two fills), got {fills}")
    out = Path(out or RESULTS_DIR / "fill-reuse")
    out.mkdir(parents=True, exist_ok=True)
    spec = load_factor_file(factors)
    d = len(spec.real_factors)
    points = doe.initial_design(d)
    centre = np.zeros(d)
    src = [(f"centre_fill{k:02d}", run_params(spec, centre, k, f"centre_fill{k:02d}", fidelity, overrides))
           for k in range(1, fills + 1)]
    if log:
        print(f"fill-reuse: {fills} source fills at the centre, then {len(points)} points x {fills} fresh + "
              f"{fills} reused, tier {fidelity} -> {out}", file=log, flush=True)
    res = dict(run_study_fn(SCRIPT, src, out, jobs=jobs, timeout=timeout, log=log))
    sources = [res[n].result.get("fill_npz") if res[n].ok else None for n, _ in src]
    runs = []
    for i, x in enumerate(points, 1):
        for k in range(1, fills + 1):
            runs.append((f"p{i}_fresh{k:02d}", run_params(spec, x, k, f"p{i}_fresh{k:02d}", fidelity, overrides)))
            if sources[k - 1]:
                p = run_params(spec, x, k, f"p{i}_reused{k:02d}", fidelity, overrides)
                p["fill_from"] = str(Path(sources[k - 1]).resolve())
                runs.append((f"p{i}_reused{k:02d}", p))
    res.update(run_study_fn(SCRIPT, runs, out, jobs=jobs, timeout=timeout, log=log))
    failed = [(n, r.reason) for n, r in res.items() if not r.ok]
    rows, fresh_groups = [], [_angles(res, [n for n, _ in src])]
    fs = spec.real_factors
    for i, x in enumerate(points, 1):
        fn = [f"p{i}_fresh{k:02d}" for k in range(1, fills + 1)]
        rn = [f"p{i}_reused{k:02d}" for k in range(1, fills + 1)]
        fa, ra = _angles(res, fn), _angles(res, rn)
        fresh_groups.append(fa)
        row = point_table(fa, ra)
        row.update(point=f"p{i}", coded=x.tolist(), fresh=fa, reused=ra,
                   actual={f.parameter: float(f.to_actual(c)) for f, c in zip(fs, x)},
                   cpu_fresh_s=_median_cpu(res, fn), cpu_reused_s=_median_cpu(res, rn),
                   fill_sim_fresh_s=_median_key(res, fn, "fill_sim_s"),
                   fill_sim_reused_s=_median_key(res, rn, "fill_sim_s"))
        rows.append(row)
    fill_sd = pooled_sd(fresh_groups)
    v = verdict(rows, fill_sd)
    centre_angles = fresh_groups[0]
    rec = {"fidelity": fidelity, "fills": fills, "factors": str(spec.path), "points": rows,
           "centre": {"actual": {f.parameter: float(f.to_actual(0.0)) for f in fs}, "angles": centre_angles,
                      "cpu_s": _median_cpu(res, [n for n, _ in src])},
           "fill_sd_pooled_deg": fill_sd, "verdict": v, "criterion_met": v["criterion_met"] if v else None,
           "failed": failed, "wall_time_s": time.time() - t0}
    _write(out, rec, fs)
    return rec


def _median_cpu(res, names):
    return _median_key(res, names, "cpu_time_s")


def _median_key(res, names, key):
    v = [res[n].result.get(key) for n in names if res.get(n) is not None and res[n].ok]
    v = [x for x in v if isinstance(x, (int, float))]
    return statistics.median(v) if v else None


def _plot(path, rows, fill_sd):
    from seeddem.reports.plots import plt, save_png
    fig, ax = plt.subplots(figsize=(5.8, 3.6))
    for i, r in enumerate(rows):
        for dx, side, mk in ((-0.12, "fresh", "o"), (0.12, "reused", "s")):
            a = r[side]
            if a:
                ax.plot([i + dx] * len(a), a, mk, mfc="none", color="C0" if side == "fresh" else "C1", ms=5)
            if r[f"{side}_mean"] is not None:
                ax.errorbar(i + dx, r[f"{side}_mean"], yerr=r[f"{side}_sd"] or 0, fmt=mk, capsize=3,
                            color="C0" if side == "fresh" else "C1",
                            label=f"{side} fills, mean ± sd" if i == 0 else None)
    ax.set_xticks(range(len(rows)))
    ax.set_xticklabels([r["point"] for r in rows])
    ax.set_ylabel("repose angle (deg)")
    t = "Fill reuse: each point's fresh fills against fills reused from the centre"
    if fill_sd is not None:
        t += f" (fill sd {fill_sd:.2f}°)"
    ax.set_title(t, fontsize=8)
    ax.legend(fontsize=7)
    return save_png(fig, path)


def _fmt(v, f="{:.2f}"):
    return "–" if v is None else f.format(v)


def _write(out, rec, fs):
    rows, sd = rec["points"], rec["fill_sd_pooled_deg"]
    head = ["Point"] + [f"{f.symbol}: {f.parameter}" for f in fs] + [
        "Fresh angles (deg)", "Fresh mean (deg)", "Fresh sd (deg)", "Reused angles (deg)", "Reused mean (deg)",
        "Reused sd (deg)", "Reused - fresh (deg)", "se (deg)", "|diff| < fill sd", "CPU fresh (s)",
        "CPU reused (s)", "Fill settling fresh (s simulated)", "Fill settling reused (s simulated)"]
    trows = []            # numbers stay numbers (the CSV keeps them; write_table formats the markdown)
    for r in rows:
        trows.append([r["point"]] + [r["actual"][f.parameter] for f in fs] + [
            ", ".join(f"{a:.2f}" for a in r["fresh"]), r["fresh_mean"], r["fresh_sd"],
            ", ".join(f"{a:.2f}" for a in r["reused"]), r["reused_mean"], r["reused_sd"], r["diff"], r["diff_se"],
            "" if r["diff"] is None or sd is None else ("yes" if abs(r["diff"]) < sd else "no"),
            r["cpu_fresh_s"], r["cpu_reused_s"], r["fill_sim_fresh_s"], r["fill_sim_reused_s"]])
    tables.write_table(out / "fill_reuse", head, trows,
                       f"Fill reuse (tier {rec['fidelity']}, {rec['fills']} fresh and {rec['fills']} reused fills "
                       "per point)", note="Reused: the point's contact parameters on a fill settled at the centre "
                                          "of the box, re-settled before the lift.")
    png = _plot(out / "fill_reuse.png", rows, sd)
    rec["files"] = [str(p) for p in (out / "fill_reuse.csv", out / "fill_reuse.md", png) if p]
    atomic_write_json(out / "fill_reuse.json", _jsonable(rec))
    done = [r for r in rows if r["complete"]]
    cpu_f = [r["cpu_fresh_s"] for r in done if r["cpu_fresh_s"]]
    cpu_r = [r["cpu_reused_s"] for r in done if r["cpu_reused_s"]]
    lines = [f"# Fill reuse (tier `{rec['fidelity']}`)", "",
             f"Centre of the box (source fills): " + ", ".join(f"{k} {v:.4g}" for k, v in rec["centre"]["actual"].items())
             + f"; its fresh angles {', '.join(f'{a:.2f}' for a in rec['centre']['angles'])}°.", "",
             f"Pooled fill-to-fill sd of the fresh runs: **{_fmt(sd)}°**.", ""]
    v = rec["verdict"]
    if v is None:
        lines.append("Not decided: no point has two done runs on both sides.")
    else:
        worst = max(done, key=lambda r: abs(r["diff"]))
        lines.append(f"**Mean change by reuse over the {v['n_points']} points: {v['mean_change_deg']:+.2f} ± "
                     f"{v['mean_change_se_deg']:.2f}° (se), "
                     + ("within" if v["criterion_met"] else "NOT within") + f" the fill sd {sd:.2f}°**"
                     + (" and significant (> 2 se)." if v["mean_change_significant"] else
                        ", not significant (within 2 se)."))
        lines.append(f"Per point: {v['points_within_fill_sd']} of {v['n_points']} within one fill sd; the largest "
                     f"{worst['diff']:+.2f} ± {worst['diff_se']:.2f}° ({worst['point']}); "
                     + ("at least one point's difference is significant (> 2 se)." if v["any_point_significant"]
                        else "no point's difference is significant (all within 2 se)."))
    if cpu_f and cpu_r:
        lines.append(f"CPU per run: fresh {statistics.median(cpu_f):.1f} s, reused {statistics.median(cpu_r):.1f} s "
                     f"(medians over the points; x {statistics.median(cpu_r) / statistics.median(cpu_f):.2f}).")
    if rec["failed"]:
        lines.append("Failed runs (left out): " + "; ".join(f"{n}: {w}" for n, w in rec["failed"]) + ".")
    lines += ["", "Files: `fill_reuse.csv/.md`, `fill_reuse.png`, `fill_reuse.json`."]
    atomic_write_text(out / "summary.md", "\n".join(lines) + "\n")


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m seeddem.calibration.fill_reuse", description=__doc__.split("\n\n")[0])
    ap.add_argument("--fidelity", default="smoke", choices=TIERS)
    ap.add_argument("--fills", type=int, default=FILLS)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--factors", default=str(FACTORS))
    ap.add_argument("--out", default=None)
    ap.add_argument("--timeout", type=float, default=None)
    ap.add_argument("--set", action="append", metavar="NAME=VALUE")
    a = ap.parse_args(argv)
    try:
        rec = study(a.out, a.fidelity, a.fills, a.jobs, a.factors, parse_set(a.set), a.timeout)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"fill-reuse: pooled fill sd {_fmt(rec['fill_sd_pooled_deg'])} deg; mean change criterion "
          f"{'met' if rec['criterion_met'] else 'NOT met' if rec['criterion_met'] is False else 'undecided'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
