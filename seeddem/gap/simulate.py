"""Scene runs of the gap diagnosis: experiments x parameters x effects -> run_study (cached, shared).

Every run goes through ``seeddem.runs.study.run_study`` in one shared study directory
(``results/gap/_runs`` by default): a run is named by the hash of its scene parameters, so the same
setting asked by two diagnoses, two validation cases or the synthetic-data generator is simulated once.
One YADE process at a time (jobs=1 by default).

The model side of a diagnosis (``model_table``) is a small design around the start point theta0, per
condition point of the data:
  * centre: theta0, every effect off, ``REPLICATES[scene][0]`` replicate seeds (the simulation noise);
  * one forward finite difference per baseline parameter that acts on the point (``[1]`` replicates);
  * every effect at its probe levels (``[2]`` replicates), theta0 otherwise.
Replicate r uses seed 1 + r at every setting. In the single-seed tests that gives common random numbers (the
same start orientations), so a difference between settings is taken replicate by replicate. In the lift it
does not (``NO_CRN_SCENES``: a fill is chaotic, the same seed at another setting is an independent fill):
there every setting uses all its cached model-side fills (any seed, not only the ones asked), differences are
taken against the mean of all centre fills, the fill noise (sd and correlation between the observables of a
point) is pooled over every cached replicate group of the tier, and the finite-difference noise of J is
returned (``J_sd``) for the total sigma.
"""
import hashlib
import json
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from seeddem.runs.study import done_results, run_study
from seeddem.gap import diagnose as D
from seeddem.gap.effects import BASE_OFF, EFFECTS, EXPERIMENTS, MODELS, NO_CRN_SCENES, REPLICATES, SINGLE_SCENES, check_tier, fixed_settings, scene_fixed

DEFAULT_CACHE = Path('results/gap/_runs')
TIMEOUT_S = {'smoke': 900, 'quick': 7200}
TRUTH_SEED_BASE = 100000     # truth runs (gap-synth) use seeds from here up; the model side never reads them


def materials_of(rows):
    return sorted({r.conditions.get('wall_material', 'steel') for r in rows})


def thetas_for(model, rows):
    return MODELS[model]['thetas'](materials_of(rows))


def scene_params(exp, conditions, theta, thetas, model, effect=None, overrides=None, seed=1, tier='smoke'):
    """Scene parameters of one run at a tier of the diagnosis (effects.TIERS). theta: {name: value} (missing
    names: their start value)."""
    scene = EXPERIMENTS[exp]['scene']
    P = fixed_settings(scene, conditions, tier)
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


def setting_key(exp, P):
    """A run's setting without its seed: replicates of one setting share it (floats to 12 digits: a value
    read back from params.json and the same value recomputed compare equal)."""
    return exp, json.dumps({k: float('%.12g' % v) if isinstance(v, float) else v for k, v in P.items()
                            if k not in ('seed', 'output')}, sort_keys=True)


def read_cache(cache_dir):
    """{run name: (experiment, params, result)} of every run in a run cache with a readable result."""
    out = {}
    for f in sorted((Path(cache_dir) / 'runs').glob('*/params.json')):
        try:
            P = json.loads(f.read_text())
            d = json.loads((f.parent / 'result.json').read_text())
        except (OSError, ValueError):
            continue
        out[f.parent.name] = (f.parent.name.split('-')[0], P, d)
    return out


def failure_summary(failures):
    """'n x reason; ...' of {run: reason}, most frequent first (each reason's first line)."""
    why = Counter(str(v).split('\n')[0][:80] for v in failures.values())
    return '; '.join('%d x %s' % (n, w) for w, n in why.most_common())


def by_scene(requests):
    """{scene script: {run name: params}} of (experiment, params) requests, repeats merged."""
    out = {}
    for exp, P in requests:
        out.setdefault(EXPERIMENTS[exp]['scene'], {})[_run_name(exp, P)] = P
    return out


def cached_failures(cache_dir, names):
    """{name: reason} of the runs whose cached result says 'failed' for these very parameters (a pile that
    never comes to rest): deterministic, so they are not run again."""
    out = {}
    for n in names:
        f = Path(cache_dir) / 'runs' / n / 'result.json'
        try:
            d = json.loads(f.read_text()) if f.exists() else None
        except ValueError:
            d = None
        if d and d.get('status') == 'failed':
            out[n] = d.get('reason', 'failed')
    return out


def reusable(scene, runs, cache_dir):
    """The names of {name: params} that run_study would not simulate again: a done result at this code
    version in the cache or the catalogue (a restored archive, another study). Nothing is queued."""
    return {n for n, r in done_results(scene, sorted(runs.items()), cache_dir, register=False).items() if r.ok}


def adopt_done(requests, cache_dir):
    """(done, copied): the names of the requested runs a gap command would reuse, not simulate (a run failed
    in the cache is not among them), and how many of them were copied into the cache from the catalogue."""
    done, copied = set(), 0
    for scene, runs in by_scene(requests).items():
        failed = cached_failures(cache_dir, list(runs))
        had = {n for n in runs if (Path(cache_dir) / 'runs' / n / 'result.json').exists()}
        ok = reusable(scene, {n: P for n, P in runs.items() if n not in failed}, cache_dir)
        done |= ok
        copied += len(ok - had)
    return done, copied


class Drained(Exception):
    """Runs a command needs were not started because the study was drained (``<cache>/DRAIN``): what follows
    would be computed without them, so the command stops; the finished runs stay in the cache."""

    def __init__(self, names, cache_dir):
        self.names = sorted(names)
        super().__init__('drained: %d run(s) not started because %s exists; the finished runs are cached. Remove '
                         'it and run the same command again to continue (nothing finished is simulated again)'
                         % (len(self.names), Path(cache_dir) / 'DRAIN'))


def drained_names(failures):
    """The runs of {run: reason} that a drain kept from starting (study.drained)."""
    return [n for n, why in failures.items() if str(why).startswith('not run: drained')]


class Simulator:
    """Runs scene settings through run_study and reads the observables. ``calls`` counts the runs asked,
    ``simulated`` those actually simulated (not in the cache), ``wall_s`` their wall time. ``tier``: the
    diagnosis's tier (effects.TIERS), the fixed settings of every run it asks for; ``offline``: nothing is
    simulated (a report rebuilt from archived runs); ``stop_on_drain``: a drained run raises Drained instead of
    counting as failed (a diagnosis on part of its runs would be a wrong answer, not a provisional one);
    ``archive_to``: an archive directory every finished run is packed into at once (run_study's)."""

    def __init__(self, cache_dir=DEFAULT_CACHE, jobs=1, timeout=None, log=sys.stderr, tier='smoke', offline=False,
                 stop_on_drain=False, archive_to=None):
        self.cache_dir = Path(cache_dir)
        self.tier = check_tier(tier)
        # per run: a smoke lift takes ~1 min, a quick one 10-25 (cohesion's PyRunner: 25 min alone, ~45 beside
        # three other jobs); a few times that is a hang
        self.jobs, self.timeout, self.log = jobs, timeout or TIMEOUT_S[self.tier], log
        self.offline = offline   # True: every run from the cache or a restored archive (study.done_results)
        self.stop_on_drain = stop_on_drain
        self.archive_to = archive_to
        self.asked = set()
        self.simulated = 0
        self.wall_s = 0.0
        self.failures = {}
        self.cost_s = {}         # run name -> its wall time (cached runs: when it was simulated)
        self._index = None       # setting key -> (params, {seed: result}) of the cached model-side runs

    def _cached(self):
        """Every finished model-side run of the cache, by setting (read once; re-read after new runs)."""
        if self._index is None:
            self._index = {}
            for name, (exp, P, d) in read_cache(self.cache_dir).items():
                seed = P.get('seed')
                if d.get('status') != 'done' or not isinstance(seed, int) or seed >= TRUTH_SEED_BASE:
                    continue
                P = {k: v for k, v in P.items() if k != 'output'}
                self._index.setdefault(setting_key(exp, P), (P, {}))[1][seed] = d
        return self._index

    def replicates(self, exp, P):
        """{seed: result} of every cached model-side run of P's setting (any seed)."""
        return dict(self._cached().get(setting_key(exp, P), (None, {}))[1])

    def replicate_groups(self, exp):
        """[(params, {seed: result})] of every cached setting of exp with >= 2 model-side replicates."""
        return [g for (x, _), g in self._cached().items() if x == exp and len(g[1]) >= 2]

    def run(self, requests):
        """requests: list of (exp, params). Returns a list of result dicts (None for a failed run)."""
        scenes = by_scene(requests)
        results = {}
        for runs in scenes.values():
            for n, why in cached_failures(self.cache_dir, list(runs)).items():
                self.failures[n] = why
                results[n] = None
                self.asked.add(n)
                del runs[n]
        for scene, runs in scenes.items():
            if not runs:
                continue
            before = set() if self.offline else reusable(scene, runs, self.cache_dir)   # not simulated again
            # offline: only what the cache or a restored archive holds; a run it lacks (failed when it ran --
            # failed runs are not archived -- or never run) counts as failed, named in the failures
            rr = (done_results(scene, sorted(runs.items()), self.cache_dir) if self.offline else
                  run_study(scene, sorted(runs.items()), self.cache_dir, jobs=self.jobs, timeout=self.timeout,
                            log=self.log, archive_to=self.archive_to))
            for name, r in rr.items():
                self.asked.add(name)
                if name not in before and not self.offline:
                    self.simulated += 1
                    self.wall_s += float(r.wall_time_s or 0.0)
                if r.ok:
                    results[name] = r.result
                    self.cost_s[name] = float(r.result.get('wall_time_s') or r.wall_time_s or 0.0)
                else:
                    self.failures[name] = 'not in the cache or archive (offline)' if self.offline else r.reason
                    results[name] = None
            self._index = None
        stopped = drained_names({n: self.failures.get(n) for n in results if results[n] is None})
        if self.stop_on_drain and stopped:
            raise Drained(stopped, self.cache_dir)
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


def model_requests(rows, model, tier='smoke', effects=None):
    """The model side's runs for these data rows, before any is simulated (they depend on the rows' points,
    not on their values). Returns (requests [(experiment, params)], plan {(experiment, point): {'c': ids,
    'fd': {theta: ids}, 'eff': {(effect, level): ids}}} of request indices, thetas)."""
    thetas = thetas_for(model, rows)
    effects = list(EFFECTS) if effects is None else list(effects)
    reqs = []

    def add(exp, cond, theta, effect, R):
        ids = []
        for r in range(R):
            ids.append(len(reqs))
            reqs.append((exp, scene_params(exp, cond, theta, thetas, model, effect=effect, seed=1 + r, tier=tier)))
        return ids

    plan = {}
    for (exp, pt), (cond, obs) in point_groups(rows).items():
        scene = EXPERIMENTS[exp]['scene']
        R0, Rfd, Rp = REPLICATES[scene]
        plan[(exp, pt)] = {'c': add(exp, cond, {}, None, R0), 'fd': {}, 'eff': {}}
        for t in thetas:
            if t.acts(scene, cond, tier):
                plan[(exp, pt)]['fd'][t.name] = add(exp, cond, {t.name: t.start + t.step_for(scene)}, None, Rfd)
        for e in effects:
            if e == 'wall_friction' and scene in SINGLE_SCENES and \
                    any('mus_seed_wall' in t.sets and t.acts(scene, cond, tier) for t in thetas):
                continue       # one seed on a plate: dmu_wall is exactly a shift of a baseline parameter
            for lv in EFFECTS[e].probes_for(scene):
                plan[(exp, pt)]['eff'][(e, lv)] = add(exp, cond, {}, (e, lv), Rp)
    return reqs, plan, thetas


def model_table(rows, model, sim, effects=None):
    """Simulate the model-side design for these data rows. Returns a dict of numpy arrays, one entry per
    row (same order as rows):
      f0 (n,), sim_sd (n,) noise of one run, R0 (n,) centre replicates, Rp (n,) probe replicates,
      J (n, p) finite-difference sensitivities per baseline parameter, Rfd (p,), J_sd (n, p) the noise of J
      (0 where common random numbers hold), noise_corr (n, n) correlation of the run noise between rows,
      noise_dof (n,) degrees of freedom of sim_sd, noise_groups (n,) replicate groups pooled,
      effects: {name: {'levels': [...], 'delta': (n, L) signature at each level (NaN: unknown, its probe
      failed), 'R': replicates}}, lift_row (n,) True where the row's scene has no common random numbers
      (the lift), thetas, theta0, n_runs."""
    tier = getattr(sim, 'tier', 'smoke')
    effects = list(EFFECTS) if effects is None else list(effects)
    groups = point_groups(rows)
    reqs, plan, thetas = model_requests(rows, model, tier, effects)
    res = sim.run(reqs)
    # the lift: every cached model-side fill of a setting counts, not only the seeds asked
    cached = getattr(sim, 'replicates', None)

    def got(exp, ids):
        """Results of a slot (failed runs left out), plus, where common random numbers do not hold, every
        other cached replicate of the same setting."""
        out = {reqs[i][1]['seed']: res[i] for i in ids if res[i] is not None}
        if EXPERIMENTS[exp]['scene'] in NO_CRN_SCENES and cached is not None and ids:
            for sd_, r in sorted(cached(exp, reqs[ids[0]][1]).items()):
                out.setdefault(sd_, r)
        return [out[k] for k in sorted(out)]

    def vals(exp, obs, results):
        v = []
        for r in results:
            try:
                v.append(read_observable(exp, obs, r))
            except (KeyError, TypeError, ValueError):
                pass
        return v

    n, p = len(rows), len(thetas)
    f0, sd, R0, Rp = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    J, J_sd = np.zeros((n, p)), np.zeros((n, p))
    corr, dof, ngroups = np.eye(n), np.full(n, np.nan), np.zeros(n)
    Rfd = np.ones(p)
    eff = {e: {'levels': sorted({lv for sc in (EXPERIMENTS[x]['scene'] for x in EXPERIMENTS)
                                 for lv in EFFECTS[e].probes_for(sc)}), 'delta': None, 'R': 1}
           for e in effects}
    for e in effects:
        eff[e]['delta'] = np.zeros((n, len(eff[e]['levels'])))
        eff[e]['missing'] = []
    noise = {(exp, pt): _pooled_fill_noise(sim, exp, reqs[plan[(exp, pt)]['c'][0]][1], obs, tier,
                                           {setting_key(exp, reqs[ids[0]][1]): got(exp, ids)
                                            for ids in _slots(plan[(exp, pt)]) if ids})
             for (exp, pt), (cond, obs) in groups.items() if EXPERIMENTS[exp]['scene'] in NO_CRN_SCENES}
    missing = []
    for i, r in enumerate(rows):
        pl = plan[(r.experiment, r.point)]
        scene = EXPERIMENTS[r.experiment]['scene']
        crn = scene not in NO_CRN_SCENES
        cres = got(r.experiment, pl['c'])
        c = vals(r.experiment, r.observable, cres)
        if not c:
            missing.append(r.key)
            f0[i] = np.nan
            continue
        f0[i] = np.mean(c)
        R0[i] = len(c)
        Rp[i] = REPLICATES[scene][2] if crn else np.inf      # the lift: the fewest fills of its probes
        # noise of ONE run's value: the within-run scatter of its orientations (single-seed tests: many
        # drops / tilts per run), else the scatter between fills pooled over every replicate group (the lift)
        se_fn = EXPERIMENTS[r.experiment]['observables'][r.observable].get('se')
        within = [se_fn(x) for x in cres] if se_fn else []
        within = [w for w in within if w is not None]
        if within:
            sd[i] = float(np.sqrt(np.mean(np.square(within))))
        elif not crn:
            N = noise[(r.experiment, r.point)]
            j = N['obs'].index(r.observable)
            sd[i], dof[i], ngroups[i] = N['sd'][j], N['dof'], N['groups']
            for k, r2 in enumerate(rows):
                if (r2.experiment, r2.point) == (r.experiment, r.point) and r2.observable in N['obs']:
                    corr[i, k] = N['corr'][j, N['obs'].index(r2.observable)]
        else:
            sd[i] = np.std(c, ddof=1) if len(c) > 1 else 0.0
            dof[i] = len(c) - 1

        def delta(v):
            # common random numbers: the replicates with the same seeds; else the mean of every centre fill
            return np.mean(v) - (np.mean(c[:len(v)]) if crn else f0[i])
        for j, t in enumerate(thetas):
            if t.name in pl['fd']:
                v = vals(r.experiment, r.observable, got(r.experiment, pl['fd'][t.name]))
                if v:
                    J[i, j] = delta(v) / t.step_for(scene)
                    Rfd[j] = max(1, len(v))
                    if not crn:      # two independent means: their noise is in J (and so in sigma)
                        J_sd[i, j] = sd[i] * np.sqrt(1.0 / len(v) + 1.0 / len(c)) / t.step_for(scene)
        for e in effects:
            levels = eff[e]['levels']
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
                v = vals(r.experiment, r.observable, got(r.experiment, ids))
                if not v:
                    eff[e]['delta'][i, k] = np.nan
                    eff[e]['missing'].append(r.key)
                    continue
                eff[e]['delta'][i, k] = delta(v)
                eff[e]['R'] = max(eff[e]['R'], len(v))
                if not crn:
                    Rp[i] = min(Rp[i], len(v))
    # levels a scene did not probe: linear in the level through 0 and the scene's own probes; a row whose
    # every probe failed stays NaN (unknown: the diagnosis scores the candidate without it, never as 0)
    for e in effects:
        lv = np.array(eff[e]['levels'], float)
        D_ = eff[e]['delta']
        for i in range(n):
            bad = np.isnan(D_[i])
            if bad.any() and (~bad).any():
                xs = np.concatenate([[0.0], lv[~bad]])
                ys = np.concatenate([[0.0], D_[i, ~bad]])
                D_[i, bad] = np.interp(lv[bad], xs, ys, right=np.nan)
                still = np.isnan(D_[i])
                if still.any():          # beyond the last probe: the slope of the last segment
                    slope = ys[-1] / xs[-1] if len(xs) == 2 else (ys[-1] - ys[-2]) / (xs[-1] - xs[-2])
                    D_[i, still] = ys[-1] + slope * (lv[still] - xs[-1])
    Rp = np.where(np.isinf(Rp), [REPLICATES[EXPERIMENTS[r.experiment]['scene']][2] for r in rows], Rp)
    return {'f0': f0, 'sim_sd': sd, 'R0': R0, 'Rp': np.maximum(Rp, 1.0), 'J': J, 'J_sd': J_sd, 'Rfd': Rfd,
            'lift_row': np.array([EXPERIMENTS[r.experiment]['scene'] in NO_CRN_SCENES for r in rows]),
            'noise_corr': corr, 'noise_dof': dof, 'noise_groups': ngroups, 'effects': eff, 'thetas': thetas,
            'theta0': np.array([t.start for t in thetas]), 'missing': missing, 'n_requests': len(reqs),
            'n_unique_runs': len({_run_name(x, P) for x, P in reqs})}


def _slots(pl):
    return [pl['c']] + list(pl['fd'].values()) + list(pl['eff'].values())


def _pooled_fill_noise(sim, exp, P0, obs, tier, own):
    """Fill-to-fill noise of a lift point: the covariance of its observables pooled over every replicate
    group of the cache at the same tier (the tier's fixed settings of P0; any physics, any condition) and over
    the point's own slots (own: {setting key: results}). Returns dict(obs, sd, corr (shrunk:
    D.shrink_correlation), dof, groups)."""
    fixed = {k: P0.get(k) for k in scene_fixed(EXPERIMENTS[exp]['scene'], tier)}
    groups = {}
    for P, reps in getattr(sim, 'replicate_groups', lambda x: [])(exp):
        if all(P.get(k) == v for k, v in fixed.items()):
            groups[setting_key(exp, P)] = list(reps.values())
    for key, results in own.items():          # a simulator without a cache index: the slots asked
        if len(results) > len(groups.get(key, ())):
            groups[key] = results
    mats = []
    for results in groups.values():
        X = []
        for r in results:
            try:
                X.append([read_observable(exp, o, r) for o in obs])
            except (KeyError, TypeError, ValueError):
                pass
        if len(X) >= 2:
            mats.append(np.array(X))
    cov, nu = D.pooled_covariance(mats, len(obs))
    sd = np.sqrt(np.diag(cov)) if nu else np.zeros(len(obs))
    R = cov / np.outer(sd, sd) if nu and np.all(sd > 0) else np.eye(len(obs))
    return dict(obs=list(obs), sd=sd, corr=D.shrink_correlation(R, nu), dof=nu, groups=len(mats))
