"""Material card: a calibration's answer as one file another study (or another tool) can use.

``make calibration`` and ``make adaptive`` write ``material_card.json`` and its markdown twin
``material_card.md`` beside their summary; ``make lift CARD=material_card.json`` runs a lift with a card.
A card holds the calibrated parameters (SI) with their uncertainty (the in-band region, the prediction's
spread), the model they belong to (contact law, rolling model, mass basis, restitution basis, template, tier,
modulus scale: the same numbers mean something else in another model), the validation fills, the YADE and
code versions, and the command that reproduces it.
"""
import json
from pathlib import Path

from seeddem import PROJECT_ROOT
from seeddem.errors import InputError
from seeddem.io import atomic_write_json, atomic_write_text, git_commit

SCHEMA = "seeddem.material_card/1"
SCENE = "cylinder_lift"
#: the scene parameters that define the model a card's numbers belong to (reported, and applied by CARD=)
MODEL_KEYS = ("law", "rolling_model", "mass_basis", "restitution_basis", "template", "modulus_scale", "krot")


def model_of(fidelity, parameters):
    """The model block: what the scene makes of these parameters at this tier (its own schema and defaults).
    fidelity None: the parameters are the paper's own (EDEM), not a simulation of ours."""
    if fidelity is None:
        return {"source": "paper 1's tables (EDEM 2018, Hertz-Mindlin with standard rolling friction, "
                          "paper 1's 116-sphere seed)", "tier": None}
    from seeddem.runs.runner import scene_params
    full = scene_params.validate(SCENE, dict(parameters, fidelity=fidelity))
    return dict({k: full[k] for k in MODEL_KEYS}, tier=fidelity, scene=SCENE, n_seeds=full["n_seeds"],
                lift_speed_m_s=full["lift_speed"])


def versions():
    from seeddem.runs.catalogue import code_version, yade_version
    return {"code_version": code_version(SCENE + ".py"), "yade": yade_version(), "git_commit": git_commit()}


def from_calibration(root, source, fidelity, overrides=None):
    """The card of paper 1's chain in ``root`` (its optimize and validate steps' step.json); ``overrides``: the
    scene parameters every run was given on top (SET=)."""
    root = Path(root)
    try:
        op = json.loads((root / "optimize" / "step.json").read_text())
    except (OSError, ValueError) as e:
        raise InputError("calibration", f"{root} has no optimize/step.json ({e})") from None
    val = None
    if (root / "validate" / "step.json").exists():
        v = json.loads((root / "validate" / "step.json").read_text())
        val = {"angles_deg": list(v.get("angles", {}).values()), "mean_deg": v.get("mean_deg"),
               "sd_deg": v.get("sd_deg"), "within_band": v.get("within_physical_sd")}
    fid = fidelity if source == "sim" else None
    params = dict(op["parameters"], **(overrides or {}))
    return {"schema": SCHEMA, "method": "paper 1's chain (Plackett-Burman, steepest ascent, Box-Behnken, optimum, "
                                        "validation)",
            "source": source, "parameters": params,
            "calibrated": {s: {"parameter": op["factors"][s]["parameter"], "value": v}
                           for s, v in op["optimum_reported"].items()},
            "uncertainty": {"predicted_deg": op["predicted_deg"], "predicted_se_one_run_deg": op["predicted_se_new"],
                            "optimum_found": bool(op["target_reached"]),
                            "in_band_region": {"extent": op["region"]["extent"], "n_points": op["region"]["n_points"],
                                               "statement": op["region"]["statement"]}},
            "target_deg": {"value": 25.25, "tolerance": 0.49, "observable": "repose angle, conical-cylinder lift"},
            "validation": val, "model": model_of(fid, params), "versions": versions(),
            "reproduce": ("make calibration SOURCE=paper" if source == "paper" else
                          f"make calibration FIDELITY={fidelity} SOURCE={source}" + (" JOBS=2" if source == "sim" else ""))}


def from_adaptive(out, fidelity, factor_file, overrides=None):
    """The card of an adaptive calibration written to ``out`` (its adaptive.json)."""
    from seeddem.stats.factors import load_factor_file
    out = Path(out)
    rec = json.loads((out / "adaptive.json").read_text())
    spec = load_factor_file(factor_file)
    params = dict(spec.fixed, **(overrides or {}), **rec["chosen"])
    return {"schema": SCHEMA, "method": "adaptive (Gaussian-process surrogate, seeddem.calibration.adaptive)", "source": "sim",
            "parameters": params,
            "calibrated": {f.symbol: {"parameter": f.parameter, "value": rec["chosen"][f.parameter]}
                           for f in spec.real_factors},
            "uncertainty": {"predicted_deg": rec["chosen_predicted_deg"],
                            "predicted_sd_mean_deg": rec["chosen_predicted_sd_deg"],
                            "p_mean_in_band": rec["chosen_p_in_band"],
                            "in_band_region": {"ranges": rec["region_ranges"], "n_points": rec["region_n_points"]}},
            "target_deg": {"value": rec["target_deg"], "tolerance": rec["tolerance_deg"],
                           "observable": "repose angle, conical-cylinder lift"},
            "validation": {"angles_deg": rec["validation_angles"], "mean_deg": rec["validation_mean_deg"],
                           "sd_deg": rec["validation_sd_deg"], "within_band": rec["validated"]},
            "model": model_of(fidelity, params), "versions": versions(),
            "reproduce": f"make adaptive FIDELITY={fidelity} FACTORS={factor_file} BUDGET={rec['budget']}"}


def markdown(card):
    lines = ["# Material card", "", f"{card['method']}; source `{card['source']}`.", "",
             "| symbol | scene parameter | calibrated value (SI) |", "|---|---|---|"]
    lines += [f"| {s} | `{c['parameter']}` | {c['value']:.4g} |" for s, c in card["calibrated"].items()]
    u, v, m = card["uncertainty"], card["validation"], card["model"]
    lines += ["", f"Predicted {u['predicted_deg']:.2f}° against the target {card['target_deg']['value']} ± "
                  f"{card['target_deg']['tolerance']}° ({card['target_deg']['observable']})."]
    if "predicted_se_one_run_deg" in u:
        lines.append(f"One new run scatters about it by {u['predicted_se_one_run_deg']:.2f}° (s.e.); "
                     + ("" if u["optimum_found"] else "**no optimiser start converged: an approximate point**; ")
                     + f"in-band region: {u['in_band_region']['statement']}")
    else:
        lines.append(f"Posterior sd of the mean {u['predicted_sd_mean_deg']:.2f}°, P(mean in band) "
                     f"{u['p_mean_in_band']:.2f}; in-band region ranges: "
                     + (", ".join(f"{k} {r[0]:.4g}-{r[1]:.4g}" for k, r in u["in_band_region"]["ranges"].items()
                                  if r) or "no box point is in the band"))
    if v:
        lines += ["", f"Validation: {', '.join(f'{a:.2f}' for a in v['angles_deg'])}° -> mean {v['mean_deg']:.2f}° "
                      f"({'inside' if v['within_band'] else 'outside'} the band)."]
    lines += ["", "## The model these numbers belong to", "", "| | |", "|---|---|"]
    lines += [f"| {k} | `{val}` |" for k, val in m.items()]
    lines += ["", "All scene parameters: `" + json.dumps(card["parameters"], sort_keys=True) + "`", "",
              "Versions: " + ", ".join(f"{k} `{val}`" for k, val in card["versions"].items()), "",
              f"Reproduce: `{card['reproduce']}`; use: `make lift CARD=material_card.json`", ""]
    return "\n".join(lines)


def write(card, out_dir):
    out_dir = Path(out_dir)
    atomic_write_json(out_dir / "material_card.json", card)
    atomic_write_text(out_dir / "material_card.md", markdown(card))
    return out_dir / "material_card.json"


def read(path):
    """A card's scene parameters for a lift (the calibrated values and the model's keys), and its tier."""
    try:
        card = json.loads(Path(path).read_text())
    except (OSError, ValueError) as e:
        raise InputError("CARD", f"cannot read {path}: {e}") from None
    if not isinstance(card, dict) or card.get("schema") != SCHEMA:
        raise InputError("CARD", f"{path} is not a material card (schema {SCHEMA!r})")
    params = dict(card["parameters"])
    params.update({k: v for k, v in card["model"].items() if k in MODEL_KEYS})
    return params, card["model"].get("tier")
