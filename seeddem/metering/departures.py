"""Paper 2's model against each departure from it, and lever scans, at paper 2's operating point.

    python -m seeddem.metering.departures [--fidelity quick] [--fills 3] [--only a,b] [--jobs J] [--out DIR]
    python -m seeddem.metering.departures --lever brush_gap=0.002,0.003,0.004 [--fills 1] ...

The operating point is r_w 3 mm, z_w 20, 47.85 r/min, where paper 2 reads 3.79 g/s. Every arm runs the same fill
seeds (9001, 9002, ...), so arm and baseline are paired fills. The baseline is the scene's defaults, i.e. paper 2's
model as far as paper 2 states it. Each departure in ``DEPARTURES`` sets the parameters of one choice that is not
paper 2's. The tables give, per arm, the rate in g/s and seeds/s with its sd over the fills, and the difference
from the baseline in g/s and % with its Welch standard error. ``--lever`` scans one parameter and interpolates
the value that gives paper 2's 3.79 g/s. Runs are shared with every other study through the run catalogue, so an
interrupted scan resumes.
"""
import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from seeddem import PROJECT_ROOT, RESULTS_DIR
from seeddem.calibration.common import parse_set
from seeddem.errors import InputError
from seeddem.io import atomic_savefig, atomic_write_json
from seeddem.metering.study import OPERATING_POINT, SCRIPT, TARGET, TIMEOUT_S, paper_rate
from seeddem.papers import paperdata as P
from seeddem.reports import tables
from seeddem.runs.runner import TIERS
from seeddem.runs.study import run_study

SEED_BASE = 9001


def union_mass_ratio(template="geometry/templates/paper2_paper.json"):
    """EDEM's multi-sphere mass over the mesh mass for paper 2's seed model (the union of its spheres)."""
    t = json.loads((PROJECT_ROOT / template).read_text())
    return t["fidelity"]["union_volume_m3"] / t["mesh"]["volume_m3"]


def departures():
    """{name: (paper 2's model, the departure, its parameters)}: the choices that are ours, not paper 2's."""
    return {
        "bristles": ("rigid CAD brush", "bristle strip: yields at 20 mN, 0.2 x the wall stiffness, 0.5 mm over "
                     "the lands (the default before 2026-12-22)",
                     {"brush_yield_force": 0.02, "brush_stiffness": 0.2, "brush_gap": 0.0005}),
        "union_mass": ("seed mass that Table 6 implies (19.9 mg; the mesh's 18.4 mg)",
                       "EDEM's union mass of the paper2_paper spheres (%.2f x the mesh)" % union_mass_ratio(),
                       {"density_seed": 1e3 * P.P2_DENSITY_G_ML * union_mass_ratio()}),
        "rolling_friction": ("no rolling friction (none in paper 2)", "paper 1's 0.010 seed-seed, 0.020 seed-wall",
                             {"mur_seed_seed": 0.010, "mur_seed_wall": 0.020, "pair_fix_period": 10}),
        "damping_as_printed": ("Table 6 at each pair's mass (e 0.22 everywhere)",
                               "Table 6's c on every pair (seed-seed damping ratio 0.64)", {"damping_mass": "given"}),
        "shallow_bed": ("a flooded wheel (>= 3 seed layers over the crown)",
                        "300 seeds, a bed about 4 mm over the crown (quick before 2026-12-22)", {"n_seeds": 300}),
    }


def arm_runs(name, params, fidelity, fills, base=None):
    """[(run name, params)] of one arm: the operating point + base + params, fill seeds SEED_BASE + i."""
    out = []
    for i in range(fills):
        p = dict(OPERATING_POINT)
        p.update(base or {})
        p.update(params)                 # the arm's own setting wins over a --set for every run
        p.update(fidelity=fidelity, seed=SEED_BASE + i)
        out.append((f"{name}_f{i + 1}", p))
    return out


def arm_stats(results):
    """rates (g/s), seeds/s of the finished fills of an arm -> dict of n, mean, sd, se (None where unknown)."""
    ok = [r.result for r in results if r.ok]
    rate = np.array([x["metering_rate_g_s"] for x in ok], float)
    sps = np.array([x["seeds_per_s"] for x in ok], float)
    n = len(rate)
    sd = float(np.std(rate, ddof=1)) if n > 1 else None
    # one fill: its own count noise, the sd over its sub-windows / sqrt(their number)
    within = (float(ok[0]["rate_sd_g_s"]) / math.sqrt(len(ok[0]["subwindow_rates_g_s"]))
              if n == 1 and ok[0].get("subwindow_rates_g_s") else None)
    return {"n": n, "failed": [r.reason for r in results if not r.ok], "rates_g_s": rate.tolist(),
            "mean_g_s": float(rate.mean()) if n else None, "sd_g_s": sd, "within_run_se_g_s": within,
            "seeds_per_s": float(sps.mean()) if n else None,
            "bed_layers_min": min((x["bed_layers_min"] for x in ok if x.get("bed_layers_min") is not None),
                                  default=None)}


def _var_of_mean(arm, sd_pool):
    """Variance of an arm's mean rate: its fills' sd, else the pooled fill sd, else one fill's own count noise."""
    if arm["sd_g_s"] is not None:
        return arm["sd_g_s"] ** 2 / arm["n"]
    if sd_pool is not None:
        return sd_pool ** 2 / arm["n"]
    w = arm.get("within_run_se_g_s")
    return None if w is None else w ** 2


def difference(arm, base, sd_pool):
    """(d g/s, se, d %) of an arm's mean against the baseline's (Welch); a one-fill arm takes the pooled fill
    sd, or without one its own sub-window scatter."""
    if not arm["n"] or not base["n"]:
        return None, None, None
    d = arm["mean_g_s"] - base["mean_g_s"]
    va, vb = _var_of_mean(arm, sd_pool), _var_of_mean(base, sd_pool)
    se = math.sqrt(va + vb) if va is not None and vb is not None else None
    return d, se, 100.0 * d / base["mean_g_s"]


def pooled_sd(arms):
    """Fill-to-fill sd pooled over the arms with >= 2 fills (None if none has)."""
    num = sum((a["n"] - 1) * a["sd_g_s"] ** 2 for a in arms if a["sd_g_s"] is not None)
    dof = sum(a["n"] - 1 for a in arms if a["sd_g_s"] is not None)
    return math.sqrt(num / dof) if dof else None


def paper2_rate_of(params):
    """Paper 2's rate (g/s) at a run's setting: Table 9 or 8, or 3.79 g/s at its operating point; None if
    paper 2 has no rate there (a lever that changes speed, groove radius or count moves off the operating point)."""
    speed, radius, count = (params[k] for k in ("wheel_speed_rpm", "groove_radius", "groove_count"))
    rate, _ = paper_rate(speed, radius, count)
    if rate is None and all(abs(params[k] - v) < 1e-9 for k, v in OPERATING_POINT.items()):
        rate = TARGET
    return rate


def ours_over_paper2(rate, paper2):
    return rate / paper2 if rate and paper2 else None


def interpolate_for_target(values, means, target=TARGET):
    """The lever value where the piecewise-linear rate curve first crosses the target (None if it does not)."""
    for (x0, y0), (x1, y1) in zip(zip(values, means), list(zip(values, means))[1:]):
        if None in (y0, y1):
            continue
        if (y0 - target) * (y1 - target) <= 0 and y1 != y0:
            return x0 + (target - y0) * (x1 - x0) / (y1 - y0)
    return None


def _fmt(v, f="{:.3f}"):
    return "" if v is None else f.format(v)


def run_departures(out, fidelity="quick", fills=3, only=None, jobs=1, base=None, base_fills=None, log=sys.stderr):
    table = departures()
    names = list(table) if not only else only
    for n in names:
        if n not in table:
            raise InputError("only", f"must name departures among {', '.join(table)}, got {n!r}")
    arms = {"paper2": arm_runs("paper2", {}, fidelity, base_fills or fills, base)}
    for n in names:
        arms[n] = arm_runs(n, table[n][2], fidelity, fills, base)
    # fill 1 of every arm first, then fill 2 of every arm, ...: an interrupted study compares every arm
    order = [r for i in range(max(len(a) for a in arms.values())) for a in arms.values() if i < len(a) for r in [a[i]]]
    res = run_study(SCRIPT, order, out, jobs=jobs, timeout=TIMEOUT_S.get(fidelity), log=log)
    stats = {a: arm_stats([res[n] for n, _ in runs]) for a, runs in arms.items()}
    sd_pool = pooled_sd(stats.values())
    rows = []
    for a in arms:
        s = stats[a]
        d, se, pct = difference(s, stats["paper2"], sd_pool) if a != "paper2" else (None, None, None)
        model, ours = ("paper 2's model (the defaults)", "") if a == "paper2" else table[a][:2]
        rows.append([a, model, ours, s["n"], _fmt(s["mean_g_s"]), _fmt(s["sd_g_s"]), _fmt(s["seeds_per_s"], "{:.1f}"),
                     _fmt(d), _fmt(se), _fmt(pct, "{:+.1f}"), _fmt(s["bed_layers_min"], "{:.1f}"),
                     "; ".join(s["failed"])])
    head = ["arm", "paper 2", "departure", "fills", "rate (g/s)", "sd (g/s)", "seeds/s", "d rate (g/s)", "se (g/s)",
            "d (%)", "bed layers (min)", "failed"]
    note = (f"Tier `{fidelity}`, r_w 3 mm, z_w 20, {P.P2_TARGET_SPEED_RPM} r/min (paper 2: {TARGET} g/s); "
            f"fills seeded {SEED_BASE}.. (paired across arms). se: Welch; a one-fill arm takes the fill sd pooled "
            f"over the arms with several fills ({_fmt(sd_pool) or 'none'} g/s).")
    tables.write_table(Path(out) / "departures", head, rows, title="Departures from paper 2 at its operating point",
                       note=note)
    atomic_write_json(Path(out) / "departures.json", {"fidelity": fidelity, "fills": fills, "stats": stats,
                                                      "pooled_sd_g_s": sd_pool, "base": base or {}})
    return Path(out) / "departures.md", stats


def run_lever(out, param, values, fidelity="quick", fills=1, jobs=1, base=None, log=sys.stderr):
    arms = {f"{param}={v:g}": arm_runs(f"{param}_{v:g}", {param: v}, fidelity, fills, base) for v in values}
    res = run_study(SCRIPT, [r for a in arms.values() for r in a], out, jobs=jobs,
                    timeout=TIMEOUT_S.get(fidelity), log=log)
    stats = {a: arm_stats([res[n] for n, _ in runs]) for a, runs in arms.items()}
    sd_pool = pooled_sd(stats.values())
    means = [s["mean_g_s"] for s in stats.values()]
    at_target = interpolate_for_target(list(values), means)
    paper2 = {a: paper2_rate_of(runs[0][1]) for a, runs in arms.items()}
    rows = [[a, s["n"], _fmt(s["mean_g_s"]), _fmt(s["sd_g_s"]), _fmt(s["seeds_per_s"], "{:.1f}"),
             _fmt(paper2[a], "{:.2f}"), _fmt(ours_over_paper2(s["mean_g_s"], paper2[a])), "; ".join(s["failed"])]
            for a, s in stats.items()]
    note = (f"Tier `{fidelity}`, paper 2's operating point but {param}; paper 2's rate at each level's setting "
            f"(Table 9 or 8; {TARGET} g/s at the operating point)" +
            ("; set for every run: " + ", ".join(f"{k} = {v}" for k, v in base.items()) if base else "") +
            f". {param} for {TARGET} g/s (linear between the levels): "
            f"{_fmt(at_target, '{:.4g}') or 'not bracketed'}. " +
            (f"Fill sd pooled: {_fmt(sd_pool)} g/s." if sd_pool is not None else
             "One fill per level, so no fill sd here: each level carries the setting's fill-to-fill scatter "
             "(replicate fills: FILLS=3)."))
    tables.write_table(Path(out) / "lever", [param, "fills", "rate (g/s)", "sd (g/s)", "seeds/s",
                                             "paper 2 (g/s)", "ours / paper 2", "failed"], rows,
                       title=f"Lever scan: {param}", note=note)
    _lever_plot(Path(out) / "lever.png", param, values, stats)
    atomic_write_json(Path(out) / "lever.json", {"param": param, "values": list(values), "stats": stats,
                                                 "paper2_g_s": paper2, "value_for_target": at_target,
                                                 "pooled_sd_g_s": sd_pool})
    return Path(out) / "lever.md", at_target


def _lever_plot(path, param, values, stats):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for v, s in zip(values, stats.values()):
        ax.plot([v] * len(s["rates_g_s"]), s["rates_g_s"], "o", color="C0", alpha=0.6)
    xs = [v for v, s in zip(values, stats.values()) if s["mean_g_s"] is not None]
    ax.plot(xs, [s["mean_g_s"] for s in stats.values() if s["mean_g_s"] is not None], "-", color="C0", label="ours")
    ax.axhline(TARGET, color="C3", ls="--", label=f"paper 2: {TARGET} g/s")
    ax.set_xlabel(f"{param} (SI)")
    ax.set_ylabel("metering rate (g/s)")
    ax.set_title(f"{P.P2_TARGET_SPEED_RPM} r/min, r_w 3 mm, z_w 20")
    ax.legend()
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=120)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m seeddem.metering.departures", description=__doc__.split("\n\n")[0])
    ap.add_argument("--fidelity", default="quick", choices=TIERS)
    ap.add_argument("--fills", type=int, default=None, help="fills per arm (default 3; a lever scan 1)")
    ap.add_argument("--base-fills", type=int, default=None, help="fills of paper 2's arm (default: --fills)")
    ap.add_argument("--only", default=None, help="comma-separated departures (default: all)")
    ap.add_argument("--lever", default=None, help="param=v1,v2,... : scan one parameter instead")
    ap.add_argument("--set", action="append", default=[], help="name=value for every run (SI)")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    try:
        base = parse_set(a.set)
        for name, v in (("fills", a.fills), ("base_fills", a.base_fills)):
            if v is not None and not 1 <= v <= 50:
                raise InputError(name, f"must be an integer in [1, 50], got {v}")
        if a.lever:
            if "=" not in a.lever:
                raise InputError("lever", f"must be param=v1,v2,..., got {a.lever!r}")
            param, vals = a.lever.split("=", 1)
            param = param.strip()
            try:
                values = [float(v) for v in vals.split(",") if v.strip()]
            except ValueError:
                raise InputError("lever", f"values must be numbers (SI), got {vals!r}")
            if len(values) < 2:
                raise InputError("lever", "needs at least two values")
            out = Path(a.out or RESULTS_DIR / "metering-lever" / a.fidelity / param)
            path, _ = run_lever(out, param, values, a.fidelity, a.fills or 1, a.jobs, base)
        else:
            only = [s.strip() for s in a.only.split(",")] if a.only else None
            out = Path(a.out or RESULTS_DIR / "metering-departures" / a.fidelity)
            path, _ = run_departures(out, a.fidelity, a.fills or 3, only, a.jobs, base, a.base_fills)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
