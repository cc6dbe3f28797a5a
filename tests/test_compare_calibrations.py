"""The side-by-side report of paper 1's chain and adaptive calibrations (seeddem.calibration.compare) on
study directories written by hand as the runners leave them (no simulator here): costs are the runs' own
summed CPU and wall time, a chain cut short is compared as far as it got, tiers must agree, bad input is
named. The real-YADE use is in tests/test_adaptive_yade.py."""
import json
import shutil

import pytest

from seeddem.calibration import compare as cc
from seeddem.errors import InputError


def _runs(d, angles, cpu=100.0, wall=150.0, failed=0, steps=None):
    for i, a in enumerate(angles):
        p = d / "runs" / f"r{i:02d}" / "result.json"
        p.parent.mkdir(parents=True)
        p.write_text(json.dumps({"status": "done", "repose_angle_deg": a, "cpu_time_s": cpu, "wall_time_s": wall,
                                 "steps": steps, "n_seeds_in": 1000 if steps else None}))
    for i in range(failed):
        p = d / "runs" / f"f{i:02d}" / "result.json"
        p.parent.mkdir(parents=True)
        p.write_text(json.dumps({"status": "failed", "reason": "explosion: x", "cpu_time_s": 5.0, "wall_time_s": 6.0}))


def _chain(root, n_bbd=15, validate=(25.0, 25.5, 25.3)):
    _runs(root / "pb", [25.0] * 12)
    (root / "pb" / "step.json").write_text(json.dumps({"step": "pb", "fidelity": "quick"}))
    _runs(root / "steepest", [26.0] * 4)
    _runs(root / "bbd", [25.0] * (n_bbd - 1), failed=1 if n_bbd else 0)
    if validate:
        (root / "optimize").mkdir()
        (root / "optimize" / "step.json").write_text(json.dumps({"parameters": {"mus_seed_seed": 0.3},
                                                                 "predicted_deg": 25.25}))
        _runs(root / "validate", list(validate))
        m = sum(validate) / 3
        (root / "validate" / "step.json").write_text(json.dumps({
            "fidelity": "quick", "angles": {f"val{i}": a for i, a in enumerate(validate)}, "mean_deg": m,
            "within_physical_sd": abs(m - 25.25) <= 0.49}))


def _adaptive(d, angles=(26.3, 27.8, 27.5), fidelity="quick"):
    _runs(d, [25.0] * 5 + list(angles), cpu=60.0, wall=90.0)
    m = sum(angles) / 3
    (d / "adaptive.json").write_text(json.dumps({
        "fidelity": fidelity, "n_simulations": 8, "failed": [], "chosen": {"mus_seed_seed": 0.41},
        "chosen_predicted_deg": 25.4, "validation_angles": list(angles), "validation_mean_deg": m,
        "validated": abs(m - 25.25) <= 0.49}))


def test_costs_are_summed_over_every_run_and_the_share_is_of_the_chains_runs(tmp_path):
    _chain(tmp_path / "chain")
    _adaptive(tmp_path / "ad")
    chain, ad = cc.side_by_side(tmp_path / "chain", [tmp_path / "ad"], tmp_path / "out")
    assert chain["complete"] and chain["n_simulations"] == 33 and chain["n_failed"] == 1
    assert chain["cpu_s"] == pytest.approx(33 * 100.0 + 5.0) and chain["validated"] is True
    assert ad["n_simulations"] == 8 and ad["cpu_s"] == pytest.approx(8 * 60.0) and ad["validated"] is False
    md = (tmp_path / "out" / "side_by_side.md").read_text()
    assert "| adaptive (ad) | 8 | 0 | 0.24 |" in md                  # 8 of the chain's 33 done runs
    for f in ("side_by_side.csv", "side_by_side.png", "side_by_side.json"):
        assert (tmp_path / "out" / f).exists()


def test_a_chain_cut_short_is_compared_as_far_as_it_got(tmp_path):
    _chain(tmp_path / "chain", n_bbd=0, validate=())
    _adaptive(tmp_path / "ad", angles=(25.1, 25.4, 25.2))
    chain, ad = cc.side_by_side(tmp_path / "chain", [tmp_path / "ad"], tmp_path / "out")
    assert not chain["complete"] and chain["validated"] is None and chain["n_simulations"] == 16
    assert ad["validated"] is True
    md = (tmp_path / "out" / "side_by_side.md").read_text()
    assert "so far: pb 12/12, steepest 4/4, bbd 0/15, validate 0/3" in md and "not yet" in md
    assert "| adaptive (ad) | 8 | 0 | 0.24 |" in md                  # against the protocol's 34


def test_validation_evidence_and_the_chance_of_passing_on_target(tmp_path):
    # 2 Phi(0.49 sqrt(3) / 0.86) - 1 = 0.676; one fill: 0.431, so all 3 fills in the band: 0.080
    assert cc.pass_probability(0.86, 0.49, 3) == pytest.approx(0.6763, abs=1e-4)
    assert cc.pass_probability(0.86, 0.49, 1) ** 3 == pytest.approx(0.0802, abs=1e-4)
    assert cc.pass_probability(0.86, 0.0, 3) == 0.0
    ev = cc.validation_evidence([26.78, 25.80, 22.40], 25.25, 0.49, 0.86)
    assert ev["fills_in_band"] == 0 and ev["offset_deg"] == pytest.approx(-0.2567, abs=1e-4)
    assert ev["offset_se_deg"] == pytest.approx(0.86 / 3 ** 0.5)
    assert ev["true_angle_95"][0] < 25.25 - 0.49 and ev["true_angle_95"][1] > 25.25 + 0.49
    assert cc.validation_evidence([], 25.25, 0.49, 0.86)["fills_in_band"] is None
    with pytest.raises(InputError, match="noise_sd: .*accepted: sd > 0"):
        cc.pass_probability(0.0, 0.49, 3)
    _chain(tmp_path / "chain")                                       # fills 25.0 / 25.5 / 25.3: all in the band
    _adaptive(tmp_path / "a1")
    _adaptive(tmp_path / "a2", angles=(25.1, 25.4, 25.2))
    chain, a1, a2 = cc.side_by_side(tmp_path / "chain", [tmp_path / "a1", tmp_path / "a2"], tmp_path / "out")
    assert chain["fills_in_band"] == 3 and a1["fills_in_band"] == 0
    md = (tmp_path / "out" / "side_by_side.md").read_text()
    assert "3 / 3" in md and "0 / 3" in md and "+1.95 ± 0.50" in md      # a1: mean 27.2
    assert "probability 0.68" in md and "probability 0.08" in md and "validated: 1 of 2" in md
    js = json.loads((tmp_path / "out" / "side_by_side.json").read_text())
    assert js["p_pass_if_on_target"] == pytest.approx(0.6763, abs=1e-4)


def test_work_is_machine_independent_and_mixed_machine_speeds_are_flagged(tmp_path):
    _chain(tmp_path / "chain")
    _adaptive(tmp_path / "ad")
    # the Box-Behnken runs made again on a machine 3x slower: same steps, 3x the CPU
    shutil.rmtree(tmp_path / "chain" / "bbd" / "runs")
    _runs(tmp_path / "chain" / "bbd", [25.0] * 15, cpu=300.0, steps=100_000)
    for s in ("pb", "steepest"):
        shutil.rmtree(tmp_path / "chain" / s / "runs")
        _runs(tmp_path / "chain" / s, [25.0] * (12 if s == "pb" else 4), cpu=100.0, steps=100_000)
    chain, ad = cc.side_by_side(tmp_path / "chain", [tmp_path / "ad"], tmp_path / "out")
    assert chain["clump_steps"] == pytest.approx(31 * 1e8)       # 31 runs; the 3 validation fills carry no steps
    assert chain["clump_steps_per_cpu_s"] == pytest.approx([1e8 / 300, 1e8 / 100])
    assert ad["clump_steps"] == 0 and ad["clump_steps_per_cpu_s"] is None
    md = (tmp_path / "out" / "side_by_side.md").read_text()
    assert "differ by x 3.0" in md and "compare the work column" in md
    _runs(tmp_path / "same" / "pb", [25.0] * 12, cpu=100.0, steps=100_000)
    (tmp_path / "same" / "pb" / "step.json").write_text(json.dumps({"step": "pb", "fidelity": "quick"}))
    cc.side_by_side(tmp_path / "same", [tmp_path / "ad"], tmp_path / "out2")
    assert "differ by" not in (tmp_path / "out2" / "side_by_side.md").read_text()


def test_bad_input_names_the_field(tmp_path):
    with pytest.raises(InputError, match="chain: .* holds none of the step directories"):
        cc.side_by_side(tmp_path / "nothing", [tmp_path], tmp_path / "out")
    _chain(tmp_path / "chain")
    with pytest.raises(InputError, match="adaptive: .* has no readable adaptive.json"):
        cc.side_by_side(tmp_path / "chain", [tmp_path / "missing"], tmp_path / "out")
    _adaptive(tmp_path / "ad", fidelity="smoke")
    with pytest.raises(InputError, match="fidelity: .*different tiers"):
        cc.side_by_side(tmp_path / "chain", [tmp_path / "ad"], tmp_path / "out")
    assert cc.main(["--chain", str(tmp_path / "nothing"), "--adaptive", str(tmp_path / "ad")]) == 2
