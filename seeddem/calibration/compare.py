"""Paper 1's calibration chain and adaptive calibrations side by side at one tier (issue 8).

    python -m seeddem.calibration.compare --chain results/calibration-quick \\
        --adaptive results/adaptive-quick-rep02 [more adaptive dirs] [--out results/compare-quick]
    make compare-calibrations CHAIN=results/calibration-quick ADAPTIVE="results/adaptive-quick-rep02" OUT=...

Reads only what the studies wrote: every run's ``result.json`` (its own CPU and wall time, whether made in
this session, reused from another study or restored from ``archive/``), the chain's ``step.json`` of each
step (``pb``, ``steepest``, ``bbd``, ``optimize``, ``validate``) and each ``adaptive.json``. A chain that has
not reached its validation is compared as far as it got and says so. Writes ``<out>/side_by_side.csv/.md``
(one row per calibration), ``side_by_side.png`` (each method's validation fills against the band, and its
simulations and their work in clump-steps) and ``side_by_side.json``.

Cost is given as the runs' own CPU and wall seconds, summed: those do not depend on how many jobs ran at
once, on interruptions or on runs restored from an archive, unlike the wall time of one study call. They do
depend on the machine's speed, which changes: a calibration resumed in another session ran on another
machine, and this shared machine's own speed varies by x 2-3 over an hour. So the simulated work (time
steps x seeds, summed: the same on any machine) is given beside them, with each calibration's range of
clump-steps per CPU second that shows how far its CPU hours can be trusted.
"""
import argparse
import json
import sys
from pathlib import Path

import numpy as np

from seeddem.papers import paperdata as P
from seeddem.reports import tables
from seeddem.errors import InputError
from seeddem.io import atomic_savefig, atomic_write_json
from seeddem.calibration.adaptive import NOISE_SD
from seeddem.stats.surrogate import band_probability

CHAIN_STEPS = ("pb", "steepest", "bbd", "validate")
PROTOCOL_RUNS = {"pb": 12, "steepest": 4, "bbd": 15, "validate": 3}
#: runs whose clump-steps per CPU second differ by more than this factor ran at different machine speeds,
#: and their CPU hours do not compare (24 quick lifts of 2026-12-14 spread by x 1.7, 2.0-3.5e5; those of
#: 2026-12-21 by x 2.7, 0.9-2.4e5, as the shared host's speed changed within the hour)
MIXED_SPEED = 2.0


def _read_json(path):
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def run_costs(study_dir):
    """What the runs under ``study_dir/runs/*/result.json`` cost: counts of done and failed runs, CPU and run
    wall seconds summed, the simulated work in clump-steps (time steps x seeds: the same on any machine) and
    each done run's speed in clump-steps per CPU second (it shows runs made at different machine speeds: the
    run catalogue cannot, every session's host is called the same)."""
    c = {"done": 0, "failed": 0, "cpu_s": 0.0, "wall_s": 0.0, "clump_steps": 0.0, "rates": []}
    for f in sorted(Path(study_dir).glob("runs/*/result.json")):
        r = _read_json(f)
        if not isinstance(r, dict):
            continue
        cpu = float(r.get("cpu_time_s") or 0.0)
        c["done" if r.get("status") == "done" else "failed"] += 1
        c["cpu_s"] += cpu
        c["wall_s"] += float(r.get("wall_time_s") or 0.0)
        work = float(r.get("steps") or 0) * float(r.get("n_seeds_in") or 0)
        c["clump_steps"] += work
        if r.get("status") == "done" and work > 0 and cpu > 0:
            c["rates"].append(work / cpu)
    return c


def _sum_costs(costs):
    tot = {"done": 0, "failed": 0, "cpu_s": 0.0, "wall_s": 0.0, "clump_steps": 0.0, "rates": []}
    for c in costs:
        for k in tot:
            tot[k] = tot[k] + c[k]
    return tot


def _cost_fields(c):
    rates = np.asarray(c["rates"], float)
    return {"cpu_s": c["cpu_s"], "run_wall_s": c["wall_s"], "clump_steps": c["clump_steps"],
            "clump_steps_per_cpu_s": [float(rates.min()), float(rates.max())] if rates.size else None}


def chain_record(root):
    """The chain under ``root`` as one comparable record (as far as it got)."""
    root = Path(root)
    if not any((root / s).is_dir() for s in CHAIN_STEPS):
        raise InputError("chain", f"{root} holds none of the step directories {', '.join(CHAIN_STEPS)} "
                                  f"(accepted: the OUT of `make calibration`, e.g. results/calibration-quick)")
    steps, costs = {}, []
    for s in CHAIN_STEPS:
        costs.append(run_costs(root / s))
        steps[s] = {"done": costs[-1]["done"], "failed": costs[-1]["failed"], "of": PROTOCOL_RUNS[s]}
    cost = _sum_costs(costs)
    opt = _read_json(root / "optimize" / "step.json") or {}
    # the answer: the optimised factors' values (the record's parameters hold the fixed ones too)
    varied = [opt["factors"][s]["parameter"] for s in opt.get("symbols", ()) if s in (opt.get("factors") or {})]
    answer = {p: v for p, v in (opt.get("parameters") or {}).items() if p in varied} or opt.get("parameters")
    val = _read_json(root / "validate" / "step.json") or {}
    fidelity = next((j.get("fidelity") for j in (_read_json(root / s / "step.json") for s in CHAIN_STEPS + ("optimize",))
                     if isinstance(j, dict) and j.get("fidelity")), None)
    angles = list((val.get("angles") or {}).values())
    complete = all(steps[s]["done"] + steps[s]["failed"] >= steps[s]["of"] for s in CHAIN_STEPS) and bool(angles)
    return {"method": "paper 1's chain (PB, steepest ascent, BBD, optimum, validation)", "dir": str(root),
            "fidelity": fidelity, "n_simulations": cost["done"], "n_failed": cost["failed"], **_cost_fields(cost),
            "steps": steps, "complete": complete, "answer": answer,
            "predicted_deg": opt.get("predicted_deg"), "validation_angles": angles,
            "validation_mean_deg": val.get("mean_deg") if angles else None,
            "validated": bool(val.get("within_physical_sd")) if angles else None}


def adaptive_record(d):
    d = Path(d)
    rec = _read_json(d / "adaptive.json")
    if not isinstance(rec, dict):
        raise InputError("adaptive", f"{d} has no readable adaptive.json (accepted: the OUT of a finished "
                                     f"`make adaptive`, e.g. results/adaptive-quick-rep02)")
    cost = run_costs(d)
    return {"method": f"adaptive ({d.name})",
            "dir": str(d), "fidelity": rec.get("fidelity"), "n_simulations": rec.get("n_simulations", cost["done"]),
            "n_failed": len(rec.get("failed") or []), **_cost_fields(cost), "complete": True,
            "answer": rec.get("chosen"), "predicted_deg": rec.get("chosen_predicted_deg"),
            "validation_angles": list(rec.get("validation_angles") or []),
            "validation_mean_deg": rec.get("validation_mean_deg"), "validated": rec.get("validated")}


def pass_probability(noise_sd, tol, n):
    """P(the mean of ``n`` fresh fills lies within +-``tol`` of the target) for a calibration whose true
    angle is exactly on target, when one fill scatters by ``noise_sd``: 2 Phi(tol sqrt(n) / sd) - 1."""
    if noise_sd <= 0 or tol < 0 or n < 1:
        raise InputError("noise_sd", f"sd {noise_sd}, tolerance {tol}, fills {n} (accepted: sd > 0, "
                                     f"tolerance >= 0, fills >= 1)")
    return float(band_probability(0.0, noise_sd / np.sqrt(n), 0.0, tol))


def validation_evidence(angles, target, tol, noise_sd):
    """What a calibration's validation fills say about its true angle: fills inside the band, the mean's
    offset from the target with its standard error (the tier's pooled fill noise over sqrt(n), not the
    fills' own sd: 3 fills estimate a spread poorly) and the 95 % interval of the true angle."""
    a = np.asarray(angles, float)
    if a.size == 0:
        return {"fills_in_band": None, "offset_deg": None, "offset_se_deg": None, "true_angle_95": None}
    se = noise_sd / np.sqrt(a.size)
    m = float(a.mean())
    return {"fills_in_band": int(np.sum(np.abs(a - target) <= tol)), "offset_deg": m - target,
            "offset_se_deg": float(se), "true_angle_95": [m - 1.96 * se, m + 1.96 * se]}


def side_by_side(chain, adaptive, out, target=None, tol=None):
    """Compare the chain under ``chain`` with the adaptive calibrations in ``adaptive``; writes ``out``.
    ``target``/``tol``: the band (default paper 1's physical 25.25 +- 0.49 deg)."""
    target = float(P.PHYSICAL_REPOSE_MEAN_DEG if target is None else target)
    tol = float(P.PHYSICAL_REPOSE_SD_DEG if tol is None else tol)
    recs = [chain_record(chain)] + [adaptive_record(a) for a in adaptive]
    tiers = {r["fidelity"] for r in recs if r["fidelity"]}
    if len(tiers) > 1:
        raise InputError("fidelity", f"the calibrations ran at different tiers ({', '.join(sorted(tiers))}); "
                                     f"accepted: one tier for all")
    tier = next(iter(tiers), "?")
    noise = float(NOISE_SD.get(tier, NOISE_SD["quick"]))
    for r in recs:
        r.update(validation_evidence(r["validation_angles"], target, tol, noise))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ref = recs[0]["n_simulations"] if recs[0]["complete"] else sum(PROTOCOL_RUNS.values())
    head = ["Calibration", "Simulations", "Failed", "Share of the chain's runs", "CPU (h)", "Run wall, summed (h)",
            "Work (1e9 clump-steps)", "Clump-steps per CPU s (1e5)", "Answer", "Predicted (deg)",
            "Validation fills (deg)", "Fills in band", "Validation mean (deg)", "Mean - target ± se (deg)", "Validated"]
    rows = []
    for r in recs:
        ans = ", ".join(f"{k} {v:.4g}" if isinstance(v, (int, float)) else f"{k} {v}"
                        for k, v in (r["answer"] or {}).items()) or "-"
        done = "" if r["complete"] else " (so far: " + ", ".join(
            f"{s} {v['done'] + v['failed']}/{v['of']}" for s, v in r["steps"].items()) + ")"
        rows.append([r["method"] + done, r["n_simulations"], r["n_failed"], f"{r['n_simulations'] / ref:.2f}",
                     r["cpu_s"] / 3600, r["run_wall_s"] / 3600, r["clump_steps"] / 1e9,
                     "-" if not r["clump_steps_per_cpu_s"] else
                     "{:.1f}-{:.1f}".format(*(x / 1e5 for x in r["clump_steps_per_cpu_s"])), ans,
                     "" if r["predicted_deg"] is None else r["predicted_deg"],
                     ", ".join(f"{a:.2f}" for a in r["validation_angles"]) or "-",
                     "-" if r["fills_in_band"] is None else f"{r['fills_in_band']} / {len(r['validation_angles'])}",
                     "" if r["validation_mean_deg"] is None else r["validation_mean_deg"],
                     "-" if r["offset_deg"] is None else f"{r['offset_deg']:+.2f} ± {r['offset_se_deg']:.2f}",
                     {True: "yes", False: "no", None: "not yet"}[r["validated"]]])
    adaptive_recs = [r for r in recs[1:] if r["validated"] is not None]
    n_val = max([len(r["validation_angles"]) for r in recs] + [1])
    p_mean, p_each = pass_probability(noise, tol, n_val), pass_probability(noise, tol, 1) ** n_val
    chance = (f"At this tier one fill scatters by {noise:g}° (pooled sd), so a calibration whose true angle is "
              f"exactly {target:g}° passes the {n_val}-fill mean test with probability {p_mean:.2f}, and has all "
              f"{n_val} fills inside the band with probability {p_each:.2f}; the se column uses that pooled sd.")
    speeds = [x for r in recs if r["clump_steps_per_cpu_s"] for x in r["clump_steps_per_cpu_s"]]
    mixed = (f" The runs' speeds differ by x {max(speeds) / min(speeds):.1f} (clump-steps per CPU s): they ran at "
             f"different machine speeds, so compare the work column, not the CPU hours."
             if speeds and max(speeds) > MIXED_SPEED * min(speeds) else "")
    rate = (f" Adaptive calibrations validated: {sum(bool(r['validated']) for r in adaptive_recs)} of "
            f"{len(adaptive_recs)}." if len(adaptive_recs) > 1 else "")
    tables.write_table(out / "side_by_side", head, rows,
                       f"Calibration side by side (tier `{tier}`, target {target:g} ± {tol:g}°)",
                       note="Validated: the mean of the fresh validation fills within the band, as paper 1 "
                            "judges its optimum. " + chance + rate + mixed + " Cost: the runs' own CPU and wall time, "
                            "summed over every simulation of the calibration (independent of jobs, "
                            "interruptions and archives, not of the machine's speed: the work column is).")
    _plot(out / "side_by_side.png", recs, target, tol, tier)
    atomic_write_json(out / "side_by_side.json", {"fidelity": tier, "target_deg": target, "tolerance_deg": tol,
                                                  "fill_noise_sd_deg": noise, "n_validation_fills": n_val,
                                                  "p_pass_if_on_target": p_mean, "p_all_fills_in_band_if_on_target":
                                                  p_each, "calibrations": recs})
    return recs


def _plot(path, recs, target, tol, tier):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2), gridspec_kw={"width_ratios": [1.4, 1]})
    a1.axhspan(target - tol, target + tol, color="tab:green", alpha=0.15, label=f"band {target:g} ± {tol:g}°")
    a1.axhline(target, color="tab:green", lw=0.8)
    labels = []
    for i, r in enumerate(recs):
        v = r["validation_angles"]
        if v:
            a1.plot([i] * len(v), v, "o", color="tab:blue", alpha=0.6)
            a1.plot([i - 0.2, i + 0.2], [np.mean(v)] * 2, color="k", lw=2)
            lo, hi = r["true_angle_95"]
            a1.plot([i - 0.1, i - 0.1], [lo, hi], color="k", lw=1)       # 95 % interval of the true angle
        if r["predicted_deg"] is not None:
            a1.plot(i + 0.25, r["predicted_deg"], "x", color="tab:red")
        labels.append(("paper 1's chain" + ("" if r["complete"] else " (so far)")) if i == 0 else f"adaptive {i}")
    a1.set_xticks(range(len(recs)), labels, fontsize=8)
    a1.set_xlim(-0.5, len(recs) - 0.4)
    a1.set_ylabel("repose angle (deg)")
    a1.set_title(f"Validation at tier {tier}: fills o, mean -, its 95 % |, predicted x", fontsize=10)
    a1.legend(fontsize=8, loc="best")
    x = np.arange(len(recs))
    a2.bar(x - 0.2, [r["n_simulations"] for r in recs], 0.4, label="simulations")
    a2b = a2.twinx()
    a2b.bar(x + 0.2, [r["clump_steps"] / 1e9 for r in recs], 0.4, color="tab:orange", label="work")
    a2.set_xticks(x, labels, fontsize=8)
    a2.set_ylabel("simulations")
    a2b.set_ylabel("work, 1e9 clump-steps (orange)")
    a2.set_title("Cost")
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=120)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m seeddem.calibration.compare", description=__doc__.split("\n")[0])
    ap.add_argument("--chain", required=True, help="the chain's OUT (make calibration OUT=...)")
    ap.add_argument("--adaptive", nargs="+", required=True, help="adaptive calibration directories")
    ap.add_argument("--out", default=None, help="default: <chain>/../compare")
    a = ap.parse_args(argv)
    try:
        out = Path(a.out) if a.out else Path(a.chain).parent / "compare"
        recs = side_by_side(a.chain, a.adaptive, out)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for r in recs:
        print(f"{r['method']}: {r['n_simulations']} simulations, {r['cpu_s'] / 3600:.2f} CPU-h, validation "
              f"mean {r['validation_mean_deg']}, validated {r['validated']}")
    print(f"-> {out}/side_by_side.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
