"""Synthetic "real" data with a withheld effect: truth file (TOML) -> observation data (JSON).

``make gap-synth TRUTH=truth.toml OUT=data.json`` runs the scenes with the truth's parameters (baseline
values of the "real" seeds, library effects switched on, out-of-library scene parameters), with seeds of
its own (never the model side's), adds measurement noise and writes observation data in the same format
as real data. The diagnosis reads only that file.

Truth format (every key but ``name`` optional; see designs/gap/truth/*.toml)::

    name = "rolling_resistance_high"   # name of the data set (results/gap/<name>/)
    tier = "quick"                     # the truth runs' tier (effects.TIERS; default smoke): the "real" pile
    design = "synthetic"               # experiments and conditions (seeddem.gap.designs.DESIGNS)
    experiments = ["incline", "drop"]  # optional: only these experiments of the design are measured
    model = "tied"                     # how [baseline] names map to scene parameters (effects.MODELS)
    seed = 11                          # truth run seeds 100000 + 1000 seed + replicate; noise RNG seed

    [baseline]                         # the real seeds' baseline parameters (the model's theta names)
    mus = 0.50
    e = 0.45

    [effects]                          # library effects switched on, name = level (none: the null case)
    rolling_resistance = 0.08

    [[overrides]]                      # physics outside the library: raw scene parameters, applied where
    when = { experiment = "drop", drop_height = 0.02 }    # the point matches (all keys optional)
    params = { e_seed_wall = 0.6 }

    [replicates]                       # truth runs per point (different seeds). Single-seed tests:
    incline = 1                        # every start orientation of a run is one measured seed (3 tilts,
    drop = 1                           # 32 drops per run); the lift: one fill = one trial
    lift = 1

    [noise]                            # measurement noise sd added to every replicate, per observable
    sliding_angle_deg = 0.5

    [stated_sd]                        # the sd written for points with one replicate (required then)
    repose_angle_surface_deg = 0.8
"""
import json
import math
import sys
import tomllib
from pathlib import Path

import numpy as np

from seeddem.errors import InputError
from seeddem.io import atomic_write_json
from seeddem.gap.data import SCHEMA, _did_you_mean, parse
from seeddem.gap.designs import DESIGNS
from seeddem.gap.effects import EFFECTS, EXPERIMENTS, MODELS, check_tier
from seeddem.gap.simulate import TRUTH_SEED_BASE, Drained, Simulator, read_observable, scene_params, thetas_for

TRUTH_KEYS = ('name', 'design', 'model', 'seed', 'baseline', 'effects', 'overrides', 'replicates', 'noise',
              'stated_sd', 'description', 'experiments', 'level_source', 'tier')
DEFAULT_REPLICATES = {'incline': 1, 'drop': 1, 'lift': 1}


def load_truth(path):
    path = Path(path)
    try:
        T = tomllib.loads(path.read_text())
    except OSError as e:
        raise InputError('TRUTH', 'cannot read %s: %s' % (path, e.strerror)) from None
    except tomllib.TOMLDecodeError as e:
        raise InputError('TRUTH', '%s is not valid TOML (%s)' % (path, e)) from None
    for k in T:
        if k not in TRUTH_KEYS:
            raise InputError(k, 'unknown truth key; accepted: %s%s' % (', '.join(TRUTH_KEYS), _did_you_mean(k, TRUTH_KEYS)))
    if 'name' not in T:
        raise InputError('name', 'the truth file needs a name')
    design = T.setdefault('design', 'synthetic')
    if design not in DESIGNS:
        raise InputError('design', 'must be one of %s, got %r' % (', '.join(DESIGNS), design))
    check_tier(T.setdefault('tier', 'smoke'))
    model = T.setdefault('model', 'tied')
    if model not in MODELS:
        raise InputError('model', 'must be one of %s, got %r' % (', '.join(MODELS), model))
    for e, v in T.get('effects', {}).items():
        if e not in EFFECTS:
            raise InputError('effects.%s' % e, 'unknown effect; accepted: %s%s' % (', '.join(EFFECTS), _did_you_mean(e, EFFECTS)))
        ef = EFFECTS[e]
        if not (isinstance(v, (int, float)) and ef.lo <= v <= ef.hi):
            raise InputError('effects.%s' % e, 'must be a number in [%g, %g] (%s), got %r' % (ef.lo, ef.hi, ef.param, v))
    return T


def truth_requests(T):
    """The truth runs of a truth file, before any is simulated: (design {experiment: block}, requests
    [(experiment, params)], where [(experiment, point id)] per request)."""
    design = DESIGNS[T['design']]
    if T.get('experiments'):              # only some of the design's experiments were "measured"
        bad = [e for e in T['experiments'] if e not in design]
        if bad:
            raise InputError('experiments', 'not in design %r: %s' % (T['design'], ', '.join(bad)))
        design = {e: b for e, b in design.items() if e in T['experiments']}
    from seeddem.gap.designs import skeleton_rows
    rows = [r for r in skeleton_rows(T['design']) if r.experiment in design]
    thetas = thetas_for(T['model'], rows)
    known = {t.name for t in thetas}
    for k in T.get('baseline', {}):
        if k not in known:
            raise InputError('baseline.%s' % k, 'unknown baseline parameter of model %r; accepted: %s%s' % (
                T['model'], ', '.join(sorted(known)), _did_you_mean(k, known)))
    seed = int(T.get('seed', 1))
    reps = dict(DEFAULT_REPLICATES)
    reps.update(T.get('replicates', {}))
    effs = [(e, float(v)) for e, v in T.get('effects', {}).items()]
    reqs, where = [], []
    for exp, block in design.items():
        for pt in block['points']:
            cond = dict(EXPERIMENTS[exp]['defaults'])
            cond.update(block.get('fixed', {}))
            cond.update(pt['conditions'])
            for r in range(int(reps.get(exp, 1))):
                P = scene_params(exp, cond, T.get('baseline', {}), thetas, T['model'], effect=effs or None,
                                 overrides=T.get('overrides'), seed=TRUTH_SEED_BASE + 1000 * seed + r,
                                 tier=T.get('tier', 'smoke'))
                reqs.append((exp, P))
                where.append((exp, pt['id']))
    return design, reqs, where


def synthesize(T, sim, log=sys.stderr):
    """Run the truth and return the observation document."""
    design, reqs, where = truth_requests(T)
    rng = np.random.default_rng(int(T.get('seed', 1)))
    res = sim.run(reqs)
    noise = T.get('noise', {})
    stated = T.get('stated_sd', {})
    doc = {'schema': SCHEMA, 'name': T['name'],
           'description': T.get('description', 'synthetic data from a truth file (gap-synth)'),
           'generated_by': 'seeddem.gap.synth (truth not included: the diagnosis never reads it)',
           'experiments': {}}
    notes = []
    for exp, block in design.items():
        pts = []
        for pt in block['points']:
            got = [res[i] for i, w in enumerate(where) if w == (exp, pt['id'])]
            obs = {}
            for o in pt['observables']:
                vals = []
                each = EXPERIMENTS[exp]['observables'][o].get('each')
                for g in got:
                    if g is None:
                        continue
                    # single-seed tests: every orientation of a truth run is one measured seed
                    vs = each(g) if each is not None else [read_observable(exp, o, g)]
                    for v in vs:
                        sd = float(noise.get(o, 0.0))
                        if sd > 0:
                            v += float(rng.normal(0.0, sd))
                        lo, hi = EXPERIMENTS[exp]['observables'][o]['range']
                        vals.append(round(min(max(v, lo), hi), 6))
                if not vals:       # the "lab" could not measure it (e.g. no pile to fit): no data point
                    notes.append('%s/%s/%s: not measured (every truth run failed)' % (exp, pt['id'], o))
                    continue
                entry = {'values': vals}
                if len(vals) >= 2 and len(set(vals)) == 1:
                    # every value alike (e.g. a seed that rolls away at 0 deg, clipped at the range end): the
                    # scatter says nothing; the truth's noise sd (or stated sd) is written instead
                    entry['sd'] = float(stated.get(o, noise.get(o, 0.0)) or 0.0) or None
                    if entry['sd'] is None:
                        raise InputError('noise.%s' % o, 'all values of %s/%s are equal: give a noise or stated '
                                                        'sd' % (exp, pt['id']))
                if len(vals) < 2:
                    if o not in stated:
                        raise InputError('stated_sd.%s' % o, 'one replicate of %s/%s: the truth file must state '
                                                             'its sd' % (exp, pt['id']))
                    entry['sd'] = float(stated[o])
                obs[o] = entry
            if obs:
                pts.append({'id': pt['id'], 'conditions': pt['conditions'], 'observables': obs})
        if pts:
            doc['experiments'][exp] = {'fixed': block.get('fixed', {}), 'points': pts}
    if notes:
        doc['notes'] = notes
    parse(doc)       # the output must pass the same validation as real data
    return doc


def main(argv=None):
    import argparse
    ap = argparse.ArgumentParser(prog='gap-synth', description=__doc__.split('\n')[0])
    ap.add_argument('truth')
    ap.add_argument('out')
    ap.add_argument('--cache', default='results/gap/_runs')
    ap.add_argument('--jobs', type=int, default=1)
    a = ap.parse_args(argv)
    try:
        T = load_truth(a.truth)
        doc = synthesize(T, Simulator(a.cache, jobs=a.jobs, tier=T['tier'], stop_on_drain=True))
    except InputError as e:
        print(e, file=sys.stderr)
        return 2
    except Drained as e:
        print(e, file=sys.stderr)
        return 3
    atomic_write_json(a.out, doc)
    print('wrote %s' % a.out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
