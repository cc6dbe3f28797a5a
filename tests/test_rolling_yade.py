"""Rolling-friction models on real YADE against closed forms (yade_scripts/rolling_checks.py; docs/CONTACT_LAWS.md 7).

Single bodies on a steel facet plate, modulus_scale 0.01 (a few seconds per run). Measured errors of the
exact model (edem_standard) are below 0.01 %, so the tolerances are 0.5 %; the spring-based models reach
their plateau after the spring loads, +0.5 % on the sphere (measured), hence 1 % where they are compared.
"""
import math

import pytest

from seeddem.runs.runner import run_scene
from conftest import requires_yade

pytestmark = requires_yade
BASE = dict(fidelity="smoke", modulus_scale=0.01, mur_seed_wall=0.05, radius=1.5e-3, half_spacing=2e-3)
G = 9.81


def run(tmp_path, **params):
    r = run_scene("rolling_checks.py", dict(BASE, **params), tmp_path, timeout=600)
    assert r.ok, r.reason
    return r.result


def test_edem_standard_sphere_rolls_to_rest_at_5_mur_g_over_7(tmp_path):
    res = run(tmp_path, case="sphere_roll", rolling_model="edem_standard")
    assert res["deceleration_fit_m_s2"] == pytest.approx(5 * 0.05 * G / 7, rel=0.005)


def test_edem_standard_lever_is_the_distance_to_the_centre_of_mass(tmp_path):
    """Two spheres on an axle: contact points sqrt(a^2 + r^2) = 2.5 mm from the centre of mass, member radius
    1.5 mm; by hand 5/7 mu_r g 2.5/1.5 = 0.5839 m/s^2 against 0.3504 with the member radius."""
    res = run(tmp_path, case="axle_roll", rolling_model="edem_standard")
    hand = 5 / 7 * 0.05 * G * math.hypot(2e-3, 1.5e-3) / 1.5e-3
    assert res["deceleration_edem_m_s2"] == pytest.approx(hand, rel=1e-12)
    assert res["deceleration_fit_m_s2"] == pytest.approx(hand, rel=0.005)


def test_edem_standard_resists_spin_about_the_contact_normal(tmp_path):
    """A frictionless dumbbell spinning about the vertical: only twist resists, at mu_r m g R / I_zz."""
    res = run(tmp_path, case="dumbbell_spin", rolling_model="edem_standard", mus_seed_wall=0.0)
    a, r = 2e-3, 1.5e-3
    hand = 0.05 * G * math.hypot(a, r) / (0.4 * r * r + a * a)       # m cancels; I_zz = m (2/5 r^2 + a^2)
    assert res["angular_deceleration_edem_rad_s2"] == pytest.approx(hand, rel=1e-9)   # YADE's m and I agree
    assert res["angular_deceleration_fit_rad_s2"] == pytest.approx(hand, rel=0.005)


def test_edem_lever_has_edems_lever_but_no_twist(tmp_path):
    roll = run(tmp_path / "roll", case="axle_roll", rolling_model="edem_lever")
    assert roll["deceleration_fit_m_s2"] == pytest.approx(roll["deceleration_edem_m_s2"], rel=0.01)
    spin = run(tmp_path / "spin", case="dumbbell_spin", rolling_model="edem_lever", mus_seed_wall=0.0)
    assert spin["angular_deceleration_fit_rad_s2"] < 0.01 * spin["angular_deceleration_edem_rad_s2"]


def test_epsd_lever_is_the_member_radius(tmp_path):
    res = run(tmp_path, case="axle_roll", rolling_model="epsd")
    assert res["deceleration_fit_m_s2"] == pytest.approx(res["deceleration_member_radius_m_s2"], rel=0.01)


def test_a_new_contact_carries_no_rolling_moment_beyond_its_cap(tmp_path):
    """Defect 1 (old code: 454x the cap before the per-contact set-up reached a new facet contact)."""
    res = run(tmp_path, case="new_contact", rolling_model="epsd", pair_fix_period=100, duration=0.04)
    assert res["set_up_at_contact_step"] is not None         # the run saw contacts both before and after set-up
    assert res["max_moment_over_cap_before_setup"] == 0.0
    assert res["max_moment_over_cap_after_setup"] <= 1.0 + 1e-9


def test_zero_rolling_friction_leaves_no_stored_moment(tmp_path):
    """Defect 2 (old code: 8.4e-4 N m kept for the contact's life, 3800x the sphere's weight times its radius)."""
    res = run(tmp_path, case="new_contact", rolling_model="epsd", mur_seed_wall=0.0, pair_fix_period=100,
              duration=0.04)
    assert res["set_up_at_contact_step"] is not None
    assert res["moment_left_with_mur0_N_m"] == 0.0
