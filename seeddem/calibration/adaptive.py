"""Adaptive calibration of the repose angle: a Gaussian-process surrogate chooses each next simulation.

    python -m seeddem.calibration.adaptive [--fidelity smoke|quick|paper] [--budget 8] [--jobs J] [--noise-sd DEG]
        [--factors designs/adaptive_paper1.toml] [--out results/adaptive] [--set name=value ...]

Paper 1's protocol spends 34 simulations (12 screening + 4 steepest ascent + 15 Box-Behnken + 3 validation)
to land one parameter set on the physical 25.25 +- 0.49 deg. Here the whole budget (default 8, a quarter)
includes the 3 validation fills:

1. **start**: a resolution-III two-level design at +-0.5 coded inside the search box (3 factors: 4 runs,
   the 2^(3-1) half fraction) - enough for the surrogate's linear trend. Coded units follow each factor's
   ``scale``: linear, or linear in log(value) (the default box's two frictions, whose effect saturates);
2. **sequential runs**: the surrogate (``seeddem.stats.surrogate``: linear trend + GP deviation, the scene's
   fill-to-fill scatter as known noise) is refitted after every batch, and the next ``jobs`` runs go where a
   new run is most likely to land inside the band (probability from the posterior mean and variance plus
   the run noise; batches by the "kriging believer" rule); it stops early once the posterior probability
   that the *mean* angle at the best point lies in the band reaches ``P_STOP``;
3. **validation**: ``N_VALIDATION`` fresh fills (new random seeds) at the point where that probability is
   highest, judged as paper 1 judges its optimum (mean within +- 0.49 deg), and run by run;
4. if validation fails and budget is left, its fills join the data and the search goes on.

The answer is reported as a **region**, not a point: one angle pins one combination of the three factors
(a 2-D surface through the 3-D box), so ``region.csv`` lists the box points whose posterior mean lies in the
band with probability >= 0.5 and the summary gives each factor's range over it.

Runs are catalogued like every study (``seeddem.runs.study.run_study``); the sequence is deterministic given the
results, so an interrupted calibration re-run reuses every finished run and continues where it stopped.
Writes ``<out>/``: ``runs.csv`` (every run, its phase, the surrogate's prediction before it was run),
``history.csv/.md``, ``region.csv/.md``, ``validation.csv/.md``, ``adaptive_region.png``,
``adaptive_progress.png``, ``loo_predicted_vs_observed.png``, ``adaptive.json`` and ``summary.md``.
"""
import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from seeddem import PROJECT_ROOT
from seeddem import RESULTS_DIR
from seeddem.stats import doe
from seeddem.stats import surrogate
from seeddem.reports import tables
from seeddem.papers import paperdata as P
from seeddem.calibration.common import _log, parse_set
from seeddem.errors import InputError, OptimiserFailure
from seeddem.stats.factors import load_factor_file
from seeddem.io import atomic_write_json, atomic_write_text
from seeddem.runs.study import run_study
from seeddem.runs.runner import TIERS

SCRIPT = "cylinder_lift.py"
FACTORS = PROJECT_ROOT / "designs" / "adaptive_paper1.toml"
RESPONSE = "repose_angle_deg"
#: total simulations, validation included: 1/4 of paper 1's 34-run protocol
BUDGET = 8
N_VALIDATION = 3
#: fill-to-fill sd of one run's image angle (deg) by tier - the surrogate's known noise. Measured (pooled
#: within-setting sd): smoke 1.2 (results/lift-trend/smoke: 5 settings x 3 fills, sd 0.78-1.74); quick 0.86
#: (pooled over every replicate-fill group at quick, 16 dof, 2026-12-13: docs/VALIDATION.md "How often either method can
#: validate at quick"); paper: not measured, the quick value until it is. One quick fill scatters by more
#: than the band's half-width.
NOISE_SD = {"smoke": 1.2, "quick": 0.86, "paper": 0.86}
#: stop searching once P(mean angle at the best point in the band) reaches this
P_STOP = 0.8
#: a proposal closer than this (coded) to a run already made is not a new experiment
MIN_DISTANCE = 0.15
N_CANDIDATES = 4096
SEED_BASE = {"search": 5001, "validation": 6001}
TIMEOUT_S = {"smoke": 1800.0, "quick": 4 * 3600.0, "paper": None}


def candidates(n_factors, n=N_CANDIDATES, seed=0):
    """Scrambled Sobol points filling the coded box [-1, 1]^d (fixed seed: the sequence is reproducible)."""
    from scipy.stats import qmc
    m = int(np.ceil(np.log2(n)))
    return 2.0 * qmc.Sobol(n_factors, scramble=True, seed=seed).random_base2(m) - 1.0


def propose(X, y, k, target, tol, noise_sd, cands, min_distance=MIN_DISTANCE):
    """k next runs (coded): each maximises P(one new run lands in the band) under the surrogate fitted to
    (X, y) plus the proposals before it, whose responses are taken as the posterior mean (kriging believer)."""
    X, y = np.atleast_2d(np.asarray(X, float)), np.asarray(y, float)
    picks = []
    for _ in range(k):
        model = surrogate.gp_fit(X, y, noise_sd)
        mean, sd = surrogate.gp_predict(model, cands)
        p_run = surrogate.band_probability(mean, sd, target, tol, noise_sd)
        near = np.min(np.linalg.norm(cands[:, None, :] - X[None, :, :], axis=2), axis=1) < min_distance
        p_run = np.where(near, -1.0, p_run)
        i = int(np.argmax(p_run))
        picks.append((cands[i].copy(), float(mean[i]), float(sd[i]), float(p_run[i])))
        X = np.vstack([X, cands[i]])
        y = np.append(y, mean[i])
    return picks


def best_point(model, cands, target, tol):
    """The coded point (among the candidates and the runs made) where P(mean response in band) is highest."""
    pts = np.vstack([cands, model["X"]])
    mean, sd = surrogate.gp_predict(model, pts)
    p = surrogate.band_probability(mean, sd, target, tol)
    i = int(np.argmax(p))
    return pts[i].copy(), float(mean[i]), float(sd[i]), float(p[i])


def target_region(model, target, tol, n_per_axis=21, p_min=0.5):
    """Grid points of the coded box whose posterior mean is in the band with probability >= p_min:
    (points (m x d), mean, sd, p)."""
    d = model["X"].shape[1]
    axes = [np.linspace(-1, 1, n_per_axis)] * d
    G = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, d)
    mean, sd = surrogate.gp_predict(model, G)
    p = surrogate.band_probability(mean, sd, target, tol)
    keep = p >= p_min
    return G[keep], mean[keep], sd[keep], p[keep]


# ---------------------------------------------------------------------------------------------- runs

def run_params(spec, coded, seed, name, fidelity, overrides):
    """Scene parameters of one run at the coded point `coded` of a factor file: its fixed values, the
    overrides, the factors in actual units, the seed and the tier."""
    prm = {"description": name, "seed": int(seed)}
    prm.update(spec.fixed)
    prm.update(overrides or {})
    for f, c in zip(spec.real_factors, coded):
        prm[f.parameter] = float(doe._clean(float(f.to_actual(c))))
    prm["fidelity"] = fidelity
    return prm


class _Runs:
    """The runs of one adaptive calibration, in order, with what the surrogate said before each."""

    def __init__(self, out, spec, fidelity, jobs, timeout, overrides, log, run_study_fn=run_study, seed_offset=0):
        self.out, self.spec, self.fidelity, self.jobs = Path(out), spec, fidelity, jobs
        self.seed_offset = int(seed_offset)
        self.run_study = run_study_fn
        self.timeout, self.overrides, self.log = timeout, overrides, log
        self.rows = []          # dicts: name, phase, coded, seed, pred_mean, pred_sd, p_run, result fields

    def run(self, batch, phase):
        """batch: list of (coded, pred_mean, pred_sd, p_run). Runs them (job-parallel); returns their rows."""
        rows, runs = [], []
        for coded, mu, sd, p in batch:
            i = len(self.rows) + len(rows) + 1
            name = f"{'val' if phase == 'validation' else self.spec.label_prefix}{i:02d}"
            seed = SEED_BASE["validation" if phase == "validation" else "search"] + i - 1 + self.seed_offset
            prm = run_params(self.spec, coded, seed, name, self.fidelity, self.overrides)
            rows.append({"name": name, "phase": phase, "coded": np.asarray(coded, float), "seed": seed,
                         "pred_mean": mu, "pred_sd": sd, "p_run": p, "params": prm})
            runs.append((name, prm))
        res = self.run_study(SCRIPT, runs, self.out, jobs=self.jobs, timeout=self.timeout, log=self.log)
        for row in rows:
            r = res[row["name"]]
            row["status"], row["reason"] = r.status, r.reason
            row["y"] = float(r.result[RESPONSE]) if r.ok else None
            row["wall_time_s"] = float(r.result.get("wall_time_s", r.wall_time_s)) if r.ok else r.wall_time_s
            row["cpu_time_s"] = float(r.result.get("cpu_time_s") or 0.0) if r.ok else None
            row["outside_engine_share"] = (r.result.get("timing") or {}).get("outside_engine_share") if r.ok else None
        self.rows += rows
        return rows

    def data(self, include_validation=True):
        ok = [r for r in self.rows if r["y"] is not None and (include_validation or r["phase"] != "validation")]
        return (np.array([r["coded"] for r in ok]).reshape(len(ok), -1), np.array([r["y"] for r in ok]))

    @property
    def failed(self):
        return [(r["name"], r["reason"]) for r in self.rows if r["status"] != "done"]


def calibrate(out=None, fidelity="smoke", budget=BUDGET, jobs=1, noise_sd=None, factors=FACTORS, overrides=None,
              timeout=None, n_validation=N_VALIDATION, log=sys.stderr, run_study_fn=run_study, seed_offset=0):
    """Run the adaptive calibration into ``out`` (default results/adaptive); returns its record.
    ``run_study_fn``: what runs the scenes (``seeddem.runs.study.run_study``; unit tests pass a test double);
    ``seed_offset``: added to every run's random seed (independent replicate calibrations)."""
    t0 = time.time()
    out = Path(out or RESULTS_DIR / "adaptive")
    out.mkdir(parents=True, exist_ok=True)
    spec = load_factor_file(factors)
    if spec.design != "adaptive":
        raise InputError("factors", f"{factors}: experiment.design must be 'adaptive', got {spec.design!r}")
    target = spec.target if spec.target is not None else P.PHYSICAL_REPOSE_MEAN_DEG
    tol = spec.tolerance if spec.tolerance is not None else P.PHYSICAL_REPOSE_SD_DEG
    noise_sd = float(NOISE_SD[fidelity] if noise_sd is None else noise_sd)
    if not noise_sd > 0:
        raise InputError("noise_sd", f"must be > 0 deg, got {noise_sd}")
    d = len(spec.real_factors)
    X0 = doe.initial_design(d)
    if budget < len(X0) + n_validation:
        raise InputError("budget", f"must be an integer in [{len(X0) + n_validation}, inf] for {d} factors "
                                   f"({len(X0)} starting runs + {n_validation} validation fills), got {budget}")
    timeout = TIMEOUT_S.get(fidelity) if timeout is None else timeout
    cands = candidates(d)
    R = _Runs(out, spec, fidelity, jobs, timeout, overrides, log, run_study_fn, seed_offset)
    history = []
    _log(log, f"adaptive: {len(X0)} starting runs, tier {fidelity}, budget {budget} -> {out}")
    R.run([(x, None, None, None) for x in X0], "start")
    validated, val_rows, best = False, [], None
    while True:
        # search until the best point is pinned, or only the validation fills are left in the budget
        while True:
            X, y = R.data()
            if len(y) < 2:
                raise InputError("runs", f"only {len(y)} run(s) finished; failed: {R.failed}")
            model = surrogate.gp_fit(X, y, noise_sd)
            best = best_point(model, cands, target, tol)
            left = budget - len(R.rows) - n_validation
            history.append({"n_runs": len(R.rows), "n_ok": len(y), "best_coded": best[0].tolist(),
                            "best_mean": best[1], "best_sd": best[2], "best_p": best[3],
                            "signal_sd": model["signal_sd"], "trend": model["beta"].tolist()})
            _log(log, f"adaptive: {len(R.rows)} runs, best point P(mean in band) = {best[3]:.2f} "
                      f"(predicted {best[1]:.2f} +- {best[2]:.2f} deg); {max(left, 0)} search runs left")
            if best[3] >= P_STOP or left <= 0:
                break
            R.run(propose(X, y, min(max(jobs, 1), left), target, tol, noise_sd, cands), "search")
        if budget - len(R.rows) < n_validation:
            break
        val_rows = R.run([(best[0], best[1], best[2], None)] * n_validation, "validation")
        vy = [r["y"] for r in val_rows if r["y"] is not None]
        validated = len(vy) == n_validation and abs(np.mean(vy) - target) <= tol
        if validated or budget - len(R.rows) < n_validation + 1:
            break
        _log(log, "adaptive: validation missed the band; its fills join the data and the search goes on")
    X, y = R.data()
    model = surrogate.gp_fit(X, y, noise_sd)
    rec = _report(out, spec, R, model, history, best, val_rows, validated, target, tol, noise_sd, fidelity,
                  budget, time.time() - t0)
    rec["seed_offset"] = int(seed_offset)
    from seeddem.calibration import material_card
    rec["material_card"] = str(material_card.write(material_card.from_adaptive(out, fidelity, spec.path, overrides), out))
    return rec


#: seeds of replicate k (1-based) are offset by (k - 1) x this: no fill is shared between replicates
REPLICATE_SEED_STEP = 10000


def replicate_calibrations(out=None, n=4, log=sys.stderr, **kw):
    """``n`` independent adaptive calibrations (same factors and budget, fresh random fills each) into
    ``out/rep01`` ...: how often the method validates, not one lucky or unlucky draw. Writes
    ``out/replicates.csv/.md`` and ``out/replicates.json``; returns the list of records."""
    if not 1 <= n <= 50:
        raise InputError("replicates", f"must be an integer in [1, 50], got {n}")
    out = Path(out or RESULTS_DIR / "adaptive-replicates")
    recs = []
    for k in range(1, n + 1):
        _log(log, f"adaptive: replicate {k}/{n}")
        recs.append(calibrate(out / f"rep{k:02d}", log=log, seed_offset=(k - 1) * REPLICATE_SEED_STEP, **kw))
    atomic_write_json(out / "replicates.json", {"n": n, "records": recs})
    head = ["Replicate", "Simulations", "Chosen point", "Predicted (deg)", "Validation fills (deg)",
            "Validation mean (deg)", "Mean in band", "Every fill in band", "CPU of the runs (min)",
            "Wall of the runs, summed (min)"]
    rows = [[f"rep{k:02d}", r["n_simulations"], ", ".join(f"{p} {v:.4g}" for p, v in r["chosen"].items()),
             r["chosen_predicted_deg"], ", ".join(f"{v:.2f}" for v in r["validation_angles"]),
             "" if r["validation_mean_deg"] is None else r["validation_mean_deg"],
             "yes" if r["validated"] else "no", "yes" if r["validation_each_in_band"] else "no",
             r["cpu_time_s_runs"] / 60, r["run_wall_time_s_sum"] / 60] for k, r in enumerate(recs, 1)]
    ok = sum(r["validated"] for r in recs)
    tables.write_table(out / "replicates", head, rows,
                       f"Adaptive calibration, {n} independent replicates (tier {recs[0]['fidelity']})",
                       note=f"Validated (mean of the fresh fills within the band): {ok} of {n}.")
    return recs


# ---------------------------------------------------------------------------------------------- report

def _protocol_reference(fidelity):
    """The paper protocol's run count and cost at the same tier, if `make calibration` has been run here."""
    path = RESULTS_DIR / "calibration" / "calibration.json"
    ref = {"n_runs_protocol": 34, "source": "paper 1: 12 PB + 4 steepest ascent + 15 BBD + 3 validation"}
    try:
        cal = json.loads(path.read_text())
    except (OSError, ValueError):
        return ref
    if cal.get("fidelity") != fidelity or cal.get("source") != "sim":
        return ref
    ref.update(n_runs_here=cal.get("n_runs"), wall_time_s_here=cal.get("wall_time_s"),
               validation_here=cal.get("validation"), path=str(path))
    return ref


def _region_plot(path, spec, model, R, best, target, tol):
    from seeddem.reports.plots import plt, save_png
    fs = spec.real_factors
    d = len(fs)
    pairs = [(0, 1)] if d == 2 else [(i, j) for i in range(d) for j in range(i + 1, d)] if d > 2 else []
    if not pairs:
        return None
    fig, axes = plt.subplots(1, len(pairs), figsize=(4.6 * len(pairs), 4.2), squeeze=False)
    g = np.linspace(-1, 1, 61)
    for ax, (i, j) in zip(axes[0], pairs):
        A, B = np.meshgrid(g, g, indexing="ij")
        pts = np.tile(best[0], (A.size, 1))
        pts[:, i], pts[:, j] = A.ravel(), B.ravel()
        mean, sd = surrogate.gp_predict(model, pts)
        p = surrogate.band_probability(mean, sd, target, tol).reshape(A.shape)
        xa, xb = fs[i].to_actual(A), fs[j].to_actual(B)
        cf = ax.contourf(xa, xb, p, levels=np.linspace(0, 1, 11), cmap="Greens")
        cs = ax.contour(xa, xb, mean.reshape(A.shape), colors="k", linewidths=0.7)
        ax.clabel(cs, fmt="%.1f°", fontsize=7)
        ax.contour(xa, xb, mean.reshape(A.shape), levels=[target], colors="r", linewidths=1.5)
        for k, r in enumerate(R.rows):
            c = r["coded"]
            mk = {"start": "ks", "search": "bo", "validation": "r*"}[r["phase"]]
            ax.plot(fs[i].to_actual(c[i]), fs[j].to_actual(c[j]), mk, ms=6 if r["phase"] != "validation" else 11,
                    mfc="none" if r["y"] is None else None)
            if r["phase"] != "validation":
                ax.annotate(str(k + 1), (fs[i].to_actual(c[i]), fs[j].to_actual(c[j])), fontsize=7,
                            xytext=(3, 3), textcoords="offset points")
        others = [f"{fs[m].symbol} = {fs[m].to_actual(best[0][m]):.3g}" for m in range(d) if m not in (i, j)]
        ax.set_xlabel(f"{fs[i].symbol}: {fs[i].parameter}")
        ax.set_ylabel(f"{fs[j].symbol}: {fs[j].parameter}")
        ax.set_title(("slice at " + ", ".join(others)) if others else "", fontsize=8)
    fig.colorbar(cf, ax=axes[0].tolist(), label=f"P(mean angle in {target:g} ± {tol:g}°)")
    fig.suptitle("Adaptive calibration: target region (green), predicted angle (black), target (red); "
                 "runs: start ■, search ●, validation ★", fontsize=8)
    return save_png(fig, path)


def _progress_plot(path, R, target, tol):
    from seeddem.reports.plots import plt, save_png
    fig, ax = plt.subplots(figsize=(5.6, 3.6))
    n = len(R.rows)
    ax.axhspan(target - tol, target + tol, color="g", alpha=0.2, label=f"physical {target:g} ± {tol:g}°")
    for k, r in enumerate(R.rows):
        mk = {"start": "ks", "search": "bo", "validation": "r*"}[r["phase"]]
        if r["y"] is not None:
            ax.plot(k + 1, r["y"], mk, ms=7)
        if r["pred_mean"] is not None and r["pred_sd"] is not None:
            ax.errorbar(k + 1.15, r["pred_mean"], yerr=r["pred_sd"], fmt="_", color="0.5", capsize=2)
    ax.set_xlim(0.5, max(n, 1) + 0.7)
    ax.set_xlabel("simulation number")
    ax.set_ylabel("repose angle (deg)")
    ax.set_title("Each run (start ■, search ●, validation ★) and its prediction before it ran (grey)", fontsize=8)
    ax.legend(fontsize=7)
    return save_png(fig, path)


def _reach_sentence(n_region, reach, target, tol):
    """Why no box point is in the region: the predicted means miss the band (out of reach of these factors), or
    they span it but the surrogate is too uncertain for P >= 0.5 anywhere (more runs, not another box)."""
    if n_region:
        return ""
    if reach["max_deg"] < target - tol or reach["min_deg"] > target + tol:
        return (" **No point of the box is predicted in the band: the target is out of reach of these factors "
                "at this tier** (widen the box or search other factors).")
    return (" The predicted means span the band, but no point reaches P(mean in band) >= 0.5: the surrogate is "
            "too uncertain there (more runs near the band would narrow it; the box is not the limit).")


def _report(out, spec, R, model, history, best, val_rows, validated, target, tol, noise_sd, fidelity, budget, wall):
    from seeddem.reports import plots
    fs = spec.real_factors
    sym = [f.symbol for f in fs]
    head = ["Run", "Phase", "Seed"] + [f"{f.symbol}: {f.parameter}" for f in fs] + \
        ["Repose angle (deg)", "Predicted before (deg)", "Pred. sd (deg)", "P(run in band)", "Status", "Reason",
         "CPU (s)", "Outside-engine share"]
    rows = []
    for r in R.rows:
        rows.append([r["name"], r["phase"], r["seed"]] + [float(f.to_actual(c)) for f, c in zip(fs, r["coded"])] +
                    [r["y"] if r["y"] is not None else "", "" if r["pred_mean"] is None else r["pred_mean"],
                     "" if r["pred_sd"] is None else r["pred_sd"], "" if r["p_run"] is None else r["p_run"],
                     r["status"], r["reason"] or "", r["cpu_time_s"] or "", r["outside_engine_share"] or ""])
    tables.write_table(out / "runs", head, rows, f"Adaptive calibration runs (tier {fidelity})")
    hrows = [[h["n_runs"], h["n_ok"]] + [float(f.to_actual(c)) for f, c in zip(fs, h["best_coded"])] +
             [h["best_mean"], h["best_sd"], h["best_p"], h["signal_sd"]] for h in history]
    tables.write_table(out / "history", ["Runs made", "Runs usable"] + [f"best {s}" for s in sym] +
                       ["Predicted at best (deg)", "sd (deg)", "P(mean in band)", "GP signal sd (deg)"], hrows,
                       "Surrogate after each batch")
    Gall, gall_m, gall_s, gall_p = target_region(model, target, tol, p_min=-1.0)     # the whole grid
    i_lo, i_hi = int(np.argmin(gall_m)), int(np.argmax(gall_m))
    reach = {"min_deg": float(gall_m[i_lo]), "min_sd_deg": float(gall_s[i_lo]),
             "max_deg": float(gall_m[i_hi]), "max_sd_deg": float(gall_s[i_hi])}
    inside = gall_p >= 0.5
    G, gm, gs, gp = Gall[inside], gall_m[inside], gall_s[inside], gall_p[inside]
    reg_rows = [[float(f.to_actual(c)) for f, c in zip(fs, g)] + [m, s, p] for g, m, s, p in zip(G, gm, gs, gp)]
    tables.write_table(out / "region", [f"{f.symbol}: {f.parameter}" for f in fs] +
                       ["Predicted angle (deg)", "sd (deg)", "P(mean in band)"], reg_rows,
                       f"Target region: box points (21 per axis) with P(mean angle in {target:g} ± {tol:g}°) >= 0.5")
    ranges = {f.symbol: ([float(f.to_actual(G[:, j].min())), float(f.to_actual(G[:, j].max()))] if len(G) else None)
              for j, f in enumerate(fs)}
    vy = [r["y"] for r in val_rows if r["y"] is not None]
    vmean = float(np.mean(vy)) if vy else None
    vsd = float(np.std(vy, ddof=1)) if len(vy) > 1 else None
    each_in = bool(vy) and all(abs(v - target) <= tol for v in vy)
    vrows = [[r["name"], r["y"] if r["y"] is not None else "", "" if r["y"] is None else r["y"] - target,
              "" if r["y"] is None else ("yes" if abs(r["y"] - target) <= tol else "no"), r["status"]]
             for r in val_rows]
    if vy:
        vrows.append(["mean", vmean, vmean - target, "yes" if abs(vmean - target) <= tol else "no", ""])
    tables.write_table(out / "validation", ["Run", "Repose angle (deg)", "Minus physical (deg)", "In band",
                                            "Status"], vrows,
                       f"Validation: {len(val_rows)} fresh fills at the chosen point against {target:g} ± {tol:g}°")
    X, y = R.data()
    loo_pred, loo_sd = surrogate.loo_predictions(X, y, noise_sd)
    z = (y - loo_pred) / np.sqrt(loo_sd ** 2 + noise_sd ** 2)
    names = [r["name"] for r in R.rows if r["y"] is not None]
    files = [_region_plot(out / "adaptive_region.png", spec, model, R, best, target, tol),
             _progress_plot(out / "adaptive_progress.png", R, target, tol),
             plots.predicted_vs_observed(out / "loo_predicted_vs_observed.png", y, loo_pred, names,
                                         "repose angle (deg), leave-one-out")]
    n_sim = len(R.rows)
    cpu = sum(r["cpu_time_s"] or 0.0 for r in R.rows)
    run_wall = sum(r["wall_time_s"] or 0.0 for r in R.rows)     # the runs' own, whether made now or reused
    shares = [r["outside_engine_share"] for r in R.rows if r["outside_engine_share"] is not None]
    ref = _protocol_reference(fidelity)
    chosen = {f.parameter: float(doe._clean(float(f.to_actual(c)))) for f, c in zip(fs, best[0])}
    rec = {"experiment": "adaptive", "fidelity": fidelity, "budget": budget, "n_simulations": n_sim,
           "n_search": sum(r["phase"] != "validation" for r in R.rows),
           "n_validation": sum(r["phase"] == "validation" for r in R.rows), "failed": R.failed,
           "noise_sd_deg": noise_sd, "target_deg": target, "tolerance_deg": tol,
           "chosen": chosen, "chosen_predicted_deg": best[1], "chosen_predicted_sd_deg": best[2],
           "chosen_p_in_band": best[3], "validation_angles": vy, "validation_mean_deg": vmean,
           "validation_sd_deg": vsd, "validated": bool(validated), "validation_each_in_band": each_in,
           "region_ranges": ranges, "region_n_points": int(len(G)), "predicted_range_in_box": reach, "loo_z": [float(v) for v in z],
           "wall_time_s": wall, "run_wall_time_s_sum": run_wall, "cpu_time_s_runs": cpu,
           "outside_engine_share_median": float(np.median(shares)) if shares else None,
           "protocol": ref, "files": [str(f) for f in files if f]}
    atomic_write_json(out / "adaptive.json", rec)
    lines = [f"# Adaptive calibration (tier `{fidelity}`)", "",
             f"Factors searched: " + ", ".join(f"{f.symbol} {f.parameter} {f.low:g}-{f.high:g}" for f in fs)
             + f" (`{spec.path}`); target {target:g} ± {tol:g}°; run noise sd {noise_sd:g}° (tier default).", "",
             f"**{n_sim} simulations** ({rec['n_search']} search + {rec['n_validation']} validation; budget {budget}) "
             f"against the {ref['n_runs_protocol']} of paper 1's protocol ({ref['source']}); the runs' own wall "
             f"time {run_wall / 60:.1f} min in sum, {cpu / 60:.1f} CPU-min in the scenes; this call took "
             f"{wall / 60:.1f} min (runs already in the catalogue are reused, not re-run)."]
    if ref.get("n_runs_here") is not None:
        lines.append(f"The protocol at this tier on this machine (`make calibration`, {ref['path']}): "
                     f"{ref['n_runs_here']} runs, {ref['wall_time_s_here'] / 60:.1f} min wall.")
    if R.failed:
        lines.append("Failed runs (left out of the surrogate): " + "; ".join(f"{n}: {w}" for n, w in R.failed) + ".")
    lines += ["", "Chosen point: " + ", ".join(f"{f.symbol} = {chosen[f.parameter]:.4g}" for f in fs)
              + f"; predicted {best[1]:.2f} ± {best[2]:.2f}° (P(mean in band) = {best[3]:.2f})."]
    if vy:
        lines.append(f"**Validation: {', '.join(f'{v:.2f}' for v in vy)}° -> mean {vmean:.2f}°"
                     + (f" ± {vsd:.2f}°" if vsd is not None else "")
                     + f", {'INSIDE' if validated else 'OUTSIDE'} the band {target:g} ± {tol:g}°**; "
                     f"{'every fill' if each_in else 'not every fill'} inside it.")
    else:
        lines.append("No validation: the budget ran out in the search.")
    lines += ["", "## The answer is a region", "",
              f"One observable (the repose angle) pins one combination of the {len(fs)} factors: the parameter sets "
              f"that reach the band form a surface through the box, not a point. {len(G)} of 21^{len(fs)} box points "
              "have P(mean in band) >= 0.5 (`region.csv`); over them "
              + ", ".join(f"{s} spans {r[0]:.4g}-{r[1]:.4g}" if r else f"{s}: none" for s, r in ranges.items())
              + ". Another observable (a second test) is needed to narrow it; the gap diagnosis "
              "(`make gap`) names which.", "",
              f"Over the whole box the surrogate predicts mean angles from {reach['min_deg']:.2f} ± "
              f"{reach['min_sd_deg']:.2f}° to {reach['max_deg']:.2f} ± {reach['max_sd_deg']:.2f}°."
              + _reach_sentence(len(G), reach, target, tol),
              "", "## Surrogate", "",
              f"Linear trend + Gaussian-process deviation (length scale {surrogate.LENGTH_SCALE:g} coded, signal sd "
              f"{model['signal_sd']:.2f}°{' (estimated)' if model['signal_sd_estimated'] else ' (prior)'}); trend per "
              "coded unit: " + ", ".join(f"{s} {b:+.2f}°" for s, b in zip(["1"] + sym, model["beta"]))
              + ". Leave-one-out standardised residuals: " + ", ".join(f"{v:+.2f}" for v in z if np.isfinite(v))
              + " (|z| > 2 would mean the surrogate is overconfident).", "",
              "Files: `runs.csv`, `history.csv`, `region.csv`, `validation.csv` (+ .md), "
              "`adaptive_region.png`, `adaptive_progress.png`, `loo_predicted_vs_observed.png`, `adaptive.json`."]
    if shares:
        lines.append(f"Outside-engine share of the runs' wall time (median): {np.median(shares) * 100:.1f} %.")
    atomic_write_text(out / "summary.md", "\n".join(lines) + "\n")
    return rec


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m seeddem.calibration.adaptive", description=__doc__.split("\n\n")[0])
    ap.add_argument("--fidelity", default="smoke", choices=TIERS)
    ap.add_argument("--budget", type=int, default=BUDGET, help="total simulations, validation included")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--noise-sd", type=float, default=None, help="fill-to-fill sd of one run (deg)")
    ap.add_argument("--factors", default=str(FACTORS))
    ap.add_argument("--out", default=None)
    ap.add_argument("--timeout", type=float, default=None)
    ap.add_argument("--set", action="append", metavar="NAME=VALUE",
                    help="extra scene parameter for every run (repeatable), e.g. n_seeds=150")
    ap.add_argument("--seed-offset", type=int, default=0,
                    help="added to every run's random seed: an independent calibration on fresh fills (replicate "
                         f"k of --replicates uses (k - 1) x {REPLICATE_SEED_STEP})")
    ap.add_argument("--replicates", type=int, default=None,
                    help="run N independent calibrations (fresh fills each) into OUT/rep01.. and tabulate them")
    a = ap.parse_args(argv)
    try:
        if a.replicates is not None:
            recs = replicate_calibrations(a.out, a.replicates, fidelity=a.fidelity, budget=a.budget, jobs=a.jobs,
                                          noise_sd=a.noise_sd, factors=a.factors, overrides=parse_set(a.set),
                                          timeout=a.timeout)
            print(f"adaptive: {sum(r['validated'] for r in recs)} of {len(recs)} replicates validated")
            return 0
        if a.seed_offset < 0:
            raise InputError("seed_offset", f"must be an integer in [0, inf], got {a.seed_offset}")
        rec = calibrate(a.out, a.fidelity, a.budget, a.jobs, a.noise_sd, a.factors, parse_set(a.set), a.timeout,
                        seed_offset=a.seed_offset)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except OptimiserFailure as e:
        print(f"error: {e}", file=sys.stderr)
        return 3
    print(f"adaptive: {rec['n_simulations']} simulations; validation mean {rec['validation_mean_deg']} deg, "
          f"{'validated' if rec['validated'] else 'NOT validated'}; {rec['wall_time_s'] / 60:.1f} min")
    return 0          # a calibration that does not validate is a result (summary.md says so), not an error


if __name__ == "__main__":
    sys.exit(main())
