"""Adaptive calibration driven by real YADE: the cylinder-lift scene at smoke (250 seeds; smaller piles too often
leave no flank to measure),
budget 7 = the 4 starting runs + 3 validation fills. Checks that the loop runs end to end on real results,
that every output is written, and that a re-run reuses every run (resumable through the run catalogue).
Whether it validates is not asserted: the smoke pile's angle saturates below 25 deg (BENCHMARKS.md).
The side-by-side report then compares it with a chain cut short: paper 1's own optimum (from its table) and 3 real
validation fills of it at smoke, the only chain step run here (the whole chain is 34 runs)."""
import json

import numpy as np
import pytest

from conftest import requires_yade
from seeddem.calibration import adaptive
from seeddem import calibration
from seeddem.calibration import compare as compare_calibrations


@requires_yade
@pytest.mark.slow          # minutes of real YADE: make test-yade-quick leaves it out
def test_adaptive_calibration_on_real_lift_runs(tmp_path):
    kw = dict(budget=7, jobs=2, log=None)
    rec = adaptive.calibrate(tmp_path, "smoke", **kw)
    assert rec["n_simulations"] == 7 and rec["n_search"] == 4 and rec["n_validation"] == 3
    assert not rec["failed"], rec["failed"]
    angles = [float(r) for r in rec["validation_angles"]]
    assert len(angles) == 3 and all(10.0 < a < 45.0 for a in angles)
    assert len(set(angles)) == 3                       # fresh fills: three different piles
    for sym, f in zip("DHF", adaptive.load_factor_file(adaptive.FACTORS).real_factors):
        assert f.low <= rec["chosen"][f.parameter] <= f.high
    for name in ("runs.csv", "region.csv", "validation.md", "adaptive_region.png", "summary.md"):
        assert (tmp_path / name).exists(), name
    saved = json.loads((tmp_path / "adaptive.json").read_text())
    assert saved["validation_angles"] == rec["validation_angles"]
    assert np.isfinite(saved["cpu_time_s_runs"]) and saved["cpu_time_s_runs"] > 0
    # re-run: same sequence, every run reused from the catalogue
    before = {p: p.stat().st_mtime_ns for p in (tmp_path / "runs").glob("*/result.json")}
    assert len(before) == 7
    rec2 = adaptive.calibrate(tmp_path, "smoke", **kw)
    assert rec2["chosen"] == rec["chosen"] and rec2["validation_angles"] == rec["validation_angles"]
    assert {p: p.stat().st_mtime_ns for p in (tmp_path / "runs").glob("*/result.json")} == before

    # side by side with a chain that got as far as its validation (optimum from paper 1's table, real fills)
    chain = tmp_path / "chain"
    calibration.run_step("optimize", root=chain, source="paper", log=None)
    calibration.step_validate(chain / "validate", fidelity="smoke", jobs=2, prev=chain / "optimize", log=None)
    c, a = compare_calibrations.side_by_side(chain, [tmp_path], tmp_path / "compare")
    assert not c["complete"] and c["n_simulations"] == 3 and len(c["validation_angles"]) == 3
    assert c["fidelity"] == a["fidelity"] == "smoke" and c["cpu_s"] > 0
    assert a["n_simulations"] == 7 and a["validation_angles"] == rec["validation_angles"]
    assert a["cpu_s"] == pytest.approx(saved["cpu_time_s_runs"])
    md = (tmp_path / "compare" / "side_by_side.md").read_text()
    assert "validate 3/3" in md and (tmp_path / "compare" / "side_by_side.png").exists()
