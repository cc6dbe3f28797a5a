"""Paper 2's fluted-wheel metering studies in YADE: `make metering-l4 | metering-supplementary | metering-speed |
metering`.

    python -m seeddem.metering.study l4|supplementary|speed|all [--fidelity smoke|quick|paper] [--source sim|paper|runs.csv]
        [--jobs J] [--out DIR] [--set name=value ...] [--timeout S] [--allow-missing]
    python -m seeddem.metering.study one [--fidelity quick] [--set groove_radius=0.003 ...] [--out DIR]

* ``l4``            the L4(2^3) orthogonal test of Table 7 (24.25 / 55.67 r/min, r_w 2 / 3 mm, z_w 16 / 20):
                    range analysis (K, k, R, factor order, optimal combination), against Table 8;
* ``supplementary`` r_w 3 mm, z_w 16 and 20 at 24.25, 38.17, 55.67 r/min (Table 9): line fits, against Table 9;
* ``speed``         the speed sweep at the optimum (r_w 3 mm, z_w 20; designs/metering_speed.toml): linear fit,
                    its R, the speed for 3.79 g/s, and our rate / paper rate at Table 9's speeds;
* ``all``           the three, into results/metering/<tier>/{l4,supplementary,speed}/.

Every study writes ``results/metering-<study>/<tier>/`` (``--out``; ``.../paper/`` for ``--source paper``): per-run YADE results ``runs/<run>/`` (with a PNG
snapshot of the device in operation), ``runs.csv`` (factors in SI, rate, sd, CV, seeds per groove, mass
balance, status), the design-of-experiments analysis of ``seeddem.papers.study`` (range analysis or line
fits, CSV + markdown), ``comparison.{csv,md}`` (our rate / paper 2's rate), ``rate_vs_speed.png`` with paper
2's values overlaid, and ``summary.md``. ``--source paper`` analyses paper 2's own tables (seconds) and
``--source runs.csv`` a run table of one's own, without simulating. Runs already done with the same
parameters are reused (seeddem.runs.study), so an interrupted study resumes.
"""
import argparse
import csv
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from seeddem import PROJECT_ROOT
from seeddem import RESULTS_DIR
from seeddem import YADE_SCRIPTS
from seeddem.stats import doe
from seeddem.reports import plots
from seeddem import stats
from seeddem.papers import study as study_paper
from seeddem.reports import tables
from seeddem.calibration.common import parse_set
from seeddem.papers import paperdata as P
from seeddem.errors import InputError
from seeddem.stats.factors import load_factor_file
from seeddem.io import atomic_savefig, atomic_write_json, atomic_write_text
from seeddem.runs.runner import TIERS
from seeddem.runs.study import done_results, run_study

if str(YADE_SCRIPTS) not in sys.path:
    sys.path.insert(0, str(YADE_SCRIPTS))
import fluted_device as FD  # noqa: E402

SCRIPT = "fluted_wheel.py"
STUDIES = {"l4": "metering-l4", "supplementary": "metering-supplementary", "speed": "metering-speed"}
RESPONSE = "metering_rate_g_s"
TARGET = P.P2_TARGET_RATE_G_S
#: per-run wall-clock limit by tier (s); the CPU is shared, so generous
TIMEOUT_S = {"smoke": 1200.0, "quick": 3 * 3600.0, "paper": None}
SEED_BASE = {"l4": 5001, "supplementary": 6001, "speed": 7001, "one": 8001}
REPLICATE_SEED_STEP = 100          # replicate r of design run i: seed SEED_BASE + 100 (r - 1) + i
RESULT_COLUMNS = ("metering_rate_g_s", "seeds_per_s", "seed_mass_mg", "rate_sd_g_s", "rate_cv", "groove_period_cv",
                  "seeds_per_groove", "bed_layers_min",
                  "groove_fill_fraction", "startup_s", "window_s", "n_in", "n_in_device", "n_counted", "n_lost",
                  "mass_balance_closes", "n_brush_passes_window", "n_counted_after_brush_pass", "n_in_box_end",
                  "steps", "steps_per_s", "wall_time_s", "cpu_time_s", "status", "reason")


def _log(log, text):
    if log:
        print(text, file=log, flush=True)


# ---------------------------------------------------------------------------------------------- runs

def design_runs(study, fidelity, overrides=None, replicates=None):
    """(spec, [(name, params)]) of a study's factor file: factors + [fixed] + overrides + tier + seed;
    ``replicates`` (1 to the file's): the first replicates only (the same runs, fewer of them)."""
    spec = load_factor_file(PROJECT_ROOT / "designs" / study_paper.EXPERIMENTS[STUDIES[study]])
    if replicates is not None and not 1 <= int(replicates) <= spec.replicates:
        raise InputError("replicates", f"must be an integer in [1, {spec.replicates}] (the design file's), "
                                       f"got {replicates!r}")
    d = doe.build_design(spec)
    varied = {f.parameter for f in spec.real_factors}
    for k in overrides or {}:
        if k in varied:
            raise InputError(f"set.{k}", f"is a factor of the {spec.name} design; it cannot also be fixed")
        if k in ("seed", "description", "output", "fidelity"):
            raise InputError(f"set.{k}", "is set per run by the study (use --fidelity for the tier)")
    runs = []
    # replicate 1 keeps the unreplicated names and seeds, so adding replicates reuses the runs already done
    for rep in range(1, int(replicates or spec.replicates) + 1):
        for i, (lab, row) in enumerate(zip(d.labels, d.actual)):
            p = dict(spec.fixed)
            p.update(overrides or {})
            for f, v in zip(spec.factors, row):
                p[f.parameter] = int(round(v)) if f.kind == "integer" else float(v)
            p["fidelity"] = fidelity
            p["seed"] = SEED_BASE[study] + REPLICATE_SEED_STEP * (rep - 1) + i
            runs.append((lab if rep == 1 else f"{lab}r{rep}", p))
    return spec, runs


def replicate_means(points):
    """[(x, y)] -> sorted [(x, mean y, n, sd y)] over the points sharing an x (the replicate fills of a
    setting); sd 0 for a single fill."""
    groups = {}
    for x, y in points:
        groups.setdefault(round(float(x), 9), []).append(float(y))
    return [(x, float(np.mean(ys)), len(ys), float(np.std(ys, ddof=1)) if len(ys) > 1 else 0.0)
            for x, ys in sorted(groups.items())]


def line_through_means(points):
    """[(x, y)] -> (replicate_means, the least-squares line through the per-x means, as paper 2 fits its speed
    sweep); the line is None below two distinct x."""
    means = replicate_means(points)
    fit = stats.linear_fit([m[0] for m in means], [m[1] for m in means]) if len(means) >= 2 else None
    return means, fit


def snapshot_png(result, path):
    """Side view (x-z) of the device in operation from the scene's mid-window snapshot (seed spheres,
    coloured by depth y) with the device outline (wheel turned to the snapshot angle)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle, Polygon
    S = np.loadtxt(result["snapshot_csv"], delimiter=",", skiprows=1, ndmin=2)
    d = FD.check(result["device"])
    L = FD.layout(d)
    mm = 1e3
    fig, ax = plt.subplots(figsize=(5.2, 6.0))
    a = result.get("snapshot_wheel_angle_rad", 0.0)
    c, s = math.cos(a), math.sin(a)
    # rotation about +y by angle a: x' = x cos a + z sin a, z' = -x sin a + z cos a
    wp = [(mm * (x * c + z * s), mm * (-x * s + z * c)) for x, z in FD.wheel_profile(d)]
    ax.add_patch(Polygon(wp, closed=True, fc="#e8c88a", ec="#8a6a2a", lw=0.8, zorder=1))
    ax.add_patch(Polygon([(mm * x, mm * z) for x, z in L["brush"]], closed=True, fc="#4a5acf", ec="k", lw=0.6,
                         zorder=3, label="brush"))
    walls = [[(L["left_x"], 0.0), (L["left_x"], L["box_top_z"])],
             [(L["box_right_x"], L["box_top_z"]), (L["box_right_x"], L["brush_outer_z"])],
             [(L["roof_left_x"], L["roof_z"]), (L["casing_x"], L["roof_z"]), (L["casing_x"], L["outlet_z"])]]
    for w in walls:
        ax.plot([mm * p[0] for p in w], [mm * p[1] for p in w], "k-", lw=1.5, zorder=4)
    ax.axhline(mm * L["monitor_z"], color="r", ls="--", lw=1, label="monitoring plane")
    if len(S):
        order = np.argsort(S[:, 1])
        pc = PatchCollection([Circle((mm * S[i, 0], mm * S[i, 2]), mm * S[i, 3]) for i in order],
                             cmap="viridis", alpha=0.85, zorder=2, lw=0.2, ec="k")
        pc.set_array(mm * S[order, 1])
        ax.add_collection(pc)
        fig.colorbar(pc, ax=ax, shrink=0.6, label="y (mm, along the axis)")
    ax.set_xlim(mm * L["x_min"] - 8, mm * L["x_max"] + 8)
    ax.set_ylim(mm * L["monitor_z"] - 5, mm * L["box_top_z"] + 5)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("z (mm)")
    prm = result.get("params", {})
    ax.set_title(f"r_w {mm * d['groove_radius']:g} mm, z_w {d['groove_count']}, "
                 f"{prm.get('wheel_speed_rpm', float('nan')):g} r/min, t = {result.get('window_start_s', 0):.2f}+ s\n"
                 f"rate {result.get(RESPONSE, float('nan')):.3f} g/s, CV {result.get('rate_cv') or float('nan'):.2f}",
                 fontsize=9)
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
    return path


def bed_solid_fraction(result):
    """Solid fraction of the seed bed in the box at the mid-window snapshot: seeds (clump centres, each the mesh
    volume) in a slab 3-12 mm above the wheel top, from x = 5 mm to 4 mm before the box's right wall (the pile
    against the brush), over the working length. Compare with ``groove_fill_fraction``."""
    S = np.loadtxt(result["snapshot_csv"], delimiter=",", skiprows=1, ndmin=2)
    d = FD.check(result["device"])
    L = FD.layout(d)
    R = L["R"]
    z0, z1, x0, x1 = R + 0.003, R + 0.012, 0.005, L["box_right_x"] - 0.004
    ids = np.unique(S[:, 4])
    C = np.array([S[S[:, 4] == i, :3].mean(axis=0) for i in ids])
    sel = (C[:, 2] > z0) & (C[:, 2] < z1) & (C[:, 0] > x0) & (C[:, 0] < x1)
    v_seed = result["seed_mass_kg"] / result["params"]["density_seed"]
    return float(sel.sum() * v_seed / ((z1 - z0) * (x1 - x0) * 2 * L["y_half"]))


def _snapshots(results):
    for r in results.values():
        if not r.ok or not r.result.get("snapshot_csv"):
            continue
        png = Path(r.workdir) / "snapshot.png"
        if png.exists() and png.stat().st_mtime >= (Path(r.workdir) / "result.json").stat().st_mtime:
            continue
        try:
            snapshot_png(r.result, png)
        except (OSError, ValueError, KeyError):
            pass                      # a picture is a convenience, never a reason to fail a study


def write_runs_csv(out, spec, runs, results):
    head = ["description", "seed"] + [f.column for f in spec.factors] + list(RESULT_COLUMNS)
    rows = []
    for name, p in runs:
        r = results[name]
        res = r.result or {}
        row = [name, p["seed"]] + [p[f.parameter] for f in spec.factors]
        for c in RESULT_COLUMNS:
            if c == "status":
                row.append(r.status)
            elif c == "reason":
                row.append(r.reason)
            elif c == "wall_time_s":
                row.append(round(float(res.get("wall_time_s", r.wall_time_s) or 0.0), 1))
            elif c == "seed_mass_mg":
                row.append(1e6 * res["seed_mass_kg"] if res.get("seed_mass_kg") else "")
            else:
                v = res.get(c)
                row.append("" if v is None else v)
        rows.append(row)
    atomic_write_text(Path(out) / "runs.csv", tables.csv_text(head, rows))
    return Path(out) / "runs.csv", head, rows


# ---------------------------------------------------------------------------------------------- paper

def paper_rate(speed, radius_m, count):
    """Paper 2's EDEM rate (g/s) for a setting, from Table 9 or Table 8 (None when not published)."""
    r_mm = round(1e3 * radius_m, 6)
    for s, rate in zip(P.P2_TABLE9_SPEED_RPM, P.P2_TABLE9_RATE_G_S.get(int(count), ())):
        if abs(s - speed) < 1e-6 and abs(r_mm - 3.0) < 1e-6:
            return rate, "Table 9"
    for lv, rate in zip(P.P2_TABLE8_LEVELS, P.P2_TABLE8_RATE_G_S):
        vals = [f[2] if L_ == 1 else f[3] for f, L_ in zip(P.P2_TABLE7_FACTORS, lv)]
        if abs(vals[0] - speed) < 1e-6 and abs(vals[1] - r_mm) < 1e-6 and int(vals[2]) == int(count):
            return rate, "Table 8"
    return None, ""


def _bed(r):
    if not r.ok or not r.result.get("snapshot_csv"):
        return ""
    try:
        return bed_solid_fraction(r.result)
    except (OSError, ValueError, KeyError):
        return ""


COMPARISON_COLUMNS = ("Run", "Speed (r/min)", "r_w (mm)", "z_w", "Ours (g/s)", "Ours (seeds/s)", "Seed mass (mg)",
                      "Paper 2 (g/s)", "Source", "Ours / paper",
                      "Seeds per groove", "Groove fill (mass / (rho V_groove))", "Bed solid fraction in the box",
                      "Paper 2's implied groove fill")


def comparison(out, runs, results):
    """Our rate / paper 2's rate wherever the paper printed one (Table 9 first, then Table 8)."""
    rows = []
    for name, p in runs:
        r = results[name]
        ref, src = paper_rate(p.get("wheel_speed_rpm", 47.85), p.get("groove_radius", 0.003),
                              p.get("groove_count", 20))
        if ref is None:
            continue
        ours = r.result.get(RESPONSE) if r.ok else None
        # the count and the mass told apart: seeds/s, and the seed mass that turns it into g/s
        sps = r.result.get("seeds_per_s", "") if r.ok else ""
        mg = 1e6 * r.result["seed_mass_kg"] if r.ok and r.result.get("seed_mass_kg") else ""
        rows.append([name, p.get("wheel_speed_rpm", 47.85), 1e3 * p.get("groove_radius", 0.003),
                     p.get("groove_count", 20), ours if ours is not None else "", sps, mg, ref, src,
                     (ours / ref) if ours is not None else "", r.result.get("seeds_per_groove", "") if r.ok else "",
                     r.result.get("groove_fill_fraction", "") if r.ok else "", _bed(r),
                     ref / (p.get("wheel_speed_rpm", 47.85) / 60.0) / (1e3 * p.get("density_seed", 1083.0) *
                                                                     FD.groove_volume_per_rev(FD.check(p)))])
    tables.write_table(Path(out) / "comparison", COMPARISON_COLUMNS, rows, "Our metering rate against paper 2 (EDEM)",
                       formats={j: (lambda v: v if isinstance(v, str) else f"{v:.4g}") for j in (1, 4, 5, 6, 7, 9, 10, 11, 12, 13)})
    return rows


def rate_plot(out, runs, results, spec, fit=None):
    """Rate against speed: our runs (one series per groove setting, line fits where >= 2 speeds) and paper
    2's printed values (Table 9 lines, Table 8 points, the 3.79 g/s target at 47.85 r/min)."""
    groups = {}
    for name, p in runs:
        r = results[name]
        if not r.ok:
            continue
        key = f"ours r_w {1e3 * p.get('groove_radius', 0.003):g} mm, z_w {p.get('groove_count', 20)}"
        groups.setdefault(key, ([], []))
        groups[key][0].append(p.get("wheel_speed_rpm", 47.85))
        groups[key][1].append(r.result[RESPONSE])
    series = {}
    for k, (x, y) in groups.items():
        if len(set(x)) < len(x):              # replicate fills: each fill, then their means (sd bars) and the line
            xm, ym, _, sd = zip(*replicate_means(zip(x, y)))
            series[f"{k}, each fill"] = (x, y, None)
            series[f"{k}, mean ± sd of the fills"] = (xm, ym, stats.linear_fit(xm, ym) if len(xm) >= 2 else None, sd)
        else:
            series[k] = (x, y, stats.linear_fit(x, y) if len(set(x)) >= 2 else None)
    for z in (16, 20):
        x, y = P.P2_TABLE9_SPEED_RPM, P.P2_TABLE9_RATE_G_S[z]
        series[f"paper 2 Table 9, r_w 3 mm, z_w {z}"] = (x, y, stats.linear_fit(x, y))
    x8 = [P.P2_TABLE7_FACTORS[0][2] if lv[0] == 1 else P.P2_TABLE7_FACTORS[0][3] for lv in P.P2_TABLE8_LEVELS]
    series["paper 2 Table 8 (L4 runs)"] = (x8, P.P2_TABLE8_RATE_G_S, None)
    series["paper 2: 3.79 g/s at 47.85 r/min"] = ([P.P2_TARGET_SPEED_RPM], [TARGET], None)
    x_t = float(stats.inverse_linear(fit, TARGET)) if fit is not None and fit.slope > 0 else None
    if x_t is not None and not 0 < x_t <= 1.25 * max(P.P2_TABLE9_SPEED_RPM):
        x_t = None                           # far outside the tested speeds: stated in summary.md, not drawn
    return plots.rate_vs_speed_plot(Path(out) / "rate_vs_speed.png", series, TARGET, x_t,
                                    xlabel="wheel speed (r/min)", ylabel="metering rate (g/s)")


# ---------------------------------------------------------------------------------------------- checks

def _trend_lines(runs, results):
    """Does the rate increase with groove radius and with groove number (pairs that differ in one factor)?"""
    done = {n: (p, results[n].result[RESPONSE]) for n, p in runs if results[n].ok}
    lines = []
    for fac, label in (("groove_radius", "groove radius"), ("groove_count", "groove number")):
        pairs = []
        names = list(done)
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                pa, ya = done[a]
                pb, yb = done[b]
                others = [k for k in ("wheel_speed_rpm", "groove_radius", "groove_count") if k != fac]
                if all(abs(float(pa.get(k, 0)) - float(pb.get(k, 0))) < 1e-12 for k in others) and \
                        pa.get(fac) != pb.get(fac):
                    lo, hi = (ya, yb) if pa[fac] < pb[fac] else (yb, ya)
                    pairs.append(hi > lo)
        if pairs:
            lines.append(f"Rate increases with {label}: {sum(pairs)} of {len(pairs)} one-factor pairs"
                         + (" (all)." if all(pairs) else "."))
    # L4: no pair differs in only one factor; compare level means instead
    return lines


def _balance_lines(runs, results):
    ok = [results[n] for n, _ in runs if results[n].ok]
    if not ok:
        return []
    closes = sum(1 for r in ok if r.result.get("mass_balance_closes"))
    lost = sum(int(r.result.get("n_lost", 0)) for r in ok)
    cv = [r.result.get("rate_cv") for r in ok if r.result.get("rate_cv") is not None]
    gcv = [r.result.get("groove_period_cv") for r in ok if r.result.get("groove_period_cv") is not None]
    out = [f"Mass balance (seeds put in = in the device + counted + lost, integer counts) closes in {closes} of "
           f"{len(ok)} runs; seeds lost: {lost}."]
    if cv:
        out.append(f"CV of the rate over sub-windows: {min(cv):.3f}-{max(cv):.3f} (median {np.median(cv):.3f}); "
                   f"over single groove periods (pulsation): "
                   + (f"{min(gcv):.3f}-{max(gcv):.3f}." if gcv else "n/a."))
    return out


# ---------------------------------------------------------------------------------------------- studies

def _run_study(runs, out, jobs, timeout, log):
    """seeddem.runs.study.run_study (resumable), with one line per finished run of our own."""
    t0 = time.time()
    try:
        results = run_study(SCRIPT, runs, out, jobs=jobs, timeout=timeout, log=log)
    except AttributeError:                  # the study runner's progress printer (not the runs) failed
        results = run_study(SCRIPT, runs, out, jobs=jobs, timeout=timeout, log=None)
    for name, r in results.items():
        _log(log, f"  {name}: " + (f"{r.result[RESPONSE]:.4f} g/s, CV {r.result.get('rate_cv')}, balance "
                                   f"{'closes' if r.result.get('mass_balance_closes') else 'OPEN'}"
                                   if r.ok else f"FAILED ({r.reason})"))
    _log(log, f"  ({len(runs)} runs, {time.time() - t0:.0f} s)")
    return results


def _analysis_body(summary_path):
    return Path(summary_path).read_text().splitlines()[1:]


def speed_fit_lines(fit, points, means, replicates):
    """Summary lines of the speed sweep: the line through the per-speed means (the paper's R is over its
    speeds), the line through every run, and with replicates the lack-of-fit test against their scatter."""
    xt = float(stats.inverse_linear(fit, TARGET)) if fit.slope != 0 else float("nan")
    xs = [m[0] for m in means]
    lo, hi = min(m[2] for m in means), max(m[2] for m in means)
    done = f"{lo}" if lo == hi else f"{lo}-{hi}"
    over = f"{fit.n} speeds" if replicates == 1 else \
        f"the means of {fit.n} speeds ({done} of {replicates} replicate fills done each)"
    lines = [f"Linear fit over {over}: rate = {fit.slope:.5f}·n {fit.intercept:+.4f} g/s, "
             f"R = {fit.r:.4f} ({'≥' if fit.r >= 0.98 else '<'} 0.98; paper 2: > {P.P2_FIG10_MIN_R:g}); "
             f"{TARGET:g} g/s at {xt:.2f} r/min (paper 2: {P.P2_TARGET_SPEED_RPM:g} r/min)"
             + (" - extrapolated beyond the sweep." if not min(xs) <= xt <= max(xs) else ".")]
    if len(points) > len(means):
        every = stats.linear_fit([a for a, _ in points], [b for _, b in points])
        lines.append(f"Through every run ({every.n} fills): slope {every.slope:.5f} g/s per r/min, R = {every.r:.4f} "
                     f"(lower: a single fill carries its count noise).")
        lof = stats.line_lack_of_fit([a for a, _ in points], [b for _, b in points])
        if lof is not None:
            lines.append(f"Lack of fit of the line against the replicate scatter: F = {lof['F']:.3g} on "
                         f"({lof['df_lof']}, {lof['df_pe']}) df, p = {lof['p']:.3g} "
                         + ("(no evidence of curvature: the line is as good as the fills' own scatter allows)."
                            if lof['p'] >= 0.05 else "(the rate departs from a line by more than the fill scatter)."))
    return lines


def run_one_study(study, out=None, fidelity="smoke", source="sim", jobs=1, overrides=None, timeout=None,
                  allow_missing=False, log=sys.stderr, run=True, replicates=None):
    """One study; returns a dict with the summary path and the figures. ``run=False``: no simulation, the
    runs already done are analysed (the rest are reported as not run)."""
    exp = STUDIES[study]
    out = Path(out or RESULTS_DIR / exp / (fidelity if source == "sim" else "paper" if source == "paper" else "csv"))
    out.mkdir(parents=True, exist_ok=True)
    if source == "paper" or (source != "sim"):
        path = study_paper.run(exp, out, source=source, allow_missing=allow_missing)
        return {"summary": path, "source": source}
    t0 = time.time()
    spec, runs = design_runs(study, fidelity, overrides, replicates)
    atomic_write_json(out / "design.json", {"study": exp, "fidelity": fidelity, "runs": runs})
    timeout = TIMEOUT_S.get(fidelity) if timeout is None else timeout
    _log(log, f"{exp}: {len(runs)} runs at `{fidelity}`")
    # settings paper 2 printed a rate for (and its 47.85 r/min operating point) run first, the shortest (fastest
    # wheel) first among them: an interrupted study has the most comparisons
    def first(p):
        n = p.get("wheel_speed_rpm", 47.85)
        known = paper_rate(n, p.get("groove_radius", 0.003), p.get("groove_count", 20))[0] is not None
        return (not (known or abs(n - P.P2_TARGET_SPEED_RPM) < 1e-9), 1.0 / n)

    order = sorted(range(len(runs)), key=lambda i: (first(runs[i][1]), i))
    results = (_run_study([runs[i] for i in order], out, jobs, timeout, log) if run else
               done_results(SCRIPT, runs, out))
    results = {n: results[n] for n, _ in runs}
    _snapshots(results)
    csv_path, head, rows = write_runs_csv(out, spec, runs, results)
    failed = [(n, results[n].reason) for n, _ in runs if not results[n].ok]
    lines = [f"{len(runs)} runs at tier `{fidelity}` ({len(runs) - len(failed)} done, {len(failed)} failed); "
             f"study wall time {time.time() - t0:.0f} s."]
    tables.write_table(out / "runs_table", ["Run"] + [f"{f.symbol}: {f.name} ({f.unit or '-'})" for f in spec.factors]
                       + ["Rate (g/s)", "sd (g/s)", "CV", "Seeds/groove", "In", "Device", "Counted", "Lost",
                          "Balance", "Wall (s)"],
                       [[n] + [1e3 * p[f.parameter] if f.parameter == "groove_radius" else p[f.parameter]
                               for f in spec.factors]
                        + ([results[n].result.get(k, "") for k in (RESPONSE, "rate_sd_g_s", "rate_cv",
                                                                   "seeds_per_groove", "n_in", "n_in_device",
                                                                   "n_counted", "n_lost")]
                           + ["closes" if results[n].result.get("mass_balance_closes") else "OPEN",
                              round(results[n].result.get("wall_time_s", 0.0))]
                           if results[n].ok else ["FAILED: " + results[n].reason] + [""] * 9)
                        for n, p in runs],
                       f"{exp}: runs (groove radius in mm)",
                       formats={j: (lambda v: v if isinstance(v, str) else f"{v:.4g}") for j in range(1, 20)})
    analysis, refused = None, None
    try:
        apath = study_paper.run(exp, out / "analysis", source=str(csv_path), allow_missing=allow_missing)
        analysis = _analysis_body(apath)
    except InputError as e:
        refused = str(e)
    comp = comparison(out, runs, results)
    fit = None
    if study == "speed":
        ok = [(p["wheel_speed_rpm"], results[n].result[RESPONSE]) for n, p in runs if results[n].ok]
        means, fit = line_through_means(ok)
    rate_plot(out, runs, results, spec, fit)
    lines += _balance_lines(runs, results) + _trend_lines(runs, results)
    if fit is not None:
        lines += speed_fit_lines(fit, ok, means, int(replicates or spec.replicates))
    if comp:
        settings = {}                        # replicate fills of one setting: the ratio of their mean rate
        ratio = COMPARISON_COLUMNS.index("Ours / paper")
        for r in comp:
            if r[ratio] != "":
                settings.setdefault((r[1], r[2], r[3]), []).append(r[ratio])
        if settings:
            lines.append("Ours / paper 2: " + ", ".join(
                f"{n:g} r/min, r_w {rw:g} mm, z_w {z}: {np.mean(v):.3f}" + (f" ({len(v)} fills)" if len(v) > 1 else "")
                for (n, rw, z), v in settings.items()) +
                f" (mean {np.mean([np.mean(v) for v in settings.values()]):.3f}; aim ±25 %).")
    text = [f"# {exp}: paper 2's fluted-wheel metering in YADE (tier `{fidelity}`)", ""]
    text += [f"- {s}" for s in lines]
    if failed:
        text += ["", f"## Failed runs ({len(failed)})", ""] + [f"- **{n}**: {why}" for n, why in failed]
    text += ["", "## Runs", ""] + (out / "runs_table.md").read_text().splitlines()[1:]
    text += ["", "## Against paper 2 (an EDEM simulation, not a physical test)", ""]
    text += (out / "comparison.md").read_text().splitlines()[1:]
    if refused:
        text += ["", f"**Analysis refused:** {refused} (re-run, or `ALLOW_MISSING=1`)."]
    if analysis:
        text += ["", "## Design-of-experiments analysis (seeddem.papers.study, `analysis/`)", ""] + analysis
    text += ["", "![rate vs speed](rate_vs_speed.png)"]
    snaps = [f"runs/{n}/snapshot.png" for n, _ in runs if (out / "runs" / n / "snapshot.png").exists()]
    if snaps:
        text += ["", f"![snapshot of {snaps[0].split('/')[1]}]({snaps[0]})"]
    text += ["", "What the rate means: the mass of the seeds whose centres pass the monitoring plane below the "
             "outlet during the measuring window (start-up excluded), divided by the window's length; sd and CV "
             "over the sub-windows. Files: runs.csv, runs_table, comparison, analysis/, rate_vs_speed.png, "
             "runs/<run>/ (params, yade.log, result.json, snapshot).", ""]
    summary = atomic_write_text(out / "summary.md", "\n".join(text))
    return {"summary": summary, "fit": fit, "comparison": comp, "failed": failed, "results": results, "runs": runs}


#: paper 2's operating point: r_w 3 mm, z_w 20, 47.85 r/min (3.79 g/s)
OPERATING_POINT = {"groove_radius": 0.003, "groove_count": 20, "wheel_speed_rpm": P.P2_TARGET_SPEED_RPM}


def run_one(out, fidelity="quick", params=None, timeout=None, log=sys.stderr):
    """One metering run (default: paper 2's operating point, ``OPERATING_POINT``)."""
    p = dict(OPERATING_POINT)
    p.update(params or {})
    p.update(fidelity=fidelity)
    p.setdefault("seed", SEED_BASE["one"])
    out = Path(out)
    results = _run_study([("operating_point", p)], out, 1, TIMEOUT_S.get(fidelity) if timeout is None else timeout,
                         log)
    _snapshots(results)
    return results["operating_point"]


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m seeddem.metering.study", description=__doc__.split("\n\n")[0])
    ap.add_argument("study", choices=list(STUDIES) + ["all", "one"])
    ap.add_argument("--fidelity", default="smoke", choices=TIERS)
    ap.add_argument("--source", default="sim", help="sim (default) | paper | path/to/runs.csv")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", default=None)
    ap.add_argument("--set", action="append", default=[], help="name=value scene parameter for every run (SI)")
    ap.add_argument("--timeout", type=float, default=None, help="per run, seconds")
    ap.add_argument("--allow-missing", action="store_true")
    ap.add_argument("--no-run", action="store_true", help="analyse the runs already done, simulate nothing")
    a = ap.parse_args(argv)
    try:
        overrides = parse_set(a.set)
        if a.study == "one":
            r = run_one(a.out or RESULTS_DIR / "metering-one", a.fidelity, overrides, a.timeout)
            if not r.ok:
                print(f"failed: {r.reason}", file=sys.stderr)
                return 1
            print(f"{r.result[RESPONSE]:.4f} g/s (CV {r.result.get('rate_cv')}), {r.workdir}")
            return 0
        todo = list(STUDIES) if a.study == "all" else [a.study]
        base = Path(a.out) if a.out else None
        code = 0
        for s in todo:
            out = (base / s if a.study == "all" else base) if base else (
                RESULTS_DIR / "metering" / (a.fidelity if a.source == "sim" else "paper" if a.source == "paper"
                                            else "csv") / s if a.study == "all" else None)
            res = run_one_study(s, out, a.fidelity, a.source, a.jobs, overrides, a.timeout, a.allow_missing,
                                run=not a.no_run)
            print(res["summary"])
            if res.get("failed"):
                code = 1
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return code


if __name__ == "__main__":
    sys.exit(main())
