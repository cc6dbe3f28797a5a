"""The run archive (seeddem.runs.archive) without YADE: a done run packed in one checkout's catalogue is reused by
a study in a fresh catalogue after restore, with its paths rewritten and no new attempt; a run whose key
the current code would not reproduce is not restored; failed runs are not packed; bad input is named.
The YADE-driven round trip is in tests/test_study_yade.py."""
import json

import pytest

from seeddem.runs import archive
from seeddem.runs import runner
from seeddem.runs import study
from seeddem.runs import catalogue as C
from seeddem.errors import InputError
from seeddem.io import atomic_write_json

SCENE = "single_drop.py"


def _done_run(tmp_path, db, name, seed, value, study_dir="s1"):
    """A run of study s1 finished as the runner leaves it (result file, catalogue row), without simulating."""
    runs = [(name, {"fidelity": "smoke", "seed": seed, "n_orientations": 2})]
    r = study.prepare_runs(SCENE, runs, tmp_path / study_dir)[0]
    cat = C.Catalogue(db)
    cat.register((tmp_path / study_dir).resolve(), name, r.key, r.script, r.full, r.comp, r.wd)
    cat.claim(r.key, C.this_owner(), "local")
    atomic_write_json(r.wd / "result.json", {"status": "done", "e_rebound_mean": value, "wall_time_s": 7.0,
                                             "params": {"output": str((r.wd / "result.json").resolve())}})
    (r.wd / "extra.json").write_text(json.dumps({"fill": str(r.wd.resolve() / "f_fill.npz")}))
    (r.wd / "yade.log").write_text("log\n")
    cat.finish(r.key, C.this_owner(), "done", "", "", 7.0, r.wd, r.wd / "yade.log")
    return runs, r


@pytest.fixture
def no_yade(tmp_path, monkeypatch):
    """YADE pointed at a missing binary: any run that is not reused fails with 'cannot start'."""
    monkeypatch.setattr(runner, "YADE", str(tmp_path / "no-yade"))
    monkeypatch.setattr(runner, "_SETPRIV", None)
    monkeypatch.setattr(C, "_YADE_VERSION", {})


def test_a_packed_run_is_reused_after_restore_into_a_fresh_catalogue(tmp_path, no_yade):
    db1, db2 = tmp_path / "cat1.sqlite", tmp_path / "cat2.sqlite"
    runs, r = _done_run(tmp_path, db1, "a", 1, 0.42)
    # a failed run of the same study is not packed
    bad = study.prepare_runs(SCENE, [("b", {"fidelity": "smoke", "seed": 2, "n_orientations": 2})],
                             tmp_path / "s1")[0]
    cat1 = C.Catalogue(db1)
    cat1.register((tmp_path / "s1").resolve(), "b", bad.key, bad.script, bad.full, bad.comp, bad.wd)
    cat1.claim(bad.key, C.this_owner(), "local")
    cat1.finish(bad.key, C.this_owner(), "failed", "nan: bad", "nan", 1.0, bad.wd)

    arch = tmp_path / "archive" / "x"
    assert archive.pack([tmp_path / "s1"], arch, db1, log=None) == (1, 0)
    assert archive.pack([tmp_path / "s1"], arch, db1, log=None) == (0, 1)          # idempotent
    rec = json.loads((arch / r.key / "run.json").read_text())
    assert rec["key"] == r.key and rec["wall_time_s"] == 7.0 and rec["used_by"][0][1] == "a"
    assert sorted(p.name for p in (arch / r.key).iterdir()) == ["extra.json", "result.json", "run.json"]
    packed = (arch / r.key / "result.json").read_text() + (arch / r.key / "extra.json").read_text()
    assert str(tmp_path) not in packed and archive.RUN_TOKEN in packed               # no absolute path left

    out = archive.restore([arch], db2, dest=tmp_path / "restored", log=None)
    assert out["restored"] == [r.key] and not out["stale"]
    assert sorted(p.name for p in (tmp_path / "restored" / r.key).iterdir()) == ["extra.json", "result.json"]
    assert archive.restore([arch], db2, dest=tmp_path / "restored", log=None)["present"] == [r.key]
    res = study.run_study(SCENE, runs, tmp_path / "s2", catalogue=db2, log=None)["a"]
    assert res.ok and res.result["e_rebound_mean"] == 0.42 and res.wall_time_s == 7.0
    assert res.result["params"]["output"] == str((tmp_path / "s2" / "runs" / "a" / "result.json").resolve())
    extra = json.loads((tmp_path / "s2" / "runs" / "a" / "extra.json").read_text())
    assert extra["fill"].startswith(str((tmp_path / "restored" / r.key).resolve()))    # a path that exists here
    row = C.Catalogue(db2).get(r.key)
    assert row["note"].startswith("restored from") and C.Catalogue(db2).attempts(r.key) == []   # never run
    assert row["finished_at"] == rec["finished_at"] and row["host"] == rec["host"]   # the run's own date, kept


def test_a_run_the_current_code_would_not_make_is_not_restored(tmp_path, no_yade, monkeypatch):
    db1, db2 = tmp_path / "cat1.sqlite", tmp_path / "cat2.sqlite"
    runs, r = _done_run(tmp_path, db1, "a", 1, 0.42)
    arch = tmp_path / "archive"
    archive.pack([tmp_path / "s1"], arch, db1, log=None)
    monkeypatch.setattr(C, "code_version", lambda script: "changed-scene-code")
    out = archive.restore([arch], db2, dest=tmp_path / "restored", log=None)
    assert out["restored"] == [] and out["stale"][0][0] == r.key and "scene code" in out["stale"][0][1]
    res = study.run_study(SCENE, runs, tmp_path / "s2", catalogue=db2, log=None)["a"]
    assert not res.ok and "cannot start" in res.reason                               # simulated again


def test_a_directory_holding_studies_packs_each_of_them(tmp_path, no_yade):
    # the chain's OUT holds one study per step (pb/, steepest/, ...) and files of its own
    db = tmp_path / "cat.sqlite"
    _, r1 = _done_run(tmp_path, db, "pb01", 1, 0.40, study_dir="chain/pb")
    _, r2 = _done_run(tmp_path, db, "sa01", 2, 0.41, study_dir="chain/steepest")
    (tmp_path / "chain" / "calibration").mkdir()
    assert archive.pack([tmp_path / "chain"], tmp_path / "arch", db, log=None) == (2, 0)
    assert {p.name for p in (tmp_path / "arch").iterdir()} == {r1.key, r2.key}
    with pytest.raises(InputError, match="study: .*calibration is not in the catalogue"):
        archive.pack([tmp_path / "chain" / "calibration"], tmp_path / "arch", db, log=None)


def test_bad_archive_input_names_the_field(tmp_path, no_yade):
    with pytest.raises(InputError, match="study: .* is not in the catalogue"):
        archive.pack([tmp_path / "nowhere"], tmp_path / "a", tmp_path / "cat.sqlite", log=None)
    with pytest.raises(InputError, match="archive: .* is not a directory"):
        archive.restore([tmp_path / "missing"], tmp_path / "cat.sqlite", log=None)
    assert archive.main(["restore", str(tmp_path / "missing"), "--db", str(tmp_path / "c.sqlite")]) == 2


def test_export_writes_an_archived_studys_runs_as_a_run_table(tmp_path):
    """`archive export`: the runs a study used, with their parameters, result scalars and code version, and
    the design-only (dummy) columns of the factor file; nothing is restored."""
    import csv
    from seeddem.runs import archive as arch_mod
    from seeddem import PROJECT_ROOT
    arch = tmp_path / "arch"
    for key, label, angle in (("k1", "pb02", 24.5), ("k2", "pb01", 26.0), ("k3", "val01", 25.0)):
        d = arch / key
        d.mkdir(parents=True)
        study = "results/x/validate" if label.startswith("val") else "results/x/pb"
        (d / "run.json").write_text(json.dumps({"key": key, "code_version": "abc", "params": {"mus_seed_seed": 0.3},
                                                "used_by": [[study, label]]}))
        (d / "result.json").write_text(json.dumps({"repose_angle_deg": angle, "pile": [1, 2]}))
    to = tmp_path / "runs.csv"
    n = arch_mod.export(arch, "results/x/pb/", to, design=PROJECT_ROOT / "designs" / "pb_paper1.toml")
    rows = list(csv.DictReader(open(to)))
    assert n == 2 and [r["description"] for r in rows] == ["pb01", "pb02"]
    assert rows[0]["repose_angle_deg"] == "26.0" and rows[0]["code_version"] == "abc" and "pile" not in rows[0]
    assert {rows[0]["dummy_J"], rows[0]["dummy_K"], rows[0]["dummy_L"]} <= {"-1.0", "1.0"}
    with pytest.raises(InputError, match="its studies: results/x/pb, results/x/validate"):
        arch_mod.export(arch, "results/y", to)

