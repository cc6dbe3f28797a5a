"""The full-cone tier (paper 1's cone to the brim, 8000 seeds poured) starts from a clean checkout and checkpoints
at that scale: a run with a short checkpoint period and a wall-time guard builds the scene, writes a checkpoint
during the fill and stops with its reason, the checkpoint left for a resume. The whole run (hours) is not a
test: docs/VALIDATION.md has its figures."""
import json
import os
import re
import subprocess

import pytest

from conftest import requires_yade
from seeddem.runs import checkpoints
from seeddem import YADE_SCRIPTS
from seeddem.runs.runner import YADE, run_scene


@requires_yade
@pytest.mark.slow
def test_the_full_cone_tier_builds_and_checkpoints_at_scale(tmp_path):
    r = run_scene("cylinder_lift.py", {"fidelity": "full_cone", "seed": 1, "checkpoint_every_sim_s": 0.01,
                                       "max_wall_s": 60}, tmp_path, timeout=900)
    assert not r.ok and r.reason.startswith("timeout: wall time above max_wall_s"), r.reason
    log = (tmp_path / "yade.log").read_text()
    assert "cylinder_lift: 8000 seeds of 8 spheres" in log
    ptr = checkpoints.info(tmp_path)
    assert ptr is not None and ptr["k"] >= 1 and ptr["phase"] == "fill", ptr
    scene = tmp_path / "checkpoint" / ptr["scene_file"]
    assert scene.stat().st_size > 1e6                      # 72 000 bodies: the whole scene, compressed
    params = json.loads((tmp_path / "params.json").read_text())
    assert params["fidelity"] == "full_cone"
    print(f"full cone: checkpoint {ptr['k']} at t = {ptr['sim_time_s']:.3f} s, {scene.stat().st_size / 1e6:.1f} MB")
    # the checkpoint can be profiled without the run before it (make profile-checkpoint): real steps, every engine
    env = dict(os.environ, STATE=str(scene), NSTEPS="5")
    out = subprocess.run([YADE, "-j1", "-n", "-x", str(YADE_SCRIPTS / "profile_checkpoint.py")], env=env,
                         capture_output=True, text=True, timeout=600)
    lines = [l for l in (out.stdout + out.stderr).splitlines() if l.startswith("PROFILE")]
    m = re.search(r"5 steps in [0-9.]+ s wall -> ([0-9.]+) steps/s.* ([0-9]+) bodies", lines[0]) if lines else None
    assert m and float(m.group(1)) > 0 and int(m.group(2)) > 8000 * 8, out.stdout[-2000:] + out.stderr[-2000:]
    assert any("iloop" in l for l in lines) and any("newton" in l for l in lines)
