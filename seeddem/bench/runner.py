"""Local runner scaling (issue 7): one study of N smoke runs with 1 job, then with J jobs.

    python -m seeddem.bench.runner [--scene drop_pile.py] [--runs 8] [--jobs 2] [--out results/bench_runner]
    make bench-runner

Both studies run the same runs (same seeds) in fresh study directories with fresh catalogues, so nothing
is reused. Reported: wall time of each study, the ratio, summed CPU time of the YADE processes (user +
system, from the children's rusage), the machine's load average before and after each study (other
people's YADE runs share the cores: a busy machine inflates the 2-job time), and whether both studies gave
identical tables. Writes ``<out>/bench.json`` and ``<out>/bench.md``.
"""
import argparse
import json
import os
import resource
import shutil
import sys
import time
from pathlib import Path

from seeddem import RESULTS_DIR
from seeddem.io import atomic_write_json, atomic_write_text
from seeddem.runs.study import run_study, study_table

COLUMNS = ("n_on_plate", "n_lost", "rest_time_s", "max_speed_m_s", "params.seed")


def _load():
    return [round(float(x), 2) for x in Path("/proc/loadavg").read_text().split()[:3]]


def _cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def one(scene, runs, out, jobs, timeout):
    d = out / f"jobs{jobs}"
    shutil.rmtree(d, ignore_errors=True)
    load0, cpu0, t0 = _load(), _cpu(), time.time()
    res = run_study(scene, runs, d / "study", jobs=jobs, threads=1, timeout=timeout, catalogue=d / "catalogue.sqlite",
                    log=sys.stderr)
    wall, cpu, load1 = time.time() - t0, _cpu() - cpu0, _load()
    failed = {n: r.reason for n, r in res.items() if not r.ok}
    return {"jobs": jobs, "wall_s": round(wall, 1), "cpu_s": round(cpu, 1), "load_before": load0,
            "load_after": load1, "failed": failed,
            "run_wall_s": [round(r.wall_time_s, 1) for r in res.values()]}, study_table(res, COLUMNS)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m seeddem.bench.runner")
    ap.add_argument("--scene", default="drop_pile.py")
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--timeout", type=float, default=900)
    ap.add_argument("--out", default=str(RESULTS_DIR / "bench_runner"))
    a = ap.parse_args(argv)
    out = Path(a.out)
    runs = [(f"r{k:02d}", {"fidelity": "smoke", "seed": k}) for k in range(1, a.runs + 1)]
    r1, t1 = one(a.scene, runs, out, 1, a.timeout)
    rj, tj = one(a.scene, runs, out, a.jobs, a.timeout)
    rec = {"scene": a.scene, "tier": "smoke", "runs": a.runs, "cores": os.cpu_count(), "one_job": r1,
           f"{a.jobs}_jobs": rj, "ratio": round(rj["wall_s"] / r1["wall_s"], 3),
           "cpu_ratio": round(rj["cpu_s"] / max(1e-9, r1["cpu_s"]), 3), "identical_tables": t1 == tj,
           "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}
    atomic_write_json(out / "bench.json", rec)
    md = [f"# Local runner scaling: {a.runs} `smoke` runs of {a.scene}, {os.cpu_count()} cores ({rec['date']})", "",
          "| jobs | wall (s) | summed CPU of the YADE runs (s) | load avg before -> after (1/5/15 min) | failed |",
          "|---|---|---|---|---|"]
    for r in (r1, rj):
        md.append(f"| {r['jobs']} | {r['wall_s']} | {r['cpu_s']} | {r['load_before']} -> {r['load_after']} | "
                  f"{len(r['failed'])} |")
    md += ["", f"ratio (wall, {a.jobs} jobs / 1 job): **{rec['ratio']}** (target <= 0.6); CPU ratio {rec['cpu_ratio']}; "
           f"identical result tables: {rec['identical_tables']}"]
    atomic_write_text(out / "bench.md", "\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
