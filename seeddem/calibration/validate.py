"""The `validate` step: the optimum run with fresh random fills, against paper 1's physical repose angle."""
import csv
import json
import sys
import time
from pathlib import Path

import numpy as np

from seeddem import stats
from seeddem.reports import tables
from seeddem.papers import paperdata as P
from seeddem.errors import InputError
from seeddem.calibration.common import (
    N_VALIDATION, RESPONSE, SEED_BASE, TARGET, TOL, _failed, _failed_from_csv, _log, read_step, run_table,
    write_factor_file, write_runs_csv, write_step, write_summary, write_table)


def _validation_plot(out, angles, labels, pred=None, pred_se=None, physical=P.PHYSICAL_REPOSE_TRIALS_DEG):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from seeddem.io import atomic_savefig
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
