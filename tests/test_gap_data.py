"""Observation data of the gap diagnosis: format validation and the embedded physical data."""
import copy
import json
import math

import pytest

from seeddem.papers import paperdata as pd
from seeddem.errors import InputError
from seeddem.gap import data, physical, synth

GOOD = {"schema": "seeddem.gap_observations/1", "name": "t", "experiments": {
    "incline": {"fixed": {"pose": "flat"}, "points": [
        {"id": "al", "conditions": {"wall_material": "aluminium"},
         "observables": {"sliding_angle_deg": {"values": [19.0, 20.0, 19.5]}}}]},
    "drop": {"points": [{"id": "h", "conditions": {"drop_height": 0.5},
                         "observables": {"restitution": {"mean": 0.46, "sd": 0.03, "n": 4}}}]},
    "lift": {"points": [{"id": "s", "observables": {"repose_angle_deg": {"values": [25.6, 25.7]}}}]}}}


def bad(mutate):
    d = copy.deepcopy(GOOD)
    mutate(d)
    with pytest.raises(InputError) as e:
        data.parse(d)
    return str(e.value)


def test_good_data_parse_with_standard_errors():
    name, rows = data.parse(GOOD)
    assert name == "t" and len(rows) == 3
    inc = rows[0]
    assert inc.mean == pytest.approx(19.5) and inc.se == pytest.approx(0.5 / math.sqrt(3))
    assert inc.conditions == {"wall_material": "aluminium", "pose": "flat"}
    assert rows[1].se == pytest.approx(0.015)


def test_missing_uncertainty_is_rejected():
    m = bad(lambda d: d["experiments"]["lift"]["points"][0]["observables"]["repose_angle_deg"].update(values=[25.6]))
    assert "missing uncertainty" in m
    m = bad(lambda d: d["experiments"]["drop"]["points"][0]["observables"]["restitution"].pop("sd"))
    assert "missing uncertainty" in m
    m = bad(lambda d: d["experiments"]["drop"]["points"][0]["observables"]["restitution"].update(sd=0.0))
    assert "sd must be > 0" in m


def test_unknown_names_are_rejected_with_did_you_mean():
    m = bad(lambda d: d["experiments"].update(inclne=d["experiments"].pop("incline")))
    assert "unknown experiment" in m and "did you mean 'incline'" in m
    m = bad(lambda d: d["experiments"]["drop"]["points"][0]["observables"].update(
        restitutoin=d["experiments"]["drop"]["points"][0]["observables"].pop("restitution")))
    assert "unknown observable" in m and "did you mean 'restitution'" in m
    m = bad(lambda d: d["experiments"]["incline"]["points"][0]["conditions"].update(wall_materal="steel"))
    assert "unknown condition" in m and "wall_material" in m
    m = bad(lambda d: d["experiments"]["incline"]["points"][0]["conditions"].update(wall_material="stele"))
    assert "did you mean 'steel'" in m


def test_values_out_of_physical_range_are_rejected():
    m = bad(lambda d: d["experiments"]["drop"]["points"][0]["observables"]["restitution"].update(mean=1.3))
    assert "out of physical range" in m and "restitution" in m
    m = bad(lambda d: d["experiments"]["lift"]["points"][0]["observables"]["repose_angle_deg"].update(values=[25, 95]))
    assert "out of physical range" in m
    m = bad(lambda d: d["experiments"]["drop"]["points"][0]["conditions"].update(drop_height=50.0))
    assert "drop_height" in m


def test_bad_file_is_rejected_with_one_line(tmp_path):
    p = tmp_path / "x.json"
    p.write_text("{not json")
    with pytest.raises(InputError) as e:
        data.load(p)
    assert "not valid JSON" in str(e.value) and "\n" not in str(e.value)


def test_embedded_physical_data_are_the_papers_values():
    name, rows, doc = data.load(data.PHYSICAL)
    assert doc == json.loads(json.dumps(physical.document()))     # the file is what paperdata gives
    rep = [r for r in rows if r.experiment == "lift"][0]
    assert rep.values == pd.PHYSICAL_REPOSE_TRIALS_DEG
    assert rep.mean == pytest.approx(25.25, abs=0.005) and rep.sd == pytest.approx(0.49, abs=0.005)
    inc = {r.point: r for r in rows if r.experiment == "incline"}
    assert math.tan(math.radians(inc["plexiglass"].mean)) == pytest.approx(0.73, abs=1e-4)
    assert math.tan(math.radians(inc["aluminium"].mean)) == pytest.approx(0.35, abs=1e-4)
    drop = {r.point: r.mean for r in rows if r.experiment == "drop"}
    assert drop == {"aluminium": 0.46, "plexiglass": 0.51, "brush": 0.22}
    assert all(r.source for r in rows)


def test_truth_files_validate(tmp_path):
    p = tmp_path / "t.toml"
    p.write_text('name = "x"\n[effects]\nrolling_resistanse = 0.05\n')
    with pytest.raises(InputError) as e:
        synth.load_truth(p)
    assert "did you mean 'rolling_resistance'" in str(e.value)
    p.write_text('name = "x"\n[effects]\nrolling_resistance = 5.0\n')
    with pytest.raises(InputError):
        synth.load_truth(p)
    from seeddem import PROJECT_ROOT
    truths = sorted((PROJECT_ROOT / "designs" / "gap").glob("truth*/*.toml"))   # from the project, any cwd
    assert len(truths) >= 10 and {p.parent.name for p in truths} >= {"truth", "truth_new", "truth_new2"}
    for f in truths:
        synth.load_truth(f)
