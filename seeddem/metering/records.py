"""Archived metering speed sweeps as records: the rate per speed of every archived `metering-speed` study.

An archive (seeddem/runs/archive.py) keeps each run's ``run.json`` (parameters, code version, the studies that
used it) and ``result.json``. These are quoted with the code version that made them, never refitted with newer
runs: each (archive, code version) is its own sweep.
"""
import json
import time
from pathlib import Path

from seeddem import stats
from seeddem.metering.study import line_through_means
from seeddem.papers import paperdata as P


def archived_speed_sweeps(archive_root):
    """{(archive, code version): {"dates": {...}, "points": [(speed, rate g/s, seeds/s)]}} of the finished runs
    of every archived speed sweep (a study whose path ends in ``/speed``) of the fluted-wheel scene."""
    out = {}
    for rj in sorted(Path(archive_root).glob("*/*/run.json")):
        rec = json.loads(rj.read_text())
        res_path = rj.parent / "result.json"
        if rec.get("script") != "fluted_wheel.py" or not res_path.exists():
            continue
        if not any(Path(study).name == "speed" for study, _name in rec.get("used_by", [])):
            continue
        res = json.loads(res_path.read_text())
        if res.get("status") != "done":
            continue
        sweep = out.setdefault((rj.parent.parent.name, rec.get("code_version", "?")), {"dates": set(), "points": []})
        sweep["dates"].add(time.strftime("%Y-%m-%d", time.gmtime(rec.get("finished_at") or 0)))
        sweep["points"].append((float(rec["params"]["wheel_speed_rpm"]), res["metering_rate_g_s"],
                                res.get("seeds_per_s", float("nan"))))
    return out


def sweep_line(points):
    """The line through the per-speed mean rates: (fit, speed for 3.79 g/s), or (None, None) below two speeds."""
    _, fit = line_through_means([(n, rate) for n, rate, _ in points])
    if fit is None:
        return None, None
    return fit, (float(stats.inverse_linear(fit, P.P2_TARGET_RATE_G_S)) if fit.slope else None)
