"""Observation data of the gap diagnosis: format, strict validation, the embedded physical data.

Format (JSON, schema ``seeddem.gap_observations/1``)::

    {"schema": "seeddem.gap_observations/1",
     "name": "physical",                       # names results/gap/<name>/
     "description": "...",
     "experiments": {
        "<experiment>": {                      # one of effects.EXPERIMENTS: incline, drop, lift
           "fixed": {"<condition>": value},    # conditions shared by every point (optional)
           "points": [
              {"id": "aluminium",              # unique within the experiment
               "conditions": {"wall_material": "aluminium"},
               "observables": {
                  "<observable>": {"values": [..]}                    # replicates (>= 2), or
                  "<observable>": {"mean": m, "sd": s, "n": k}        # sd of one measurement, k of them
                  # optional in both: "source": "...", "note": "..."
               }}]}}}

The uncertainty of a point is the standard error of its mean: sd(values)/sqrt(n) for replicates,
sd/sqrt(n) for mean + sd (n defaults to 1: the sd is then the uncertainty of the value itself).
Rejected with an InputError naming the field: unknown experiments, condition keys and observables (with a
"did you mean"), a point without an uncertainty (one replicate and no sd, sd <= 0), values outside the
observable's physical range, conditions outside their accepted values.
"""
import difflib
import json
import math
from dataclasses import dataclass
from pathlib import Path

from seeddem.errors import InputError
from seeddem.gap.effects import EXPERIMENTS

SCHEMA = 'seeddem.gap_observations/1'
TOP_KEYS = ('schema', 'name', 'description', 'experiments', 'model_hint', 'generated_by', 'notes', 'source')
PHYSICAL = Path(__file__).resolve().parent / 'data' / 'physical.json'


@dataclass
class Obs:
    """One observable at one condition point (a row of the diagnosis)."""
    experiment: str
    point: str
    observable: str
    conditions: dict
    mean: float
    se: float            # standard error of the mean: the measurement uncertainty used
    sd: float            # scatter of one measurement
    n: int
    values: tuple = ()
    source: str = ''

    @property
    def key(self):
        return '%s/%s/%s' % (self.experiment, self.point, self.observable)


def _did_you_mean(name, options):
    c = difflib.get_close_matches(str(name), list(options), n=1)
    return (" (did you mean '%s'?)" % c[0]) if c else ''


def _num(field, v):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise InputError(field, 'must be a finite number, got %r' % (v,))
    return float(v)


def _check_condition(field, exp, key, val):
    spec = EXPERIMENTS[exp]['conditions']
    if key not in spec:
        raise InputError(field, 'unknown condition %r of experiment %r; accepted: %s%s' % (
            key, exp, ', '.join(sorted(spec)), _did_you_mean(key, spec)))
    allowed = spec[key]
    if isinstance(allowed[0], str):
        if val not in allowed:
            raise InputError(field, 'must be one of %s, got %r%s' % (', '.join(allowed), val,
                                                                      _did_you_mean(val, allowed)))
        return val
    lo, hi = allowed
    v = _num(field, val)
    if not lo <= v <= hi:
        raise InputError(field, 'must be a number in [%g, %g], got %r' % (lo, hi, val))
    return v


def parse(doc, origin='data'):
    """Validate an observation document (dict); return (name, [Obs])."""
    if not isinstance(doc, dict):
        raise InputError(origin, 'must be a JSON object with "experiments"')
    if doc.get('schema', SCHEMA) != SCHEMA:
        raise InputError('schema', 'must be %r, got %r' % (SCHEMA, doc.get('schema')))
    for k in doc:
        if k not in TOP_KEYS:
            raise InputError(k, 'unknown key of the observation file; accepted: %s%s' % (
                ', '.join(TOP_KEYS), _did_you_mean(k, TOP_KEYS)))
    name = doc.get('name', 'data')
    if not isinstance(name, str) or not name or any(c in name for c in '/\\ '):
        raise InputError('name', 'must be a non-empty string without slashes or spaces, got %r' % (name,))
    exps = doc.get('experiments')
    if not isinstance(exps, dict) or not exps:
        raise InputError('experiments', 'must be a non-empty object {experiment: {...}}')
    rows = []
    for exp, block in exps.items():
        f0 = 'experiments.%s' % exp
        if exp not in EXPERIMENTS:
            raise InputError(f0, 'unknown experiment; accepted: %s%s' % (', '.join(EXPERIMENTS),
                                                                         _did_you_mean(exp, EXPERIMENTS)))
        if not isinstance(block, dict):
            raise InputError(f0, 'must be an object with "points"')
        for k in block:
            if k not in ('fixed', 'points', 'scene', 'note', 'source'):
                raise InputError('%s.%s' % (f0, k), 'unknown key; accepted: fixed, points, scene, note, source'
                                 + _did_you_mean(k, ('fixed', 'points', 'scene', 'note', 'source')))
        scene = block.get('scene')
        want = EXPERIMENTS[exp]['scene'].replace('.py', '')
        if scene is not None and scene.replace('.py', '') != want:
            raise InputError(f0 + '.scene', 'experiment %r runs scene %r, got %r' % (exp, want, scene))
        fixed = block.get('fixed', {}) or {}
        if not isinstance(fixed, dict):
            raise InputError(f0 + '.fixed', 'must be an object {condition: value}')
        fixed = {k: _check_condition('%s.fixed.%s' % (f0, k), exp, k, v) for k, v in fixed.items()}
        points = block.get('points')
        if not isinstance(points, list) or not points:
            raise InputError(f0 + '.points', 'must be a non-empty list of condition points')
        seen = set()
        obs_spec = EXPERIMENTS[exp]['observables']
        for j, pt in enumerate(points):
            fp = '%s.points[%d]' % (f0, j)
            if not isinstance(pt, dict):
                raise InputError(fp, 'must be an object with "id", "conditions", "observables"')
            pid = str(pt.get('id', j))
            if pid in seen:
                raise InputError(fp + '.id', 'duplicated point id %r' % pid)
            seen.add(pid)
            cond = dict(EXPERIMENTS[exp]['defaults'])
            cond.update(fixed)
            pc = pt.get('conditions', {}) or {}
            if not isinstance(pc, dict):
                raise InputError(fp + '.conditions', 'must be an object {condition: value}')
            for k, v in pc.items():
                cond[k] = _check_condition('%s.conditions.%s' % (fp, k), exp, k, v)
            obsd = pt.get('observables')
            if not isinstance(obsd, dict) or not obsd:
                raise InputError(fp + '.observables', 'must be a non-empty object {observable: {...}}')
            for oname, od in obsd.items():
                fo = '%s.observables.%s' % (fp, oname)
                if oname not in obs_spec:
                    raise InputError(fo, 'unknown observable of experiment %r; accepted: %s%s' % (
                        exp, ', '.join(obs_spec), _did_you_mean(oname, obs_spec)))
                lo, hi = obs_spec[oname]['range']
                unit = obs_spec[oname]['unit']
                if not isinstance(od, dict):
                    raise InputError(fo, 'must be {"values": [...]} or {"mean": m, "sd": s}')
                for k in od:
                    if k not in ('values', 'mean', 'sd', 'n', 'source', 'note'):
                        raise InputError('%s.%s' % (fo, k), 'unknown key; accepted: values, mean, sd, n, '
                                         'source, note' + _did_you_mean(k, ('values', 'mean', 'sd', 'n')))

                def in_range(field, v):
                    v = _num(field, v)
                    if not lo <= v <= hi:
                        raise InputError(field, 'out of physical range: must be in [%g, %g] %s, got %r'
                                         % (lo, hi, unit, v))
                    return v
                if 'values' in od:
                    vals = od['values']
                    if not isinstance(vals, list) or not vals:
                        raise InputError(fo + '.values', 'must be a non-empty list of numbers')
                    vals = [in_range('%s.values[%d]' % (fo, i), v) for i, v in enumerate(vals)]
                    n = len(vals)
                    mean = sum(vals) / n
                    if 'sd' in od:
                        sd = _num(fo + '.sd', od['sd'])
                    elif n >= 2:
                        sd = math.sqrt(sum((v - mean) ** 2 for v in vals) / (n - 1))
                    else:
                        raise InputError(fo, 'missing uncertainty: one replicate and no "sd"')
                else:
                    if 'mean' not in od:
                        raise InputError(fo, 'needs "values" (replicates) or "mean" with "sd"')
                    mean = in_range(fo + '.mean', od['mean'])
                    if 'sd' not in od:
                        raise InputError(fo, 'missing uncertainty: "mean" without "sd"')
                    sd = _num(fo + '.sd', od['sd'])
                    n = od.get('n', 1)
                    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
                        raise InputError(fo + '.n', 'must be an integer >= 1, got %r' % (n,))
                    vals = ()
                if not sd > 0:
                    raise InputError(fo + '.sd', 'missing uncertainty: the sd must be > 0, got %r' % sd)
                rows.append(Obs(exp, pid, oname, dict(cond), mean, sd / math.sqrt(n), sd, n, tuple(vals),
                                str(od.get('source', pt.get('source', block.get('source', ''))))))
    return name, rows


def load(path):
    """Read and validate an observation file; returns (name, [Obs], document)."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except OSError as e:
        raise InputError('DATA', 'cannot read %s: %s' % (path, e.strerror)) from None
    except ValueError as e:
        raise InputError('DATA', '%s is not valid JSON (%s)' % (path, e)) from None
    name, rows = parse(doc, str(path))
    return name, rows, doc


def select(rows, experiments=None, exclude=None):
    out = []
    for r in rows:
        if experiments is not None and r.experiment not in experiments:
            continue
        if exclude is not None and r.experiment in exclude:
            continue
        out.append(r)
    return out
