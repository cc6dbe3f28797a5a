"""`make demo`: the main job on embedded defaults, written to results/demo/report.md.

Sections (each a real computation, none read from a cache of results):
 1. seed models: meshes, clump templates and their shape fidelity (pictures);
 2. the papers' own tables analysed by the study tools (PB, Box-Behnken, L4, speed lines);
 3. the cylinder lift at `quick` fidelity with paper 1's calibrated parameters, 3 fills, against
    the physical 25.25 +- 0.49 deg;
 4. the fluted-wheel seed meter at `quick` fidelity at paper 2's operating point (r_w 3 mm, z_w 20,
    47.85 r/min) against its 3.79 g/s (--skip-metering leaves it out).
    python -m seeddem.demo [--out results/demo] [--fidelity quick] [--fills 3] [--jobs 2]
"""
import argparse
import os
import sys
import time
from pathlib import Path

from .errors import InputError
from .io import atomic_write_text
from .runner import TIERS


def _rel(p, out):
    return os.path.relpath(p, out)


def section_geometry(out):
    from .cli_geometry import build_papers
    gdir = out / "geometry"
    outs = build_papers(gdir, 1083.0, 0.3e-3)
    outs.write()
    lines = ["## 1. Seed models", "",
             "Paper 1's bipyramid (5.50 mm joint face, apexes 4.22 / 1.31 mm) and paper 2's seed "
             "(6.35 × 4.12 × 3.90 mm), filled with spheres two ways: `paper` (0.3 mm fill, radii "
             "doubled, as paper 1's EDEM particle factory) and `fit` (N spheres optimised to the mesh). "
             "In YADE every clump gets the mesh's mass (1083 kg/m³ × volume) and inertia.", ""]
    # the report's headings one level down, under this section
    lines += ["##" + l if l.startswith("#") else l
              for l in (gdir / "report" / "fidelity.md").read_text().splitlines()]
    pngs = sorted((gdir / "report").glob("paper1_*.png"))
    for p in pngs:
        if p.stem in ("paper1_fit8", "paper1_paper", "paper1_fit4"):
            lines += ["", f"![{p.stem}]({_rel(p, out)})"]
    return lines


def section_paper_tables(out):
    from .study_paper import run as analyse
    lines = ["", "## 2. The papers' own tables through the study tools", ""]
    for exp in ("pb", "bbd", "metering-l4", "metering-supplementary"):
        summary = analyse(exp, out / "paper_tables" / exp, source="paper")
        lines.append(f"- `{exp}`: [{_rel(summary, out)}]({_rel(summary, out)})")
    lines += ["", "Highlights: Table 3 reproduces from Table 2 (D effect 3.71, F −0.84, H 1.27); "
              "paper 1's equation (1) does not fit its own Table 5 (see `bbd/summary.md`); "
              "Table 8's range analysis reproduces (B > A > C)."]
    return lines


def section_lift(out, fidelity, fills, jobs):
    from . import lift
    t0 = time.time()
    s = lift.run(out / "lift", fidelity=fidelity, fills=fills, jobs=jobs)
    lines = ["", f"## 3. Cylinder lift at `{fidelity}` fidelity, paper 1's calibrated parameters", ""]
    lines += (out / "lift" / "summary.md").read_text().splitlines()[2:]
    for name in sorted(p.name for p in (out / "lift" / "runs").iterdir())[:1]:
        img = out / "lift" / "runs" / name / "angle_image.png"
        if img.exists():
            lines += ["", f"![pile side view, {name}]({_rel(img, out)})"]
    if (out / "lift" / "energy.png").exists():
        lines += ["", f"![energy trace]({_rel(out / 'lift' / 'energy.png', out)})"]
    lines += ["", f"(section wall time {time.time() - t0:.0f} s)"]
    return lines



def _f3(v):
    return "n/a" if v is None else f"{v:.3f}"


def section_metering(out, fidelity):
    """One fluted-wheel run at paper 2's operating point (r_w 3 mm, z_w 20, 47.85 r/min) against 3.79 g/s."""
    from . import metering
    from . import paperdata as P
    t0 = time.time()
    r = metering.run_one(out / "metering", fidelity=fidelity, log=None)
    lines = ["", f"## 4. Fluted-wheel seed meter at `{fidelity}` fidelity, paper 2's operating point", ""]
    if not r.ok:
        return lines + [f"**Run failed:** {r.reason} (log: {_rel(r.log_path, out)})"]
    res = r.result
    tgt = P.P2_TARGET_RATE_G_S
    lines += ["r_w 3 mm, z_w 20, 47.85 r/min (paper 2: 3.79 g/s there, from its EDEM speed sweep); paper 2's linear "
              "spring-dashpot (Tables 5-6), the paper-2 seed as a clump, seeds counted below the outlet.", "",
              "| quantity | value |", "|---|---|",
              f"| metering rate (g/s) | **{res['metering_rate_g_s']:.3f}** (target {tgt:g}; ours / target "
              f"{res['metering_rate_g_s'] / tgt:.3f}) |",
              f"| sd, CV over {len(res['subwindow_rates_g_s'])} sub-windows | {res['rate_sd_g_s']:.3f} g/s, "
              f"{_f3(res['rate_cv'])} |",
              f"| CV over single groove periods (pulsation) | {_f3(res['groove_period_cv'])} |",
              f"| seeds per groove | {res['seeds_per_groove']:.2f} |",
              f"| groove fill (mass per rev / (density x groove volume)) | {res['groove_fill_fraction']:.3f} |",
              f"| start-up excluded, window (s) | {res['startup_s']:.2f}, {res['window_s']:.2f} |",
              f"| seeds in = in device + counted + lost | {res['n_in']} = {res['n_in_device']} + {res['n_counted']} + "
              f"{res['n_lost']} ({'closes' if res['mass_balance_closes'] else 'OPEN'}) |",
              f"| seeds left in the box | {res['n_in_box_end']} |",
              f"| wall / CPU time, steps/s | {res['wall_time_s']:.0f} s / {res['cpu_time_s']:.0f} s, "
              f"{res['steps_per_s']:.0f} |"]
    png = Path(r.workdir) / "snapshot.png"
    if png.exists():
        lines += ["", f"![the device in operation]({_rel(png, out)})"]
    lines += ["", f"(section wall time {time.time() - t0:.0f} s; the studies: `make metering-l4`, "
              "`make metering-supplementary`, `make metering-speed`)"]
    return lines

def section_gap(out, jobs):
    """Issue 6: the sim-to-real gap diagnosis on the embedded physical data, both ways round (smoke model;
    runs cached in results/gap/_runs)."""
    from .gap import realcase
    t0 = time.time()
    lines = ["", "## 5. Sim-to-real gap diagnosis on the physical data (smoke model)", "",
             "Paper 2's sliding angles and restitution per material and paper 1's five repose trials; model "
             "`per_material` (seed-seed and per-material seed-wall friction and restitution), candidate effects "
             "`rolling_resistance`, `shape`, `size_dispersion`, `moisture_cohesion`, `wall_friction`.", ""]
    lines += realcase.run(out / "gap", jobs=1)
    lines += ["", f"(section wall time {time.time() - t0:.0f} s)"]
    return lines


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="results/demo")
    ap.add_argument("--fidelity", default="quick", choices=TIERS)
    ap.add_argument("--fills", type=int, default=3)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--skip-lift", action="store_true", help="only the seconds-long sections")
    ap.add_argument("--skip-metering", action="store_true", help="no fluted-wheel run")
    ap.add_argument("--skip-gap", action="store_true", help="no gap diagnosis (issue 6)")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    try:
        lines = ["# seeddem demo", ""]
        print("demo: seed models ...", file=sys.stderr, flush=True)
        lines += section_geometry(out)
        print("demo: paper tables ...", file=sys.stderr, flush=True)
        lines += section_paper_tables(out)
        if not a.skip_lift:
            print(f"demo: cylinder lift, {a.fills} fills at {a.fidelity} ...", file=sys.stderr, flush=True)
            lines += section_lift(out, a.fidelity, a.fills, a.jobs)
        if not a.skip_metering:
            print(f"demo: fluted-wheel meter at {a.fidelity} ...", file=sys.stderr, flush=True)
            lines += section_metering(out, a.fidelity)
        if not a.skip_gap:
            print("demo: sim-to-real gap diagnosis on the physical data ...", file=sys.stderr, flush=True)
            lines += section_gap(out, a.jobs)
        lines += ["", f"Total demo wall time: {time.time() - t0:.0f} s.", ""]
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    report = atomic_write_text(out / "report.md", "\n".join(lines))
    print(report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
