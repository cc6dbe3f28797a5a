"""Sphere packings, fidelity numbers, template loading and the geometry CLI."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest
import trimesh
from scipy.spatial.distance import pdist

from seeddem import PROJECT_ROOT
from seeddem.geometry.cli import main as cli_main
from seeddem.errors import InputError
from seeddem.geometry.report import compute_fidelity
from seeddem.geometry.meshes import Solid, paper1_bipyramid, save_stl_mm, to_principal_frame
from seeddem.geometry.packing import (REQUIRED_TEMPLATE_FIELDS, fit_spheres, load_template, paper_fill,
                             validate_template)

MM = 1e-3


@pytest.fixture(scope="module")
def seed1():
    return paper1_bipyramid()


@pytest.fixture(scope="module")
def fit8(seed1):
    return fit_spheres(seed1, 8, seed=0)


@pytest.fixture(scope="module")
def paper(seed1):
    return paper_fill(seed1)


# --------------------------------------------------------------------------------------------
# fit
# --------------------------------------------------------------------------------------------
def test_fit8_reproduces_volume_and_box(fit8, seed1):
    f = fit8["fidelity"]
    assert len(fit8["spheres"]) == 8
    assert abs(f["volume_ratio"] - 1) < 0.05
    assert f["union_volume_se_m3"] < 0.005 * seed1.volume  # the estimate is precise enough to judge
    for r in f["bbox_ratio"]:
        assert abs(r - 1) < 0.05
    # the fit overlaps the seed better than a single sphere can (IoU 0.62), and is one piece
    assert f["iou"] > 0.65
    assert f["connected_pieces"] == 1


def test_fit_is_deterministic_and_seed_dependent(seed1):
    a = fit_spheres(seed1, 2, seed=5, fidelity=False)
    b = fit_spheres(seed1, 2, seed=5, fidelity=False)
    c = fit_spheres(seed1, 2, seed=6, fidelity=False)
    assert a["spheres"] == b["spheres"]
    assert a["spheres"] != c["spheres"]


@pytest.mark.parametrize("n", [0, -3, 51, 2.5, True, "8"])
def test_fit_rejects_bad_n(seed1, n):
    with pytest.raises(InputError) as e:
        fit_spheres(seed1, n)
    assert e.value.field == "n_spheres"
    assert str(e.value) == f"n_spheres: must be an integer in [1, 50], got {n!r}"


def test_fit_rejects_bad_density(seed1):
    with pytest.raises(InputError) as e:
        fit_spheres(seed1, 4, density=0.0)
    assert e.value.field == "density"


# --------------------------------------------------------------------------------------------
# paper fill
# --------------------------------------------------------------------------------------------
def test_paper_fill_is_a_dense_disjoint_inside_fill_then_doubled(paper, seed1):
    s = paper["settings"]
    sph = np.asarray(paper["spheres"])
    assert s["n_spheres"] == len(sph) > 50
    assert np.allclose(sph[:, 3], 0.6 * MM)  # 0.3 mm fill radius, doubled
    # before doubling: every fill sphere wholly inside the mesh and none overlapping
    depth = Solid(to_principal_frame(seed1)).depth(sph[:, :3])
    assert depth.min() >= 0.3 * MM * (1 - 1e-6)
    assert pdist(sph[:, :3]).min() >= 0.6 * MM * (1 - 1e-3)
    # denser than random sequential addition, which saturates near 0.38 in bulk
    assert s["n_spheres"] > s["n_spheres_rsa"]
    assert s["fill_packing_fraction"] == pytest.approx(
        len(sph) * 4 / 3 * math.pi * (0.3 * MM) ** 3 / seed1.volume)
    assert s["fill_packing_fraction"] > 0.45
    # the doubled spheres stick out of the seed by up to 0.3 mm, so the union is bigger than it
    assert s["union_volume_m3"] == paper["fidelity"]["union_volume_m3"]
    assert 1.2 < s["union_volume_m3"] / seed1.volume < 2.0


def test_paper_fill_rejects_a_radius_that_does_not_fit(seed1):
    with pytest.raises(InputError) as e:
        paper_fill(seed1, fill_radius=2 * MM, fidelity=False)  # inradius is about 1.3 mm
    assert e.value.field == "fill_radius"


# --------------------------------------------------------------------------------------------
# fidelity numbers, checked on shapes with known answers
# --------------------------------------------------------------------------------------------
def _ball(r):
    return trimesh.creation.icosphere(subdivisions=4, radius=r)


def test_fidelity_of_a_sphere_against_itself():
    r = 1 * MM
    f = compute_fidelity(_ball(r), [[0, 0, 0, r]], 1000.0, n_surface=5000)
    assert f["volume_ratio"] == pytest.approx(1.0, abs=0.005)  # icosphere is 0.1 % smaller
    assert f["iou"] == pytest.approx(1.0, abs=0.005)
    assert f["bbox_ratio"] == pytest.approx([1, 1, 1], abs=0.002)
    assert f["inertia_ratio"] == pytest.approx([1, 1, 1], abs=0.01)
    assert f["surface_deviation"]["hausdorff_m"] < 0.01 * r


def test_fidelity_of_an_offset_sphere_matches_the_lens_formula():
    r, d = 1 * MM, 0.5 * MM
    f = compute_fidelity(_ball(r), [[d, 0, 0, r]], 1000.0, n_surface=5000)
    lens = math.pi * (4 * r + d) * (2 * r - d) ** 2 / 12
    v = 4 / 3 * math.pi * r ** 3
    assert f["intersection_volume_m3"] == pytest.approx(lens, rel=0.01)
    assert f["iou"] == pytest.approx(lens / (2 * v - lens), abs=0.01)
    assert f["bbox_ratio"] == pytest.approx([1, 1, 1], abs=0.002)
    assert f["union_centroid_offset_m"] == pytest.approx(d, rel=0.01)
    dev = f["surface_deviation"]
    assert dev["mesh_to_clump_max_m"] == pytest.approx(d, rel=0.05)
    assert dev["clump_to_mesh_max_m"] == pytest.approx(d, rel=0.05)


def test_fidelity_counts_the_overlap_of_two_spheres_once():
    r, d = 1 * MM, 0.8 * MM
    f = compute_fidelity(_ball(r), [[0, 0, 0, r], [d, 0, 0, r]], 1000.0, n_surface=5000)
    v = 4 / 3 * math.pi * r ** 3
    lens = math.pi * (4 * r + d) * (2 * r - d) ** 2 / 12
    assert f["union_volume_m3"] == pytest.approx(2 * v - lens, rel=0.01)
    assert f["iou"] == pytest.approx(v / (2 * v - lens), abs=0.01)  # the ball is the first sphere
    assert f["connected_pieces"] == 1


def test_fidelity_of_two_disjoint_spheres_doubles_the_volume():
    r = 0.5 * MM
    f = compute_fidelity(_ball(r), [[0, 0, 0, r], [3 * r, 0, 0, r]], 1000.0, n_surface=5000)
    assert f["volume_ratio"] == pytest.approx(2.0, abs=0.01)
    assert f["iou"] == pytest.approx(0.5, abs=0.01)
    assert f["bbox_ratio"][0] == pytest.approx(2.5, abs=0.01)
    assert f["connected_pieces"] == 2


def test_template_fidelity_fields_present_and_sane(fit8, paper):
    for t in (fit8, paper):
        f = t["fidelity"]
        for k in ("union_volume_m3", "union_volume_se_m3", "volume_ratio", "iou", "iou_se",
                  "bbox_m", "bbox_ratio", "union_principal_moments_kg_m2", "inertia_ratio",
                  "surface_deviation"):
            assert k in f, k
        assert 0 < f["iou"] <= 1
        assert f["union_volume_se_m3"] < 0.01 * f["union_volume_m3"]
        dev = f["surface_deviation"]
        assert 0 < dev["mesh_to_clump_mean_m"] <= dev["mesh_to_clump_max_m"] <= dev["hausdorff_m"]
        assert 0 < dev["clump_to_mesh_mean_m"] <= dev["clump_to_mesh_max_m"] <= dev["hausdorff_m"]
        assert dev["hausdorff_m"] < 3 * MM
        assert all(0.3 < x < 3 for x in f["inertia_ratio"])
        assert t["mesh"]["mass_kg"] == pytest.approx(1083.0 * t["mesh"]["volume_m3"])


# --------------------------------------------------------------------------------------------
# template loading
# --------------------------------------------------------------------------------------------
def _write(tmp_path, t, name="t.json"):
    p = tmp_path / name
    p.write_text(json.dumps(t))
    return p


def test_load_template_round_trip(tmp_path, fit8):
    t = load_template(_write(tmp_path, fit8))
    assert t["spheres"] == fit8["spheres"]
    assert set(REQUIRED_TEMPLATE_FIELDS) <= set(t)


@pytest.mark.parametrize("field", REQUIRED_TEMPLATE_FIELDS)
def test_load_template_names_a_missing_field(tmp_path, fit8, field):
    t = dict(fit8)
    del t[field]
    p = _write(tmp_path, t)
    with pytest.raises(InputError) as e:
        load_template(p)
    assert e.value.field == field
    assert str(e.value) == f"{field}: missing field in template {p}"


def test_load_template_names_a_missing_mesh_field(tmp_path, fit8):
    t = json.loads(json.dumps(fit8))
    del t["mesh"]["volume_m3"]
    with pytest.raises(InputError) as e:
        load_template(_write(tmp_path, t))
    assert e.value.field == "mesh.volume_m3"


@pytest.mark.parametrize("spheres", [[], [[0, 0, 0]], [[0, 0, 0, 0.0]], [[0, 0, 0, -1e-3]],
                                     "none"])
def test_load_template_rejects_bad_spheres(fit8, spheres):
    t = dict(fit8, spheres=spheres)
    with pytest.raises(InputError) as e:
        validate_template(t)
    assert e.value.field == "spheres"


def test_load_template_rejects_bad_json(tmp_path):
    p = tmp_path / "bad.json"
    p.write_text("{not json")
    with pytest.raises(InputError) as e:
        load_template(p)
    assert e.value.field == "template"


# --------------------------------------------------------------------------------------------
# CLI
# --------------------------------------------------------------------------------------------
def _files(d):
    return sorted(p for p in d.rglob("*") if p.is_file())


def _broken_stl(tmp_path):
    m = paper1_bipyramid()
    m.apply_scale(1 / MM)
    path = tmp_path / "broken.stl"
    trimesh.Trimesh(m.vertices, m.faces[:-1], process=False).export(str(path))
    return path


@pytest.mark.parametrize("extra, field", [
    ([], "stl"),                                       # the broken STL
    (["--units", "furlong"], "units"),
])
def test_cli_bad_stl_exits_2_and_writes_nothing(tmp_path, capsys, extra, field):
    out = tmp_path / "out"
    code = cli_main(["build", "--stl", str(_broken_stl(tmp_path)), "--out", str(out)] + extra)
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and f"{field}:" in err
    assert not out.exists() or _files(out) == []


@pytest.mark.parametrize("extra, field", [
    (["--n", "0"], "n_spheres"),
    (["--n", "51"], "n_spheres"),
    (["--density", "0"], "density"),
    (["--density", "-5"], "density"),
])
def test_cli_bad_numbers_exit_2_and_write_nothing(tmp_path, capsys, extra, field):
    out = tmp_path / "out"
    stl = save_stl_mm(paper1_bipyramid(), tmp_path / "seed.stl")
    code = cli_main(["build", "--stl", str(stl), "--out", str(out), "--method", "fit"] + extra)
    err = capsys.readouterr().err
    assert code == 2
    assert err.strip().startswith(f"cli_geometry: {field}:")
    assert not out.exists() or _files(out) == []


def test_cli_user_stl_to_template(tmp_path):
    out = tmp_path / "out"
    stl = save_stl_mm(paper1_bipyramid(), tmp_path / "myseed.stl")
    assert cli_main(["build", "--stl", str(stl), "--out", str(out), "--n", "2"]) == 0
    t = load_template(out / "templates" / "myseed_fit2.json")
    assert len(t["spheres"]) == 2
    assert t["mesh"]["volume_m3"] == pytest.approx(24.145e-9, rel=1e-3)  # mm file read as mm
    assert (out / "report" / "myseed_fit2.png").stat().st_size > 10_000
    assert not [p for p in _files(out) if p.name.endswith(".tmp")]


def test_cli_as_a_module_exit_status(tmp_path):
    """The real entry point, as the Makefile calls it: a bad input is exit status 2."""
    r = subprocess.run([sys.executable, "-m", "seeddem.geometry.cli", "build", "--stl",
                        str(_broken_stl(tmp_path)), "--out", str(tmp_path / "o")],
                       cwd=PROJECT_ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.startswith("cli_geometry: stl:") and r.stderr.count("\n") == 1
    assert not (tmp_path / "o").exists()


# --------------------------------------------------------------------------------------------
# a non-convex mesh takes the general (ray parity + distance field) path
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def dented():
    """An elongated ball with a dent pushed into one side: watertight, not convex."""
    R = 2.5 * MM
    m = trimesh.creation.icosphere(subdivisions=2, radius=R)
    v = m.vertices.copy()
    sel = v[:, 0] > 0.72 * R
    v[sel, 0] -= 0.48 * R * (v[sel, 0] - 0.72 * R) / (0.28 * R)
    v[:, 2] *= 1.3
    m = trimesh.Trimesh(v, m.faces)
    assert m.is_watertight and not m.is_convex
    return m


def test_general_path_inside_and_depth_are_right(dented):
    solid = Solid(dented)
    assert not solid.planes
    q = np.random.default_rng(4).uniform(*dented.bounds, size=(4000, 3))
    # reference: trimesh's own ray test on a unit-sized copy (at 1e-3 m it has tolerance trouble)
    unit = dented.copy()
    unit.apply_scale(1 / dented.extents.max())
    assert np.array_equal(solid.contains(q), unit.contains(q / dented.extents.max()))
    exact = solid.depth(q)
    assert np.abs(solid.depth_fast(q) - exact).max() < 0.02 * dented.extents.max()


def test_paper_fill_on_a_non_convex_mesh_is_exactly_inside(dented):
    t = paper_fill(dented, fill_radius=0.6 * MM, fidelity=False)
    c = np.asarray(t["spheres"])[:, :3]
    assert len(c) > 10
    assert Solid(to_principal_frame(dented)).depth(c).min() >= 0.6 * MM * (1 - 1e-6)  # template frame
    assert pdist(c).min() >= 1.2 * MM * (1 - 1e-3)
