"""Run a set of independent scene runs: resumable, job-parallel, failures kept apart.

Each run has a name and a parameter dict; it runs in ``<study_dir>/runs/<name>/`` through
``seeddem.runner.run_scene``. A run whose ``result.json`` is already there with status ``done``
and the same parameters (content hash) is not run again, so an interrupted study re-run does only
what is missing. Failed runs are returned with their reason and never mixed into the results.
"""
import hashlib
import json
import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

from .runner import RunResult, run_scene, validate_params


def params_hash(script, params):
    blob = json.dumps({"scene": Path(script).stem, "params": params}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _cached(workdir, key):
    f = workdir / "result.json"
    k = workdir / "key.txt"
    if f.exists() and k.exists() and k.read_text().strip() == key:
        try:
            data = json.loads(f.read_text())
        except ValueError:
            return None
        if data.get("status") == "done":
            return RunResult(status="done", result=data, workdir=workdir, returncode=0,
                             log_path=workdir / "yade.log", wall_time_s=data.get("wall_time_s", 0.0))
    return None


def run_study(script, runs, study_dir, jobs=1, threads=1, timeout=None, log=sys.stderr):
    """runs: list of (name, params). Returns {name: RunResult} in the given order."""
    study_dir = Path(study_dir)
    for name, params in runs:            # all input checked before anything runs
        validate_params(script, params)
    names = [n for n, _ in runs]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(f"runs: duplicated run names {dup}")
    out, todo = {}, []
    for name, params in runs:
        wd = study_dir / "runs" / name
        key = params_hash(script, params)
        hit = _cached(wd, key)
        if hit is not None:
            out[name] = hit
        else:
            todo.append((name, params, wd, key))
    t0 = time.time()
    n_done = len(out)
    n_fail = 0
    total = len(runs)

    def one(item):
        name, params, wd, key = item
        wd.mkdir(parents=True, exist_ok=True)
        (wd / "key.txt").unlink(missing_ok=True)
        r = run_scene(script, params, wd, threads=threads, timeout=timeout, validate=False)
        if r.ok:
            (wd / "key.txt").write_text(key + "\n")
        return name, r

    if log:
        print(f"study {study_dir}: {total} runs, {len(out)} already done, {len(todo)} to run, "
              f"{jobs} job(s)", file=log, flush=True)
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        futures = [pool.submit(one, item) for item in todo]
        for fut in as_completed(futures):
            name, r = fut.result()
            out[name] = r
            if r.ok:
                n_done += 1
            else:
                n_fail += 1
            if log:
                el = time.time() - t0
                finished = n_done + n_fail - (total - len(todo))
                eta = el / max(1, finished) * (len(todo) - finished)
                state = "done" if r.ok else f"FAILED ({r.reason})"
                print(f"  [{n_done} done, {n_fail} failed, {total - n_done - n_fail} left, "
                      f"ETA {eta:.0f} s] {name}: {state} in {r.wall_time_s:.0f} s", file=log, flush=True)
    return {n: out[n] for n in names}
