"""Run catalogue: every run keyed by a content hash of what determines it, its state in SQLite.

    python -m seeddem.runs.catalogue status [--study DIR] [--db results/catalogue.sqlite] [--all]
    make status [STUDY=results/pb]

The key of a run (:func:`run_key`) hashes the scene, all its parameters after defaults and the fidelity tier
are applied (the run name, output path, VTK directory and wall-time guard left out: they do not change the
result), the tier, the random seed, the content of every clump template it reads, the code version (a hash
of the scene script, the ``yade_scripts`` modules it imports, transitively, and the data files there, so
an uncommitted edit counts; ``scene_params.py`` and ``fidelity.py`` are left out because their whole effect
is the validated parameter dict, which is in the key) and the YADE version.

The database (default ``results/catalogue.sqlite``, or ``$SEEDDEM_CATALOGUE``) has

* ``runs``: one row per key: status ``queued`` | ``running`` | ``done`` | ``failed``, reason, fault class,
  attempt count, host, owner (the runner process), YADE pid, timings, work directory, result and log paths;
* ``attempts``: one row per attempt (``done``, ``failed`` or ``interrupted``, with its reason and log);
* ``study_runs``: which run name of which study directory is which key.

Concurrent writers (several runners, threads of one runner) are safe: WAL journal, one short ``BEGIN
IMMEDIATE`` transaction per change, a 60 s busy timeout; a run is *claimed* atomically before it starts,
so two runners never run the same key at once. A ``running`` row whose owner died (same host: the pid is
gone or was reused; other host: no heartbeat for 5 minutes) is put back in the queue, and an orphaned YADE
of that run is killed. Keep the file on a local disk (SQLite WAL does not work over NFS); with the Dask
runner only the client writes it.
"""
import argparse
import contextlib
import hashlib
import json
import os
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

from seeddem import PROJECT_ROOT
from seeddem import RESULTS_DIR
from seeddem import YADE_SCRIPTS
from seeddem.runs import checkpoints
from seeddem.runs.runner import scene_params
import code_version as _code_version  # noqa: E402  (yade_scripts, on sys.path through .runner)

NON_DETERMINING = scene_params.NON_DETERMINING

STATUSES = ("queued", "running", "done", "failed")
HEARTBEAT_S = 30.0
STALE_S = 300.0

SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    key TEXT PRIMARY KEY,
    scene TEXT NOT NULL,
    script TEXT,
    params_json TEXT NOT NULL,
    tier TEXT,
    seed INTEGER,
    template_hash TEXT,
    code_version TEXT,
    yade_version TEXT,
    status TEXT NOT NULL DEFAULT 'queued',
    reason TEXT NOT NULL DEFAULT '',
    fault TEXT NOT NULL DEFAULT '',
    attempts INTEGER NOT NULL DEFAULT 0,
    host TEXT,
    owner TEXT,
    runner TEXT,
    yade_pid INTEGER,
    queued_at REAL,
    started_at REAL,
    finished_at REAL,
    heartbeat_at REAL,
    wall_time_s REAL,
    workdir TEXT,
    result_path TEXT,
    log_path TEXT,
    note TEXT NOT NULL DEFAULT ''
);
CREATE TABLE IF NOT EXISTS attempts (
    key TEXT NOT NULL,
    attempt INTEGER NOT NULL,
    status TEXT NOT NULL,
    reason TEXT NOT NULL DEFAULT '',
    fault TEXT NOT NULL DEFAULT '',
    host TEXT,
    runner TEXT,
    started_at REAL,
    finished_at REAL,
    wall_time_s REAL,
    log_path TEXT,
    PRIMARY KEY (key, attempt)
);
CREATE TABLE IF NOT EXISTS study_runs (
    study TEXT NOT NULL,
    name TEXT NOT NULL,
    key TEXT NOT NULL,
    added_at REAL,
    PRIMARY KEY (study, name)
);
CREATE INDEX IF NOT EXISTS runs_status ON runs(status);
CREATE INDEX IF NOT EXISTS study_runs_key ON study_runs(key);
"""


def default_path():
    return Path(os.environ.get("SEEDDEM_CATALOGUE") or RESULTS_DIR / "catalogue.sqlite")


# ---------------------------------------------------------------------------------------------- the key

def _sha(data: bytes):
    return hashlib.sha256(data).hexdigest()


def code_files(script):
    """The files a scene's code version hashes (yade_scripts/code_version.py)."""
    return {Path(f) for f in _code_version.code_files(str(resolve_script(script)))}


def code_version(script):
    """Hash of the scene script, the yade_scripts modules it imports and the data files in yade_scripts/."""
    return _code_version.code_version(str(resolve_script(script)))


_YADE_VERSION = {}


def yade_version():
    """The YADE build the runner starts (Debian package version, else ``yade --version``); cached."""
    from seeddem.runs.runner import YADE
    if YADE in _YADE_VERSION:
        return _YADE_VERSION[YADE]
    v = None
    if YADE == "yade":
        try:
            out = subprocess.run(["dpkg-query", "-W", "-f=${Version}", "yade"], capture_output=True, text=True,
                                 timeout=30)
            if out.returncode == 0 and out.stdout.strip():
                v = "yade " + out.stdout.strip()
        except (OSError, subprocess.TimeoutExpired):
            pass
    if v is None:
        try:
            out = subprocess.run([YADE, "--version"], capture_output=True, text=True, timeout=120)
            lines = [l for l in out.stdout.splitlines() if l.strip()]
            v = lines[0].strip() if lines else "unknown"
        except (OSError, subprocess.TimeoutExpired):
            v = "unknown"
    _YADE_VERSION[YADE] = v
    return v


def resolve_script(script):
    script = Path(script)
    if not script.is_absolute() and not script.exists():
        script = YADE_SCRIPTS / script
    return script.resolve()


def _template_paths(params):
    out = []
    if isinstance(params.get("template"), str) and params["template"]:
        out.append(params["template"])
    if isinstance(params.get("templates"), str) and params["templates"]:
        out += [t.strip() for t in params["templates"].split(",") if t.strip()]
    return out


def template_hash(params):
    """Hash of the content of every template file the run reads ('' if none; 'missing:...' if absent)."""
    paths = _template_paths(params)
    if not paths:
        return ""
    h = hashlib.sha256()
    for p in paths:
        f = Path(p)
        if not f.is_absolute() and not f.exists():
            f = PROJECT_ROOT / p
        try:
            h.update(f.read_bytes())
        except OSError:
            h.update(("missing:" + p).encode())
    return h.hexdigest()[:16]


def determining_params(params):
    return {k: v for k, v in params.items() if k not in NON_DETERMINING and not str(k).startswith("_")}


def run_key(script, params, yade=None, code=None):
    """(key, components) of one run; ``params`` = the full validated parameter dict."""
    script = resolve_script(script)
    p = determining_params(params)
    comp = {
        "scene": script.stem,
        "params": p,
        "tier": p.get("fidelity"),
        "seed": p.get("seed"),
        "template": template_hash(params),
        "code": code or code_version(script),
        "yade": yade or yade_version(),
    }
    blob = json.dumps(comp, sort_keys=True, default=str)
    return _sha(blob.encode())[:24], comp


# ---------------------------------------------------------------------------------------------- processes

def _proc_start(pid):
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None


HOST = socket.gethostname()


def this_owner():
    """host:pid:start-time of this process (pids are reused; the start time tells them apart)."""
    return f"{HOST}:{os.getpid()}:{_proc_start(os.getpid())}"


def owner_alive(owner, heartbeat_at=None, now=None):
    try:
        host, pid, start = owner.rsplit(":", 2)
        pid = int(pid)
    except (AttributeError, ValueError):
        return False
    if host == HOST:
        return _proc_start(pid) == start
    now = now or time.time()
    return heartbeat_at is not None and now - heartbeat_at < STALE_S


def kill_orphan(pid, workdir):
    """Kill an orphaned YADE (its own process group) if it is still running this run's parameter file."""
    if not pid:
        return False
    try:
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace")
    except OSError:
        return False
    if workdir and str(Path(workdir).resolve() / "params.json") not in cmd:
        return False
    try:
        os.killpg(pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        try:
            os.kill(pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            return False
    return True


# ---------------------------------------------------------------------------------------------- database

class Catalogue:
    def __init__(self, path=None, busy_timeout_s=60.0):
        self.path = Path(path) if path else default_path()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.busy_timeout_s = busy_timeout_s
        con = self._connect()
        try:
            con.execute("PRAGMA journal_mode=WAL")
            con.executescript(SCHEMA)
        finally:
            con.close()

    def _connect(self):
        con = sqlite3.connect(str(self.path), timeout=self.busy_timeout_s, isolation_level=None)
        con.execute(f"PRAGMA busy_timeout={int(self.busy_timeout_s * 1000)}")
        con.execute("PRAGMA synchronous=NORMAL")
        con.row_factory = sqlite3.Row
        return con

    @contextlib.contextmanager
    def tx(self):
        """One short write transaction (BEGIN IMMEDIATE: the write lock is taken at once)."""
        con = self._connect()
        try:
            con.execute("BEGIN IMMEDIATE")
            try:
                yield con
            except BaseException:
                con.execute("ROLLBACK")
                raise
            con.execute("COMMIT")
        finally:
            con.close()

    def query(self, sql, args=()):
        con = self._connect()
        try:
            return [dict(r) for r in con.execute(sql, args).fetchall()]
        finally:
            con.close()

    # -- rows
    def get(self, key):
        rows = self.query("SELECT * FROM runs WHERE key=?", (key,))
        return rows[0] if rows else None

    def register(self, study, name, key, script, params, comp, workdir):
        """Add a run (queued) if its key is new; map study/name to the key."""
        now = time.time()
        with self.tx() as c:
            c.execute("INSERT OR IGNORE INTO runs (key, scene, script, params_json, tier, seed, template_hash, "
                      "code_version, yade_version, status, queued_at, workdir, result_path, log_path) "
                      "VALUES (?,?,?,?,?,?,?,?,?, 'queued', ?,?,?,?)",
                      (key, comp["scene"], str(script), json.dumps(comp["params"], sort_keys=True, default=str),
                       comp["tier"], comp["seed"] if isinstance(comp["seed"], int) else None, comp["template"],
                       comp["code"], comp["yade"], now, str(workdir), str(Path(workdir) / "result.json"),
                       str(Path(workdir) / "yade.log")))
            c.execute("INSERT INTO study_runs (study, name, key, added_at) VALUES (?,?,?,?) "
                      "ON CONFLICT(study, name) DO UPDATE SET key=excluded.key, added_at=excluded.added_at "
                      "WHERE study_runs.key != excluded.key", (str(study), name, key, now))

    def mark_done_adopted(self, key, workdir, wall_time_s, note, made=None):
        """Record a result that exists already (made before the catalogue, by yade-batch, or restored from an
        archive: seeddem.runs.archive) as done. ``made``: the host, started_at and finished_at of the run that
        made it (an archive's record), kept so that a run packed again keeps its own date."""
        made = made or {}
        with self.tx() as c:
            c.execute("UPDATE runs SET status='done', reason='', fault='', finished_at=?, wall_time_s=?, "
                      "workdir=?, result_path=?, log_path=?, note=?, host=COALESCE(?, host), "
                      "started_at=COALESCE(?, started_at) WHERE key=? AND status != 'done'",
                      (made.get("finished_at") or time.time(), wall_time_s, str(workdir),
                       str(Path(workdir) / "result.json"), str(Path(workdir) / "yade.log"), note,
                       made.get("host"), made.get("started_at"), key))

    def made_by_other_run(self, key, result_path):
        """True when the catalogue knows another run (another key: other parameters, code or YADE) that
        writes ``result_path``: a result found there may be that run's, so it is not adopted for ``key``."""
        with self.tx() as c:
            row = c.execute("SELECT 1 FROM runs WHERE result_path=? AND key != ? LIMIT 1",
                            (str(result_path), key)).fetchone()
        return row is not None

    def requeue(self, key, note):
        with self.tx() as c:
            c.execute("UPDATE runs SET status='queued', note=? WHERE key=? AND status='done'", (note, key))

    def claim(self, key, owner, runner):
        """Atomically take a run to execute. Returns 'claimed', 'done', or ('running', row) if a live
        runner has it. A running row of a dead owner is requeued (attempt recorded 'interrupted') first."""
        now = time.time()
        with self.tx() as c:
            row = c.execute("SELECT * FROM runs WHERE key=?", (key,)).fetchone()
            if row is None:
                raise KeyError(key)
            if row["status"] == "done":
                return "done"
            if row["status"] == "running":
                if owner_alive(row["owner"], row["heartbeat_at"], now) and row["owner"] != owner:
                    return ("running", dict(row))
                self._interrupt(c, row, now)
            c.execute("UPDATE runs SET status='running', attempts=attempts+1, started_at=?, heartbeat_at=?, "
                      "owner=?, host=?, runner=?, yade_pid=NULL, reason='', fault='' WHERE key=?",
                      (now, now, owner, HOST, runner, key))
            return "claimed"

    def new_attempt(self, key, owner, runner):
        """A retry by the runner that holds the claim."""
        now = time.time()
        with self.tx() as c:
            c.execute("UPDATE runs SET attempts=attempts+1, started_at=?, heartbeat_at=?, yade_pid=NULL, "
                      "runner=? WHERE key=? AND owner=?", (now, now, runner, key, owner))

    @staticmethod
    def _interrupt(c, row, now):
        reason = f"interrupted: runner {row['owner']} stopped while the run was running"
        if row["host"] == HOST and row["yade_pid"]:
            if kill_orphan(row["yade_pid"], row["workdir"]):
                reason += f" (orphaned YADE pid {row['yade_pid']} killed)"
        c.execute("INSERT OR REPLACE INTO attempts (key, attempt, status, reason, fault, host, runner, "
                  "started_at, finished_at, wall_time_s, log_path) VALUES (?,?, 'interrupted', ?, "
                  "'interrupted', ?,?,?,?,?,?)",
                  (row["key"], row["attempts"], reason, row["host"], row["runner"], row["started_at"], now,
                   now - (row["started_at"] or now), row["log_path"]))
        c.execute("UPDATE runs SET status='queued', reason=?, fault='interrupted', owner=NULL, yade_pid=NULL "
                  "WHERE key=?", (reason, row["key"]))

    def recover(self, keys=None):
        """Requeue every running row whose owner is dead (optionally only these keys). Returns their keys."""
        now = time.time()
        out = []
        with self.tx() as c:
            rows = c.execute("SELECT * FROM runs WHERE status='running'").fetchall()
            for row in rows:
                if keys is not None and row["key"] not in keys:
                    continue
                if not owner_alive(row["owner"], row["heartbeat_at"], now):
                    self._interrupt(c, row, now)
                    out.append(row["key"])
        return out

    def set_pid(self, key, pid):
        with self.tx() as c:
            c.execute("UPDATE runs SET yade_pid=?, heartbeat_at=? WHERE key=?", (pid, time.time(), key))

    def heartbeat(self, owner):
        with self.tx() as c:
            c.execute("UPDATE runs SET heartbeat_at=? WHERE owner=? AND status='running'", (time.time(), owner))

    def finish(self, key, owner, status, reason, fault, wall_time_s, workdir, log_path=None):
        now = time.time()
        reason = " ".join(str(reason or "").split())          # one line in the catalogue and in reports
        with self.tx() as c:
            row = c.execute("SELECT attempts, started_at, host, runner FROM runs WHERE key=?", (key,)).fetchone()
            c.execute("INSERT OR REPLACE INTO attempts (key, attempt, status, reason, fault, host, runner, "
                      "started_at, finished_at, wall_time_s, log_path) VALUES (?,?,?,?,?,?,?,?,?,?,?)",
                      (key, row["attempts"], status, reason, fault, row["host"], row["runner"], row["started_at"],
                       now, wall_time_s, str(log_path) if log_path else None))
            c.execute("UPDATE runs SET status=?, reason=?, fault=?, finished_at=?, wall_time_s=?, workdir=?, "
                      "result_path=?, log_path=?, owner=NULL, yade_pid=NULL WHERE key=?",
                      (status, reason, fault, now, wall_time_s, str(workdir), str(Path(workdir) / "result.json"),
                       str(log_path) if log_path else None, key))

    # -- reports
    def study_rows(self, study):
        return self.query("SELECT s.name, r.* FROM study_runs s JOIN runs r ON r.key = s.key WHERE s.study=? "
                          "ORDER BY s.name", (str(study),))

    def studies(self):
        return [r["study"] for r in self.query("SELECT DISTINCT study FROM study_runs ORDER BY study")]

    def attempts(self, key):
        return self.query("SELECT * FROM attempts WHERE key=? ORDER BY attempt", (key,))


# ---------------------------------------------------------------------------------------------- status

def _fmt_s(s):
    if s is None:
        return "-"
    s = float(s)
    return f"{s:.0f} s" if s < 120 else f"{s / 60:.1f} min"


def _last_progress(log_path):
    """The scene's last progress line in its log ('[  812 s] lift t=1.234 s ...'), or ''."""
    if not log_path:
        return ""
    try:
        with open(log_path, "rb") as f:
            f.seek(0, os.SEEK_END)
            f.seek(max(0, f.tell() - 4096))
            tail = f.read().decode(errors="replace").splitlines()
    except OSError:
        return ""
    lines = [l for l in tail if l.startswith("[") and "] " in l]
    return lines[-1].strip() if lines else ""


def status_text(cat, study=None, show_all=False):
    now = time.time()
    studies = [str(Path(study).resolve())] if study else cat.studies()
    if not studies:
        return f"catalogue {cat.path}: no studies yet\n"
    lines = [f"catalogue {cat.path}"]
    for s in studies:
        rows = cat.study_rows(s)
        if not rows and study:
            lines.append(f"\nstudy {s}: no runs in the catalogue")
            continue
        n = {k: sum(r["status"] == k for r in rows) for k in STATUSES}
        live_running = [r for r in rows if r["status"] == "running" and owner_alive(r["owner"], r["heartbeat_at"], now)]
        stale = n["running"] - len(live_running)
        walls = [r["wall_time_s"] for r in rows if r["status"] == "done" and r["wall_time_s"]]
        bar_w = 30
        tot = max(1, len(rows))
        fill_d = round(bar_w * n["done"] / tot)
        fill_f = round(bar_w * n["failed"] / tot)
        bar = "#" * fill_d + "x" * fill_f + "-" * (bar_w - fill_d - fill_f)
        lines.append(f"\nstudy {s}")
        lines.append(f"  [{bar}] {len(rows)} runs: {n['done']} done, {n['failed']} failed, "
                     f"{len(live_running)} running, {n['queued'] + stale} queued"
                     + (f" ({stale} of a stopped runner)" if stale else "")
                     + (f"; mean run {_fmt_s(sum(walls) / len(walls))}" if walls else ""))
        for r in live_running:
            lines.append(f"  running  {r['name']}: attempt {r['attempts']} on {r['host']} ({r['runner']}), "
                         f"for {_fmt_s(now - (r['started_at'] or now))}")
            last = _last_progress(r["log_path"])
            if last:
                lines.append(f"           now: {last}")
        for r in rows:                  # where a long run stands: its last checkpoint (resumes from there)
            ptr = checkpoints.info(r["workdir"]) if r["status"] != "done" and r["workdir"] else None
            if ptr:
                lines.append(f"  {r['status']:8s} {r['name']}: {checkpoints.describe(ptr, now)}")
        for r in rows:
            if r["status"] == "failed":
                lines.append(f"  FAILED   {r['name']} [{r['fault']}] after {r['attempts']} attempt(s): {r['reason']}")
                lines.append(f"           log: {r['log_path']}")
        if show_all:
            for r in rows:
                lines.append(f"  {r['status']:8s} {r['name']}  key {r['key']}  attempts {r['attempts']}  "
                             f"wall {_fmt_s(r['wall_time_s'])}  {r['result_path']}")
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m seeddem.runs.catalogue", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    st = sub.add_parser("status", help="progress and failures of one study (or all)")
    st.add_argument("--study", default=None, help="study directory (default: every study in the catalogue)")
    st.add_argument("--db", default=None, help="catalogue file (default results/catalogue.sqlite)")
    st.add_argument("--all", action="store_true", help="list every run")
    a = ap.parse_args(argv)
    path = Path(a.db) if a.db else default_path()
    if not path.exists():
        print(f"catalogue {path}: not created yet (no study has run)")
        return 0
    sys.stdout.write(status_text(Catalogue(path), a.study, a.all))
    return 0


if __name__ == "__main__":
    sys.exit(main())
