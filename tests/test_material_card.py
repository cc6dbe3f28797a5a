"""Material cards (seeddem.calibration.material_card): written by the calibrations, read by `make lift CARD=`."""
import json

import pytest

from seeddem import calibration as cal
from seeddem.lift import fills as lift
from seeddem.calibration import material_card
from seeddem.papers import paperdata as P
from seeddem.errors import InputError
from conftest import requires_yade


@pytest.fixture(scope="module")
def paper_card(tmp_path_factory):
    root = tmp_path_factory.mktemp("chain")
    rec = cal.calibration(root, source="paper", log=None)
    return json.loads(open(rec["material_card"]).read()), root


def test_the_chain_writes_a_card_with_its_answer_model_and_versions(paper_card):
    card, root = paper_card
    assert card["schema"] == material_card.SCHEMA and (root / "calibration" / "material_card.md").exists()
    assert {s: c["value"] for s, c in card["calibrated"].items()} == {"D": 0.4979, "H": 0.04864, "F": 0.5011}
    assert card["parameters"]["mus_seed_seed"] == 0.4979 and card["uncertainty"]["optimum_found"]
    assert card["validation"]["angles_deg"] == list(P.VALIDATION_REPOSE_DEG)
    assert card["model"]["tier"] is None and "EDEM" in card["model"]["source"]    # the paper's own numbers
    assert card["versions"]["code_version"] and card["reproduce"] == "make calibration SOURCE=paper"


def test_a_simulated_card_names_the_model_its_numbers_belong_to():
    m = material_card.model_of("quick", {"mus_seed_seed": 0.5})
    assert m["tier"] == "quick" and m["rolling_model"] == "edem_lever" and m["mass_basis"] == "union"
    assert m["template"].endswith("paper1_fit4.json") and m["modulus_scale"] == 0.01 and m["law"] == "hertz_mindlin"


def test_a_file_that_is_not_a_card_is_refused(tmp_path):
    (tmp_path / "x.json").write_text('{"mus_seed_seed": 0.5}')
    with pytest.raises(InputError, match="^CARD: .*not a material card"):
        material_card.read(tmp_path / "x.json")


@requires_yade
def test_make_lift_card_runs_a_lift_with_the_cards_parameters(paper_card, tmp_path):
    card, root = paper_card
    path = root / "calibration" / "material_card.json"
    small = tmp_path / "small.json"
    small.write_text('{"n_seeds": 150}')          # test-only: a smaller fill than the smoke tier's
    out = tmp_path / "lift"
    assert lift.main(["--card", str(path), "--fidelity", "smoke", "--fills", "1", "--params", str(small),
                      "--out", str(out)]) == 0
    res = json.loads(next((out / "runs").glob("*/result.json")).read_text())
    for k in ("mus_seed_seed", "mur_seed_wall", "e_seed_wall"):
        assert res["params"][k] == card["parameters"][k]
    assert res["params"]["n_seeds"] == 150 and res["params"]["fidelity"] == "smoke"
