"""`make demo`: the main job on embedded defaults, written to results/demo/report.md and report.html.

The default is fast (about 6 minutes on this 2-core machine; it says so first):
 1. seed models: the committed shape-fidelity report of geometry/ (pictures);
 2. the papers' own tables analysed by the study tools (PB, Box-Behnken, L4, supplementary);
 3. the cylinder lift, live at `smoke` (2 fills), then at paper 1's scale from the archives: every archived
    lift study with paper 1's calibrated parameters, quoted with the code version and date that made it, and
    the three readings (image, surface, digital angle ruler) of its piles;
 4. the fluted-wheel meter, live at `smoke`, at paper 2's operating point (r_w 3 mm, z_w 20, 47.85 r/min);
 5. the sim-to-real gap diagnosis on the physical data: from its archive when one is committed, else the
    command that makes it (it runs an hour of simulations: `--full` runs it).
``--full``: sections 3 and 4 live at `quick` (3 fills; about an hour) and section 5 live.
    python -m seeddem.demo [--out results/demo] [--full] [--fidelity T] [--fills N] [--jobs 2]
"""
import argparse
import os
import re
import sys
import time
from pathlib import Path

from seeddem.errors import InputError
from seeddem.io import atomic_write_text
from seeddem.runs.runner import TIERS


def _rel(p, out):
    return os.path.relpath(p, out)


def section_geometry(out, build=False):
    """The seed models: the committed geometry/ report (``build``: rebuilt into the demo's directory)."""
    from seeddem import PROJECT_ROOT
    if build:
        from seeddem.geometry.cli import build_papers
        gdir = out / "geometry"
        build_papers(gdir, 1083.0, 0.3e-3).write()
    else:
        gdir = PROJECT_ROOT / "geometry"
    lines = ["## 1. Seed models", "",
             "Paper 1's bipyramid (5.50 mm joint face, apexes 4.22 / 1.31 mm) and paper 2's seed "
             "(6.35 × 4.12 × 3.90 mm), filled with spheres two ways: `paper` (0.3 mm fill, radii "
             "doubled, as paper 1's EDEM particle factory) and `fit` (N spheres optimised to the mesh). "
             "The clump mass follows `mass_basis` (the lift's default: the sphere union's, as EDEM).", ""]
    # the report's headings one level down, under this section
    lines += ["##" + l if l.startswith("#") else l
              for l in (gdir / "report" / "fidelity.md").read_text().splitlines()]
    pngs = sorted((gdir / "report").glob("paper1_*.png"))
    for p in pngs:
        if p.stem in ("paper1_fit8", "paper1_paper", "paper1_fit4"):
            lines += ["", f"![{p.stem}]({_rel(p, out)})"]
    return lines


def section_paper_tables(out):
    from seeddem.papers.study import run as analyse
    lines = ["", "## 2. The papers' own tables through the study tools", ""]
    for exp in ("pb", "bbd", "metering-l4", "metering-supplementary"):
        summary = analyse(exp, out / "paper_tables" / exp, source="paper")
        lines.append(f"- `{exp}`: [{_rel(summary, out)}]({_rel(summary, out)})")
    lines += ["", "Highlights: Table 3 reproduces from Table 2 (D effect 3.71, F −0.84, H 1.27); "
              "paper 1's equation (1) does not fit its own Table 5 (see `bbd/summary.md`); "
              "Table 8's range analysis reproduces (B > A > C)."]
    return lines


def section_lift(out, fidelity, fills, jobs):
    from seeddem.lift import fills as lift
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



def archived_lift_studies(archive_root):
    """{(archive, study): {n, tier, rolling_model, code_versions, dates, piles}} of every archived lift study
    run with paper 1's calibrated parameters (seed-seed mus 0.510, seed-steel mur 0.053): records of the code
    version that made them, quoted as such, never restored into a fit."""
    import json
    from seeddem.lift.fills import PAPER1_CALIBRATED
    out = {}
    for rj in sorted(Path(archive_root).glob("*/*/run.json")):
        rec = json.loads(rj.read_text())
        p = rec.get("params", {})
        if rec.get("script") != "cylinder_lift.py" or any(
                abs(float(p.get(k, -1)) - PAPER1_CALIBRATED[k]) > 1e-9 for k in ("mus_seed_seed", "mur_seed_wall",
                                                                                   "e_seed_wall")):
            continue
        res_path = rj.parent / "result.json"
        if not res_path.exists():
            continue
        res = json.loads(res_path.read_text())
        setting = json.dumps({k: v for k, v in p.items() if k not in ("seed", "description", "output")},
                             sort_keys=True, default=str)
        for study, _name in rec.get("used_by", []):
            key = (rj.parent.parent.name, study, setting)      # one row per setting (a sweep has several)
            g = out.setdefault(key, {"tier": rec.get("tier"), "rolling_model": p.get("rolling_model", "epsd"),
                                     "template": Path(p.get("template", "")).stem,
                                     "modulus_scale": p.get("modulus_scale"), "code_versions": set(),
                                     "dates": set(), "image": [], "surface": [], "piles": [], "seeds": []})
            g["code_versions"].add(rec.get("code_version", "?"))
            g["dates"].add(time.strftime("%Y-%m-%d", time.gmtime(rec.get("finished_at") or 0)))
            g["image"].append(res["repose_angle_deg"])
            g["surface"].append(res["repose_angle_surface_deg"])
            g["seeds"].append(res.get("n_seeds_in", 0))
            g["piles"].extend(sorted(rj.parent.glob("*_pile.csv"))[:1])
    return out


def section_archived_lift(out):
    """Paper 1's calibrated parameters at the archived tiers, with the three readings of each pile."""
    from seeddem import PROJECT_ROOT
    from seeddem.angle.ruler import measure_ruler
    from seeddem.angle.measure import read_pile_csv
    from seeddem.lift.fills import PHYSICAL_MEAN, PHYSICAL_SD, mean_sd
    studies = archived_lift_studies(PROJECT_ROOT / "archive")
    lines = ["", "### At the archived tiers (records, with the code version that made them)", "",
             f"Paper 1: EDEM 25.39°, physical {PHYSICAL_MEAN:.2f} ± {PHYSICAL_SD:.2f}° (five trials, "
             "digital angle ruler). Each row is one archived study at paper 1's calibrated parameters; "
             "`make restore` re-enters a study only where today's code would make the same runs.", "",
             "| archive / study | tier | seeds | template | modulus × | rolling model | fills | image (°) | "
             "surface (°) | ruler (°) | code version | made |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]

    def pm(m, sd, n):
        return f"{m:.2f} ± {sd:.2f}" if n > 1 else f"{m:.2f}"

    for (arch, study, _), g in sorted(studies.items(), key=lambda kv: (sum(kv[1]["seeds"]) / len(kv[1]["seeds"]),
                                                                        kv[0])):
        ruler = []
        for f in g["piles"]:
            try:
                ruler.append(measure_ruler(read_pile_csv(f))["repose_angle_ruler_deg"])
            except (ValueError, InputError):
                pass
        (im, isd), (sm, ssd), (rm, rsd) = mean_sd(g["image"]), mean_sd(g["surface"]), mean_sd(ruler)
        n = len(g["image"])
        lines.append(f"| {arch} / {Path(study).name} | {g['tier']} | {sum(g['seeds']) / n:.0f} | {g['template']} | "
                     f"{g['modulus_scale']:g} | {g['rolling_model']} | {n} | {pm(im, isd, n)} | {pm(sm, ssd, n)} | "
                     f"{pm(rm, rsd, len(ruler))} | {', '.join(sorted(g['code_versions']))} | "
                     f"{', '.join(sorted(g['dates']))} |")
    if not studies:
        lines.append("| (no archived lift study at paper 1's parameters) |" + " |" * 11)
    lines += ["", "Mean ± sd over fills. The full-cone tier (`make lift FIDELITY=full_cone`, paper 1's own scale) "
                  "appears here once its runs are archived (`archive/lift-full-cone`)."]
    return lines


def _f3(v):
    return "n/a" if v is None else f"{v:.3f}"


def section_metering(out, fidelity):
    """One fluted-wheel run at paper 2's operating point (r_w 3 mm, z_w 20, 47.85 r/min) against 3.79 g/s."""
    from seeddem.metering import study as metering
    from seeddem.papers import paperdata as P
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

def section_archived_metering():
    """Paper 2's speed sweep at the archived tiers: the rate per speed against Table 9, and the speed for 3.79 g/s."""
    from seeddem import PROJECT_ROOT
    from seeddem.metering.records import archived_speed_sweeps, sweep_line
    from seeddem.metering.study import paper_rate, replicate_means
    from seeddem.papers import paperdata as P
    lines = ["", "### Paper 2's speed sweep from the archives (records, with the code version that made them)", "",
             "r_w 3 mm, z_w 20, mean ± sd over the fills; `make restore FROM=archive/<name>` then `make metering` "
             "rebuilds the study's tables and plots where today's code would make the same runs.", ""]
    sweeps = archived_speed_sweeps(PROJECT_ROOT / "archive")
    for (arch, code), sw in sorted(sweeps.items()):
        fit, at_target = sweep_line(sw["points"])
        lines += [f"**{arch}** (code {code}, {', '.join(sorted(sw['dates']))})", "",
                  "| speed (r/min) | fills | rate (g/s) | seeds/s | paper 2 (g/s; Table 9, 3.79 at 47.85) | ours / paper 2 |",
                  "|---|---|---|---|---|---|"]
        seeds_per_s = {x: m for x, m, _, _ in replicate_means([(n, sps) for n, _, sps in sw["points"]])}
        for n, mean, fills, sd in replicate_means([(n, rate) for n, rate, _ in sw["points"]]):
            ref = paper_rate(n, 0.003, 20)[0] or (P.P2_TARGET_RATE_G_S if n == P.P2_TARGET_SPEED_RPM else None)
            lines.append(f"| {n:g} | {fills} | {mean:.3f}{f' ± {sd:.3f}' if fills > 1 else ''} | "
                         f"{seeds_per_s[n]:.1f} | {ref if ref else '—'} | {f'{mean / ref:.3f}' if ref else '—'} |")
        if fit is not None:
            lines += ["", f"Line through the means: {fit.slope:.4f} g/s per r/min, R = {fit.r:.3f}; 3.79 g/s at "
                          f"{at_target:.1f} r/min (paper 2: {P.P2_TARGET_SPEED_RPM} r/min).", ""]
    if not sweeps:
        lines.append("(no archived speed sweep)")
    return lines


def section_gap(out, jobs, live=False):
    """The sim-to-real gap diagnosis on the embedded physical data: live (``live``; an hour of smoke runs,
    cached in results/gap/_runs), else the archived report when one is committed."""
    from seeddem import PROJECT_ROOT
    t0 = time.time()
    lines = ["", "## 5. Sim-to-real gap diagnosis on the physical data", ""]
    if live:
        from seeddem.gap import realcase
        lines += ["Paper 2's sliding angles and restitution per material and paper 1's five repose trials; model "
                  "`per_material`, candidate effects: the whole library (smoke model).", ""]
        lines += realcase.run(out / "gap", jobs=1)
        lines += ["", f"(section wall time {time.time() - t0:.0f} s)"]
        return lines
    # the real case's reports, archived beside the runs that made them (archive/gap-<tier>/report/)
    summaries = sorted((PROJECT_ROOT / "archive").glob("gap-*/report/summary.md"))
    if summaries:
        best = next((p for p in summaries if p.parent.parent.name == "gap-quick"), summaries[-1])
        lines += [f"From `{_rel(best, PROJECT_ROOT)}` (a record of the code version named in it; "
                  f"`make restore FROM={_rel(best.parent.parent, PROJECT_ROOT)}` then `make gap DATA=physical "
                  f"TIER=...` rebuilds it without simulating):", ""]
        lines += ["##" + l if l.startswith("#") else l for l in _relink(best.read_text(), best.parent, out)]
    else:
        lines += ["No real-data gap report is archived yet. `make gap DATA=physical TIER=quick` makes one "
                  "(about 40 quick lifts, about 10 CPU-hours: 5-7 hours at JOBS=2, resumable); `make demo FULL=1` runs the smoke "
                  "one here (about an hour)."]
    return lines


def _relink(md, src_dir, out):
    """The lines of ``md`` (written in ``src_dir``) with its relative links made relative to ``out``, where
    the demo's report quotes it."""
    base = Path(os.path.relpath(src_dir, out)).as_posix()
    return re.sub(r"\]\((?![a-z]+:|/|#)([^)]+)\)", lambda m: f"]({base}/{m.group(1)})", md).splitlines()


FAST_EXPECTED_S = 360      # the fast demo on a 2-core machine: 473 s on a fresh clone beside 2-3 YADE jobs (README)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="results/demo")
    ap.add_argument("--full", action="store_true", help="the lift and meter live at quick, the gap diagnosis live "
                                                        "(about an hour and a half)")
    ap.add_argument("--fidelity", default=None, choices=TIERS, help="tier of the live runs (default smoke; --full quick)")
    ap.add_argument("--fills", type=int, default=None, help="live lift fills (default 2; --full 3)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--build-geometry", action="store_true", help="rebuild the seed models instead of showing "
                                                                 "the committed report")
    ap.add_argument("--skip-lift", action="store_true", help="no live lift")
    ap.add_argument("--skip-metering", action="store_true", help="no live fluted-wheel run")
    a = ap.parse_args(argv)
    fidelity = a.fidelity or ("quick" if a.full else "smoke")
    fills = a.fills or (3 if a.full else 2)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    expected = "about 90 minutes" if a.full else f"about {FAST_EXPECTED_S // 60} minutes"
    print(f"demo: expected duration {expected} on a 2-core machine with nothing else running "
          f"({'--full' if a.full else 'fast default; --full for the quick-tier runs and the live gap diagnosis'})",
          file=sys.stderr, flush=True)
    t0 = time.time()
    try:
        lines = ["# seeddem demo", ""]
        print("demo: seed models ...", file=sys.stderr, flush=True)
        lines += section_geometry(out, build=a.build_geometry)
        print("demo: paper tables ...", file=sys.stderr, flush=True)
        lines += section_paper_tables(out)
        if not a.skip_lift:
            print(f"demo: cylinder lift, {fills} fills at {fidelity} ...", file=sys.stderr, flush=True)
            lines += section_lift(out, fidelity, fills, a.jobs)
        else:
            lines += ["", "## 3. Cylinder lift, paper 1's calibrated parameters"]
        print("demo: archived lift studies ...", file=sys.stderr, flush=True)
        lines += section_archived_lift(out)
        if not a.skip_metering:
            print(f"demo: fluted-wheel meter at {fidelity} ...", file=sys.stderr, flush=True)
            lines += section_metering(out, fidelity)
        lines += section_archived_metering()
        print("demo: sim-to-real gap diagnosis ...", file=sys.stderr, flush=True)
        lines += section_gap(out, a.jobs, live=a.full)
        lines += ["", f"Total demo wall time: {time.time() - t0:.0f} s (expected {expected}).", ""]
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    from seeddem.reports.html import to_html
    md = "\n".join(lines)
    report = atomic_write_text(out / "report.md", md)
    page = atomic_write_text(out / "report.html", to_html(md, out, title="seeddem demo"))
    print(report)
    print(f"demo: done in {time.time() - t0:.0f} s; open {page.resolve()} in a browser", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
