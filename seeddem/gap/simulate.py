"""Scene runs of the gap diagnosis: experiments x parameters x effects -> run_study (cached, shared).

Every run goes through ``seeddem.study.run_study`` in one shared study directory
(``results/gap/_runs`` by default): a run is named by the hash of its scene parameters, so the same
setting asked by two diagnoses, two validation cases or the synthetic-data generator is simulated once.
One YADE process at a time (jobs=1 by default).

The model side of a diagnosis (``model_table``) is a small design around the start point theta0, per
condition point of the data:
  * centre: theta0, every effect off, ``REPLICATES[scene][0]`` replicate seeds (the simulation noise);
  * one forward finite difference per baseline parameter that acts on the point (``[1]`` replicates);
  * every effect at its probe levels (``[2]`` replicates), theta0 otherwise.
Replicate r uses seed 1 + r at every setting (common random numbers: the same orientations / fill
positions, so differences between settings are not swamped by orientation noise).
"""
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

from ..study import run_study
from .effects import BASE_OFF, EFFECTS, EXPERIMENTS, MODELS, REPLICATES, SCENE_FIXED, SINGLE_SCENES

DEFAULT_CACHE = Path('results/gap/_runs')


def materials_of(rows):
    return sorted({r.conditions.get('wall_material', 'steel') for r in rows})


def thetas_for(model, rows):
    return MODELS[model]['thetas'](materials_of(rows))


def scene_params(exp, conditions, theta, thetas, model, effect=None, overrides=None, seed=1):
    """Scene parameters of one run. theta: {name: value} (missing names: their start value)."""
    scene = EXPERIMENTS[exp]['scene']
    P = dict(SCENE_FIXED[scene])
    P.update(BASE_OFF)
    P.update(MODELS[model]['fixed'])
    for k, v in conditions.items():
        P[k] = v
    for t in thetas:
        if t.applies(scene, conditions):
            for s in t.sets:
                P[s] = float(theta.get(t.name, t.start))
    effs = [] if effect is None else ([effect] if isinstance(effect[0], str) else list(effect))
    for name, level in effs:
        if level:
            EFFECTS[name].apply(P, float(level), scene)
    for ov in overrides or ():
        when = ov.get('when', {})
        if all((exp if k == 'experiment' else conditions.get(k)) == v for k, v in when.items()):
            P.update(ov['params'])
    P['seed'] = int(seed)
    return {k: v for k, v in P.items() if v is not None}


def _run_name(exp, P):
    h = hashlib.sha256(json.dumps(P, sort_keys=True).encode()).hexdigest()[:14]
    return '%s-%s' % (exp, h)


class Simulator:
    """Runs scene settings through run_study and reads the observables. ``calls`` counts the runs asked,
    ``simulated`` those actually simulated (not in the cache), ``wall_s`` their wall time."""

    def __init__(self, cache_dir=DEFAULT_CACHE, jobs=1, timeout=900, log=sys.stderr):
        self.cache_dir = Path(cache_dir)
        self.jobs, self.timeout, self.log = jobs, timeout, log
        self.asked = set()
        self.simulated = 0
        self.wall_s = 0.0
        self.failures = {}
        self.cost_s = {}         # run name -> its wall time (cached runs: when it was simulated)

    def run(self, requests):
        """requests: list of (exp, params). Returns a list of result dicts (None for a failed run)."""
        by_scene = {}
        for exp, P in requests:
            by_scene.setdefault(EXPERIMENTS[exp]['scene'], {})[_run_name(exp, P)] = P
        results = {}
        for scene in list(by_scene):
            # a run that failed deterministically (the scene wrote a 'failed' result for these very
            # parameters: e.g. a pile that never comes to rest) is not run again: it stays failed
            for n in list(by_scene[scene]):
                f = self.cache_dir / 'runs' / n / 'result.json'
                try:
                    d = json.loads(f.read_text()) if f.exists() else None
                except ValueError:
                    d = None
                if d and d.get('status') == 'failed':
                    self.failures[n] = d.get('reason', 'failed')
                    results[n] = None
                    self.asked.add(n)
                    del by_scene[scene][n]
        for scene, runs in by_scene.items():
            if not runs:
                continue
            before = {n for n in runs if (self.cache_dir / 'runs' / n / 'result.json').exists()}
            rr = run_study(scene, sorted(runs.items()), self.cache_dir, jobs=self.jobs, timeout=self.timeout,
                           log=self.log)
            for name, r in rr.items():
                self.asked.add(name)
                if name not in before:
                    self.simulated += 1
                    self.wall_s += float(r.wall_time_s or 0.0)
                if r.ok:
                    results[name] = r.result
                    self.cost_s[name] = float(r.result.get('wall_time_s') or r.wall_time_s or 0.0)
                else:
                    self.failures[name] = r.reason
                    results[name] = None
        out = []
        for exp, P in requests:
            out.append(results[_run_name(exp, P)])
        return out


def read_observable(exp, obs, result):
    return float(EXPERIMENTS[exp]['observables'][obs]['read'](result))


def point_groups(rows):
    """(experiment, point) -> (conditions, [observables])"""
    g = {}
    for r in rows:
        c, o = g.setdefault((r.experiment, r.point), (r.conditions, []))
        o.append(r.observable)
    return g


def model_table(rows, model, sim, effects=None):
    """Simulate the model-side design for these data rows. Returns a dict of numpy arrays, one entry per
    row (same order as rows):
      f0 (n,), sim_sd (n,) replicate sd at the centre, R0 (n,) centre replicates,
      J (n, p) finite-difference sensitivities per baseline parameter, Rfd (p,),
      effects: {name: {'levels': [...], 'delta': (n, L) signature at each level, 'R': replicates}},
      thetas, theta0, n_runs."""
    thetas = thetas_for(model, rows)
    effects = list(EFFECTS) if effects is None else list(effects)
    groups = point_groups(rows)
    reqs, index = [], []          # index: (key, slot) -> request indices

    def add(tag, exp, cond, theta, effect, R):
        ids = []
        for r in range(R):
            P = scene_params(exp, cond, theta, thetas, model, effect=effect, seed=1 + r)
            ids.append(len(reqs))
            reqs.append((exp, P))
        index.append((tag, ids))
        return ids

    plan = {}
    for (exp, pt), (cond, obs) in groups.items():
        scene = EXPERIMENTS[exp]['scene']
        R0, Rfd, Rp = REPLICATES[scene]
        plan[(exp, pt)] = {'c': add(None, exp, cond, {}, None, R0), 'fd': {}, 'eff': {}}
        for t in thetas:
            if t.acts(scene, cond):
                plan[(exp, pt)]['fd'][t.name] = add(None, exp, cond, {t.name: t.start + t.step}, None, Rfd)
        for e in effects:
            if e == 'wall_friction' and scene in SINGLE_SCENES and \
                    any('mus_seed_wall' in t.sets and t.acts(scene, cond) for t in thetas):
                continue       # one seed on a plate: dmu_wall is exactly a shift of a baseline parameter
            for lv in EFFECTS[e].probes_for(scene):
                plan[(exp, pt)]['eff'][(e, lv)] = add(None, exp, cond, {}, (e, lv), Rp)
    res = sim.run(reqs)

    def vals(exp, obs, ids):
        v = []
        for i in ids:
            if res[i] is not None:
                try:
                    v.append(read_observable(exp, obs, res[i]))
                except (KeyError, TypeError, ValueError):
                    pass
        return v

    n, p = len(rows), len(thetas)
    f0, sd, R0 = np.zeros(n), np.zeros(n), np.zeros(n)
    J = np.zeros((n, p))
    Rfd = np.ones(p)
    eff = {e: {'levels': sorted({lv for sc in (EXPERIMENTS[x]['scene'] for x in EXPERIMENTS)
                                 for lv in EFFECTS[e].probes_for(sc)}), 'delta': None, 'R': 1}
           for e in effects}
    for e in effects:
        eff[e]['delta'] = np.zeros((n, len(eff[e]['levels'])))
        eff[e]['missing'] = []
    missing = []
    for i, r in enumerate(rows):
        pl = plan[(r.experiment, r.point)]
        c = vals(r.experiment, r.observable, pl['c'])
        if not c:
            missing.append(r.key)
            f0[i] = np.nan
            continue
        f0[i] = np.mean(c)
        R0[i] = len(c)
        # noise of ONE run's value: the within-run scatter of its orientations (single-seed tests: many
        # drops / tilts per run), else the scatter between replicate runs (the lift: fills)
        se_fn = EXPERIMENTS[r.experiment]['observables'][r.observable].get('se')
        within = [se_fn(res[k]) for k in pl['c'] if res[k] is not None] if se_fn else []
        within = [w for w in within if w is not None]
        if within:
            sd[i] = float(np.sqrt(np.mean(np.square(within))))
        else:
            sd[i] = np.std(c, ddof=1) if len(c) > 1 else 0.0
        for j, t in enumerate(thetas):
            if t.name in pl['fd']:
                ids = pl['fd'][t.name]
                v = vals(r.experiment, r.observable, ids)
                # common random numbers: difference of the replicates with the same seeds
                cc = c[:len(v)]
                if v:
                    J[i, j] = (np.mean(v) - np.mean(cc)) / t.step
                    Rfd[j] = max(1, len(v))
        for e in effects:
            levels = eff[e]['levels']
            scene = EXPERIMENTS[r.experiment]['scene']
            if e == 'wall_friction' and scene in SINGLE_SCENES:
                jw = [j for j, t in enumerate(thetas) if 'mus_seed_wall' in t.sets and t.name in pl['fd']]
                if jw:         # the signature is the baseline parameter's own sensitivity times the level
                    eff[e]['delta'][i, :] = J[i, jw[0]] * np.asarray(levels, float)
                    continue
            for k, lv in enumerate(levels):
                ids = pl['eff'].get((e, lv))
                if ids is None:
                    if EFFECTS[e].probes_for(scene):   # this scene probes other levels: interpolate later
                        eff[e]['delta'][i, k] = np.nan
                    continue
                v = vals(r.experiment, r.observable, ids)
                if not v:
                    eff[e]['delta'][i, k] = np.nan
                    eff[e]['missing'].append(r.key)
                    continue
                eff[e]['delta'][i, k] = np.mean(v) - np.mean(c[:len(v)])
                eff[e]['R'] = max(eff[e]['R'], len(v))
    # levels a scene did not probe: linear in the level through 0 and the scene's own probes
    for e in effects:
        lv = np.array(eff[e]['levels'], float)
        D = eff[e]['delta']
        for i in range(n):
            bad = np.isnan(D[i])
            if bad.any() and (~bad).any():
                xs = np.concatenate([[0.0], lv[~bad]])
                ys = np.concatenate([[0.0], D[i, ~bad]])
                D[i, bad] = np.interp(lv[bad], xs, ys, right=np.nan)
                still = np.isnan(D[i])
                if still.any():          # beyond the last probe: the slope of the last segment
                    slope = ys[-1] / xs[-1] if len(xs) == 2 else (ys[-1] - ys[-2]) / (xs[-1] - xs[-2])
                    D[i, still] = ys[-1] + slope * (lv[still] - xs[-1])
            elif bad.all():
                D[i] = 0.0
    return {'f0': f0, 'sim_sd': sd, 'R0': R0, 'Rp': np.array([float(REPLICATES[EXPERIMENTS[r.experiment]['scene']][2])
                                                           for r in rows]), 'J': J, 'Rfd': Rfd, 'effects': eff, 'thetas': thetas,
            'theta0': np.array([t.start for t in thetas]), 'missing': missing, 'n_requests': len(reqs),
            'n_unique_runs': len({_run_name(x, P) for x, P in reqs})}
