"""Checkpoint and resume on real YADE (yade_scripts/checkpoint.py): a smoke lift killed with SIGKILL after
its second checkpoint, started again, resumes from the checkpoint and gives the uninterrupted run's result
to the last digit (the pile file byte for byte); a checkpoint of another run is set aside, not resumed."""
import json
import os
import signal
import threading
import time

import pytest

from seeddem.runs import checkpoints
from seeddem.runs.runner import run_scene

from conftest import requires_yade

PARAMS = {"fidelity": "smoke", "seed": 3, "checkpoint_every_sim_s": 0.1}


def _kill_after_checkpoint(workdir, k, pids, stop):
    """SIGKILL the run's process group once checkpoint k is complete (its latest.json written)."""
    while not stop.is_set():
        ptr = checkpoints.info(workdir)
        if ptr and ptr["k"] >= k and pids:
            os.killpg(pids[0], signal.SIGKILL)
            return
        time.sleep(0.2)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("ck")
    # the uninterrupted run, in a directory holding another run's checkpoint: it must not resume that one
    a = root / "a"
    stale = a / checkpoints.DIR_NAME
    stale.mkdir(parents=True)
    (stale / "latest.json").write_text(json.dumps({"identity": "another-run", "k": 1, "phase": "lift"}))
    ra = run_scene("cylinder_lift.py", PARAMS, a, timeout=900)
    # the killed run, and its restart
    b = root / "b"
    pids, stop = [], threading.Event()
    killer = threading.Thread(target=_kill_after_checkpoint, args=(b, 2, pids, stop), daemon=True)
    killer.start()
    rb1 = run_scene("cylinder_lift.py", PARAMS, b, timeout=900, on_start=pids.append)
    stop.set()
    ptr = checkpoints.info(b)
    rb2 = run_scene("cylinder_lift.py", PARAMS, b, timeout=900)
    return {"a": a, "b": b, "ra": ra, "rb1": rb1, "rb2": rb2, "ptr": ptr}


@requires_yade
def test_a_killed_run_resumes_from_its_checkpoint(runs):
    assert not runs["rb1"].ok and "signal 9" in runs["rb1"].reason, runs["rb1"].reason
    assert runs["ptr"]["k"] >= 2 and runs["ptr"]["phase"] in ("fill", "lift", "rest")
    rb = runs["rb2"]
    assert rb.ok, rb.reason
    res = rb.result
    assert res["processes"] == 2
    assert res["checkpoints"]["resumed_from"]["k"] == runs["ptr"]["k"]
    assert "resumed from" in (runs["b"] / "yade.log").read_text()      # the log goes on, not replaced
    assert checkpoints.info(runs["b"]) is None                         # a done run drops its checkpoints


@requires_yade
def test_the_resumed_result_equals_the_uninterrupted_one_to_the_last_digit(runs):
    ra, rb = runs["ra"], runs["rb2"]
    assert ra.ok, ra.reason
    a, b = ra.result, rb.result
    for k in ("repose_angle_deg", "repose_angle_surface_deg", "steps", "sim_time_s", "n_seeds_in",
              "mass_in_pile_g", "fill_bulk_density_kg_m3", "rest_alternative"):
        assert a[k] == b[k], k
    assert a["energy_trace"] == b["energy_trace"]
    assert (runs["a"] / "result_pile.csv").read_bytes() == (runs["b"] / "result_pile.csv").read_bytes()
    assert a["checkpoints"]["written"] >= 5 and a["checkpoints"]["resumed_from"] is None


@requires_yade
def test_another_runs_checkpoint_is_set_aside(runs):
    aside = [p for p in runs["a"].iterdir() if p.name.startswith(checkpoints.DIR_NAME + ".stale-")]
    assert len(aside) == 1 and (aside[0] / "latest.json").exists()
    assert "belongs to another run" in (runs["a"] / "yade.log").read_text()
    assert runs["ra"].result["processes"] == 1
