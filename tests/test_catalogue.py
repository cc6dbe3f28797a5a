"""The run catalogue (seeddem.runs.catalogue) without YADE: what the key depends on, atomic claims under
concurrent writers, recovery of a killed runner's runs (its orphaned process killed), the status report."""
import json
import multiprocessing as mp
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from seeddem.runs import catalogue as C
from seeddem.runs.runner import RunResult, fault_kind, retryable
from seeddem.runs.study import Progress, study_table, summary_text


def _key(script, params, **kw):
    return C.run_key(script, params, yade=kw.pop("yade", "yade 2023.02a-1"), **kw)[0]


def test_key_depends_on_everything_that_determines_the_run_and_nothing_else(tmp_path):
    scene = tmp_path / "my_scene.py"
    scene.write_text("import sceneio\nprint('v1')\n")
    tmpl = tmp_path / "seed.json"
    tmpl.write_text('{"a": 1}')
    base = {"fidelity": "smoke", "seed": 1, "mus_seed_seed": 0.3, "template": str(tmpl)}
    k0 = _key(scene, base)
    # not determining: run name, output path, VTK dir, wall-time guard
    assert _key(scene, dict(base, description="x", output="/tmp/r.json", vtk_dir="v", max_wall_s=5)) == k0
    assert _key(scene, dict(base, seed=2)) != k0                        # random seed
    assert _key(scene, dict(base, fidelity="quick")) != k0              # tier
    assert _key(scene, dict(base, mus_seed_seed=0.31)) != k0            # any parameter
    assert _key(scene, base, yade="yade 2024.1") != k0                  # YADE version
    tmpl.write_text('{"a": 2}')                                         # template content, same path
    k1 = _key(scene, base)
    assert k1 != k0
    scene.write_text("import sceneio\nprint('v2')\n")                   # an uncommitted edit of the scene
    assert _key(scene, base) != k1
    # the modules a scene imports count, another scene's do not
    names = {p.name for p in C.code_files("drop_pile.py")}
    assert {"drop_pile.py", "sceneio.py", "contact_laws.py", "seedclumps.py"} <= names
    assert "cylinder_lift.py" not in names and "scene_params.py" not in names


def _claimer(path, keys, q):
    cat = C.Catalogue(path)
    got = [k for k in keys if cat.claim(k, C.this_owner(), "local") == "claimed"]
    for k in got:
        cat.finish(k, C.this_owner(), "done", "", "", 0.1, "/tmp/x")
    q.put(got)


def test_concurrent_runners_claim_each_run_exactly_once(tmp_path):
    path = tmp_path / "cat.sqlite"
    cat = C.Catalogue(path)
    keys = [f"k{i:03d}" for i in range(60)]
    comp = {"scene": "s", "params": {}, "tier": "smoke", "seed": 1, "template": "", "code": "c", "yade": "y"}
    for k in keys:
        cat.register("study", k, k, "s.py", {}, comp, tmp_path / k)
    q = mp.get_context("fork").Queue()
    procs = [mp.get_context("fork").Process(target=_claimer, args=(path, keys, q)) for _ in range(4)]
    for p in procs:
        p.start()
    got = [q.get(timeout=60) for _ in procs]
    for p in procs:
        p.join(timeout=60)
        assert p.exitcode == 0
    flat = [k for g in got for k in g]
    assert sorted(flat) == keys                        # every key claimed by exactly one process
    rows = cat.study_rows("study")
    assert all(r["status"] == "done" and r["attempts"] == 1 for r in rows)
    assert cat.query("PRAGMA journal_mode")[0]["journal_mode"] == "wal"


def test_a_killed_runners_run_is_requeued_and_its_orphan_killed(tmp_path):
    cat = C.Catalogue(tmp_path / "cat.sqlite")
    wd = tmp_path / "runs" / "r1"
    wd.mkdir(parents=True)
    comp = {"scene": "s", "params": {}, "tier": "smoke", "seed": 1, "template": "", "code": "c", "yade": "y"}
    cat.register(tmp_path, "r1", "K", "s.py", {}, comp, wd)
    dead = f"{C.HOST}:{2**22 + 12345}:0"               # a runner that no longer exists
    assert cat.claim("K", dead, "local") == "claimed"
    orphan = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)", str(wd / "params.json")],
                              start_new_session=True)
    cat.set_pid("K", orphan.pid)
    # a live runner sees the run as taken only while its owner lives
    assert cat.claim("K", C.this_owner(), "local") == "claimed"
    assert orphan.wait(timeout=10) == -9                # the orphaned process was killed
    att = cat.attempts("K")
    assert att[0]["status"] == "interrupted" and "orphaned YADE pid" in att[0]["reason"]
    assert cat.get("K")["attempts"] == 2
    # a live owner keeps its claim
    other = C.Catalogue(tmp_path / "cat.sqlite")
    state = other.claim("K", f"{C.HOST}:1:{C._proc_start(1)}", "local")
    assert state[0] == "running"
    # another host's runner is alive while its heartbeat is fresh
    now = time.time()
    assert C.owner_alive("elsewhere:42:7", now - 10, now) and not C.owner_alive("elsewhere:42:7", now - 1000, now)


def test_status_report_shows_progress_and_failures(tmp_path):
    cat = C.Catalogue(tmp_path / "cat.sqlite")
    comp = {"scene": "s", "params": {}, "tier": "smoke", "seed": 1, "template": "", "code": "c", "yade": "y"}
    for k in ("a", "b", "c"):
        cat.register(tmp_path / "st", k, k, "s.py", {}, comp, tmp_path / k)
    for k, st, why in (("a", "done", ""), ("b", "failed", "crash: killed by signal 11 (...)")):
        cat.claim(k, C.this_owner(), "local")
        cat.finish(k, C.this_owner(), st, why, fault_kind(why), 1.0, tmp_path / k, tmp_path / k / "yade.log")
    text = C.status_text(cat, tmp_path / "st")
    assert "3 runs: 1 done, 1 failed, 0 running, 1 queued" in text
    assert "FAILED   b [crash] after 1 attempt(s): crash: killed by signal 11" in text
    assert C.main(["status", "--db", str(tmp_path / "cat.sqlite"), "--study", str(tmp_path / "st")]) == 0


def test_fault_classes_and_retry_policy():
    cases = {"crash: killed by signal 11 (x)": ("crash", True), "timeout: no result after 8 s (killed)": ("timeout", True),
             "exit status 1 (Traceback ...)": ("exit", True), "no result: the scene exited 0": ("no_result", True),
             "nan: the result contains NaN": ("nan", False), "explosion: kinetic energy grew": ("explosion", False),
             "escaped: 3 of 10 seeds left the domain": ("escaped", False),
             "parameter error: e_seed_seed: ...": ("input", False), "jammed: 12 seeds left in the cone": ("scene", False)}
    for reason, (kind, retry) in cases.items():
        assert fault_kind(reason) == kind and retryable(reason) == retry, reason


def test_progress_bar_and_tables_never_carry_failed_runs():
    import io
    buf = io.StringIO()
    p = Progress(buf, total=4, reused=1, jobs=2, width=8)
    p.event("a: started", start=True)
    p.event("a: done", wall=10.0, ok=True)
    p.event("b: started", start=True)
    p.event("b: FAILED", wall=5.0, ok=False)
    lines = buf.getvalue().splitlines()
    assert lines[-1].startswith("  [####xx--] 2/4 done, 1 failed, 0 running, ETA 8 s")
    res = {"a": RunResult(status="done", result={"x": 1.5, "n": {"y": 2}}),
           "b": RunResult(status="failed", reason="nan: bad", result=None)}
    assert study_table(res, ["x", "n.y"]).splitlines() == ["run,status,x,n.y,reason", "a,done,1.5,2,",
                                                           "b,failed,,,nan: bad"]
    assert "FAILED b [nan]: nan: bad" in summary_text("s", res)


def test_a_done_run_is_reused_by_another_study_and_an_adopted_one_is_not(tmp_path, monkeypatch):
    """No simulator here: YADE is pointed at a missing binary, so any run that is not reused fails."""
    from seeddem.runs import runner
    from seeddem.runs import study
    from seeddem.io import atomic_write_json
    monkeypatch.setattr(runner, "YADE", str(tmp_path / "no-yade"))
    monkeypatch.setattr(runner, "_SETPRIV", None)
    monkeypatch.setattr(C, "_YADE_VERSION", {})
    db = tmp_path / "cat.sqlite"
    runs = [("a", {"fidelity": "smoke", "seed": 1, "n_orientations": 2})]
    # a run done in study s1 (its result file and catalogue row as the runner leaves them)
    r = study.prepare_runs("single_drop.py", runs, tmp_path / "s1")[0]
    cat = C.Catalogue(db)
    cat.register((tmp_path / "s1").resolve(), "a", r.key, r.script, r.full, r.comp, r.wd)
    cat.claim(r.key, C.this_owner(), "local")
    atomic_write_json(r.wd / "result.json", {"status": "done", "e_rebound_mean": 0.5, "wall_time_s": 1.0,
                                             "params": {"output": str((r.wd / "result.json").resolve())}})
    cat.finish(r.key, C.this_owner(), "done", "", "", 1.0, r.wd, r.wd / "yade.log")
    res = study.run_study("single_drop.py", runs, tmp_path / "s2", catalogue=db, log=None)
    assert res["a"].ok and res["a"].result["e_rebound_mean"] == 0.5
    assert res["a"].result["params"]["output"] == str((tmp_path / "s2" / "runs" / "a" / "result.json").resolve())
    assert [a["status"] for a in cat.attempts(r.key)] == ["done"]          # never recomputed
    # a pre-catalogue result (key.txt) is adopted where it lies, but never lent to another study
    runs_b = [("b", {"fidelity": "smoke", "seed": 2, "n_orientations": 2})]
    wd = tmp_path / "s3" / "runs" / "b"
    atomic_write_json(wd / "result.json", {"status": "done", "e_rebound_mean": 0.1, "wall_time_s": 1.0})
    (wd / "key.txt").write_text(study.params_hash("single_drop.py", runs_b[0][1]) + "\n")
    assert study.run_study("single_drop.py", runs_b, tmp_path / "s3", catalogue=db, log=None)["b"].ok
    other = study.run_study("single_drop.py", runs_b, tmp_path / "s4", catalogue=db, log=None)["b"]
    assert not other.ok and "cannot start" in other.reason
    # a pre-catalogue result older than the scene's code may be that older code's: run again, not adopted
    import os
    old = min(f.stat().st_mtime for f in C.code_files("single_drop.py")) - 10
    os.utime(wd / "result.json", (old, old))
    cat.requeue(study.prepare_runs("single_drop.py", runs_b, tmp_path / "s3")[0].key, "test: forget it")
    stale = study.run_study("single_drop.py", runs_b, tmp_path / "s3", catalogue=db, log=None)["b"]
    assert not stale.ok and "cannot start" in stale.reason
    # after a scene change (a new code version, so a new key), the old run's result in the same place is
    # stale: it is not adopted through its key.txt (which hashes the parameters only) but run again
    (r.wd / "key.txt").write_text(r.legacy_key + "\n")          # as the runner leaves it
    monkeypatch.setattr(C, "code_version", lambda script: "changed-scene-code")
    again = study.run_study("single_drop.py", runs, tmp_path / "s1", catalogue=db, log=None)["a"]
    assert not again.ok and "cannot start" in again.reason


def test_an_analysis_without_runs_finds_done_results_in_the_catalogue(tmp_path, monkeypatch):
    """`NO_RUN=1` (study.done_results): a run done in another study, e.g. restored from an archive, is found
    through the catalogue and copied in; a run never done is 'not run'; nothing is simulated."""
    from seeddem.runs import runner
    from seeddem.runs import study
    from seeddem.io import atomic_write_json
    monkeypatch.setattr(runner, "YADE", str(tmp_path / "no-yade"))
    monkeypatch.setattr(C, "_YADE_VERSION", {})
    db = tmp_path / "cat.sqlite"
    runs = [("a", {"fidelity": "smoke", "seed": 1, "n_orientations": 2}),
            ("b", {"fidelity": "smoke", "seed": 2, "n_orientations": 2})]
    r = study.prepare_runs("single_drop.py", runs[:1], tmp_path / "restored")[0]
    cat = C.Catalogue(db)
    cat.register((tmp_path / "restored").resolve(), "a", r.key, r.script, r.full, r.comp, r.wd)
    cat.claim(r.key, C.this_owner(), "local")
    atomic_write_json(r.wd / "result.json", {"status": "done", "e_rebound_mean": 0.5, "wall_time_s": 1.0})
    cat.finish(r.key, C.this_owner(), "done", "", "", 1.0, r.wd, r.wd / "yade.log")
    res = study.done_results("single_drop.py", runs, tmp_path / "analysis", catalogue=db)
    assert res["a"].ok and res["a"].result["e_rebound_mean"] == 0.5
    assert (tmp_path / "analysis" / "runs" / "a" / "result.json").exists()
    assert not res["b"].ok and res["b"].reason == "not run (--no-run)"
    assert [a["status"] for a in cat.attempts(r.key)] == ["done"]
