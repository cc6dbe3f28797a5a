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
    rows_ = {r['what']: r for r in plan.costs(asked, tmp_path)}
    base = rows_['baseline']
    assert (base['asked'], base['done'], base['failed'], base['to_run']) == (3, 1, 1, 1)
    assert base['each_s'] == 700.0 and base['basis'] == {'the same settings'}   # median of 600 and 800
    coh = rows_['cohesion_bond on']
    assert coh['to_run'] == 1 and coh['basis'] == {'any run of the size'}
    assert coh['each_s'] == 800.0                                      # median of 600, 800 and 1500
    assert rows_['size_sd on']['each_s'] == 1500.0
    text = '\n'.join(plan.summary(list(rows_.values()), jobs=2, cores=2))
    assert 'To simulate: 3 lift; about **0.8 CPU-h**, so about 0.4 h of wall time at JOBS=2' in text
    assert 'at JOBS=4 on this machine' in '\n'.join(plan.summary(list(rows_.values()), jobs=4, cores=2)) and \
        'about 0.4 h of wall time' in '\n'.join(plan.summary(list(rows_.values()), jobs=4, cores=2))


def test_a_run_with_no_finished_run_of_its_size_is_named_not_costed_at_zero(tmp_path):
    rows = design_rows(synth.load_truth(QUICK_SUITE / 'quick_null.toml'))
    reqs = model_requests(rows, 'tied', 'quick')[0]
    out = plan.costs(reqs, tmp_path)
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
    from seeddem.runs import catalogue as C
    from seeddem.runs import study
    monkeypatch.setenv('SEEDDEM_CATALOGUE', str(tmp_path / 'cat.sqlite'))
    th = MODELS['tied']['thetas'](['steel'])
    P = scene_params('drop', {'wall_material': 'steel', 'drop_height': 0.5}, {}, th, 'tied')
    name = _run_name('drop', P)
    r = study.prepare_runs('single_drop.py', [(name, P)], tmp_path / 'elsewhere')[0]
    cat = C.Catalogue()
    cat.register(str((tmp_path / 'elsewhere').resolve()), name, r.key, r.script, r.full, r.comp, r.wd)
    cat.claim(r.key, C.this_owner(), 'local')
    atomic_write_json(r.wd / 'params.json', r.full)                  # as the runner leaves a run
    atomic_write_json(r.wd / 'result.json', {'status': 'done', 'e_rebound_mean': 0.4, 'cpu_time_s': 19.0})
    cat.finish(r.key, C.this_owner(), 'done', '', '', 19.0, r.wd)

    cache = tmp_path / 'cache'
    assert plan.costs([('drop', P)], cache)[0]['done'] == 0          # the cache alone does not know it
    from seeddem.gap.simulate import adopt_done
    assert adopt_done([('drop', P)], cache) == 1
    row = plan.costs([('drop', P)], cache)[0]
    assert (row['done'], row['to_run']) == (1, 0)
    assert adopt_done([('drop', P)], cache) == 0                     # already in the cache: nothing copied
