"""The "calibrate your own seed" tutorial (docs/guides/tutorial_own_seed.md) run as written, at smoke, on a seed
that is not buckwheat (an ellipsoidal grain made from its mesh): its command block is taken from the guide,
only SEED pointed at a fresh directory, and run by bash in the project directory. It must end in a material
card of that seed and a lift run from the card."""
import json
import os
import re
import subprocess

import pytest

from conftest import ROOT, requires_yade

GUIDE = ROOT / "docs" / "guides" / "tutorial_own_seed.md"


def tutorial_commands():
    text = GUIDE.read_text()
    block = re.search(r"<!-- tutorial-commands -->\s*```sh\n(.*?)```\s*<!-- /tutorial-commands -->", text, re.S)
    assert block, "the guide's command block (between the tutorial-commands markers) is missing"
    return block.group(1)


def test_the_guide_has_one_command_block_that_sets_seed_first():
    cmds = tutorial_commands()
    assert cmds.splitlines()[0] == "SEED=my_grain"
    assert "make adaptive" in cmds and "make lift CARD=" in cmds and "make geometry STL=" in cmds


@requires_yade
@pytest.mark.slow
def test_the_tutorial_runs_as_written_and_ends_in_a_material_card(tmp_path):
    seed = tmp_path / "my_grain"
    script = tutorial_commands().replace("SEED=my_grain", f"SEED={seed}", 1)
    r = subprocess.run(["bash", "-euo", "pipefail", "-c", script], cwd=ROOT, capture_output=True, text=True,
                       env=dict(os.environ), timeout=3600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    card = json.loads((seed / "calibration" / "material_card.json").read_text())
    assert card["model"]["template"].endswith("grain_fit4.json") and card["model"]["tier"] == "smoke"
    assert card["target_deg"]["value"] == 24.0 and card["target_deg"]["tolerance"] == 1.0
    assert {c["parameter"] for c in card["calibrated"].values()} == {"mus_seed_seed", "mur_seed_wall"}
    assert card["parameters"]["density_seed"] == 1300.0 and card["parameters"]["mus_seed_wall"] == 0.45
    assert len(card["validation"]["angles_deg"]) == 3
    lift = json.loads((seed / "lift" / "summary.json").read_text())
    assert lift["n_done"] == 2 and lift["fidelity"] == "smoke"
    assert (seed / "report" / "grain_fit4.png").exists() and (seed / "calibration" / "material_card.md").exists()
