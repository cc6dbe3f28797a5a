"""The real case (issue 6, part 6): the diagnosis on the embedded physical data, both ways round.

1. calibrate on the single-seed tests (paper 2: sliding angles and restitution per material), predict the
   repose angle (paper 1's five trials) -- ``--holdout lift``;
2. calibrate on the repose angle, predict the single-seed tests -- ``--holdout incline,drop``;
3. everything together (leave-one-out before/after).
Model ``per_material``; the model side is cached in results/gap/_runs (shared with the validation suite), at
a tier of the diagnosis (effects.TIERS: the lift's pile, 150 seeds at smoke, 1000 at quick).
"""
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from seeddem.gap import data as gdata
from seeddem.gap import report
from seeddem.gap.diagnose import DETECTABLE
from seeddem.gap.effects import EFFECTS
from seeddem.gap.simulate import DEFAULT_CACHE, Simulator, failure_summary, model_requests

SPLITS = (('single-seed tests -> repose angle', ['lift']),
          ('repose angle -> single-seed tests', ['incline', 'drop']),
          ('all data (leave-one-out)', None))


PILES = {'smoke': 'the smoke-tier cone holds 150 seeds, a ~10 mm pile: its angle is not paper 1\'s, so the '
                  'repose gap measures the tier as much as the physics',
         'quick': 'the quick-tier cone holds 1000 seeds, a ~37 mm pile against paper 1\'s ~7 000 in the full '
                  'cone: the tier offset of the quick lift (docs/VALIDATION.md) is part of any repose gap'}


MODEL = 'per_material'      # the real seeds met three wall materials: each its own friction and restitution


def requests(tier, effects=None):
    """Every run the real case asks for (its three splits share one model side), nothing simulated."""
    _, rows, _ = gdata.load(gdata.PHYSICAL)
    return model_requests(rows, MODEL, tier, effects)[0]


def run(out, cache=DEFAULT_CACHE, jobs=1, log=sys.stderr, effects=None, tier='smoke', offline=False,
        archive_to=None):
    """Write one report per split under ``out``; return markdown lines summarising them."""
    out = Path(out)
    name, rows, doc = gdata.load(gdata.PHYSICAL)
    sim = Simulator(cache, jobs=jobs, log=log, tier=tier, offline=offline, archive_to=archive_to)
    t0 = time.time()
    lines, last_next = [], None
    for title, hold in SPLITS:
        sub = out / ('physical' + ('-holdout-' + '-'.join(hold) if hold else ''))
        res, path = report.run(rows, name, MODEL, sim, sub, hold, 'seeddem/gap/data/physical.json', effects)
        H = res['heldout']
        link = os.path.relpath(path, out)     # relative to summary.md: the links hold in archive/gap-<tier>/report
        rk = res['ranking'][:2]
        evidence = '; '.join('%s %s at %s = %.3g: delta chi2 %.1f (p %.2g), visible %.1f sigma' % (
            ('best' if k == 0 else 'runner-up'), e, EFFECTS[e].param, res['effects'][e]['level'],
            res['effects'][e]['dchi2'], res['effects'][e]['p_effect'], res['effects'][e]['detectable'])
            for k, e in enumerate(rk))
        lines.append('- **%s**: %s; held-out gap %s -> %s with `%s` (shrink %s); baseline chi2 %.1f on %d dof. '
                     'Report: [%s](%s)' % (title, res['verdict'], report.fmt(H['gap_before']),
                                            report.fmt(H['gap_after']), res['best'], report.pct(H['shrink']),
                                            res['base']['chi2'], res['base']['dof'], link, link))
        if evidence:
            lines.append('  Evidence: %s.' % evidence)
        if hold == ['lift']:
            lines += _predicted_lift(res, tier)
        if res['verdict'].startswith('none of the candidates'):
            nxt = _next_experiment(res, tier)
            lines += ['  Next, to decide it: as above.'] if nxt and nxt == last_next else nxt
            last_next = nxt
    lines.append('')
    if effects is not None:
        lines.append('Candidates tested: %s.' % ', '.join(effects))
    lines.append('(%d model-side simulations used, %d new, %.0f s; %s -- see the reports)' % (
        len(sim.asked), sim.simulated, time.time() - t0, PILES[tier]))
    if sim.failures:
        lines.insert(0, '**Provisional: %d model-side run(s) failed or missing (named at the end); every verdict '
                        'below is fitted without them.**' % len(sim.failures))
        lines.insert(1, '')
        lines.append('%d model-side run(s) failed or missing, left out of every fit: %s.' % (
            len(sim.failures), failure_summary(sim.failures)))
    return lines


def _predicted_lift(res, tier):
    """The repose angle the single-seed tests predict, one line per lift row. Where they cannot identify the
    baseline combinations the lift needs (heldout's skipped reason), the model's reading at the start point
    is given instead, labelled as such: the start values' uncertainty is in no predictive sd."""
    H, T = res['heldout'], res['table']
    f0, J = T['f0'][res['keep']], T['J'][res['keep']]
    why = '; '.join(w for _, w in H['skipped']) or 'a lift setting it needs has no run'
    lines = []
    for i, r in enumerate(res['rows']):
        if r.experiment != 'lift':
            continue
        e, z = H['error_before'][i], H['z_before_all'][i]
        if np.isfinite(e):
            # the predicted value is the measurement minus the raw prediction error (z is that error over the
            # predictive sd, not over the measurement's sigma)
            lines.append('  Predicted repose angle (%s) from the single-seed tests: %.2f deg (%s model) against '
                         'the measured %.2f ± %.2f deg (%+.1f predictive sd).' % (
                             r.observable, r.mean - e, tier, r.mean, r.sd, -z))
        elif np.isfinite(f0[i]):
            start = ', '.join('%s %.3g' % (n, v) for n, v, d in zip(res['names'], res['theta0'], J[i]) if d)
            lines.append('  No prediction of the repose angle (%s) from the single-seed tests: %s. At the start '
                         'point (%s) the %s model reads %.2f deg against the measured %.2f ± %.2f deg (model '
                         'sigma %.2f deg; the start values\' own uncertainty is not in it).' % (
                             r.observable, why, start or 'every parameter at its start', tier, f0[i], r.mean,
                             r.sd, res['sigma'][i]))
        else:
            lines.append('  No predicted repose angle (%s): %s.' % (r.observable, why))
    return lines


def _next_experiment(res, tier, z_off=2.0):
    """What would decide a 'none of the candidates' verdict, from the fit itself: the lift parameters no
    single-seed test measures, the rows the best candidate still misses by more than ``z_off`` sigma, the
    pile's scale, and the experiment that would show each candidate invisible here."""
    rows, acts = res['rows'], np.nan_to_num(res['table']['J'][res['keep']]) != 0     # a failed FD: no evidence
    lift = np.array([r.experiment == 'lift' for r in rows])
    out = []
    if lift.any() and (~lift).any():
        unmeasured = [n for k, n in enumerate(res['names']) if acts[lift, k].any() and not acts[~lift, k].any()]
        if unmeasured:
            out.append('a test that measures %s on its own: only the lift depends on it here, so the lift reads '
                       'it at its start value (for seed-seed friction and restitution: a sliding angle on a plate '
                       'of glued seeds, a drop onto a seed bed; every single-seed test here has a wall)'
                       % ', '.join(unmeasured))
    best = res['best']
    if best:
        z = res['effects'][best]['z']
        off = ['%s %s %s (%+.1f)' % (r.experiment, r.point, r.observable, zz)
               for r, zz in zip(rows, z) if np.isfinite(zz) and abs(zz) > z_off]
        if off:
            out.append('an effect outside the library, or a second look at the measurement, for the rows %s still '
                       'misses by more than %g sigma: %s' % (best, z_off, '; '.join(off)))
    if lift.any() and tier != 'full_cone':
        out.append('the lift at paper 1\'s scale (`make lift FIDELITY=full_cone`, ~7 000 seeds) or the %s '
                   'tier\'s offset from it (`make tier-offsets`): part of a repose gap at %s is the pile\'s size'
                   % (tier, tier))
    invisible = [e for e, E in res['effects'].items() if E['detectable'] < DETECTABLE]
    if invisible:
        hint = report.separating_hint(invisible, rows).replace('To separate them: ', '').rstrip('.')
        out.append('for %s, invisible on this plan: %s' % (', '.join(invisible),
                                                          hint or 'no experiment of the library shows it'))
    return ['  Next, to decide it: ' + '; '.join(out) + '.'] if out else []


def archive_report(out, dest):
    """Copy the real case's reports (``out``: markdown, JSON, figures) to ``dest`` (archive/gap-<tier>/report),
    replacing it whole: a report is never half-written there."""
    out, dest = Path(out), Path(dest)
    if not (out / 'summary.md').exists():
        raise FileNotFoundError('%s/summary.md: run the real case first (make gap DATA=physical)' % out)
    tmp = dest.with_name(dest.name + '.tmp')
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(out, tmp, ignore=lambda d, names: [n for n in names if not n.endswith(('.md', '.png', '.json'))
                                                       and not (Path(d) / n).is_dir()])
    old = dest.with_name(dest.name + '.old')
    if dest.exists():
        dest.rename(old)
    tmp.rename(dest)
    shutil.rmtree(old, ignore_errors=True)
    return dest
