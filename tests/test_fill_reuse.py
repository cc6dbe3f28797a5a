"""Fill reuse (seeddem.calibration.fill_reuse): the comparison's statistics, and the study driven by a test double of the
lift (FakeLift). The real-YADE run is tests/test_fill_reuse_yade.py."""
import json
import math

import numpy as np
import pytest

from seeddem.calibration import fill_reuse
from seeddem.errors import InputError
from seeddem.runs.runner import RunResult


def test_point_table_difference_and_standard_error():
    r = fill_reuse.point_table([20.0, 22.0, 24.0], [21.0, 23.0])
    assert r["complete"] and r["fresh_mean"] == 22.0 and r["reused_mean"] == 22.0
    assert r["diff"] == 0.0
    assert math.isclose(r["diff_se"], math.sqrt(4.0 / 3 + 2.0 / 2))
    half = fill_reuse.point_table([20.0, 22.0], [21.0])
    assert not half["complete"] and half["diff"] is None and half["reused_sd"] is None


def test_pooled_sd_weights_by_degrees_of_freedom():
    assert math.isclose(fill_reuse.pooled_sd([[1.0, 3.0], [5.0, 5.0, 5.0]]), math.sqrt(2.0 / 3))
    assert fill_reuse.pooled_sd([[1.0]]) is None


def test_verdict_judges_the_mean_change_and_reports_points():
    rows = [dict(complete=True, diff=0.5, diff_se=0.2), dict(complete=True, diff=-0.3, diff_se=0.4),
            dict(complete=False, diff=None, diff_se=None)]
    v = fill_reuse.verdict(rows, 0.4)
    assert math.isclose(v["mean_change_deg"], 0.1) and math.isclose(v["mean_change_se_deg"], math.sqrt(0.2) / 2)
    assert v["criterion_met"] and not v["mean_change_significant"]
    assert v["points_within_fill_sd"] == 1 and v["n_points"] == 2 and v["any_point_significant"]  # 0.5 > 2 x 0.2
    assert not fill_reuse.verdict(rows, 0.05)["criterion_met"]
    assert fill_reuse.verdict(rows[2:], 1.0) is None


class FakeLift:
    """Test double of the cylinder-lift scene: angle = 20 + 8 mus + 3 mus_w + N(0, 0.5) from the seed, and
    `bias` deg more when the run starts from a reused fill; writes no files, reports a fill_npz path."""

    def __init__(self, bias=0.0):
        self.bias, self.calls = bias, []

    def __call__(self, script, runs, study_dir, **kw):
        out = {}
        for name, p in runs:
            self.calls.append((name, p.get("fill_from")))
            rng = np.random.default_rng(p["seed"] * 1000 + len(self.calls))
            y = 20 + 8 * p["mus_seed_seed"] + 3 * p["mus_seed_wall"] + rng.normal(0, 0.5)
            y += self.bias if p.get("fill_from") else 0.0
            out[name] = RunResult("done", params=p, result={
                "repose_angle_deg": y, "cpu_time_s": 10.0 if p.get("fill_from") else 14.0,
                "fill_sim_s": 0.05 if p.get("fill_from") else 0.2,
                "fill_npz": f"{study_dir}/runs/{name}/result_fill.npz"})
        return out


def test_study_reuses_the_centre_fills_and_reports(tmp_path):
    sim = FakeLift()
    rec = fill_reuse.study(tmp_path, "smoke", fills=3, run_study_fn=sim, log=None)
    reused = [(n, f) for n, f in sim.calls if f]
    assert len(reused) == 4 * 3                      # every point, every source fill
    assert {f.split("/runs/")[1].split("/")[0] for _, f in reused} == {"centre_fill01", "centre_fill02",
                                                                       "centre_fill03"}
    assert all(n.endswith(f.split("centre_fill")[1].split("/")[0]) for n, f in reused)   # k-th from source k
    assert len(rec["points"]) == 4 and all(r["complete"] for r in rec["points"])
    assert rec["criterion_met"] is True               # no bias: differences are noise, ~0.4 deg
    assert rec["points"][0]["cpu_reused_s"] == 10.0 and rec["points"][0]["cpu_fresh_s"] == 14.0
    for f in ("fill_reuse.csv", "fill_reuse.md", "fill_reuse.png", "fill_reuse.json", "summary.md"):
        assert (tmp_path / f).exists(), f
    assert json.loads((tmp_path / "fill_reuse.json").read_text())["fills"] == 3


def test_a_biased_reuse_fails_the_criterion(tmp_path):
    rec = fill_reuse.study(tmp_path, "smoke", fills=3, run_study_fn=FakeLift(bias=3.0), log=None)
    assert rec["criterion_met"] is False and rec["verdict"]["mean_change_significant"]
    assert "NOT within" in (tmp_path / "summary.md").read_text()


def test_failed_source_fill_is_named_and_its_reuse_skipped(tmp_path):
    base = FakeLift()

    def flaky(script, runs, study_dir, **kw):
        out = base(script, runs, study_dir, **kw)
        if "centre_fill02" in out:
            out["centre_fill02"] = RunResult("failed", reason="explosion: test")
        return out
    rec = fill_reuse.study(tmp_path, "smoke", fills=3, run_study_fn=flaky, log=None)
    assert ("centre_fill02", "explosion: test") in rec["failed"]
    assert all(r["n_reused"] == 2 for r in rec["points"])
    with pytest.raises(InputError, match="fills"):
        fill_reuse.study(tmp_path, "smoke", fills=1, run_study_fn=flaky, log=None)
