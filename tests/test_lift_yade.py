"""The cylinder-lift scene in real YADE at smoke fidelity, and its input checks."""
import json

import pytest

from seeddem.errors import InputError
from seeddem.runs.runner import run_scene, validate_params
from conftest import requires_yade


@pytest.mark.parametrize("field, value", [
    ("lift_speed", 0.0), ("lift_speed", -0.02), ("e_seed_wall", 1.5), ("e_seed_seed", 0.0),
    ("mus_seed_seed", -0.1), ("mur_seed_wall", -0.01), ("shear_modulus_seed", 0.0),
    ("modulus_scale", 0.0), ("law", "hertz"), ("wall_material", "wood"), ("n_seeds", 0),
])
def test_bad_lift_parameters_rejected_before_yade(field, value):
    with pytest.raises(InputError) as e:
        validate_params("cylinder_lift.py", {field: value})
    assert str(e.value).startswith(field + ":")


SMOKE_IMAGE_MEAN_DEG, SMOKE_IMAGE_SD_DEG = 23.46, 1.51


@pytest.fixture(scope="module")
def smoke_lift(tmp_path_factory):
    wd = tmp_path_factory.mktemp("lift")
    return run_scene("cylinder_lift.py", {"fidelity": "smoke", "seed": 1}, wd, timeout=900)


@requires_yade
def test_smoke_lift_completes_and_measures(smoke_lift):
    r = smoke_lift
    assert r.ok, r.reason
    res = r.result
    for k in ("repose_angle_deg", "repose_angle_left_deg", "repose_angle_right_deg",
              "repose_angle_surface_deg", "pile_height_m", "base_radius_m"):
        assert isinstance(res[k], float), k
    # the value, at the measured fill-to-fill scatter: 5 smoke fills of these defaults (2026-12-22, code
    # eccb406 = today's scene code) read 23.46 +- 1.51 deg (image), the surface fit 2.8 +- 1.3 deg below it
    # per pile; 3 sd either side. A chaotic pile differs in its last digits from machine to machine, so
    # no tighter value holds on a fresh clone.
    assert abs(res["repose_angle_deg"] - SMOKE_IMAGE_MEAN_DEG) < 3 * SMOKE_IMAGE_SD_DEG, res["repose_angle_deg"]
    assert -7.0 < res["repose_angle_surface_deg"] - res["repose_angle_deg"] < 1.4
    lo, hi = res["repose_angle_surface_ci95_deg"]
    assert (lo + hi) / 2 == pytest.approx(res["repose_angle_surface_deg"], abs=1e-9) and 0 < hi - lo < 8   # 2.6-5.6 deg over those fills
    assert res["mass_lost_g"] == 0 and res["n_jammed"] == 0
    assert res["seed_mass_in_g"] == pytest.approx(res["mass_in_pile_g"])
    assert res["n_seeds_in"] == 250 and res["params"]["fidelity"] == "smoke"
    assert res["yade_version"] == "2023.02a" and res["steps"] > 0 and res["dt_s"] > 0
    assert len(res["radial_profile"]["r_m"]) == len(res["radial_profile"]["z_m"]) > 3


@requires_yade
def test_smoke_lift_is_static_before_lift_and_when_measured(smoke_lift):
    res = smoke_lift.result
    tr = res["energy_trace"]
    thr = res["ke_static_per_seed_J"]
    fill = [row for row in tr if row[1] == "fill"]
    rest = [row for row in tr if row[1] == "rest"]
    assert fill[-1][2] < thr < max(row[2] for row in fill)     # it moved, then it settled
    assert rest[-1][2] < thr
    assert res["phases"]["fill"]["end"] == "criterion" and res["phases"]["rest"]["end"] == "criterion"
    # energy terms are recorded (O.trackEnergy) along the fill (track_energy='fill': only there)
    assert "gravWork" in fill[-1][6] and "kinetic" in fill[-1][6], fill[-1][6]
    assert res["params"]["track_energy"] == "fill" and rest[-1][6] == {}
    # fill: no external work, so kinetic + stored + dissipated must not exceed gravity's work
    # (a positive total is energy injected by the law); the books close to a few per cent
    bal = res["energy_balance"]
    assert bal["law_books_energy"]
    assert -0.10 < bal["fill_total_rel"] < 0.02, bal


@requires_yade
def test_smoke_lift_pile_file_matches_measurement(smoke_lift, tmp_path):
    from seeddem.angle.measure import read_pile_csv
    import sys
    sys.path.insert(0, "yade_scripts")
    import repose_angle
    res = smoke_lift.result
    pile = read_pile_csv(res["pile_csv"])
    again = repose_angle.measure_pile(pile)
    assert again["repose_angle_deg"] == pytest.approx(res["repose_angle_deg"], abs=1e-6)


@requires_yade
def test_fill_reuse_starts_from_the_saved_poses(smoke_lift, tmp_path):
    """Every lift writes its settled fill's seed poses; a run with fill_from starts from them (same seeds,
    nearly the same places: the fill was static), settles for less simulated time and still measures."""
    import numpy as np
    src = smoke_lift.result
    with np.load(src["fill_npz"]) as F:
        pos0, n_sph = F["pos"], int(F["n_spheres"])
    assert len(pos0) == src["n_seeds_in"] and n_sph == src["n_spheres_per_seed"]
    assert src["fill_source"] == "fresh"
    r = run_scene("cylinder_lift.py", {"fidelity": "smoke", "seed": 7, "fill_from": src["fill_npz"]},
                  tmp_path / "reused", timeout=900)
    assert r.ok, r.reason
    res = r.result
    assert res["fill_source"] == src["fill_npz"] and res["n_seeds_in"] == src["n_seeds_in"]
    assert res["fill_sim_s"] < src["fill_sim_s"]
    with np.load(res["fill_npz"]) as F:
        moved = np.linalg.norm(F["pos"] - pos0, axis=1)
    assert np.median(moved) < 1e-3, np.median(moved)          # metres: a static fill hardly moves
    assert 5 < res["repose_angle_deg"] < 60 and res["mass_lost_g"] == 0


@requires_yade
def test_fill_from_another_template_is_refused(smoke_lift, tmp_path):
    r = run_scene("cylinder_lift.py", {"fidelity": "smoke", "template": "geometry/templates/paper1_fit8.json",
                                       "fill_from": smoke_lift.result["fill_npz"]}, tmp_path / "bad", timeout=300)
    assert not r.ok and "fill_from:" in r.reason and "paper1_fit4" in r.reason, r.reason
