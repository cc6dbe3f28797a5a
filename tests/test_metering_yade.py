"""The fluted-wheel metering scene in real YADE at smoke fidelity: the device loaded from STL files
(ymport.stl), seeds counted at the monitoring plane, an exact integer mass balance, rate > 0; paper 2's
defaults (a rigid brush, a flooded wheel, Table 6's damping at each pair's mass, no rolling friction); and the
bristle brush, the option, in a run of its own."""
import json
import math

import pytest

from conftest import requires_yade
from seeddem.geometry import fluted_wheel as MG
from seeddem.errors import InputError
from seeddem.runs.runner import run_scene, validate_params


@pytest.fixture(scope="module")
def smoke_meter(tmp_path_factory):
    wd = tmp_path_factory.mktemp("meter")
    dev = wd / "device"
    MG.write_device(dev, {"groove_segments": 12})          # the smoke tier's wheel, as STL (mm)
    params = {"fidelity": "smoke", "seed": 3, "device_dir": str(dev)}
    return run_scene("fluted_wheel.py", params, wd / "run", timeout=900)


@pytest.fixture(scope="module")
def smoke_bristles(tmp_path_factory):
    """The bristle brush of before (20 mN, 0.5 mm over the lands, 0.2 x the wall stiffness) on a shallow
    200-seed bed, where seeds wedge under the strip."""
    params = {"fidelity": "smoke", "seed": 3, "n_seeds": 200, "brush_yield_force": 0.02, "brush_gap": 0.0005,
              "brush_stiffness": 0.2}
    return run_scene("fluted_wheel.py", params, tmp_path_factory.mktemp("bristles") / "run", timeout=900)


@requires_yade
def test_smoke_metering_counts_seeds_and_balances_exactly(smoke_meter):
    r = smoke_meter
    assert r.ok, r.reason
    res = r.result
    assert res["params"]["fidelity"] == "smoke" and res["yade_version"] == "2023.02a"
    # integer mass balance: seeds put in = still in the device + counted + lost; nothing lost
    assert isinstance(res["n_in"], int) and isinstance(res["n_counted"], int)
    assert res["n_in"] == res["n_in_device"] + res["n_counted"] + res["n_lost"]
    assert res["mass_balance_closes"] is True
    assert res["n_lost"] == 0 and res["mass_lost_g"] == 0
    assert res["mass_in_g"] == pytest.approx(res["mass_in_device_g"] + res["mass_counted_g"])
    # a steady window after start-up with seeds counted in it, and the statistics of its sub-windows
    assert res["metering_rate_g_s"] > 0 and res["n_counted_window"] > 0
    assert res["startup_s"] > 0 and res["window_s"] > 0 and res["window_start_s"] >= res["wheel_start_s"]
    assert len(res["subwindow_rates_g_s"]) == res["params"]["n_subwindows"]
    assert res["rate_sd_g_s"] >= 0 and res["rate_cv"] is not None
    assert res["seeds_per_groove"] > 0
    rate = 1e3 * res["seed_mass_kg"] * res["n_counted_window"] / res["window_s"]
    assert res["metering_rate_g_s"] == pytest.approx(rate)
    # the box stayed loaded (factory top-up) and the device came from the STL files without end caps
    assert res["n_in_box_end"] > 0.8 * res["n_box_load"]
    assert res["device_source"].endswith("device")
    assert res["facets"]["wheel"] == 2 * (20 * (12 + 5))          # lateral faces only, 5 land facets per tooth
    assert res["cpu_time_s"] > 0 and res["steps_per_s"] > 0
    assert res["contact_law"]["law"] == "linear"


@requires_yade
def test_smoke_defaults_follow_paper2(smoke_meter):
    """A rigid strip lets nothing through, the bed keeps >= 3 seed layers over the crown, Table 6's dashpots
    are re-evaluated at each pair's mass (sqrt(m_pair / m0)), no rolling friction anywhere, and with it no
    per-step Python of the bristles."""
    res = smoke_meter.result
    assert res["brush_yield_force_N"] == 0 and res["n_brush_passes"] == 0
    assert res["bed_layers_min"] >= 3, res["bed_top_above_crown_min_m"]
    assert res["seed_layer_m"] == pytest.approx(4.67e-3, rel=0.01)          # paper 2's Table 1 equivalent diameter
    d, m = res["damping"], res["seed_mass_kg"]
    assert d["damping_mass"] == "pair"
    assert d["factor_seed_seed"] == pytest.approx(math.sqrt(m / 2 / d["table6_mass_kg"]))
    assert d["factor_seed_wall"] == pytest.approx(math.sqrt(m / d["table6_mass_kg"]))
    pairs = res["contact_law"]["pairs"]
    assert pairs["seed_seed"]["cn_given"] == pytest.approx(0.75 * d["factor_seed_seed"] * math.sqrt(1e-3))
    for name, pair in pairs.items():
        assert pair["mur"] == 0, name
        if name != "seed_seed":     # Table 6's e = 0.22 in every pair: damping ratio 0.434 (e of one sphere)
            assert pair["zeta_n"] == pytest.approx(0.434, abs=0.02), name
    assert pairs["seed_seed"]["zeta_n"] == pytest.approx(0.434, abs=0.02)
    assert "bristleRunner" not in res["timing"]["engines_s"]


@requires_yade
def test_smoke_brush_bristles_bound_the_wedge_force(smoke_bristles):
    # a seed wedged between the wheel and the brush enters the bristles at brush_yield_force, so the brush
    # contact spring forces stay near it (with a rigid strip, smoke runs at 55.67 r/min reached 83-92 mN)
    assert smoke_bristles.ok, smoke_bristles.reason
    res = smoke_bristles.result
    fy = res["brush_yield_force_N"]
    assert fy == res["params"]["brush_yield_force"] > 0
    bf, bs = res["brush_force_window_N"], res["brush_spring_force_window_N"]
    assert bf["n"] == bs["n"] > 0 and 0 < bs["median"] <= bs["p95"] <= bs["p99"] <= bs["max"]
    assert bs["max"] < 1.5 * fy
    assert isinstance(res["n_brush_passes"], int)
    assert len(res["brush_passes"]) == min(res["n_brush_passes"], 50)    # the first 50 are listed
    assert all(p[3] > fy for p in res["brush_passes"])            # each let through above the yield
    assert 0 <= res["n_counted_after_brush_pass"] <= res["n_counted"]
    assert "bristleRunner" in res["timing"]["engines_s"]


@requires_yade
def test_smoke_metering_snapshot_is_written(smoke_meter):
    res = smoke_meter.result
    with open(res["snapshot_csv"]) as f:
        head = f.readline().strip()
    assert head == "x,y,z,r,clump"


def test_stale_device_dir_is_named():
    # a device directory built for other parameters is refused inside the scene; its parameters are
    # still checked before YADE starts
    with pytest.raises(InputError) as e:
        validate_params("fluted_wheel.py", {"device_dir": "geometry/device", "groove_radius": 0.005})
    assert e.value.field == "groove_radius"


@requires_yade
@pytest.mark.slow
def test_departures_table_and_lever_scan_on_real_runs(tmp_path):
    """`make metering-departures` and `metering-lever` at smoke on a 200-seed box (cheap): paper 2's arm against
    the union mass, one fill each, then the same two seed densities as a lever scan, which reuses both runs
    from the catalogue."""
    from seeddem.metering import departures as D
    out, base = tmp_path / "departures", {"n_seeds": 200}
    path, stats = D.run_departures(out, "smoke", fills=1, only=["union_mass"], jobs=2, base=base, log=None)
    assert path.exists() and (out / "departures.csv").exists()
    paper2, union = stats["paper2"], stats["union_mass"]
    assert paper2["n"] == union["n"] == 1, (paper2["failed"], union["failed"])
    d, se, pct = D.difference(union, paper2, None)          # one fill each: their own count noise
    assert se > 0 and pct == pytest.approx(100 * d / paper2["mean_g_s"])
    assert "union_mass" in path.read_text() and "1.59 x the mesh" in path.read_text()
    rho = D.departures()["union_mass"][2]["density_seed"]
    lever_md, _ = D.run_lever(tmp_path / "lever", "density_seed", [1083.0, rho], "smoke", fills=1, jobs=2,
                              base=base, log=None)
    lever = json.loads((tmp_path / "lever" / "lever.json").read_text())
    assert [s["rates_g_s"] for s in lever["stats"].values()] == [paper2["rates_g_s"], union["rates_g_s"]]
    assert (tmp_path / "lever" / "lever.png").stat().st_size > 0 and lever_md.exists()
