"""The calibration workflow (seeddem.calibration): run tables that yade-batch and our runner execute alike,
failed runs named and blocking the fit, and the SOURCE=paper paths of every step.

CPU budget: test 1 runs 2 + 2 real cylinder lifts at 150 seeds (smaller than the smoke tier's fill, the same
real scene), about 2 CPU-minutes; test 2 runs one real YADE job twice, killed after a few seconds; the
paper-source tests take seconds.
"""
import json
import subprocess
from pathlib import Path

import numpy as np
import scipy.optimize
import pytest

from seeddem import calibration as cal
from seeddem.calibration import screening
from seeddem.stats import doe
from seeddem.papers import paperdata as P
from seeddem.errors import InputError
from seeddem.stats.factors import load_factor_file
from seeddem.io import atomic_write_json
from seeddem.runs.study import params_hash
from conftest import ROOT, requires_yade

SCENE = ROOT / "yade_scripts" / "cylinder_lift.py"
SMALL = {"n_seeds": 150}          # test-only: a smaller fill than the smoke tier's, same scene


# ---------------------------------------------------------------------------------------------- (1) yade-batch

@requires_yade
@pytest.mark.slow          # minutes of real YADE: make test-yade-quick leaves it out
def test_run_table_runs_unchanged_under_yade_batch_and_our_runner(tmp_path):
    spec = load_factor_file(ROOT / "designs" / "steepest_paper1.toml")
    design = doe.build_design(spec)
    # two rows give the same assurance as four (parity is per run), at half the cost
    table = cal.write_table(tmp_path / "gen", spec, design.actual[:2], "smoke", cal.SEED_BASE["steepest"], SMALL)
    runs = cal.table_runs(table)
    assert [n for n, _ in runs] == ["sa01", "sa02"]
    assert all(p["fidelity"] == "smoke" and p["n_seeds"] == 150 for _, p in runs)
    assert "lift_speed" not in runs[0][1]          # the tier's lift speed applies

    bdir = tmp_path / "batch"          # a fresh directory: the scene creates results/cylinder_lift/ itself
    bdir.mkdir()
    proc = subprocess.run(["yade-batch", "-j1", "--job-threads", "1", "--plot-update", "0",
                           "--log", str(bdir / "@.log"), str(table), str(SCENE)],
                          cwd=bdir, capture_output=True, text=True, timeout=1800)
    logs = "\n".join(p.read_text(errors="replace")[-600:] for p in sorted(bdir.glob("*.log")))
    # yade-batch exits 0 even when jobs fail: judge by the result files (and say why if one is missing)
    batch = {}
    for name, _ in runs:
        f = bdir / "results" / "cylinder_lift" / f"{name}.json"
        assert f.exists(), f"yade-batch wrote no result for {name}\n{proc.stdout[-1500:]}\n{logs}"
        d = json.loads(f.read_text())
        assert d["status"] == "done", f"{name}: {d.get('reason')}"
        assert d["param_source"].startswith("yade-batch")
        batch[name] = d
    assert "run failed" not in logs

    results, n_sim = cal.run_table(table, tmp_path / "runner", jobs=1, timeout=1200, log=None)
    assert n_sim == 2
    for name, _ in runs:
        r = results[name]
        assert r.ok, r.reason
        ours, theirs = r.result, batch[name]
        # same parameters reached the scene (apart from where to write and how they came)
        skip = {"output"}
        assert {k: v for k, v in ours["params"].items() if k not in skip} == \
               {k: v for k, v in theirs["params"].items() if k not in skip}
        # single-threaded YADE is deterministic: the same seed gives the same pile
        assert ours["steps"] == theirs["steps"]
        assert ours["repose_angle_deg"] == pytest.approx(theirs["repose_angle_deg"], abs=1e-9)
        assert ours["repose_angle_surface_deg"] == pytest.approx(theirs["repose_angle_surface_deg"], abs=1e-9)
    # the rerun is resumable: nothing left to simulate
    _, n_again = cal.run_table(table, tmp_path / "runner", jobs=1, log=None)
    assert n_again == 0


# ---------------------------------------------------------------------------------------------- (2) failed run

def _paper_angle_by_coded_row(spec, coded_row):
    """Paper 1's Table 2 angle of the run with these coded levels (Table 2 = the same 12 runs, other order)."""
    order = [P.TABLE2_COLUMNS.index(s) for s in spec.symbols]
    for row, y in zip(P.TABLE2_PB_DESIGN, P.TABLE2_REPOSE_DEG):
        if tuple(row[i] for i in order) == tuple(int(v) for v in coded_row):
            return y
    raise AssertionError(f"no Table 2 run with levels {coded_row}")


@requires_yade
def test_failed_run_is_named_and_the_fit_refused_unless_allow_missing(tmp_path):
    out = tmp_path / "pb"
    spec = load_factor_file(ROOT / "designs" / "pb_paper1.toml")
    design = doe.build_design(spec)
    table = cal.write_table(out, spec, design.actual, "smoke", cal.SEED_BASE["pb"])
    # 11 runs are already done (their results placed in the study's cache, angles from paper 1's Table 2);
    # pb07 really runs in YADE and is killed by the runner's timeout
    bad = "pb07"
    for (name, params), coded in zip(cal.table_runs(table), design.coded):
        if name == bad:
            continue
        wd = out / "runs" / name
        wd.mkdir(parents=True)
        atomic_write_json(wd / "result.json", {"status": "done", "params": params, "wall_time_s": 1.0,
                                               "repose_angle_deg": _paper_angle_by_coded_row(spec, coded),
                                               "repose_angle_surface_deg": None, "n_seeds_in": 250})
        (wd / "key.txt").write_text(params_hash(cal.SCRIPT, params) + "\n")

    with pytest.raises(InputError) as e:
        cal.step_pb(out, fidelity="smoke", timeout=5, log=None)
    assert bad in str(e.value) and "--allow-missing" in str(e.value)
    summary = (out / "summary.md").read_text()
    assert "Failed runs (1)" in summary and f"**{bad}**: timeout" in summary and "Analysis refused" in summary
    rows = (out / "runs.csv").read_text().splitlines()
    assert len(rows) == 13 and any(r.startswith(bad + ",") and ",failed,timeout" in r for r in rows)
    step = json.loads((out / "step.json").read_text())
    assert step["refused"] and step["failed"][0][0] == bad

    rec = cal.step_pb(out, fidelity="smoke", timeout=5, allow_missing=True, log=None)
    assert rec["n_simulated"] == 1 and rec["n_analysed"] == 11 and rec["dropped"][0].startswith(bad)
    assert set(rec["significant"]) >= {"D"}
    summary = (out / "summary.md").read_text()
    assert f"**{bad}**: timeout" in summary and "Fitted without 1 failed" in summary
    assert (out / "pareto.png").exists() and (out / "anova_all_factors.csv").exists()


# ---------------------------------------------------------------------------------------------- (3) paper paths

def test_paper_source_chain_simulates_nothing_and_reproduces_paper1(tmp_path):
    # no timing assertion: the machine is shared (its speed is a benchmark figure, not a test)
    rec = cal.calibration(tmp_path, source="paper", log=None)
    assert rec["n_simulated"] == 0 and rec["error"] is None
    for step, s in rec["steps"].items():
        assert (tmp_path / step / "summary.md").exists() and (tmp_path / step / "step.json").exists()
    pb = json.loads((tmp_path / "pb" / "step.json").read_text())
    assert pb["significant"] == ["D", "H", "F"] and pb["chosen"] == ["D", "H", "F"]
    sa = json.loads((tmp_path / "steepest" / "step.json").read_text())
    assert sa["best"]["label"] == "paper03"
    assert sa["bbd_levels"] == {"D": [0.36, 0.48, 0.6], "H": [0.032, 0.048, 0.064], "F": [0.45, 0.5, 0.55]}
    op = json.loads((tmp_path / "optimize" / "step.json").read_text())
    assert op["predicted_deg"] == pytest.approx(25.25, abs=1e-4) and op["target_reached"]
    assert op["optimum_search"]["n_converged"] >= 1 and op["target_miss_deg"] <= 1e-6
    for s, (lo, hi) in {"D": (0.36, 0.6), "H": (0.032, 0.064), "F": (0.45, 0.55)}.items():
        assert lo <= op["optimum"][s] <= hi
    assert op["region"]["n_points"] > 0 and (tmp_path / "optimize" / "optimum_contour_DH.png").exists()
    v = json.loads((tmp_path / "validate" / "step.json").read_text())
    assert v["mean_deg"] == pytest.approx(25.39, abs=0.005) and v["error_pct"] == pytest.approx(0.55, abs=0.01)
    assert "25.39" in (tmp_path / "calibration" / "summary.md").read_text()


@pytest.mark.parametrize("step", cal.STEPS)
def test_each_step_from_the_paper_via_the_cli(tmp_path, step, capsys):
    # with --source paper no step needs the one before it
    rc = cal.main([step, "--source", "paper", "--out", str(tmp_path / step)])
    assert rc == 0
    assert (tmp_path / step / "summary.md").exists()
    assert f"{step}: done in" in capsys.readouterr().out


def test_runs_csv_source_reanalyses_a_step(tmp_path):
    """SOURCE=path/to/runs.csv: the paper's Table 5 as a user's run table, with one failed run."""
    spec = load_factor_file(ROOT / "designs" / "bbd_paper1.toml")
    lines = ["description,mus_seed_seed,mur_seed_wall,e_seed_wall,repose_angle_deg,status,reason"]
    for i, (d, h, f, y, _) in enumerate(P.TABLE5_BBD):
        st, why, yy = ("failed", "jammed", "") if i == 4 else ("done", "", y)
        lines.append(f"r{i + 1:02d},{d},{h},{f},{yy},{st},{why}")
    src = tmp_path / "mine.csv"
    src.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError) as e:
        cal.step_bbd(tmp_path / "bbd", source=str(src), log=None)
    assert "r05" in str(e.value)
    assert "**r05**: jammed" in (tmp_path / "bbd" / "summary.md").read_text()
    rec = cal.step_bbd(tmp_path / "bbd", source=str(src), allow_missing=True, log=None)
    assert rec["n_analysed"] == 14
    op = cal.step_optimize(tmp_path / "optimize", source=str(src), allow_missing=True,
                           factors=str(spec.path), log=None)
    assert op["n_analysed"] == 14 and op["target_reached"]


# ---------------------------------------------------------------------------------------------- pieces

def test_auto_path_from_the_papers_screening_goes_up_and_brackets_the_target():
    spec = load_factor_file(ROOT / "designs" / "pb_paper1.toml")
    pb = {"chosen": ["D", "H", "F"], "mean_response": float(np.mean(P.TABLE2_REPOSE_DEG)),
          "effects": {s: float(P.num(P.TABLE3_ANOVA[s]["effect"])) for s in ("D", "H", "F")},
          "factors": {f.symbol: {"name": f.name, "parameter": f.parameter, "low": f.low, "high": f.high}
                      for f in spec.real_factors}}
    ap = cal.auto_path(pb)
    assert ap["ascent"] and ap["lead"] == "D"
    assert ap["start"] == pytest.approx([0.30, 0.02, 0.50])
    step = np.array(ap["step"])
    assert step[0] > 0 and step[1] > 0 and step[2] < 0          # F down: its effect is negative
    # H and F move in proportion to their effects (coded)
    h = np.array([0.06, 0.004, 0.1])
    assert (step / h)[1] / (step / h)[0] == pytest.approx(1.27 / 3.71, rel=1e-3)
    # the first-order model reaches the target 1.5 steps out
    assert ap["s_star"] / ap["delta_coded"] == pytest.approx(1.5, rel=1e-6)


def test_extend_and_bbd_levels():
    assert screening._extend([20.0, 22.0, 23.5, 24.6], 4, 8)            # still climbing, not crossed
    assert not screening._extend([20.0, 22.0, 25.4, 26.5], 4, 8)        # crossed
    assert not screening._extend([20.0, 22.0, 23.5, 24.6], 8, 8)        # no more room
    c, h = screening._clip_box(["mus_seed_seed", "e_seed_wall"], [0.02, 0.9], [0.05, 0.1])
    assert c[0] - h[0] >= 0 and c[1] + h[1] <= 0.95


def test_set_cannot_fix_a_factor(tmp_path):
    spec = load_factor_file(ROOT / "designs" / "steepest_paper1.toml")
    with pytest.raises(InputError, match="set.mus_seed_seed"):
        cal.write_table(tmp_path, spec, doe.build_design(spec).actual, "smoke", 1, {"mus_seed_seed": 0.4})


# ---------------------------------------------------------------------------------------------- chain logic

STAND_IN = '''#!{python}
"""Stand-in for yade (chain-logic test only): a repose angle that flattens above mus 0.36, plus noise."""
import json, random, sys
p = json.load(open(sys.argv[-1]))
mus, murw, ew = p["mus_seed_seed"], p.get("mur_seed_wall") or 0.02, p.get("e_seed_wall") or 0.5
a = 17 + 25 * min(mus - 0.2, 0.16) + 10 * max(mus - 0.36, 0) + 60 * (murw - 0.02) - 3 * (ew - 0.5)
a += random.Random(p["seed"]).gauss(0, 0.05)
json.dump({{"status": "done", "params": p, "repose_angle_deg": a, "repose_angle_surface_deg": a,
           "n_seeds_in": 250, "wall_time_s": 0.0, "steps": 1}}, open(p["output"], "w"))
'''


def test_simulated_chain_logic_with_a_stand_in_simulator(tmp_path, monkeypatch):
    """The sim path of every step (tables, resumable runs, path extension, BBD levels from the best run,
    optimum, fresh validation seeds) in seconds, with a stand-in for YADE; the scene itself is tested above."""
    import sys
    from seeddem.runs import runner
    fake = tmp_path / "yade"
    fake.write_text(STAND_IN.format(python=sys.executable))
    fake.chmod(0o755)
    monkeypatch.setattr(runner, "YADE", str(fake))
    root = tmp_path / "results"
    rec = cal.calibration(root, fidelity="smoke", log=None)
    pb = json.loads((root / "pb" / "step.json").read_text())
    assert pb["n_runs"] == 12 and pb["chosen"][0] == "D"
    sa = json.loads((root / "steepest" / "step.json").read_text())
    # the response flattens, so the first-order path falls short: it was extended past 4 runs
    assert sa["n_runs"] > 4 and sa["path"]["kind"] == "auto"
    assert (root / "steepest" / "runs.table").read_text().count("\nsa") == sa["n_runs"]
    k = sa["best"]["k"]
    lv = sa["bbd_levels"]["D"]
    assert lv[1] == pytest.approx(sa["start"][0] + k * sa["path_step"][0])
    spec = load_factor_file(root / "bbd" / "factors.toml")
    assert spec.factor("D").low == pytest.approx(lv[0]) and spec.factor("D").high == pytest.approx(lv[2])
    val = cal.table_runs(root / "validate" / "runs.table")
    seeds_before = {p["seed"] for s in ("pb", "steepest", "bbd") for _, p in cal.table_runs(root / s / "runs.table")}
    assert len(val) == 3 and not {p["seed"] for _, p in val} & seeds_before
    op = json.loads((root / "optimize" / "step.json").read_text())
    assert all(val[0][1][op["factors"][s]["parameter"]] == op["optimum_reported"][s] for s in op["symbols"])
    assert rec["n_simulated"] == rec["n_runs"] == 12 + sa["n_runs"] + 15 + 3
    again = cal.calibration(root, fidelity="smoke", log=None)          # resumable: nothing to simulate
    assert again["n_simulated"] == 0 and again["optimum"] == rec["optimum"]


def test_optimize_step_with_no_converged_start_is_not_an_optimum(tmp_path, monkeypatch):
    """(issue 27) If every optimiser start fails, the step reports an approximate point, never 'the optimum',
    and the validation that follows says so."""
    from scipy import optimize as so
    from seeddem import stats
    real = so.minimize

    def failing(fun, x0, *a, method=None, **kw):
        r = real(fun, x0, *a, method=method, **kw)
        if method in ("SLSQP", "trust-constr"):
            r.success, r.message = False, "Iteration limit reached (forced by the test)"
        return r
    monkeypatch.setattr(scipy.optimize, "minimize", failing)
    op = cal.step_optimize(tmp_path / "optimize", source="paper", log=None)
    assert op["target_reached"] is False and 0 < op["target_miss_deg"] <= 0.02 * cal.TOL
    assert op["optimum_search"]["n_converged"] == 0 and "no start converged" in op["optimum_search"]["method"]
    text = (tmp_path / "optimize" / "summary.md").read_text()
    assert "**Optimum**" not in text and "not an optimum" in text
    assert "Approximate point" in (tmp_path / "optimize" / "optimum.md").read_text()


def test_pb_from_a_run_table_reads_the_factor_file_beside_it(tmp_path):
    """(issue 25) `make pb SOURCE=my.csv` takes the factors.toml next to the CSV, as --factors' help says."""
    import shutil
    spec = load_factor_file(ROOT / "designs" / "pb_paper1.toml")
    own = tmp_path / "factors.toml"
    shutil.copy(ROOT / "designs" / "pb_paper1.toml", own)
    own.write_text(own.read_text().replace('name = "', 'name = "mine_', 1))
    cols = [f.column for f in spec.factors]
    lines = ["description," + ",".join(cols) + ",repose_angle_deg,status,reason"]
    for i, (row, y) in enumerate(zip(P.TABLE2_PB_DESIGN, P.TABLE2_REPOSE_DEG)):
        vals = [(f.high if c > 0 else f.low) if f not in spec.dummies else float(c) for f, c in zip(spec.factors, row)]
        lines.append(f"pb{i + 1:02d}," + ",".join(str(v) for v in vals) + f",{y},done,")
    src = tmp_path / "runs.csv"
    src.write_text("\n".join(lines) + "\n")
    rec = cal.step_pb(tmp_path / "pb", source=str(src), log=None)
    assert Path(rec["factor_file"]).resolve() == own.resolve()
    assert rec["significant"] == ["D", "H", "F"]            # paper 1's Table 3, from its own Table 2


def test_cli_reports_an_optimiser_failure_with_exit_3(tmp_path, monkeypatch, capsys):
    from seeddem import stats
    from seeddem.errors import OptimiserFailure

    def never(*a, **k):
        raise OptimiserFailure("rsm_optimum (goal 'min')", ["ABNORMAL_TERMINATION_IN_LNSRCH"])
    monkeypatch.setattr(stats, "rsm_optimum", never)
    assert cal.main(["optimize", "--source", "paper", "--out", str(tmp_path / "o")]) == 3
    assert "no start converged" in capsys.readouterr().err
