"""Fidelity against cost of the cylinder lift, and the lift's scaling (issue 8): `make fidelity-cost`.

    python -m seeddem.lift.fidelity_cost [--sweeps spheres,modulus,dt,lift_speed,seeds] [--base quick]
        [--fills 3] [--jobs J] [--out results/fidelity-cost] [--no-run]

Each sweep varies one setting of the base tier (default `quick`, paper 1's calibrated parameters) over its
levels, 3 random fills per level (seeds 1-3), and reports per level the repose angle (image estimator, mean
+- sd over the fills), the CPU and wall time per run, steps, clump- and sphere-steps per CPU second; the
difference of each level's mean angle from the sweep's *reference* (its finest level: the paper setting
where it is affordable) with its standard error; and, for the seed-count and spheres-per-clump sweeps, the
fitted scaling exponent b of CPU time ~ x^b (least squares in log-log, with its 95 % interval).

Sweeps (base quick: 1000 seeds, paper1_fit4, modulus x 0.01, dt_factor 3, lift 0.05 m/s):

* ``spheres``    template paper1_fit1/2/4/8/16/32 (spheres per clump 1 -> 32): the sphere count a tier
                 needs is the smallest whose angle is within the physical test's sd (0.49 deg) of the next
                 finer ones - chosen by the bulk response, not geometric likeness;
* ``modulus``    modulus_scale 0.003 / 0.01 / 0.03 / 0.1 (the paper tier's);
* ``dt``         dt_factor 5 / 3 / 2 / 1 (1: every contact resolved by >= 30 steps);
* ``lift_speed`` 0.1 / 0.05 / 0.02 m/s (paper 1's 0.02);
* ``seeds``      n_seeds 250 / 500 / 1000 / 2000 / 4000 / 8000 (the paper tier's cone to the brim).

From the ``smoke`` base (250 seeds, modulus x 0.001) the modulus sweep starts at the base's 0.001 and stops at
0.03, and the seed sweep stops at 2000 (``BASE_LEVELS``): every level then costs at most ~10x a base run.

Runs are catalogued (``seeddem.runs.study.run_study``): identical settings are shared between sweeps (the base
level appears in every sweep but runs once), and an interrupted study resumes; the expensive levels
(8000 seeds, 32 spheres, dt_factor 1) are hours each, so the full study spans sessions. A level whose
fills are not all done is reported as missing, never averaged. ``--no-run`` only reports what is done.
Writes ``<out>/<sweep>.csv/.md``, ``<out>/<sweep>.png`` (angle +- sd against the level with the physical band,
CPU time on the second axis), ``scaling.csv/.md``, ``scaling.png``, ``fidelity_cost.json`` and ``summary.md``.
"""
import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from seeddem import PROJECT_ROOT
from seeddem import RESULTS_DIR
from seeddem.papers import paperdata
from seeddem.calibration.common import _jsonable, parse_set
from seeddem.errors import InputError, require_range
from seeddem.io import atomic_write_json, atomic_write_text
from seeddem.lift.fills import PAPER1_CALIBRATED
from seeddem.runs.study import run_study
from seeddem.reports import tables
from seeddem.runs.runner import TIERS

SCRIPT = "cylinder_lift.py"
PHYS_SD = float(paperdata.PHYSICAL_REPOSE_SD_DEG)
PHYS_MEAN = float(paperdata.PHYSICAL_REPOSE_MEAN_DEG)
TPL = "geometry/templates/paper1_fit{}.json"
#: name -> (scene parameter, levels coarse to fine, x value of a level for plots/fits, axis label, log axis)
SWEEPS = {
    "spheres": ("template", [TPL.format(n) for n in (1, 2, 4, 8, 16, 32)],
                lambda v: int(Path(v).stem.split("fit")[1]), "spheres per clump", True),
    "modulus": ("modulus_scale", [0.003, 0.01, 0.03, 0.1], float, "modulus scale (x true shear modulus)", True),
    "dt": ("dt_factor", [5.0, 3.0, 2.0, 1.0], float, "time-step factor (x contact time / 30)", False),
    "lift_speed": ("lift_speed", [0.1, 0.05, 0.02], float, "lift speed (m/s)", False),
    "seeds": ("n_seeds", [250, 500, 1000, 2000, 4000, 8000], int, "seeds in the cone", True),
}
#: levels that differ by base tier: each sweep contains its base's own setting
BASE_LEVELS = {"smoke": {"modulus": [0.001, 0.003, 0.01, 0.03], "seeds": [250, 500, 1000, 2000]}}
SCALING_SWEEPS = ("seeds", "spheres")


def sweep_levels(sweep, base, levels=None):
    """The levels of one sweep: ``levels[sweep]`` if given, else the base tier's own, else the default."""
    if levels and sweep in levels:
        return list(levels[sweep])
    return BASE_LEVELS.get(base, {}).get(sweep, SWEEPS[sweep][1])
FILLS = 3


def parse_levels(sweep, text):
    """``--levels`` text -> the sweep's level values (spheres: counts -> paper1_fit<n> templates)."""
    if sweep not in SWEEPS:
        raise InputError("sweeps", f"unknown sweep {sweep!r}; accepted: {', '.join(SWEEPS)}")
    out = []
    for i, item in enumerate(t.strip() for t in str(text).split(",") if t.strip()):
        integer = sweep in ("seeds", "spheres")
        v = require_range(f"levels[{i}]", item, lo=0, lo_open=True, integer=integer)
        if sweep == "spheres":
            if not (PROJECT_ROOT / TPL.format(v)).exists():
                raise InputError(f"levels[{i}]", f"no template {TPL.format(v)}; accepted: 1, 2, 4, 8, 16, 32")
            v = TPL.format(v)
        out.append(v)
    if not out:
        raise InputError("levels", f"must list at least one level, got {text!r}")
    return out


def level_runs(sweep, base, fills, overrides=None, levels=None):
    """[(run name, params)] of every fill of every level of one sweep."""
    param = SWEEPS[sweep][0]
    runs = []
    for i, v in enumerate(sweep_levels(sweep, base, levels)):
        for k in range(1, fills + 1):
            p = dict(PAPER1_CALIBRATED, **(overrides or {}), fidelity=base, seed=k)
            p[param] = v
            runs.append((f"{sweep}{i + 1:02d}_fill{k:02d}", p))
    return runs


def fit_power_law(x, y):
    """b, its 95 % half-interval and a of y = a x^b by least squares on logs (None when < 2 points)."""
    from scipy import stats as sps
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 2:
        return None
    A = np.column_stack([np.ones_like(x), np.log(x)])
    coef, res, *_ = np.linalg.lstsq(A, np.log(y), rcond=None)
    dof = len(x) - 2
    if dof > 0:
        s2 = float(np.sum((np.log(y) - A @ coef) ** 2)) / dof
        se_b = math.sqrt(s2 * np.linalg.inv(A.T @ A)[1, 1])
        half = float(sps.t.ppf(0.975, dof) * se_b)
    else:
        half = float("nan")
    return {"b": float(coef[1]), "b_ci95": half, "a": float(math.exp(coef[0])), "n": int(len(x))}


def level_table(sweep, results, fills, base="quick", levels=None):
    """One row per level: angle mean/sd over its done fills, costs, status; the reference = finest complete."""
    xval, levels = SWEEPS[sweep][2], sweep_levels(sweep, base, levels)
    rows = []
    for i, v in enumerate(levels):
        rs = [results.get(f"{sweep}{i + 1:02d}_fill{k:02d}") for k in range(1, fills + 1)]
        ok = [r.result for r in rs if r is not None and r.ok]
        failed = [(f"{sweep}{i + 1:02d}_fill{k:02d}", r.reason) for k, r in enumerate(rs, 1)
                  if r is not None and not r.ok]
        row = {"level": v, "x": xval(v), "n_done": len(ok), "n_fills": fills, "failed": failed,
               "complete": len(ok) == fills}
        if ok:
            a = [r["repose_angle_deg"] for r in ok]
            cpu = [r.get("cpu_time_s") or r["wall_time_s"] for r in ok]
            row.update(angle_mean=statistics.fmean(a), angle_sd=statistics.stdev(a) if len(a) > 1 else float("nan"),
                       angles=a, cpu_s=statistics.median(cpu), wall_s=statistics.median(r["wall_time_s"] for r in ok),
                       steps=statistics.median(r["steps"] for r in ok),
                       n_clumps=statistics.median(r["n_seeds_in"] for r in ok),
                       n_spheres_per_seed=ok[0].get("n_spheres_per_seed"))
            row["clump_steps_per_cpu_s"] = row["n_clumps"] * row["steps"] / row["cpu_s"]
            row["sphere_steps_per_cpu_s"] = row["clump_steps_per_cpu_s"] * (row["n_spheres_per_seed"] or 1)
        rows.append(row)
    done = [r for r in rows if r["complete"]]
    ref = done[-1] if done else None
    for r in rows:
        if ref is not None and r.get("angle_mean") is not None and r["complete"]:
            r["minus_ref_deg"] = r["angle_mean"] - ref["angle_mean"]
            se = math.sqrt((r["angle_sd"] ** 2) / r["n_done"] + (ref["angle_sd"] ** 2) / ref["n_done"]) \
                if r is not ref else 0.0
            r["minus_ref_se_deg"] = se
    return rows, ref


def enough_spheres(rows):
    """Smallest sphere count whose mean angle is within the physical sd of every finer complete level."""
    done = [r for r in rows if r["complete"]]
    for i, r in enumerate(done):
        finer = done[i + 1:]
        if finer and all(abs(r["angle_mean"] - f["angle_mean"]) < PHYS_SD for f in finer):
            return r["x"]
    return None


def _plot(path, sweep, rows, ref):
    from seeddem.reports.plots import plt, save_png
    _, _, _, label, logx = SWEEPS[sweep]
    have = [r for r in rows if r.get("angle_mean") is not None]
    if not have:
        return None
    fig, ax = plt.subplots(figsize=(5.6, 3.8))
    x = [r["x"] for r in have]
    ax.errorbar(x, [r["angle_mean"] for r in have], yerr=[0 if math.isnan(r["angle_sd"]) else r["angle_sd"]
                                                             for r in have],
                fmt="o-", capsize=3, label="repose angle, mean ± sd over fills")
    for r in have:
        if not r["complete"]:
            ax.annotate(f"{r['n_done']}/{r['n_fills']} fills", (r["x"], r["angle_mean"]), fontsize=6,
                        xytext=(3, -9), textcoords="offset points")
    if ref is not None:
        ax.axhspan(ref["angle_mean"] - PHYS_SD, ref["angle_mean"] + PHYS_SD, color="g", alpha=0.15,
                   label=f"reference level ± physical sd ({PHYS_SD:g}°)")
    ax.set_xlabel(label)
    ax.set_ylabel("repose angle (deg)")
    if logx:
        ax.set_xscale("log")
    ax2 = ax.twinx()
    ax2.plot(x, [r["cpu_s"] / 60 for r in have], "s--", color="0.4", ms=4, label="CPU per run (min)")
    ax2.set_ylabel("CPU per run (min)")
    if logx:
        ax2.set_yscale("log")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="best")
    ax.set_title(f"Fidelity against cost: {sweep}", fontsize=9)
    return save_png(fig, path)


def _scaling_plot(path, fits, tabs):
    from seeddem.reports.plots import plt, save_png
    have = [s for s in SCALING_SWEEPS if fits.get(s)]
    if not have:
        return None
    fig, axes = plt.subplots(1, len(have), figsize=(4.8 * len(have), 3.6), squeeze=False)
    for ax, s in zip(axes[0], have):
        rows = [r for r in tabs[s] if r.get("cpu_s")]
        x = np.array([r["x"] for r in rows], float)
        y = np.array([r["cpu_s"] for r in rows], float)
        ax.loglog(x, y, "o", label="median CPU per run")
        f = fits[s]
        xx = np.geomspace(x.min(), x.max(), 50)
        ax.loglog(xx, f["a"] * xx ** f["b"], "-", label=f"∝ x^{f['b']:.2f}")
        ax.set_xlabel(SWEEPS[s][3])
        ax.set_ylabel("CPU per run (s)")
        ax.legend(fontsize=7)
    fig.suptitle("Cost of a settled-pile lift", fontsize=9)
    return save_png(fig, path)


def study(out=None, sweeps=tuple(SWEEPS), base="quick", fills=FILLS, jobs=1, overrides=None, run=True,
          log=sys.stderr, run_study_fn=run_study, levels=None, cost_only=False):
    """``levels``: {sweep: [values]} instead of the tier's levels; ``cost_only``: the scaling of the cost,
    where one fill per level is enough (CPU time varies little between fills; the angle's sd is not asked)."""
    t0 = time.time()
    out = Path(out or RESULTS_DIR / "fidelity-cost")
    out.mkdir(parents=True, exist_ok=True)
    for s in list(sweeps) + list(levels or {}):
        if s not in SWEEPS:
            raise InputError("sweeps", f"unknown sweep {s!r}; accepted: {', '.join(SWEEPS)}")
    if fills < (1 if cost_only else 2):
        raise InputError("fills", f"must be an integer in [{1 if cost_only else 2}, inf] (an sd needs two fills; "
                                  f"cost_only takes one), got {fills}")
    tabs, refs, fits, files = {}, {}, {}, []
    for s in sweeps:
        runs = level_runs(s, base, fills, overrides, levels)
        if run:
            if log:
                print(f"fidelity-cost: sweep {s}, {len(runs)} runs at base tier {base}", file=log, flush=True)
            results = run_study_fn(SCRIPT, runs, out / s, jobs=jobs, log=log)
        else:
            results = _done_only(runs, out / s)
        rows, ref = level_table(s, results, fills, base, levels)
        tabs[s], refs[s] = rows, ref
        head = ["Level", "x", "Fills done", "Angle mean (deg)", "sd (deg)", "Minus reference (deg)", "se (deg)",
                "CPU per run (s)", "Wall per run (s)", "Steps", "Clump-steps per CPU s", "Sphere-steps per CPU s",
                "Failed"]
        trows = [[str(r["level"]), r["x"], f"{r['n_done']}/{r['n_fills']}", r.get("angle_mean", ""),
                  r.get("angle_sd", ""), r.get("minus_ref_deg", ""), r.get("minus_ref_se_deg", ""),
                  r.get("cpu_s", ""), r.get("wall_s", ""), r.get("steps", ""), r.get("clump_steps_per_cpu_s", ""),
                  r.get("sphere_steps_per_cpu_s", ""), "; ".join(f"{n}: {w}" for n, w in r["failed"])]
                 for r in rows]
        ref_note = (f"Reference: the finest complete level, {ref['level']}" if ref else "No level complete yet")
        tables.write_table(out / s, head, trows, f"Fidelity against cost: {s} (base tier {base}, {fills} fills "
                                                 "per level)", note=ref_note + ".")
        files.append(_plot(out / f"{s}.png", s, rows, ref))
        if s in SCALING_SWEEPS:
            pts = [(r["x"], r["cpu_s"]) for r in rows if r["complete"] or (cost_only and r.get("cpu_s"))]
            fits[s] = fit_power_law(*zip(*pts)) if len(pts) >= 2 else None
    srows = [[s, f["n"], f["b"], f["b_ci95"], f["a"]] for s, f in fits.items() if f]
    tables.write_table(out / "scaling", ["Sweep", "Levels", "Exponent b (CPU ~ x^b)", "95 % half-interval", "a (s)"],
                       srows, "Cost of a settled-pile lift: CPU time per run against seeds and spheres per clump")
    files.append(_scaling_plot(out / "scaling.png", fits, tabs))
    rec = {"base": base, "fills": fills, "cost_only": bool(cost_only), "sweeps": {s: tabs[s] for s in sweeps},
           "scaling": fits,
           "enough_spheres": enough_spheres(tabs["spheres"]) if "spheres" in tabs else None,
           "wall_time_s": time.time() - t0, "files": [str(f) for f in files if f]}
    atomic_write_json(out / "fidelity_cost.json", _jsonable(rec))
    atomic_write_text(out / "summary.md", _summary(rec, tabs, refs, fits))
    return rec


def _done_only(runs, study_dir):
    """Results of the runs already done (catalogue lookup, nothing run): {name: RunResult}."""
    from seeddem.runs.study import prepare_runs, _reuse
    from seeddem.runs import catalogue as catmod
    cat = catmod.Catalogue(None)
    out = {}
    for r in prepare_runs(SCRIPT, runs, study_dir):
        hit = _reuse(cat, r)
        if hit is not None:
            out[r.name] = hit
    return out


def _summary(rec, tabs, refs, fits):
    lines = [f"# Fidelity against cost of the cylinder lift (base tier `{rec['base']}`, {rec['fills']} fills per level)",
             "", f"Physical test: {PHYS_MEAN:g} ± {PHYS_SD:g}°. A level is only averaged when all its fills are done.", ""]
    for s, rows in tabs.items():
        ref = refs[s]
        lines.append(f"## {s}: {SWEEPS[s][3]}")
        lines.append("")
        lines.append("| level | fills | angle (deg) | minus reference (deg) | CPU per run (min) |")
        lines.append("|---|---|---|---|---|")
        for r in rows:
            ang = f"{r['angle_mean']:.2f} ± {r['angle_sd']:.2f}" if r.get("angle_mean") is not None and \
                not math.isnan(r.get("angle_sd", float("nan"))) else (f"{r['angle_mean']:.2f}" if r.get("angle_mean")
                                                                       is not None else "–")
            mr = f"{r['minus_ref_deg']:+.2f} ± {r['minus_ref_se_deg']:.2f}" if "minus_ref_deg" in r else "–"
            cpu = f"{r['cpu_s'] / 60:.1f}" if r.get("cpu_s") else "–"
            lines.append(f"| {r['x']} | {r['n_done']}/{r['n_fills']} | {ang} | {mr} | {cpu} |")
        lines.append("")
        lines.append(f"Reference: {ref['x']}." if ref else "No level complete yet.")
        if s in fits and fits[s]:
            f = fits[s]
            lines.append(f"CPU per run ∝ x^{f['b']:.2f} ± {f['b_ci95']:.2f} (95 %, {f['n']} levels).")
        lines.append("")
    if "spheres" in tabs:
        e = rec["enough_spheres"]
        lines.append("Spheres per clump by the bulk response: "
                     + (f"**{e}** is the smallest count within the physical sd of every finer complete level."
                        if e else "not decided yet (too few complete levels, or no count within 0.49° of the finer ones)."))
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m seeddem.lift.fidelity_cost", description=__doc__.split("\n\n")[0])
    ap.add_argument("--sweeps", default=",".join(SWEEPS))
    ap.add_argument("--base", default="quick", choices=TIERS)
    ap.add_argument("--fills", type=int, default=FILLS)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", default=None)
    ap.add_argument("--no-run", action="store_true", help="only report the runs already done")
    ap.add_argument("--set", action="append", metavar="NAME=VALUE")
    ap.add_argument("--levels", default=None, help="levels of the one sweep given, e.g. 4000,8000 (seeds) or 8,16 "
                                                  "(spheres per clump)")
    ap.add_argument("--cost-only", action="store_true", help="the cost's scaling only: one fill per level allowed")
    a = ap.parse_args(argv)
    try:
        sweeps = [s.strip() for s in a.sweeps.split(",") if s.strip()]
        levels = None
        if a.levels is not None:
            if len(sweeps) != 1:
                raise InputError("levels", f"go with exactly one sweep, got sweeps {sweeps}")
            levels = {sweeps[0]: parse_levels(sweeps[0], a.levels)}
        rec = study(a.out, sweeps, a.base, a.fills, a.jobs, parse_set(a.set), run=not a.no_run, levels=levels,
                    cost_only=a.cost_only)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"fidelity-cost: {len(rec['sweeps'])} sweep(s) -> {a.out or RESULTS_DIR / 'fidelity-cost'}/summary.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
