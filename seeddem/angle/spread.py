"""`make estimators`: how far the repose-angle estimators disagree on the same piles, per tier and pile size.

    python -m seeddem.angle.spread DIR [DIR ...] [--out results/estimators]

Each DIR is searched for lift runs (a ``result.json`` of scene cylinder_lift beside its ``*_pile.csv``): run
directories, study directories or archives (``archive/NAME``). Per pile three readings:

* ``image``   paper 1's reading of its simulated piles (side-view image, 4 views; from the run's result);
* ``surface`` the 3-D surface estimator (from the run's result);
* ``ruler``   paper 1's reading of its physical piles, the digital angle ruler (seeddem.angle.ruler, computed
              here from the pile file).

Piles are grouped by tier and seeds requested. Per group: the mean of each reading, the paired differences
ruler - image and surface - image (mean +- se over the group's piles) and the mean per-pile spread (largest
minus smallest of the three readings). Writes ``estimators.csv``/``.md``, ``piles.csv`` and ``spread.png``
(the spread against the seeds in the pile).
"""
import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from seeddem.reports import tables
from seeddem.angle.ruler import measure_ruler
from seeddem.errors import InputError
from seeddem.io import atomic_savefig, atomic_write_text

READINGS = ("image", "surface", "ruler")


def find_piles(dirs):
    """[(result.json path, pile csv path)] of every finished lift run under the directories."""
    out = []
    for d in dirs:
        d = Path(d)
        if not d.is_dir():
            raise InputError("dir", f"{d} is not a directory (accepted: run, study or archive directories)")
        for res in sorted(d.rglob("result.json")):
            piles = sorted(res.parent.glob("*_pile.csv"))
            if piles:
                out.append((res, piles[0]))
    return out


def read_pile(res_path, pile_path):
    """One pile's readings and size, or None when the run is not a finished lift."""
    res = json.loads(Path(res_path).read_text())
    if res.get("status") != "done" or res.get("scene") != "cylinder_lift":
        return None
    S = np.loadtxt(pile_path, delimiter=",", skiprows=1, ndmin=2)
    p = res.get("params", {})
    try:
        ruler = measure_ruler(S[:, :4])["repose_angle_ruler_deg"]
    except ValueError:
        ruler = float("nan")
    rec = Path(res_path).parent / "run.json"           # an archived run: the code version that made it
    code = json.loads(rec.read_text()).get("code_version", "") if rec.exists() else ""
    return {"run": str(Path(res_path).parent), "tier": p.get("fidelity"), "n_seeds": p.get("n_seeds"),
            "seeds_in_pile": res.get("n_seeds_in", 0) - res.get("n_seeds_lost", 0),
            "image": res["repose_angle_deg"], "surface": res["repose_angle_surface_deg"], "ruler": ruler,
            "code_version": code}


def paired(d):
    d = np.asarray(d, float)
    d = d[np.isfinite(d)]
    if d.size < 2:
        return (float(d.mean()) if d.size else float("nan")), float("nan")
    return float(d.mean()), float(d.std(ddof=1) / math.sqrt(d.size))


def summarise(piles):
    """Rows per (tier, n_seeds), ordered by pile size."""
    groups = {}
    for p in piles:
        groups.setdefault((p["tier"], p["n_seeds"]), []).append(p)
    rows = []
    for (tier, n), g in groups.items():
        arr = {k: np.array([p[k] for p in g], float) for k in READINGS}
        spread = np.nanmax(np.vstack([arr[k] for k in READINGS]), axis=0) - \
            np.nanmin(np.vstack([arr[k] for k in READINGS]), axis=0)
        rows.append({"tier": tier, "n_seeds": n, "piles": len(g),
                     "seeds_in_pile": float(np.mean([p["seeds_in_pile"] for p in g])),
                     **{k: float(np.nanmean(arr[k])) for k in READINGS},
                     "ruler_minus_image": paired(arr["ruler"] - arr["image"]),
                     "surface_minus_image": paired(arr["surface"] - arr["image"]),
                     "spread": paired(spread)})
    return sorted(rows, key=lambda r: (r["seeds_in_pile"], str(r["tier"])))


def _pm(v):
    m, se = v
    return f"{m:+.2f} ± {se:.2f}" if math.isfinite(se) else f"{m:+.2f}"


def table_md(rows):
    head = ["tier", "seeds requested", "piles", "seeds in pile (mean)", "image (°)", "surface (°)", "ruler (°)",
            "ruler − image (°)", "surface − image (°)", "spread per pile (°)"]
    body = [[r["tier"], r["n_seeds"], r["piles"], f"{r['seeds_in_pile']:.0f}", f"{r['image']:.2f}",
             f"{r['surface']:.2f}", f"{r['ruler']:.2f}", _pm(r["ruler_minus_image"]), _pm(r["surface_minus_image"]),
             f"{r['spread'][0]:.2f} ± {r['spread'][1]:.2f}" if math.isfinite(r["spread"][1]) else f"{r['spread'][0]:.2f}"]
            for r in rows]
    return ("| " + " | ".join(head) + " |\n|" + "---|" * len(head) + "\n"
            + "".join("| " + " | ".join(str(c) for c in row) + " |\n" for row in body))


def spread_plot(piles, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for key, mark in (("ruler", "o"), ("surface", "s")):
        x = [p["seeds_in_pile"] for p in piles]
        y = [p[key] - p["image"] for p in piles]
        ax.semilogx(x, y, mark, alpha=0.6, label=f"{key} − image")
    ax.axhline(0, color="k", lw=0.8)
    ax.axhspan(-0.49, 0.49, color="grey", alpha=0.2, label="± 0.49° (paper 1's physical sd)")
    ax.set_xlabel("seeds in the pile")
    ax.set_ylabel("difference from the image reading (°)")
    ax.set_title("Repose-angle estimators on the same piles")
    ax.legend(fontsize=8)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def run(dirs, out):
    piles = [p for p in (read_pile(r, c) for r, c in find_piles(dirs)) if p is not None]
    if not piles:
        raise InputError("dir", "no finished cylinder-lift run with a pile file under " + ", ".join(map(str, dirs)))
    out = Path(out)
    rows = summarise(piles)
    atomic_write_text(out / "estimators.md", "# Repose-angle estimators on the same piles\n\n"
                      f"{len(piles)} piles from {', '.join(map(str, dirs))}.\n\n" + table_md(rows))
    cols = ["tier", "n_seeds", "piles", "seeds_in_pile", *READINGS, "ruler_minus_image", "ruler_minus_image_se",
            "surface_minus_image", "surface_minus_image_se", "spread", "spread_se"]
    flat = [[r["tier"], r["n_seeds"], r["piles"], r["seeds_in_pile"], *[r[k] for k in READINGS],
             *r["ruler_minus_image"], *r["surface_minus_image"], *r["spread"]] for r in rows]
    atomic_write_text(out / "estimators.csv", tables.csv_text(cols, flat))
    pcols = ["run", "tier", "n_seeds", "seeds_in_pile", *READINGS, "code_version"]
    atomic_write_text(out / "piles.csv", tables.csv_text(pcols, [[p[k] for k in pcols] for p in piles]))
    spread_plot(piles, out / "spread.png")
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m seeddem.angle.spread", description=__doc__.split("\n")[0])
    ap.add_argument("dirs", nargs="+")
    ap.add_argument("--out", default="results/estimators")
    a = ap.parse_args(argv)
    try:
        rows = run(a.dirs, a.out)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    sys.stdout.write(table_md(rows))
    print(f"written to {a.out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
