"""Archived speed sweeps read back as records (seeddem.metering.records), on a hand-made archive: no simulator."""
import json

import pytest

from seeddem.metering.records import archived_speed_sweeps, sweep_line


def _run(root, key, speed, rate, code="c1", study="results/metering/quick/speed", status="done",
         script="fluted_wheel.py"):
    d = root / "meter-archive" / key
    d.mkdir(parents=True)
    (d / "run.json").write_text(json.dumps({"script": script, "code_version": code, "finished_at": 0,
                                            "params": {"wheel_speed_rpm": speed}, "used_by": [[study, key]]}))
    (d / "result.json").write_text(json.dumps({"status": status, "metering_rate_g_s": rate, "seeds_per_s": 50 * rate}))


def test_sweeps_group_by_code_version_and_speed_and_skip_other_studies(tmp_path):
    _run(tmp_path, "a", 24.25, 2.0)
    _run(tmp_path, "b", 24.25, 2.2)
    _run(tmp_path, "c", 55.67, 4.4)
    _run(tmp_path, "d", 55.67, 9.9, code="c2")                          # another code version: its own sweep
    _run(tmp_path, "e", 38.17, 9.9, study="results/metering/quick/l4")   # not a speed sweep
    _run(tmp_path, "f", 38.17, 9.9, script="cylinder_lift.py")
    sweeps = archived_speed_sweeps(tmp_path)
    assert set(sweeps) == {("meter-archive", "c1"), ("meter-archive", "c2")}
    points = sweeps[("meter-archive", "c1")]["points"]
    assert sorted((n, rate) for n, rate, _ in points) == [(24.25, 2.0), (24.25, 2.2), (55.67, 4.4)]
    fit, at_target = sweep_line(points)
    assert fit.slope == pytest.approx((4.4 - 2.1) / (55.67 - 24.25))
    assert at_target == pytest.approx(24.25 + (3.79 - 2.1) / fit.slope)
    assert sweep_line(sweeps[("meter-archive", "c2")]["points"]) == (None, None)    # one speed: no line
