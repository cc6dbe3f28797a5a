"""`make lift-trend`: does the repose angle rise with seed-seed friction and with rolling friction?

Three levels of each sweep (mus seed-seed 0.2 / 0.5 / 0.8; mur seed-steel 0 / 0.05 / 0.15; mur seed-seed
0 / 0.01 / 0.2), the others at the centre (mus 0.5, mur seed-steel 0.05, mur seed-seed 0.01, the rest paper
1's calibrated values; the centre shared by the sweeps), several random fills each, at a tier (smoke by
default). Writes results/lift-trend/<tier>/trend.csv, trend.md and trend.png; the summary says
whether each sweep's means increase strictly, and by how much relative to the fill-to-fill sd.
"""
import argparse
import sys
from pathlib import Path

from seeddem.io import atomic_savefig, atomic_write_text
from seeddem.lift.fills import PAPER1_CALIBRATED, mean_sd
from seeddem.runs.study import run_study
from seeddem.runs.runner import TIERS

SWEEPS = {"mus_seed_seed": (0.2, 0.5, 0.8), "mur_seed_wall": (0.0, 0.05, 0.15), "mur_seed_seed": (0.0, 0.01, 0.2)}
CENTRE = {"mus_seed_seed": 0.5, "mur_seed_wall": 0.05, "mur_seed_seed": 0.01}
_SHORT = {"mus_seed_seed": "mus", "mur_seed_wall": "murw", "mur_seed_seed": "murs"}


def setting(name, v):
    """The parameters of one level: the centre with ``name`` at ``v``."""
    return dict(CENTRE, **{name: v})


def label(p):
    """Run-name stem of a setting: every swept parameter with its value (mus0.50_murw0.050_murs0.010)."""
    return "_".join(f"{_SHORT.get(k, k)}{p[k]:.{2 if k == 'mus_seed_seed' else 3}f}" for k in CENTRE)


def trend_runs(fidelity, fills):
    settings = {}
    for name, levels in SWEEPS.items():
        for v in levels:
            p = setting(name, v)
            settings[label(p)] = p
    runs = []
    for key, p in sorted(settings.items()):
        for k in range(1, fills + 1):
            runs.append((f"{key}_fill{k}", dict(PAPER1_CALIBRATED, **p, fidelity=fidelity, seed=k)))
    return runs


def sweep_table(results, fills):
    rows = []
    for name, levels in SWEEPS.items():
        for v in levels:
            key = label(setting(name, v))
            rs = [results[f"{key}_fill{k}"] for k in range(1, fills + 1)]
            ok = [r.result for r in rs if r.ok]
            img = [r["repose_angle_deg"] for r in ok]
            surf = [r["repose_angle_surface_deg"] for r in ok]
            rows.append({"sweep": name, "level": v, "n_done": len(ok),
                         "failed": [r.reason for r in rs if not r.ok],
                         "image": img, "surface": surf,
                         "image_mean_sd": mean_sd(img), "surface_mean_sd": mean_sd(surf)})
    return rows


def step_sizes(sub, est):
    """(difference, difference / its standard error) between consecutive levels of one sweep."""
    out = []
    for a, b in zip(sub, sub[1:]):
        va, vb = a[est], b[est]
        (ma, sa), (mb, sb) = a[f"{est}_mean_sd"], b[f"{est}_mean_sd"]
        se = (sa ** 2 / max(1, len(va)) + sb ** 2 / max(1, len(vb))) ** 0.5
        out.append((mb - ma, (mb - ma) / se if se > 0 else float("inf")))
    return out


def strictly_increasing(values):
    return all(b > a for a, b in zip(values, values[1:]))


def run(out, fidelity="smoke", fills=3, jobs=1, log=sys.stderr):
    out = Path(out)
    results = run_study("cylinder_lift.py", trend_runs(fidelity, fills), out, jobs=jobs, log=log)
    return report(out, sweep_table(results, fills), fidelity, fills)


def report(out, rows, fidelity, fills):
    """trend.csv, trend.md, trend.png from the sweep rows; returns (rows, verdict)."""
    out = Path(out)
    csv = ["sweep,level,n_done,image_mean_deg,image_sd_deg,surface_mean_deg,surface_sd_deg"]
    md = [f"# Repose-angle trends, `{fidelity}` tier, {fills} fills per level", "",
          "| sweep | level | fills done | image angle (deg) | surface angle (deg) |", "|---|---|---|---|---|"]
    for r in rows:
        (im, isd), (sm, ssd) = r["image_mean_sd"], r["surface_mean_sd"]
        csv.append(f"{r['sweep']},{r['level']},{r['n_done']},{im:.3f},{isd:.3f},{sm:.3f},{ssd:.3f}")
        md.append(f"| {r['sweep']} | {r['level']} | {r['n_done']} | {im:.2f} ± {isd:.2f} | {sm:.2f} ± {ssd:.2f} |")
    verdict = {}
    md.append("")
    for name in SWEEPS:
        sub = [r for r in rows if r["sweep"] == name]
        for est in ("image", "surface"):
            means = [r[f"{est}_mean_sd"][0] for r in sub]
            verdict[(name, est)] = strictly_increasing(means) and all(r["n_done"] == fills for r in sub)
            steps = ", ".join(f"{d:+.2f}° ({z:+.1f} se)" for d, z in step_sizes(sub, est))
            md.append(f"- {name}, {est} estimator: means {', '.join(f'{m:.2f}' for m in means)} → "
                      f"{'strictly increasing' if verdict[(name, est)] else 'NOT strictly increasing'}; "
                      f"steps {steps}")
    md.append("")
    md.append("A step is the difference of two level means; se = its standard error from the fill-to-fill "
              "standard deviations, sqrt(sd1²/n1 + sd2²/n2). A step under 2 se is within the fill noise.")
    failed = [(r["sweep"], r["level"], why) for r in rows for why in r["failed"]]
    if failed:
        md += ["", "Failed runs (not averaged): " + "; ".join(f"{a}={b}: {c}" for a, b, c in failed)]
    atomic_write_text(out / "trend.csv", "\n".join(csv) + "\n")
    atomic_write_text(out / "trend.md", "\n".join(md) + "\n")
    _plot(rows, out / "trend.png", fidelity)
    return rows, verdict


def _plot(rows, path, fidelity):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(SWEEPS), figsize=(4.5 * len(SWEEPS), 3.6), squeeze=False)
    axes = axes[0]
    for ax, name in zip(axes, SWEEPS):
        sub = [r for r in rows if r["sweep"] == name]
        for est, mk in (("image", "o"), ("surface", "s")):
            x = [r["level"] for r in sub]
            ax.errorbar(x, [r[f"{est}_mean_sd"][0] for r in sub], yerr=[r[f"{est}_mean_sd"][1] for r in sub],
                        marker=mk, capsize=3, label=est)
            for r in sub:
                ax.plot([r["level"]] * len(r[est]), r[est], mk, ms=3, alpha=0.3, color="k")
        ax.set_xlabel(name)
        ax.set_ylabel("repose angle (deg)")
        ax.legend(fontsize=8)
    fig.suptitle(f"repose angle against friction ({fidelity}; mean ± sd over fills, dots: fills)", fontsize=9)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--fidelity", default="smoke", choices=TIERS)
    ap.add_argument("--fills", type=int, default=3)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    out = a.out or f"results/lift-trend/{a.fidelity}"
    rows, verdict = run(out, a.fidelity, a.fills, a.jobs)
    print(Path(out) / "trend.md")
    for (name, est), ok in verdict.items():
        print(f"{name} ({est}): {'strictly increasing' if ok else 'not strictly increasing'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
