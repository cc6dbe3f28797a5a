"""`make bench`: wall time, throughput and memory of the scenes at each tier (results/bench/).

    python -m seeddem.bench.scenes [--scenes lift,metering] [--tiers smoke,quick] [--repeats 3] [--threads 1,2]

Every run is fresh (a benchmark never reuses a cached result) and runs alone, one after the other: two
YADE jobs on 2 cores slow each other down. Per (scene, tier, threads) the medians over the repeats of:
wall time, the YADE process's CPU time, time steps per second, clump-steps and sphere-steps per second,
the share of wall time outside YADE's C++ engines (set-up, our PyRunner, checks, measurement, I/O) and
peak memory; the 1-min load average at the end of each run says how busy the machine was. Writes
results/bench/bench.json and bench.md (the table BENCHMARKS.md quotes). Repeats use seeds 1, 2, 3, ...

Scenes: ``lift`` = the cylinder lift with paper 1's calibrated parameters (clumps = seeds poured);
``metering`` = the fluted wheel at paper 2's operating point (r_w 3 mm, z_w 20, 47.85 r/min; clumps = seeds
put in over the run, of which the box holds its load at any time, so clump-steps/s is an upper bound).
"""
import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

from seeddem.errors import InputError
from seeddem.runs.runner import TIERS
from seeddem.io import atomic_write_json, atomic_write_text
from seeddem.lift.fills import PAPER1_CALIBRATED
from seeddem.metering.study import OPERATING_POINT
from seeddem.runs.runner import run_scene

# scene name -> (script, parameters besides tier/seed/threads, how many clumps and spheres a run has)
SCENES = {
    "lift": ("cylinder_lift.py", PAPER1_CALIBRATED,
             lambda r: (r.get("n_seeds_in", 0), r.get("n_seeds_in", 0) * r.get("n_spheres_per_seed", 0))),
    "metering": ("fluted_wheel.py", OPERATING_POINT,
                 lambda r: (r.get("n_in", 0), r.get("n_in", 0) * r.get("n_spheres_per_seed", 0))),
}


def metrics(result, threads):
    """One run's figures from its result JSON."""
    scene = result["scene"]
    key = next(k for k, (script, _, _) in SCENES.items() if Path(script).stem == scene)
    n_clumps, n_spheres = SCENES[key][2](result)
    wall = result["wall_time_s"]
    sps = result.get("steps_per_s") or result["steps"] / wall
    timing = result.get("timing", {})
    return {"wall_s": wall, "cpu_s": result.get("cpu_time_s"), "steps": result["steps"],
            "steps_per_s": sps, "clump_steps_per_s": sps * n_clumps, "sphere_steps_per_s": sps * n_spheres,
            "outside_engine_share": timing.get("outside_engine_share"),
            "python_share": timing.get("python_share"),
            "peak_rss_mib": result.get("peak_rss_mib"), "load_avg_1min": result.get("load_avg_1min"),
            "n_clumps": n_clumps, "n_spheres": n_spheres, "threads": threads,
            "dt_s": result["dt_s"], "sim_time_s": result["sim_time_s"]}


def median_row(rows):
    out = {}
    for k in rows[0]:
        vals = [r[k] for r in rows if isinstance(r.get(k), (int, float))]
        out[k] = statistics.median(vals) if vals else None
    return out


def bench(out_dir, scenes, tiers, repeats, threads_list, timeout=None, log=sys.stderr):
    out_dir = Path(out_dir)
    cases, failed, versions = [], [], set()
    total = len(scenes) * len(tiers) * len(threads_list) * repeats
    k = 0
    t0 = time.time()
    for scene in scenes:
        script, base, _ = SCENES[scene]
        for tier in tiers:
            for threads in threads_list:
                rows = []
                for rep in range(1, repeats + 1):
                    k += 1
                    wd = out_dir / "runs" / f"{scene}-{tier}-t{threads}-r{rep}"
                    print(f"[bench {k}/{total}, {time.time() - t0:.0f} s] {scene} {tier} threads={threads} "
                          f"repeat {rep}", file=log, flush=True)
                    r = run_scene(script, dict(base, fidelity=tier, seed=rep), wd, threads=threads,
                                  timeout=timeout)
                    if not r.ok:
                        failed.append({"scene": scene, "tier": tier, "threads": threads, "repeat": rep,
                                       "reason": r.reason})
                        continue
                    rows.append(metrics(r.result, threads))
                    versions.add(r.result.get("yade_version"))
                if rows:
                    cases.append({"scene": scene, "tier": tier, "threads": threads, "n_runs": len(rows),
                                  "median": median_row(rows), "runs": rows})
    report = {"machine": {"host": platform.node(), "cpus": os.cpu_count(), "platform": platform.platform()},
              "date": time.strftime("%Y-%m-%d %H:%M:%S"), "yade_version": ", ".join(sorted(v for v in versions if v)),
              "command": "python -m seeddem.bench.scenes " + " ".join(sys.argv[1:]),
              "cases": cases, "failed": failed}
    atomic_write_json(out_dir / "bench.json", report)
    atomic_write_text(out_dir / "bench.md", markdown(report))
    return report


def markdown(report):
    lines = [f"Benchmark of {report['date']} on {report['machine']['host']} ({report['machine']['cpus']} cores); "
             f"medians over the repeats; `{report['command']}`.", "",
             "| scene | tier | threads | runs | wall (s) | CPU (s) | steps/s | clump-steps/s | sphere-steps/s "
             "| outside C++ engines | peak RSS (MiB) | load avg |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for c in report["cases"]:
        m = c["median"]
        share = "" if m["outside_engine_share"] is None else f"{100 * m['outside_engine_share']:.1f} %"
        lines.append(f"| {c['scene']} | {c['tier']} | {c['threads']} | {c['n_runs']} | {m['wall_s']:.1f} | "
                     f"{m['cpu_s']:.1f} | {m['steps_per_s']:.0f} | {m['clump_steps_per_s']:.3g} | "
                     f"{m['sphere_steps_per_s']:.3g} | {share} | {m['peak_rss_mib']:.0f} | "
                     f"{m['load_avg_1min']:.2f} |")
    for f in report["failed"]:
        lines.append(f"\nFAILED: {f['scene']} {f['tier']} threads={f['threads']} repeat {f['repeat']}: {f['reason']}")
    return "\n".join(lines) + "\n"


def _csv_list(text, name, choices=None, kind=str):
    items = [kind(x) for x in text.split(",") if x.strip()]
    if not items:
        raise InputError(name, "must be a comma-separated list, got an empty one")
    if choices:
        bad = [x for x in items if x not in choices]
        if bad:
            raise InputError(name, f"must be among {', '.join(choices)}, got {', '.join(map(str, bad))}")
    return items


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", default="lift,metering")
    ap.add_argument("--tiers", default="smoke,quick")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--out", default="results/bench")
    ap.add_argument("--timeout", type=float, default=None)
    a = ap.parse_args(argv)
    try:
        scenes = _csv_list(a.scenes, "scenes", tuple(SCENES))
        tiers = _csv_list(a.tiers, "tiers", TIERS)
        try:
            threads = _csv_list(a.threads, "threads", kind=int)
        except ValueError:
            raise InputError("threads", f"must be integers like 1,2, got {a.threads!r}") from None
        if any(t < 1 or t > 64 for t in threads):
            raise InputError("threads", f"each must be in [1, 64], got {a.threads}")
        if not 1 <= a.repeats <= 20:
            raise InputError("repeats", f"must be in [1, 20], got {a.repeats}")
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    rep = bench(a.out, scenes, tiers, a.repeats, threads, a.timeout)
    print(markdown(rep))
    return 0 if not rep["failed"] else 1


if __name__ == "__main__":
    sys.exit(main())
