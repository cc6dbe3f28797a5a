"""Adaptive calibration (seeddem.stats.surrogate, seeddem.calibration.adaptive): the surrogate's maths, and the loop driven by a
test double of the simulator (FakeLiftSimulator, a known smooth response + seeded noise). The real-YADE run of
the loop is tests/test_adaptive_yade.py."""
import json
from pathlib import Path

import numpy as np
import pytest

from seeddem.calibration import adaptive
from seeddem.stats import doe
from seeddem.stats import surrogate
from seeddem.errors import InputError
from seeddem.runs.runner import RunResult


def test_linear_response_recovered_exactly():
    rng = np.random.default_rng(1)
    X = rng.uniform(-1, 1, (7, 3))
    f = lambda X: 25.0 + 2.0 * X[:, 0] - 1.5 * X[:, 1] + 0.25 * X[:, 2]
    m = surrogate.gp_fit(X, f(X), noise_sd=1e-6, signal_sd=1.0)
    Xs = rng.uniform(-1, 1, (50, 3))
    mean, sd = surrogate.gp_predict(m, Xs)
    assert np.max(np.abs(mean - f(Xs))) < 1e-8
    assert np.allclose(m["beta"], [25.0, 2.0, -1.5, 0.25], atol=1e-8)
    assert np.all(sd >= 0)


def test_prediction_sd_grows_away_from_runs_and_noise_is_propagated():
    X = np.array([[-0.5], [0.0], [0.5]])
    y = np.array([1.0, 2.0, 3.0])
    m = surrogate.gp_fit(X, y, noise_sd=0.3)
    _, sd_in = surrogate.gp_predict(m, [[0.0]])
    _, sd_out = surrogate.gp_predict(m, [[1.0]])
    assert 0 < sd_in[0] < 0.3 < sd_out[0]


def test_band_probability():
    assert surrogate.band_probability(25.25, 1e-9, 25.25, 0.49) == pytest.approx(1.0)
    assert surrogate.band_probability(25.25, 0.49, 25.25, 0.49) == pytest.approx(0.6827, abs=1e-4)
    assert surrogate.band_probability(30.0, 0.1, 25.25, 0.49) < 1e-12
    # run noise widens the spread: a run at a point whose mean is exactly on target lands in the band less often
    assert surrogate.band_probability(25.25, 0.1, 25.25, 0.49, noise_sd=0.4) < \
        surrogate.band_probability(25.25, 0.1, 25.25, 0.49)


def test_loo_residuals_are_standardised():
    rng = np.random.default_rng(3)
    X = rng.uniform(-1, 1, (30, 2))
    y = 3 * X[:, 0] + rng.normal(0, 0.5, 30)
    z = surrogate.loo_residuals(X, y, noise_sd=0.5)
    assert 0.5 < np.std(z) < 1.5


def test_initial_design_is_orthogonal_resolution_iii():
    X = doe.initial_design(3)
    assert X.shape == (4, 3) and np.allclose(np.abs(X), doe.INITIAL_SPREAD)
    assert doe.is_orthogonal(X / doe.INITIAL_SPREAD) and doe.is_balanced(X / doe.INITIAL_SPREAD)


class FakeLiftSimulator:
    """Test double of the cylinder-lift scene: angle = 21 + 9 (mus - 0.2)/0.6 + 40 (mur_w - 0.01) + 0.5 (e - 0.5)
    plus N(0, noise) from the run's seed. The target 25.25 deg is reached on a plane through the box."""

    def __init__(self, noise=0.4):
        self.noise, self.calls = noise, []

    def angle(self, p):
        return 21.0 + 9.0 * (p["mus_seed_seed"] - 0.2) / 0.6 + 40.0 * (p["mur_seed_wall"] - 0.01) \
            + 0.5 * (p["e_seed_wall"] - 0.5)

    def __call__(self, script, runs, study_dir, **kw):
        out = {}
        for name, p in runs:
            self.calls.append(name)
            y = self.angle(p) + np.random.default_rng(p["seed"]).normal(0, self.noise)
            out[name] = RunResult("done", result={"repose_angle_deg": y, "wall_time_s": 1.0, "cpu_time_s": 1.0,
                                                  "timing": {"outside_engine_share": 0.01}}, params=p)
        return out


def test_adaptive_reaches_band_with_a_quarter_of_the_protocol(tmp_path):
    sim = FakeLiftSimulator(noise=0.2)
    rec = adaptive.calibrate(tmp_path, "quick", budget=8, jobs=2, noise_sd=0.2, run_study_fn=sim, log=None)
    assert rec["n_simulations"] <= 8 == rec["budget"]
    assert rec["validated"]
    # the chosen point's true mean angle is inside the band
    true = sim.angle(dict(rec["chosen"]))
    assert abs(true - 25.25) <= 0.49
    # the region is a surface: it spans most of the weakly acting factor F's range
    lo, hi = rec["region_ranges"]["F"]
    assert hi - lo > 0.1
    for f in ("runs.csv", "runs.md", "region.csv", "history.csv", "validation.md", "adaptive_region.png",
              "adaptive_progress.png", "loo_predicted_vs_observed.png", "summary.md", "adaptive.json"):
        assert (tmp_path / f).exists(), f
    assert "34" in (tmp_path / "summary.md").read_text()


class ReseededFake(FakeLiftSimulator):
    def __init__(self, noise, offset):
        super().__init__(noise)
        self.offset = offset

    def __call__(self, script, runs, study_dir, **kw):
        return super().__call__(script, [(n, dict(p, seed=p["seed"] + 1000 * self.offset)) for n, p in runs],
                                study_dir, **kw)


def test_adaptive_hit_rate_at_half_the_band(tmp_path):
    """At a run noise of 0.4 deg (most of the band's half-width 0.49), over 10 noise draws: the chosen
    point's true angle is in the band in >= 8, and the 3-fill validation (itself noisy) passes in >= 6."""
    truly, validated = 0, 0
    for k in range(10):
        sim = ReseededFake(0.4, k)
        rec = adaptive.calibrate(tmp_path / str(k), "quick", noise_sd=0.4, run_study_fn=sim, log=None)
        truly += abs(sim.angle(rec["chosen"]) - 25.25) <= 0.49
        validated += rec["validated"]
    assert truly >= 8 and validated >= 6, (truly, validated)


def test_replicate_calibrations_use_fresh_fills_and_tabulate(tmp_path):
    sim = FakeLiftSimulator(noise=0.4)
    recs = adaptive.replicate_calibrations(tmp_path, 2, fidelity="quick", noise_sd=0.4, run_study_fn=sim, log=None)
    assert [r["seed_offset"] for r in recs] == [0, adaptive.REPLICATE_SEED_STEP]
    seeds = [{int(row.split(",")[2]) for row in (tmp_path / f"rep0{k}" / "runs.csv").read_text().splitlines()[1:]}
             for k in (1, 2)]
    assert seeds[0] and not seeds[0] & seeds[1]          # no fill shared between replicates
    md = (tmp_path / "replicates.md").read_text()
    assert "rep01" in md and "rep02" in md
    assert f"{sum(r['validated'] for r in recs)} of 2" in md
    with pytest.raises(InputError, match="replicates"):
        adaptive.replicate_calibrations(tmp_path, 0, run_study_fn=sim, log=None)


def test_adaptive_is_deterministic_given_results(tmp_path):
    a = adaptive.calibrate(tmp_path / "a", "quick", noise_sd=0.4, run_study_fn=FakeLiftSimulator(), log=None)
    b = adaptive.calibrate(tmp_path / "b", "quick", noise_sd=0.4, run_study_fn=FakeLiftSimulator(), log=None)
    assert a["chosen"] == b["chosen"] and a["validation_angles"] == b["validation_angles"]


def test_failed_runs_are_named_and_left_out(tmp_path):
    sim = FakeLiftSimulator()

    def flaky(script, runs, study_dir, **kw):
        out = sim(script, runs, study_dir, **kw)
        if "ad02" in out:
            out["ad02"] = RunResult("failed", reason="exploded: NaN position", params={})
        return out
    rec = adaptive.calibrate(tmp_path, "quick", budget=9, run_study_fn=flaky, log=None)
    assert ("ad02", "exploded: NaN position") in [tuple(f) for f in rec["failed"]]
    assert "ad02: exploded" in (tmp_path / "summary.md").read_text()


def test_bad_budget_and_noise(tmp_path):
    with pytest.raises(InputError, match="budget"):
        adaptive.calibrate(tmp_path, "quick", budget=5, run_study_fn=FakeLiftSimulator(), log=None)
    with pytest.raises(InputError, match="noise_sd"):
        adaptive.calibrate(tmp_path, "quick", noise_sd=0, run_study_fn=FakeLiftSimulator(), log=None)


def test_reach_sentence_tells_out_of_reach_from_uncertain():
    from seeddem.calibration.adaptive import _reach_sentence
    low = {"min_deg": 21.3, "max_deg": 23.1}
    span = {"min_deg": 20.9, "max_deg": 28.0}
    assert "out of reach" in _reach_sentence(0, low, 25.25, 0.49)
    assert "too uncertain" in _reach_sentence(0, span, 25.25, 0.49)
    assert _reach_sentence(5, span, 25.25, 0.49) == ""


class QuickLiftDouble:
    """Test double of the quick lift over all of paper 1's factors: curved in the seed-seed friction, linear in
    the rest, and a fill-to-fill noise of 0.9 deg (the pooled sd of 16 replicate-fill dof at quick, 1000-seed
    piles; four or sixteen side views give the same 0.86 deg, so the scatter is the pile's, not the camera's).
    ``rep`` draws the noise of an independent replicate calibration. Writes each result.json like a scene."""
    NOISE = 0.9

    def __init__(self, rep):
        self.rep, self.n = rep, 0

    def angle(self, p):
        x = p.get("mus_seed_seed", 0.5) - 0.42          # unset parameters: the scene defaults
        return (25.25 + 7.0 * x - 6.0 * x * x + 20.0 * ((p.get("mur_seed_wall") or 0.02) - 0.04)
                - 1.3 * ((p.get("mus_seed_wall") or 0.56) - 0.75) - 3.0 * ((p.get("e_seed_wall") or 0.5) - 0.5)
                + 5.0 * (p.get("mur_seed_seed", 0.01) - 0.01))

    def __call__(self, script, runs, study_dir, **kw):
        out = {}
        for name, p in runs:
            self.n += 1
            noise = np.random.default_rng(int(p["seed"]) * 31 + 7919 * self.rep).normal(0, self.NOISE)
            res = {"repose_angle_deg": self.angle(p) + noise, "wall_time_s": 1.0, "cpu_time_s": 1.0,
                   "timing": {"outside_engine_share": 0.01}}
            wd = Path(study_dir) / "runs" / name
            wd.mkdir(parents=True, exist_ok=True)
            (wd / "result.json").write_text(json.dumps(res))
            out[name] = RunResult("done", result=res, params=p, workdir=wd)
        return out


def test_adaptive_against_the_chain_on_a_test_double(tmp_path, monkeypatch):
    """Paper 1's chain (PB -> steepest ascent -> BBD -> optimum -> 3-fill validation) and the adaptive search of
    designs/adaptive_friction.toml, each calibrated N times on the same quick-lift double with fresh noise.
    Over 30 replicates (this code with N = 30): chain 34 runs, validated 15/30, chosen point truly in the band
    16/30 (median |error| 0.46 deg); adaptive 8 runs, validated 18/30, truly in the band 22/30 (0.25 deg). At
    0.9 deg of fill noise a 3-fill validation of a perfect point passes only 65 % of the time, for either."""
    from seeddem import calibration
    from seeddem.calibration import common
    n = 6
    chain_true, adapt_true, chain_runs, adapt_runs = 0, 0, [], []
    for k in range(n):
        sim = QuickLiftDouble(k)
        monkeypatch.setattr(common, "run_study", sim)
        rec = calibration.calibration(root=tmp_path / f"chain{k}", fidelity="quick", source="sim", log=None)
        assert sim.n == rec["n_runs"]
        chain_runs.append(sim.n)
        chain_true += abs(sim.angle(rec["parameters"]) - 25.25) <= 0.49
        sim = QuickLiftDouble(k)
        rec = adaptive.calibrate(tmp_path / f"adaptive{k}", "quick", factors=adaptive.PROJECT_ROOT / "designs" /
                                 "adaptive_friction.toml", run_study_fn=sim, log=None)
        adapt_runs.append(sim.n)
        adapt_true += abs(sim.angle(dict(rec["chosen"])) - 25.25) <= 0.49
    assert max(adapt_runs) <= 34 // 4 and min(chain_runs) >= 4 * max(adapt_runs), (chain_runs, adapt_runs)
    # on these draws: chain 3 of 6, adaptive 4 of 6
    assert adapt_true >= max(chain_true, n // 2), (adapt_true, chain_true)


class SaturatingQuickDouble(QuickLiftDouble):
    """Test double of the quick lift whose angle saturates in the seed-seed friction D, as measured at quick:
    27.83 - 35 exp(-8.6 D) passes through the screening's mean (25.18 deg at D 0.30, the mean of Table 1's
    0.24/0.36), the 4 fills near the linear-scale box's answer (26.84 deg at D 0.41-0.43) and paper 1's
    calibrated parameters (27.35 deg at D 0.50, 6 fills); the target 25.25 deg lies at D 0.30. The other
    terms and the 0.86 deg fill noise are QuickLiftDouble's."""
    NOISE = 0.86

    def angle(self, p):
        return (27.83 - 35.0 * np.exp(-8.6 * p.get("mus_seed_seed", 0.5))
                + 20.0 * ((p.get("mur_seed_wall") or 0.02) - 0.04) - 1.3 * ((p.get("mus_seed_wall") or 0.56) - 0.75)
                - 3.0 * ((p.get("e_seed_wall") or 0.5) - 0.5))


def test_log_scale_box_on_a_saturating_double(tmp_path):
    """The default box (designs/adaptive_paper1.toml) searches D and H on a log scale. On the saturating double,
    6 replicate calibrations each with the log scale and with the same box on a linear scale: the log scale
    puts the chosen point truly in the band more often and nearer the target. Measured with 30 replicates
    (this code): linear truly in the band 8/30 (median |error| 0.78 deg), validated 11/30; log 18/30 (0.40
    deg), validated 14/30 - the 3-fill validation at 0.86 deg of noise stays a coin toss."""
    linear = tmp_path / "linear.toml"
    linear.write_text(adaptive.FACTORS.read_text().replace('scale = "log"\n', ""))
    truly, err = {}, {}
    for name, box in (("log", adaptive.FACTORS), ("linear", linear)):
        e = []
        for k in range(6):
            sim = SaturatingQuickDouble(k)
            rec = adaptive.calibrate(tmp_path / f"{name}{k}", "quick", factors=box, run_study_fn=sim, log=None)
            assert rec["n_simulations"] <= 8
            e.append(abs(sim.angle(dict(rec["chosen"])) - 25.25))
        truly[name], err[name] = sum(v <= 0.49 for v in e), float(np.median(e))
    # on these draws: log 5 of 6 (median 0.29 deg), linear 1 of 6 (1.02 deg)
    assert truly["log"] >= 4 and truly["log"] > truly["linear"], truly
    assert err["log"] < err["linear"], err
