"""The metering studies' plumbing (no YADE): run tables from the factor files, paper 2's reference rates,
SOURCE=paper, and the analysis of a run table through seeddem.papers.study."""
import csv

import pytest

from seeddem.metering import study as metering
from seeddem.errors import InputError
from seeddem.runs.runner import RunResult, validate_params


def test_speed_sweep_runs_are_valid_scene_inputs():
    spec, runs = metering.design_runs("speed", "quick")
    speeds = [p["wheel_speed_rpm"] for _, p in runs]
    levels = sorted(set(speeds))
    assert len(levels) >= 6 and {24.25, 38.17, 47.85, 55.67} <= set(levels)
    assert spec.replicates >= 2 and len(runs) == spec.replicates * len(levels)
    # replicate 1 keeps the unreplicated names and seeds (runs already done are reused); every fill is distinct
    first = runs[:len(levels)]
    assert [p["wheel_speed_rpm"] for _, p in first] == levels
    assert [(n, p["seed"]) for n, p in first] == [(f"spd{i + 1:02d}", 7001 + i) for i in range(len(levels))]
    assert runs[len(levels)][0] == "spd01r2" and runs[len(levels)][1]["seed"] == 7101
    for name, p in runs:
        assert p["groove_radius"] == 0.003 and p["groove_count"] == 20 and p["fidelity"] == "quick"
        validate_params("fluted_wheel.py", p)
    assert len({p["seed"] for _, p in runs}) == len(runs) == len({n for n, _ in runs})


def test_replicate_means_and_line_lack_of_fit():
    from seeddem import stats
    pts = [(10.0, 1.0), (10.0, 1.2), (20.0, 2.0), (20.0, 2.2), (30.0, 3.1), (30.0, 2.9)]
    sd = pytest.approx(0.1414, abs=1e-4)                       # each pair differs by 0.2: sd 0.2 / sqrt(2)
    assert metering.replicate_means(pts) == [(10.0, pytest.approx(1.1), 2, sd), (20.0, pytest.approx(2.1), 2, sd),
                                             (30.0, pytest.approx(3.0), 2, sd)]
    assert metering.replicate_means([(5.0, 1.0)]) == [(5.0, 1.0, 1, 0.0)]
    lof = stats.line_lack_of_fit(*zip(*pts))
    # pure error: 3 pairs each (d/2)^2 * 2 = 0.02 -> 0.06 on 3 df; the means 1.1, 2.1, 3.0 leave a line residual
    assert lof["df_pe"] == 3 and lof["df_lof"] == 1 and lof["ss_pe"] == pytest.approx(0.06)
    assert lof["ss_lof"] == pytest.approx(2 * sum(r * r for r in (-0.0167, 0.0333, -0.0167)), rel=0.02)
    curved = [(x, x * x / 100 + e) for x, _ in pts for e in (0.0,)] + [(x, x * x / 100 + 0.01) for x, _ in pts]
    assert stats.line_lack_of_fit(*zip(*curved))["p"] < 0.01
    assert stats.line_lack_of_fit([1.0, 2.0, 3.0], [1.0, 2.0, 3.5]) is None      # no replicates: no pure error


def test_replicates_are_checked():
    import tomllib
    from seeddem.stats.factors import parse_factor_spec
    from seeddem import PROJECT_ROOT
    data = tomllib.loads((PROJECT_ROOT / "designs" / "metering_speed.toml").read_text())
    for bad in (0, 21, 2.5):
        data["experiment"]["replicates"] = bad
        with pytest.raises(InputError) as e:
            parse_factor_spec(data)
        assert e.value.field == "experiment.replicates" and "integer" in str(e.value)
    data["experiment"].update(replicates=2, scene="cylinder_lift")     # the lift studies would ignore it
    with pytest.raises(InputError) as e:
        parse_factor_spec(data)
    assert e.value.field == "experiment.replicates" and "fluted_wheel" in str(e.value)


def test_l4_runs_follow_table8():
    spec, runs = metering.design_runs("l4", "smoke")
    got = [(p["wheel_speed_rpm"], round(1e3 * p["groove_radius"], 9), p["groove_count"]) for _, p in runs]
    table8 = [(24.25, 2.0, 16), (24.25, 3.0, 20), (55.67, 2.0, 20), (55.67, 3.0, 16)]
    assert spec.replicates == 3 and got == table8 * 3          # 3 fills per row of Table 8
    assert [n for n, _ in runs][:5] == ["l4_01", "l4_02", "l4_03", "l4_04", "l4_01r2"]
    assert len({p["seed"] for _, p in runs}) == 12           # every fill its own seed
    runs = runs[:4]
    # the paper's rate for each run, to its printed precision: Table 9 (the speed sweep) where it has the
    # setting, else Table 8 (its L4 rates 1.95 and 3.36 differ from Table 9's 2.02 and 3.39 for the same runs)
    want = [(0.40, "Table 8"), (2.02, "Table 9"), (0.74, "Table 8"), (3.39, "Table 9")]
    assert [metering.paper_rate(p["wheel_speed_rpm"], p["groove_radius"], p["groove_count"]) for _, p in runs] == want


def test_fewer_replicates_are_the_first_runs_of_the_full_design():
    _, all_runs = metering.design_runs("l4", "smoke")
    _, first = metering.design_runs("l4", "smoke", replicates=1)
    assert first == all_runs[:4]
    for bad in (0, 4):
        with pytest.raises(InputError) as e:
            metering.design_runs("l4", "smoke", replicates=bad)
        assert e.value.field == "replicates" and "[1, 3]" in str(e.value)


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
    from seeddem.papers import study as study_paper
    s = study_paper.run("metering-speed", tmp_path / "analysis", source=str(path))
    assert "R = 1.0000" in s.read_text()
    comp = metering.comparison(tmp_path, runs, results)
    assert sorted({round(c[1], 2) for c in comp}) == [24.25, 38.17, 55.67]
    assert len(comp) == 3 * spec.replicates
    assert comp[0][9] == pytest.approx(0.08 * 24.25 / 2.02)       # ours / paper (after seeds/s, seed mass)


def test_the_summary_quotes_ours_over_paper(tmp_path, monkeypatch):
    """The summary's 'Ours / paper 2' line gives the ratio per setting, not paper 2's rate (a test double of
    the simulator's results: every run reads 2x Table 9 where it prints a rate)."""
    spec, runs = metering.design_runs("speed", "quick")

    def fake_study(runs, out, jobs, timeout, log):
        results = {}
        for n, p in runs:
            printed = metering.paper_rate(p["wheel_speed_rpm"], 0.003, 20)[0]
            rate = 2.0 * printed if printed else 0.08 * p["wheel_speed_rpm"]
            results[n] = RunResult(status="done", result={
                "metering_rate_g_s": rate, "rate_cv": 0.1, "mass_balance_closes": True, "n_lost": 0,
                "seeds_per_groove": 5.0, "groove_fill_fraction": 0.3, "seeds_per_s": rate / 18.4e-3,
                "seed_mass_kg": 18.4e-6})
        return results

    monkeypatch.setattr(metering, "_run_study", fake_study)
    text = metering.run_one_study("speed", tmp_path, fidelity="quick", log=None)["summary"].read_text()
    line = next(s for s in text.splitlines() if "Ours / paper 2:" in s)
    assert "24.25 r/min, r_w 3 mm, z_w 20: 2.000 (3 fills)" in line and "(mean 2.000;" in line
