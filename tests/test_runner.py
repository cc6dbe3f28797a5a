"""The headless runner against real YADE: success, and every kind of failure with its reason."""
import json
from pathlib import Path

import pytest

from seeddem.errors import InputError
from seeddem.runs.runner import run_scene, validate_params
from conftest import requires_yade

FAULTS = Path(__file__).parent / "yade_faults"


def test_unknown_parameter_is_rejected_with_suggestion():
    with pytest.raises(InputError) as e:
        validate_params("clump_props.py", {"templatse": "x.json"})
    assert "templatse" in str(e.value) and "did you mean 'templates'" in str(e.value)


def test_out_of_range_parameter_names_field_and_range():
    with pytest.raises(InputError) as e:
        validate_params("drop_pile.py", {"e_seed_wall": 1.2})
    msg = str(e.value)
    assert msg.startswith("e_seed_wall:") and "(0, 1]" in msg and "1.2" in msg


def test_modulus_in_mpa_gets_a_unit_hint():
    with pytest.raises(InputError) as e:
        validate_params("drop_pile.py", {"shear_modulus_seed": 375})
    assert "MPa" in str(e.value)


@requires_yade
def test_successful_run_returns_result(tmp_path):
    r = run_scene("clump_props.py", {"templates": "geometry/templates/paper1_fit8.json"}, tmp_path, timeout=120)
    assert r.ok, r.reason
    assert r.result["yade_version"] == "2023.02a"
    assert r.result["clumps"][0]["n_spheres"] == 8
    assert (tmp_path / "yade.log").exists() and (tmp_path / "params.json").exists()


@requires_yade
@pytest.mark.parametrize("script, reason", [
    ("fault_exit.py", "exit status 5"),
    ("fault_raise.py", "deliberate failure"),
    ("fault_segv.py", "signal 11"),
    ("fault_nan.py", "nan"),
    ("fault_noresult.py", "no result"),
])
def test_faults_are_failed_runs_with_reason(tmp_path, script, reason):
    r = run_scene(FAULTS / script, {}, tmp_path, timeout=120, validate=False)
    assert not r.ok and r.result is None
    assert reason in r.reason, r.reason


@requires_yade
def test_timeout_kills_the_run(tmp_path):
    r = run_scene(FAULTS / "fault_sleep.py", {}, tmp_path, timeout=8, validate=False)
    assert not r.ok and r.reason.startswith("timeout")
    assert r.wall_time_s < 60


@requires_yade
def test_scene_failure_reason_is_passed_through(tmp_path):
    r = run_scene("clump_props.py", {"templates": str(tmp_path / "missing.json")}, tmp_path, timeout=120)
    assert not r.ok and "template" in r.reason and "cannot read" in r.reason
    data = json.loads((tmp_path / "result.json").read_text())
    assert data["status"] == "failed"
