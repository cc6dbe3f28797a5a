"""Contact laws (yade_scripts/contact_laws.py) in real YADE: single-seed drop, incline and roll tests;
bad contact parameters are rejected before YADE starts. docs/CONTACT_LAWS.md explains the numbers.

All runs are at the smoke tier (seconds each). SEEDDEM_TEMPLATES overrides the template directory.
"""
import math
import os
import sys
from pathlib import Path

import pytest

from seeddem import GEOMETRY_DIR
from seeddem import YADE_SCRIPTS
from seeddem.errors import InputError
from seeddem.runs.runner import run_scene
from conftest import requires_yade

sys.path.insert(0, str(YADE_SCRIPTS))
import contact_laws  # noqa: E402  (numpy + stdlib at import; the YADE parts import yade lazily)

TEMPLATES = Path(os.environ.get("SEEDDEM_TEMPLATES", GEOMETRY_DIR / "templates"))
FIT4 = str(TEMPLATES / "paper1_fit4.json")   # smoke template of single_drop / single_roll
FIT8 = str(TEMPLATES / "paper1_fit8.json")   # smoke template of single_incline (fit4 rolls like a ball)
LAWS = ("hertz_mindlin", "linear")
G = 9.81


def run(tmp_path, script, **params):
    r = run_scene(script, dict(fidelity="smoke", **params), tmp_path, timeout=300)
    assert r.ok, r.reason
    return r.result


# ---------------------------------------------------------------------------------------------
# restitution mapping (no YADE)
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("e", [0.1, 0.3, 0.5, 0.7, 0.95])
def test_restitution_inversions_round_trip(e):
    assert contact_laws.hm_restitution(contact_laws.hm_beta_for(e)) == pytest.approx(e, abs=2e-3)
    assert contact_laws.linear_restitution(contact_laws.linear_zeta_for(e)) == pytest.approx(e, rel=1e-6)


def test_known_damping_values():
    # 2023.02a's own en -> betan conversion (notes s1): betan 0.233 for e = 0.5
    assert contact_laws.hm_beta_for(0.5) == pytest.approx(0.2330, abs=5e-4)
    # EDEM's formula sqrt(5/6) beta(e) on Hertz gives a single sphere a *higher* e than asked (0.55 for 0.5)
    assert contact_laws.hm_restitution(math.sqrt(5 / 6) * contact_laws.beta_edem(0.5)) == pytest.approx(0.550, abs=2e-3)
    # linear spring-dashpot without attraction: paper 2's damping ratio gives more than e
    assert contact_laws.linear_restitution(contact_laws.beta_edem(0.5)) > 0.5


def test_calibration_covers_the_smoke_templates():
    table = contact_laws.load_calibration()
    for law in LAWS:
        for name in ("paper1_fit4", "paper1_fit8"):
            entry = table[law][name]
            scales = [c["modulus_scale"] for c in entry["curves"]]
            assert 0.01 in scales and entry["n_orientations"] >= 32, (law, name)
            for c in entry["curves"]:   # monotone where it is inverted (below e 0.2 the rebound is noise)
                eh = [h for x, h in zip(c["e_contact"], c["e_clump"]) if x >= 0.2]
                assert all(b > a for a, b in zip(eh, eh[1:])), (law, name, c["modulus_scale"])


# ---------------------------------------------------------------------------------------------
# bad parameters: caught by scene_params before YADE starts
# ---------------------------------------------------------------------------------------------
BAD = [("e_seed_wall", 1.2), ("e_seed_seed", 0.0), ("e_seed_wall", -0.3), ("mus_seed_seed", -0.1),
       ("mus_seed_wall", -0.1), ("mur_seed_wall", -0.01), ("mur_seed_seed", -1.0),
       ("shear_modulus_seed", 0.0), ("modulus_scale", 0.0), ("modulus_scale", -1.0), ("kn_seed_wall", 0.0),
       ("ks_seed_seed", -5.0), ("cn_seed_seed", -1.0), ("krot", -1.0), ("law", "hooke"),
       ("wall_material", "wood"), ("restitution_basis", "nominal"), ("e_seed_wal", 0.5)]


@pytest.mark.parametrize("scene", ["single_drop.py", "single_incline.py", "single_roll.py", "drop_pile.py"])
@pytest.mark.parametrize("field,value", BAD)
def test_bad_contact_parameters_are_rejected_before_yade_starts(tmp_path, scene, field, value):
    work = tmp_path / "run"
    with pytest.raises(InputError) as ei:
        run_scene(scene, {field: value}, work)
    assert str(ei.value).startswith(field + ":"), str(ei.value)
    assert not work.exists()   # no params.json, no log: YADE never started


# ---------------------------------------------------------------------------------------------
# drop: e = sqrt(H/h0) of the seed clump, mean over orientations (calibrated 'clump' basis)
# ---------------------------------------------------------------------------------------------
def _drop(tmp_path, law, e, **kw):
    # 64 stratified orientations; seed 11: other orientations than the calibration (seed 1, 128 drops)
    return run(tmp_path, "single_drop.py", law=law, e_seed_wall=e, template=FIT4, restitution_basis="clump",
               n_orientations=64, seed=11, **kw)


@requires_yade
@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("e", [0.3, 0.5])
def test_drop_reproduces_the_requested_restitution_of_the_seed_clump(tmp_path, law, e):
    res = _drop(tmp_path, law, e)
    cl = res["contact_law"]
    assert cl["restitution_basis"] == "clump" and cl["calibration"] is not None
    assert cl["warnings"] == []
    assert res["n_drops"] == 64 and res["wall_material"] == "steel"
    for d in res["drops"]:
        assert d["impact_speed_m_s"] == pytest.approx(math.sqrt(2 * G * 0.5), rel=0.01)
    assert res["e_contact"] > e   # the clump loses energy to spin: its contacts must be livelier
    # measured (2026-12-22): rebound -2.3 / -0.4 % (hertz_mindlin, e 0.3 / 0.5), +1.4 / +0.7 % (linear); velocity
    # ratio -2.1 / -0.4 %, +1.6 / +0.8 %. The stratified mean of 64 drops moves by ~1.5 % between seeds.
    assert res["e_rebound_mean"] == pytest.approx(e, rel=0.03)
    assert res["e_velocity_mean"] == pytest.approx(e, rel=0.03)


@requires_yade
@pytest.mark.parametrize("law", LAWS)
def test_an_unreachable_clump_restitution_is_clamped_and_reported(tmp_path, law):
    # fit4 at the smoke stiffness rebounds at most ~0.65 even with elastic contacts (spin takes the rest)
    res = _drop(tmp_path, law, 0.7)
    cl = res["contact_law"]
    assert res["e_contact"] == pytest.approx(1.0)
    assert any("seed_steel" in w and "clamped" in w for w in cl["warnings"]), cl["warnings"]
    entry = contact_laws.load_calibration()[law]["paper1_fit4"]
    top = [c for c in entry["curves"] if c["modulus_scale"] == 0.01][0]["e_clump"][-1]
    assert res["e_rebound_mean"] == pytest.approx(top, rel=0.05)
    assert res["e_rebound_mean"] < 0.7


@requires_yade
@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("e", [0.3, 0.5, 0.7])
def test_sphere_drop_reproduces_the_contact_restitution(tmp_path, law, e):
    # dt_factor 0.25 (~120 steps per contact): the mapping itself, without the ~2 % time-step error that
    # dt_factor 1 has for the strongly damped linear contact at e 0.3
    res = run(tmp_path, "single_drop.py", law=law, body="sphere", e_seed_wall=e, restitution_basis="contact",
              template=FIT4, dt_factor=0.25)
    assert res["n_drops"] == 1 and res["drops"][0]["contact_events"] == 1
    assert res["e_rebound_mean"] == pytest.approx(e, rel=0.01)


@requires_yade
@pytest.mark.parametrize("law", LAWS)
def test_default_edem_basis_is_the_papers_damping_formula(tmp_path, law):
    # EDEM / paper 2 eq. 8 on one sphere: 0.550 for a requested 0.5 (Hertz and linear alike)
    res = run(tmp_path, "single_drop.py", law=law, body="sphere", e_seed_wall=0.5, template=FIT4)
    assert res["restitution_basis"] == "edem"
    assert res["e_rebound_mean"] == pytest.approx(0.550, rel=0.01)


# ---------------------------------------------------------------------------------------------
# incline: slides at atan(mu_s)
# ---------------------------------------------------------------------------------------------
@requires_yade
@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("mus", [0.3, 0.5])
def test_seed_slides_at_the_friction_angle(tmp_path, law, mus):
    res = run(tmp_path, "single_incline.py", law=law, mus_seed_wall=mus, template=FIT8, pose="flat", seed=1)
    r = res["runs"][0]
    assert r["mode"] == "slide", r
    assert res["angle_target_deg"] == pytest.approx(math.degrees(math.atan(mus)))
    # measured (2026-12-22): +0.21 to +0.22 deg for both laws and both mu_s, the detection lag of a 10 deg/s
    # tilt with a 0.5 mm/s speed threshold; it can only be late, never early
    assert 0 <= r["angle_deg"] - math.degrees(math.atan(mus)) < 0.5, r


# ---------------------------------------------------------------------------------------------
# roll: mu_r > 0 stops a rolling sphere at mu_r g / 1.4; mu_r = 0 does not slow it
# ---------------------------------------------------------------------------------------------
@requires_yade
@pytest.mark.parametrize("law", LAWS)
def test_rolling_friction_stops_the_sphere(tmp_path, law):
    res = run(tmp_path, "single_roll.py", law=law, mur_seed_wall=0.1, v0=0.05, duration=0.15, template=FIT4)
    s = res["sphere"]
    assert s["stopped"] and s["stop_time_s"] < 0.15
    # measured (2026-12-22): +0.02 % (hertz_mindlin), +0.008 % (linear) from mu_r g / 1.4
    assert s["deceleration_fit_m_s2"] == pytest.approx(0.1 * G / 1.4, rel=0.005)
    assert "stopped" in res["seed"] and res["seed"]["distance_m"] >= 0


@requires_yade
@pytest.mark.parametrize("law", LAWS)
def test_without_rolling_friction_the_sphere_keeps_its_speed(tmp_path, law):
    res = run(tmp_path, "single_roll.py", law=law, mur_seed_wall=0.0, v0=0.1, duration=0.15, template=FIT4)
    s = res["sphere"]
    assert not s["stopped"]
    assert s["speed_end_m_s"] == pytest.approx(0.1, rel=0.005)
    assert abs(s["deceleration_fit_m_s2"]) < 0.005
    assert abs(s["slip_end_m_s"]) < 1e-3   # still rolling, not sliding
