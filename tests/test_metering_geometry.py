"""The fluted-wheel device geometry (no YADE): the wheel mesh checked from the mesh itself, the committed STL
files, and bad input rejected with the field named before anything is built."""
import json
import math
import sys

import numpy as np
import pytest

from seeddem import GEOMETRY_DIR
from seeddem import YADE_SCRIPTS
from seeddem.geometry import fluted_wheel as MG
from seeddem.errors import InputError
from seeddem.runs.runner import validate_params

sys.path.insert(0, str(YADE_SCRIPTS))
import fluted_device as FD  # noqa: E402


@pytest.mark.parametrize("r_mm, z", [(3.0, 20), (2.0, 16), (3.0, 16), (2.0, 20), (4.5, 20), (1.0, 1)])
def test_wheel_mesh_is_closed_and_its_grooves_are_recovered_from_the_mesh(r_mm, z):
    p = {"groove_radius": r_mm * 1e-3, "groove_count": z}
    wheel = MG.build(p)["wheel"]
    c = MG.wheel_checks(wheel, p)
    assert c["watertight"] and c["winding_consistent"] and c["volume_m3"] > 0
    assert c["groove_count"] == z
    assert c["groove_radius_mean_m"] == pytest.approx(r_mm * 1e-3, rel=1e-6)
    assert c["groove_radius_min_m"] == pytest.approx(r_mm * 1e-3, rel=1e-6)
    assert c["groove_radius_max_m"] == pytest.approx(r_mm * 1e-3, rel=1e-6)
    assert c["groove_centre_radius_mean_m"] == pytest.approx(0.030, rel=1e-6)
    assert c["diameter_m"] == pytest.approx(0.060, rel=1e-9) and c["length_m"] == pytest.approx(0.020, rel=1e-9)
    # groove volume per revolution from the mesh (cylinder - mesh) against z (pi r^2/2) L and the exact lens
    analytic = z * math.pi * (r_mm * 1e-3) ** 2 / 2 * 0.020
    assert c["groove_volume_per_rev_analytic_m3"] == pytest.approx(analytic, rel=1e-12)
    assert c["groove_volume_mesh_vs_exact"] == pytest.approx(1.0, abs=0.004)      # arc chords only
    # a groove circle centred on the rim loses r/(2R)-order area outside the disc: < 4 % below the semicircle
    assert 0.96 < c["groove_volume_exact_vs_analytic"] < 1.0
    assert 0.955 < c["groove_volume_mesh_vs_analytic"] < 1.0


def test_lens_area_is_exact_against_a_fine_polygon():
    d = FD.check({"groove_radius": 0.003, "groove_count": 20, "groove_segments": 200, "land_segment_deg": 0.1})
    prof = np.array(FD.wheel_profile(d))
    x, z = prof[:, 0], prof[:, 1]
    area = 0.5 * abs(np.dot(x, np.roll(z, -1)) - np.dot(z, np.roll(x, -1)))
    grooves = math.pi * 0.03 ** 2 - area
    assert grooves / 20 == pytest.approx(FD.groove_area_exact(d), rel=2e-4)


def test_committed_device_files_match_the_builder():
    info = json.loads((GEOMETRY_DIR / "device" / "device.json").read_text())
    assert info["params"] == FD.check({})
    wheel = MG.load_wheel_stl(GEOMETRY_DIR / "device" / "wheel_mm.stl")
    c = MG.wheel_checks(wheel)
    assert c["watertight"] and c["groove_count"] == 20
    assert c["groove_radius_mean_m"] == pytest.approx(0.003, rel=1e-5)
    built = MG.build()
    for part in FD.STL_PARTS:
        assert (GEOMETRY_DIR / "device" / f"{part}_mm.stl").exists(), part
        assert info["files"][part]["triangles"] == len(built[part].faces)
    assert built["brush"].is_watertight
    for part in ("box", "outlet", "side_walls"):
        assert not built[part].is_watertight          # open surfaces by design


def test_device_layout_keeps_the_wheel_clear_of_walls_and_brush():
    d = FD.check({})
    L = FD.layout(d)
    R = L["R"]
    for x, z in L["brush"]:
        assert math.hypot(x, z) >= R + d["brush_gap"] - 1e-12
    assert -L["left_x"] == pytest.approx(R + d["seal_gap"])
    assert L["monitor_z"] < L["outlet_z"] < -R
    assert FD.box_volume(d) > 0 and FD.point_in_polygon(0.0, 0.05, FD.box_polygon(d))
    assert not FD.point_in_polygon(0.0, 0.0, FD.box_polygon(d))      # the wheel is not in the box


@pytest.mark.parametrize("params, field", [
    ({"groove_radius": 0.0048}, "groove_radius"),                  # >= half the tooth pitch (4.71 mm at z 20)
    ({"groove_radius": 0.0047124}, "groove_radius"),                # pi d / (2 z) itself
    ({"groove_radius": 0.0}, "groove_radius"),
    ({"groove_radius": -0.001}, "groove_radius"),
    ({"groove_count": 0}, "groove_count"),
    ({"groove_count": 40, "groove_radius": 0.003}, "groove_radius"),   # pitch 4.7 mm: r must be < 2.36 mm
    ({"groove_count": 2.5}, "groove_count"),
    ({"wheel_diameter": -0.06}, "wheel_diameter"),
    ({"brush_angle_deg": 90}, "brush_angle_deg"),
])
def test_bad_device_rejected_by_the_geometry_builder(params, field):
    with pytest.raises(InputError) as e:
        MG.build(params)
    assert e.value.field == field and str(e.value).startswith(field + ":")
    assert "must" in str(e.value)


@pytest.mark.parametrize("params, field", [
    ({"groove_radius": 0.0048}, "groove_radius"),
    ({"groove_radius": 0.0}, "groove_radius"),
    ({"groove_count": 0}, "groove_count"),
    ({"wheel_speed_rpm": 0.0}, "wheel_speed_rpm"),
    ({"wheel_speed_rpm": -24.25}, "wheel_speed_rpm"),
    ({"n_seeds": 5000}, "n_seeds"),                                 # box too small
    ({"n_seeds": 1500, "box_height": 0.05}, "n_seeds"),
    ({"groove_radius": 3}, "groove_radius"),                        # mm given for m
    ({"wheel_length": 0.005}, "wheel_length"),                       # a seed does not fit
])
def test_bad_metering_input_rejected_before_yade(params, field):
    with pytest.raises(InputError) as e:
        validate_params("fluted_wheel.py", params)
    assert e.value.field == field, str(e.value)
    assert str(e.value).startswith(field + ":")


def test_box_capacity_message_names_the_range():
    with pytest.raises(InputError) as e:
        validate_params("fluted_wheel.py", {"n_seeds": 5000})
    assert "must be at most" in str(e.value) and "got 5000" in str(e.value)


def test_defaults_are_paper2():
    P = validate_params("fluted_wheel.py", {})
    assert (P["wheel_diameter"], P["wheel_length"], P["groove_radius"], P["groove_count"]) == (0.060, 0.020, 0.003, 20)
    assert P["law"] == "linear" and P["linear_input"] == "kn_ks_cn_cs"
    assert (P["kn_seed_seed"], P["kn_seed_wall"], P["cn_seed_seed"], P["cn_seed_wall"]) == (37.5e3, 74.9e3, 0.75, 1.06)
    assert P["brush_material"] == "brush" and P["density_seed"] == 1083.0
    assert "paper2" in P["template"]


def test_the_seed_tube_catches_seeds_thrown_off_below_the_seal():
    """A seed a groove carries round the wheel's bottom leaves it on the seal side below the axis: the tube's
    wall there (and its ledge up to the box's left wall) keeps it in the device, and the side walls reach it."""
    d = FD.check({})
    L = FD.layout(d)
    assert L["tube_left_x"] == pytest.approx(L["left_x"] - d["tube_clearance"])
    pts = np.asarray(FD.triangles(d)["outlet"]).reshape(-1, 3)
    on_tube = pts[np.isclose(pts[:, 0], L["tube_left_x"])]
    assert on_tube[:, 2].max() == pytest.approx(0.0) and on_tube[:, 2].min() == pytest.approx(L["outlet_z"])
    ledge = pts[np.isclose(pts[:, 2], 0.0) & (pts[:, 0] < L["left_x"] + 1e-12)]
    assert ledge[:, 0].min() == pytest.approx(L["tube_left_x"]) and ledge[:, 0].max() == pytest.approx(L["left_x"])
    side = np.asarray(FD.triangles(d)["side_walls"]).reshape(-1, 3)
    assert side[:, 0].min() < L["tube_left_x"]
    with pytest.raises(FD.DeviceError, match="tube_clearance"):
        FD.check({"tube_clearance": 0.0})
