"""Paper 1's first two steps: the Plackett-Burman screening (`pb`) and the path of steepest ascent (`steepest`)."""
import sys
import time
from pathlib import Path

import numpy as np

from seeddem.stats import doe
from seeddem import stats
from seeddem.papers import study as study_paper
from seeddem.reports import tables
from seeddem.papers import paperdata as P
from seeddem.errors import InputError
from seeddem.stats.factors import load_factor_file
from seeddem.calibration.common import (
    DELTA_MAX, DELTA_MIN, DESIGNS, PHYS_BOUNDS, RESPONSE, SA_MAX_STEPS, SA_STEPS, SCRIPT, SEED_BASE, TARGET, TOL,
    _analyse, _factors_for_csv, _failed, _failed_from_csv, _load_data, _log, read_step, run_table,
    write_factor_file, write_runs_csv, write_step, write_summary, write_table)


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
