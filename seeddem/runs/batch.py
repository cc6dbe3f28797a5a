"""The yade-batch runner: the study's missing runs as one yade-batch table, results into the catalogue.

``run_study(..., runner="batch")`` (``RUNNER=batch``) writes ``<study>/batch_todo.table`` (the lines of
``batch.table`` still to run, an ``output`` column pointing at each run's ``runs/<name>/result.json``), runs

    yade-batch -jJOBS --job-threads THREADS --plot-update 0 --log runs/@/yade.log batch_todo.table SCENE.py

in the study directory and reads each run's result file. yade-batch exits 0 even when jobs fail, so a run
is done only if its result file says ``done`` and holds no NaN; a missing result is a failed run with the
tail of its log. yade-batch has no per-job timeout: the whole batch is stopped after ``timeout`` x
ceil(runs / jobs) (+ 60 s) and unfinished runs are failed as timeouts. No automatic retry here.
"""
import json
import math
import os
import signal
import subprocess
import time
from pathlib import Path

from seeddem.errors import InputError
from seeddem.runs.runner import RunResult, _contains_nan, _tail, fault_kind


def run_batch(cat, owner, todo, study_dir, jobs, threads, timeout, prog):
    scripts = {str(r.script) for r in todo}
    if len(scripts) != 1:
        raise InputError("runner", f"yade-batch runs one scene script per table; this study has {sorted(scripts)}")
    script = scripts.pop()
    from seeddem.runs.study import write_batch_table
    claimed, elsewhere = [], []
    for r in todo:
        st = cat.claim(r.key, owner, "batch")
        (claimed if st == "claimed" else elsewhere).append(r)
    for r in elsewhere:
        yield r, RunResult(status="failed", reason="interrupted: another runner holds this run; run the study "
                                                   "again when it has finished", workdir=r.wd, params=r.params)
    if not claimed:
        return
    for r in claimed:
        r.wd.mkdir(parents=True, exist_ok=True)
        (r.wd / "result.json").unlink(missing_ok=True)
        (r.wd / "key.txt").unlink(missing_ok=True)
        prog.event(f"{r.name}: queued in yade-batch", start=True)
    study_dir = Path(study_dir)
    todo_table = write_batch_table(study_dir, claimed, name="batch_todo.table")
    cmd = ["yade-batch", f"-j{jobs}", "--job-threads", str(threads), "--plot-update", "0",
           "--log", "runs/@/yade.log", todo_table.name, script]
    limit = None if not timeout else timeout * math.ceil(len(claimed) / jobs) + 60
    t0 = time.time()
    with open(study_dir / "yade-batch.log", "w") as blog:
        proc = subprocess.Popen(cmd, cwd=str(study_dir), stdout=blog, stderr=subprocess.STDOUT,
                                start_new_session=True)
        try:
            proc.wait(timeout=limit)
            timed_out = False
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            timed_out = True
    wall = time.time() - t0
    for r in claimed:
        log = r.wd / "yade.log"
        rr = RunResult(status="failed", workdir=r.wd, log_path=log, params=r.params,
                       wall_time_s=wall / max(1, len(claimed)) * min(jobs, len(claimed)))
        data = None
        try:
            data = json.loads((r.wd / "result.json").read_text())
        except OSError:
            pass
        except ValueError as e:
            rr.reason = f"result: unreadable JSON ({e})"
        if rr.reason:
            pass
        elif data is None:
            rr.reason = (f"timeout: yade-batch stopped after {limit:.0f} s" if timed_out else
                         f"exit status (yade-batch job failed, no result: {_tail(log)})")
        elif data.get("status") != "done":
            rr.reason = data.get("reason", "result status is not 'done'")
        elif _contains_nan(data):
            rr.reason = "nan: the result contains NaN or infinite values"
        else:
            rr.status, rr.result, rr.returncode = "done", data, 0
            rr.wall_time_s = data.get("wall_time_s", rr.wall_time_s)
            (r.wd / "key.txt").write_text(r.legacy_key + "\n")
        fault = fault_kind(rr.reason) or ("scene" if not rr.ok else "")
        cat.finish(r.key, owner, rr.status, rr.reason, fault, rr.wall_time_s, r.wd, log)
        prog.event(f"{r.name}: {'done' if rr.ok else 'FAILED (' + rr.reason + ')'}", wall=rr.wall_time_s, ok=rr.ok)
        yield r, rr
