"""Checkpoints of unfinished runs without YADE (seeddem.runs.checkpoints): an unfinished run's last checkpoint is
packed into the archive, restored in a fresh checkout's store only when that checkout gives the run the same
key, seeded into the run directory of the study that runs the key next, shown by `make status`, and dropped
from the archive once the run is packed done. Real resumption is tests/test_checkpoint_yade.py."""
import json
import time

import pytest

from seeddem.runs import archive
from seeddem.runs import checkpoints
from seeddem.runs import study
from seeddem.runs import catalogue as C

SCENE = "cylinder_lift.py"
PARAMS = {"fidelity": "smoke", "seed": 5, "checkpoint_every_sim_s": 0.5}


def _checkpoint(ckdir, k, phase="lift", t=1.5):
    """A checkpoint directory as yade_scripts/checkpoint.py leaves it (hand-made: a test double)."""
    ckdir.mkdir(parents=True, exist_ok=True)
    base = ckdir / f"state-{k:06d}"
    (base.with_suffix(".bin.gz")).write_bytes(b"scene %d" % k)
    base.with_suffix(".json").write_text(json.dumps({"k": k, "python": {"phase": phase}}))
    (ckdir / "latest.json").write_text(json.dumps({"identity": "id", "k": k, "phase": phase, "sim_time_s": t,
                                                   "saved_at": time.time() - 600}))


@pytest.fixture
def running(tmp_path, monkeypatch):
    """A study run that was interrupted after its checkpoint 3: queued again in the catalogue."""
    monkeypatch.setattr(checkpoints, "store", lambda: tmp_path / "store")
    db = tmp_path / "cat1.sqlite"
    r = study.prepare_runs(SCENE, [("full1", PARAMS)], tmp_path / "s1")[0]
    cat = C.Catalogue(db)
    cat.register((tmp_path / "s1").resolve(), "full1", r.key, r.script, r.full, r.comp, r.wd)
    cat.claim(r.key, "gone-host:1:1", "local")
    cat.recover()
    _checkpoint(r.wd / checkpoints.DIR_NAME, 3)
    return db, r


def test_an_unfinished_runs_checkpoint_is_packed_and_shown(tmp_path, running):
    db, r = running
    arch = tmp_path / "archive"
    assert archive.pack([tmp_path / "s1"], arch, db, log=None) == (0, 0)       # no done run
    rec = json.loads((arch / r.key / checkpoints.RECORD).read_text())
    assert rec["key"] == r.key and rec["k"] == 3 and rec["phase"] == "lift" and rec["name"] == "full1"
    assert sorted(p.name for p in (arch / r.key / checkpoints.DIR_NAME).iterdir()) == \
        ["latest.json", "state-000003.bin.gz", "state-000003.json"]
    assert not (arch / r.key / "run.json").exists()          # not a done run: restore must not adopt it
    text = C.status_text(C.Catalogue(db), str(tmp_path / "s1"))
    assert "full1: checkpoint 3: phase lift, t = 1.500 s simulated, saved 10 min ago" in text
    # a newer checkpoint replaces the archived one; the same one is not packed twice
    _checkpoint(r.wd / checkpoints.DIR_NAME, 4)
    for f in (r.wd / checkpoints.DIR_NAME).glob("state-000003.*"):
        f.unlink()
    archive.pack([tmp_path / "s1"], arch, db, log=None)
    assert json.loads((arch / r.key / checkpoints.RECORD).read_text())["k"] == 4
    assert sorted(p.name for p in (arch / r.key / checkpoints.DIR_NAME).iterdir()) == \
        ["latest.json", "state-000004.bin.gz", "state-000004.json"]


def test_a_restored_checkpoint_seeds_the_next_studys_run_directory(tmp_path, running, monkeypatch):
    db, r = running
    arch = tmp_path / "archive"
    archive.pack([tmp_path / "s1"], arch, db, log=None)
    out = archive.restore([arch], tmp_path / "cat2.sqlite", dest=tmp_path / "restored", log=None)
    assert out["checkpoints"] == [r.key] and out["restored"] == [] and not out["stale"]
    assert (tmp_path / "store" / r.key / "state-000003.bin.gz").read_bytes() == b"scene 3"
    # another study (another checkout) asks for the same key: its run directory gets the checkpoint
    r2 = study.prepare_runs(SCENE, [("x", PARAMS)], tmp_path / "s2")[0]
    assert r2.key == r.key
    ptr = checkpoints.seed(r2.key, r2.wd)
    assert ptr["k"] == 3 and checkpoints.info(r2.wd)["k"] == 3
    assert checkpoints.seed(r2.key, r2.wd) is None                  # not again: nothing newer in the store
    # a run directory already further on keeps its own
    _checkpoint(r2.wd / checkpoints.DIR_NAME, 7)
    assert checkpoints.seed(r2.key, r2.wd) is None and checkpoints.info(r2.wd)["k"] == 7


def test_a_checkpoint_of_other_scene_code_is_not_restored(tmp_path, running, monkeypatch):
    db, r = running
    arch = tmp_path / "archive"
    archive.pack([tmp_path / "s1"], arch, db, log=None)
    monkeypatch.setattr(C, "code_version", lambda script: "changed-scene-code")
    out = archive.restore([arch], tmp_path / "cat2.sqlite", dest=tmp_path / "restored", log=None)
    assert out["checkpoints"] == [] and out["stale"][0][0] == r.key and "scene code" in out["stale"][0][1]
    assert not (tmp_path / "store" / r.key).exists()


def test_packing_the_done_run_drops_its_archived_checkpoint(tmp_path, running):
    db, r = running
    arch = tmp_path / "archive"
    archive.pack([tmp_path / "s1"], arch, db, log=None)
    cat = C.Catalogue(db)
    cat.claim(r.key, C.this_owner(), "local")
    (r.wd / "result.json").write_text(json.dumps({"status": "done", "repose_angle_deg": 25.0}))
    for f in (r.wd / checkpoints.DIR_NAME).iterdir():            # the scene removes them when done
        f.unlink()
    (r.wd / checkpoints.DIR_NAME).rmdir()
    cat.finish(r.key, C.this_owner(), "done", "", "", 3600.0, r.wd)
    assert archive.pack([tmp_path / "s1"], arch, db, log=None) == (1, 0)
    names = sorted(p.name for p in (arch / r.key).iterdir())
    assert names == ["result.json", "run.json"]
