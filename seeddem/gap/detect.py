"""The detectability rule of the validation suite (plan item P5 of docs/GAP_DIAGNOSIS_ANALYSIS.md).

A truth level is used in the suite only if its effect is detectable on the design: the level is the smallest
in the effect's range whose compensated non-centrality lambda reaches LAMBDA_DETECT, "high" the smallest
reaching LAMBDA_HIGH (or the range maximum). lambda is computed from the MODEL side only (the diagnosis's
surrogate: centre, finite differences, effect probes, the pooled run noise) and the design's measurement plan
(which experiments, the measurement noise, the replicates: a truth file without its effects), never from truth
data:

    lambda(s) = | (I - P) W g(s) |^2  -  (s / p)^2 tr( (I - P) W S W^T (I - P)^T )

W the whitener of the total covariance the diagnosis uses (expected measurement se + model noise), g(s) the
effect's surrogate signature at level s and P the projector onto what the pinned baseline parameters can absorb.
It is the chi2 the effect adds to the baseline fit's expectation when nothing else is wrong. The second term
removes the bias of the first: a lift signature is a difference of fill means (no common random numbers), so
|.|^2 of it carries the expected square of that difference's own noise S (the lift rows' model noise, p the
lift probe level; the signature is linear through 0, g(s) = (s / p) g(p) there). Without it a signature of
pure fill noise reads as lambda ~ 5 at the top of size_dispersion's range, and the rule called size_dispersion
detectable (lambda 22.1) where the truth data's chi2 came out only ~2-4 above the null's
(docs/GAP_DIAGNOSIS_ANALYSIS.md section 7). Single-seed signatures have common random numbers: no term.

Fixed thresholds (never tuned per case):
  LAMBDA_DETECT = 20.7: 90 % power of the baseline chi2 test at alpha 0.01 on 4 dof (6 observables, 2 baseline
                  parameters: the synthetic design before its random-pose incline point; with it, 5 dof, the same
                  power needs 22.0. The threshold stays fixed: no suite level lies between the two)
  LAMBDA_HIGH = 60
An effect whose lambda stays below LAMBDA_DETECT over its whole range is "not detectable on this design": the
suite reports it as its own class (not a miss), with the number of lift fills per point that would make it
detectable, if some up to MAX_FILLS would.
"""
import math

import numpy as np

from seeddem.gap import diagnose as D
from seeddem.gap.effects import EFFECTS, EXPERIMENTS, NO_CRN_SCENES, fixed_settings

LAMBDA_DETECT = 20.7
LAMBDA_HIGH = 60.0
GRID = 241                      # levels searched over a continuous effect's range
LEVEL_STEP = 0.005              # continuous levels are rounded UP to this step (lambda stays >= the threshold)
MAX_FILLS = 40                  # the largest number of lift fills per point a hint proposes
FILLS_TRIED = (5, 10, 20, MAX_FILLS)
NOT_DETECTABLE = 'not detectable on this design'


def expected_se(rows, table, truth):
    """The standard error each data row will have under the truth file's measurement plan, from the model
    side's run noise and the plan's noise / stated sd / replicates (never from truth runs):
      single-seed tests: every start orientation of a run is one measured seed (n_orientations per run), so
        se = sqrt(n_o sim_sd^2 + noise^2) / sqrt(n_o R)  (sim_sd: the model's within-run se of one run);
      the lift: one fill = one trial; R = 1 -> the stated sd; R >= 2 -> sqrt(fill_sd^2 + noise^2) / sqrt(R)."""
    reps = dict({'incline': 1, 'drop': 1, 'lift': 1}, **truth.get('replicates', {}))
    noise, stated = truth.get('noise', {}), truth.get('stated_sd', {})
    se = np.zeros(len(rows))
    for i, r in enumerate(rows):
        R = max(1, int(reps.get(r.experiment, 1)))
        nz = float(noise.get(r.observable, 0.0))
        sd = float(table['sim_sd'][i])
        scene = EXPERIMENTS[r.experiment]['scene']
        if scene in NO_CRN_SCENES:
            se[i] = float(stated.get(r.observable, nz)) if R == 1 else math.sqrt(sd * sd + nz * nz) / math.sqrt(R)
        else:
            n_o = int(fixed_settings(scene, r.conditions).get('n_orientations', 1))
            se[i] = math.sqrt(n_o * sd * sd + nz * nz) / math.sqrt(n_o * R)
    return se


def noncentrality(table, se, effect, levels, keep=None, clip=True):
    """lambda(s) of one effect at each of levels (see the module doc). table: simulate.model_table's output,
    se: expected_se. Rows whose signature is unknown (a failed probe) take no part, as in diagnose."""
    keep = ~np.isnan(table['f0']) if keep is None else keep
    scale = np.array([t.scale for t in table['thetas']])
    Jsc = table['J'][keep] * scale[None, :]
    C = D.covariance(se[keep], table['sim_sd'][keep], table['R0'][keep], table['Rp'][keep],
                     table['noise_corr'][np.ix_(keep, keep)])
    E = table['effects'][effect]
    delta = np.asarray(E['delta'], float)[keep]
    known = ~np.isnan(delta).any(axis=1)
    if not known.any() or not len(E['levels']):
        return np.zeros(len(levels))
    W = D.whitener(C[np.ix_(known, known)])
    Js = W @ Jsc[known]
    ident = D.identifiability(Js, [t.name for t in table['thetas']])
    P = D.projector_out(Js, ident['V'], ident['pinned'])
    g = D.effect_curve(E['levels'], np.where(known[:, None], delta, 0.0))
    bias = signature_noise(table, keep, known, P @ W, effect)
    lam = np.array([float(np.sum((P @ (W @ g(s)[known])) ** 2)) - bias(s) for s in levels])
    # the unbiased estimate falls below 0 where the signature is all noise: the non-centrality is then 0
    return np.maximum(lam, 0.0) if clip else lam


def signature_noise(table, keep, known, A, effect):
    """s -> E |A n(s)|^2 for the noise n(s) of the lift rows' signature at level s: n(p) has the covariance of
    (mean of Rp probe fills - mean of R0 centre fills), corr * sd sd^T (1/R0 + 1/Rp) (the pooled fill noise),
    and n(s) = (s / p) n(p) with p the effect's lift probe level. 0 when the lift has no probe."""
    lift_probes = EFFECTS[effect].lift_probes
    lift = np.asarray(table['lift_row'], bool)[keep][known]
    if not lift_probes or not lift.any():
        return lambda s: 0.0
    sd = D.total_sigma(np.zeros(int(known.sum())), table['sim_sd'][keep][known], table['R0'][keep][known],
                       table['Rp'][keep][known])
    sd = np.where(lift, sd, 0.0)
    S = table['noise_corr'][np.ix_(keep, keep)][np.ix_(known, known)] * np.outer(sd, sd)
    t = float(np.trace(A @ S @ A.T))
    p = float(lift_probes[-1])
    return lambda s: t * (float(s) / p) ** 2


def _first(levels, lam, thr):
    for s, l in zip(levels, lam):
        if l >= thr:
            return float(s), float(l)
    return None, None


def rule_levels(table, rows, truth, effect):
    """The rule's levels of one effect on this design. Returns dict(effect, detectable, low, high, lam_low,
    lam_high, lam_max, lam_at (a function: lambda at a level), fills_needed, hint)."""
    ef = EFFECTS[effect]
    if ef.discrete:
        levels = np.arange(1, int(round(ef.hi)) + 1, dtype=float)
    else:
        levels = np.linspace(ef.hi / (GRID - 1), ef.hi, GRID - 1)
    se = expected_se(rows, table, truth)
    lam = noncentrality(table, se, effect, levels)

    def lam_at(s):
        return float(noncentrality(table, se, effect, [float(s)])[0])
    lo, l_lo = _first(levels, lam, LAMBDA_DETECT)
    hi, l_hi = _first(levels, lam, LAMBDA_HIGH)
    if not ef.discrete:
        if lo is not None:
            lo = min(ef.hi, math.ceil(lo / LEVEL_STEP - 1e-9) * LEVEL_STEP)
            l_lo = lam_at(lo)
        if hi is not None:
            hi = min(ef.hi, math.ceil(hi / LEVEL_STEP - 1e-9) * LEVEL_STEP)
            l_hi = lam_at(hi)
    if lo is not None and hi is None:
        hi, l_hi = float(levels[-1]), float(lam[-1])
    out = dict(effect=effect, detectable=lo is not None, low=lo, high=hi, lam_low=l_lo, lam_high=l_hi,
               lam_max=float(np.max(lam)) if len(lam) else 0.0, lam_at=lam_at, fills_needed=None, hint='')
    if lo is None:
        out['fills_needed'], out['hint'] = fills_hint(table, rows, truth, effect, levels)
    return out


#: experiments that might see an effect the design cannot: (experiment, condition, value) or None when no
#: design point stands for it, and the text. A suggestion the design already holds is not made: the rule has
#: then measured it, and the hint says the design's experiments do not see the effect
SUGGEST = {
    'rolling_resistance': [(('incline', 'pose', 'random'), 'the incline in random poses (pose = random: a seed '
                                                           'that can roll meets mu_r)'),
                           (None, 'a second lift speed (the quick lift does not see it either: mu_r 0.12 moved '
                                  'the surface angle by 0.0 deg over 2 paired fills, results/screen-quick-mur-wall)')],
    'shape': [(('incline', 'pose', 'random'), 'the incline in random poses (pose = random: a rounder seed tips '
                                              'and rolls)')],
    'size_dispersion': [(None, 'more lift fills, or a size-sensitive observable (the mass poured, the pile '
                               'volume)')],
    'moisture_cohesion': [(None, 'drops from more heights (bridges take a fixed energy: low drops lose more)')],
    'wall_friction': [(None, 'the lift at the quick tier (1000 seeds; about 9 CPU-min a fill): dmus_wall 0.4 '
                             'widened the base by 3.0 mm and raised the pile by 1.0 mm over 2 paired fills (the '
                             'surface angle by 0.5 deg), but mu_s seed-seed also widens and raises it (quick PB: '
                             '+2.1 and +1.8 mm per +0.12), so whether it separates is not measured '
                             '(results/screen-quick-mur-wall); or the incline on a second wall material')],
    'mass_basis': [(None, 'weighing the seeds (the 1000-seed mass against the model clump\'s: the basis changes the '
                          'mass, which friction and gravity-driven flow scale away), or an experiment where the mass '
                          'meets a force that does not scale with it (cohesion, an air stream)')],
}


def _in_design(rows, where):
    exp, key, value = where
    return any(r.experiment == exp and r.conditions.get(key) == value for r in rows)


def suggestions(effect, rows):
    """(untested suggestions, suggestions the design already holds) for an effect the design cannot see."""
    todo, held = [], []
    for where, text in SUGGEST.get(effect, ()):
        (held if where is not None and _in_design(rows, where) else todo).append(text)
    return todo, held


def fills_hint(table, rows, truth, effect, levels):
    N, text = _fills_hint(table, rows, truth, effect, levels)
    if N is not None:
        return N, text
    todo, held = suggestions(effect, rows)
    if held:
        text += '; in the design already and not enough: %s' % '; '.join(held)
    if todo:
        text += '; untested suggestion: %s' % ' or '.join(todo)
    return N, text


def _fills_hint(table, rows, truth, effect, levels):
    """The fewest lift fills per point (FILLS_TRIED, model side as it is) with which the effect would reach
    LAMBDA_DETECT somewhere in its range; (None, sentence) when none up to MAX_FILLS would."""
    if not any(EXPERIMENTS[r.experiment]['scene'] in NO_CRN_SCENES for r in rows):
        return None, 'the design has no lift; more single-seed points or an experiment that sees it are needed'
    for N in FILLS_TRIED:              # ends at MAX_FILLS: lam is then the largest plan's
        T = dict(truth, replicates=dict(truth.get('replicates', {}), lift=N))
        lam = noncentrality(table, expected_se(rows, table, T), effect, levels)
        if np.max(lam) >= LAMBDA_DETECT:
            return N, ('detectable with %d lift fills per point (lambda %.1f at %s = %g; model side as now)'
                       % (N, float(np.max(lam)), EFFECTS[effect].param, float(levels[int(np.argmax(lam))])))
    return None, ('not with up to %d lift fills per point either (lambda %.1f at most: the model side\'s own '
                  'fill noise and what the baseline absorbs limit it); an experiment that sees it is needed'
                  % (MAX_FILLS, float(np.max(lam))))


def design_rows(truth):
    """The data rows (values absent) a truth file's design will measure."""
    from seeddem.gap.designs import skeleton_rows
    rows = skeleton_rows(truth.get('design', 'synthetic'))
    if truth.get('experiments'):
        rows = [r for r in rows if r.experiment in truth['experiments']]
    return rows


def rule_table(truth, sim, model=None, effects=None):
    """rule_levels of every effect (or the named ones) on a truth file's design and measurement plan (its
    effects and overrides are ignored). Returns {effect: dict}."""
    from seeddem.gap.simulate import model_table
    rows = design_rows(truth)
    table = model_table(rows, model or truth.get('model', 'tied'), sim, effects)
    return {e: rule_levels(table, rows, truth, e) for e in (effects or list(EFFECTS))}
