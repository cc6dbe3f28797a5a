"""Command line of the gap diagnosis (issue 6).

    python -m seeddem.gap.cli [--tier smoke|quick] diagnose DATA.json [--model tied|per_material] [--holdout lift] [--out DIR]
    python -m seeddem.gap.cli synth TRUTH.toml OUT.json
    python -m seeddem.gap.cli validate [--truth-dir designs/gap/truth] [--out results/gap-validate] [--effects a,b]
    python -m seeddem.gap.cli levels TRUTH.toml [--out levels.md]   # the detectability rule's truth levels
    python -m seeddem.gap.cli [--tier quick] real [--out DIR] [--offline]   # the real case: physical data, 3 splits
    python -m seeddem.gap.cli physical-data        # rewrite the embedded physical data from paperdata
    python -m seeddem.gap.cli --plan [--tier quick] validate|real|...   # the runs and CPU-h first, nothing run

Bad input: one line naming the field on stderr, exit status 2.
"""
import argparse
import csv
import glob
import io
import json
import math
import sys
import time
from pathlib import Path

from seeddem.errors import InputError
from seeddem.io import atomic_write_json, atomic_write_text, git_commit
from seeddem.gap import data as gdata
from seeddem.gap import diagnose as D
from seeddem.gap import detect, plan, report, synth
from seeddem.gap.effects import EFFECTS, MODELS, TIERS
from seeddem.gap.simulate import DEFAULT_CACHE, Drained, Simulator, adopt_done, failure_summary, model_requests


def diagnose_inputs(a):
    """(name, rows, model, holdout experiments) of the diagnose command, checked."""
    name, rows, doc = gdata.load(a.data)
    model = a.model or doc.get('model_hint') or 'tied'
    if model not in MODELS:
        raise InputError('--model', 'must be one of %s, got %r' % (', '.join(MODELS), model))
    hold = [h for h in (a.holdout or '').split(',') if h]
    for h in hold:
        if h not in {r.experiment for r in rows}:
            raise InputError('--holdout', 'no experiment %r in the data' % h)
    return name, rows, model, hold


def cmd_diagnose(a):
    name, rows, model, hold = diagnose_inputs(a)
    out = Path(a.out or ('results/gap/%s' % (name + ('-holdout-' + '-'.join(hold) if hold else '')
                                              + ('' if a.tier in (None, 'smoke') else '-' + a.tier))))
    sim = Simulator(a.cache, jobs=a.jobs, tier=a.tier or 'smoke', stop_on_drain=True, archive_to=a.archive_to)
    effs = chosen_effects(a.effects)
    res, path = report.run(rows, name, model, sim, out, hold or None, a.data, effs)
    print('%s: %s -> %s' % (name, res['verdict'], path))
    return 0


def cmd_synth(a):
    T = synth.load_truth(a.truth)
    doc = synth.synthesize(T, Simulator(a.cache, jobs=a.jobs, tier=suite_tier([T], a.tier), stop_on_drain=True,
                                              archive_to=a.archive_to))
    atomic_write_json(a.out, doc)
    print('wrote %s (%s)' % (a.out, T['name']))
    return 0


def truth_label(T):
    """What the validator scores against (never shown to the diagnosis)."""
    if T.get('overrides'):
        return 'out_of_library'
    effs = list(T.get('effects', {}))
    return effs[0] if len(effs) == 1 else ('none' if not effs else '+'.join(sorted(effs)))


def chosen_effects(text):
    """--effects 'a,b' -> ['a', 'b'] (None: the whole library)."""
    effs = [e for e in (text or '').split(',') if e] or None
    for e in effs or ():
        if e not in EFFECTS:
            raise InputError('--effects', 'unknown effect %r; accepted: %s' % (e, ', '.join(EFFECTS)))
    return effs


def suite_truths(truth_dir):
    paths = sorted(glob.glob(str(Path(truth_dir) / '*.toml')))
    if not paths:
        raise InputError('--truth-dir', 'no *.toml truth files in %s' % truth_dir)
    return [synth.load_truth(p) for p in paths]


def cmd_validate(a):
    out = Path(a.out)
    effs = chosen_effects(a.effects)
    truths = suite_truths(a.truth_dir)
    tier = suite_tier(truths, a.tier)
    # no case verdict on part of its runs
    sim = Simulator(a.cache, jobs=a.jobs, tier=tier, stop_on_drain=True, archive_to=a.archive_to)
    t0 = time.time()
    cases = []
    for T in truths:
        tc = time.time()
        doc = synth.synthesize(T, sim)
        dpath = out / 'data' / ('%s.json' % T['name'])
        atomic_write_json(dpath, doc)
        name, rows = gdata.parse(doc)          # the diagnosis sees only the data file's content
        res, rp = report.run(rows, name, T.get('model', 'tied'), sim, out / 'cases' / name, None, str(dpath),
                             effs)
        lab = truth_label(T)
        # every effect of the library, as the diagnosis has them (its sigma takes the fewest probe fills)
        rule = detect.rule_table(T, sim, effects=effs)[lab] if lab in (effs or EFFECTS) else None
        E = res['effects']
        order = res['ranking'][0] if res['ranking'] else None
        top = order if res['improves'] else None     # every delta chi2 < IMPROVES: the order is noise, no top
        cases.append(dict(case=name, truth=lab, truth_level=(list(T.get('effects', {}).values()) or [None])[0],
                          verdict=res['verdict'], gap=res['gap'], top_ranked=top, first_in_order=order,
                          top_level=E[order]['level'] if order else None, attributed=res['attributed'],
                          confident=res['confident'], chi2=res['base']['chi2'], dof=res['base']['dof'],
                          p=res['base']['p'], dchi2_top=E[order]['dchi2'] if order else None,
                          gap_before=res['heldout']['gap_before'], gap_after=res['heldout']['gap_after'],
                          shrink=res['heldout']['shrink'], shrink_raw=res['heldout']['shrink_raw'],
                          folds=res['heldout']['folds'], folds_skipped=len(res['heldout']['skipped']),
                          excess_before=res['heldout']['excess_before'],
                          wall_s=time.time() - tc,
                          rank_of_truth=(res['ranking'].index(lab) + 1) if lab in res['ranking'] else None,
                          report=str(rp.relative_to(out)),
                          detectable=rule['detectable'] if rule else None,
                          lam_truth=rule['lam_at'](cases_level(T)) if rule else None,
                          rule_low=rule['low'] if rule else None, rule_high=rule['high'] if rule else None,
                          lam_max=rule['lam_max'] if rule else None, detect_hint=rule['hint'] if rule else None))
        print('%-36s truth %-20s -> %s (top %s)' % (name, lab, res['verdict'],
                                                   top or 'none: no candidate improves the fit'), flush=True)
    wall = time.time() - t0
    write_validation(out, cases, sim, wall, a.truth_dir)
    return 0


def suite_tier(truths, asked=None):
    """The one tier of a suite: its truth files' (the "real" piles) and the model side's are the same, so that
    a case's gap is its withheld effect and not the pile's scale."""
    tiers = sorted({T.get('tier', 'smoke') for T in truths} | ({asked} if asked else set()))
    if len(tiers) > 1:
        raise InputError('tier', 'the truth files and --tier must name one tier, got %s (%s)' % (
            ', '.join(tiers), ', '.join('%s: %s' % (T['name'], T.get('tier', 'smoke')) for T in truths)))
    return tiers[0]


def cases_level(T):
    return float(list(T.get('effects', {}).values())[0])


def _okstr(ok):
    return ok if isinstance(ok, str) else ('yes' if ok else '**no**')


def _lam(c):
    if c.get('detectable') is None:
        return '—'
    if not c['detectable']:
        return '%.1f (%s; max %.1f)' % (c['lam_truth'], detect.NOT_DETECTABLE, c['lam_max'])
    return '%.1f (%g / %g)' % (c['lam_truth'], c['rule_low'], c['rule_high'])


def _ok(c):
    lab = c['truth']
    if c.get('detectable') is False:
        return 'not detectable'
    if lab == 'none':
        return not c['gap']
    if lab == 'out_of_library':
        return not c['confident']
    return c['top_ranked'] == lab


def write_validation(out, cases, sim, wall, truth_dir='designs/gap/truth'):
    allin = [c for c in cases if c['truth'] in EFFECTS]
    inlib = [c for c in allin if c.get('detectable', True)]          # the rule's detectable cases
    undet = [c for c in allin if not c.get('detectable', True)]      # "not detectable on this design"
    first = [c for c in inlib if c['top_ranked'] == c['truth']]
    first_order = [c for c in inlib if c['first_in_order'] == c['truth']]
    conf_ok = [c for c in inlib if c['confident'] and c['verdict'] == 'explained by %s' % c['truth']]
    below = [c for c in inlib if c.get('rule_low') is not None and c['truth_level'] is not None
             and c['truth_level'] < c['rule_low'] - 1e-9]
    med, n_med = D.median_shrink([(c['shrink'], c['gap']) for c in allin])
    n_gap = sum(1 for c in allin if c['gap'])
    # for information only (not the acceptance figure): over the detectable cases with a held-out excess gap
    med_x, n_x = D.median_shrink([(c['shrink'], (c['excess_before'] or 0) > 0) for c in inlib])
    nulls = [c for c in cases if c['truth'] == 'none']
    ools = [c for c in cases if c['truth'] == 'out_of_library']
    # confusion matrix: truth x (verdict class)
    cols = list(EFFECTS) + ['no significant gap', 'none explains']

    def vclass(c):
        if not c['gap']:
            return 'no significant gap'
        if c['attributed']:
            return c['best_attr'] if 'best_attr' in c else c['verdict'].split('explained by ')[1].split(',')[0]
        return 'none explains'
    truths = list(EFFECTS) + ['none', 'out_of_library']

    def tclass(c):          # the truth's class: an effect the rule calls undetectable is a class of its own
        return c['truth'] + (' (%s)' % detect.NOT_DETECTABLE if c.get('detectable') is False else '')
    M = {t: {k: 0 for k in cols} for t in truths}
    R = {t: {k: 0 for k in EFFECTS} for t in truths}
    for c in cases:
        M.setdefault(tclass(c), {k: 0 for k in cols})[vclass(c)] += 1
        if c['top_ranked']:
            R.setdefault(tclass(c), {k: 0 for k in EFFECTS})[c['top_ranked']] += 1
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(['truth \\ verdict'] + cols)
    for t in M:
        w.writerow([t] + [M[t][k] for k in cols])
    atomic_write_text(out / 'confusion.csv', buf.getvalue())
    buf = io.StringIO()
    keys = list(cases[0])
    w = csv.DictWriter(buf, fieldnames=keys)
    w.writeheader()
    for c in cases:
        w.writerow(c)
    atomic_write_text(out / 'cases.csv', buf.getvalue())
    cost = sum(sim.cost_s.get(n, 0.0) for n in sim.asked)
    L = ['# Gap diagnosis: validation suite (withheld effects)', '',
         'Truth files: `%s/*.toml` (the diagnosis reads only the generated data in `data/`); tier `%s` (truth runs '
         'and model side). ' % (truth_dir, getattr(sim, 'tier', 'smoke')) +
         'Fixed thresholds (seeddem/gap/diagnose.py); nothing tuned per case.', '',
         '## Acceptance figures', '',
         '- withheld effect ranked first: **%d / %d** in-library cases detectable on their design (%.0f %%; '
         'target >= 80 %%; detectability rule: docs/guides/gap.md, seeddem/gap/detect.py)' % (
             len(first), len(inlib), 100.0 * len(first) / max(1, len(inlib))) +
         ('; %d / %d first in the order alone, counting cases where no candidate improves the fit '
          '(every delta chi2 < %g)' % (len(first_order), len(inlib), D.IMPROVES) if len(first_order) != len(first)
          else ''),
         '- attributed with confidence to the right effect: %d / %d' % (len(conf_ok), len(inlib)),
         '- %s (compensated lambda < %g over the whole range; not counted as misses): %s' % (
             detect.NOT_DETECTABLE, detect.LAMBDA_DETECT, '; '.join(
                 '%s (lambda max %.1f; %s; ranked first anyway: %s)' % (
                     c['case'], c['lam_max'], c['detect_hint'], 'yes' if c['top_ranked'] == c['truth'] else 'no')
                 for c in undet) or 'none'),
         '- truth levels below the rule\'s level: %s' % (', '.join(
             '%s (%g < %g)' % (c['case'], c['truth_level'], c['rule_low']) for c in below) or 'none'),
         '- null case(s): %s' % '; '.join('%s -> %s (chi2 %.1f / %d dof, p %.3g)' % (
             c['case'], c['verdict'], c['chi2'], c['dof'], c['p']) for c in nulls),
         '- out-of-library case(s): %s' % '; '.join('%s -> %s%s' % (
             c['case'], c['verdict'], ' (NOT confident: ok)' if not c['confident'] else ' (confident: WRONG)')
             for c in ools),
         '- median shrink of the excess held-out gap (studentised; sqrt(max(gap^2 - 1, 0))), over the in-library '
         'cases with a significant baseline gap: **%s** over %d case(s) (%d in-library cases have a significant '
         'gap; a case whose excess gap before is 0 or whose every fold is unidentifiable has no shrink) '
         '(target >= 60 %%); for information, over the detectable in-library cases with a held-out excess gap '
         '> 0, significant or not: %s over %d case(s)' % (
             report.pct(med), n_med, n_gap, report.pct(med_x), n_x),
         '- cost: %d distinct simulations used (shared cache, %s), %.0f s of simulation wall time when run from '
         'scratch; this call simulated %d new runs in %.0f s; suite wall time %.0f s' % (
             len(sim.asked), sim.cache_dir, cost, sim.simulated, sim.wall_s, wall), '',
         '## Cases', '',
         '| case | truth (level) | verdict | top ranked | rank of truth | baseline chi2 / dof (p) | held-out gap before -> after (folds used / skipped) | shrink of the excess gap (raw) | lambda at the truth level (rule low / high) | ok |',
         '|---|---|---|---|---|---|---|---|---|---|']
    for c in cases:
        L.append('| [%s](%s) | %s (%s) | %s | %s (%s) | %s | %.1f / %d (%.2g) | %s -> %s (%d / %d) | %s (%s) | %s | %s |' % (
            c['case'], c['report'], c['truth'], c['truth_level'], c['verdict'],
            c['top_ranked'] or 'none improves the fit, first: %s' % c['first_in_order'],
            '%.3g' % c['top_level'] if c['top_level'] is not None else '—', c['rank_of_truth'] or '—',
            c['chi2'], c['dof'], c['p'], report.fmt(c['gap_before']), report.fmt(c['gap_after']), c['folds'],
            c['folds_skipped'],
            report.pct(c['shrink']), report.pct(c['shrink_raw']), _lam(c), _okstr(_ok(c))))
    L += ['', '## Confusion matrix (truth x verdict)', '', '| truth \\ verdict | ' + ' | '.join(cols) + ' |',
          '|---' * (len(cols) + 1) + '|']
    for t in M:
        L.append('| %s | ' % t + ' | '.join(str(M[t][k]) for k in cols) + ' |')
    L += ['', '## Top-ranked candidate (truth x top of the ranking, whatever the verdict)', '',
          '| truth \\ top | ' + ' | '.join(EFFECTS) + ' |', '|---' * (len(EFFECTS) + 1) + '|']
    for t in R:
        L.append('| %s | ' % t + ' | '.join(str(R[t][k]) for k in EFFECTS) + ' |')
    atomic_write_text(out / 'summary.md', '\n'.join(L) + '\n')
    atomic_write_json(out / 'summary.json', report._clean({'cases': cases, 'ranked_first': len(first),
                                            'not_detectable': [c['case'] for c in undet],
                                            'first_in_order': len(first_order), 'in_library': len(inlib),
                                            'median_shrink': med, 'median_shrink_cases': n_med,
                                            'in_library_with_gap': n_gap, 'simulations': len(sim.asked),
                                            'simulation_cost_s': cost, 'wall_s': wall,
                                            'new_simulations': sim.simulated, 'new_simulation_s': sim.wall_s}))
    print('ranked first %d/%d, median shrink %s over %d case(s), %d simulations, wall %.0f s -> %s' % (
        len(first), len(inlib), report.pct(med), n_med, len(sim.asked), wall, out / 'summary.md'))


def cmd_levels(a):
    """The detectability rule's truth levels on a measurement plan (a truth file; its effects are ignored)."""
    T = synth.load_truth(a.plan)
    sim = Simulator(a.cache, jobs=a.jobs, tier=suite_tier([T], a.tier), archive_to=a.archive_to)
    text = levels_text(T, a.plan, detect.rule_table(T, sim), sim.failures)
    if a.out:
        atomic_write_text(a.out, text)
    print(text)
    return 0


def levels_text(T, plan_path, R, failures):
    """The levels table in markdown; failures: {run: reason} of the model side (a drained or failed run),
    named at the top: every lambda is then computed without them."""
    L = ['# Detectability rule: truth levels on design `%s`%s' % (
            T['design'], ' (%s)' % ', '.join(T['experiments']) if T.get('experiments') else ''), '']
    if failures:
        L += ['**Provisional: %d model-side run(s) failed or missing (%s); every lambda below is computed without '
              'them.**' % (len(failures), failure_summary(failures)), '']
    L += ['Measurement plan: `%s` (replicates %s). lambda: compensated non-centrality from the model side '
          '(seeddem/gap/detect.py); low = the smallest level with lambda >= %g, high = the smallest with lambda '
          '>= %g or the range maximum.' % (plan_path, T.get('replicates', {}), detect.LAMBDA_DETECT,
                                            detect.LAMBDA_HIGH), '',
          '| effect | range | low (lambda) | high (lambda) | lambda max | note |', '|---|---|---|---|---|---|']
    for e, r in R.items():
        ef = EFFECTS[e]
        L.append('| %s | %s 0-%g | %s | %s | %.1f | %s |' % (
            e, ef.param, ef.hi, '%g (%.1f)' % (r['low'], r['lam_low']) if r['detectable'] else '—',
            '%g (%.1f)' % (r['high'], r['lam_high']) if r['detectable'] else '—', r['lam_max'],
            r['hint'] if not r['detectable'] else ''))
    return '\n'.join(L) + '\n'


def cmd_real(a):
    from seeddem.gap import realcase
    tier = a.tier or 'smoke'
    out = Path(a.out or 'results/gap/physical-%s' % tier)
    lines = realcase.run(out, cache=a.cache, jobs=a.jobs, effects=chosen_effects(a.effects), tier=tier,
                         offline=a.offline, archive_to=a.archive_to)
    text = ('# The real case at tier %s\n\nMade %s at commit %s (the model-side runs\' own scene code versions: '
            'their run.json in the archive).\n\n' % (tier, time.strftime('%Y-%m-%d'), git_commit()) +
            '\n'.join(lines) + '\n')
    atomic_write_text(out / 'summary.md', text)
    print(text)
    return 0


def command_requests(a):
    """(tier, every run the command will ask for): the truth side and the model side, nothing simulated."""
    effs = chosen_effects(getattr(a, 'effects', None))
    if a.cmd == 'real':
        from seeddem.gap import realcase
        return a.tier or 'smoke', realcase.requests(a.tier or 'smoke', effs)
    if a.cmd == 'diagnose':
        _, rows, model, _ = diagnose_inputs(a)
        return a.tier or 'smoke', model_requests(rows, model, a.tier or 'smoke', effs)[0]
    truths = (suite_truths(a.truth_dir) if a.cmd == 'validate' else
              [synth.load_truth(a.truth if a.cmd == 'synth' else a.plan)])
    tier = suite_tier(truths, a.tier)
    reqs = []
    for T in truths:
        if a.cmd != 'levels':
            reqs += synth.truth_requests(T)[1]
        if a.cmd != 'synth':      # the case's diagnosis and the detectability rule: the same design rows
            reqs += model_requests(detect.design_rows(T), T['model'], tier, effs)[0]
    return tier, reqs


def cmd_plan(a):
    tier, reqs = command_requests(a)
    done, copied = adopt_done(reqs, a.cache)
    print('# Plan of `gap %s` at tier %s (cache %s): nothing simulated\n' % (a.cmd, tier, a.cache))
    if copied:
        print('%d done run(s) copied into the cache from the catalogue (a restored archive, another study).\n'
              % copied)
    print('\n'.join(plan.summary(plan.costs(reqs, a.cache, done), a.jobs)))
    return 0


def cmd_physical(a):
    from seeddem.gap import physical
    p = physical.write()
    print('wrote %s' % p)
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(prog='seeddem.gap.cli', description='sim-to-real gap diagnosis')
    ap.add_argument('--cache', default=str(DEFAULT_CACHE), help='shared run cache (run_study directory)')
    ap.add_argument('--jobs', type=int, default=1)
    ap.add_argument('--archive-to', help='an archive directory (archive/<name>) each finished run is packed into at '
                                         'once, so a session that ends mid-run keeps it (seeddem/runs/archive.py)')
    ap.add_argument('--plan', dest='plan_only', action='store_true',
                    help='simulate nothing: the runs the command needs, those the cache holds, the CPU time of the rest')
    ap.add_argument('--tier', choices=list(TIERS), help="the model side's tier (default smoke; validate and "
                                                         "levels: the truth files')")
    sub = ap.add_subparsers(dest='cmd', required=True)
    d = sub.add_parser('diagnose')
    d.add_argument('data')
    d.add_argument('--model', choices=list(MODELS))
    d.add_argument('--holdout', help='comma-separated experiments predicted, not fitted')
    d.add_argument('--out')
    d.add_argument('--effects', help='comma-separated candidate effects (default: the whole library)')
    s = sub.add_parser('synth')
    s.add_argument('truth')
    s.add_argument('out')
    v = sub.add_parser('validate')
    v.add_argument('--truth-dir', default='designs/gap/truth')
    v.add_argument('--out', default='results/gap-validate')
    v.add_argument('--effects', help='comma-separated candidate effects (default: the whole library)')
    lv = sub.add_parser('levels', help='the detectability rule\'s truth levels on a measurement plan')
    lv.add_argument('plan', help='a truth file (its design, noise and replicates; its effects are ignored)')
    lv.add_argument('--out')
    rc = sub.add_parser('real', help='the real case: the embedded physical data, both ways round and together')
    rc.add_argument('--out')
    rc.add_argument('--effects', help='comma-separated candidate effects (default: the whole library)')
    rc.add_argument('--offline', action='store_true', help='simulate nothing: every run from the cache or a '
                                                           'restored archive (a missing one counts as failed)')
    sub.add_parser('physical-data')
    a = ap.parse_args(argv)
    try:
        if a.plan_only:
            if a.cmd == 'physical-data':
                raise InputError('--plan', 'plans a command that simulates (diagnose, real, synth, validate, '
                                 'levels); physical-data simulates nothing')
            return cmd_plan(a)
        return {'diagnose': cmd_diagnose, 'synth': cmd_synth, 'validate': cmd_validate, 'levels': cmd_levels,
                'real': cmd_real, 'physical-data': cmd_physical}[a.cmd](a)
    except InputError as e:
        print(e, file=sys.stderr)
        return 2
    except Drained as e:      # a planned stop (the session's end), not a failure: nothing written is partial
        print(e, file=sys.stderr)
        return 3


if __name__ == '__main__':
    sys.exit(main())
