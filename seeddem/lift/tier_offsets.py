"""`make tier-offsets`: what a tier's repose angle is worth against the full cone, and what it costs.

    python -m seeddem.lift.tier_offsets DIR [DIR ...] --ref DIR [--out results/tier-offsets]

Each DIR is a `make lift` output (its ``summary.json``) at one tier and the same parameters; ``--ref`` the
reference, normally the full cone (``make lift FIDELITY=full_cone``). Per setting: fills done, seeds held,
fill height, bulk density of the fill, the image angle and the emulated angle ruler (mean ± se), the
difference of each from the reference (Welch: mean ± se and p; the fills of two tiers are not paired, their
seeds start different piles), and the cost per run (median CPU and wall time). A tier whose difference is
inside its standard errors may stand for the full cone at these parameters; one outside carries that
offset into anything calibrated on it. Writes ``tier_offsets.md``, ``.csv`` and ``.json``.
"""
import argparse
import json
import statistics
import sys
from pathlib import Path

from seeddem.reports import tables
from seeddem.errors import InputError
from seeddem.io import atomic_write_json, atomic_write_text
from seeddem.lift.fills import PHYSICAL_MEAN, PHYSICAL_SD
from seeddem.lift.compare import mean_sd_se, welch_difference

ANGLES = (("image", "repose_angle_deg"), ("ruler", "repose_angle_ruler_deg"))
EDEM_MEAN = 25.39          # paper 1's simulated (EDEM) angle at its calibrated parameters


def read(path):
    try:
        s = json.loads((Path(path) / "summary.json").read_text())
    except (OSError, ValueError) as e:
        raise InputError("lift directory", f"{path} has no readable summary.json ({e}); run `make lift OUT={path}`")
    rows = [r for r in s["rows"] if r.get("repose_angle_deg") is not None]
    if len(rows) < 2:
        raise InputError("lift directory", f"{path} has {len(rows)} done fill(s); an offset needs >= 2")
    return s, rows


def _col(rows, key):
    return [r[key] for r in rows if r.get(key) is not None]


def _median(v):
    return statistics.median(v) if v else float("nan")


def setting(path, ref_rows=None):
    s, rows = read(path)
    out = {"dir": str(path), "tier": s["fidelity"], "fills": len(rows), "failed": len(s.get("failed", [])),
           "seeds_held": statistics.fmean(_col(rows, "n_seeds_in")),
           "fill_height_mm": 1e3 * statistics.fmean(_col(rows, "fill_height_m")) if _col(rows, "fill_height_m") else None,
           "bulk_density_kg_m3": statistics.fmean(_col(rows, "fill_bulk_density_kg_m3"))
           if _col(rows, "fill_bulk_density_kg_m3") else None,
           "cpu_per_run_h": _median(_col(rows, "cpu_time_s")) / 3600.0,
           "wall_per_run_h": _median(_col(rows, "wall_time_s")) / 3600.0}
    for name, key in ANGLES:
        y = _col(rows, key)
        out[name] = dict(zip(("mean", "sd", "se"), mean_sd_se(y)), n=len(y)) if y else None
        if ref_rows is not None and y and len(_col(ref_rows, key)) >= 2 and len(y) >= 2:
            d, se, p = welch_difference(_col(ref_rows, key), y)
            out[name + "_minus_ref"] = {"difference": d, "se": se, "p": p}
    return out


def offsets(dirs, ref):
    _, ref_rows = read(ref)
    return {"ref": setting(ref), "settings": [setting(d, ref_rows) for d in dirs]}


def _pm(d, key="mean", err="se"):
    return "—" if not d else f"{d[key]:.2f} ± {d[err]:.2f}"


def markdown(o):
    r = o["ref"]
    head = ["setting", "tier", "fills", "seeds held", "fill height (mm)", "bulk density (kg/m³)", "image (°)",
            "image − ref (°)", "ruler (°)", "ruler − ref (°)", "CPU per run (h)", "wall per run (h)"]
    lines = ["# Tier offsets against the reference", "",
             f"Reference: `{r['dir']}` ({r['tier']}); image {_pm(r['image'])}°, ruler {_pm(r['ruler'])}°. "
             f"Paper 1: EDEM {EDEM_MEAN:.2f}°, physical {PHYSICAL_MEAN:.2f} ± {PHYSICAL_SD:.2f}°.", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in [r] + o["settings"]:
        def diff(name):
            d = s.get(name + "_minus_ref")
            return "(reference)" if s is r else ("—" if not d else f"{d['difference']:+.2f} ± {d['se']:.2f} (p {d['p']:.2f})")
        lines.append("| " + " | ".join(str(c) for c in [
            Path(s["dir"]).name, s["tier"], s["fills"], f"{s['seeds_held']:.0f}",
            "—" if s["fill_height_mm"] is None else f"{s['fill_height_mm']:.1f}",
            "—" if s["bulk_density_kg_m3"] is None else f"{s['bulk_density_kg_m3']:.0f}",
            _pm(s["image"]), diff("image"), _pm(s["ruler"]), diff("ruler"),
            f"{s['cpu_per_run_h']:.2f}", f"{s['wall_per_run_h']:.2f}"]) + " |")
    lines += ["", "Differences: Welch, the setting minus the reference, ± its standard error (fills are not "
                  "paired across tiers). CPU: the run's own CPU time, summed over its processes when resumed."]
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m seeddem.lift.tier_offsets", description=__doc__.split("\n")[0])
    ap.add_argument("dirs", nargs="+")
    ap.add_argument("--ref", required=True)
    ap.add_argument("--out", default="results/tier-offsets")
    a = ap.parse_args(argv)
    try:
        o = offsets(a.dirs, a.ref)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    out = Path(a.out)
    md = markdown(o)
    atomic_write_text(out / "tier_offsets.md", md)
    atomic_write_json(out / "tier_offsets.json", o)
    cols = ["dir", "tier", "fills", "seeds_held", "fill_height_mm", "bulk_density_kg_m3", "image_mean", "image_se",
            "image_minus_ref", "image_minus_ref_se", "cpu_per_run_h", "wall_per_run_h"]
    rows = [[s["dir"], s["tier"], s["fills"], s["seeds_held"], s["fill_height_mm"], s["bulk_density_kg_m3"],
             s["image"]["mean"], s["image"]["se"], s.get("image_minus_ref", {}).get("difference"),
             s.get("image_minus_ref", {}).get("se"), s["cpu_per_run_h"], s["wall_per_run_h"]]
            for s in [o["ref"]] + o["settings"]]
    atomic_write_text(out / "tier_offsets.csv", tables.csv_text(cols, rows))
    sys.stdout.write(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
