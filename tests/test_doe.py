"""Designs, factor files, run tables and the study_paper entry point (user tables, failed runs)."""
import ast
import csv
import math
import sys

import numpy as np
import pyDOE2
import pytest

from seeddem import PROJECT_ROOT
from seeddem import YADE_SCRIPTS
from seeddem.stats import doe
from seeddem.papers import study as study_paper
from seeddem.papers import paperdata as P
from seeddem.errors import InputError
from seeddem.stats.factors import load_factor_file, parse_factor_spec

DESIGNS = PROJECT_ROOT / "designs"


# ---------------------------------------------------------------------------------------------- designs

@pytest.mark.parametrize("n_runs", sorted(doe.PB_GENERATORS))
def test_plackett_burman_balanced_and_orthogonal(n_runs):
    x = doe.plackett_burman(n_runs - 1, n_runs)
    assert x.shape == (n_runs, n_runs - 1)
    assert doe.is_balanced(x) and doe.is_orthogonal(x)
    assert np.array_equal(x[0], doe.pb_generator(n_runs)) and np.all(x[-1] == -1)


def test_pb12_is_the_papers_table2_but_not_any_design():
    x = doe.plackett_burman(11)
    assert doe.same_runs(x, P.TABLE2_PB_DESIGN)
    assert not doe.same_runs(-x, P.TABLE2_PB_DESIGN)             # the fold-over is a different run set
    assert not doe.same_runs(pyDOE2.pbdesign(11), P.TABLE2_PB_DESIGN)  # a valid PB, other runs
    assert doe.is_orthogonal(pyDOE2.pbdesign(11))


def test_orthogonality_checks_can_fail():
    x = doe.plackett_burman(11).astype(float)
    x[0, 0] *= -1
    assert not doe.is_balanced(x) and not doe.is_orthogonal(x)


def test_box_behnken_structure():
    x = doe.box_behnken(3, 3)
    assert x.shape == (15, 3)
    assert np.sum(np.all(x == 0, axis=1)) == 3
    assert doe.is_balanced(x)
    lin_int = np.column_stack([x, x[:, 0] * x[:, 1], x[:, 0] * x[:, 2], x[:, 1] * x[:, 2]])
    assert doe.is_orthogonal(lin_int)                        # linear and interaction columns
    assert np.all(np.sum(np.abs(x), axis=1)[:12] == 2)       # edge mid-points: one factor at 0
    with pytest.raises(InputError):
        doe.box_behnken(2)


def test_l4_full_factorial_sweep():
    l4 = doe.orthogonal_l4()
    c = 2 * l4 - 3
    assert doe.is_balanced(c) and doe.is_orthogonal(c)
    ff = doe.full_factorial([2, 3])
    assert ff.shape == (6, 2) and len({tuple(r) for r in ff}) == 6
    assert doe.sweep([1, 2, 3]).shape == (3, 1)
    with pytest.raises(InputError):
        doe.full_factorial([2, 1])


def test_steepest_path_from_effects_is_proportional():
    b = np.array([3.71, 1.27, -0.84])
    c, h = np.array([0.3, 0.02, 0.5]), np.array([0.06, 0.004, 0.1])
    path, step = doe.steepest_ascent_path(b, c, h, lead_step=0.12, n_steps=4)
    assert np.allclose(path[0], c) and np.allclose(step[0], 0.12)
    assert np.allclose((step / h) / (step[0] / h[0]), b / b[0])      # coded moves proportional to b
    assert step[2] < 0
    down, _ = doe.steepest_ascent_path(b, c, h, 0.12, 3, maximise=False)
    assert down[1, 0] < c[0]


def test_design_files_build():
    expect = {"pb_paper1": (12, 11), "steepest_paper1": (4, 3), "bbd_paper1": (15, 3), "metering_l4": (4, 3),
              "metering_supplementary": (6, 2), "metering_speed": (7, 1)}
    for name, shape in expect.items():
        spec = load_factor_file(DESIGNS / f"{name}.toml")
        d = doe.build_design(spec)
        assert d.actual.shape == shape and len(d.labels) == shape[0]
    pb = load_factor_file(DESIGNS / "pb_paper1.toml")
    assert pb.factor("B").low == 3e8 and pb.factor("B").high == 4.5e8 and pb.factor("B").unit == "Pa"
    assert [f.symbol for f in pb.dummies] == ["J", "K", "L"]
    assert doe.same_runs(doe.build_design(pb).coded, P.TABLE2_PB_DESIGN)
    sa = doe.build_design(load_factor_file(DESIGNS / "steepest_paper1.toml"))
    assert np.allclose(sa.actual, [r[:3] for r in P.TABLE4_STEEPEST])
    bbd = load_factor_file(DESIGNS / "bbd_paper1.toml")
    assert doe.same_runs(doe.build_design(bbd).actual, [r[:3] for r in P.TABLE5_BBD])
    l4 = doe.build_design(load_factor_file(DESIGNS / "metering_l4.toml"))
    assert np.allclose(l4.actual, [[24.25, 2e-3, 16], [24.25, 3e-3, 20], [55.67, 2e-3, 20], [55.67, 3e-3, 16]])
    sup = doe.build_design(load_factor_file(DESIGNS / "metering_supplementary.toml"))
    assert {tuple(r) for r in sup.actual} == {(z, s) for z in (16, 20) for s in P.P2_TABLE9_SPEED_RPM}
    assert len(load_factor_file(DESIGNS / "metering_speed.toml").factors[0].levels) >= 6


def test_repose_design_runs_are_valid_scene_parameters():
    """Every run of the paper-1 designs passes the cylinder_lift scene's own parameter check."""
    sys.path.insert(0, str(YADE_SCRIPTS))
    import scene_params          # in-repo: an import error must fail the test, never skip it
    for name in ("pb_paper1", "steepest_paper1", "bbd_paper1"):
        spec = load_factor_file(DESIGNS / f"{name}.toml")
        assert spec.scene in scene_params.SCENES
        cols, rows = doe.run_rows(doe.build_design(spec).actual, spec)
        dummy = {f.column for f in spec.dummies}
        for r in rows:
            params = {c: v for c, v in zip(cols, r) if c not in dummy}
            scene_params.validate(spec.scene, params)


# ---------------------------------------------------------------------------------------------- factor files

BASE = {
    "experiment": {"name": "t", "design": "plackett_burman"},
    "response": {"columns": ["y"]},
    "factors": [{"symbol": "A", "name": "a", "parameter": "pa", "low": 0.1, "high": 0.2},
                {"symbol": "B", "name": "b", "parameter": "pb", "low": 1, "high": 2},
                {"symbol": "J", "name": "dummy", "dummy": True}],
}


def _with(path, value):
    import copy
    d = copy.deepcopy(BASE)
    node = d
    for k in path[:-1]:
        node = node[k]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return d


@pytest.mark.parametrize("path,value,field", [
    (("factors", 0, "low"), KeyError, "factors.A.low"),
    (("factors", 0, "high"), KeyError, "factors.A.high"),
    (("factors", 0, "low"), 0.3, "factors.A.low"),                 # low >= high
    (("factors", 0, "low"), 0.2, "factors.A.low"),                 # low == high
    (("factors", 0, "kind"), "categorical", "factors.A.kind"),
    (("experiment", "design"), "taguchi", "experiment.design"),
    (("factors", 1, "symbol"), "A", "factors.A.symbol"),           # duplicate symbol
    (("factors", 1, "parameter"), "pa", "factors.B.parameter"),    # duplicate parameter
    (("factors", 0, "lowe"), 1, "factors[0].lowe"),                # unknown key (typo)
    (("factors", 2, "parameter"), "px", "factors.J.parameter"),    # dummy sets no parameter
    (("factors", 0, "low"), "0.1", "factors.A.low"),               # string, not a number
    (("factors", 0, "parameter"), "bad name", "factors.A.parameter"),
    (("response",), KeyError, "response"),
    (("response", "columns"), [], "response.columns"),
    (("response", "goal"), "maximise", "response.goal"),
    (("response", "goal"), "target", "response.target"),
    (("fixed",), {"pa": 1.0}, "fixed.pa"),                         # fixed and varied
    (("experiment", "center_points"), 3, "experiment.center_points"),
    (("factors", 0, "scale"), "sqrt", "factors.A.scale"),
    (("factors", 0, "scale"), "log", "factors.A.scale"),           # log only in adaptive designs
])
def test_factor_file_errors_name_the_field(path, value, field):
    with pytest.raises(InputError) as exc:
        parse_factor_spec(_with(path, value))
    assert exc.value.field == field
    assert str(exc.value).startswith(field + ":")


def test_factor_file_design_specific_errors():
    d = _with(("experiment", "design"), "steepest_ascent")
    d["factors"] = d["factors"][:2]
    with pytest.raises(InputError) as exc:
        parse_factor_spec(d)
    assert exc.value.field == "factors.A.start"
    d = _with(("experiment", "design"), "sweep")
    d["factors"] = d["factors"][:1]
    with pytest.raises(InputError) as exc:
        parse_factor_spec(d)
    assert exc.value.field == "factors.A.levels"
    d = _with(("experiment", "design"), "box_behnken")
    with pytest.raises(InputError) as exc:
        parse_factor_spec(d)
    assert exc.value.field == "factors.J.kind"                      # dummies only in PB
    d = _with(("factors", 1, "kind"), "integer")
    d["factors"][1]["low"] = 1.5
    with pytest.raises(InputError) as exc:
        parse_factor_spec(d)
    assert exc.value.field == "factors.B.low"
    with pytest.raises(InputError) as exc:
        load_factor_file(PROJECT_ROOT / "designs" / "no_such_file.toml")
    assert exc.value.field == "factors_file"


def test_factor_coding():
    spec = parse_factor_spec(BASE)
    a = spec.factor("A")
    assert a.to_coded(0.1) == pytest.approx(-1) and a.to_coded(0.2) == pytest.approx(1)
    assert a.to_actual(0.0) == pytest.approx(0.15)
    assert spec.columns == ("pa", "pb", "dummy_J") and spec.label_prefix == "pb"


def test_log_scale_factor_of_an_adaptive_design():
    d = _with(("experiment", "design"), "adaptive")
    d["factors"] = [dict(d["factors"][0], low=0.2, high=0.8, scale="log")]
    a = parse_factor_spec(d).factor("A")
    assert a.to_actual([-1, 0, 1]) == pytest.approx([0.2, 0.4, 0.8])        # the centre is the geometric mean
    assert a.to_actual(0.5) == pytest.approx(0.4 * 2 ** 0.5)
    assert a.to_coded(a.to_actual(0.3)) == pytest.approx(0.3)
    d["factors"][0]["low"] = 0.0
    with pytest.raises(InputError) as exc:
        parse_factor_spec(d)
    assert exc.value.field == "factors.A.low" and "> 0" in str(exc.value)


# ---------------------------------------------------------------------------------------------- run tables

def test_run_table_round_trip(tmp_path):
    spec = load_factor_file(DESIGNS / "pb_paper1.toml")
    d = doe.build_design(spec)
    txt, csv_path = doe.write_run_table(tmp_path / "pb.txt", d.actual, spec, spec.fixed, seeds=100)
    lines = [ln for ln in txt.read_text().splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    head = lines[0].split()
    assert head[:2] == ["description", "seed"] and "dummy_J" not in head
    assert "mus_seed_seed" in head and "wall_material" in head
    for ln in lines[1:]:
        cells = ln.split()
        assert len(cells) == len(head)
        for h, c in zip(head, cells):
            if h != "description":
                ast.literal_eval(c)                                   # a Python literal
                eval(c, dict(math.__dict__))                          # what yade's readParamsFromTable does
    rows = doe.read_run_table(txt)
    assert [r["description"] for r in rows] == list(d.labels) == [f"pb{i:02d}" for i in range(1, 13)]
    assert [r["seed"] for r in rows] == list(range(100, 112))
    assert np.allclose([r["mus_seed_seed"] for r in rows], d.actual[:, spec.symbols.index("D")])
    assert all(r["wall_material"] == "steel" and r["shear_modulus_seed"] in (3e8, 4.5e8) for r in rows)
    assert isinstance(rows[0]["seed"], int)
    with open(csv_path) as fh:
        recs = list(csv.DictReader(fh))
    assert len(recs) == 12 and {float(r["dummy_J"]) for r in recs} == {-1.0, 1.0}
    assert doe.same_runs([[float(r[c]) for c in ("dummy_J", "dummy_K", "dummy_L")] for r in recs],
                         d.coded[:, 8:])


def test_run_table_integers_strings_and_errors(tmp_path):
    spec = load_factor_file(DESIGNS / "metering_l4.toml")
    d = doe.build_design(spec)
    txt, _ = doe.write_run_table(tmp_path / "l4.txt", d.actual, spec, {"note": "abc"}, seeds=[5, 6, 7, 8])
    rows = doe.read_run_table(txt)
    assert [r["groove_count"] for r in rows] == [16, 20, 20, 16] and isinstance(rows[0]["groove_count"], int)
    assert rows[0]["groove_radius"] == 0.002 and rows[0]["note"] == "abc"
    assert "'abc'" in txt.read_text()
    with pytest.raises(InputError) as exc:
        doe.write_run_table(tmp_path / "bad.txt", d.actual, spec, {"note": "a b"})
    assert exc.value.field == "note"
    with pytest.raises(InputError) as exc:
        doe.write_run_table(tmp_path / "bad.txt", d.actual, spec, seeds=[1, 2])
    assert exc.value.field == "seeds"
    with pytest.raises(InputError):
        doe.write_run_table(tmp_path / "bad.txt", d.actual[:, :2], spec)
    assert not (tmp_path / "bad.txt").exists()


def test_read_run_table_repeat_and_comments(tmp_path):
    p = tmp_path / "t.txt"
    p.write_text("# c\ndescription a b\nr1 1 'x'  # tail\n\nr2 = 2.5\n")
    assert doe.read_run_table(p) == [{"description": "r1", "a": 1, "b": "x"}, {"description": "r2", "a": 1, "b": 2.5}]


# ---------------------------------------------------------------------------------------------- user tables

def _user_csv(tmp_path, spec_name, y_of, status=None):
    spec = load_factor_file(DESIGNS / f"{spec_name}.toml")
    d = doe.build_design(spec)
    _, csv_path = doe.write_run_table(tmp_path / f"{spec_name}.txt", d.actual, spec, {})
    with open(csv_path) as fh:
        recs = list(csv.DictReader(fh))
    for i, r in enumerate(recs):
        r[spec.response] = repr(float(y_of(d.coded[i])))
        if status is not None:
            r["status"] = status(i)
    out = tmp_path / f"{spec_name}_results.csv"
    with open(out, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(recs[0]))
        w.writeheader()
        w.writerows(recs)
    return out, spec


def test_user_table_pb_recovers_effects(tmp_path):
    rng = np.random.default_rng(3)
    noise = dict(enumerate(rng.normal(0, 0.05, 12)))
    cnt = iter(range(12))
    src, spec = _user_csv(tmp_path, "pb_paper1", lambda c: 20 + 1.5 * c[3] - 0.4 * c[5] + noise[next(cnt)])
    summary = study_paper.run("pb", tmp_path / "out", source=str(src))
    text = summary.read_text()
    assert "D (effect +3" in text and "F (effect -0.8" in text
    assert (tmp_path / "out" / "anova_all_factors.csv").exists() and (tmp_path / "out" / "pareto.png").exists()
    assert not (tmp_path / "out" / "table3_comparison.csv").exists()    # paper checks only with --source paper


def test_failed_runs_refused_unless_allowed(tmp_path):
    noise = iter(np.random.default_rng(7).normal(0, 0.05, 15))
    src, spec = _user_csv(tmp_path, "bbd_paper1", lambda c: 25 + c[0] - 0.5 * c[0] ** 2 + 0.2 * c[1] + next(noise),
                          status=lambda i: "failed" if i in (4, 9) else "done")
    with pytest.raises(InputError) as exc:
        study_paper.run("bbd", tmp_path / "out", source=str(src))
    assert exc.value.field == "source" and "bbd05" in str(exc.value) and "bbd10" in str(exc.value)
    assert not (tmp_path / "out" / "summary.md").exists()
    assert study_paper.main(["bbd", "--out", str(tmp_path / "out"), "--source", str(src)]) == 2
    summary = study_paper.run("bbd", tmp_path / "out", source=str(src), allow_missing=True)
    text = summary.read_text()
    assert "13 runs" in text and "bbd05" in text and "failed/missing" in text


def test_missing_columns_and_blank_responses(tmp_path):
    src, spec = _user_csv(tmp_path, "metering_l4", lambda c: 1 + c[0])
    rows = list(csv.DictReader(open(src)))
    bad = tmp_path / "nocol.csv"
    with open(bad, "w", newline="") as fh:
        keep = [k for k in rows[0] if k != "groove_radius"]
        w = csv.DictWriter(fh, fieldnames=keep, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    with pytest.raises(InputError) as exc:
        study_paper.run("metering-l4", tmp_path / "o", source=str(bad))
    assert "groove_radius" in str(exc.value)
    rows[2]["metering_rate_g_s"] = ""
    blank = tmp_path / "blank.csv"
    with open(blank, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    with pytest.raises(InputError) as exc:
        study_paper.run("metering-l4", tmp_path / "o", source=str(blank))
    assert "l4_03" in str(exc.value)


@pytest.mark.parametrize("experiment", [e for e in study_paper.EXPERIMENTS if e != "bbd"])  # bbd: below
def test_paper_entry_point_writes_summary(tmp_path, experiment):
    path = study_paper.run(experiment, tmp_path)
    assert path.name == "summary.md" and path.read_text().startswith(f"# {experiment}")
    assert any(p.suffix == ".png" for p in tmp_path.iterdir())


def test_paper_bbd_summary(tmp_path):
    text = study_paper.run("bbd", tmp_path).read_text()
    assert "61 of 61 Table 6 / eq. (1) values are reproduced" in text
    assert "INCONSISTENT" in text
    for f in ("rsm_response_anova.md", "target_region_extent.csv", "contour_DH.png", "surface_DH.png",
              "equation1_check.md", "table6_comparison_reassigned.md"):
        assert (tmp_path / f).exists(), f
