"""The distributed runner: a study's runs as Dask tasks, each running YADE in a subprocess on a worker.

    make lift RUNNER=dask SCHEDULER=tcp://host:8786      (any study target)
    run_study(..., runner="dask", scheduler="tcp://host:8786")   or   run_study(..., client=Client(...))

A task (:func:`remote_run`) runs ``seeddem.runs.runner.run_scene`` in a fresh temporary directory on the worker
(timeout, crash and NaN detection as locally), then sends back everything the run wrote (result JSON, log,
parameter file, side files such as the pile CSV) and the worker's code version. The client
(:func:`run_on_dask`) writes those files into the study's ``runs/<name>/`` (the result JSON last,
atomically, worker paths in it rewritten to the local ones) and records the run in the catalogue: only the
client writes the catalogue. Workers need YADE and this project at the same code version (a task whose
worker has other ``yade_scripts`` fails with reason "worker: code version ..."); scene script paths are sent
relative to the project root, so the checkout may live elsewhere on the worker.

Clusters: ``dask scheduler`` + ``dask worker tcp://host:8786 --nworkers N --nthreads 1`` by hand, or
dask-jobqueue for SLURM / PBS (docs/guides/runs.md, "Distributed runner").
"""
import json
import os
import shutil
import socket
import tempfile
from pathlib import Path

from seeddem import PROJECT_ROOT
from seeddem.io import atomic_write_bytes, atomic_write_json, rewrite_strings as _rewrite
from seeddem.runs.runner import RunResult

MAX_FILE_BYTES = 64 * 2**20


def connect(scheduler=None):
    """A Client of the scheduler address (``tcp://host:8786``) or of a scheduler file (``*.json``)."""
    from distributed import Client
    if not scheduler:
        from seeddem.errors import InputError
        raise InputError("SCHEDULER", "missing: RUNNER=dask needs SCHEDULER=tcp://host:8786 "
                         "(or a scheduler file, or pass client=)")
    if str(scheduler).endswith(".json"):
        return Client(scheduler_file=str(scheduler))
    return Client(scheduler)


def _portable(script):
    from seeddem.runs.catalogue import resolve_script
    script = resolve_script(script)
    try:
        return str(script.relative_to(PROJECT_ROOT))
    except ValueError:
        return str(script)


def remote_run(script, params, threads, timeout):
    """Runs on a Dask worker: one YADE run in a temporary directory; returns its files and status."""
    from seeddem import PROJECT_ROOT as root
    from seeddem.runs.catalogue import code_version
    from seeddem.runs.runner import run_scene
    sc = Path(script)
    if not sc.is_absolute():
        sc = root / sc
    tmp = Path(tempfile.mkdtemp(prefix="seeddem-run-"))
    try:
        r = run_scene(sc, params, tmp, threads=threads, timeout=timeout, validate=False, pdeathsig=True)
        files = {}
        for f in sorted(tmp.iterdir()):
            if f.is_file() and not f.name.startswith(".") and f.stat().st_size <= MAX_FILE_BYTES:
                files[f.name] = f.read_bytes()
        return {"status": r.status, "reason": r.reason, "returncode": r.returncode, "wall_time_s": r.wall_time_s,
                "files": files, "tmpdir": str(tmp), "host": socket.gethostname(), "pid": os.getpid(),
                "code": code_version(sc)}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _task():
    """remote_run as a function pickled by value. The scheduler unpickles task graphs: a module-level
    function would be pickled by reference and need seeddem on the scheduler's path too (only the workers,
    which run it, need the checkout)."""
    def seeddem_run(script, params, threads, timeout):
        import importlib
        return importlib.import_module("seeddem.runs.distributed").remote_run(script, params, threads, timeout)
    return seeddem_run


def run_on_dask(client, script, params, workdir, threads=1, timeout=None, code=None, name="run", key=None):
    """Submit one run, wait for it, write its files into ``workdir``; return a RunResult."""
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    (workdir / "result.json").unlink(missing_ok=True)
    fut = client.submit(_task(), _portable(script), params, threads, timeout, pure=False,
                        key=f"seeddem-{name}-{(key or '')[:12]}-{os.urandom(3).hex()}")
    wait = None if not timeout else 2 * timeout + 600     # the worker kills YADE at `timeout`; this is a backstop
    try:
        out = fut.result(timeout=wait)
    except TimeoutError:
        fut.cancel()
        return RunResult(status="failed", reason=f"timeout: the Dask task gave no answer within {wait:.0f} s "
                         "(cancelled)", workdir=workdir, log_path=None, params=params)
    except Exception as e:                 # lost worker, KilledWorker, connection closed, ...
        why = " ".join(str(e).split())
        return RunResult(status="failed", reason=f"worker: the Dask task failed ({type(e).__name__}: {why})",
                         workdir=workdir, log_path=None, params=params)
    finally:
        fut.release()
    tmp, wd = out["tmpdir"], str(workdir.resolve())
    result = None
    for fname, data in out["files"].items():
        if fname == "result.json":
            try:
                result = _rewrite(json.loads(data), tmp, wd)
            except ValueError:
                atomic_write_bytes(workdir / fname, data)
            continue
        if fname == "params.json":
            try:
                data = (json.dumps(_rewrite(json.loads(data), tmp, wd), indent=1) + "\n").encode()
            except ValueError:
                pass
        atomic_write_bytes(workdir / fname, data)
    log_path = workdir / "yade.log"
    with open(log_path, "a") as f:
        f.write(f"\n# ran on Dask worker {out['host']} (pid {out['pid']}) in {tmp}\n")
    if result is not None:
        atomic_write_json(workdir / "result.json", result)       # last: the run is complete once it exists
    rr = RunResult(status=out["status"], reason=out["reason"], returncode=out["returncode"],
                   wall_time_s=out["wall_time_s"], workdir=workdir, log_path=log_path, params=params)
    if code and out["code"] != code:
        rr.status, rr.reason = "failed", (f"worker: code version {out['code']} on {out['host']} differs from the "
                                          f"client's {code} (update the worker's checkout)")
    if rr.ok:
        rr.result = result
    return rr
