"""Repose-angle estimators on synthetic piles of known flank angle, the CLI, and the numpy-only contract.

The piles are built from the construction angle (not from any estimator): a stratified-random interior
wholly inside a truncated cone, a rough layer of spheres lying on the cone, a flat top and a one-layer
skirt on the plate. Every accuracy assertion compares with that construction angle.
"""
import ast
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from seeddem import YADE_SCRIPTS
from seeddem.angle import measure as angle_cli
from seeddem.errors import InputError
from conftest import ROOT

sys.path.insert(0, str(YADE_SCRIPTS))
import repose_angle as ra  # noqa: E402

DEBIAN_PY = "/usr/bin/python3.11"


def synthetic_pile(alpha_deg, alpha_right_deg=None, R=0.045, r_range=(1e-3, 2e-3), flat_top=0.15,
                   skirt_width=0.008, rough=0.3, coverage=3.0, seed=0, spacing=2.4e-3, shift=(0.0, 0.0)):
    """A pile of flank angle alpha_deg, base radius R (foot of the nominal cone), apex H0 = R tan(alpha) above
    the plate on the axis (0, 0) + shift. alpha_right_deg: the +x half gets this angle instead (an elliptic
    half-cone there, continuous with the left half along x = 0).
      interior - one sphere per cubic cell of `spacing` at a random place in the cell, kept where it lies
                 wholly inside the truncated cone and above the plate;
      flank    - a surface layer of spheres lying on the cone: contact points uniform in area (`coverage` =
                 projected disc area per footprint area), centre at r (1 + U(-rough, rough)) along the
                 outward normal (partly sunk into or standing off the layer below);
      top      - the same on the flat top at (1 - flat_top) H0 (the cap left by the cone's opening);
      skirt    - one layer on the plate beyond the foot, density falling linearly to zero over skirt_width.
    Radii uniform in r_range. Returns an (N, 4) array x, y, z, r."""
    rng = np.random.default_rng(seed)
    tl = math.tan(math.radians(alpha_deg))
    tr = tl if alpha_right_deg is None else math.tan(math.radians(alpha_right_deg))
    H0 = R * tl
    Ht = (1 - flat_top) * H0
    rmin, rmax = r_range
    r2 = (rmin ** 2 + rmin * rmax + rmax ** 2) / 3

    def tx(x):
        return np.where(x < 0, tl, tr)

    def h(x, y):
        return H0 - np.sqrt((tx(x) * x) ** 2 + (tl * y) ** 2)

    def grad(x, y):
        q = np.sqrt((tx(x) * x) ** 2 + (tl * y) ** 2) + 1e-15
        return -(tx(x) ** 2) * x / q, -(tl ** 2) * y / q

    Rx = max(R, H0 / tr)
    g = np.arange(-Rx, Rx, spacing) + spacing / 2
    X, Y, Z = np.meshgrid(g, g, np.arange(0, Ht, spacing) + spacing / 2, indexing="ij")
    P = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()]) + rng.uniform(-0.5, 0.5, (X.size, 3)) * spacing
    r = rng.uniform(rmin, rmax, len(P))
    gx, gy = grad(P[:, 0], P[:, 1])
    ok = ((h(P[:, 0], P[:, 1]) - P[:, 2] >= r * np.sqrt(1 + gx ** 2 + gy ** 2)) & (P[:, 2] >= r)
          & (P[:, 2] + r <= Ht))
    parts = [np.column_stack([P[ok], r[ok]])]

    def layer(n_box, on_flank):
        xs, ys = rng.uniform(-Rx, Rx, n_box), rng.uniform(-Rx, Rx, n_box)
        hs = h(xs, ys)
        keep = ((hs > 0) & (hs < Ht)) if on_flank else (hs >= Ht)
        xs, ys, hs = xs[keep], ys[keep], hs[keep]
        rs = rng.uniform(rmin, rmax, len(xs))
        off = rs * (1 + rng.uniform(-rough, rough, len(xs)))
        if on_flank:
            gx, gy = grad(xs, ys)
            n = np.sqrt(1 + gx ** 2 + gy ** 2)
            k = rng.uniform(0, 1, len(xs)) < n / n.max()     # uniform per surface area on either half
            xs, ys, hs, rs, off, gx, gy, n = xs[k], ys[k], hs[k], rs[k], off[k], gx[k], gy[k], n[k]
            c = np.column_stack([xs - off * gx / n, ys - off * gy / n, hs + off / n])
        else:
            c = np.column_stack([xs, ys, Ht + off])
        c[:, 2] = np.maximum(c[:, 2], rs)
        return np.column_stack([c, rs])

    n_box = int(coverage * (2 * Rx) ** 2 / (math.pi * r2))
    n_flank = n_box if tr == tl else int(n_box * math.sqrt(1 + max(tl, tr) ** 2) / math.sqrt(1 + min(tl, tr) ** 2))
    parts += [layer(n_flank, True), layer(n_box, False)]
    if skirt_width > 0:
        n_sk = int(coverage * math.pi * R * skirt_width / (math.pi * r2))
        phi = rng.uniform(0, 2 * math.pi, n_sk)
        d = skirt_width * (1 - np.sqrt(1 - rng.uniform(0, 1, n_sk)))
        c, s = np.cos(phi), np.sin(phi)
        foot = np.where(c < 0, R, 1 / np.sqrt((c / (H0 / tr)) ** 2 + (s / R) ** 2))
        rk = rng.uniform(rmin, rmax, n_sk)
        parts.append(np.column_stack([(foot + d) * c, (foot + d) * s, rk, rk]))
    S = np.vstack(parts)
    S[:, 0] += shift[0]
    S[:, 1] += shift[1]
    return S


_CACHE = {}


def measured(alpha, seed=0, n_views=1, **kw):
    key = (alpha, seed, n_views, tuple(sorted(kw.items())))
    if key not in _CACHE:
        _CACHE[key] = ra.measure_pile(synthetic_pile(alpha, seed=seed, **kw), n_views=n_views)
    return _CACHE[key]


# ------------------------------------------------------------------------------------------- accuracy
@pytest.mark.parametrize("alpha", [20.0, 30.0, 40.0])
def test_cones_of_known_angle_both_estimators_within_half_degree(alpha):
    Ms = [measured(alpha, seed, n_views=4) for seed in (0, 1, 2)]
    for M in Ms:
        assert abs(M["repose_angle_surface_deg"] - alpha) < 0.5, M["repose_angle_surface_deg"]
        # the paper's single view: one rough flank pair scatters by ~0.4 deg, so each pile within 1 deg ...
        assert abs(M["repose_angle_single_view_deg"] - alpha) < 1.0, M["repose_angle_single_view_deg"]
        # ... and the reported angle, the mean over 4 azimuths (8 flanks), within 0.75 deg
        assert abs(M["repose_angle_deg"] - alpha) < 0.75, M["repose_angle_deg"]
        assert M["repose_angle_deg"] == M["repose_angle_image_azimuth_mean_deg"]
    # over three piles the image estimator (single view and 4 views) is within 0.5 deg
    assert abs(np.mean([M["repose_angle_single_view_deg"] for M in Ms]) - alpha) < 0.5
    assert abs(np.mean([M["repose_angle_deg"] for M in Ms]) - alpha) < 0.5
    assert abs(np.mean([M["repose_angle_image_azimuth_mean_deg"] for M in Ms]) - alpha) < 0.5
    # the CI is centred on the estimate and a fraction of a degree wide on these piles
    for M in Ms:
        lo, hi = M["repose_angle_surface_ci95_deg"]
        assert (lo + hi) / 2 == pytest.approx(M["repose_angle_surface_deg"], abs=1e-9) and 0.02 < hi - lo < 1.5


@pytest.mark.parametrize("alpha", [20.0, 30.0, 40.0])
def test_atan_h_over_r_underestimates_a_pile_with_flat_top_and_skirt(alpha):
    """The naive atan(H/R) is not the flank angle on such a pile (why the flank band exists)."""
    M = measured(alpha, 0, n_views=4)
    assert M["atan_h_over_r_deg"] < alpha - 1.0


def test_smooth_symmetric_pile_gives_left_equal_right():
    for alpha in (20.0, 30.0, 40.0):
        M = measured(alpha, 0, rough=0.0, r_range=(1.5e-3, 1.5e-3))
        assert abs(M["repose_angle_left_deg"] - M["repose_angle_right_deg"]) < 0.3
        assert abs(M["repose_angle_left_deg"] - alpha) < 0.3 and abs(M["repose_angle_right_deg"] - alpha) < 0.3


def test_rough_symmetric_piles_have_no_left_right_bias():
    d = [measured(a, s, n_views=4)["repose_angle_left_deg"] - measured(a, s, n_views=4)["repose_angle_right_deg"]
         for a in (20.0, 30.0, 40.0) for s in (0, 1, 2)]
    assert abs(np.mean(d)) < 0.5 and max(abs(x) for x in d) < 2.0


def test_asymmetric_pile_is_detected_by_the_image_estimator():
    for seed in (0, 1):
        S = synthetic_pile(25.0, alpha_right_deg=35.0, seed=seed)
        im = ra.repose_angle_image(S, view_axis="y", keep_image=False)
        assert abs(im["angle_left_deg"] - 25.0) < 1.5, im["angle_left_deg"]
        assert abs(im["angle_right_deg"] - 35.0) < 1.5, im["angle_right_deg"]
        assert im["angle_right_deg"] - im["angle_left_deg"] > 7.0
        assert abs(im["angle_deg"] - 30.0) < 1.0
        # seen along x, both flanks are the 25 deg half: no asymmetry
        imx = ra.repose_angle_image(S, view_axis="x", keep_image=False)
        assert abs(imx["angle_left_deg"] - imx["angle_right_deg"]) < 2.0
        assert abs(0.5 * (imx["angle_left_deg"] + imx["angle_right_deg"]) - 25.0) < 1.0
        # the surface sectors see it too: steep towards +x (azimuth 0), shallow towards -x
        sf = ra.repose_angle_surface(S)
        sect = np.array(sf["sector_angles_deg"])
        n = len(sect)
        mid = (np.arange(n) + 0.5) * 2 * math.pi / n - math.pi            # sector mid-azimuths
        assert sect[np.argmin(np.abs(mid))] > 33.0 and sect[np.argmin(np.abs(np.abs(mid) - math.pi))] < 27.0


def test_ci_contains_the_truth_for_rough_piles_and_is_not_trivially_wide():
    for seed in (0, 1, 2):
        M = measured(30.0, seed, rough=0.6, r_range=(1e-3, 2.5e-3))
        lo, hi = M["repose_angle_surface_ci95_deg"]
        assert lo <= 30.0 <= hi, (lo, hi)
        assert hi - lo < 2.0
        assert not (lo <= 28.0 <= hi) and not (lo <= 32.0 <= hi)
    smooth = measured(30.0, 0, rough=0.0, r_range=(1.5e-3, 1.5e-3))
    rough = measured(30.0, 0, rough=0.6, r_range=(1e-3, 2.5e-3))
    w = lambda M: M["repose_angle_surface_ci95_deg"][1] - M["repose_angle_surface_ci95_deg"][0]  # noqa: E731
    assert w(rough) > w(smooth)


@pytest.mark.parametrize("alpha", [20.0, 30.0, 40.0])
def test_flank_band_excludes_flat_top_and_skirt(alpha):
    """A wide flat top (40 % of the cone height cut off) and a skirt: the default band still finds the flank;
    fitting the whole edge/profile (band 0-1, no skirt floor) does not."""
    S = synthetic_pile(alpha, flat_top=0.4, seed=0)
    M = ra.measure_pile(S, n_views=1)
    assert abs(M["repose_angle_deg"] - alpha) < 0.6
    assert abs(M["repose_angle_surface_deg"] - alpha) < 0.6
    full = ra.measure_pile(S, band=(0.0, 1.0), skirt_m=0.0, n_views=1)
    assert full["repose_angle_deg"] < alpha - 2.0 and full["repose_angle_surface_deg"] < alpha - 2.0


def test_centre_is_estimated_not_assumed():
    base = measured(30.0, 0)
    M = ra.measure_pile(synthetic_pile(30.0, seed=0, shift=(0.025, -0.012)), n_views=1)
    assert abs(M["centre_m"][0] - 0.025) < 5e-4 and abs(M["centre_m"][1] + 0.012) < 5e-4
    for k in ("repose_angle_deg", "repose_angle_left_deg", "repose_angle_right_deg", "repose_angle_surface_deg"):
        assert abs(M[k] - base[k]) < 0.3, k
    assert abs(M["pile_height_m"] - base["pile_height_m"]) < 3e-4
    assert abs(M["base_radius_m"] - base["base_radius_m"]) < 1e-3


def test_height_base_radius_and_radial_profile_follow_the_construction():
    alpha, R = 30.0, 0.045
    t = math.tan(math.radians(alpha))
    H0 = R * t
    M = measured(alpha, 0, n_views=4)
    Ht = 0.85 * H0
    assert Ht < M["pile_height_m"] < Ht + 2 * 2e-3 * 1.3 + 1e-3          # flat top plus its top layer
    assert R < M["base_radius_m"] < R + 8e-3 + 2e-3                        # foot of the cone .. skirt edge
    # the fitted envelope line lies about one layer (1-5 mm) above the nominal cone: it meets the plate there
    assert R + 1e-3 / t < M["cone_base_radius_m"] < R + 5e-3 / t
    assert M["atan_h_over_r_deg"] == pytest.approx(
        math.degrees(math.atan(M["pile_height_m"] / M["base_radius_m"])))
    r, z = np.array(M["radial_profile"]["r_m"]), np.array(M["radial_profile"]["z_m"])
    assert len(r) == len(z) > 50 and np.all(np.diff(r) > 0)
    # on the flank the profile is the cone raised by about one layer, falling at tan(alpha)
    fl = (r > 0.3 * R) & (r < 0.85 * R)
    off = z[fl] - (H0 - t * r[fl])
    assert 1e-3 < np.median(off) < 5e-3 and np.ptp(off) < 2.5e-3


def test_measurement_is_json_ready_with_the_agreed_keys():
    M = measured(30.0, 0, n_views=4)
    for k in ("repose_angle_deg", "repose_angle_left_deg", "repose_angle_right_deg", "repose_angle_surface_deg",
              "repose_angle_surface_ci95_deg", "pile_height_m", "base_radius_m", "radial_profile",
              "atan_h_over_r_deg", "n_spheres", "angle_settings"):
        assert k in M, k
    assert M["repose_angle_deg"] == pytest.approx(0.5 * (M["repose_angle_left_deg"] + M["repose_angle_right_deg"]))
    assert len(M["repose_angle_image_views_deg"]) == 4
    assert M["n_spheres"] == len(synthetic_pile(30.0, seed=0))

    def plain(v):
        if isinstance(v, dict):
            return all(isinstance(k, str) and plain(x) for k, x in v.items())
        if isinstance(v, list):
            return all(plain(x) for x in v)
        return type(v) in (float, int, str, bool) or v is None

    assert plain(M)
    assert json.loads(json.dumps(M, allow_nan=False)) == M


# ------------------------------------------------------------------------------------------- bad piles
@pytest.mark.parametrize("spheres, words", [
    (np.zeros((0, 4)), "empty"),
    ([], "empty"),
    (np.array([[0, 0, 1e-3, 1e-3]] * 5), "too small"),
    (np.array([[0, 0, -5e-3, 1e-3]] * 50), "above the plate"),  # all fell off the plate
    (np.array([[0, 0, 1e-3, -1e-3]] * 50), "radii"),
    (np.array([[0, 0, np.nan, 1e-3]] * 50), "NaN"),
    (np.ones((30, 3)), "(N, 4)"),
])
def test_unmeasurable_piles_raise_a_clear_value_error(spheres, words):
    with pytest.raises(ValueError) as e:
        ra.measure_pile(spheres)
    assert words in str(e.value) and "\n" not in str(e.value)


def test_a_flat_monolayer_is_too_small_to_fit():
    rng = np.random.default_rng(1)
    xy = rng.uniform(-0.03, 0.03, (600, 2))
    S = np.column_stack([xy, np.full(600, 1.5e-3), np.full(600, 1.5e-3)])
    with pytest.raises(ValueError, match="too small to fit"):
        ra.measure_pile(S)


# ------------------------------------------------------------------------------------------------- CLI
def _write_csv(path, S, extra=True):
    cols = "x,y,z,r,clump" if extra else "x,y,z,r"
    A = np.column_stack([S, np.arange(len(S)) // 4]) if extra else S
    np.savetxt(path, A, delimiter=",", header=cols, comments="", fmt="%.7e")
    return path


def test_cli_writes_json_and_both_pngs(tmp_path):
    S = synthetic_pile(30.0, seed=0)
    pile = _write_csv(tmp_path / "pile.csv", S)
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "seeddem.angle.measure", str(pile), "--out", str(out), "--n-views", "2"],
                       capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "image" in p.stdout and "surface" in p.stdout
    M = json.loads((out / "angle.json").read_text())
    ref = ra.measure_pile(np.loadtxt(pile, delimiter=",", skiprows=1)[:, :4], n_views=2)
    assert M["repose_angle_deg"] == pytest.approx(ref["repose_angle_deg"], abs=1e-9)
    assert abs(M["repose_angle_deg"] - 30.0) < 1.0 and abs(M["repose_angle_surface_deg"] - 30.0) < 0.5
    assert "%.2f" % M["repose_angle_deg"] in p.stdout and "%.2f" % M["repose_angle_surface_deg"] in p.stdout
    for name in ("angle_image.png", "angle_profile.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(f.name for f in out.iterdir()) == ["angle.json", "angle_image.png", "angle_profile.png"]


def test_plot_pile_writes_the_figures_for_a_measured_pile(tmp_path):
    S = synthetic_pile(40.0, seed=1)
    M = ra.measure_pile(S, n_views=1)
    paths = angle_cli.plot_pile(S, M, tmp_path / "figs")
    assert set(paths) == {"angle_image.png", "angle_profile.png"}
    for p in paths.values():
        assert Path(p).stat().st_size > 10000 and Path(p).read_bytes()[:4] == b"\x89PNG"


def test_a_headerless_pile_file_reads_as_x_y_z_r(tmp_path):
    """(issue 25) Other DEM tools write x y z r without a header, comma- or blank-separated."""
    S = synthetic_pile(30.0, seed=0)
    ref = angle_cli.read_pile_csv(_write_csv(tmp_path / "with_header.csv", S))
    np.savetxt(tmp_path / "plain.csv", S, delimiter=",", fmt="%.7e")
    np.savetxt(tmp_path / "plain.txt", np.column_stack([S, np.ones(len(S))]), fmt="%.7e",
               header="exported by another tool", comments="# ")
    assert np.array_equal(angle_cli.read_pile_csv(tmp_path / "plain.csv"), ref)
    assert np.array_equal(angle_cli.read_pile_csv(tmp_path / "plain.txt"), ref)
    (tmp_path / "three.txt").write_text("0 0 0.001\n")
    with pytest.raises(InputError, match="^columns: .*headerless"):
        angle_cli.read_pile_csv(tmp_path / "three.txt")


GOOD_HEADER = "x,y,z,r,clump\n"


@pytest.mark.parametrize("content, field", [
    (None, "PILE"),                                                        # missing file
    ("", "PILE"),                                                          # empty file
    ("x,y,z,r\n", "PILE"),                                                 # header only
    ("x,y,radius\n0,0,0.001\n", "columns"),                                # missing columns
    (GOOD_HEADER + "0,0,0.001,0.001,0\n0,abc,0.001,0.001,0\n", "y (line 3)"),   # non-numeric
    (GOOD_HEADER + "0,0,0.001,nan,0\n", "r (line 2)"),                     # not finite
    (GOOD_HEADER + "0,0,0.001,-0.001,0\n", "r (line 2)"),                  # negative radius
    (GOOD_HEADER + "0,0,0.001,0.001\n", "line 2"),                         # short row
    (GOOD_HEADER + "0,0,0.001,0.001,0\n" * 5, "pile"),                     # too small to measure
])
def test_cli_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys, content, field):
    pile = tmp_path / "pile.csv"
    if content is not None:
        pile.write_text(content)
    out = tmp_path / "out"
    rc = angle_cli.main([str(pile), "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert err.startswith("error: " + field + ":") and "\n" not in err, err
    assert not out.exists() or list(out.iterdir()) == []


def test_cli_bad_options_exit_2(tmp_path, capsys):
    pile = _write_csv(tmp_path / "pile.csv", synthetic_pile(30.0, seed=0))
    for opts, field in ((["--band", "0.8", "0.2"], "--band"), (["--pixel-mm", "0"], "--pixel-mm"),
                        (["--n-sectors", "2"], "--n-sectors"), (["--view-axis", "z"], "--view-axis")):
        rc = angle_cli.main([str(pile), "--out", str(tmp_path / "o")] + opts)
        err = capsys.readouterr().err.strip()
        assert rc == 2 and err.startswith("error: " + field), err
    assert not (tmp_path / "o").exists()


def test_cli_exit_status_2_from_a_real_process(tmp_path):
    p = subprocess.run([sys.executable, "-m", "seeddem.angle.measure", str(tmp_path / "nope.csv"), "--out",
                        str(tmp_path / "o")], capture_output=True, text=True,
                       cwd=ROOT, timeout=120)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "file not found" in p.stderr
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------------------------------ numpy-only module
def test_module_imports_only_numpy_and_the_standard_library():
    tree = ast.parse((YADE_SCRIPTS / "repose_angle.py").read_text())
    mods = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            mods |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            mods.add((node.module or "").split(".")[0])
    assert mods - set(sys.stdlib_module_names) == {"numpy"}, mods


_BLOCKER = r"""
import sys, json, importlib.abc
ALLOWED = set(sys.stdlib_module_names) | {'numpy', 'repose_angle'}
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        top = name.split('.')[0]
        if top not in ALLOWED and not top.startswith('_'):
            raise ImportError('blocked: ' + name)
        return None
sys.meta_path.insert(0, Block())
sys.path.insert(0, sys.argv[1])
import numpy as np, repose_angle
S = np.loadtxt(sys.argv[2], delimiter=',', skiprows=1)[:, :4]
M = repose_angle.measure_pile(S, n_views=2)
bad = sorted(m for m in sys.modules if m.split('.')[0] in ('scipy', 'matplotlib', 'seeddem', 'pandas'))
print(json.dumps({'numpy': np.__version__, 'bad': bad, 'M': M}))
"""


@pytest.mark.skipif(not Path(DEBIAN_PY).exists(), reason="needs Debian's python3.11 (YADE's interpreter)")
def test_module_runs_in_debian_python_with_numpy_only(tmp_path):
    S = synthetic_pile(30.0, seed=2)
    pile = _write_csv(tmp_path / "pile.csv", S)
    p = subprocess.run([DEBIAN_PY, "-c", _BLOCKER, str(YADE_SCRIPTS), str(pile)], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout)
    assert r["bad"] == []
    ref = ra.measure_pile(np.loadtxt(pile, delimiter=",", skiprows=1)[:, :4], n_views=2)
    for k in ("repose_angle_deg", "repose_angle_left_deg", "repose_angle_right_deg", "repose_angle_surface_deg",
              "pile_height_m", "base_radius_m"):
        assert r["M"][k] == pytest.approx(ref[k], rel=1e-9, abs=1e-12), k
    assert abs(r["M"]["repose_angle_surface_deg"] - 30.0) < 0.5
