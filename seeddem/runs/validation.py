"""Input validation in one place: everything a study reads is checked before anything runs.

    python -m seeddem.runs.validation params  FILE.json --scene drop_pile
    python -m seeddem.runs.validation factors designs/pb_paper1.toml [--scene cylinder_lift]
    python -m seeddem.runs.validation table   results/pb/runs.table --scene cylinder_lift
    python -m seeddem.runs.validation template geometry/templates/paper1_fit8.json
    python -m seeddem.runs.validation observations FILE [--kind KIND]
    make check-input KIND=factors FILE=designs/pb_paper1.toml [SCENE=cylinder_lift]

Each check raises :class:`seeddem.errors.InputError` (one line naming the field and the accepted range;
the CLI prints it and exits 2). It reuses the checks that exist where the data live:

* scene parameters: ``yade_scripts/scene_params.py`` (the one schema the YADE side checks too): unknown
  names with a "did you mean", types, ranges (restitution in (0, 1], friction and moduli not negative, ...),
  and unit slips (a modulus in MPa where Pa is expected gets the hint);
* factor files: ``seeddem.stats.factors`` (layout, low < high, ...) plus every factor's parameter, its levels
  (low/high/levels/path) and the [fixed] values against the scene schema;
* design (run) tables: ``seeddem.stats.doe.read_run_table`` plus every line against the schema, and duplicates;
* clump templates: ``yade_scripts/seedclumps.load_template`` (fields, finite positive radii, density);
* observation data (measured seed-machine data, written by the gap diagnosis): a hook,
  :func:`register_observation_check` (kind -> function(path) raising InputError), and the entry point
  :func:`check_observations`;
* a study's runs (:func:`check_runs`): names, parameters, duplicated names and duplicated runs (the same
  scene, parameters and seed under two names would be one simulation counted twice).
"""
import argparse
import difflib
import json
import sys
from pathlib import Path

from seeddem import PROJECT_ROOT
from seeddem import YADE_SCRIPTS
from seeddem.errors import InputError
from seeddem.runs.runner import scene_params, validate_params

if str(YADE_SCRIPTS) not in sys.path:
    sys.path.insert(0, str(YADE_SCRIPTS))


def _suggest(name, options):
    close = difflib.get_close_matches(str(name), list(options), n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


def check_scene(scene):
    """The scene name (a script stem in scene_params.SCENES)."""
    scene = Path(str(scene)).stem
    if scene not in scene_params.SCENES:
        raise InputError("scene", f"unknown scene {scene!r}{_suggest(scene, scene_params.SCENES)}; "
                         f"known: {', '.join(sorted(scene_params.SCENES))}")
    return scene


def check_params(scene, params, where=""):
    """Full validated parameter dict of ``scene``; InputError names ``where`` + the field."""
    check_scene(scene)
    if not isinstance(params, dict):
        raise InputError(where or "params", f"must be a table of parameter = value, got {type(params).__name__}")
    try:
        return validate_params(scene + ".py", params)
    except InputError as e:
        if where:
            raise InputError(f"{where}.{e.field}", e.message) from None
        raise


def check_param_file(path, scene):
    """A parameter JSON file (``make lift PARAMS=...``, ``yade -x scene.py params.json``)."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise InputError("params", f"cannot read {path} ({e.strerror})") from None
    try:
        data = json.loads(text)
    except ValueError as e:
        raise InputError("params", f"{path} is not valid JSON ({e})") from None
    return check_params(scene, data)


# ---------------------------------------------------------------------------------------------- factors

def check_factor_file(path, scene=None):
    """A factor file: its layout (seeddem.stats.factors), then every parameter and level against the scene."""
    from seeddem.stats.factors import load_factor_file
    spec = load_factor_file(path)
    scene = scene or spec.scene
    if not scene:
        return spec
    scene = check_scene(scene)
    schema = scene_params.SCENES[scene]
    for f in spec.real_factors:
        fld = f"factors.{f.symbol}.parameter"
        if f.parameter not in schema:
            raise InputError(fld, f"unknown parameter {f.parameter!r} of scene {scene!r}"
                             f"{_suggest(f.parameter, schema)}")
        values = {"low": f.low, "high": f.high}
        if f.levels:
            values.update({f"levels[{i}]": v for i, v in enumerate(f.levels)})
        for what, v in values.items():
            try:
                schema[f.parameter].check(f.parameter, v)
            except scene_params.ParamError as e:
                raise InputError(f"factors.{f.symbol}.{what}", str(e).split(": ", 1)[1]) from None
    for k, v in spec.fixed.items():
        if k not in schema:
            raise InputError(f"fixed.{k}", f"unknown parameter of scene {scene!r}{_suggest(k, schema)}")
        try:
            schema[k].check(k, v)
        except scene_params.ParamError as e:
            raise InputError(f"fixed.{k}", str(e).split(": ", 1)[1]) from None
    return spec


# ---------------------------------------------------------------------------------------------- tables, runs

def check_design_table(path, scene):
    """A yade-batch run table: readable, every line a valid parameter set, no duplicated runs."""
    from seeddem.stats import doe
    rows = doe.read_run_table(path)
    runs = []
    for i, row in enumerate(rows, start=1):
        name = row.get("description") or f"line{i}"
        runs.append((str(name), dict(row)))
    checked = check_runs(scene + ".py" if not str(scene).endswith(".py") else scene, runs)
    return checked


def check_runs(script, runs, validate=True):
    """Every run of a study: [(name, script, given params, full params)]. Checks the run entries, names
    (unique, usable as directory names), parameters (unless validate=False) and duplicated parameter sets."""
    out = []
    seen = {}
    if not isinstance(runs, (list, tuple)) or not runs:
        raise InputError("runs", "must be a non-empty list of (name, params) pairs")
    for i, entry in enumerate(runs):
        if not isinstance(entry, (list, tuple)) or len(entry) not in (2, 3):
            raise InputError(f"runs[{i}]", f"must be (name, params) or (name, params, script), got {entry!r}")
        name, params = entry[0], entry[1]
        sc = Path(entry[2]) if len(entry) == 3 else Path(script)
        if not isinstance(name, str) or not name or "/" in name or name.startswith(".") or any(c.isspace() for c in name):
            raise InputError(f"runs[{i}].name", f"must be a non-empty name without '/', blanks or a leading '.', "
                             f"got {name!r}")
        if name in seen:
            raise InputError("runs", f"duplicated run names ['{name}'] (runs {seen[name]} and {i})")
        seen[name] = i
        if not isinstance(params, dict):
            raise InputError(f"runs.{name}", f"parameters must be a dict, got {type(params).__name__}")
        if validate:
            full = check_params(sc.stem, params, where=f"runs.{name}")
        else:
            full = dict(params)
        out.append((name, sc, params, full))
    # the same simulation twice (names differ, everything that determines the result equal)
    from seeddem.runs.catalogue import determining_params
    by_content = {}
    for name, sc, params, full in out:
        blob = json.dumps({"scene": sc.stem, "params": determining_params(full)}, sort_keys=True, default=str)
        if blob in by_content:
            raise InputError(f"runs.{name}", f"duplicates run {by_content[blob]!r} (same scene, parameters and "
                             "seed: it would be one simulation counted twice; give it another seed)")
        by_content[blob] = name
    return out


def check_duplicate_keys(name_keys):
    seen = {}
    for name, key in name_keys:
        if key in seen:
            raise InputError(f"runs.{name}", f"duplicates run {seen[key]!r} (same catalogue key {key})")
        seen[key] = name


# ---------------------------------------------------------------------------------------------- templates

def check_template(path):
    """A clump template JSON (yade_scripts/seedclumps.load_template: fields, radii, density, volume)."""
    import seedclumps
    p = str(path)
    try:
        return seedclumps.load_template(p)
    except seedclumps.TemplateError as e:
        msg = str(e)
        fld, _, rest = msg.partition(": ")
        raise InputError(fld or "template", rest or msg) from None


# ---------------------------------------------------------------------------------------------- observations

OBSERVATION_CHECKS = {}


def register_observation_check(kind, fn):
    """The gap diagnosis registers its checks here: ``fn(path)`` returns the parsed data or raises
    InputError naming the field. ``kind`` is the observation type (e.g. 'repose_angle', 'metering_rate')."""
    OBSERVATION_CHECKS[kind] = fn
    return fn


def _builtin_observation_checks():
    """The gap diagnosis's own format check (seeddem.gap.data.load), registered once it is importable."""
    if "gap_observations" in OBSERVATION_CHECKS:
        return
    try:
        from seeddem.gap import data as gap_data
    except Exception:                     # not there (yet) or broken: only explicitly registered checks apply
        return
    OBSERVATION_CHECKS.setdefault("gap_observations", gap_data.load)


def check_observations(path, kind=None):
    """Observation data (measured values the simulations are compared with), checked before a diagnosis.
    ``kind``: a registered check ('gap_observations': seeddem.gap.data's schema); None: the only one."""
    _builtin_observation_checks()
    path = Path(path)
    if not path.exists():
        raise InputError("observations", f"cannot read {path} (no such file)")
    if kind is None:
        if len(OBSERVATION_CHECKS) == 1:
            kind = next(iter(OBSERVATION_CHECKS))
        else:
            raise InputError("observations.kind", f"must be one of {sorted(OBSERVATION_CHECKS) or '(none registered)'}, "
                             "got nothing")
    if kind not in OBSERVATION_CHECKS:
        raise InputError("observations.kind", f"must be one of {sorted(OBSERVATION_CHECKS) or '(none registered)'}, "
                         f"got {kind!r}{_suggest(kind, OBSERVATION_CHECKS)}")
    return OBSERVATION_CHECKS[kind](path)


# ---------------------------------------------------------------------------------------------- CLI

def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m seeddem.runs.validation", description="check an input file")
    ap.add_argument("kind", choices=("params", "factors", "table", "template", "observations"))
    ap.add_argument("file")
    ap.add_argument("--scene", default=None)
    ap.add_argument("--obs-kind", default=None)
    a = ap.parse_args(argv)
    try:
        if a.kind == "params":
            if not a.scene:
                raise InputError("scene", "missing; give --scene")
            check_param_file(a.file, a.scene)
        elif a.kind == "factors":
            check_factor_file(a.file, a.scene)
        elif a.kind == "table":
            if not a.scene:
                raise InputError("scene", "missing; give --scene")
            check_design_table(a.file, a.scene)
        elif a.kind == "template":
            check_template(a.file)
        else:
            check_observations(a.file, a.obs_kind)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"{a.file}: ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
