"""What the calibration steps share: the target, the step files (run tables, runs.csv, step.json) and summaries."""
import csv
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from seeddem import PROJECT_ROOT
from seeddem.stats import doe
from seeddem.papers import study as study_paper
from seeddem.reports import tables
from seeddem.papers import paperdata as P
from seeddem.errors import InputError
from seeddem.stats.factors import load_factor_file
from seeddem.io import atomic_write_json, atomic_write_text
from seeddem.runs.study import run_study


SCRIPT = "cylinder_lift.py"
DESIGNS = PROJECT_ROOT / "designs"
TARGET = float(P.PHYSICAL_REPOSE_MEAN_DEG)
TOL = float(P.PHYSICAL_REPOSE_SD_DEG)
RESPONSE = "repose_angle_deg"
STEPS = ("pb", "steepest", "bbd", "optimize", "validate")
PREV = {"steepest": "pb", "bbd": "steepest", "optimize": "bbd", "validate": "optimize"}
TITLES = {"pb": "Plackett-Burman screening", "steepest": "steepest-ascent path", "bbd": "Box-Behnken test",
          "optimize": "optimum and target region", "validate": "validation", "calibration": "calibration chain"}
#: first fill seed of each step (run i gets base + i - 1), so every step - and validation - has fresh fills
SEED_BASE = {"pb": 1001, "steepest": 2001, "bbd": 3001, "validate": 4001}
#: per-run wall-clock limit by tier (s); the CPU is shared, so generous
TIMEOUT_S = {"smoke": 1800.0, "quick": 4 * 3600.0, "paper": None}
#: where a steepest-ascent path must stay (inside the scene's accepted ranges, away from degenerate ends)
PHYS_BOUNDS = {
    "poisson_seed": (0.05, 0.49), "shear_modulus_seed": (1e6, 1e10),
    "e_seed_seed": (0.05, 0.95), "e_seed_wall": (0.05, 0.95),
    "mus_seed_seed": (0.0, 1.5), "mus_seed_wall": (0.0, 1.5),
    "mur_seed_seed": (0.0, 0.5), "mur_seed_wall": (0.0, 0.5),
}
SA_STEPS, SA_MAX_STEPS = 4, 8
#: lead-factor step of the auto path, coded units of the screening box: not below 1 (the Box-Behnken box must
#: span well above the fill-to-fill noise), not above 2 (the paper's D step = the full screening range)
DELTA_MIN, DELTA_MAX = 1.0, 2.0
N_VALIDATION = 3
RESULT_COLUMNS = ("repose_angle_deg", "repose_angle_surface_deg", "n_seeds_in", "wall_time_s", "status", "reason")


def _log(log, text):
    if log:
        print(text, file=log, flush=True)


def _toml_value(v):
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if not math.isfinite(v):
            raise InputError("value", f"must be finite, got {v!r}")
        return repr(doe._clean(v))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise InputError("value", f"cannot write {type(v).__name__} to TOML")


def write_factor_file(path, doc, comment):
    """Write a factor file (the subset of TOML seeddem.stats.factors uses) and read it back through the validator."""
    lines = [f"# {line}" for line in comment.splitlines()] + ['schema = "seeddem.factors/1"']
    for section in ("experiment", "response", "fixed"):
        lines += ["", f"[{section}]"] + [f"{k} = {_toml_value(v)}" for k, v in doc.get(section, {}).items()]
    for f in doc["factors"]:
        lines += ["", "[[factors]]"] + [f"{k} = {_toml_value(v)}" for k, v in f.items()]
    atomic_write_text(path, "\n".join(lines) + "\n")
    return load_factor_file(path)


def read_step(prev_dir, step):
    f = Path(prev_dir) / "step.json"
    if not f.exists():
        raise InputError("prev", f"{f} not found: run `make {step}` first (or give --source paper / --prev DIR)")
    rec = json.loads(f.read_text())
    if rec.get("step") != step:
        raise InputError("prev", f"{f} is the output of step {rec.get('step')!r}, expected {step!r}")
    return rec


def _jsonable(obj):
    return json.loads(json.dumps(obj, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)),
                      parse_constant=lambda c: None)


def write_step(out, rec):
    atomic_write_json(Path(out) / "step.json", _jsonable(rec))


def write_table(out, spec, design_rows, fidelity, seed_base, overrides=None, labels=None, fixed=None):
    """The yade-batch run table ``out/runs.table`` and its CSV ``out/design.csv``: description, seed, factor
    columns, the factor file's [fixed] parameters, ``--set`` overrides and the tier."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    fx = dict(spec.fixed if fixed is None else fixed)
    varied = {f.parameter for f in spec.real_factors}
    for k in overrides or {}:
        if k in varied:
            raise InputError(f"set.{k}", f"is a factor of the {spec.name} design; it cannot also be fixed")
        if k in ("seed", "description", "output", "fidelity"):
            raise InputError(f"set.{k}", "is set per run by the step (use --fidelity for the tier)")
    fx.update(overrides or {})
    fx["fidelity"] = fidelity
    comment = (f"seeddem calibration run table: experiment {spec.name}, design {spec.design}, tier {fidelity}\n"
               "SI units; description = run name; the other values are Python literals (yade-batch eval()s them)\n"
               "run it (results land in ./results/cylinder_lift/<description>.json):\n"
               f"  yade-batch -j1 --job-threads 1 --plot-update 0 --log @.log runs.table "
               f"{PROJECT_ROOT / 'yade_scripts' / SCRIPT}")
    with tempfile.TemporaryDirectory(dir=out, prefix=".table.") as td:
        txt, csvp = doe.write_run_table(Path(td) / "runs.table", design_rows, spec, fx, seed_base, labels, comment)
        os.replace(csvp, out / "design.csv")
        os.replace(txt, out / "runs.table")
    return out / "runs.table"


def table_runs(table_path):
    """(name, params) of every line of a run table, exactly as yade-batch would pass them to the scene."""
    return [(r["description"], dict(r)) for r in doe.read_run_table(table_path)]


def run_table(table_path, study_dir, jobs=1, timeout=None, run_overrides=None, log=sys.stderr):
    """Run every line of a run table through run_study (resumable). Returns (results, n_simulated)."""
    runs = table_runs(table_path)
    for name, extra in (run_overrides or {}).items():
        hit = [p for n, p in runs if n == name]
        if not hit:
            raise InputError("run_overrides", f"no run named {name!r} in {table_path}")
        hit[0].update(extra)
    study_dir = Path(study_dir)
    t0 = time.time()
    results = run_study(SCRIPT, runs, study_dir, jobs=jobs, timeout=timeout, log=log)
    _pile_pictures(results)
    return results, sum(_simulated_since(r, t0) for r in results.values())


def _simulated_since(r, t0):
    """Did this call simulate run ``r``? A failed run was attempted now (failures are never reused); a done
    one was simulated when its result file is newer than ``t0`` and not copied from another study's run."""
    if not r.ok:
        return True
    try:
        fresh = (Path(r.workdir) / "result.json").stat().st_mtime >= t0
    except OSError:
        return False
    return fresh and "reused_from" not in r.result


def _pile_pictures(results):
    from seeddem.angle.measure import plot_pile, read_pile_csv
    for r in results.values():
        if not r.ok or not r.result.get("pile_csv"):
            continue
        res = Path(r.workdir) / "result.json"
        png = Path(r.workdir) / "angle_image.png"
        if png.exists() and png.stat().st_mtime >= res.stat().st_mtime:
            continue
        try:
            plot_pile(read_pile_csv(r.result["pile_csv"]), r.result, r.workdir)
        except (InputError, OSError, ValueError, KeyError):
            pass                               # a picture is a convenience, never a reason to fail a step


def write_runs_csv(out, results):
    """``out/runs.csv``: the rows of ``design.csv`` plus the result columns (blank response when failed)."""
    out = Path(out)
    with open(out / "design.csv", newline="") as fh:
        reader = csv.DictReader(fh)
        header = list(reader.fieldnames)
        rows = list(reader)
    head = header + [c for c in RESULT_COLUMNS if c not in header]
    lines = []
    for row in rows:
        r = results[row["description"]]
        res = r.result or {}
        extra = {"repose_angle_deg": res.get("repose_angle_deg"),
                 "repose_angle_surface_deg": res.get("repose_angle_surface_deg"),
                 "n_seeds_in": res.get("n_seeds_in"), "wall_time_s": round(float(r.wall_time_s or 0.0), 1),
                 "status": r.status, "reason": r.reason}
        lines.append([row.get(c, "") if c in row else extra[c] for c in head])
    atomic_write_text(out / "runs.csv", tables.csv_text(head, lines))
    return out / "runs.csv"


def _failed(results):
    return [(n, r.reason) for n, r in results.items() if not r.ok]


def _failed_from_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    out = []
    for i, r in enumerate(rows):
        st = (r.get("status") or "done").strip()
        if st != "done" or not (r.get(RESPONSE) or "").strip():
            out.append((r.get("description") or f"row{i + 2}", r.get("reason") or f"status {st!r}"))
    return out


def _analysis_body(summary_path):
    """The bullet lines and file list of study_paper's summary.md (its title dropped)."""
    text = Path(summary_path).read_text().splitlines()
    return [line for line in text[1:]]


def write_summary(out, step, rec, lines, analysis=None, refused=None, files=None):
    tier = f"tier `{rec['fidelity']}`" if rec.get("fidelity") else "no simulation"
    head = [f"# {step}: {TITLES[step]} ({tier}, source `{rec.get('source')}`)", ""]
    if rec.get("n_runs") is not None:
        head.append(f"- runs: {rec['n_runs']} ({rec['n_runs'] - len(rec.get('failed', []))} done, "
                    f"{len(rec.get('failed', []))} failed); simulated this time: {rec.get('n_simulated', 0)}, "
                    f"the rest reused; step wall time {rec.get('wall_time_s', 0):.0f} s")
    head += [f"- {s}" for s in lines]
    if rec.get("failed"):
        head += ["", f"## Failed runs ({len(rec['failed'])})", ""]
        head += [f"- **{n}**: {why}" for n, why in rec["failed"]]
    if refused:
        head += ["", f"**Analysis refused:** {refused}", "",
                 "Re-run the step (the failed runs are tried again, the others are reused) or pass "
                 "`--allow-missing` (`make ... ALLOW_MISSING=1`) to fit without them."]
    if analysis:
        head += ["", "## Analysis (seeddem.papers.study)", ""] + analysis
    if files:
        head += ["", "Files: " + ", ".join(files)]
    return atomic_write_text(Path(out) / "summary.md", "\n".join(head) + "\n")


def _analyse(experiment, out, source, factors, allow_missing, rec, lines):
    """study_paper.run with the refusal recorded in summary.md before it propagates."""
    try:
        path = study_paper.run(experiment, out, source, factors, allow_missing)
    except InputError as e:
        rec["refused"] = str(e)
        write_step(out, rec)
        write_summary(out, rec["step"], rec, lines, refused=str(e))
        raise
    return _analysis_body(path)


def _factors_for_csv(csv_path, default, factors=None):
    if factors:
        return Path(factors)
    own = Path(csv_path).parent / "factors.toml"
    return own if own.exists() else DESIGNS / default


def _load_data(experiment, spec, source, allow_missing):
    if source == "paper":
        return study_paper.paper_runs(experiment, spec)
    return study_paper.load_runs_csv(source, spec, allow_missing)


def parse_set(items):
    """CLI `--set name=value` items -> {name: value} (Python literals where they parse, else strings)."""
    import ast
    out = {}
    for it in items or []:
        if "=" not in it:
            raise InputError("set", f"must be name=value, got {it!r}")
        k, v = it.split("=", 1)
        try:
            out[k.strip()] = ast.literal_eval(v.strip())
        except (ValueError, SyntaxError):
            out[k.strip()] = v.strip()
    return out
