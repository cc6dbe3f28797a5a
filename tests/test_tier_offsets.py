"""`make tier-offsets` (seeddem.lift.tier_offsets) on hand-made `make lift` summaries (test doubles of runs): each
setting's angle against the reference by Welch's difference, with the fill and cost columns."""
import json

import numpy as np
import pytest

from seeddem.lift import tier_offsets as T
from seeddem.errors import InputError


def _lift(path, tier, angles, ruler=None, seeds=1000, cpu=600.0):
    path.mkdir(parents=True)
    rows = [{"run": f"fill{k:02d}", "seed": k, "repose_angle_deg": a, "n_seeds_in": seeds, "cpu_time_s": cpu,
             "wall_time_s": 2 * cpu, "fill_height_m": 0.12, "fill_bulk_density_kg_m3": 650.0,
             "repose_angle_ruler_deg": None if ruler is None else ruler[k - 1]}
            for k, a in enumerate(angles, 1)]
    (path / "summary.json").write_text(json.dumps({"fidelity": tier, "rows": rows, "failed": []}))
    return path


def test_offsets_are_welch_differences_from_the_reference(tmp_path):
    ref = _lift(tmp_path / "full", "full_cone", [26.0, 27.0, 28.0], ruler=[25.0, 26.0, 27.0], seeds=7500, cpu=9000.0)
    q = _lift(tmp_path / "quick", "quick", [24.0, 25.0], ruler=[24.0, 24.5])
    o = T.offsets([q], ref)
    s = o["settings"][0]
    d = s["image_minus_ref"]
    assert d["difference"] == pytest.approx(24.5 - 27.0)
    assert d["se"] == pytest.approx(np.sqrt(1.0 / 3 + 0.5 / 2))          # var 1 over 3 fills, 0.5 over 2
    assert s["ruler_minus_ref"]["difference"] == pytest.approx(24.25 - 26.0)
    assert s["seeds_held"] == 1000 and s["cpu_per_run_h"] == pytest.approx(600 / 3600)
    assert o["ref"]["bulk_density_kg_m3"] == 650.0 and o["ref"]["fill_height_mm"] == pytest.approx(120.0)
    md = T.markdown(o)
    assert "−2.50" in md.replace("-", "−") and "(reference)" in md


def test_a_setting_without_ruler_readings_still_gets_its_image_offset(tmp_path):
    ref = _lift(tmp_path / "full", "full_cone", [26.0, 27.0])
    q = _lift(tmp_path / "smoke", "smoke", [22.0, 23.0], seeds=250)
    s = T.offsets([q], ref)["settings"][0]
    assert s["ruler"] is None and "ruler_minus_ref" not in s and s["image_minus_ref"]["difference"] == -4.0


def test_one_fill_or_no_summary_is_a_named_error(tmp_path):
    ref = _lift(tmp_path / "full", "full_cone", [26.0])
    with pytest.raises(InputError, match=">= 2"):
        T.offsets([ref], ref)
    with pytest.raises(InputError, match="summary.json"):
        T.read(tmp_path / "nothing")
