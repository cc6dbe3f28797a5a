"""`make lift-compare`: two `make lift` settings side by side, fill by fill.

    python -m seeddem.lift.compare A_DIR B_DIR [--out DIR] [--labels a,b]

Each directory is a `make lift` output (its `summary.json`). Fills with the same seed start from the same
random insertion, so their difference is paired; the Welch difference of the two means is given too. Writes
`comparison.md`, `comparison.csv`, `comparison.json` and `comparison.png` (angles per fill seed).
"""
import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
from scipy import stats as sps

from seeddem.errors import InputError
from seeddem.io import atomic_savefig, atomic_write_json, atomic_write_text
from seeddem.lift.fills import mean_sd

ANGLE = "repose_angle_deg"


def mean_sd_se(y):
    """(mean, sd, se) of the values: lift.mean_sd plus the standard error (nan below 2 values)."""
    m, sd = mean_sd(list(y))
    return m, (sd if len(y) > 1 else float("nan")), (sd / math.sqrt(len(y)) if len(y) > 1 else float("nan"))


def paired_difference(a, b):
    """b - a over paired fills: (mean, se, 95 % half-width, two-sided p of the paired t test, n)."""
    d = np.asarray(b, float) - np.asarray(a, float)
    n = d.size
    if n < 2:
        return float(np.mean(d)) if n else float("nan"), float("nan"), float("nan"), float("nan"), n
    m, sd, se = mean_sd_se(d)
    t = m / se if se > 0 else float("inf")
    return m, se, float(sps.t.ppf(0.975, n - 1) * se), float(2 * sps.t.sf(abs(t), n - 1)), n


def welch_difference(a, b):
    """mean(b) - mean(a): (difference, se, two-sided p of Welch's t test)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    se = math.sqrt(np.var(a, ddof=1) / a.size + np.var(b, ddof=1) / b.size)
    return float(b.mean() - a.mean()), se, float(sps.ttest_ind(b, a, equal_var=False).pvalue)


def read_lift(path):
    p = Path(path) / "summary.json"
    try:
        s = json.loads(p.read_text())
    except (OSError, ValueError) as e:
        raise InputError("lift directory", f"{path} has no readable summary.json ({e}); run `make lift OUT={path}`")
    rows = {int(r["seed"]): r for r in s["rows"] if r.get(ANGLE) is not None}
    if len(rows) < 2:
        raise InputError("lift directory", f"{path} has {len(rows)} done fill(s); a comparison needs >= 2")
    return s, rows


def compare(dir_a, dir_b, labels=("A", "B")):
    sa, ra = read_lift(dir_a)
    sb, rb = read_lift(dir_b)
    seeds = sorted(set(ra) & set(rb))
    ya, yb = [ra[k][ANGLE] for k in sorted(ra)], [rb[k][ANGLE] for k in sorted(rb)]
    pm, pse, phw, pp, n = paired_difference([ra[k][ANGLE] for k in seeds], [rb[k][ANGLE] for k in seeds])
    wd, wse, wp = welch_difference(ya, yb)
    cost = {lab: mean_sd_se([r["wall_time_s"] for r in rows.values()])[0] for lab, rows in zip(labels, (ra, rb))}
    return {"labels": list(labels), "dirs": [str(dir_a), str(dir_b)], "fidelity": [sa["fidelity"], sb["fidelity"]],
            "a": dict(zip(("mean", "sd", "se"), mean_sd_se(ya)), n=len(ya)),
            "b": dict(zip(("mean", "sd", "se"), mean_sd_se(yb)), n=len(yb)),
            "paired": {"seeds": seeds, "difference": pm, "se": pse, "ci95_half": phw, "p": pp, "n": n,
                       "per_seed": {k: rb[k][ANGLE] - ra[k][ANGLE] for k in seeds}},
            "welch": {"difference": wd, "se": wse, "p": wp},
            "wall_time_mean_s": cost,
            "failed": {labels[0]: sa.get("failed", []), labels[1]: sb.get("failed", [])},
            "angles": {labels[0]: {k: ra[k][ANGLE] for k in sorted(ra)}, labels[1]: {k: rb[k][ANGLE] for k in sorted(rb)}}}


def markdown(c):
    la, lb = c["labels"]
    a, b, p, w = c["a"], c["b"], c["paired"], c["welch"]
    lines = [f"# Lift comparison: {lb} against {la}", "",
             "| fill seed | " + f"{la} (deg) | {lb} (deg) | {lb} − {la} (deg) |", "|---|---|---|---|"]
    for k in sorted(set(c["angles"][la]) | set(c["angles"][lb])):
        ya, yb = c["angles"][la].get(k), c["angles"][lb].get(k)
        d = p["per_seed"].get(k)
        lines.append(f"| {k} | {'' if ya is None else f'{ya:.2f}'} | {'' if yb is None else f'{yb:.2f}'} | "
                     f"{'' if d is None else f'{d:+.2f}'} |")
    lines += ["", f"- {la}: {a['mean']:.2f} ± {a['sd']:.2f}° (mean ± sd, {a['n']} fills; se {a['se']:.2f}°)",
              f"- {lb}: {b['mean']:.2f} ± {b['sd']:.2f}° (mean ± sd, {b['n']} fills; se {b['se']:.2f}°)",
              f"- paired by fill seed ({p['n']} pairs): **{lb} − {la} = {p['difference']:+.2f} ± {p['se']:.2f}°** "
              f"(± se; 95 % interval ± {p['ci95_half']:.2f}°, p {p['p']:.3g})",
              f"- unpaired (Welch): {w['difference']:+.2f} ± {w['se']:.2f}° (p {w['p']:.3g})",
              f"- mean wall time per fill: {la} {c['wall_time_mean_s'][la]:.0f} s, {lb} {c['wall_time_mean_s'][lb]:.0f} s"]
    for lab, f in c["failed"].items():
        if f:
            lines.append(f"- failed in {lab} (not compared): " + ", ".join(f"{n} ({why})" for n, why in f))
    return "\n".join(lines) + "\n"


def plot(c, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 3.8))
    for lab, mk in zip(c["labels"], ("o", "s")):
        ks = sorted(c["angles"][lab])
        ax.plot(ks, [c["angles"][lab][k] for k in ks], mk + "-", label=lab)
    ax.axhspan(25.25 - 0.49, 25.25 + 0.49, color="0.85", label="physical 25.25 ± 0.49°")
    ax.set_xlabel("fill seed")
    ax.set_ylabel("repose angle (deg)")
    ax.legend(fontsize=8)
    p = c["paired"]
    ax.set_title(f"{c['labels'][1]} − {c['labels'][0]}: {p['difference']:+.2f} ± {p['se']:.2f}° (paired)", fontsize=9)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--out", default=None)
    ap.add_argument("--labels", default=None, help="a,b (default: the directory names)")
    args = ap.parse_args(argv)
    labels = tuple(args.labels.split(",")) if args.labels else (Path(args.a).name, Path(args.b).name)
    try:
        if len(labels) != 2:
            raise InputError("labels", f"must be two names separated by a comma, got {args.labels!r}")
        c = compare(args.a, args.b, labels)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    out = Path(args.out or Path(args.b).parent / "comparison")
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "comparison.md", markdown(c))
    atomic_write_json(out / "comparison.json", json.loads(json.dumps(c, default=float).replace("NaN", "null")))
    seeds = sorted(set(c["angles"][labels[0]]) | set(c["angles"][labels[1]]))
    atomic_write_text(out / "comparison.csv", "seed," + ",".join(labels) + "\n" + "".join(
        f"{k},{c['angles'][labels[0]].get(k, '')},{c['angles'][labels[1]].get(k, '')}\n" for k in seeds))
    plot(c, out / "comparison.png")
    print(out / "comparison.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
