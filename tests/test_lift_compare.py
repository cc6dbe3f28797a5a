"""seeddem.lift.compare on hand-made `make lift` summaries (analysis only: no YADE)."""
import json
import math

import pytest

from seeddem.lift import compare as lift_compare
from seeddem.errors import InputError


def _lift(path, angles, wall=600.0):
    path.mkdir(parents=True)
    rows = [{"run": f"fill{s:02d}", "seed": s, "repose_angle_deg": a, "wall_time_s": wall} for s, a in angles.items()]
    (path / "summary.json").write_text(json.dumps({"fidelity": "quick", "rows": rows, "failed": []}))
    return path


def test_paired_difference_by_fill_seed(tmp_path):
    a = _lift(tmp_path / "a", {1: 24.0, 2: 26.0, 3: 25.0, 4: 23.0})
    b = _lift(tmp_path / "b", {1: 25.0, 2: 27.5, 3: 25.5, 4: 24.5, 5: 30.0})   # seed 5 has no partner
    c = lift_compare.compare(a, b, ("epsd", "edem_lever"))
    d = [1.0, 1.5, 0.5, 1.5]
    m = sum(d) / 4
    se = math.sqrt(sum((x - m) ** 2 for x in d) / 3 / 4)
    assert c["paired"]["n"] == 4 and c["paired"]["difference"] == pytest.approx(m)
    assert c["paired"]["se"] == pytest.approx(se)
    assert c["paired"]["ci95_half"] == pytest.approx(3.182446305 * se, rel=1e-8)     # t(0.975, 3)
    assert c["b"]["n"] == 5 and c["welch"]["difference"] == pytest.approx(sum([25, 27.5, 25.5, 24.5, 30]) / 5 - 24.5)
    text = lift_compare.markdown(c)
    assert "edem_lever − epsd = +1.12 ± 0.24°" in text


def test_a_lift_directory_without_fills_is_refused(tmp_path):
    a = _lift(tmp_path / "a", {1: 24.0})
    with pytest.raises(InputError, match="needs >= 2"):
        lift_compare.compare(a, a)
    with pytest.raises(InputError, match="summary.json"):
        lift_compare.compare(tmp_path / "nowhere", a)


def test_cli_writes_the_comparison(tmp_path):
    a = _lift(tmp_path / "a", {1: 24.0, 2: 26.0})
    b = _lift(tmp_path / "b", {1: 25.0, 2: 26.5})
    assert lift_compare.main([str(a), str(b), "--out", str(tmp_path / "cmp"), "--labels", "x,y"]) == 0
    for f in ("comparison.md", "comparison.csv", "comparison.json", "comparison.png"):
        assert (tmp_path / "cmp" / f).exists()
    assert lift_compare.main([str(a), str(b), "--labels", "x"]) == 2
