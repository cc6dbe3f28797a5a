"""`make estimators` (seeddem.angle.spread) without YADE: hand-made lift results (test doubles of runs)
with synthetic piles of known angle; the readings are paired per pile and grouped by tier and seed count."""
import json

import numpy as np
import pytest

from seeddem.angle import spread as es
from seeddem.errors import InputError

from test_repose_angle import synthetic_pile


def _run(d, tier, n_seeds, alpha, seed, image, surface):
    d.mkdir(parents=True)
    np.savetxt(d / "result_pile.csv", synthetic_pile(alpha, seed=seed), delimiter=",", header="x,y,z,r",
               comments="")
    (d / "result.json").write_text(json.dumps({
        "status": "done", "scene": "cylinder_lift", "params": {"fidelity": tier, "n_seeds": n_seeds},
        "n_seeds_in": n_seeds, "n_seeds_lost": 0, "repose_angle_deg": image, "repose_angle_surface_deg": surface}))


def test_readings_are_paired_per_pile_and_grouped_by_tier(tmp_path):
    _run(tmp_path / "a" / "r1", "quick", 1000, 25.0, 1, image=26.0, surface=25.0)
    _run(tmp_path / "a" / "r2", "quick", 1000, 25.0, 2, image=25.0, surface=24.5)
    _run(tmp_path / "b" / "r3", "smoke", 250, 30.0, 3, image=31.0, surface=29.0)
    (tmp_path / "b" / "failed").mkdir()
    (tmp_path / "b" / "failed" / "result.json").write_text(json.dumps({"status": "failed", "scene": "cylinder_lift"}))
    rows = es.run([tmp_path / "a", tmp_path / "b"], tmp_path / "out")
    assert [(r["tier"], r["piles"]) for r in rows] == [("smoke", 1), ("quick", 2)]    # by pile size
    q = rows[1]
    assert q["image"] == pytest.approx(25.5) and q["surface"] == pytest.approx(24.75)
    assert q["ruler"] == pytest.approx(25.0, abs=0.6)                 # the pile files' construction angle
    m, se = q["surface_minus_image"]
    assert m == pytest.approx(-0.75) and se == pytest.approx(0.25)    # paired: (-1.0, -0.5)
    piles = (tmp_path / "out" / "piles.csv").read_text().splitlines()
    assert len(piles) == 4                                            # header + the 3 finished runs
    assert (tmp_path / "out" / "spread.png").stat().st_size > 1000
    assert "ruler − image" in (tmp_path / "out" / "estimators.md").read_text()


def test_no_pile_is_a_named_error(tmp_path):
    with pytest.raises(InputError, match="no finished cylinder-lift run"):
        es.run([tmp_path], tmp_path / "out")
    with pytest.raises(InputError, match="not a directory"):
        es.run([tmp_path / "missing"], tmp_path / "out")
