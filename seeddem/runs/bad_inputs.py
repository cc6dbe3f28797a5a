"""The catalogue of bad inputs and the message each gives (tests/test_validation.py, the troubleshooting table of docs/guides/runs.md).

    python -m seeddem.runs.bad_inputs            # print the markdown table (from the real messages)
    python -m seeddem.runs.bad_inputs --readme docs/guides/runs.md   # rewrite the table between its markers

Every case builds its input (in a temporary directory where a file is needed), runs the real check of
``seeddem.runs.validation`` on it and must raise :class:`seeddem.errors.InputError`; ``expect`` is a part of
the message the test requires.
"""
import argparse
import json
import re
import sys
import tempfile
from pathlib import Path

from seeddem import PROJECT_ROOT
from seeddem.runs import validation as V
from seeddem.errors import InputError

BEGIN, END = "<!-- bad-inputs:begin (python -m seeddem.runs.bad_inputs --readme docs/guides/runs.md) -->", "<!-- bad-inputs:end -->"

_FACTOR_HEAD = """schema = "seeddem.factors/1"
[experiment]
name = "t"
design = "plackett_burman"
scene = "cylinder_lift"
[response]
columns = ["repose_angle_deg"]
"""


def _factor(symbol, parameter, low, high):
    return f'[[factors]]\nsymbol = "{symbol}"\nname = "{parameter}"\nparameter = "{parameter}"\nlow = {low}\nhigh = {high}\n'


def _factors_file(d, body):
    p = d / "design.toml"
    p.write_text(_FACTOR_HEAD + body)
    return p


def _template(d, **change):
    t = json.loads((PROJECT_ROOT / "geometry" / "templates" / "paper1_fit4.json").read_text())
    for k, v in change.items():
        if v is None:
            t.pop(k, None)
        else:
            t[k] = v
    p = d / "seed.json"
    p.write_text(json.dumps(t))
    return p


def _table(d, text):
    p = d / "runs.table"
    p.write_text(text)
    return p


DROP = "drop_pile"
LIFT = "cylinder_lift"

# (id, what the user did, the input as shown in the guide, check(tmpdir), expected part of the message)
CASES = [
    ("unknown_param", "misspelt parameter name", '`{"mus_seed_sed": 0.5}` (drop_pile)',
     lambda d: V.check_params(DROP, {"mus_seed_sed": 0.5}), "did you mean 'mus_seed_seed'"),
    ("unknown_scene", "misspelt scene", "scene `cylinder_lif`",
     lambda d: V.check_scene("cylinder_lif"), "did you mean 'cylinder_lift'"),
    ("restitution_above_1", "restitution above 1", '`{"e_seed_seed": 1.2}`',
     lambda d: V.check_params(DROP, {"e_seed_seed": 1.2}), "(0, 1]"),
    ("restitution_zero", "restitution 0 (no rebound is not a restitution)", '`{"e_seed_wall": 0}`',
     lambda d: V.check_params(DROP, {"e_seed_wall": 0}), "(0, 1]"),
    ("negative_friction", "negative static friction", '`{"mus_seed_seed": -0.2}`',
     lambda d: V.check_params(DROP, {"mus_seed_seed": -0.2}), "[0, 2]"),
    ("negative_rolling", "negative rolling friction", '`{"mur_seed_wall": -0.01}`',
     lambda d: V.check_params(DROP, {"mur_seed_wall": -0.01}), "[0, 1]"),
    ("negative_modulus", "negative shear modulus", '`{"shear_modulus_seed": -3.75e8}`',
     lambda d: V.check_params(DROP, {"shear_modulus_seed": -3.75e8}), "[100000.0, 100000000000.0]"),
    ("modulus_mpa", "modulus in MPa where Pa is expected", '`{"shear_modulus_seed": 375}`',
     lambda d: V.check_params(DROP, {"shear_modulus_seed": 375}), "multiplied by 1e6"),
    ("poisson_half", "Poisson ratio 0.5 (incompressible)", '`{"poisson_seed": 0.5}`',
     lambda d: V.check_params(DROP, {"poisson_seed": 0.5}), "[0, 0.5)"),
    ("non_integer_count", "fractional seed count", '`{"n_seeds": 250.5}` (cylinder_lift)',
     lambda d: V.check_params(LIFT, {"n_seeds": 250.5}), "an integer"),
    ("unknown_tier", "unknown fidelity tier", '`{"fidelity": "smok"}`',
     lambda d: V.check_params(DROP, {"fidelity": "smok"}), "one of 'smoke', 'quick', 'full_cone', 'paper'"),
    ("unknown_law", "unknown contact law", '`{"law": "hertz"}`',
     lambda d: V.check_params(DROP, {"law": "hertz"}), "one of 'hertz_mindlin', 'linear'"),
    ("string_number", "a number given as a string", '`{"mus_seed_seed": "0.5"}`',
     lambda d: V.check_params(DROP, {"mus_seed_seed": "0.5"}), "must be a number"),
    ("param_file_json", "parameter file that is not JSON", "`params.json` = `{mus_seed_seed: 0.5}`",
     lambda d: (d.joinpath("params.json").write_text("{mus_seed_seed: 0.5}"),
                V.check_param_file(d / "params.json", DROP)), "is not valid JSON"),
    ("factor_unknown_param", "factor file: misspelt parameter", 'factor `parameter = "mus_seed_sed"`',
     lambda d: V.check_factor_file(_factors_file(d, _factor("D", "mus_seed_sed", 0.2, 0.6))),
     "did you mean 'mus_seed_seed'"),
    ("factor_level_range", "factor file: restitution level above 1", '`e_seed_wall`: low 0.4, high 1.3',
     lambda d: V.check_factor_file(_factors_file(d, _factor("F", "e_seed_wall", 0.4, 1.3))), "(0, 1]"),
    ("factor_mpa", "factor file: modulus levels in MPa (paper 1's Table 1 prints 300 / 450 MPa)",
     '`shear_modulus_seed`: low 300, high 450',
     lambda d: V.check_factor_file(_factors_file(d, _factor("B", "shear_modulus_seed", 300, 450))), "MPa"),
    ("factor_low_high", "factor file: low not below high", '`mus_seed_seed`: low 0.6, high 0.2',
     lambda d: V.check_factor_file(_factors_file(d, _factor("D", "mus_seed_seed", 0.6, 0.2))), "must be < high"),
    ("factor_fixed_unknown", "factor file: misspelt [fixed] parameter", '`[fixed] wall_materail = "steel"`',
     lambda d: V.check_factor_file(_factors_file(d, '[fixed]\nwall_materail = "steel"\n'
                                                 + _factor("D", "mus_seed_seed", 0.2, 0.6))),
     "did you mean 'wall_material'"),
    ("table_short_line", "design table: a line with a value missing", "`description seed mus_seed_seed` / `r1 1`",
     lambda d: V.check_design_table(_table(d, "description seed mus_seed_seed\nr1 1 0.3\nr2 2\n"), DROP),
     "data line 2 has 2 values"),
    ("table_duplicate_run", "design table: the same run twice under two names", "`r1 1 0.3` / `r2 1 0.3`",
     lambda d: V.check_design_table(_table(d, "description seed mus_seed_seed\nr1 1 0.3\nr2 1 0.3\n"), DROP),
     "duplicates run 'r1'"),
    ("duplicate_names", "study: two runs with one name", "runs `a`, `a`",
     lambda d: V.check_runs("drop_pile.py", [("a", {"seed": 1}), ("a", {"seed": 2})]), "duplicated run names"),
    ("template_no_spheres", "clump template without spheres", "template with `spheres` removed",
     lambda d: V.check_template(_template(d, spheres=None)), "missing field"),
    ("template_negative_radius", "clump template with a negative radius", "`spheres: [[0, 0, 0, -0.001]]`",
     lambda d: V.check_template(_template(d, spheres=[[0, 0, 0, -0.001]])), "radii must be > 0"),
    ("template_missing", "clump template file that does not exist", "`geometry/templates/paper1_fit5.json`",
     lambda d: V.check_template("geometry/templates/paper1_fit5.json"), "cannot read"),
    ("observations_kind", "observation data of an unknown kind", "`--obs-kind repose_angel`",
     lambda d: (d.joinpath("obs.csv").write_text("x\n1\n"), V.check_observations(d / "obs.csv", "repose_angel")),
     "observations.kind"),
]


def message(case):
    """The InputError text the case gives (raises AssertionError if it gives none)."""
    _, _, _, fn, _ = case
    with tempfile.TemporaryDirectory() as td:
        try:
            fn(Path(td))
        except InputError as e:
            return str(e).replace(str(Path(td).resolve()), "<dir>").replace(td, "<dir>").replace(
                str(PROJECT_ROOT) + "/", "")
    raise AssertionError(f"{case[0]}: no InputError")


def markdown_table():
    lines = ["| # | bad input | given | message |", "|---|---|---|---|"]
    for i, case in enumerate(CASES, 1):
        msg = message(case).replace("|", "\\|")
        lines.append(f"| {i} | {case[1]} | {case[2]} | `{msg}` |")
    return "\n".join(lines)


def update_readme(path):
    path = Path(path)
    text = path.read_text()
    block = f"{BEGIN}\n{markdown_table()}\n{END}"
    if BEGIN in text and END in text:
        new = re.sub(re.escape(BEGIN) + ".*?" + re.escape(END), lambda m: block, text, flags=re.S)
    else:
        raise SystemExit(f"{path}: no {BEGIN} ... {END} markers")
    from seeddem.io import atomic_write_text
    atomic_write_text(path, new)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m seeddem.runs.bad_inputs")
    ap.add_argument("--readme", default=None)
    a = ap.parse_args(argv)
    if a.readme:
        update_readme(a.readme)
    else:
        print(markdown_table())
    return 0


if __name__ == "__main__":
    sys.exit(main())
