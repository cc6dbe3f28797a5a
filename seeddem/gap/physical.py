"""The embedded physical data (data/physical.json) from the transcribed paper tables (seeddem.papers.paperdata).

Paper 2 prints no scatter for its friction and restitution values: their uncertainties are ASSUMED and
say so in every point's "source" (sliding angle sd 1.0 deg, restitution sd 0.03, one measurement each).
Paper 2's static friction is mu_s = tan(sliding angle) (its eq. 3), so the observable is the angle atan(mu_s).
"""
import math

from seeddem.papers import paperdata as pd
from seeddem.io import atomic_write_json
from seeddem.gap.data import PHYSICAL, SCHEMA, parse

MATERIAL = {"plastic plate": "plastic", "plexiglass": "plexiglass", "aluminum plate": "aluminium",
            "seed brush": "brush"}
ANGLE_SD_DEG = 1.0          # assumed
RESTITUTION_SD = 0.03       # assumed


def document():
    inc = []
    for k, (muk, mus) in pd.P2_TABLE2_FRICTION.items():
        inc.append({"id": MATERIAL[k], "conditions": {"wall_material": MATERIAL[k]},
                    "observables": {"sliding_angle_deg": {
                        "mean": round(math.degrees(math.atan(mus)), 3), "sd": ANGLE_SD_DEG, "n": 1,
                        "source": "paper 2 Table 2 (%s): mu_s = %.2f = tan(sliding angle) -> atan; sd %.1f deg "
                                  "ASSUMED (the paper prints no scatter)" % (k, mus, ANGLE_SD_DEG)}}})
    drop = []
    for k, e in pd.P2_TABLE3_RESTITUTION.items():
        if k not in MATERIAL:
            continue
        drop.append({"id": MATERIAL[k], "conditions": {"wall_material": MATERIAL[k], "drop_height": 0.5},
                     "observables": {"restitution": {
                         "mean": e, "sd": RESTITUTION_SD, "n": 1,
                         "source": "paper 2 Table 3 (%s, 500 mm drop, e = sqrt(H/500)); sd %.2f ASSUMED (the "
                                   "paper prints no scatter)" % (k, RESTITUTION_SD)}}})
    doc = {"schema": SCHEMA, "name": "physical", "model_hint": "per_material",
           "description": "The seeds' physical measurements: paper 1's five repose-angle trials (cone lift on "
                          "stainless steel) and paper 2's static friction (Table 2, as sliding angles) and "
                          "restitution (Table 3) on several materials. Transcribed in seeddem/papers/paperdata.py; "
                          "regenerate with python -m seeddem.gap.cli physical-data.",
           "experiments": {
               "incline": {"fixed": {"pose": "flat"}, "source": "paper 2 Table 2", "points": inc},
               "drop": {"source": "paper 2 Table 3",
                        "note": "Table 3 also gives e = %.2f on a buckwheat seed pile: not used (no scene drops a "
                                "seed onto a seed pile)." % pd.P2_TABLE3_RESTITUTION["buckwheat seed pile"],
                        "points": drop},
               "lift": {"source": "paper 1",
                        "note": "paper 1 lifted the cone at 0.02 m/s; lift speed is not a condition here, so the "
                                "model lifts at its fidelity tier's speed (smoke: 0.05 m/s).",
                        "points": [{"id": "steel", "conditions": {"wall_material": "steel"},
                                    "observables": {"repose_angle_ruler_deg": {
                                        "values": list(pd.PHYSICAL_REPOSE_TRIALS_DEG),
                                        "source": "paper 1: five trials (mean %s, sd %s deg), digital angle "
                                                  "ruler: the two repose angles 180 deg apart, averaged (the "
                                                  "simulated piles were read by image processing)" % (pd.PHYSICAL_REPOSE_MEAN_DEG,
                                                              pd.PHYSICAL_REPOSE_SD_DEG)}}}]}}}
    parse(doc)
    return doc


def write(path=PHYSICAL):
    return atomic_write_json(path, document())
