"""What a gap command will simulate and what it will cost, before it runs (``make gap... PLAN=1``).

Every run of a gap command is known before the first one starts: the model side sits at the start point
(``simulate.model_requests``) and the truth side at the truth file's settings (``synth.truth_requests``).
Because a run is named by its parameters, the cache shows which runs are already done. The rest are costed
from the CPU time of finished runs in the cache that share their scene, tier and *cost class*. The cost class
is every non-numeric setting, plus whether each effect switch is on: cohesion's PyRunner, a size spread or a
coarser clump changes a lift's cost more than any friction value does. A run with no finished analogue is
counted and named, never costed at zero.
"""
import os
import statistics
from collections import OrderedDict
from pathlib import Path

from seeddem.gap.effects import EFFECTS, EXPERIMENTS, MODELS, SCENE_FIXED
from seeddem.gap.simulate import _run_name, cached_failures, read_cache


def _switch_keys():
    """Scene parameters an effect switches (numeric), apart from the baseline's friction and restitution."""
    keys = set()
    for e in EFFECTS.values():
        for scene in e.scenes:
            for lv in e.probes_for(scene) or (e.hi,):
                P = {'mus_seed_wall': 0.0}
                e.apply(P, lv, scene)
                keys |= {k for k, v in P.items() if isinstance(v, (int, float))}
    baseline = {s for m in MODELS.values() for t in m['thetas'](['steel', 'other']) for s in t.sets}
    return keys - baseline


SWITCHES = _switch_keys()


def cost_class(exp, P):
    """(experiment, settings that set a run's cost): strings and integers exactly, effect switches on/off."""
    out = []
    for k, v in sorted(P.items()):
        if k in ('seed', 'output'):
            continue
        if k in SWITCHES:
            out.append((k, bool(v)))
        elif not isinstance(v, float):
            out.append((k, v))
    return exp, tuple(out)


def label(exp, P):
    """A cost class in words: the effect switches that are on ('baseline' when none is: the centre, the
    finite-difference steps and a truth without effects)."""
    fixed = SCENE_FIXED[EXPERIMENTS[exp]['scene']]
    on = ['%s on' % k for k in sorted(SWITCHES) if isinstance(P.get(k), float) and P[k]]
    if 'template' in P and P['template'] != fixed.get('template'):
        on.append('template %s' % Path(P['template']).stem)
    if 'mass_basis' in P:
        on.append('mass_basis %s' % P['mass_basis'])
    return ', '.join(on) or 'baseline'


def cpu_s(result):
    """A finished run's CPU time (its wall time when older runs did not record CPU); None if neither is > 0."""
    v = result.get('cpu_time_s') or result.get('wall_time_s')
    return float(v) if v and float(v) > 0 else None


def analogue_keys(exp, P):
    """The keys a run is costed by, nearest first: its cost class; its experiment, switches and the scene's
    size settings (seeds, orientations, fidelity); the experiment and the size settings alone."""
    size = tuple((k, P.get(k)) for k in SIZE_KEYS)
    return [cost_class(exp, P), (exp, label(exp, P), size), (exp, size)]


SIZE_KEYS = ('fidelity', 'n_seeds', 'n_orientations', 'rest_basis')
NEAREST = ('the same cost class', 'the same switches and size', 'other switches, the same size')


def costs(requests, cache_dir, done):
    """Rows, one per (experiment, switches) of the unique requests: dict(experiment, what, asked, done,
    failed, to_run, each_s (median CPU of the costed runs to simulate), basis (how they were costed),
    uncosted (runs with no finished analogue), cpu_s, longest_s). ``done``: the names the command would reuse
    (simulate.adopt_done); a run failed in the cache is not run again (simulate.cached_failures)."""
    analogues = {}
    for exp, P, d in read_cache(cache_dir).values():
        if d.get('status') == 'done' and cpu_s(d) is not None:
            for key in analogue_keys(exp, P):
                analogues.setdefault(key, []).append(cpu_s(d))
    unique = OrderedDict((_run_name(x, Q), (x, Q)) for x, Q in requests)
    failed = cached_failures(cache_dir, [n for n in unique if n not in done])
    rows = OrderedDict()
    for name, (exp, P) in unique.items():
        what = label(exp, P)
        r = rows.setdefault((exp, what), dict(experiment=exp, what=what, asked=0, done=0, failed=0, to_run=0,
                                              each=[], basis=set(), uncosted=0))
        r['asked'] += 1
        if name in done or name in failed:
            r['done' if name in done else 'failed'] += 1
            continue
        r['to_run'] += 1
        for level, key in enumerate(analogue_keys(exp, P)):
            if key in analogues:
                r['each'].append(statistics.median(analogues[key]))
                r['basis'].add(NEAREST[level])
                break
        else:
            r['uncosted'] += 1
    for r in rows.values():
        r['cpu_s'] = sum(r['each'])
        r['longest_s'] = max(r['each'], default=0.0)
        r['each_s'] = statistics.median(r['each']) if r['each'] else None
    return list(rows.values())


def summary(rows, jobs=1, cores=None):
    """Markdown lines: the table and the totals (wall time: CPU time over the jobs that get a core each, and
    never less than the longest run)."""
    par = max(1, min(jobs, cores or os.cpu_count() or 1))
    L = ['| experiment | switches on | asked | done in the cache | failed there (not re-run) | to simulate | CPU '
         'each (median) | costed from finished runs of | CPU to simulate |', '|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        basis = ', '.join(b for b in NEAREST if b in r['basis'])
        if r['uncosted']:
            basis += ('; ' if basis else '') + '%d with none' % r['uncosted']
        L.append('| %s | %s | %d | %d | %d | %d | %s | %s | %.2f h |' % (
            r['experiment'], r['what'], r['asked'], r['done'], r['failed'], r['to_run'],
            '%.0f s' % r['each_s'] if r['each_s'] is not None else '—', basis or '—', r['cpu_s'] / 3600))
    by_exp = OrderedDict()
    for r in rows:
        by_exp[r['experiment']] = by_exp.get(r['experiment'], 0) + r['to_run']
    cpu = sum(r['cpu_s'] for r in rows)
    wall = max([cpu / par] + [r['longest_s'] for r in rows])
    unknown = sum(r['uncosted'] for r in rows)
    borrowed = sum(r['to_run'] - r['uncosted'] for r in rows if r['basis'] == {NEAREST[2]})
    notes = ['%d run(s) not costed: no finished run of their size in the cache' % unknown] if unknown else []
    if borrowed:
        notes.append('%d costed from runs with other switches on: too low where a switch adds work, as '
                     'cohesion does' % borrowed)
    L += ['', 'To simulate: %s; about **%.1f CPU-h**%s, so about %.1f h of wall time at JOBS=%d on this machine '
              'with nothing else running (CPU time over %d job(s) with a core each, and no less than the longest '
              'run; YADE jobs beyond the cores share them and gain nothing).' % (
              ', '.join('%d %s' % (n, e) for e, n in by_exp.items()) or 'nothing', cpu / 3600,
              ' (%s)' % '; '.join(notes) if notes else '', wall / 3600, max(1, jobs), par)]
    return L
