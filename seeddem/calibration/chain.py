"""Paper 1's calibration workflow as resumable steps: pb -> steepest -> bbd -> optimize -> validate.

    python -m seeddem.calibration.chain pb|steepest|bbd|optimize|validate|calibration \
        [--fidelity smoke|quick|paper] [--source sim|paper|path/to/runs.csv] [--jobs J] [--out DIR] \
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
same parameters are not run again (``seeddem.runs.study.run_study``), so an interrupted step resumes. A failed run
makes the analysis refuse (exit status 2, naming it) unless ``--allow-missing``; failed runs are always named
in ``summary.md``.
"""
import argparse
import json
import sys
import time
from pathlib import Path

from seeddem import RESULTS_DIR
from seeddem.errors import InputError, OptimiserFailure
from seeddem.io import atomic_write_json, atomic_write_text
from seeddem.runs.runner import TIERS
from seeddem.calibration.common import PREV, STEPS, TARGET, TIMEOUT_S, TOL, _jsonable, _log, parse_set
from seeddem.calibration.screening import step_pb, step_steepest
from seeddem.calibration.surface import step_bbd, step_optimize
from seeddem.calibration.validate import step_validate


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
    if "optimize" in recs:                          # the answer as a material card (seeddem/calibration/material_card.py)
        from seeddem.calibration import material_card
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


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m seeddem.calibration.chain", description=__doc__.split("\n\n")[0],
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
