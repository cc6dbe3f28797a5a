"""`make lift`: one cylinder-lift setting, several random fills, measured and compared.

    python -m seeddem.lift.fills --fidelity quick --fills 3 [--params my.json] [--card material_card.json] [--out DIR]

Defaults: paper 1's calibrated values (mus seed-seed 0.510, mur seed-steel 0.053, e seed-steel
0.492; the other factors at the mid-levels of Table 1). ``--card``: a material card's parameters and model
(seeddem/calibration/material_card.py; its tier unless --fidelity is given; --params still wins). Writes per-fill results and pile pictures,
`summary.csv`, `summary.md` (mean +- sd against the physical 25.25 +- 0.49 deg) and an energy plot.
"""
import argparse
import json
import statistics
import sys
from pathlib import Path

import numpy as np

from seeddem.papers import paperdata
from seeddem.errors import InputError
from seeddem.io import atomic_savefig, atomic_write_json, atomic_write_text
from seeddem.runs.study import run_study
from seeddem.runs.runner import TIERS

# Paper 1: the optimum of the Box-Behnken step (D, H, F), the rest at Table 1 mid-levels (SI).
PAPER1_CALIBRATED = {
    "poisson_seed": 0.375, "shear_modulus_seed": 3.75e8, "e_seed_seed": 0.60,
    "mus_seed_seed": paperdata.OPTIMUM["D"], "mur_seed_seed": 0.010,
    "e_seed_wall": paperdata.OPTIMUM["F"], "mus_seed_wall": 0.56,
    "mur_seed_wall": paperdata.OPTIMUM["H"], "wall_material": "steel",
}
PHYSICAL_MEAN = float(paperdata.PHYSICAL_REPOSE_MEAN_DEG)
PHYSICAL_SD = float(paperdata.PHYSICAL_REPOSE_SD_DEG)

SUMMARY_KEYS = ("repose_angle_deg", "repose_angle_left_deg", "repose_angle_right_deg",
                "repose_angle_surface_deg", "repose_angle_ruler_deg", "pile_height_m", "base_radius_m",
                "mass_lost_g", "n_seeds_in", "n_struck_off", "fill_height_m", "fill_bulk_density_kg_m3",
                "wall_time_s", "cpu_time_s")


def lift_runs(params, fidelity, fills, first_seed=1):
    base = dict(PAPER1_CALIBRATED, **params, fidelity=fidelity)
    return [(f"fill{k:02d}", dict(base, seed=first_seed + k - 1)) for k in range(1, fills + 1)]


def summarise(results):
    """Rows of the done runs and the list of failed ones (never averaged in)."""
    rows, failed = [], []
    for name, r in results.items():
        if r.ok:
            row = {"run": name, "seed": r.result["params"]["seed"]}
            row.update({k: r.result.get(k) for k in SUMMARY_KEYS})
            row["ci95_surface"] = r.result.get("repose_angle_surface_ci95_deg")
            rows.append(row)
        else:
            failed.append((name, r.reason))
    return rows, failed


def mean_sd(values):
    values = [v for v in values if v is not None]
    if not values:
        return float("nan"), float("nan")
    return statistics.fmean(values), (statistics.stdev(values) if len(values) > 1 else 0.0)


def summary_markdown(rows, failed, fidelity, params):
    a_mean, a_sd = mean_sd([r["repose_angle_deg"] for r in rows])
    s_mean, s_sd = mean_sd([r["repose_angle_surface_deg"] for r in rows])
    lines = [f"# Cylinder lift, `{fidelity}` tier, {len(rows)} fill(s)", ""]
    lines += ["| run | seed | image angle (deg) | left | right | surface (deg) | height (mm) | "
              "base radius (mm) | mass lost (g) | seeds | wall (s) |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append("| {run} | {seed} | {a:.2f} | {l:.2f} | {rr:.2f} | {s:.2f} | {h:.1f} | {b:.1f} | "
                     "{m:.3f} | {n} | {w:.0f} |".format(
                         run=r["run"], seed=r["seed"], a=r["repose_angle_deg"],
                         l=r["repose_angle_left_deg"], rr=r["repose_angle_right_deg"],
                         s=r["repose_angle_surface_deg"], h=1e3 * r["pile_height_m"],
                         b=1e3 * r["base_radius_m"], m=r["mass_lost_g"], n=r["n_seeds_in"],
                         w=r["wall_time_s"]))
    lines += ["", f"- image estimator (paper's method): **{a_mean:.2f} ± {a_sd:.2f}°** (mean ± sd over fills)",
              f"- surface estimator (3-D cone fit): {s_mean:.2f} ± {s_sd:.2f}°",
              "- digital angle ruler (paper 1's reading of its physical piles, emulated): {:.2f} ± {:.2f}°".format(
                  *mean_sd([r.get("repose_angle_ruler_deg") for r in rows])),
              f"- physical test (paper 1, five trials): {PHYSICAL_MEAN:.2f} ± {PHYSICAL_SD:.2f}°",
              f"- difference simulated − physical: {a_mean - PHYSICAL_MEAN:+.2f}° "
              f"({(a_mean - PHYSICAL_MEAN) / PHYSICAL_SD:+.1f} physical sd). Nothing was tuned to the "
              "physical value: matching it is the calibration's job, explaining a gap the gap diagnosis's."]
    if failed:
        lines += ["", "## Failed runs (not averaged)", ""]
        lines += [f"- {n}: {why}" for n, why in failed]
    lines += ["", "Parameters (SI): `" + json.dumps(params, sort_keys=True) + "`", ""]
    return "\n".join(lines)


def energy_plot(results, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4))
    for name, r in results.items():
        if not r.ok:
            continue
        tr = r.result["energy_trace"]
        t = [row[0] for row in tr]
        ke = [max(row[2], 1e-16) for row in tr]
        ax.semilogy(t, ke, label=name)
        for ph in ("lift", "rest"):
            ts = [row[0] for row in tr if row[1] == ph]
            if ts:
                ax.axvline(ts[0], color="grey", lw=0.5, ls="--")
        ax.axhline(r.result["ke_static_per_seed_J"], color="k", lw=0.8, ls=":")
    ax.set_xlabel("simulated time (s)")
    ax.set_ylabel("kinetic energy per seed (J)")
    ax.set_title("fill → lift → rest (dotted: static threshold)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def run(out, fidelity="quick", fills=3, params=None, jobs=1, timeout=None, first_seed=1, log=sys.stderr):
    from seeddem.angle.measure import plot_pile, read_pile_csv
    from seeddem.angle.ruler import measure_ruler
    out = Path(out)
    params = dict(params or {})
    runs = lift_runs(params, fidelity, fills, first_seed)
    results = run_study("cylinder_lift.py", runs, out, jobs=jobs, timeout=timeout, log=log)
    for name, r in results.items():
        if r.ok:
            pile = read_pile_csv(r.result["pile_csv"])
            plot_pile(pile, r.result, out / "runs" / name)
            try:        # paper 1's reading of its physical piles, on the simulated one (seeddem/angle/ruler.py)
                r.result["repose_angle_ruler_deg"] = measure_ruler(pile)["repose_angle_ruler_deg"]
            except ValueError:
                r.result["repose_angle_ruler_deg"] = None
    rows, failed = summarise(results)
    header = ["run", "seed"] + list(SUMMARY_KEYS)
    csv = [",".join(header)] + [",".join(str(r[k]) for k in header) for r in rows]
    atomic_write_text(out / "summary.csv", "\n".join(csv) + "\n")
    md = summary_markdown(rows, failed, fidelity, runs[0][1])
    atomic_write_text(out / "summary.md", md)
    if rows:
        energy_plot(results, out / "energy.png")
    a_mean, a_sd = mean_sd([r["repose_angle_deg"] for r in rows])
    s_mean, s_sd = mean_sd([r["repose_angle_surface_deg"] for r in rows])
    r_mean, r_sd = mean_sd([r.get("repose_angle_ruler_deg") for r in rows])
    summary = {"fidelity": fidelity, "fills": fills, "n_done": len(rows), "failed": failed,
               "repose_angle_mean_deg": a_mean, "repose_angle_sd_deg": a_sd,
               "repose_angle_surface_mean_deg": s_mean, "repose_angle_surface_sd_deg": s_sd,
               "repose_angle_ruler_mean_deg": r_mean, "repose_angle_ruler_sd_deg": r_sd,
               "physical_mean_deg": PHYSICAL_MEAN, "physical_sd_deg": PHYSICAL_SD, "rows": rows}
    atomic_write_json(out / "summary.json", json.loads(json.dumps(summary, default=float).replace("NaN", "null")))
    return summary


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fidelity", default=None, choices=TIERS,
                    help="tier (default: the card's, else quick)")
    ap.add_argument("--card", default=None, help="material card (material_card.json) whose parameters and model to use")
    ap.add_argument("--fills", type=int, default=3)
    ap.add_argument("--params", help="JSON file of scene parameters (SI) overriding the defaults")
    ap.add_argument("--out", default=None)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=None, help="per run, seconds")
    a = ap.parse_args(argv)
    try:
        if a.fills < 1:
            raise InputError("fills", f"must be an integer >= 1, got {a.fills}")
        params, card_tier = {}, None
        if a.card:
            from seeddem.calibration import material_card
            params, card_tier = material_card.read(a.card)
        a.fidelity = a.fidelity or card_tier or "quick"
        if a.params:
            card_params = params
            try:
                params = json.loads(Path(a.params).read_text())
            except (OSError, ValueError) as e:
                raise InputError("params", f"cannot read {a.params}: {e}") from None
            if not isinstance(params, dict):
                raise InputError("params", f"{a.params} must hold a JSON object of scene parameters")
            # keys starting with '_' are notes (source, purpose), not scene parameters
            params = {k: v for k, v in params.items() if not k.startswith("_")}
            params = dict(card_params, **params)
        out = a.out or f"results/lift/{a.fidelity}"
        s = run(out, a.fidelity, a.fills, params, a.jobs, a.timeout)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(Path(out) / "summary.md")
    print(f"repose angle {s['repose_angle_mean_deg']:.2f} ± {s['repose_angle_sd_deg']:.2f}° "
          f"(physical {PHYSICAL_MEAN} ± {PHYSICAL_SD}°), {len(s['failed'])} failed")
    return 0 if s["n_done"] else 1


if __name__ == "__main__":
    sys.exit(main())
