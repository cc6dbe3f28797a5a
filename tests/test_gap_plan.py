"""The plan of a gap command (`make gap... PLAN=1`): its runs and their cost before anything runs (no YADE).

``RecordingSimulator`` (test double, this file only) records the runs a command asks for and returns no
result, as a simulator whose every run failed would.
"""
import json
from pathlib import Path

import pytest

from seeddem.errors import InputError
from seeddem.gap import cli, plan, synth
from seeddem.gap.detect import design_rows
from seeddem.gap.simulate import _run_name, model_requests, model_table, scene_params, thetas_for
from seeddem.runs import catalogue as C
from seeddem.runs import study

ROOT = Path(__file__).resolve().parents[1]
QUICK_SUITE = ROOT / 'designs' / 'gap' / 'truth_quick'


class RecordingSimulator:
    """Test double of seeddem.gap.simulate.Simulator: records the requests, simulates nothing."""

    def __init__(self, tier):
        self.tier, self.asked = tier, []

    def run(self, requests):
        self.asked += list(requests)
        return [None] * len(requests)


def test_model_requests_are_the_runs_model_table_asks_for():
    T = synth.load_truth(QUICK_SUITE / 'quick_null.toml')
    rows = design_rows(T)
    sim = RecordingSimulator('quick')
    model_table(rows, 'tied', sim)
    assert sim.asked == model_requests(rows, 'tied', 'quick')[0]


def test_truth_requests_are_the_runs_synthesize_asks_for():
    T = synth.load_truth(QUICK_SUITE / 'quick_rolling_resistance_high.toml')
    sim = RecordingSimulator('quick')
    with pytest.raises(InputError, match='experiments'):
        synth.synthesize(T, sim)        # every truth run "failed": no data, but the requests were made
    design, reqs, where = synth.truth_requests(T)
    assert sim.asked == reqs
    lifts = [P for exp, P in reqs if exp == 'lift']
    assert len(lifts) == 5 and {P['mur_seed_seed'] for P in lifts} == {0.1}      # the truth's 5 fills, its effect


def _write_run(cache, exp, P, status, cpu):
    d = Path(cache) / 'runs' / _run_name(exp, P)
    d.mkdir(parents=True)
    (d / 'params.json').write_text(json.dumps(P))
    (d / 'result.json').write_text(json.dumps({'status': status, 'cpu_time_s': cpu}))


def test_costs_count_the_cache_and_cost_the_rest_from_the_nearest_finished_runs(tmp_path):
    rows = design_rows(synth.load_truth(QUICK_SUITE / 'quick_null.toml'))
    lift_cond = next(r.conditions for r in rows if r.experiment == 'lift')
    thetas = thetas_for('tied', rows)

    def lift(seed, effect=None, mus=None):
        return 'lift', scene_params('lift', lift_cond, {'mus': mus} if mus else {}, thetas, 'tied', effect=effect,
                                    seed=seed, tier='quick')
    _write_run(tmp_path, *lift(1), 'done', 600.0)
    _write_run(tmp_path, *lift(2), 'failed', 10.0)
    _write_run(tmp_path, *lift(9, mus=0.64), 'done', 800.0)          # the same class: friction is a float
    _write_run(tmp_path, *lift(9, ('size_dispersion', 0.2)), 'done', 1500.0)
    asked = [lift(1), lift(2), lift(3), lift(3),                      # one done, one failed, one to run (twice)
             lift(1, ('moisture_cohesion', 0.1)),                      # no cohesion run: any lift of the size
             lift(4, ('size_dispersion', 0.1))]                        # a size spread at another level
    rows_ = {r['what']: r for r in plan.costs(asked, tmp_path, done={_run_name(*lift(1))})}
    base = rows_['baseline']
    assert (base['asked'], base['done'], base['failed'], base['to_run']) == (3, 1, 1, 1)
    assert base['each_s'] == 700.0 and base['basis'] == {'the same cost class'}   # median of 600 and 800
    coh = rows_['cohesion_bond on']
    assert coh['to_run'] == 1 and coh['basis'] == {'other switches, the same size'}
    assert coh['each_s'] == 800.0                                      # median of 600, 800 and 1500
    assert rows_['size_sd on']['each_s'] == 1500.0
    text = '\n'.join(plan.summary(list(rows_.values()), jobs=2, cores=2))
    assert 'To simulate: 3 lift; about **0.8 CPU-h** (1 costed from runs with other switches on' in text
    assert 'so about 0.4 h of wall time at JOBS=2' in text
    # wall time is never below the longest run (1500 s), however many cores
    assert 'about 0.4 h of wall time at JOBS=8' in '\n'.join(plan.summary(list(rows_.values()), jobs=8, cores=8))
    assert 'at JOBS=4 on this machine' in '\n'.join(plan.summary(list(rows_.values()), jobs=4, cores=2)) and \
        'about 0.4 h of wall time' in '\n'.join(plan.summary(list(rows_.values()), jobs=4, cores=2))


def test_a_run_with_no_finished_run_of_its_size_is_named_not_costed_at_zero(tmp_path):
    rows = design_rows(synth.load_truth(QUICK_SUITE / 'quick_null.toml'))
    reqs = model_requests(rows, 'tied', 'quick')[0]
    out = plan.costs(reqs, tmp_path, done=set())
    assert sum(r['uncosted'] for r in out) == len({_run_name(x, P) for x, P in reqs})
    assert '(%d run(s) not costed' % sum(r['uncosted'] for r in out) in '\n'.join(plan.summary(out))


def test_plan_of_the_quick_suite_on_an_empty_cache(tmp_path, capsys):
    assert cli.main(['--cache', str(tmp_path), '--plan', 'validate', '--truth-dir', str(QUICK_SUITE)]) == 0
    text = capsys.readouterr().out
    assert 'nothing simulated' in text and not (tmp_path / 'runs').exists()
    line = next(x for x in text.splitlines() if x.startswith('To simulate: '))
    # the lifts: 5 truth fills for each of the 5 distinct truth lifts (the null and the out-of-library case
    # differ only in a drop) and the model side shared by every case: 8 centre fills, 4 per finite
    # difference (mus, e) and 4 per effect probe (6 effects)
    assert '65 lift' in line, line


def test_plan_rejects_what_the_command_rejects(tmp_path, capsys):
    assert cli.main(['--cache', str(tmp_path), '--plan', 'validate', '--truth-dir', str(QUICK_SUITE),
                     '--effects', 'moisture']) == 2
    assert '--effects' in capsys.readouterr().err


def test_levels_plans_only_when_asked(tmp_path, capsys, monkeypatch):
    # levels' own positional argument is called "plan" (a measurement plan): it must not switch --plan on
    called = []
    monkeypatch.setattr(cli, 'cmd_levels', lambda a: called.append(a.plan) or 0)
    truth = str(QUICK_SUITE / 'quick_null.toml')
    assert cli.main(['--cache', str(tmp_path), 'levels', truth]) == 0 and called == [truth]
    assert cli.main(['--cache', str(tmp_path), '--plan', 'levels', truth]) == 0 and called == [truth]
    assert '40 lift' in capsys.readouterr().out          # the model side only: 8 + 2 x 4 + 6 x 4 fills


def test_the_plan_counts_a_run_the_catalogue_holds_from_another_study_as_done(tmp_path, monkeypatch):
    """After `make restore` the done runs sit in the catalogue, not in the gap cache: the plan copies them in
    (simulate.adopt_done, as run_study would) and counts them done instead of costing them."""
    from seeddem.gap.effects import MODELS
    from seeddem.io import atomic_write_json
    monkeypatch.setenv('SEEDDEM_CATALOGUE', str(tmp_path / 'cat.sqlite'))
    th = MODELS['tied']['thetas'](['steel'])
    P = scene_params('drop', {'wall_material': 'steel', 'drop_height': 0.5}, {}, th, 'tied')
    name = _run_name('drop', P)
    r = study.prepare_runs('single_drop.py', [(name, P)], tmp_path / 'elsewhere')[0]
    cat = C.Catalogue()
    cat.register(str((tmp_path / 'elsewhere').resolve()), name, r.key, r.script, r.full, r.comp, r.wd)
    cat.claim(r.key, C.this_owner(), 'local')
    atomic_write_json(r.wd / 'params.json', dict(r.params, output=str(r.wd / 'result.json')))   # as the runner
    atomic_write_json(r.wd / 'result.json', {'status': 'done', 'e_rebound_mean': 0.4, 'cpu_time_s': 19.0})
    cat.finish(r.key, C.this_owner(), 'done', '', '', 19.0, r.wd)

    cache = tmp_path / 'cache'
    from seeddem.gap.simulate import adopt_done
    assert adopt_done([('drop', P)], cache) == ({name}, 1)
    row = plan.costs([('drop', P)], cache, {name})[0]
    assert (row['done'], row['to_run']) == (1, 0)
    assert adopt_done([('drop', P)], cache) == ({name}, 0)          # already in the cache: nothing copied
    assert C.Catalogue().get(r.key)['status'] == 'done'


def test_a_cached_result_the_run_catalogue_does_not_vouch_for_is_planned_to_run_again(tmp_path, monkeypatch):
    """A result.json in the cache that run_study would not reuse (no catalogue row or key: made by other code,
    or by hand) is to simulate, not done; a failed one stays failed (not re-run)."""
    from seeddem.gap.effects import MODELS
    from seeddem.gap.simulate import adopt_done
    monkeypatch.setenv('SEEDDEM_CATALOGUE', str(tmp_path / 'cat.sqlite'))
    th = MODELS['tied']['thetas'](['steel'])
    reqs = [('drop', scene_params('drop', {'wall_material': 'steel', 'drop_height': h}, {}, th, 'tied'))
            for h in (0.5, 0.6)]
    _write_run(tmp_path / 'cache', *reqs[0], 'done', 19.0)
    _write_run(tmp_path / 'cache', *reqs[1], 'failed', 3.0)
    done, copied = adopt_done(reqs, tmp_path / 'cache')
    assert (done, copied) == (set(), 0)
    row = plan.costs(reqs, tmp_path / 'cache', done)[0]
    assert (row['done'], row['failed'], row['to_run'], row['each_s']) == (0, 1, 1, 19.0)
    assert C.Catalogue().get(_key(reqs[0])) is None                 # the plan queued nothing


def _key(req):
    """The catalogue key of a gap request's run."""
    exp, P = req
    return study.prepare_runs('single_drop.py', [(_run_name(exp, P), P)], '/nonexistent-study')[0].key


class _OfflineSimulators:
    """Every Simulator the commands make, offline on an empty cache (the real class: each run it is asked for
    is recorded in ``asked`` and fails 'not in the cache'), so a command asks for its runs and simulates none."""

    def __init__(self, monkeypatch):
        from seeddem.gap import realcase, simulate
        self.made = []
        outer = self

        class Offline(simulate.Simulator):
            def __init__(self, *a, **k):
                super().__init__(*a, **dict(k, offline=True, log=None))
                outer.made.append(self)
        for mod in (cli, realcase, synth):
            monkeypatch.setattr(mod, 'Simulator', Offline)

    def asked(self):
        return set().union(*[s.asked for s in self.made])


@pytest.mark.parametrize('argv, out', [
    (['real'], ['--out', 'report']),
    (['--tier', 'quick', 'diagnose', 'seeddem/gap/data/physical.json', '--holdout', 'lift'], ['--out', 'report']),
    (['levels', str(QUICK_SUITE / 'quick_null.toml')], ['--out', 'levels.md']),
    (['synth', str(QUICK_SUITE / 'quick_rolling_resistance_high.toml')], ['data.json']),
], ids=['real', 'diagnose', 'levels', 'synth'])
def test_the_plan_names_exactly_the_runs_the_command_asks_for(argv, out, tmp_path, monkeypatch, capsys):
    """The plan's requests (cli.command_requests) against the runs the command itself asks its simulator for.
    (validate is synth + the diagnosis on each case's design rows; test_gap_yade.py runs it for real.)"""
    monkeypatch.setenv('SEEDDEM_CATALOGUE', str(tmp_path / 'cat.sqlite'))
    monkeypatch.chdir(ROOT)
    sims = _OfflineSimulators(monkeypatch)
    argv = ['--cache', str(tmp_path / 'cache')] + argv + out[:-1] + [str(tmp_path / out[-1])]
    rc = cli.main(argv)
    # every run "failed": levels writes a provisional table; the others stop with a named reason
    assert rc == (0 if 'levels' in argv else 2)
    if rc:
        assert ('nothing to diagnose' if 'synth' not in argv else 'experiments') in capsys.readouterr().err
    planned = []
    monkeypatch.setattr(cli, 'cmd_plan', lambda a: planned.append(cli.command_requests(a)[1]) or 0)
    assert cli.main(argv[:2] + ['--plan'] + argv[2:]) == 0
    names = {_run_name(x, P) for x, P in planned[0]}
    assert names and names == sims.asked()


def test_a_drained_suite_stops_without_a_verdict_and_a_drained_run_is_not_a_cached_failure(tmp_path, monkeypatch,
                                                                                          capsys):
    """The real Simulator and run_study on an empty cache with DRAIN present: no YADE starts. validate stops
    (rc 3, the drain named) instead of diagnosing a case on part of its runs; levels' simulator counts the
    drained runs as failed (its table says provisional); nothing drained is remembered as failed."""
    from seeddem.gap import simulate
    monkeypatch.setenv('SEEDDEM_CATALOGUE', str(tmp_path / 'cat.sqlite'))
    monkeypatch.chdir(ROOT)
    cache = tmp_path / 'cache'
    cache.mkdir()
    (cache / study.DRAIN).write_text('')
    truths = tmp_path / 'truths'
    truths.mkdir()
    (truths / 'quick_null.toml').write_text((QUICK_SUITE / 'quick_null.toml').read_text())
    rc = cli.main(['--cache', str(cache), 'validate', '--truth-dir', str(truths), '--out', str(tmp_path / 'v')])
    err = capsys.readouterr().err
    truth_runs = synth.truth_requests(synth.load_truth(truths / 'quick_null.toml'))[1]
    assert rc == 3 and 'drained: %d run(s) not started' % len(truth_runs) in err      # the truth's, the first asked
    assert 'run the same command again' in err and not (tmp_path / 'v').exists()     # no case, no summary
    req = truth_runs[:1]
    sim = simulate.Simulator(cache, tier='quick', log=None)
    assert sim.run(req) == [None]
    assert simulate.drained_names(sim.failures) == [_run_name(*req[0])]
    assert simulate.cached_failures(cache, [_run_name(*req[0])]) == {}      # runs once the drain is lifted
    with pytest.raises(simulate.Drained):
        simulate.Simulator(cache, tier='quick', log=None, stop_on_drain=True).run(req)
