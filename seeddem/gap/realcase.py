"""The real case (issue 6, part 6): the diagnosis on the embedded physical data, both ways round.

1. calibrate on the single-seed tests (paper 2: sliding angles and restitution per material), predict the
   repose angle (paper 1's five trials) -- ``--holdout lift``;
2. calibrate on the repose angle, predict the single-seed tests -- ``--holdout incline,drop``;
3. everything together (leave-one-out before/after).
Model ``per_material``; the model side is cached in results/gap/_runs (shared with the validation suite), at
a tier of the diagnosis (effects.TIERS: the lift's pile, 150 seeds at smoke, 1000 at quick).
"""
import shutil
import sys
import time
from collections import Counter
from pathlib import Path

from seeddem.gap import data as gdata
from seeddem.gap import report
from seeddem.gap.effects import EFFECTS
from seeddem.gap.simulate import DEFAULT_CACHE, Simulator

SPLITS = (('single-seed tests -> repose angle', ['lift']),
          ('repose angle -> single-seed tests', ['incline', 'drop']),
          ('all data (leave-one-out)', None))


PILES = {'smoke': 'the smoke-tier cone holds 150 seeds, a ~10 mm pile: its angle is not paper 1\'s, so the '
                  'repose gap measures the tier as much as the physics',
         'quick': 'the quick-tier cone holds 1000 seeds, a ~37 mm pile against paper 1\'s ~7 000 in the full '
                  'cone: the tier offset of the quick lift (docs/VALIDATION.md) is part of any repose gap'}


def run(out, cache=DEFAULT_CACHE, jobs=1, log=sys.stderr, effects=None, tier='smoke', offline=False):
    """Write one report per split under ``out``; return markdown lines summarising them."""
    out = Path(out)
    name, rows, doc = gdata.load(gdata.PHYSICAL)
    sim = Simulator(cache, jobs=jobs, log=log, tier=tier, offline=offline)
    t0 = time.time()
    lines = []
    for title, hold in SPLITS:
        sub = out / ('physical' + ('-holdout-' + '-'.join(hold) if hold else ''))
        res, path = report.run(rows, name, 'per_material', sim, sub, hold, 'seeddem/gap/data/physical.json',
                               effects)
        H = res['heldout']
        rk = res['ranking'][:2]
        evidence = '; '.join('%s %s at %s = %.3g: delta chi2 %.1f (p %.2g), visible %.1f sigma' % (
            ('best' if k == 0 else 'runner-up'), e, EFFECTS[e].param, res['effects'][e]['level'],
            res['effects'][e]['dchi2'], res['effects'][e]['p_effect'], res['effects'][e]['detectable'])
            for k, e in enumerate(rk))
        lines.append('- **%s**: %s; held-out gap %.2f -> %.2f with `%s` (shrink %s); baseline chi2 %.1f on %d dof. '
                     'Report: [%s](%s)' % (title, res['verdict'], H['gap_before'], H['gap_after'], res['best'],
                                            '%.0f %%' % (100 * H['shrink']) if H['shrink'] == H['shrink'] else '—',
                                            res['base']['chi2'], res['base']['dof'], path, path))
        if evidence:
            lines.append('  Evidence: %s.' % evidence)
        if hold == ['lift']:
            # the predicted value is the measurement minus the raw prediction error (z is that error over the
            # predictive sd, not over the measurement's sigma)
            lift = [(r, z, e) for r, z, e in zip(res['rows'], H['z_before'], H['error_before'])
                    if r.experiment == 'lift']
            for r, z, e in lift:
                lines.append('  Predicted repose angle (%s) from the single-seed tests: %.2f deg (%s model) against '
                             'the measured %.2f ± %.2f deg (%+.1f predictive sd).' % (
                                 r.observable, r.mean - e, tier, r.mean, r.sd, -z))
    lines.append('')
    if effects is not None:
        lines.append('Candidates tested: %s.' % ', '.join(effects))
    lines.append('(%d model-side simulations used, %d new, %.0f s; %s -- see the reports)' % (
        len(sim.asked), sim.simulated, time.time() - t0, PILES[tier]))
    if sim.failures:
        why = Counter(str(v).split('\n')[0][:80] for v in sim.failures.values())
        lines.append('%d model-side run(s) failed or missing, left out of every fit: %s.' % (
            len(sim.failures), '; '.join('%d x %s' % (n, w) for w, n in why.most_common())))
    return lines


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
