"""Fidelity-against-cost study (seeddem.lift.fidelity_cost): the tables, reference, power-law fit and the sphere-count
rule, with a test double of the lift (FakeLift: a known angle and cost per level); the real-YADE run is
test_fidelity_cost_on_real_lift_runs below (tiny piles)."""
import json
import math

import numpy as np
import pytest

from conftest import requires_yade
from seeddem.lift import fidelity_cost as fc
from seeddem.errors import InputError
from seeddem.runs.runner import RunResult


def test_power_law_fit_recovers_exponent():
    x = np.array([250, 500, 1000, 2000, 4000])
    f = fc.fit_power_law(x, 0.3 * x ** 1.25)
    assert f["b"] == pytest.approx(1.25, abs=1e-9) and f["a"] == pytest.approx(0.3, rel=1e-9)
    assert f["b_ci95"] == pytest.approx(0.0, abs=1e-6)


class FakeLift:
    """Test double of the lift scene: the angle rises with spheres per clump and saturates above 8; CPU time
    grows as n_seeds^1.2 x spheres^0.8; seeded noise 0.2 deg. Fills of level 'spheres06' fail if asked."""

    def __init__(self, fail=()):
        self.fail, self.calls = set(fail), 0

    def __call__(self, script, runs, study_dir, **kw):
        out = {}
        for name, p in runs:
            self.calls += 1
            if name.split("_")[0] in self.fail:
                out[name] = RunResult("failed", reason="exploded", params=p)
                continue
            n_sph = int(str(p.get("template", "fit4")).split("fit")[1].split(".")[0]) \
                if "fit" in str(p.get("template", "")) else 4
            n = p.get("n_seeds", 1000)
            angle = 27.0 - 4.0 * math.exp(-n_sph / 3.0) + np.random.default_rng(p["seed"]).normal(0, 0.2)
            cpu = 1e-3 * n ** 1.2 * n_sph ** 0.8
            out[name] = RunResult("done", result={"repose_angle_deg": angle, "cpu_time_s": cpu, "wall_time_s": cpu,
                                                  "steps": 1000, "n_seeds_in": n, "n_spheres_per_seed": n_sph},
                                  params=p)
        return out


def test_study_tables_reference_and_scaling(tmp_path):
    rec = fc.study(tmp_path, ["spheres", "seeds"], "quick", 3, run_study_fn=FakeLift(), log=None)
    sph = rec["sweeps"]["spheres"]
    assert [r["x"] for r in sph] == [1, 2, 4, 8, 16, 32]
    assert all(r["complete"] for r in sph)
    assert sph[-1]["minus_ref_deg"] == 0.0                     # the finest level is the reference
    assert sph[0]["minus_ref_deg"] < -2.0                      # one sphere is far off
    assert rec["enough_spheres"] in (8, 16)                    # saturated within 0.49 deg from there on
    assert rec["scaling"]["seeds"]["b"] == pytest.approx(1.2, abs=1e-6)
    assert rec["scaling"]["spheres"]["b"] == pytest.approx(0.8, abs=1e-6)
    for f in ("spheres.csv", "spheres.md", "spheres.png", "seeds.png", "scaling.md", "scaling.png", "summary.md"):
        assert (tmp_path / f).exists(), f
    json.loads((tmp_path / "fidelity_cost.json").read_text())


def test_a_failed_fill_leaves_its_level_out(tmp_path):
    rec = fc.study(tmp_path, ["spheres"], "quick", 3, run_study_fn=FakeLift(fail={"spheres06"}), log=None)
    last = rec["sweeps"]["spheres"][-1]
    assert not last["complete"] and last["n_done"] == 0 and len(last["failed"]) == 3
    assert rec["sweeps"]["spheres"][-2]["minus_ref_deg"] == 0.0          # reference falls back to 16
    assert "exploded" in (tmp_path / "spheres.md").read_text()


def test_every_sweep_contains_its_base_tiers_own_setting():
    """From smoke the modulus and seed sweeps have their own levels; each level list holds the base's value."""
    from fidelity import tier_values
    for base in ("smoke", "quick"):
        tv = tier_values("cylinder_lift", base)
        for sweep, param in (("modulus", "modulus_scale"), ("seeds", "n_seeds"), ("dt", "dt_factor"),
                             ("lift_speed", "lift_speed"), ("spheres", "template")):
            assert tv[param] in fc.sweep_levels(sweep, base), (base, sweep)
        runs = fc.level_runs("modulus", base, 2)
        assert len(runs) == 2 * len(fc.sweep_levels("modulus", base))
    assert max(fc.sweep_levels("seeds", "smoke")) == 2000 and max(fc.sweep_levels("seeds", "quick")) == 8000


def test_bad_input(tmp_path):
    with pytest.raises(InputError, match="sweeps"):
        fc.study(tmp_path, ["nope"], run_study_fn=FakeLift(), log=None)
    with pytest.raises(InputError, match="fills"):
        fc.study(tmp_path, ["dt"], fills=1, run_study_fn=FakeLift(), log=None)
    with pytest.raises(InputError, match=r"levels\[1\]: must be an integer"):
        fc.parse_levels("seeds", "4000,80.5")
    with pytest.raises(InputError, match=r"levels\[0\]: no template"):
        fc.parse_levels("spheres", "3")
    assert fc.main(["--sweeps", "seeds,dt", "--levels", "4000", "--no-run", "--out", str(tmp_path)]) == 2


def test_cost_only_scaling_with_levels_of_its_own(tmp_path):
    """One fill per level is enough for the cost's exponent; the levels replace the tier's."""
    levels = {"seeds": fc.parse_levels("seeds", "1000, 4000,8000")}
    rec = fc.study(tmp_path, ["seeds"], "smoke", fills=1, run_study_fn=FakeLift(), log=None, levels=levels,
                   cost_only=True)
    rows = rec["sweeps"]["seeds"]
    assert [r["x"] for r in rows] == [1000, 4000, 8000] and all(r["n_done"] == 1 for r in rows)
    assert rec["scaling"]["seeds"]["b"] == pytest.approx(1.2) and rec["scaling"]["seeds"]["n"] == 3
    assert fc.parse_levels("spheres", "8,16") == [fc.TPL.format(8), fc.TPL.format(16)]


@requires_yade
@pytest.mark.slow          # minutes of real YADE: make test-yade-quick leaves it out
def test_fidelity_cost_on_real_lift_runs(tmp_path):
    """The lift-speed sweep at smoke (250-seed piles: 60-120 seeds too often leave no flank to measure), 2 fills
    per level: real runs, every level complete, the tables and plots written, and a second call (--no-run)
    reports the same from the catalogue. Two of the tier's three speeds: the 0.02 m/s level (the slowest lift,
    ~40 % of the sweep's CPU) adds no code path."""
    rec = fc.study(tmp_path, ["lift_speed"], "smoke", 2, jobs=2, log=None, levels={"lift_speed": [0.1, 0.05]})
    rows = rec["sweeps"]["lift_speed"]
    assert [r["x"] for r in rows] == [0.1, 0.05]
    assert all(r["complete"] and 5.0 < r["angle_mean"] < 50.0 and r["cpu_s"] > 0 for r in rows), rows
    assert (tmp_path / "lift_speed.png").exists() and (tmp_path / "summary.md").exists()
    again = fc.study(tmp_path, ["lift_speed"], "smoke", 2, run=False, log=None, levels={"lift_speed": [0.1, 0.05]})
    assert [r["angle_mean"] for r in again["sweeps"]["lift_speed"]] == [r["angle_mean"] for r in rows]
