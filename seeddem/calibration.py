"""Paper 1's calibration workflow as resumable steps: pb -> steepest -> bbd -> optimize -> validate.

    python -m seeddem.calibration pb|steepest|bbd|optimize|validate|calibration \\
        [--fidelity smoke|quick|paper] [--source sim|paper|path/to/runs.csv] [--jobs J] [--out DIR] \\
        [--allow-missing] [--path auto|paper] [--set name=value ...] [--timeout S] [--prev DIR]

Every step writes ``results/<step>/`` (``--out``): the yade-batch run table ``runs.table`` (+ ``design.csv``),
the per-run results ``runs/<run>/`` (params, YADE log, result JSON, pile CSV and pictures), ``runs.csv`` (one row
per run: factors in actual SI units, fixed parameters, ``repose_angle_deg``, ``status``, ``reason``), the
analysis tables (CSV + markdown) and plots, ``step.json`` (what the next step reads) and ``summary.md``.

* ``pb``        12-run Plackett-Burman design of ``designs/pb_paper1.toml`` (8 factors + 3 dummies), screening
                ANOVA; picks the three factors the next steps vary (the significant ones, p < 0.05, strongest
                first; topped up with the strongest insignificant ones if fewer than three are significant).
* ``steepest``  path of steepest ascent/descent towards 25.25 deg from the screening effects (``--path auto``,
                default: starts at the screening centre; lead-factor step sized so that the first-order model
                reaches the target 1.5 steps out, clipped to 1-2 coded units; 4 runs, extended by 2 up to 8
                while the response has not crossed the target), or paper 1's Table 4 path (``--path paper``).
                The other factors sit at their Table 1 mid-levels. Best run = closest to 25.25 deg.
* ``bbd``       Box-Behnken design (3 factors, 3 centre points, 15 runs); low/centre/high = the path points
                either side of the best run and the best run itself (Table 5 layout); quadratic fit of the
                repose angle and of the relative error (the paper's response), ANOVA, target region.
* ``optimize``  from the BBD fit: the optimum (predicted 25.25 deg; of all such points the one nearest the
                design centre, where the fit is best supported) and the whole target region (25.25 +- 0.49 deg).
* ``validate``  the optimum run 3 times with fresh random fills (new seeds), against 25.25 +- 0.49 deg.
* ``calibration`` the chain; each step reads the previous step's ``step.json`` from the sibling directory.

``--source paper`` analyses the paper's own table for the step instead of simulating (seconds);
``--source runs.csv`` analyses a run table of one's own (for ``optimize``: BBD runs). Runs already done with the
same parameters are not run again (``seeddem.study.run_study``), so an interrupted step resumes. A failed run
makes the analysis refuse (exit status 2, naming it) unless ``--allow-missing``; failed runs are always named
in ``summary.md``.
"""
import argparse
import csv
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from . import PROJECT_ROOT, RESULTS_DIR
from . import doe, stats, study_paper, tables
from . import paperdata as P
from .errors import InputError, OptimiserFailure
from .factors import load_factor_file
from .io import atomic_write_json, atomic_write_text
from .study import run_study
from .runner import TIERS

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


# ---------------------------------------------------------------------------------------------- files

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
    """Write a factor file (the subset of TOML seeddem.factors uses) and read it back through the validator."""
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
    from .angle_cli import plot_pile, read_pile_csv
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


# ---------------------------------------------------------------------------------------------- summaries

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
        head += ["", "## Analysis (seeddem.study_paper)", ""] + analysis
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


# ---------------------------------------------------------------------------------------------- pb

def step_pb(out, fidelity="smoke", source="sim", jobs=1, allow_missing=False, overrides=None, timeout=None,
            factors=None, run_overrides=None, log=sys.stderr, **_):
    t0 = time.time()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if source not in ("sim", "paper"):          # a run table of one's own: its factors.toml, as --factors says
        factors = _factors_for_csv(source, "pb_paper1.toml", factors)
    spec = load_factor_file(factors or DESIGNS / "pb_paper1.toml")
    rec = {"step": "pb", "fidelity": fidelity if source == "sim" else None, "source": source,
           "factor_file": str(spec.path), "overrides": dict(overrides or {})}
    lines = []
    if source == "sim":
        design = doe.build_design(spec)
        table = write_table(out, spec, design.actual, fidelity, SEED_BASE["pb"], overrides)
        _log(log, f"pb: {len(design.labels)} runs of {SCRIPT} at tier {fidelity} -> {out}")
        results, n_sim = run_table(table, out, jobs, timeout, run_overrides, log)
        data_src = write_runs_csv(out, results)
        rec.update(n_runs=len(results), n_simulated=n_sim, failed=_failed(results), runs_csv=str(data_src))
    else:
        data_src = source
        if source != "paper":
            rec.update(failed=_failed_from_csv(source), runs_csv=str(source))
    rec["wall_time_s"] = time.time() - t0
    body = _analyse("pb", out, data_src, factors, allow_missing, rec, lines)
    data = _load_data("pb", spec, data_src, allow_missing)
    y = data.responses[spec.response]
    coded = np.round(study_paper._coded(spec, data))
    names, dummies = list(spec.symbols), [f.symbol for f in spec.dummies]
    full = stats.pb_anova(coded, y, names, dummies)
    real = [f.symbol for f in spec.real_factors]
    eff = {s: full.row(s).effect for s in real}
    pval = {s: full.row(s).p for s in real}
    strength = sorted(real, key=lambda s: (pval[s] if np.isfinite(pval[s]) else 2.0, -abs(eff[s])))
    sig = [s for s in strength if np.isfinite(pval[s]) and pval[s] < full.alpha]
    chosen = sig[:3] + [s for s in strength if s not in sig][:max(0, 3 - len(sig))]
    note = ""
    if len(sig) < 3:
        note = (f"only {len(sig)} factor(s) significant at p < 0.05 ({', '.join(sig) or 'none'}); topped up with "
                f"the strongest insignificant one(s) ({', '.join(s for s in chosen if s not in sig)}) so that the "
                "Box-Behnken step has its 3 factors")
    elif len(sig) > 3:
        note = f"{len(sig)} factors significant; the 3 strongest ({', '.join(chosen)}) are carried on"
    rec.update(mean_response=float(y.mean()), effects=eff, p=pval, significant=sig, chosen=chosen, chosen_note=note,
               dropped=list(data.dropped), n_analysed=len(y),
               factors={f.symbol: {"name": f.name, "parameter": f.parameter, "unit": f.unit, "low": f.low,
                                   "high": f.high} for f in spec.real_factors},
               fixed=dict(spec.fixed))
    rec["wall_time_s"] = time.time() - t0
    lines += [f"{len(y)} runs analysed, mean repose angle {y.mean():.2f}° (range {y.min():.2f}-{y.max():.2f}°; "
              f"physical {TARGET:g} ± {TOL:g}°).",
              "Effects (deg): " + ", ".join(f"{s} {eff[s]:+.3f} (p {tables.fmt_p(pval[s])})" for s in strength) + ".",
              f"Significant (p < 0.05): {', '.join(sig) or 'none'}"
              + (" - paper 1: " + ", ".join(P.SIGNIFICANT_FACTORS) + ".") ,
              f"Carried to the steepest-ascent and Box-Behnken steps: {', '.join(chosen)}"
              + (f" ({note})." if note else ".")]
    write_step(out, rec)
    write_summary(out, "pb", rec, lines, body)
    return rec


# ---------------------------------------------------------------------------------------------- steepest

def auto_path(pb, target=TARGET, n_steps=SA_STEPS):
    """Path of steepest ascent/descent towards ``target`` from the screening effects of ``pb`` (step.json).

    Starts at the screening centre; direction = sign(target - mean) x effects of the chosen factors; the lead
    factor (largest |effect|) moves delta coded units per step, delta = clip(s*/1.5, 1, 2) where s* is the
    distance at which the first-order model reaches the target. Returns dict(symbols, start, step, delta, note).
    """
    syms = list(pb["chosen"])
    f = [pb["factors"][s] for s in syms]
    b = np.array([pb["effects"][s] / 2.0 for s in syms])          # coded first-order coefficients
    c = np.array([(v["low"] + v["high"]) / 2 for v in f])
    h = np.array([(v["high"] - v["low"]) / 2 for v in f])
    if not np.any(np.abs(b) > 0):
        raise InputError("pb", "all screening effects of the chosen factors are zero: no direction to move in")
    ybar = float(pb["mean_response"])
    up = target >= ybar
    lead = int(np.argmax(np.abs(b)))
    d = (1 if up else -1) * b / abs(b[lead])
    gain = float(np.sum(b * d))
    s_star = abs(target - ybar) / gain
    delta = float(np.clip(s_star / 1.5, DELTA_MIN, DELTA_MAX))
    points, step = doe.steepest_ascent_path(b, c, h, delta * h[lead], n_steps, lead=lead, maximise=up, start=c)
    # stay inside physical ranges: shrink the step until 3 points fit
    for _ in range(20):
        n_fit = _points_in_bounds(f, c, step, SA_MAX_STEPS)
        if n_fit >= 3:
            break
        step = step * 0.7
        delta *= 0.7
    note = (f"screening mean {ybar:.2f}° {'below' if up else 'above'} the target {target:g}°: "
            f"{'ascent' if up else 'descent'}; lead factor {syms[lead]} moves {delta:.2f} coded units "
            f"({step[lead]:+.4g}) per step; first-order model reaches the target after {s_star / delta:.2f} steps")
    return {"symbols": syms, "start": c.tolist(), "step": step.tolist(), "delta_coded": delta, "s_star": s_star,
            "lead": syms[lead], "note": note, "coef_coded": b.tolist(), "half_range": h.tolist(),
            "ascent": bool(up)}


def _points_in_bounds(factors_info, start, step, n_max):
    n = 0
    for k in range(n_max):
        x = np.asarray(start) + k * np.asarray(step)
        ok = all(PHYS_BOUNDS.get(fi["parameter"], (-np.inf, np.inf))[0] <= v <= PHYS_BOUNDS.get(
            fi["parameter"], (-np.inf, np.inf))[1] for fi, v in zip(factors_info, x))
        if not ok:
            break
        n += 1
    return n


def _steepest_doc(name, factors_info, start, step, n_steps, fixed, source):
    return {"experiment": {"name": name, "design": "steepest_ascent", "source": source, "scene": "cylinder_lift",
                           "label_prefix": "sa", "n_steps": int(n_steps)},
            "response": {"columns": [RESPONSE], "goal": "target", "target": TARGET, "tolerance": TOL},
            "fixed": dict(fixed),
            "factors": [{"symbol": s, "name": fi["name"], "parameter": fi["parameter"], "unit": fi.get("unit", "-"),
                         "start": float(a), "step": float(d)} for s, fi, a, d in zip(
                             [fi["symbol"] for fi in factors_info], factors_info, start, step)]}


def _bbd_levels(start, step, best):
    """Low/centre/high per factor: the path points best-1, best, best+1 (Table 5 layout), kept in bounds."""
    start, step = np.asarray(start, float), np.asarray(step, float)
    centre = start + best * step
    half = np.abs(step)
    return centre, half


def step_steepest(out, fidelity="smoke", source="sim", jobs=1, allow_missing=False, overrides=None,
                  timeout=None, path="auto", prev=None, factors=None, run_overrides=None, log=sys.stderr, **_):
    t0 = time.time()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rec = {"step": "steepest", "fidelity": fidelity if source == "sim" else None, "source": source,
           "overrides": dict(overrides or {})}
    lines = []
    if source == "sim":
        if path == "paper":
            spec = load_factor_file(DESIGNS / "steepest_paper1.toml")
            info = [{"symbol": f.symbol, "name": f.name, "parameter": f.parameter, "unit": f.unit}
                    for f in spec.real_factors]
            start = [f.start for f in spec.real_factors]
            step = [f.step for f in spec.real_factors]
            fixed = dict(spec.fixed)
            factor_file = DESIGNS / "steepest_paper1.toml"
            rec["path"] = {"kind": "paper", "note": "paper 1's Table 4 path, by hand: start (0.24, 0.016, 0.40), "
                           "steps (0.12, 0.016, 0.05)"}
            max_steps = spec.n_steps
        elif path == "auto":
            pb = read_step(prev or out.parent / "pb", "pb")
            ap = auto_path(pb)
            info = [dict(pb["factors"][s], symbol=s) for s in ap["symbols"]]
            start, step = ap["start"], ap["step"]
            # the factors not on the path at their screening mid-levels (Table 1), plus the screening [fixed]
            fixed = dict(pb["fixed"])
            fixed.update({v["parameter"]: doe._clean((v["low"] + v["high"]) / 2)
                          for s, v in pb["factors"].items() if s not in ap["symbols"]})
            factor_file = out / "factors.toml"
            rec["path"] = dict(ap, kind="auto", pb_source=pb["source"], pb_fidelity=pb.get("fidelity"))
            max_steps = min(SA_MAX_STEPS, _points_in_bounds(info, start, step, SA_MAX_STEPS))
            if pb.get("fidelity") not in (None, fidelity):
                lines.append(f"NOTE: the screening step ran at tier {pb['fidelity']!r}, this one at {fidelity!r}.")
        else:
            raise InputError("path", f"must be 'auto' or 'paper', got {path!r}")
        n = min(SA_STEPS, max_steps)
        n_sim_total = 0
        while True:
            if path == "auto":
                spec = write_factor_file(factor_file, _steepest_doc("steepest_sim", info, start, step, n, fixed,
                                                                    "seeddem.calibration auto path"),
                                         "Steepest-ascent path from the simulated screening (seeddem.calibration)")
            else:
                spec = load_factor_file(factor_file)
            design = doe.build_design(spec)
            table = write_table(out, spec, design.actual[:n], fidelity, SEED_BASE["steepest"], overrides,
                                labels=design.labels[:n])
            _log(log, f"steepest: {n} runs along {', '.join(f['symbol'] for f in info)} at tier {fidelity} -> {out}")
            results, n_sim = run_table(table, out, jobs, timeout, run_overrides, log)
            n_sim_total += n_sim
            ys = [r.result[RESPONSE] if r.ok else None for r in results.values()]
            if path == "paper" or not _extend(ys, n, max_steps):
                break
            _log(log, "steepest: the response has not crossed the target yet - two more steps")
            n = min(n + 2, max_steps)
        data_src = write_runs_csv(out, results)
        rec.update(n_runs=len(results), n_simulated=n_sim_total, failed=_failed(results), runs_csv=str(data_src),
                   factor_file=str(factor_file))
    elif source == "paper":
        spec = load_factor_file(DESIGNS / "steepest_paper1.toml")
        factor_file = spec.path
        fixed = dict(spec.fixed)
        info = [{"symbol": f.symbol, "name": f.name, "parameter": f.parameter, "unit": f.unit}
                for f in spec.real_factors]
        start, step = [f.start for f in spec.real_factors], [f.step for f in spec.real_factors]
        data_src = "paper"
        rec.update(factor_file=str(factor_file), path={"kind": "paper"})
    else:
        factor_file = _factors_for_csv(source, "steepest_paper1.toml", factors)
        spec = load_factor_file(factor_file)
        fixed = dict(spec.fixed)
        info = [{"symbol": f.symbol, "name": f.name, "parameter": f.parameter, "unit": f.unit}
                for f in spec.real_factors]
        start, step = [f.start for f in spec.real_factors], [f.step for f in spec.real_factors]
        data_src = source
        rec.update(factor_file=str(factor_file), failed=_failed_from_csv(source), runs_csv=str(source),
                   path={"kind": "csv"})
    rec["wall_time_s"] = time.time() - t0
    body = _analyse("steepest", out, data_src, str(factor_file), allow_missing, rec, lines)
    data = _load_data("steepest", spec, data_src, allow_missing)
    y = data.responses[RESPONSE]
    real = [j for j, f in enumerate(spec.factors) if not f.dummy]
    x = data.x[:, real]
    # position of each analysed run on the path: k = (x - start) / step, read off the factor that moves most
    # relative to its size
    st, sp = np.asarray(start, float), np.asarray(step, float)
    lead = int(np.argmax(np.abs(sp) / (np.abs(st) + np.abs(sp))))
    ks = np.rint((x[:, lead] - st[lead]) / sp[lead]).astype(int)
    i_best = int(np.argmin(np.abs(y - TARGET)))
    best_k = int(ks[i_best])
    centre, half = _bbd_levels(st, sp, best_k)
    centre, half = _clip_box([f["parameter"] for f in info], centre, half)
    levels = {f["symbol"]: [float(doe._clean(c - hh)), float(doe._clean(c)), float(doe._clean(c + hh))]
              for f, c, hh in zip(info, centre, half)}
    rec.update(symbols=[f["symbol"] for f in info], factors={f["symbol"]: f for f in info}, start=st.tolist(),
               path_step=sp.tolist(), fixed=fixed, labels=list(data.labels), k=ks.tolist(), x=x.tolist(), y=y.tolist(),
               best={"label": data.labels[i_best], "k": best_k, "x": x[i_best].tolist(), "y": float(y[i_best]),
                     "rel_error_pct": float(stats.relative_error_pct(y[i_best], TARGET))},
               bbd_levels=levels, dropped=list(data.dropped))
    rec["wall_time_s"] = time.time() - t0
    if rec.get("path", {}).get("note"):
        lines.append("Path: " + rec["path"]["note"] + ".")
    lines += [f"Path runs: " + "; ".join(f"{lab} ({', '.join(f'{s}={v:.4g}' for s, v in zip(rec['symbols'], xx))}) "
                                         f"{yy:.2f}°" for lab, xx, yy in zip(data.labels, x, y)) + ".",
              f"Best run (closest to {TARGET:g}°): {data.labels[i_best]}, {y[i_best]:.2f}° "
              f"({rec['best']['rel_error_pct']:.2f} % off)"
              + (" - it is the last point of the path: the Box-Behnken box extends one step past it."
                 if best_k == int(ks.max()) else "")
              + (" - it is the first point of the path: the Box-Behnken box extends one step before it."
                 if best_k == int(ks.min()) and best_k == 0 else ""),
              "Box-Behnken levels (low / centre / high = path points either side of the best run): "
              + "; ".join(f"{s} {lv[0]:.4g} / {lv[1]:.4g} / {lv[2]:.4g}" for s, lv in levels.items()) + "."]
    write_step(out, rec)
    write_summary(out, "steepest", rec, lines, body)
    return rec


def _extend(ys, n, max_steps):
    """More path steps needed? - the last done point is the best so far and still on the start's side."""
    done = [(k, v) for k, v in enumerate(ys) if v is not None]
    if n >= max_steps or len(done) < 2:
        return False
    k_best = min(done, key=lambda kv: abs(kv[1] - TARGET))[0]
    first, last = done[0][1], done[-1][1]
    return k_best == done[-1][0] and np.sign(first - TARGET) == np.sign(last - TARGET)


def _clip_box(params, centre, half):
    centre, half = np.array(centre, float), np.array(half, float)
    for j, p in enumerate(params):
        lo, hi = PHYS_BOUNDS.get(p, (-np.inf, np.inf))
        centre[j] = min(max(centre[j], lo + 1e-6), hi - 1e-6)
        half[j] = min(half[j], centre[j] - lo, hi - centre[j])
        if not half[j] > 0:
            raise InputError("bbd_levels", f"{p}: no room for a box around {centre[j]:g} inside {lo:g}-{hi:g}")
    return centre, half


# ---------------------------------------------------------------------------------------------- bbd

def _bbd_doc(sa, levels):
    return {"experiment": {"name": "bbd_sim", "design": "box_behnken", "source": "seeddem.calibration (Table 5 "
                           "layout: levels from the steepest-ascent runs around the best one)",
                           "scene": "cylinder_lift", "label_prefix": "bbd", "center_points": 3},
            "response": {"columns": [RESPONSE], "goal": "target", "target": TARGET, "tolerance": TOL},
            "fixed": dict(sa["fixed"]),
            "factors": [{"symbol": s, "name": sa["factors"][s]["name"], "parameter": sa["factors"][s]["parameter"],
                         "unit": sa["factors"][s].get("unit", "-"), "low": levels[s][0], "high": levels[s][2]}
                        for s in sa["symbols"]]}


def step_bbd(out, fidelity="smoke", source="sim", jobs=1, allow_missing=False, overrides=None, timeout=None,
             prev=None, factors=None, run_overrides=None, log=sys.stderr, **_):
    t0 = time.time()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rec = {"step": "bbd", "fidelity": fidelity if source == "sim" else None, "source": source,
           "overrides": dict(overrides or {})}
    lines = []
    if source == "sim":
        sa = read_step(prev or out.parent / "steepest", "steepest")
        factor_file = out / "factors.toml"
        spec = write_factor_file(factor_file, _bbd_doc(sa, sa["bbd_levels"]),
                                 "Box-Behnken test around the best steepest-ascent run (seeddem.calibration)")
        design = doe.build_design(spec)
        table = write_table(out, spec, design.actual, fidelity, SEED_BASE["bbd"], overrides)
        _log(log, f"bbd: {len(design.labels)} runs at tier {fidelity} -> {out}")
        results, n_sim = run_table(table, out, jobs, timeout, run_overrides, log)
        data_src = write_runs_csv(out, results)
        rec.update(n_runs=len(results), n_simulated=n_sim, failed=_failed(results), runs_csv=str(data_src),
                   steepest_source=sa["source"], steepest_best=sa["best"])
        if sa.get("fidelity") not in (None, fidelity):
            lines.append(f"NOTE: the steepest-ascent step ran at tier {sa['fidelity']!r}, this one at {fidelity!r}.")
    elif source == "paper":
        factor_file = DESIGNS / "bbd_paper1.toml"
        data_src = "paper"
    else:
        factor_file = _factors_for_csv(source, "bbd_paper1.toml", factors)
        data_src = source
        rec.update(failed=_failed_from_csv(source), runs_csv=str(source))
    spec = load_factor_file(factor_file)
    rec.update(factor_file=str(factor_file), data=data_src if data_src == "paper" else str(data_src),
               fixed=dict(spec.fixed))
    rec["wall_time_s"] = time.time() - t0
    body = _analyse("bbd", out, str(data_src), str(factor_file), allow_missing, rec, lines)
    data = _load_data("bbd", spec, str(data_src), allow_missing)
    y = data.responses[RESPONSE]
    fit = study_paper._rsm_fit_for(spec, data, y)
    an = stats.anova_table(fit)
    rec.update(symbols=[f.symbol for f in spec.real_factors], dropped=list(data.dropped), n_analysed=len(y),
               r2=an.stats["R²"], adj_r2=an.stats["Adjusted R²"], pred_r2=an.stats["Predicted R²"],
               coef_actual=dict(zip(fit.names, fit.coef_actual.tolist())))
    rec["wall_time_s"] = time.time() - t0
    lines += [f"{len(y)} runs analysed: repose angle {y.min():.2f}-{y.max():.2f}° "
              f"(target {TARGET:g} ± {TOL:g}°), box " + ", ".join(
                  f"{f.symbol} {f.low:.4g}-{f.high:.4g}" for f in spec.real_factors) + ".",
              f"Quadratic model of the angle: R² {an.stats['R²']:.3f}, adjusted {an.stats['Adjusted R²']:.3f}, "
              f"predicted {an.stats['Predicted R²']:.3f}; significant terms: " + (", ".join(
                  r.source for r in an.rows if r.source not in ("Model", "Residual", "Lack of Fit", "Pure Error",
                                                                "Cor Total") and np.isfinite(r.p) and r.p < 0.05)
                  or "none") + ".",
              "Next: `make optimize` (optimum and target region from this fit)."]
    write_step(out, rec)
    write_summary(out, "bbd", rec, lines, body)
    return rec


# ---------------------------------------------------------------------------------------------- optimize

def optimum_near_centre(fit, bounds, target, tol):
    """The optimum of paper 1's step: the point predicting ``target`` nearest the design centre
    (:func:`seeddem.stats.optimum_nearest_centre`, started from the grid points within 0.02 tol of it)."""
    return stats.optimum_nearest_centre(fit, bounds, target, 0.02 * tol)


def _prediction_se(fit, x):
    """Standard error of the fitted mean and of a new observation at actual point x."""
    m = stats.model_matrix(fit.to_coded(np.atleast_2d(x)), fit.terms)
    xtx_inv = np.linalg.inv(stats.model_matrix(fit.x_coded, fit.terms).T @ stats.model_matrix(fit.x_coded, fit.terms))
    h = float(m[0] @ xtx_inv @ m[0])
    return math.sqrt(fit.mse * h), math.sqrt(fit.mse * (1 + h))


def _contours_through(out, fit, bounds, x_opt, target, tol, points, symbols, response="repose angle (deg)"):
    import itertools
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from .io import atomic_savefig
    paths = []
    b = np.asarray(bounds, float)
    k = len(symbols)
    for i, j in itertools.combinations(range(k), 2):
        gi, gj = np.linspace(*b[i], 70), np.linspace(*b[j], 70)
        A, B = np.meshgrid(gi, gj, indexing="xy")
        pts = np.tile(np.asarray(x_opt, float), (A.size, 1))
        pts[:, i], pts[:, j] = A.ravel(), B.ravel()
        Z = fit.predict(pts).reshape(A.shape)
        fig, ax = plt.subplots(figsize=(5.2, 4.4))
        cs = ax.contourf(A, B, Z, levels=16, cmap="viridis")
        fig.colorbar(cs, ax=ax, label=response)
        if Z.min() <= target + tol and Z.max() >= target - tol:
            ax.contourf(A, B, Z, levels=[target - tol, target + tol], colors="none", hatches=["//"])
            lv = [v for v in (target - tol, target + tol) if Z.min() <= v <= Z.max()]
            if lv:
                ax.contour(A, B, Z, levels=lv, colors="r", linestyles="--", linewidths=1)
        if Z.min() <= target <= Z.max():
            ax.contour(A, B, Z, levels=[target], colors="r", linewidths=2)
        ax.plot(points[:, i], points[:, j], "k.", ms=5, label="BBD runs")
        ax.plot([x_opt[i]], [x_opt[j]], marker="*", color="r", mec="k", ms=15, ls="", label="optimum")
        others = [f"{symbols[m]} = {x_opt[m]:.4g}" for m in range(k) if m not in (i, j)]
        ax.set_xlabel(symbols[i])
        ax.set_ylabel(symbols[j])
        ax.set_title(f"{response}; red: {target:g}°, hatched: ± {tol:g}°"
                     + (f"\nslice through the optimum ({', '.join(others)})" if others else ""), fontsize=8)
        ax.legend(fontsize=7, loc="best")
        p = out / f"optimum_contour_{symbols[i]}{symbols[j]}.png"
        atomic_savefig(fig, p, dpi=120, bbox_inches="tight")
        plt.close(fig)
        paths.append(p)
    return paths


def _region_plot(out, region, bounds, x_opt, symbols):
    import itertools
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from .io import atomic_savefig
    pairs = list(itertools.combinations(range(len(symbols)), 2))
    fig, axes = plt.subplots(1, len(pairs), figsize=(4.2 * len(pairs), 3.8), squeeze=False)
    pts = region.points
    for ax, (i, j) in zip(axes[0], pairs):
        others = [m for m in range(len(symbols)) if m not in (i, j)]
        if pts.shape[0]:
            sc = ax.scatter(pts[:, i], pts[:, j], c=pts[:, others[0]] if others else "tab:blue", s=4, cmap="plasma")
            if others:
                fig.colorbar(sc, ax=ax, label=symbols[others[0]])
        ax.plot([x_opt[i]], [x_opt[j]], marker="*", color="r", mec="k", ms=14, ls="")
        ax.set_xlim(*bounds[i])
        ax.set_ylim(*bounds[j])
        ax.set_xlabel(symbols[i])
        ax.set_ylabel(symbols[j])
    fig.suptitle(f"Target region: predicted angle {region.target:g} ± {region.tol:g}° ({len(pts)} grid points, "
                 f"{100 * region.fraction_of_box:.1f}% of the box); star = optimum", fontsize=9)
    p = out / "target_region.png"
    atomic_savefig(fig, p, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return p


def step_optimize(out, source="sim", allow_missing=False, prev=None, factors=None, log=sys.stderr, **_):
    t0 = time.time()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rec = {"step": "optimize", "source": source, "fidelity": None}
    if source == "sim":                      # the previous step's fit
        bb = read_step(prev or out.parent / "bbd", "bbd")
        factor_file, data_src = bb["factor_file"], bb["data"]
        rec.update(fidelity=bb.get("fidelity"), bbd_source=bb["source"])
    elif source == "paper":
        factor_file, data_src = DESIGNS / "bbd_paper1.toml", "paper"
    else:
        factor_file, data_src = _factors_for_csv(source, "bbd_paper1.toml", factors), source
    spec = load_factor_file(factor_file)
    data = _load_data("bbd", spec, str(data_src), allow_missing)
    y = data.responses[RESPONSE]
    fit = study_paper._rsm_fit_for(spec, data, y)
    an = stats.anova_table(fit)
    bounds = spec.bounds()
    syms = [f.symbol for f in spec.real_factors]
    found = optimum_near_centre(fit, bounds, TARGET, TOL)
    x_opt, y_opt, reached = found.x, found.predicted, found.reached
    if reached:
        what = "Optimum"
    elif found.starts:
        what = f"Approximate point (no optimiser start converged; misses the target by {found.miss:.3g}°)"
    else:
        what = f"Closest point to the target (the box never reaches it; misses by {found.miss:.3g}°)"
    se_mean, se_new = _prediction_se(fit, x_opt)
    region = stats.target_region(fit, bounds, TARGET, TOL)
    study_paper._write_region(out, spec, region)
    rel = stats.relative_error_pct(y, TARGET)
    rel_fit = study_paper._rsm_fit_for(spec, data, rel)
    x_rel, phi_rel = stats.rsm_optimum(rel_fit, bounds, "min")
    y_at_rel = float(fit.predict(x_rel[None, :])[0])
    # the calibrated values, rounded as a paper would report them (4 significant digits)
    x_rep = np.array([float(f"{v:.4g}") for v in x_opt])
    params = dict(spec.fixed)
    params.update({f.parameter: float(v) for f, v in zip(spec.real_factors, x_rep)})
    rows = [[f.symbol, f.name, f.parameter, float(v), float(r), f.low, f.high]
            for f, v, r in zip(spec.real_factors, x_opt, x_rep)]
    tables.write_table(out / "optimum", ("Symbol", "Factor", "Scene parameter", "Optimum", "Reported (4 s.f.)",
                                         "Box low", "Box high"), rows,
                       f"{what}: predicted repose angle {y_opt:.3f}° (target {TARGET:g}°), nearest the design centre",
                       formats={3: lambda v: f"{v:.6g}", 4: lambda v: f"{v:.4g}"})
    _contours_through(out, fit, bounds, x_opt, TARGET, TOL, fit.x_actual, syms)
    _region_plot(out, region, bounds, x_opt, syms)
    tables.write_rsm_report(out / "rsm_response", fit, an, RESPONSE, RESPONSE)
    paper_cmp = []
    if set(syms) == set(P.OPTIMUM):
        opt_p = np.array([P.OPTIMUM[s] for s in syms])
        inside = bool(np.all((opt_p >= bounds[:, 0] - 1e-12) & (opt_p <= bounds[:, 1] + 1e-12)))
        paper_cmp = [f"Paper 1's optimum D={P.OPTIMUM['D']:g}, H={P.OPTIMUM['H']:g}, F={P.OPTIMUM['F']:g}: this "
                     f"fit predicts {fit.predict(opt_p[None, :])[0]:.2f}° there"
                     + ("." if inside else " (outside this box: an extrapolation).")]
    rec.update(factor_file=str(factor_file), data=str(data_src), symbols=syms,
               optimum={s: float(v) for s, v in zip(syms, x_opt)},
               optimum_reported={s: float(v) for s, v in zip(syms, x_rep)},
               predicted_deg=float(y_opt), predicted_se_mean=se_mean, predicted_se_new=se_new, target_reached=reached,
               target_miss_deg=float(found.miss), optimum_search=found.record(),
               parameters=params, factors={f.symbol: {"name": f.name, "parameter": f.parameter, "low": f.low,
                                                      "high": f.high} for f in spec.real_factors},
               region={"n_points": int(len(region.points)), "fraction_of_box": region.fraction_of_box,
                       "extent": {s: list(map(float, e)) for s, e in zip(syms, region.extent)},
                       "statement": region.statement()},
               relerr_minimum={"x": dict(zip(syms, map(float, x_rel))), "phi_pct": float(phi_rel),
                               "angle_deg": y_at_rel},
               r2=an.stats["R²"], n_analysed=len(y), dropped=list(data.dropped))
    rec["wall_time_s"] = time.time() - t0
    lines = [f"Fit of the repose angle on {len(y)} Box-Behnken runs ({data.source}): R² {an.stats['R²']:.3f}, "
             f"adjusted {an.stats['Adjusted R²']:.3f}, residual sd {math.sqrt(fit.mse):.3f}°.",
             ("**Optimum** (predicts the target; of all such points the one nearest the design centre; "
              f"{found.method}, start {found.start + 1} of {len(found.starts)}): " if reached
              else f"**{what}**, not an optimum: ")
             + ", ".join(f"{f.symbol} ({f.parameter}) = {v:.4g}" for f, v in zip(spec.real_factors, x_opt))
             + f" -> predicted {y_opt:.2f}° (s.e. of the mean {se_mean:.2f}°, of one new run {se_new:.2f}°).",
             f"Target region {TARGET:g} ± {TOL:g}°: " + region.statement(),
             "The paper's way (minimum of the quadratic fit of the relative error φ): φ = "
             f"{phi_rel:.3g} % at " + ", ".join(f"{s} = {v:.4g}" for s, v in zip(syms, x_rel))
             + f"; the angle model predicts {y_at_rel:.2f}° there.",
             *paper_cmp,
             "Validation parameters (optimum rounded to 4 significant digits, the others as in the Box-Behnken "
             "step): `" + json.dumps(params, sort_keys=True) + "`."]
    if data.dropped:
        lines.insert(0, f"Fitted without {len(data.dropped)} failed run(s): {', '.join(data.dropped)}.")
    files = sorted(p.name for p in out.iterdir() if p.suffix in (".md", ".csv", ".png") and p.name != "summary.md")
    write_step(out, rec)
    write_summary(out, "optimize", rec, lines, files=files)
    return rec


# ---------------------------------------------------------------------------------------------- validate

def _validation_plot(out, angles, labels, pred=None, pred_se=None, physical=P.PHYSICAL_REPOSE_TRIALS_DEG):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from .io import atomic_savefig
    fig, ax = plt.subplots(figsize=(6.0, 3.8))
    ax.axhspan(TARGET - TOL, TARGET + TOL, color="0.85", label=f"physical {TARGET:g} ± {TOL:g}°")
    ax.axhline(TARGET, color="k", lw=1)
    ax.plot(np.zeros(len(physical)), physical, "kx", label="physical trials")
    a = np.asarray(angles, float)
    ax.plot(np.ones(len(a)), a, "o", color="tab:blue", label="simulated runs")
    for v, lab in zip(a, labels):
        ax.annotate(lab, (1, v), xytext=(5, 0), textcoords="offset points", fontsize=7)
    if len(a):
        ax.errorbar([1.3], [a.mean()], yerr=[a.std(ddof=1) if len(a) > 1 else 0], fmt="s", color="tab:blue",
                    capsize=4, label="simulated mean ± sd")
    if pred is not None:
        ax.errorbar([2], [pred], yerr=[pred_se or 0], fmt="D", color="tab:red", capsize=4,
                    label="model prediction ± s.e.(new run)")
    ax.set_xticks([0, 1, 2], ["physical", "validation", "BBD model"])
    ax.set_xlim(-0.5, 2.6)
    ax.set_ylabel("repose angle (deg)")
    ax.legend(fontsize=7, loc="best")
    p = out / "validation.png"
    atomic_savefig(fig, p, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return p


def step_validate(out, fidelity="smoke", source="sim", jobs=1, allow_missing=False, overrides=None, timeout=None,
                  prev=None, run_overrides=None, n_runs=N_VALIDATION, log=sys.stderr, **_):
    from scipy import stats as sps
    t0 = time.time()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rec = {"step": "validate", "fidelity": fidelity if source == "sim" else None, "source": source,
           "overrides": dict(overrides or {})}
    lines, pred, pred_se = [], None, None
    if source == "sim":
        op = read_step(prev or out.parent / "optimize", "optimize")
        syms = op["symbols"]
        doc = {"experiment": {"name": "validation", "design": "box_behnken", "scene": "cylinder_lift",
                              "label_prefix": "val", "center_points": 1},
               "response": {"columns": [RESPONSE], "goal": "target", "target": TARGET, "tolerance": TOL},
               "fixed": {k: v for k, v in op["parameters"].items()
                         if k not in [op["factors"][s]["parameter"] for s in syms]},
               "factors": [{"symbol": s, "name": op["factors"][s]["name"], "parameter": op["factors"][s]["parameter"],
                            "low": op["factors"][s]["low"], "high": op["factors"][s]["high"]} for s in syms]}
        spec = write_factor_file(out / "factors.toml", doc, "Validation runs at the optimum (seeddem.calibration); "
                                 "low/high = the Box-Behnken box, for reference only")
        x = np.array([[op["parameters"][op["factors"][s]["parameter"]] for s in syms]] * n_runs)
        table = write_table(out, spec, x, fidelity, SEED_BASE["validate"], overrides)
        _log(log, f"validate: {n_runs} fresh fills at the optimum, tier {fidelity} -> {out}")
        results, n_sim = run_table(table, out, jobs, timeout, run_overrides, log)
        runs_csv = write_runs_csv(out, results)
        failed = _failed(results)
        done = [(n, r.result[RESPONSE]) for n, r in results.items() if r.ok]
        pred, pred_se = op["predicted_deg"], op["predicted_se_new"]
        rec.update(n_runs=len(results), n_simulated=n_sim, failed=failed, runs_csv=str(runs_csv),
                   parameters=op["parameters"], optimum_source=op["source"])
        if not op.get("target_reached", True):
            lines.append(f"NOTE: these parameters are not an optimum: the optimize step's point misses the target by "
                         f"{op.get('target_miss_deg', float('nan')):.3g}° ({op.get('optimum_search', {}).get('method')}).")
            rec["optimum_approximate"] = True
        if op.get("fidelity") not in (None, fidelity):
            lines.append(f"NOTE: the optimum comes from tier {op['fidelity']!r} runs, these run at {fidelity!r}.")
    elif source == "paper":
        done = [(f"paper{i + 1}", v) for i, v in enumerate(P.VALIDATION_REPOSE_DEG)]
        failed = []
        rec["parameters"] = {"mus_seed_seed": P.OPTIMUM["D"], "mur_seed_wall": P.OPTIMUM["H"],
                             "e_seed_wall": P.OPTIMUM["F"]}
    else:
        with open(source, newline="") as fh:
            rows = list(csv.DictReader(fh))
        if not rows or RESPONSE not in rows[0]:
            raise InputError("source", f"{source}: needs a {RESPONSE} column (and optionally status)")
        failed = _failed_from_csv(source)
        bad = {n for n, _ in failed}
        done = [(r.get("description") or f"row{i + 2}", float(r[RESPONSE])) for i, r in enumerate(rows)
                if (r.get("description") or f"row{i + 2}") not in bad]
        rec.update(n_runs=len(rows), failed=failed, runs_csv=str(source))
    rec["wall_time_s"] = time.time() - t0
    if failed and not allow_missing:
        msg = (f"{len(failed)} validation run(s) not done: {', '.join(n for n, _ in failed)}; re-run them or pass "
               "--allow-missing to compare the others")
        rec["refused"] = msg
        write_step(out, rec)
        write_summary(out, "validate", rec, lines, refused=msg)
        raise InputError("source", msg)
    if not done:
        raise InputError("source", "no validation run finished")
    labels = [n for n, _ in done]
    a = np.array([v for _, v in done])
    mean = float(a.mean())
    sd = float(a.std(ddof=1)) if len(a) > 1 else float("nan")
    err = float(stats.relative_error_pct(mean, TARGET))
    phys = np.array(P.PHYSICAL_REPOSE_TRIALS_DEG)
    welch = sps.ttest_ind(a, phys, equal_var=False) if len(a) > 1 else None
    within = abs(mean - TARGET) <= TOL
    rows = [[n, v, v - TARGET, float(stats.relative_error_pct(v, TARGET))] for n, v in done]
    rows += [["mean", mean, mean - TARGET, err], ["sd", sd, "", ""]]
    tables.write_table(out / "validation", ("Run", "Repose angle (deg)", "Minus physical (deg)", "Error %"), rows,
                       f"Validation against the physical {TARGET:g} ± {TOL:g}° (paper 1: five trials)")
    _validation_plot(out, a, labels, pred, pred_se)
    rec.update(angles=dict(done), mean_deg=mean, sd_deg=sd, error_pct=err, within_physical_sd=bool(within),
               welch_p=None if welch is None else float(welch.pvalue), predicted_deg=pred)
    rec["wall_time_s"] = time.time() - t0
    lines += ["Runs: " + ", ".join(f"{n} {v:.2f}°" for n, v in done) + ".",
              f"**Mean {mean:.2f}°" + (f" ± {sd:.2f}° (sd)" if np.isfinite(sd) else "") + f"; error {err:.2f} % "
              f"against the physical {TARGET:g}°** - the mean is {'within' if within else 'OUTSIDE'} the physical "
              f"± {TOL:g}° (one physical sd)."
              + (f" Welch t-test against the five physical trials: p = {welch.pvalue:.3f}." if welch is not None else ""),
              f"Paper 1's validation: {', '.join(f'{v:g}' for v in P.VALIDATION_REPOSE_DEG)}°, mean "
              f"{P.VALIDATION_MEAN_DEG}°, error {P.VALIDATION_ERROR_PCT} %."]
    if pred is not None:
        lines.append(f"The Box-Behnken model predicted {pred:.2f}° ± {pred_se:.2f}° (s.e. of one new run) at the "
                     "optimum.")
    if rec.get("parameters"):
        lines.append("Parameters: `" + json.dumps(rec["parameters"], sort_keys=True) + "`.")
    write_step(out, rec)
    write_summary(out, "validate", rec, lines)
    return rec


# ---------------------------------------------------------------------------------------------- chain

STEP_FUNCS = {"pb": step_pb, "steepest": step_steepest, "bbd": step_bbd, "optimize": step_optimize,
              "validate": step_validate}


def run_step(step, out=None, root=None, **kw):
    root = Path(root or RESULTS_DIR)
    out = Path(out) if out else root / step
    return STEP_FUNCS[step](out, **kw)


def calibration(root=None, fidelity="smoke", source="sim", jobs=1, allow_missing=False, overrides=None,
                timeout=None, path="auto", log=sys.stderr):
    """The whole chain into ``root/<step>/``; writes ``root/calibration/summary.md`` and returns its record."""
    if source not in ("sim", "paper"):
        raise InputError("source", f"the chain takes 'sim' or 'paper' (a runs CSV belongs to one step), got {source!r}")
    root = Path(root or RESULTS_DIR)
    t0 = time.time()
    recs = {}
    out = root / "calibration"
    out.mkdir(parents=True, exist_ok=True)
    error = None
    for step in STEPS:
        _log(log, f"=== calibration: step {step} ({time.time() - t0:.0f} s so far)")
        try:
            recs[step] = STEP_FUNCS[step](root / step, fidelity=fidelity, source=source, jobs=jobs,
                                          allow_missing=allow_missing, overrides=overrides, timeout=timeout,
                                          path=path, prev=root / PREV[step] if step in PREV else None, log=log)
        except (InputError, OptimiserFailure) as e:      # the chain stops and says where and why
            error = (step, str(e))
            break
    rec = {"step": "calibration", "fidelity": fidelity, "source": source, "wall_time_s": time.time() - t0,
           "steps": {s: {k: r.get(k) for k in ("wall_time_s", "n_runs", "n_simulated", "failed")}
                     for s, r in recs.items()},
           "n_simulated": sum(r.get("n_simulated") or 0 for r in recs.values()),
           "n_runs": sum(r.get("n_runs") or 0 for r in recs.values()), "error": error}
    if "optimize" in recs:
        rec["optimum"] = recs["optimize"]["optimum_reported"]
        rec["parameters"] = recs["optimize"]["parameters"]
        rec["predicted_deg"] = recs["optimize"]["predicted_deg"]
    if "validate" in recs:
        rec["validation"] = {k: recs["validate"].get(k) for k in ("angles", "mean_deg", "sd_deg", "error_pct",
                                                                  "within_physical_sd")}
    atomic_write_json(out / "calibration.json", _jsonable(rec))
    lines = [f"# Calibration chain (tier `{fidelity}`, source `{source}`)", "",
             f"Wall time {rec['wall_time_s'] / 60:.1f} min; {rec['n_runs']} runs in the steps, "
             f"{rec['n_simulated']} simulated this time (the rest reused from earlier runs).", "",
             "| step | wall time (s) | runs | simulated now | failed | result |", "|---|---|---|---|---|---|"]
    for s, r in recs.items():
        lines.append(f"| [{s}](../{s}/summary.md) | {r.get('wall_time_s', 0):.0f} | {r.get('n_runs') or '-'} | "
                     f"{r.get('n_simulated') or 0} | {', '.join(n for n, _ in r.get('failed') or []) or '-'} | "
                     f"{_step_result(s, r)} |")
    if error:
        lines += ["", f"**Stopped at step `{error[0]}`:** {error[1]}", "",
                  f"Fix or re-run (`make {error[0]}` resumes; ALLOW_MISSING=1 fits without failed runs), then "
                  "`make calibration` again: the steps already done are reused."]
    if "optimize" in recs:
        o = recs["optimize"]
        lines += ["", "## Calibrated parameters", "",
                  "Optimum: " + ", ".join(f"{s} ({o['factors'][s]['parameter']}) = {v:.4g}"
                                          for s, v in o["optimum_reported"].items())
                  + f"; predicted {o['predicted_deg']:.2f}°.", "",
                  "All scene parameters: `" + json.dumps(o["parameters"], sort_keys=True) + "`"]
    if "validate" in recs:
        v = recs["validate"]
        lines += ["", f"Validation: {', '.join(f'{a:.2f}' for a in v['angles'].values())}° -> mean {v['mean_deg']:.2f}°, "
                  f"error {v['error_pct']:.2f} % vs physical {TARGET:g} ± {TOL:g}° "
                  f"({'within' if v['within_physical_sd'] else 'outside'} one physical sd)."]
    if "optimize" in recs:                          # the answer as a material card (seeddem/material_card.py)
        from . import material_card
        rec["material_card"] = str(material_card.write(material_card.from_calibration(root, source, fidelity,
                                                                                           overrides), out))
        lines += ["", f"Material card: `{rec['material_card']}` (and `material_card.md`); "
                      "`make lift CARD=...` runs a lift with it."]
    atomic_write_text(out / "summary.md", "\n".join(lines) + "\n")
    if error:
        raise InputError(f"calibration.{error[0]}", error[1])
    return rec


def _step_result(step, r):
    if step == "pb":
        return "significant: " + (", ".join(r.get("significant") or []) or "none") + "; carried: " + ", ".join(r["chosen"])
    if step == "steepest":
        return f"best {r['best']['label']} {r['best']['y']:.2f}°"
    if step == "bbd":
        return f"R² {r['r2']:.3f}"
    if step == "optimize":
        return ", ".join(f"{s} {v:.4g}" for s, v in r["optimum_reported"].items()) + f" -> {r['predicted_deg']:.2f}°"
    if step == "validate":
        return f"mean {r['mean_deg']:.2f}°, error {r['error_pct']:.2f} %"
    return ""


# ---------------------------------------------------------------------------------------------- CLI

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


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m seeddem.calibration", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("step", choices=STEPS + ("calibration",))
    ap.add_argument("--fidelity", default="smoke", choices=TIERS)
    ap.add_argument("--source", default="sim", help="sim (default: simulate / the previous step), paper, or a runs CSV")
    ap.add_argument("--jobs", type=int, default=1, help="runs in parallel (each single-threaded)")
    ap.add_argument("--out", default=None, help="output directory (default results/<step>; calibration: the root, "
                                                "default results/)")
    ap.add_argument("--prev", default=None, help="the previous step's directory (default: sibling of --out)")
    ap.add_argument("--allow-missing", action="store_true", help="analyse without failed runs (they stay named)")
    ap.add_argument("--path", default="auto", choices=("auto", "paper"), help="steepest: from the screening "
                                                                              "effects, or paper 1's Table 4 path")
    ap.add_argument("--factors", default=None, help="factor file for a --source CSV (default: factors.toml next to "
                                                    "it, else designs/<paper file>)")
    ap.add_argument("--set", action="append", metavar="NAME=VALUE", help="extra scene parameter for every run "
                                                                         "(repeatable), e.g. n_seeds=150")
    ap.add_argument("--timeout", type=float, default=None, help="per run, seconds (default by tier)")
    a = ap.parse_args(argv)
    t0 = time.time()
    try:
        if a.jobs < 1:
            raise InputError("jobs", f"must be an integer >= 1, got {a.jobs}")
        overrides = parse_set(a.set)
        timeout = a.timeout if a.timeout is not None else TIMEOUT_S[a.fidelity]
        if a.step == "calibration":
            rec = calibration(a.out, a.fidelity, a.source, a.jobs, a.allow_missing, overrides, timeout, a.path)
            print(Path(a.out or RESULTS_DIR) / "calibration" / "summary.md")
            print(f"calibration: {rec['wall_time_s'] / 60:.1f} min, {rec['n_simulated']} simulations; optimum "
                  + ", ".join(f"{s} {v:.4g}" for s, v in rec.get("optimum", {}).items())
                  + (f"; validation mean {rec['validation']['mean_deg']:.2f}°" if rec.get("validation") else ""))
            return 0
        out = Path(a.out) if a.out else RESULTS_DIR / a.step
        run_step(a.step, out, fidelity=a.fidelity, source=a.source, jobs=a.jobs, allow_missing=a.allow_missing,
                 overrides=overrides, timeout=timeout, path=a.path, prev=a.prev, factors=a.factors)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except OptimiserFailure as e:            # reported, never replaced by a point the optimiser did not accept
        print(f"error: {e}", file=sys.stderr)
        return 3
    print(out / "summary.md")
    print(f"{a.step}: done in {time.time() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
