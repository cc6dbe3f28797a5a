"""Trends the physics must show, on real YADE at smoke, each as a difference in standard errors (not a range),
through the entry points a user runs: `make lift-trend` (seeddem.lift.trend) and `make metering-l4
FIDELITY=smoke` (seeddem.metering.study, the SOURCE=sim path).

* the repose angle rises with seed-seed static friction (0.2 -> 0.5) and with seed-seed rolling friction
  (0 -> 0.2) under the default rolling model (edem_lever), 3 fills per level. Seed-steel rolling friction is
  not asserted: at smoke, 0 -> 0.05 moved the angle by +0.00 +- 1.4 deg over 3 fills each (docs/VALIDATION.md),
  the smoke pile being a few seeds high on the plate;
* the metering rate rises with the wheel speed and with the groove radius (paper 2's L4, its main effects
  against the count noise of the four runs)."""
import math

import pytest

from conftest import requires_yade
from seeddem.lift import trend as lift_trend
from seeddem.metering import study as metering

FILLS = 3


@pytest.fixture(scope="module")
def lift_sweeps(tmp_path_factory):
    """Two levels per sweep, 3 fills each: mus 0.2 / 0.5 (seed-steel mur 0.05, seed-seed mur 0.01), and seed-seed
    mur 0 / 0.2 at paper 1's calibrated point (mus 0.5, seed-steel mur 0.053). 0.01 -> 0.2 at the first centre
    gave +3.57 deg, only 1.7 se: a 3-fill level's sd reached 2.9 deg (docs/VALIDATION.md, 2026-12-22)."""
    out = {}
    for name, levels, centre in (
            ("mus_seed_seed", (0.2, 0.5), {"mus_seed_seed": 0.5, "mur_seed_wall": 0.05, "mur_seed_seed": 0.01}),
            ("mur_seed_seed", (0.0, 0.2), {"mus_seed_seed": 0.5, "mur_seed_wall": 0.053, "mur_seed_seed": 0.0})):
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(lift_trend, "SWEEPS", {name: levels})
            mp.setattr(lift_trend, "CENTRE", centre)
            rows, _ = lift_trend.run(tmp_path_factory.mktemp("trend"), "smoke", fills=FILLS, jobs=2, log=None)
        out[name] = [r for r in rows if r["sweep"] == name]
    return out


def _step(sub):
    """(difference of the two levels' mean image angles, its Welch standard error): lift_trend's own step."""
    assert all(r["n_done"] == FILLS for r in sub), [r["failed"] for r in sub]
    (d, z), = lift_trend.step_sizes(sub, "image")
    return d, d / z


@requires_yade
@pytest.mark.slow
def test_repose_angle_rises_with_seed_seed_friction(lift_sweeps):
    d, se = _step(lift_sweeps["mus_seed_seed"])
    assert d > 2 * se, (d, se, [r["image"] for r in lift_sweeps["mus_seed_seed"]])


@requires_yade
@pytest.mark.slow
def test_repose_angle_rises_with_seed_seed_rolling_friction(lift_sweeps):
    d, se = _step(lift_sweeps["mur_seed_seed"])
    assert d > 2 * se, (d, se, [r["image"] for r in lift_sweeps["mur_seed_seed"]])


@pytest.fixture(scope="module")
def l4(tmp_path_factory):
    out = tmp_path_factory.mktemp("l4")
    # the first replicate of each row (designs/metering_l4.toml has 3: 12 runs, 15 min of the suite)
    metering.run_one_study("l4", out=out, fidelity="smoke", jobs=2, log=None, replicates=1)
    spec, runs = metering.design_runs("l4", "smoke", replicates=1)
    from seeddem.runs.study import run_study
    res = run_study("fluted_wheel.py", runs, out, jobs=1, log=None)          # all done: read from the catalogue
    return [(p, res[n]) for n, p in runs]


def _main_effect(l4, param):
    """(high - low mean rate, its standard error from each run's own sub-window scatter)."""
    levels = sorted({p[param] for p, _ in l4})
    assert len(levels) == 2
    groups = {v: [r.result for p, r in l4 if p[param] == v] for v in levels}
    mean = {v: sum(x["metering_rate_g_s"] for x in g) / len(g) for v, g in groups.items()}
    var = sum((x["rate_sd_g_s"] ** 2 / len(x["subwindow_rates_g_s"])) / len(g) ** 2
              for g in groups.values() for x in g)
    return mean[levels[1]] - mean[levels[0]], math.sqrt(var)


@requires_yade
@pytest.mark.slow
def test_metering_rate_rises_with_wheel_speed_and_groove_radius(l4):
    assert all(r.ok for _, r in l4), [r.reason for _, r in l4 if not r.ok]
    for param in ("wheel_speed_rpm", "groove_radius"):
        d, se = _main_effect(l4, param)
        assert d > 2 * se, (param, d, se)
