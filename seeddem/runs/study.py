"""Run a set of independent scene runs: catalogued, resumable, job-parallel or distributed, faults kept apart.

``run_study(script, runs, study_dir, jobs, threads, timeout, log)`` runs every ``(name, params)`` (or
``(name, params, script)``) in ``<study_dir>/runs/<name>/`` and returns ``{name: RunResult}`` in the given
order. Every run is recorded in the run catalogue (``seeddem.runs.catalogue``, ``results/catalogue.sqlite``)
under the content hash of everything that determines it:

* a run already ``done`` there (in this study or any other, its result file intact) is never run again;
  a study re-run after an interruption (even a SIGKILLed runner) runs only what is missing; a run that a
  live runner elsewhere is executing is waited for, not duplicated;
* results land atomically (the scene writes ``result.json`` by write-then-rename; the Dask client too);
* a failed run keeps its reason, fault class and log; a crash, a hang (timeout) or a lost result is
  retried once (``retries``), a NaN, an explosion, escaping seeds, bad input or a scene's own verdict
  are not (the same seed gives the same failure); failed runs are never results (``RunResult.result`` is
  None) and are run again by the next study invocation;
* runners: ``local`` (``jobs`` YADE processes of ``threads`` threads each, default from ``$JOBS`` /
  ``$THREADS``), ``dask`` (``scheduler='tcp://host:8786'`` or a ``client``; each task runs YADE in a
  subprocess on a worker and the client writes the catalogue) or ``batch`` (``yade-batch`` on the study's
  ``batch.table``). Defaults come from ``$SEEDDEM_RUNNER`` / ``$RUNNER`` and ``$SCHEDULER``, so every
  ``make`` study target takes ``RUNNER=dask SCHEDULER=...``;
* draining: while a file ``<study_dir>/DRAIN`` exists the local runner starts no new run (the running ones
  finish and are recorded; the others fail 'not run: drained', fault class ``not_run``, and run on the next
  invocation once the file is gone). A session that must end soon loses no run half-done.

Every study also gets ``<study_dir>/batch.table``: the same runs as a yade-batch table, and
``<study_dir>/study.json``: each run's key, status, reason and attempts.
"""
import hashlib
import json
import os
import shutil
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

from seeddem.runs import catalogue as catmod
from seeddem.runs import checkpoints
from seeddem.errors import InputError
from seeddem.io import atomic_write_json, atomic_write_text, rewrite_strings
from seeddem.runs.runner import RunResult, fault_kind, retryable, run_scene, validate_params


DRAIN = "DRAIN"


def drained(study_dir, r):
    """The 'not run' result of a run the study did not start because ``<study_dir>/DRAIN`` exists."""
    return RunResult(status="failed", reason=f"not run: drained ({Path(study_dir) / DRAIN} exists; remove it "
                     "and run the study again to resume)", workdir=r.wd, params=r.params)


def params_hash(script, params):
    """The pre-catalogue per-run key (``key.txt``); still written, so older studies and tools stay valid."""
    blob = json.dumps({"scene": Path(script).stem, "params": params}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _read_done(path):
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and data.get("status") == "done" else None


def _result(workdir, data):
    workdir = Path(workdir)
    return RunResult(status="done", result=data, workdir=workdir, returncode=0,
                     log_path=workdir / "yade.log", wall_time_s=data.get("wall_time_s", 0.0))


def _cached(workdir, key):
    """A done result in ``workdir`` whose ``key.txt`` matches ``key`` (pre-catalogue cache), else None."""
    f = workdir / "result.json"
    k = workdir / "key.txt"
    if f.exists() and k.exists() and k.read_text().strip() == key:
        data = _read_done(f)
        if data is not None:
            return _result(workdir, data)
    return None


class _Run:
    __slots__ = ("name", "script", "params", "full", "key", "comp", "wd", "legacy_key")

    def __init__(self, name, script, params, full, key, comp, wd, legacy_key):
        self.name, self.script, self.params, self.full = name, script, params, full
        self.key, self.comp, self.wd, self.legacy_key = key, comp, wd, legacy_key


def _env_int(name, default):
    v = os.environ.get(name, "").strip()
    try:
        return int(v) if v else default
    except ValueError:
        raise InputError(name, f"must be an integer, got {v!r}") from None


def default_jobs(threads=1):
    """One single-threaded YADE per core (``$JOBS`` overrides)."""
    return _env_int("JOBS", max(1, (os.cpu_count() or 1) // max(1, threads)))


class Progress:
    """One line per event: a bar (# done, x failed, > running, - left), counts and an ETA."""

    def __init__(self, log, total, reused, jobs, width=24):
        self.log, self.total, self.width, self.jobs = log, total, width, max(1, jobs)
        self.done, self.failed, self.running, self.reused = reused, 0, 0, reused
        self.t0 = time.time()
        self.walls = []
        self.lock = threading.Lock()

    def bar(self):
        t = max(1, self.total)
        d = round(self.width * self.done / t)
        f = round(self.width * self.failed / t)
        r = min(self.width - d - f, round(self.width * self.running / t))
        return "#" * d + "x" * f + ">" * r + "-" * (self.width - d - f - r)

    def eta(self):
        left = self.total - self.done - self.failed
        if not left:
            return 0.0
        if self.walls:
            return sum(self.walls) / len(self.walls) * left / min(self.jobs, left)
        return None

    def event(self, text, wall=None, ok=None, start=False):
        with self.lock:
            if start:
                self.running += 1
            if ok is not None:
                self.running = max(0, self.running - 1)
                if ok:
                    self.done += 1
                else:
                    self.failed += 1
                if wall:
                    self.walls.append(wall)
            if not self.log:
                return
            eta = self.eta()
            eta_s = "?" if eta is None else f"{eta:.0f} s"
            print(f"  [{self.bar()}] {self.done}/{self.total} done, {self.failed} failed, {self.running} running, "
                  f"ETA {eta_s} | {text}", file=self.log, flush=True)


def _resolve_runner(runner, scheduler, client):
    runner = runner or os.environ.get("SEEDDEM_RUNNER") or os.environ.get("RUNNER") or "local"
    if client is not None:
        runner = "dask"
    if runner not in ("local", "dask", "batch"):
        raise InputError("runner", f"must be one of 'local', 'dask', 'batch', got {runner!r}")
    scheduler = scheduler or os.environ.get("SEEDDEM_SCHEDULER") or os.environ.get("SCHEDULER") or None
    return runner, scheduler


def prepare_runs(script, runs, study_dir, validate=True):
    """Check every run (seeddem.runs.validation) and compute its catalogue key; nothing runs."""
    from seeddem.runs import validation
    study_dir = Path(study_dir)
    checked = validation.check_runs(script, runs, validate=validate)
    yv = catmod.yade_version()
    codes = {}
    out = []
    for name, sc, params, full in checked:
        sc = catmod.resolve_script(sc)
        code = codes.get(str(sc)) or codes.setdefault(str(sc), catmod.code_version(sc))
        key, comp = catmod.run_key(sc, full, yade=yv, code=code)
        out.append(_Run(name, sc, params, full, key, comp, study_dir / "runs" / name, params_hash(sc, params)))
    validation.check_duplicate_keys([(r.name, r.key) for r in out])
    return out


def write_batch_table(study_dir, items, name="batch.table"):
    """``<study_dir>/<name>``: the study as a yade-batch table (output column = the run's result.json)."""
    from seeddem.stats import doe
    scripts = sorted({str(r.script) for r in items})
    cols = ["description", "output"]
    for r in items:
        for k in r.params:
            if k not in cols and k not in ("description", "output"):
                cols.append(k)
    rows = [cols]
    for r in items:
        p = dict(r.params, output=str((r.wd / "result.json").resolve()))
        row = [r.name]
        for c in cols[1:]:
            row.append(doe.python_literal(p[c], c) if c in p else "=")
        rows.append(row)
    # '=' repeats the previous line's value in yade-batch; a column a run does not set must not inherit one
    for j, c in enumerate(cols[1:], start=1):
        if any(row[j] == "=" for row in rows[1:]):
            raise InputError("batch.table", f"column {c!r} is set for some runs and not others; "
                             "give every run the same parameter names to run the study under yade-batch")
    widths = [max(len(row[j]) for row in rows) for j in range(len(cols))]
    head = ["# seeddem study run table (seeddem.runs.study): SI units; values are Python literals (yade-batch eval()s them)",
            "# run it with: yade-batch -j2 --job-threads 1 --plot-update 0 --log @.log batch.table "
            + (scripts[0] if len(scripts) == 1 else "SCRIPT")]
    text = "\n".join(head + ["  ".join(v.ljust(w) for v, w in zip(row, widths)).rstrip() for row in rows]) + "\n"
    return atomic_write_text(Path(study_dir) / name, text)


def run_study(script, runs, study_dir, jobs=1, threads=None, timeout=None, log=sys.stderr, *,
              runner=None, scheduler=None, client=None, catalogue=None, retries=1, validate=True,
              timeouts=None, wait_poll_s=2.0, archive_to=None):
    """runs: list of (name, params) or (name, params, script). Returns {name: RunResult} in the given order.

    ``jobs``: parallel runs (None: one per core; ignored by the Dask runner, which submits every run and
    lets the scheduler queue them, unless ``$JOBS`` is set); ``threads``: YADE
    threads per run (None: ``$THREADS`` or 1); ``catalogue``: path of the SQLite catalogue (default
    ``$SEEDDEM_CATALOGUE`` or ``results/catalogue.sqlite``); ``retries``: automatic retries of a retryable
    fault; ``validate=False`` skips the parameter schema (scripts that are not scenes, e.g. test faults);
    ``timeouts``: {run name: seconds} overriding ``timeout`` for those runs; ``archive_to``: an archive directory
    (seeddem/runs/archive.py) the study's done runs are packed into as each one finishes, so a session that ends
    mid-study keeps them in the working tree."""
    study_dir = Path(study_dir)
    threads = threads or _env_int("THREADS", 1)
    runner, scheduler = _resolve_runner(runner, scheduler, client)
    items = prepare_runs(script, runs, study_dir, validate=validate)     # all input checked first
    cat = catmod.Catalogue(catalogue)
    sid = str(study_dir.resolve())
    study_dir.mkdir(parents=True, exist_ok=True)
    try:
        write_batch_table(study_dir, items)
    except InputError:
        pass                                  # mixed parameter sets: no yade-batch table for this study

    out, todo = {}, []
    for r in items:
        cat.register(sid, r.name, r.key, r.script, r.full, r.comp, r.wd)
        hit = _reuse(cat, r)
        if hit is not None:
            out[r.name] = hit
        else:
            todo.append(r)
    cat.recover({r.key for r in todo})

    close_client = False
    if runner == "dask" and client is None:
        from seeddem.runs.distributed import connect
        client = connect(scheduler)
        close_client = True
    if runner == "dask":
        # the scheduler queues the tasks: submit them all (a cluster may still be growing, e.g. dask-jobqueue),
        # unless $JOBS limits how many run at once
        jobs = _env_int("JOBS", 0) or min(len(todo) or 1, 512)
    elif jobs is None:
        jobs = default_jobs(threads)
    jobs = max(1, int(jobs))
    owner = catmod.this_owner()
    conc = max(1, sum(client.nthreads().values())) if runner == "dask" else jobs
    prog = Progress(log, len(items), len(out), conc)
    if log:
        if runner == "dask":
            where = (f"Dask scheduler {client.scheduler.address if client.scheduler else '?'}, {conc} worker "
                     f"thread(s), up to {jobs} task(s) submitted")
        elif runner == "batch":
            where = f"yade-batch -j{jobs}"
        else:
            where = f"{jobs} local job(s) x {threads} thread(s)"
        print(f"study {study_dir}: {len(items)} runs, {len(out)} already done, {len(todo)} to run; {where}; "
              f"catalogue {cat.path}", file=log, flush=True)
        if (study_dir / DRAIN).exists() and todo:
            print(f"study {study_dir}: {study_dir / DRAIN} exists: no run will start (remove it to run them)",
                  file=log, flush=True)

    stop = threading.Event()

    def beat():
        while not stop.wait(catmod.HEARTBEAT_S):
            try:
                cat.heartbeat(owner)
            except Exception:             # a busy database must not kill the study; the next beat retries
                pass

    hb = threading.Thread(target=beat, daemon=True)
    hb.start()
    try:
        if runner == "batch" and todo:
            from seeddem.runs.batch import run_batch
            for r, rr in run_batch(cat, owner, todo, study_dir, jobs, threads, timeout, prog):
                out[r.name] = rr
                _pack_if_done(archive_to, rr, study_dir, cat.path, log)
        elif todo:
            def one(r):
                if (study_dir / DRAIN).exists():
                    prog.event(f"{r.name}: not started ({DRAIN})", ok=False, start=True)
                    return r.name, drained(study_dir, r)
                t = (timeouts or {}).get(r.name, timeout)
                return r.name, _run_one(cat, owner, runner, client, r, threads, t, retries, prog, wait_poll_s)

            pool = ThreadPoolExecutor(max_workers=jobs)
            try:
                futures = [pool.submit(one, r) for r in todo]
                for fut in as_completed(futures):
                    name, rr = fut.result()
                    out[name] = rr
                    _pack_if_done(archive_to, rr, study_dir, cat.path, log)
            except BaseException:
                # Ctrl-C or an error: runs not started stay queued; the running ones end and are recorded
                pool.shutdown(wait=True, cancel_futures=True)
                raise
            pool.shutdown(wait=True)
    finally:
        stop.set()
        if close_client:
            client.close()
    results = {r.name: out[r.name] for r in items}
    _write_study_json(cat, study_dir, items, results)
    if log:
        print(summary_text(study_dir, results), file=log, end="", flush=True)
    return results


def _pack_if_done(archive_to, rr, study_dir, catalogue, log):
    if not archive_to or rr.status != "done":
        return
    from seeddem.runs.archive import pack      # archive reads the catalogue this module writes
    try:
        pack([study_dir], archive_to, catalogue=catalogue, log=None)
    except OSError as e:                       # the run itself is recorded; the next finished run packs it again
        if log:
            print(f"study {study_dir}: could not pack into {archive_to}: {e}", file=log, flush=True)


def done_results(script, runs, study_dir, catalogue=None, validate=True, register=True):
    """{name: RunResult} without simulating anything: each run's done result at this code version, from the
    catalogue (any study, a restored archive) or its own directory; the others failed 'not run'.
    ``register=False``: the runs not done are not entered in the catalogue (a plan, not a study)."""
    from seeddem.runs.runner import RunResult
    study_dir = Path(study_dir)
    items = prepare_runs(script, runs, study_dir, validate=validate)
    cat = catmod.Catalogue(catalogue)
    sid = str(study_dir.resolve())
    out = {}
    for r in items:
        if register:
            cat.register(sid, r.name, r.key, r.script, r.full, r.comp, r.wd)
        hit = _reuse(cat, r)
        out[r.name] = hit if hit is not None else RunResult(status="failed", reason="not run (--no-run)",
                                                            workdir=r.wd)
    return out


def _reuse(cat, r):
    """A done result of this key (catalogue, any study; else a pre-catalogue key.txt cache) or None."""
    row = cat.get(r.key)
    if row and row["status"] == "done" and row["result_path"]:
        data = _read_done(row["result_path"])
        src = Path(row["result_path"]).parent
        same = src.resolve() == r.wd.resolve()
        # an adopted (pre-catalogue) result is trusted only where it was found: it may be hand-made
        if data is not None and (same or not row["note"].startswith("adopted")):
            if not same:
                data = _copy_result(src, r.wd, data)
            (r.wd / "key.txt").write_text(r.legacy_key + "\n")
            return _result(r.wd, data)
        cat.requeue(r.key, "the done result is missing, unreadable or not usable here: run again")
    # key.txt hashes the parameters only: a result the catalogue knows as another run's (older scene code,
    # another YADE), or one older than the scene code it would stand for, is stale for this key, so it is
    # run again, not adopted
    stale = cat.made_by_other_run(r.key, r.wd / "result.json") or _older_than_code(r)
    hit = None if stale else _cached(r.wd, r.legacy_key)
    if hit is not None:
        cat.mark_done_adopted(r.key, r.wd, hit.wall_time_s,
                              "adopted: result made before the run catalogue (key.txt parameter hash)")
        return hit
    return None


def _older_than_code(r):
    """True when ``r``'s result file predates a file of its scene's code (the catalogue knows nothing of it:
    a pre-catalogue result may have been made by older code)."""
    f = r.wd / "result.json"
    try:
        made = f.stat().st_mtime
        return any(p.stat().st_mtime > made for p in catmod.code_files(r.script))
    except OSError:
        return False


def _copy_result(src, dst, data):
    """Reuse another study's run of the same key: its files copied here, result.json last (atomic)."""
    dst.mkdir(parents=True, exist_ok=True)
    for f in src.iterdir():
        if f.is_file() and f.name not in ("result.json", "key.txt") and not f.name.startswith("."):
            tmp = dst / f".{f.name}.copy"
            shutil.copyfile(f, tmp)
            os.replace(tmp, dst / f.name)
    data = dict(rewrite_strings(data, str(src.resolve()), str(dst.resolve())), reused_from=str(src))
    atomic_write_json(dst / "result.json", data)
    return data


def _run_one(cat, owner, runner, client, r, threads, timeout, retries, prog, wait_poll_s):
    while True:
        state = cat.claim(r.key, owner, runner)
        if state == "claimed":
            break
        if state == "done":
            hit = _reuse(cat, r)
            if hit is not None:
                prog.event(f"{r.name}: done by another runner", ok=True, start=True)
                return hit
            cat.finish(r.key, owner, "failed", "no result: the catalogue says done but the result file is "
                       "missing or unreadable", "no_result", 0.0, r.wd)
            continue
        row = state[1]                    # a live runner elsewhere has it: wait, do not run it twice
        time.sleep(wait_poll_s)
        row = cat.get(r.key)
        if row["status"] == "failed":
            rr = RunResult(status="failed", reason=row["reason"], workdir=r.wd,
                           log_path=Path(row["log_path"]) if row["log_path"] else None,
                           wall_time_s=row["wall_time_s"] or 0.0, params=r.params)
            prog.event(f"{r.name}: FAILED on another runner ({rr.reason})", ok=False, start=True)
            return rr
    prog.event(f"{r.name}: started", start=True)
    attempt = 0
    while True:
        attempt += 1
        rr = _execute(cat, runner, client, r, threads, timeout)
        fault = fault_kind(rr.reason) if not rr.ok else ""
        if rr.ok:
            (r.wd / "key.txt").write_text(r.legacy_key + "\n")
        elif fault == "":
            fault = "scene"
        cat.finish(r.key, owner, rr.status, rr.reason, fault, rr.wall_time_s, r.wd, rr.log_path)
        if rr.ok or attempt > retries or not retryable(rr.reason):
            break
        if prog.log:
            print(f"    {r.name}: {rr.reason} -- retrying once", file=prog.log, flush=True)
        cat.claim(r.key, owner, runner)
    state = "done" if rr.ok else f"FAILED [{fault}] ({rr.reason})"
    tries = f" after {attempt} attempts" if attempt > 1 else ""
    prog.event(f"{r.name}: {state} in {rr.wall_time_s:.0f} s{tries}", wall=rr.wall_time_s, ok=rr.ok)
    return rr


def _execute(cat, runner, client, r, threads, timeout):
    r.wd.mkdir(parents=True, exist_ok=True)
    (r.wd / "key.txt").unlink(missing_ok=True)
    checkpoints.seed(r.key, r.wd)        # a checkpoint restored from an archive: the run resumes from it
    if runner == "dask":
        from seeddem.runs.distributed import run_on_dask
        return run_on_dask(client, r.script, r.params, r.wd, threads=threads, timeout=timeout,
                           code=r.comp["code"], name=r.name, key=r.key)
    return run_scene(r.script, r.params, r.wd, threads=threads, timeout=timeout, validate=False,
                     on_start=lambda pid: cat.set_pid(r.key, pid), pdeathsig=True)


def _write_study_json(cat, study_dir, items, results):
    rows = []
    for r in items:
        row = cat.get(r.key) or {}
        rr = results[r.name]
        rows.append({"name": r.name, "key": r.key, "status": rr.status, "reason": rr.reason,
                     "fault": fault_kind(rr.reason) if not rr.ok else "", "attempts": row.get("attempts"),
                     "wall_time_s": rr.wall_time_s, "result": str(r.wd / "result.json") if rr.ok else None,
                     "log": str(rr.log_path) if rr.log_path else None})
    atomic_write_json(Path(study_dir) / "study.json", {"schema": "seeddem.study/1", "catalogue": str(cat.path),
                                                       "runs": rows})


def summary_text(study_dir, results):
    """The study's closing lines: counts, and every failed run with its fault class, reason and log."""
    n_ok = sum(r.ok for r in results.values())
    failed = [(n, r) for n, r in results.items() if not r.ok]
    lines = [f"study {study_dir}: {len(results)} runs, {n_ok} done, {len(failed)} failed"]
    for n, r in failed:
        lines.append(f"  FAILED {n} [{fault_kind(r.reason) or 'scene'}]: {r.reason}  (log {r.log_path})")
    return "\n".join(lines) + "\n"


def study_table(results, columns, path=None):
    """A CSV of the done runs' result values (``columns``: keys of the result JSON, dotted for nested), one
    row per run in order, with status and reason; failed runs have blank values. Written atomically if
    ``path`` is given. Returns the text."""
    from seeddem.reports import tables
    head = ["run", "status"] + list(columns) + ["reason"]
    rows = []
    for name, r in results.items():
        vals = []
        for c in columns:
            v = r.result if r.ok else None
            for part in c.split("."):
                v = v.get(part) if isinstance(v, dict) else None
            vals.append("" if v is None else repr(v) if isinstance(v, float) else v)
        rows.append([name, r.status] + vals + [r.reason])
    text = tables.csv_text(head, rows)
    if path:
        atomic_write_text(path, text)
    return text


# ---------------------------------------------------------------------------------------------- CLI

def load_runs(path):
    """Runs from a JSON file ([{"name": ..., "params": {...}}, ...] or {name: params}) or a yade-batch table."""
    path = Path(path)
    if path.suffix == ".json":
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError) as e:
            raise InputError("runs", f"cannot read {path} ({e})") from None
        if isinstance(data, dict):
            return [(k, v) for k, v in data.items()]
        if isinstance(data, list) and all(isinstance(d, dict) and "name" in d for d in data):
            return [(d["name"], d.get("params", {})) for d in data]
        raise InputError("runs", f"{path}: must be a list of {{'name', 'params'}} or a {{name: params}} table")
    from seeddem.stats import doe
    return [(str(r["description"]), dict(r)) for r in doe.read_run_table(path)]


def main(argv=None):
    import argparse
    ap = argparse.ArgumentParser(prog="python -m seeddem.runs.study",
                                 description="run a study (a table of runs of one scene) through the run catalogue")
    ap.add_argument("script", help="scene script (yade_scripts/NAME.py or a path)")
    ap.add_argument("runs", help="runs: JSON ([{name, params}] or {name: params}) or a yade-batch table")
    ap.add_argument("--study", required=True, help="study directory (runs land in STUDY/runs/<name>/)")
    ap.add_argument("--jobs", type=int, default=None, help="parallel runs (default: one per core / worker thread)")
    ap.add_argument("--threads", type=int, default=None, help="YADE threads per run (default $THREADS or 1)")
    ap.add_argument("--timeout", type=float, default=None, help="wall-clock limit per run (s)")
    ap.add_argument("--runner", choices=("local", "dask", "batch"), default=None)
    ap.add_argument("--scheduler", default=None, help="Dask scheduler address or scheduler file")
    ap.add_argument("--catalogue", default=None, help="catalogue file (default results/catalogue.sqlite)")
    ap.add_argument("--no-validate", action="store_true", help="skip the scene parameter schema")
    ap.add_argument("--table-columns", default="", help="comma-separated result keys for STUDY/table.csv")
    a = ap.parse_args(argv)
    try:
        runs = load_runs(a.runs)
        res = run_study(a.script, runs, a.study, jobs=a.jobs, threads=a.threads, timeout=a.timeout,
                        runner=a.runner, scheduler=a.scheduler, catalogue=a.catalogue, validate=not a.no_validate)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if a.table_columns:
        study_table(res, [c for c in a.table_columns.split(",") if c], Path(a.study) / "table.csv")
    return 0 if all(r.ok for r in res.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
