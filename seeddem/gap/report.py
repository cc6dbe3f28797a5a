"""Run a diagnosis on observation rows and write results/gap/<name>/ (report.md, PNG figures, JSON)."""
import math
import time
from pathlib import Path

import numpy as np

from seeddem.io import atomic_savefig, atomic_write_json, atomic_write_text
from seeddem.gap import diagnose as D
from seeddem.gap.effects import EFFECTS, EXPERIMENTS, MODELS, NO_CRN_SCENES
from seeddem.errors import InputError
from seeddem.gap.simulate import failure_summary, model_table


def analyse(rows, model, sim, holdout_experiments=None, effects=None):
    """Model-side runs (cached) + the statistics. holdout_experiments: experiments predicted, not fitted
    (None: leave-one-observable-out for the before/after gap)."""
    T = model_table(rows, model, sim, effects)
    keep = ~np.isnan(T['f0'])
    if not keep.any():
        raise InputError('model side', 'no data row has a model-side value: every run at the start point failed '
                         'or is missing (%s); nothing to diagnose' % failure_summary(sim.failures))
    rows_k = [r for r, k in zip(rows, keep) if k]
    y = np.array([r.mean for r in rows_k])
    se = np.array([r.se for r in rows_k])
    effs = {}
    for name, E in T['effects'].items():
        ef = EFFECTS[name]
        effs[name] = dict(levels=E['levels'], delta=E['delta'][keep], lo=ef.lo, hi=ef.hi, discrete=ef.discrete)
    mask = None
    if holdout_experiments:
        mask = np.array([r.experiment in holdout_experiments for r in rows_k])
    scale = np.array([t.scale for t in T['thetas']])
    names = [t.name for t in T['thetas']]
    res = D.diagnose(y, se, T['f0'][keep], T['sim_sd'][keep], T['R0'][keep], T['J'][keep], scale, names,
                     effs, holdout=mask, Rp=T['Rp'][keep], corr=T['noise_corr'][np.ix_(keep, keep)],
                     J_sd=T['J_sd'][keep])
    # calibrated-only-on-train diagnosis too, for a split (the gap statistics on the training rows)
    res.update(rows=rows_k, keep=keep, table=T, names=names, theta0=T['theta0'], model=model, y=y, se=se,
               missing=T['missing'], holdout_experiments=holdout_experiments)
    return res


# ----------------------------------------------------------------------------------------------------
def fmt(x, d=2):
    """x with d decimals; a dash for None or a non-finite value."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return '—'
    return ('%.' + str(d) + 'f') % x


def pct(x):
    """A share as a whole percentage; a dash for None or a non-finite value."""
    return '%.0f %%' % (100 * x) if x is not None and math.isfinite(x) else '—'


def _label(r):
    c = r.conditions
    bits = [str(c[k]) for k in ('wall_material', 'drop_height', 'pose', 'lift_speed') if k in c]
    return '%s %s [%s]' % (r.experiment, r.observable, ', '.join(bits))


def figures(res, out):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    rows = res['rows']
    labels = [_label(r) for r in rows]
    n = len(rows)
    figs = {}
    # 1. residual map
    fig, ax = plt.subplots(figsize=(8, 0.45 * n + 1.6))
    z = res['base']['z_rows']
    cols = ['#c0392b' if abs(v) > 2 else '#7f8c8d' for v in z]
    ax.barh(range(n), z, color=cols)
    ax.axvline(0, color='k', lw=0.8)
    for v in (-2, 2):
        ax.axvline(v, color='k', ls=':', lw=0.8)
    ax.set_yticks(range(n))
    ax.set_yticklabels(labels, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel('standardised residual (data - calibrated baseline) / sigma')
    ax.set_title('Residual map: chi2 = %.1f, dof %d, p = %.3g' % (res['base']['chi2'], res['base']['dof'],
                                                                 res['base']['p']))
    fig.tight_layout()
    figs['residual_map'] = atomic_savefig(fig, out / 'residual_map.png', dpi=110)
    plt.close(fig)
    # 2. ranking
    rk = res['ranking']
    fig, ax = plt.subplots(figsize=(7, 0.5 * len(rk) + 1.5))
    dch = [max(0.0, res['effects'][e]['dchi2']) for e in rk]
    crit = float(D.stats.chi2.ppf(1 - res['alpha_effect'], 1))
    ax.barh(range(len(rk)), dch, color=['#2980b9' if v > crit else '#bdc3c7' for v in dch])
    ax.axvline(crit, color='k', ls='--', lw=0.8, label='significance (%.3g)' % res['alpha_effect'])
    ax.set_yticks(range(len(rk)))
    ax.set_yticklabels(['%s (level %s)' % (e, fmt(res['effects'][e]['level'], 3)) for e in rk], fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel('chi2 reduction after recalibration with the effect (likelihood ratio)')
    ax.legend(fontsize=8)
    ax.set_title('Candidate ranking')
    fig.tight_layout()
    figs['ranking'] = atomic_savefig(fig, out / 'ranking.png', dpi=110)
    plt.close(fig)
    # 3. before / after (held out)
    H = res['heldout']
    fig, ax = plt.subplots(figsize=(8, 0.45 * n + 1.6))
    yy = np.arange(n)
    ax.barh(yy - 0.2, H['z_before'], height=0.4, color='#e67e22', label='baseline (gap %.2f)' % H['gap_before'])
    ax.barh(yy + 0.2, H['z_after'], height=0.4, color='#27ae60',
            label='with %s (gap %.2f)' % (res['best'], H['gap_after']))
    ax.axvline(0, color='k', lw=0.8)
    ax.set_yticks(yy)
    ax.set_yticklabels(labels, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel('held-out studentised residual (%s; skipped folds blank)' % H['mode'])
    ax.legend(fontsize=8)
    ax.set_title('Before / after on held-out conditions: excess-gap shrink %s' % pct(H['shrink']))
    fig.tight_layout()
    figs['before_after'] = atomic_savefig(fig, out / 'before_after.png', dpi=110)
    plt.close(fig)
    return figs


def _where(res):
    """Sentences: where the gap lies (the largest standardised residuals, grouped by experiment)."""
    rows, z, sig = res['rows'], res['base']['z_rows'], res['sigma']
    pred = res['y'] - z * sig
    lines = []
    by = {}
    for r, zz, p in zip(rows, z, pred):
        by.setdefault(r.experiment, []).append((r, zz, p))
    for exp, items in by.items():
        worst = max(items, key=lambda t: abs(t[1]))
        rms = D.rms([t[1] for t in items])
        if abs(worst[1]) <= 2:
            lines.append('- **%s** is matched (rms standardised residual %.2f, largest %.2f).' % (exp, rms, worst[1]))
        else:
            r, zz, p = worst
            rel = (p - r.mean) / r.mean * 100 if r.mean else float('nan')
            lines.append('- **%s**: model %s %s by %.1f sigma (model %.4g vs measured %.4g, %+.1f %%) at %s; '
                         'rms over the experiment %.2f.' % (exp, r.observable, 'high' if zz < 0 else 'low',
                                                          abs(zz), p, r.mean, rel, _label(r), rms))
            if len(items) > 2:
                zs = [t[1] for t in items]
                lines.append('  Residuals across its conditions: %s.' % ', '.join(
                    '%s %+.1f' % (_label(t[0]).split('[')[-1].rstrip(']'), t[1]) for t in items))
                del zs
    return lines


def write_report(res, out, name, sim, t_wall, data_path=None):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    figs = figures(res, out)
    rows = res['rows']
    B = res['base']
    I = res['ident']
    L = []
    L += ['# Sim-to-real gap diagnosis: %s' % name, '']
    if data_path:
        L += ['Data: `%s`. Model: `%s` (%s).' % (data_path, res['model'], MODELS[res['model']]['doc']), '']
    L += ['**Verdict: %s.**' % res['verdict'], '']
    H = res['heldout']
    if res['best']:
        E = res['effects'][res['best']]
        L += ['Best candidate: `%s` at %s = %s (delta chi2 %.1f, p %.2g; chi2 after %.1f on %d dof, p %.2g). '
              'Held-out gap (%s, rms studentised residual, %d fold(s), %d skipped): %s before, %s after: shrink of '
              'the excess gap %s.'
              % (res['best'], EFFECTS[res['best']].param, fmt(E['level'], 3), E['dchi2'], E['p_effect'], E['chi2'],
                 E['dof_after'], E['p_after'], H['mode'], H['folds'], len(H['skipped']), fmt(H['gap_before']),
                 fmt(H['gap_after']), pct(H['shrink'])), '']
    L += ['## 1. Identifiability (before any calibration)', '',
          'Standardised Jacobian of the %d observables on the %d baseline parameters (unit: %s). '
          'A combination is pinned when its singular value is >= %g (one unit moves the fit by >= 1 sigma); '
          'unpinned combinations stay at their start values. Condition number of the pinned part: %s.'
          % (len(rows), len(res['names']), ', '.join('%s %g' % (t.name, t.scale) for t in res['table']['thetas']),
             D.PIN_SV, fmt(I['condition_pinned'], 1)), '',
          '| singular value | combination (weights) | pinned |', '|---|---|---|']
    for sv, comb in I['combos']:
        L.append('| %.3g | %s | %s |' % (sv, ' '.join('%+.2f·%s' % (w, k) for k, w in comb.items()) or '—',
                                         'yes' if sv >= D.PIN_SV else '**no**'))
    L += ['']
    per_exp = {}
    for j, t in enumerate(res['table']['thetas']):
        for i, r in enumerate(rows):
            if abs(res['Js_rows'][i, j]) >= 0.2:
                per_exp.setdefault(r.experiment, set()).add(t.name)
    for exp, ps in per_exp.items():
        L.append('- `%s` is sensitive to: %s.' % (exp, ', '.join(sorted(ps))))
    L += ['', '## 2. Where the gap lies (baseline calibrated on all data; the split is in section 4)',
          '', 'Baseline chi2 = %.2f on %d dof (p = %.3g; threshold %g): %s.' % (
              B['chi2'], B['dof'], B['p'], D.ALPHA_GAP, 'significant gap' if res['gap'] else 'no significant gap'),
          '', 'Calibrated baseline parameters: %s.' % ', '.join(
              '%s = %.4g' % (n, v0 + d) for n, v0, d in zip(res['names'], res['theta0'], B['theta_shift'])), '']
    L += _where(res)
    L += ['', '![residual map](residual_map.png)', '',
          '| experiment | point | observable | measured | ± se | model (calibrated) | sigma total | z |',
          '|---|---|---|---|---|---|---|---|']
    pred = res['y'] - B['z_rows'] * res['sigma']
    for r, p, s, z in zip(rows, pred, res['sigma'], B['z_rows']):
        L.append('| %s | %s | %s | %.4g | %.2g | %.4g | %.2g | %+.2f |' % (r.experiment, r.point, r.observable,
                                                                          r.mean, r.se, p, s, z))
    L += _noise_lines(res)
    L += ['', '## 3. Candidate effects', '',
          'Each candidate is added to the baseline and the model recalibrated (its level and the pinned baseline '
          'combinations fitted together): the chi2 reduction is the likelihood-ratio evidence, tested at %.3g '
          '(= %g / %d candidates, Bonferroni). The score statistic uses only the part of the effect\'s signature '
          'that the baseline parameters cannot absorb (projected out of their span); "absorbed" is the share of '
          'the signature they can mimic; "visible" is the size of what is left at the top probe level (sigma).'
          % (res['alpha_effect'], D.ALPHA_EFFECT, len(res['effects'])), '',
          '| rank | effect | fitted level | delta chi2 | p | score | chi2 after (p) | absorbed | visible |',
          '|---|---|---|---|---|---|---|---|---|']
    for k, e in enumerate(res['ranking']):
        E = res['effects'][e]
        L.append('| %d | %s | %s = %s | %.2f | %.2g | %.2f | %.2f (%.2g) | %.0f %% | %.2f |' % (
            k + 1, e, EFFECTS[e].param, fmt(E['level'], 3), E['dchi2'], E['p_effect'], E['score'], E['chi2'],
            E['p_after'], 100 * E['absorbed'], E['detectable']))
    for e, E in res['table']['effects'].items():
        if E.get('missing'):
            L.append('- `%s`: probe run failed at %s (signature unknown there: the candidate is scored on the other '
                     'observables).' % (e, ', '.join(E['missing'])))
    if not res['improves']:
        L.append('- No candidate improves the fit (every delta chi2 < %g): the order above is noise.' % D.IMPROVES)
    L += ['', '![ranking](ranking.png)', '', '### Isolability', '',
          'Cosine between the compensated signatures (what is left after projecting out the baseline '
          'parameters). cos >= %g: too alike to tell apart on these experiments (effect levels are >= 0, so '
          'opposite signatures are told apart by their sign).' % D.ISOLABLE_COS, '']
    alike = [(a, b, c) for (a, b), c in res['isolability'].items() if c >= D.ISOLABLE_COS
             and res['effects'][a]['detectable'] >= D.DETECTABLE and res['effects'][b]['detectable'] >= D.DETECTABLE]
    invisible = [e for e in res['effects'] if res['effects'][e]['detectable'] < D.DETECTABLE]
    if invisible:
        L.append('- Invisible on these experiments (compensated signature < %g sigma at the top probe): %s. %s'
                 % (D.DETECTABLE, ', '.join(invisible), separating_hint(invisible, rows)))
    for a, b, c in alike:
        L.append('- **%s** and **%s** leave signatures too alike (cos %.2f). %s' % (a, b, c, separating_hint([a, b], rows)))
    if not alike and not invisible:
        L.append('- Every pair of candidates is separable here (all cos < %g).' % D.ISOLABLE_COS)
    L += ['', '| | ' + ' | '.join(res['effects']) + ' |', '|---' * (len(res['effects']) + 1) + '|']
    for a in res['effects']:
        L.append('| %s | ' % a + ' | '.join(
            '1' if a == b else '%.2f' % res['isolability'][tuple(sorted((a, b)))] for b in res['effects']) + ' |')
    L += ['', '## 4. Before / after on held-out conditions', '',
          ('Each observable is predicted from a recalibration on all the others (leave-one-out), once by the '
           'baseline and once with the best effect; gap = rms of the held-out studentised residuals.'
           if H['mode'] == 'leave-one-out' else
           'Calibrated on every experiment except %s, which are predicted (not used for the recalibration).'
           % ', '.join(res['holdout_experiments'])), '',
          'Each held-out residual is studentised: divided by its predictive sd (measurement and model noise of '
          'the row, plus the uncertainty of the recalibrated prediction, a continuous level\'s included when it '
          'is inside its range), so a right model gives an rms near 1. A fold whose other rows cannot identify '
          'the recalibrated parameters (rank-deficient for the baseline combinations the whole data pin, or '
          'blind to the effect once the baseline is fitted: nothing left of a continuous effect, < %g sigma of a '
          'discrete one) is skipped, before and after. Shrink is taken on the excess gap sqrt(max(gap^2 - 1, '
          '0)): a gap at the noise floor has nothing to shrink.' % D.DETECTABLE, '',
          'Overall gap over %d fold(s): **%s before, %s after**; excess gap %s -> %s: shrink %s (raw rms ratio: %s).'
          % (H['folds'], fmt(H['gap_before']), fmt(H['gap_after']), fmt(H['excess_before']),
             fmt(H['excess_after']), pct(H['shrink']), pct(H['shrink_raw'])), '']
    for held, why in H['skipped']:
        L.append('- fold %s skipped: %s.' % (', '.join(_label(rows[i]) for i in held), why))
    L += ['', '| observable | z before | z after |', '|---|---|---|']
    for r, zb, za in zip(rows, H['z_before'], H['z_after']):
        if not math.isnan(zb):
            L.append('| %s | %+.2f | %+.2f |' % (_label(r), zb, za))
    L += ['', '![before / after](before_after.png)', '', '## 5. Cost', '',
          'Model-side runs: %d run requests, %d distinct runs (shared cache `%s`); '
          'simulated in this call: %d (%.0f s); diagnosis wall time %.0f s. Missing model points: %s.'
          % (res['table']['n_requests'], res['table']['n_unique_runs'],
             sim.cache_dir, sim.simulated, sim.wall_s, t_wall, ', '.join(res['missing']) or 'none'), '',
          'Thresholds (fixed): ' + ', '.join('%s = %g' % kv for kv in D.THRESHOLDS.items()) + '.']
    atomic_write_text(out / 'report.md', '\n'.join(L) + '\n')
    atomic_write_json(out / 'diagnosis.json', summary(res))
    return out / 'report.md'


def _noise_lines(res):
    """Where the model noise of the lift comes from (fills: no common random numbers)."""
    T, keep, rows = res['table'], res['keep'], res['rows']
    corr, sd = T['noise_corr'][np.ix_(keep, keep)], T['sim_sd'][keep]
    L = []
    for pt in sorted({(r.experiment, r.point) for r in rows if EXPERIMENTS[r.experiment]['scene'] in NO_CRN_SCENES}):
        ix = [i for i, r in enumerate(rows) if (r.experiment, r.point) == pt]
        i = ix[0]
        pairs = ['%s-%s %+.2f' % (rows[a].observable, rows[b].observable, corr[a, b]) for a in ix for b in ix if a < b]
        L += ['', 'Model noise of `%s/%s`: fill-to-fill sd %s pooled over %d replicate group(s) of the cache '
              '(%d dof); correlation used %s (shrunk to 0 below %d dof); centre %d fill(s); the finite-difference '
              'noise of J is in sigma.' % (pt[0], pt[1], ', '.join('%.3g' % sd[j] for j in ix),
                                           T['noise_groups'][keep][i], T['noise_dof'][keep][i],
                                           ', '.join(pairs) or '—', len(ix) + 2, res['table']['R0'][keep][i])]
    return L


def separating_hint(effs, rows):
    """Name an extra experiment / condition of the scenes that would separate these effects (from where
    each effect acts: EFFECTS[..].scenes and what the single-seed tests see)."""
    have = {r.experiment for r in rows}
    hints = []
    single = {'rolling_resistance': None, 'size_dispersion': None}
    if any(e in single for e in effs) or 'wall_friction' in effs:
        if 'lift' not in have:
            hints.append('a cone lift (`lift`) sees seed-seed contacts, which no single-seed test does')
        else:
            hints.append('a second lift condition, e.g. the lift on another wall material (`lift` with '
                         'wall_material = plexiglass: wall friction changes the wall part, rolling '
                         'resistance and size spread the seed-seed part) or pile height and base radius as '
                         'extra observables of the lift')
    if 'moisture_cohesion' in effs:
        hints.append('drops from several heights (`drop` drop_height 0.02-0.5 m: bridges take a fixed energy, '
                     'so low drops lose more)')
    if 'shape' in effs:
        hints.append('the incline in random poses (`incline` pose = random: a rounder seed tips and rolls)')
    return ('To separate them: ' + '; '.join(hints) + '.') if hints else ''


def _clean(o):
    """JSON-safe: NaN / inf -> None (e.g. a p-value on 0 dof, an observable nothing predicts)."""
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {k: _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, np.generic):
        return _clean(o.item())
    return o


def summary(res):
    return _clean(_summary(res))


def _summary(res):
    rows = res['rows']
    E = res['effects']
    return {
        'verdict': res['verdict'], 'gap': res['gap'], 'attributed': res['attributed'], 'confident': res['confident'],
        'best': res['best'], 'ranking': res['ranking'],
        'baseline': {'chi2': res['base']['chi2'], 'dof': res['base']['dof'], 'p': res['base']['p'],
                     'theta': {n: float(v0 + d) for n, v0, d in zip(res['names'], res['theta0'],
                                                                     res['base']['theta_shift'])},
                     'z': {r.key: float(z) for r, z in zip(rows, res['base']['z_rows'])}},
        'identifiability': {'singular_values': [float(s) for s in res['ident']['sv']],
                            'combinations': [{'sv': sv, 'weights': c} for sv, c in res['ident']['combos']],
                            'pinned': res['ident']['pinned']},
        'effects': {e: {'level': E[e]['level'], 'dchi2': E[e]['dchi2'], 'p_effect': E[e]['p_effect'],
                        'p_after': E[e]['p_after'], 'score': E[e]['score'], 'absorbed': E[e]['absorbed'],
                        'visible': E[e]['detectable'],
                        'theta': {n: float(v0 + d) for n, v0, d in zip(res['names'], res['theta0'],
                                                                        E[e]['theta_shift'])}} for e in E},
        'isolability': {'%s|%s' % k: v for k, v in res['isolability'].items()},
        'heldout': {'mode': res['heldout']['mode'], 'gap_before': res['heldout']['gap_before'],
                    'gap_after': res['heldout']['gap_after'], 'shrink': res['heldout']['shrink'],
                    'shrink_raw': res['heldout']['shrink_raw'], 'excess_before': res['heldout']['excess_before'],
                    'excess_after': res['heldout']['excess_after'], 'folds': res['heldout']['folds'],
                    'skipped': [{'rows': [rows[i].key for i in h], 'reason': w} for h, w in res['heldout']['skipped']],
                    'z_before': {r.key: float(z) for r, z in zip(rows, res['heldout']['z_before'])},
                    'z_after': {r.key: float(z) for r, z in zip(rows, res['heldout']['z_after'])}},
        'thresholds': D.THRESHOLDS, 'model': res['model'],
    }


def run(rows, name, model, sim, out, holdout_experiments=None, data_path=None, effects=None):
    t0 = time.time()
    res = analyse(rows, model, sim, holdout_experiments, effects)
    path = write_report(res, out, name, sim, time.time() - t0, data_path)
    return res, path
