"""The metering studies' plumbing (no YADE): run tables from the factor files, paper 2's reference rates,
SOURCE=paper, and the analysis of a run table through seeddem.study_paper."""
import csv

import pytest

from seeddem import metering
from seeddem.errors import InputError
from seeddem.runner import RunResult, validate_params


def test_speed_sweep_runs_are_valid_scene_inputs():
    spec, runs = metering.design_runs("speed", "quick")
    speeds = [p["wheel_speed_rpm"] for _, p in runs]
    assert len(runs) >= 6 and speeds == sorted(speeds) and {24.25, 38.17, 47.85, 55.67} <= set(speeds)
    for name, p in runs:
        assert p["groove_radius"] == 0.003 and p["groove_count"] == 20 and p["fidelity"] == "quick"
        validate_params("fluted_wheel.py", p)
    assert len({p["seed"] for _, p in runs}) == len(runs)


def test_l4_runs_follow_table8():
    spec, runs = metering.design_runs("l4", "smoke")
    got = [(p["wheel_speed_rpm"], round(1e3 * p["groove_radius"], 9), p["groove_count"]) for _, p in runs]
    assert got == [(24.25, 2.0, 16), (24.25, 3.0, 20), (55.67, 2.0, 20), (55.67, 3.0, 16)]
    for (name, p), rate in zip(runs, (0.40, 1.95, 0.74, 3.36)):
        assert metering.paper_rate(p["wheel_speed_rpm"], p["groove_radius"], p["groove_count"]) in (
            (rate, "Table 8"), (pytest.approx(rate, abs=0.5), "Table 9"))


def test_paper_reference_rates():
    assert metering.paper_rate(24.25, 0.003, 20) == (2.02, "Table 9")
    assert metering.paper_rate(55.67, 0.003, 16) == (3.39, "Table 9")
    assert metering.paper_rate(55.67, 0.002, 20) == (0.74, "Table 8")
    assert metering.paper_rate(47.85, 0.003, 20) == (None, "")


def test_overrides_cannot_fix_a_factor():
    with pytest.raises(InputError) as e:
        metering.design_runs("speed", "smoke", {"wheel_speed_rpm": 30.0})
    assert e.value.field == "set.wheel_speed_rpm"


@pytest.mark.parametrize("study", ["l4", "supplementary", "speed"])
def test_source_paper_still_analyses_the_papers_tables(study, tmp_path):
    r = metering.run_one_study(study, tmp_path / study, source="paper", log=None)
    assert r["summary"].exists()
    text = r["summary"].read_text()
    assert ("Range analysis" in text) if study == "l4" else ("R = " in text)


def test_runs_csv_feeds_the_doe_analysis(tmp_path):
    """A test double of the simulator's results (FakeRunResult rates on an exact line) through the
    study's tables, comparison and line fit."""
    spec, runs = metering.design_runs("speed", "quick")

    def FakeRunResult(p):
        rate = 0.08 * p["wheel_speed_rpm"]
        return RunResult(status="done", result={"metering_rate_g_s": rate, "rate_cv": 0.1, "mass_balance_closes": True,
                                                "n_lost": 0, "seeds_per_groove": 5.0, "groove_fill_fraction": 0.3})

    results = {n: FakeRunResult(p) for n, p in runs}
    path, head, rows = metering.write_runs_csv(tmp_path, spec, runs, results)
    with open(path) as f:
        got = list(csv.DictReader(f))
    assert [float(r["metering_rate_g_s"]) for r in got] == pytest.approx([0.08 * p["wheel_speed_rpm"] for _, p in runs])
    from seeddem import study_paper
    s = study_paper.run("metering-speed", tmp_path / "analysis", source=str(path))
    assert "R = 1.0000" in s.read_text()
    comp = metering.comparison(tmp_path, runs, results)
    assert [round(c[1], 2) for c in comp] == [24.25, 38.17, 55.67]
    assert comp[0][7] == pytest.approx(0.08 * 24.25 / 2.02)
