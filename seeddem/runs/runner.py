"""Headless runner: one YADE scene, one JSON in, one JSON out.

``run_scene(script, params, workdir)`` writes ``params.json``, runs
``yade -jN -n -x SCRIPT params.json`` with a wall-clock timeout, keeps the log, and returns a
``RunResult``. A non-zero exit, a timeout, a missing result file or a NaN in the result make a
*failed* run with its reason; such a run never carries a result.
Parameters are validated (``yade_scripts/scene_params.py``) before YADE starts.
"""
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from seeddem import YADE_SCRIPTS
from seeddem.runs import checkpoints
from seeddem.errors import InputError
from seeddem.io import atomic_write_json

if str(YADE_SCRIPTS) not in sys.path:
    sys.path.insert(0, str(YADE_SCRIPTS))
import scene_params  # noqa: E402  (stdlib-only module shared with the YADE side)

TIERS = scene_params.fidelity.TIERS     # the fidelity tiers (yade_scripts/fidelity.py): the one list

YADE = os.environ.get("SEEDDEM_YADE", "yade")


@dataclass
class RunResult:
    status: str                  # 'done' or 'failed'
    reason: str = ""             # why it failed ('' when done)
    result: dict = None          # the scene's result JSON (None when failed)
    returncode: int = None
    wall_time_s: float = 0.0
    workdir: Path = None
    log_path: Path = None
    params: dict = field(default_factory=dict)

    @property
    def ok(self):
        return self.status == "done"


def scene_name(script):
    return Path(script).stem


def validate_params(script, params):
    """Check the parameters of a scene before YADE starts; raise InputError naming the field."""
    try:
        return scene_params.validate(scene_name(script), params)
    except scene_params.ParamError as e:
        raise InputError(e.field, str(e).split(": ", 1)[1]) from None


def _contains_nan(obj):
    if isinstance(obj, float):
        return not math.isfinite(obj)
    if isinstance(obj, dict):
        return any(_contains_nan(v) for v in obj.values())
    if isinstance(obj, (list, tuple)):
        return any(_contains_nan(v) for v in obj)
    return False


def _tail(path, n=3):
    try:
        lines = [l for l in Path(path).read_text(errors="replace").splitlines() if l.strip()]
    except OSError:
        return ""
    return " | ".join(lines[-n:])


# Fault classes of a failed run, from its reason (the first word the runner or the scene puts there), and
# whether one automatic retry makes sense: a crash, a hang or a lost result may be transient (a killed
# process, a full disk, a lost worker); NaN, an explosion, escaping seeds, bad input or a scene's own
# verdict ("jammed", "not at rest", ...) come back identically with the same seed.
RETRYABLE = ("crash", "timeout", "exit", "no_result", "unreadable", "interrupted", "worker")


def fault_kind(reason):
    """'crash' | 'timeout' | 'exit' | 'no_result' | 'unreadable' | 'nan' | 'explosion' | 'escaped' |
    'input' | 'interrupted' | 'worker' | 'not_run' (never started: drained, --no-run) | 'scene' (any other
    reason a scene gives) | '' (no reason)."""
    r = (reason or "").strip().lower()
    if not r:
        return ""
    for prefix, kind in (("crash", "crash"), ("timeout", "timeout"), ("exit status", "exit"),
                         ("no result", "no_result"), ("result: unreadable", "unreadable"), ("nan", "nan"),
                         ("explosion", "explosion"), ("escaped", "escaped"), ("parameter error", "input"),
                         ("interrupted", "interrupted"), ("worker", "worker"), ("not run", "not_run")):
        if r.startswith(prefix):
            return kind
    return "scene"


def retryable(reason):
    return fault_kind(reason) in RETRYABLE


_SETPRIV = shutil.which("setpriv")


def run_scene(script, params, workdir, threads=1, timeout=None, validate=True, on_start=None, pdeathsig=False):
    """Run one scene; return a RunResult (never raises for a failed simulation).

    ``on_start(pid)`` is called once YADE has started (the run catalogue records the pid, so an orphan of a
    killed runner can be found). ``pdeathsig=True`` starts YADE through util-linux ``setpriv --pdeathsig
    KILL``, so YADE dies with the thread that started it (a SIGKILLed runner leaves no orphan)."""
    script = Path(script)
    if not script.is_absolute() and not script.exists():
        script = YADE_SCRIPTS / script
    if validate:
        validate_params(script, params)
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    result_path = workdir / "result.json"
    if result_path.exists():
        result_path.unlink()
    p = dict(params)
    p["output"] = str(result_path.resolve())
    params_path = atomic_write_json(workdir / "params.json", p)
    log_path = workdir / "yade.log"
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    cmd = [YADE, f"-j{threads}", "-n", "-x", str(script.resolve()), str(params_path.resolve())]
    if pdeathsig and _SETPRIV:
        cmd = [_SETPRIV, "--pdeathsig", "KILL"] + cmd
    t0 = time.time()
    # a run resuming from its checkpoint (yade_scripts/checkpoint.py) continues its log
    resuming = checkpoints.info(workdir) is not None
    with open(log_path, "a" if resuming else "w") as log:
        if resuming:
            log.write(f"\n--- resumed from {workdir / 'checkpoint'} at {time.strftime('%Y-%m-%d %H:%M:%S')}\n")
        log.write("$ " + " ".join(cmd) + "\n")
        log.flush()
        # own process group, so a timeout kills YADE and anything it started
        try:
            proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=str(workdir),
                                    env=env, start_new_session=True)
        except OSError as e:
            log.write(f"cannot start {cmd[0]}: {e}\n")
            return RunResult(status="failed", reason=f"exit status 127 (cannot start {cmd[0]}: {e.strerror})",
                             returncode=127, workdir=workdir, log_path=log_path, params=p)
        if on_start is not None:
            try:
                on_start(proc.pid)
            except Exception as e:          # bookkeeping must never leave YADE running unattended
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
                raise e
        try:
            rc = proc.wait(timeout=timeout)
            timed_out = False
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            rc = proc.wait()
            timed_out = True
    wall = time.time() - t0
    rr = RunResult(status="failed", returncode=rc, wall_time_s=wall, workdir=workdir,
                   log_path=log_path, params=p)
    data = None
    if result_path.exists():
        try:
            data = json.loads(result_path.read_text())
        except ValueError as e:
            rr.reason = f"result: unreadable JSON ({e})"
            return rr
    if timed_out:
        rr.reason = f"timeout: no result after {timeout:.0f} s (killed)"
    elif rc == 2 and data is None and "parameter error" in _tail(log_path, 5):
        rr.reason = "parameter error: " + _tail(log_path, 1).split("parameter error:", 1)[-1].strip()
    elif rc != 0:
        if data and data.get("status") == "failed":
            rr.reason = data.get("reason", "failed")
        elif rc < 0:
            rr.reason = f"crash: killed by signal {-rc} ({_tail(log_path)})"
        else:
            rr.reason = f"exit status {rc} ({_tail(log_path)})"
    elif data is None:
        rr.reason = "no result: the scene exited 0 but wrote no result file"
    elif data.get("status") != "done":
        rr.reason = data.get("reason", "result status is not 'done'")
    elif _contains_nan(data):
        rr.reason = "nan: the result contains NaN or infinite values"
    else:
        rr.status, rr.result = "done", data
    return rr
