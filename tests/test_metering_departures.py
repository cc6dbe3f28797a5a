"""The departures table and the lever scan of the fluted-wheel meter (seeddem.metering.departures): the
statistics on a test double of finished runs, and every departure a valid scene parameter set."""
import math
from types import SimpleNamespace

import pytest

from seeddem.metering import departures as D
from seeddem.runs.runner import validate_params


def fake_run(rate, seeds_per_s=100.0, ok=True, reason=""):
    """Test double of a finished RunResult."""
    return SimpleNamespace(ok=ok, reason=reason, result={"metering_rate_g_s": rate, "seeds_per_s": seeds_per_s,
                                                          "bed_layers_min": 3.5} if ok else None)


def test_arm_statistics_skip_failed_fills_and_name_them():
    s = D.arm_stats([fake_run(2.0), fake_run(2.4), fake_run(None, ok=False, reason="explosion: x")])
    assert s["n"] == 2 and s["mean_g_s"] == pytest.approx(2.2) and s["sd_g_s"] == pytest.approx(math.sqrt(0.08))
    assert s["failed"] == ["explosion: x"] and s["bed_layers_min"] == 3.5


def test_difference_is_welch_and_one_fill_arms_take_the_pooled_sd():
    base = D.arm_stats([fake_run(2.0), fake_run(2.2), fake_run(2.4)])
    arm = D.arm_stats([fake_run(3.0), fake_run(3.4)])
    d, se, pct = D.difference(arm, base, None)
    assert d == pytest.approx(1.0) and pct == pytest.approx(100 * 1.0 / 2.2)
    assert se == pytest.approx(math.sqrt(0.08 / 2 + 0.04 / 3))
    one = D.arm_stats([fake_run(2.6)])
    pool = D.pooled_sd([base, arm, one])
    assert pool == pytest.approx(math.sqrt((2 * 0.04 + 1 * 0.08) / 3))
    d1, se1, _ = D.difference(one, base, pool)
    assert d1 == pytest.approx(0.4) and se1 == pytest.approx(math.sqrt(pool ** 2 + 0.04 / 3))


def test_lever_interpolation_finds_the_target_crossing_or_none():
    assert D.interpolate_for_target([0.002, 0.003, 0.004], [2.0, 3.0, 4.6], target=3.79) == pytest.approx(
        0.003 + 0.79 / 1.6 * 0.001)
    assert D.interpolate_for_target([0.002, 0.003], [1.0, 2.0], target=3.79) is None


def test_every_departure_is_a_valid_parameter_set_and_the_union_ratio_is_the_templates():
    assert D.union_mass_ratio() == pytest.approx(1.59, abs=0.01)
    for name, (paper, ours, params) in D.departures().items():
        assert paper and ours
        validate_params("fluted_wheel.py", dict(D.OPERATING_POINT, fidelity="quick", seed=1, **params))


def test_bad_cli_input_is_named(capsys):
    assert D.main(["--lever", "brush_gap"]) == 2
    assert "lever" in capsys.readouterr().err
    assert D.main(["--only", "no_such"]) == 2
    assert "only" in capsys.readouterr().err
    assert D.main(["--fills", "0"]) == 2
    assert "fills" in capsys.readouterr().err


def test_one_fill_arms_without_a_pool_fall_back_to_their_own_count_noise():
    def run(rate, sd):
        return SimpleNamespace(ok=True, reason="", result={"metering_rate_g_s": rate, "seeds_per_s": 1.0,
                                                           "rate_sd_g_s": sd, "subwindow_rates_g_s": [0] * 4})
    a, b = D.arm_stats([run(3.0, 0.4)]), D.arm_stats([run(2.0, 0.2)])
    assert a["within_run_se_g_s"] == pytest.approx(0.2)
    d, se, _ = D.difference(a, b, D.pooled_sd([a, b]))
    assert d == pytest.approx(1.0) and se == pytest.approx(math.sqrt(0.04 + 0.01))


def test_rolling_friction_on_the_meter_needs_the_frequent_set_up():
    with pytest.raises(Exception) as e:
        validate_params("fluted_wheel.py", dict(D.OPERATING_POINT, fidelity="quick", seed=1, mur_seed_seed=0.01))
    assert getattr(e.value, "field", None) == "pair_fix_period" and "at most 10" in str(e.value)
    validate_params("fluted_wheel.py", dict(D.OPERATING_POINT, fidelity="quick", seed=1, mur_seed_seed=0.01,
                                            pair_fix_period=10))


def test_an_arm_setting_wins_over_a_setting_for_every_run():
    (name, p), = D.arm_runs("shallow_bed", {"n_seeds": 300}, "smoke", 1, base={"n_seeds": 200, "seed": 5})
    assert name == "shallow_bed_f1" and p["n_seeds"] == 300 and p["seed"] == D.SEED_BASE
    assert p["wheel_speed_rpm"] == D.OPERATING_POINT["wheel_speed_rpm"] and p["fidelity"] == "smoke"


def test_lever_compares_each_level_with_paper2_at_its_own_setting():
    op = dict(D.OPERATING_POINT)
    assert D.paper2_rate_of(op) == pytest.approx(3.79)                         # the operating point
    assert D.paper2_rate_of(dict(op, wheel_speed_rpm=24.25)) == pytest.approx(2.02)   # Table 9, z_w 20
    assert D.paper2_rate_of(dict(op, wheel_speed_rpm=55.67, groove_radius=0.002)) == pytest.approx(0.74)  # Table 8
    assert D.paper2_rate_of(dict(op, wheel_speed_rpm=30.0)) is None
    assert D.ours_over_paper2(3.0, None) is None and D.ours_over_paper2(2.0, 4.0) == pytest.approx(0.5)
