"""Seed meshes: dimensions and volumes against the papers' numbers, mass properties against
closed-form results, STL round trips, and rejection of bad input."""
import math

import numpy as np
import pytest
import trimesh

from seeddem.errors import InputError
from seeddem.geometry.meshes import (bipyramid_from_dimensions, load_stl, mesh_properties, paper1_bipyramid,
                            paper2_bipyramid, principal_transform, save_stl_mm, to_principal_frame)

MM = 1e-3
REL = 1e-3  # the brief's 0.1 %


def rel_err(a, b):
    return abs(a - b) / abs(b)


def test_paper1_volume_matches_analytic():
    m = paper1_bipyramid()
    analytic = math.sqrt(3) / 4 * 5.50 ** 2 * (4.22 + 1.31) / 3 * MM ** 3
    assert rel_err(analytic, 24.145e-9) < 1e-4  # the number quoted from paper 1
    assert rel_err(mesh_properties(m)["volume_m3"], analytic) < REL


def test_paper1_dimensions():
    bbox = mesh_properties(paper1_bipyramid())["bbox_m"]
    # frame x = smallest moment = apex axis (h1 + h2); y = joint-face side; z = its altitude
    expected = [(4.22 + 1.31) * MM, 5.50 * MM, math.sqrt(3) / 2 * 5.50 * MM]
    for got, want in zip(bbox, expected):
        assert rel_err(got, want) < REL


def test_paper2_dimensions_and_volume():
    p = mesh_properties(paper2_bipyramid())
    # long axis first (smallest moment), then the two cross-section dimensions
    assert rel_err(p["bbox_m"][0], 6.35 * MM) < REL
    assert sorted(p["bbox_m"][1:]) == pytest.approx(sorted([4.12 * MM, 3.90 * MM]), rel=REL)
    assert rel_err(p["volume_m3"], 6.35 * 4.12 * 3.90 / 6 * MM ** 3) < REL
    # paper 2's own shape numbers follow from the box: 4.67 mm and 74 %
    assert p["geometric_mean_diameter_m"] == pytest.approx(4.67 * MM, abs=0.01 * MM)
    assert p["sphericity_geometric_mean"] == pytest.approx(0.74, abs=0.005)


@pytest.mark.parametrize("dims", [(8e-3, 3e-3, 2e-3), (3e-3, 5e-3, 4e-3)])
def test_bipyramid_hits_any_box(dims):
    bbox = mesh_properties(bipyramid_from_dimensions(*dims))["bbox_m"]
    assert sorted(bbox) == pytest.approx(sorted(dims), rel=REL)


def test_mass_properties_of_a_box_match_closed_form():
    a, b, c, rho = 4e-3, 3e-3, 2e-3, 1083.0
    p = mesh_properties(trimesh.creation.box(extents=(b, a, c)), density=rho)  # deliberately unsorted
    m = rho * a * b * c
    assert p["mass_kg"] == pytest.approx(m, rel=1e-9)
    want = sorted([m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12])
    assert p["principal_moments_kg_m2"] == pytest.approx(want, rel=1e-9)
    assert p["bbox_m"] == pytest.approx([a, b, c], rel=1e-9)  # long axis has the smallest moment
    assert p["equivalent_diameter_m"] == pytest.approx((6 * a * b * c / math.pi) ** (1 / 3), rel=1e-9)
    # Wadell sphericity of a box: pi^(1/3) (6V)^(2/3) / A
    area = 2 * (a * b + b * c + a * c)
    assert p["sphericity_wadell"] == pytest.approx(math.pi ** (1 / 3) * (6 * a * b * c) ** (2 / 3) / area)


def test_principal_frame_is_centred_diagonal_and_rotation_invariant():
    m = paper2_bipyramid()
    R = trimesh.transformations.random_rotation_matrix(np.random.default_rng(3).random(3))
    R[:3, 3] = [0.01, -0.02, 0.005]
    rotated = m.copy()
    rotated.apply_transform(R)
    pm = to_principal_frame(rotated)
    assert np.abs(pm.center_mass).max() < 1e-12
    J = pm.moment_inertia
    assert np.abs(J - np.diag(np.diag(J))).max() < 1e-9 * np.abs(J).max()
    assert np.all(np.diff(np.diag(J)) > 0)  # ascending moments
    p0, p1 = mesh_properties(m), mesh_properties(rotated)
    assert p1["bbox_m"] == pytest.approx(p0["bbox_m"], rel=1e-9)
    assert p1["principal_moments_kg_m2"] == pytest.approx(p0["principal_moments_kg_m2"], rel=1e-9)
    assert np.allclose(principal_transform(rotated)[:3, :3] @ principal_transform(rotated)[:3, :3].T,
                       np.eye(3))


def test_stl_round_trip_in_mm_and_m(tmp_path):
    m = paper1_bipyramid()
    path = save_stl_mm(m, tmp_path / "seed_mm.stl")
    raw = trimesh.load(str(path))  # file numbers are millimetres
    assert raw.extents.max() == pytest.approx(5.53, rel=1e-6)
    back = load_stl(path, units="mm")
    assert back.volume == pytest.approx(m.volume, rel=1e-6)
    as_m = load_stl(path, units="m")  # the same numbers read as metres: 1000x bigger
    assert as_m.extents.max() == pytest.approx(5.53, rel=1e-6)


def _broken_stl(tmp_path):
    m = paper1_bipyramid()
    open_mesh = trimesh.Trimesh(m.vertices, m.faces[:-1], process=False)  # drop one face
    path = tmp_path / "broken.stl"
    open_mesh.export(str(path))
    return path


def test_non_watertight_stl_is_rejected(tmp_path):
    with pytest.raises(InputError) as e:
        load_stl(_broken_stl(tmp_path))
    assert e.value.field == "stl" and "watertight" in str(e.value)


def test_missing_and_garbage_stl_are_rejected(tmp_path):
    with pytest.raises(InputError) as e:
        load_stl(tmp_path / "nope.stl")
    assert e.value.field == "stl"
    junk = tmp_path / "junk.stl"
    junk.write_bytes(b"not an stl at all")
    with pytest.raises(InputError) as e:
        load_stl(junk)
    assert e.value.field == "stl"


def test_bad_units_rejected(tmp_path):
    path = save_stl_mm(paper1_bipyramid(), tmp_path / "s.stl")
    with pytest.raises(InputError) as e:
        load_stl(path, units="inch")
    assert e.value.field == "units"


@pytest.mark.parametrize("field, kwargs", [
    ("length", dict(length=0.0, width=4e-3, height=4e-3)),
    ("width", dict(length=6e-3, width=-1e-3, height=4e-3)),
    ("height", dict(length=6e-3, width=4e-3, height=0)),
    ("length", dict(length=6.35, width=4e-3, height=4e-3)),  # mm given as m: over the 1 m cap
])
def test_bad_dimensions_rejected(field, kwargs):
    with pytest.raises(InputError) as e:
        bipyramid_from_dimensions(**kwargs)
    assert e.value.field == field
    assert "got" in str(e.value) and str(e.value).startswith(f"{field}: must be")


def test_paper1_bad_dimension_rejected():
    with pytest.raises(InputError) as e:
        paper1_bipyramid(h_down=-1e-3)
    assert e.value.field == "h_down"


@pytest.mark.parametrize("rho", [0.0, -1083.0, float("nan"), "heavy"])
def test_bad_density_rejected(rho):
    with pytest.raises(InputError) as e:
        mesh_properties(paper1_bipyramid(), density=rho)
    assert e.value.field == "density"


def test_open_mesh_rejected_by_mesh_properties():
    m = paper1_bipyramid()
    with pytest.raises(InputError) as e:
        mesh_properties(trimesh.Trimesh(m.vertices, m.faces[:-1], process=False))
    assert e.value.field == "mesh"
