"""Studies at scale against real YADE (issue 7): a SIGKILLed runner resumes without losing or double-counting
a run, the Dask runner gives the local runner's results, a study packed into an archive and restored into a fresh
catalogue (another checkout) is reused, not simulated again, every injected fault is recorded with its reason
while the rest of the study completes, a drained study starts no new run and resumes them later, a study
packs each finished run into its archive at once, and yade-batch runs the same table.

The study: 6 runs of the real single-seed drop scene (single_drop.py) at the `smoke` tier, 3 orientations
per run (a few seconds each), seeds 101-106. One YADE at a time except in the Dask test (2 workers).
"""
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from seeddem.runs.catalogue import Catalogue
from seeddem.runs.runner import fault_kind
from seeddem.runs.study import run_study, study_table, summary_text
from conftest import ROOT, requires_yade

SCENE = "single_drop.py"
FAULTS = Path(__file__).parent / "yade_faults"
COLUMNS = ["e_rebound_mean", "e_rebound_sd", "e_velocity_mean", "steps_total", "n_drops", "params.seed"]
PY = sys.executable


N_RUNS = 6


def drop_runs(n=N_RUNS):
    return [(f"d{k:02d}", {"fidelity": "smoke", "n_orientations": 3, "seed": 100 + k}) for k in range(1, n + 1)]


@pytest.fixture(scope="module")
def baseline(tmp_path_factory):
    """The uninterrupted local study (1 job): its table is the reference of the other tests."""
    d = tmp_path_factory.mktemp("baseline")
    t0 = time.time()
    res = run_study(SCENE, drop_runs(), d / "study", jobs=1, timeout=300, catalogue=d / "cat.sqlite", log=None)
    assert all(r.ok for r in res.values()), {n: r.reason for n, r in res.items() if not r.ok}
    return {"table": study_table(res, COLUMNS), "results": res, "wall": time.time() - t0, "study": d / "study",
            "catalogue": d / "cat.sqlite"}


def _start_runner(study, runs_file, cat, log):
    return subprocess.Popen([PY, "-m", "seeddem.runs.study", SCENE, str(runs_file), "--study", str(study), "--jobs", "1",
                             "--timeout", "300", "--catalogue", str(cat), "--table-columns", ",".join(COLUMNS)],
                            cwd=str(ROOT), stdout=log, stderr=subprocess.STDOUT)


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    st = Path(f"/proc/{pid}/stat")
    return st.exists() and st.read_text().rsplit(")", 1)[1].split()[0] != "Z"


@requires_yade
def test_sigkilled_runner_resumes_every_run_done_exactly_once(tmp_path, baseline):
    runs_file = tmp_path / "runs.json"
    runs_file.write_text(json.dumps([{"name": n, "params": p} for n, p in drop_runs()]))
    study, cat_path = tmp_path / "study", tmp_path / "cat.sqlite"
    with open(tmp_path / "runner1.log", "w") as log:
        proc = _start_runner(study, runs_file, cat_path, log)
        # wait until 3 runs are done and the 4th is running in YADE, then kill the runner outright
        deadline = time.time() + 240
        victim = None
        while time.time() < deadline and proc.poll() is None:
            if cat_path.exists():
                rows = Catalogue(cat_path).study_rows(study.resolve())
                done = [r for r in rows if r["status"] == "done"]
                running = [r for r in rows if r["status"] == "running" and r["yade_pid"]]
                if len(done) >= 3 and running:
                    victim = running[0]
                    break
            time.sleep(0.2)
        assert victim is not None, (tmp_path / "runner1.log").read_text()
        time.sleep(0.5)                                     # YADE well into the run
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    time.sleep(0.5)
    assert not _alive(victim["yade_pid"]), "the killed runner's YADE is still running"
    cat = Catalogue(cat_path)
    before = {r["name"]: r["status"] for r in cat.study_rows(study.resolve())}
    assert before[victim["name"]] == "running" and 3 <= list(before.values()).count("done") < N_RUNS

    with open(tmp_path / "runner2.log", "w") as log:
        proc2 = _start_runner(study, runs_file, cat_path, log)
        assert proc2.wait(timeout=300) == 0, (tmp_path / "runner2.log").read_text()
    log2 = (tmp_path / "runner2.log").read_text()
    n_before = list(before.values()).count("done")
    assert f"{N_RUNS} runs, {n_before} already done, {N_RUNS - n_before} to run" in log2

    rows = cat.study_rows(study.resolve())
    assert len(rows) == N_RUNS and all(r["status"] == "done" for r in rows)
    for r in rows:
        att = cat.attempts(r["key"])
        assert [a["status"] for a in att].count("done") == 1, (r["name"], att)      # done exactly once
        if before[r["name"]] == "done":
            assert r["attempts"] == 1                                                 # never recomputed
    victim_att = cat.attempts(victim["key"])
    assert [a["status"] for a in victim_att] == ["interrupted", "done"]
    for name, _ in drop_runs():                                    # no truncated or stray result file
        wd = study / "runs" / name
        data = json.loads((wd / "result.json").read_text())
        assert data["status"] == "done"
        assert not [f for f in wd.iterdir() if f.name.endswith(".tmp")]
    assert (study / "table.csv").read_text() == baseline["table"]


@requires_yade
def test_dask_runner_on_local_two_worker_cluster_matches_local_runner(tmp_path, baseline):
    from distributed import LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        t0 = time.time()          # as RUNNER=dask SCHEDULER=tcp://... does it: the runner connects itself
        res = run_study(SCENE, drop_runs(), tmp_path / "study", runner="dask", scheduler=cluster.scheduler_address,
                        timeout=300, catalogue=tmp_path / "cat.sqlite", log=None)
        wall = time.time() - t0
    assert all(r.ok for r in res.values()), {n: r.reason for n, r in res.items() if not r.ok}
    assert study_table(res, COLUMNS) == baseline["table"]
    rows = Catalogue(tmp_path / "cat.sqlite").study_rows((tmp_path / "study").resolve())
    assert {r["runner"] for r in rows} == {"dask"} and all(r["status"] == "done" for r in rows)
    for name, _ in drop_runs():                                    # the client wrote the files back
        wd = tmp_path / "study" / "runs" / name
        assert json.loads((wd / "result.json").read_text())["status"] == "done"
        assert "ran on Dask worker" in (wd / "yade.log").read_text()
    print(f"dask 2 workers: {wall:.1f} s for {N_RUNS} runs; local 1 job: {baseline['wall']:.1f} s")


@requires_yade
def test_injected_faults_are_recorded_with_reason_and_the_rest_completes(tmp_path):
    ok = {"fidelity": "smoke", "n_orientations": 3}
    runs = [
        ("ok1", dict(ok, seed=1), ROOT / "yade_scripts" / SCENE),
        ("exit", {}, FAULTS / "fault_exit.py"),
        ("segv", {}, FAULTS / "fault_segv.py"),
        ("hang", {}, FAULTS / "fault_sleep.py"),
        ("nan", {}, FAULTS / "fault_nan.py"),
        ("explode", {}, FAULTS / "fault_explode.py"),
        ("escape", {"seed": 3}, FAULTS / "fault_escape.py"),
        ("ok2", dict(ok, seed=2), ROOT / "yade_scripts" / SCENE),
    ]
    cat_path = tmp_path / "cat.sqlite"
    # the hang gets an 8 s timeout, the other runs a generous one (a loaded machine slows them down)
    res = run_study(SCENE, runs, tmp_path / "study", jobs=1, timeout=180, timeouts={"hang": 8}, catalogue=cat_path,
                    validate=False, log=None)
    want = {  # run: (reason text, fault class, attempts: transient faults are retried once, deterministic not)
        "exit": ("exit status 5", "exit", 2),
        "segv": ("killed by signal 11", "crash", 2),
        "hang": ("timeout: no result after 8 s", "timeout", 2),
        "nan": ("nan: the result contains NaN", "nan", 1),
        "explode": ("explosion: kinetic energy grew without bound", "explosion", 1),
        "escape": ("escaped: ", "escaped", 1),
    }
    assert res["ok1"].ok and res["ok2"].ok and res["ok1"].result["n_drops"] == 3
    cat = Catalogue(cat_path)
    rows = {r["name"]: r for r in cat.study_rows((tmp_path / "study").resolve())}
    for name, (text, kind, attempts) in want.items():
        r = res[name]
        assert not r.ok and r.result is None and text in r.reason, (name, r.reason)
        assert fault_kind(r.reason) == kind
        row = rows[name]
        assert row["status"] == "failed" and row["fault"] == kind and row["attempts"] == attempts, (name, row)
        assert text in row["reason"] and Path(row["log_path"]).exists()
    assert rows["ok1"]["status"] == rows["ok2"]["status"] == "done"
    summary = summary_text(tmp_path / "study", res)
    assert "8 runs, 2 done, 6 failed" in summary
    for name, (text, kind, _) in want.items():
        assert f"FAILED {name} [{kind}]" in summary
    study = json.loads((tmp_path / "study" / "study.json").read_text())
    assert {r["name"]: r["fault"] for r in study["runs"] if r["status"] == "failed"} == \
        {n: w[1] for n, w in want.items()}
    # failed runs never carry a result into an analysis table
    table = study_table(res, ["e_rebound_mean"]).splitlines()
    assert [line.split(",")[1] for line in table[1:]].count("done") == 2
    assert all(line.split(",")[2] == "" for line in table[1:] if ",failed," in line)


@requires_yade
def test_a_drained_study_starts_no_new_run_and_resumes_them_once_the_file_is_gone(tmp_path):
    """The first run touches <study>/DRAIN: it ends and is recorded done, the two runs after it never start
    ('not run: drained', no YADE log); with the file removed the next invocation runs just those two."""
    study, cat_path = tmp_path / "study", tmp_path / "cat.sqlite"
    ok = {"fidelity": "smoke", "n_orientations": 2}
    runs = [("drain", {"drain_file": str(study / "DRAIN")}, FAULTS / "touch_drain.py"),
            ("d1", dict(ok, seed=1), ROOT / "yade_scripts" / SCENE),
            ("d2", dict(ok, seed=2), ROOT / "yade_scripts" / SCENE)]
    log = io.StringIO()
    res = run_study(SCENE, runs, study, jobs=1, timeout=180, catalogue=cat_path, validate=False, log=log)
    assert res["drain"].ok and (study / "DRAIN").exists()
    bars = [line for line in log.getvalue().splitlines() if "not started (DRAIN)" in line]
    assert len(bars) == 2 and "1/3 done, 2 failed, 0 running" in bars[-1], bars
    for name in ("d1", "d2"):
        r = res[name]
        assert not r.ok and r.reason.startswith("not run: drained") and fault_kind(r.reason) == "not_run", r.reason
        assert not (study / "runs" / name / "result.json").exists()
    assert "3 runs, 1 done, 2 failed" in summary_text(study, res)
    (study / "DRAIN").unlink()
    again = run_study(SCENE, runs, study, jobs=1, timeout=180, catalogue=cat_path, validate=False, log=None)
    assert all(r.ok for r in again.values()), {n: r.reason for n, r in again.items()}
    assert again["d1"].result["n_drops"] == 2 and not (study / "DRAIN").exists()   # 'drain' reused, not rerun


@requires_yade
def test_a_study_packs_each_finished_run_into_its_archive_at_once(tmp_path):
    """``archive_to``: when a study stops early (here drained by its second run) its finished runs are already in
    the archive, the unstarted one is not; the scene run restores into a fresh catalogue and is reused there
    (the drain script is a test fault, not a scene of this checkout, so it does not restore)."""
    from seeddem.runs import archive
    study, arch = tmp_path / "study", tmp_path / "archive"
    ok = {"fidelity": "smoke", "n_orientations": 2}
    runs = [("d1", dict(ok, seed=1), ROOT / "yade_scripts" / SCENE),
            ("drain", {"drain_file": str(study / "DRAIN")}, FAULTS / "touch_drain.py"),
            ("d2", dict(ok, seed=2), ROOT / "yade_scripts" / SCENE)]
    res = run_study(SCENE, runs, study, jobs=1, timeout=180, catalogue=tmp_path / "cat.sqlite", validate=False,
                    log=None, archive_to=arch)
    assert res["d1"].ok and res["drain"].ok and res["d2"].reason.startswith("not run: drained")
    packed = {json.loads((d / "run.json").read_text())["used_by"][0][1] for d in arch.iterdir()}
    assert packed == {"d1", "drain"}, packed
    db = tmp_path / "elsewhere.sqlite"
    assert len(archive.restore([arch], db, dest=tmp_path / "restored", log=None)["restored"]) == 1
    again = run_study(SCENE, runs[:1], tmp_path / "study2", jobs=1, timeout=180, catalogue=db, validate=False,
                      log=None)
    assert again["d1"].result["e_rebound_mean"] == res["d1"].result["e_rebound_mean"]
    rows = Catalogue(db).study_rows((tmp_path / "study2").resolve())
    assert [Catalogue(db).attempts(r["key"]) for r in rows] == [[]]          # reused, never simulated there


@requires_yade
def test_yade_batch_runs_the_study_table_with_the_same_results(tmp_path, baseline):
    runs = drop_runs()[:2]
    res = run_study(SCENE, runs, tmp_path / "study", jobs=1, runner="batch", timeout=300,
                    catalogue=tmp_path / "cat.sqlite", log=None)
    assert all(r.ok for r in res.values()), {n: r.reason for n, r in res.items()}
    ref = baseline["table"].splitlines()
    assert study_table(res, COLUMNS).splitlines() == ref[:3]
    assert (tmp_path / "study" / "batch.table").read_text().count("'smoke'") == 2
    rows = Catalogue(tmp_path / "cat.sqlite").study_rows((tmp_path / "study").resolve())
    assert {r["runner"] for r in rows} == {"batch"}


@requires_yade
def test_archived_study_restored_elsewhere_is_reused_not_rerun(tmp_path, baseline):
    """The baseline's 6 real runs packed, then restored into a fresh catalogue as another checkout would:
    the same study there simulates nothing and gives the same table."""
    from seeddem.runs import archive
    arch = tmp_path / "archive"
    assert archive.pack([baseline["study"]], arch, baseline["catalogue"], log=None) == (N_RUNS, 0)
    db = tmp_path / "cat.sqlite"
    out = archive.restore([arch], db, dest=tmp_path / "restored", log=None)
    assert len(out["restored"]) == N_RUNS and not out["stale"]
    res = run_study(SCENE, drop_runs(), tmp_path / "study", jobs=1, timeout=300, catalogue=db, log=None)
    assert study_table(res, COLUMNS) == baseline["table"]
    cat = Catalogue(db)
    assert all(cat.attempts(r["key"]) == [] for r in cat.study_rows((tmp_path / "study").resolve()))
