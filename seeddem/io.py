"""Atomic file output: write to a temporary file in the same directory, then rename into place."""
import json
import os
import subprocess
import tempfile
from pathlib import Path


def _write_then_rename(path, write, suffix):
    """Create a temporary file next to ``path``, let ``write(tmp_path)`` fill it, make it world-readable
    (mkstemp files are private; results are for everyone) and rename it into place; on any failure the
    temporary file is removed and ``path`` is left as it was."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def atomic_write_bytes(path, data: bytes):
    def write(tmp):
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
    return _write_then_rename(path, write, ".tmp")


def atomic_write_text(path, text: str):
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path, obj):
    return atomic_write_text(path, json.dumps(obj, indent=1, sort_keys=False, allow_nan=False) + "\n")


def atomic_savefig(fig, path, **kw):
    """Save a matplotlib figure atomically (the format from the path's suffix, kept on the temporary file)."""
    return _write_then_rename(path, lambda tmp: fig.savefig(tmp, **kw), Path(path).suffix)


def rewrite_strings(obj, old, new):
    """``obj`` (parsed JSON) with ``old`` replaced by ``new`` in every string: a result moved between run
    directories keeps its file paths right."""
    if isinstance(obj, str):
        return obj.replace(old, new) if old in obj else obj
    if isinstance(obj, dict):
        return {k: rewrite_strings(v, old, new) for k, v in obj.items()}
    if isinstance(obj, list):
        return [rewrite_strings(v, old, new) for v in obj]
    return obj


def git_commit():
    """The checkout's commit (short hash, '+' when the work tree has changes), or None outside git: the code
    version a report names."""
    root = Path(__file__).resolve().parent.parent
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True,
                              timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.TimeoutExpired):
        return None
    return (head + ("+" if dirty else "")) or None
