"""Checkpoints of unfinished runs, on the analysis side: what a run's checkpoint says, and how it travels.

A scene run with ``checkpoint_every_sim_s > 0`` keeps its last checkpoint in ``<run dir>/checkpoint/``
(``yade_scripts/checkpoint.py`` writes and resumes it). Here:

* ``info(workdir)``: the phase, simulated time and age of a run's last checkpoint (``make status``);
* ``pack(...)``: the checkpoints of a study's unfinished runs into ``archive/NAME/<key>/checkpoint/`` with
  a ``checkpoint.json`` record (``make archive`` calls it beside the done runs);
* ``restore(...)``: an archived checkpoint whose key this checkout reproduces goes to
  ``results/checkpoints/<key>/``; ``seed(key, workdir)`` puts it into the run directory of the study that
  runs that key next, so the run continues where it stopped, in another checkout or on another machine.
A done run's checkpoint is dropped from the archive when the run itself is packed.
"""
import json
import shutil
import time
from pathlib import Path

from seeddem import RESULTS_DIR
from seeddem.io import atomic_write_bytes, atomic_write_json

DIR_NAME = "checkpoint"          # yade_scripts/checkpoint.py DIR_NAME
RECORD = "checkpoint.json"       # an archived unfinished run (a done one has run.json)


def store():
    return RESULTS_DIR / "checkpoints"


def _pointer(ckdir):
    try:
        return json.loads((Path(ckdir) / "latest.json").read_text())
    except (OSError, ValueError):
        return None


def info(workdir):
    """The pointer of ``workdir``'s last checkpoint (phase, sim_time_s, iter, saved_at, k) or None."""
    return _pointer(Path(workdir) / DIR_NAME)


def describe(ptr, now=None):
    now = time.time() if now is None else now
    age = now - ptr.get("saved_at", now)
    return (f"checkpoint {ptr.get('k')}: phase {ptr.get('phase')}, t = {ptr.get('sim_time_s', 0.0):.3f} s "
            f"simulated, saved {age / 60:.0f} min ago")


def _copy_checkpoint(src, dst):
    """The files of checkpoint directory ``src`` into ``dst``; the pointer last (a half copy is no
    checkpoint: without latest.json a run starts afresh)."""
    dst.mkdir(parents=True, exist_ok=True)
    ptr = json.loads((src / "latest.json").read_text())
    for f in sorted(src.iterdir()):
        if f.is_file() and f.name.startswith(f"state-{ptr['k']:06d}."):
            atomic_write_bytes(dst / f.name, f.read_bytes())
    atomic_write_bytes(dst / "latest.json", (src / "latest.json").read_bytes())
    for f in dst.iterdir():                         # an older checkpoint copied here before
        if f.name.startswith("state-") and not f.name.startswith(f"state-{ptr['k']:06d}."):
            f.unlink()
    return ptr


def pack(rows, to, row_fields):
    """Archive the checkpoint of every (study, catalogue row) in ``rows`` that is not done and has one; a
    newer checkpoint replaces an archived older one. Returns the number packed."""
    n = 0
    for study, row in rows:
        if row["status"] == "done" or not row["workdir"]:
            continue
        ptr = info(row["workdir"])
        if ptr is None:
            continue
        dst = Path(to) / row["key"]
        rec_path = dst / RECORD
        if rec_path.exists() and json.loads(rec_path.read_text()).get("k", -1) >= ptr["k"]:
            continue
        _copy_checkpoint(Path(row["workdir"]) / DIR_NAME, dst / DIR_NAME)
        rec = {k: row[k] for k in row_fields if k in row.keys()}
        rec.update(script=Path(row["script"]).name, params=json.loads(row["params_json"]), name=row["name"],
                   study=study, k=ptr["k"], phase=ptr.get("phase"), sim_time_s=ptr.get("sim_time_s"),
                   packed_at=time.time())
        atomic_write_json(rec_path, rec)
        n += 1
    return n


def drop(arch_run_dir):
    """A done run's archived checkpoint is no longer needed."""
    d = Path(arch_run_dir)
    if (d / RECORD).exists():
        (d / RECORD).unlink()
    shutil.rmtree(d / DIR_NAME, ignore_errors=True)


def restore(rec_path, key_now):
    """Put the archived checkpoint of ``rec_path`` into the store if this checkout gives it the same key.
    Returns (restored, why_not)."""
    rec = json.loads(Path(rec_path).read_text())
    if key_now != rec["key"]:
        return False, "this checkout would not make this run (key changed)"
    dst = store() / rec["key"]
    have = _pointer(dst)
    if have is not None and have.get("k", -1) >= rec["k"]:
        return False, "already in the store"
    _copy_checkpoint(Path(rec_path).parent / DIR_NAME, dst)
    return True, ""


def seed(key, workdir):
    """Copy the stored checkpoint of ``key`` into ``workdir`` when it is newer than the one there (or
    there is none). Returns the pointer copied, or None."""
    src = store() / key
    ptr = _pointer(src)
    if ptr is None:
        return None
    here = info(workdir)
    if here is not None and here.get("k", -1) >= ptr["k"]:
        return None
    return _copy_checkpoint(src, Path(workdir) / DIR_NAME)
