"""`make demo`: the main job on embedded defaults, written to results/demo/report.md.

Sections (each a real computation, none read from a cache of results):
 1. seed models: meshes, clump templates and their shape fidelity (pictures);
 2. the papers' own tables analysed by the study tools (PB, Box-Behnken, L4, speed lines);
 3. the cylinder lift at `quick` fidelity with paper 1's calibrated parameters, 3 fills, against
    the physical 25.25 +- 0.49 deg.
    python -m seeddem.demo [--out results/demo] [--fidelity quick] [--fills 3] [--jobs 2]
"""
import argparse
import os
import sys
import time
from pathlib import Path

from .errors import InputError
from .io import atomic_write_text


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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="results/demo")
    ap.add_argument("--fidelity", default="quick", choices=("smoke", "quick", "paper"))
    ap.add_argument("--fills", type=int, default=3)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--skip-lift", action="store_true", help="only the seconds-long sections")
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
        lines += ["", f"Total demo wall time: {time.time() - t0:.0f} s.", ""]
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    report = atomic_write_text(out / "report.md", "\n".join(lines))
    print(report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
