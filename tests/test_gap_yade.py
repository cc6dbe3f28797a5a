"""Gap diagnosis on real YADE runs, CI-sized (issue 6): one in-library case and the null case at smoke.

Single-seed tests only (incline + two drop heights; seconds per run), a run cache of its own, three
candidate effects. The withheld effect here is `shape` (the "real" seed is one step rounder than the model
clump): it must be ranked first and the held-out gap must shrink by half; the null case must report no
significant gap. About 6 min on the shared 2-core machine (measured 364-381 s under load).
"""
import json
import subprocess
import time

import pytest

from conftest import ROOT, requires_yade
from seeddem.gap import cli, report, synth
from seeddem.gap.data import parse
from seeddem.gap.simulate import Simulator

EFFECTS = ['shape', 'moisture_cohesion', 'wall_friction']


def _truth(name, effects, seed):
    return {'name': name, 'design': 'ci', 'model': 'tied', 'seed': seed, 'baseline': {'mus': 0.50, 'e': 0.45},
            'effects': effects, 'replicates': {'incline': 1, 'drop': 1},
            'noise': {'sliding_angle_deg': 0.5, 'restitution': 0.015}}


def _plan(tdir, cache):
    """`make gap-validate ... PLAN=1`: the runs it would simulate, {experiment: count}."""
    p = subprocess.run(['make', '-s', 'gap-validate', 'TRUTH_DIR=%s' % tdir, 'CACHE=%s' % cache, 'PLAN=1',
                        'EFFECTS=%s' % ','.join(EFFECTS)], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    line = next(x for x in p.stdout.splitlines() if x.startswith('To simulate: '))
    return {e: int(n) for n, e in (w.split() for w in line[len('To simulate: '):].split(';')[0].split(', '))}


@requires_yade
@pytest.mark.slow          # minutes of real YADE: make test-yade-quick leaves it out
def test_gap_diagnosis_on_yade_null_and_shape(tmp_path):
    t0 = time.time()
    cache = tmp_path / 'runs'
    # the null case through the command line, as `make gap-synth` and `make gap` run it
    truth = tmp_path / 'ci_null.toml'
    T = _truth('ci_null', {}, 21)
    truth.write_text('name = "ci_null"\ndesign = "ci"\nmodel = "tied"\nseed = 21\n'
                     '[baseline]\nmus = 0.50\ne = 0.45\n[replicates]\nincline = 1\ndrop = 1\n'
                     '[noise]\nsliding_angle_deg = 0.5\nrestitution = 0.015\n')
    loaded = synth.load_truth(truth)                                    # the same truth as _truth() gives
    assert {k: loaded[k] for k in ('baseline', 'replicates', 'noise', 'seed')} == \
        {k: T[k] for k in ('baseline', 'replicates', 'noise', 'seed')}
    tdir = tmp_path / 'truths'          # both cases as truth files, for `make gap-validate` at the end
    tdir.mkdir()
    (tdir / 'ci_null.toml').write_text(truth.read_text())
    shape = truth.read_text().replace('ci_null', 'ci_shape').replace('seed = 21', 'seed = 22')
    (tdir / 'ci_shape.toml').write_text(shape + '[effects]\nshape = 1\n')
    planned = _plan(tdir, cache)        # before any run: every run the suite will need, by experiment
    assert planned['incline'] > 0 and planned['drop'] > 0, planned
    assert cli.main(['--cache', str(cache), '--jobs', '2', 'synth', str(truth), str(tmp_path / 'ci_null.json')]) == 0
    assert cli.main(['--cache', str(cache), '--jobs', '2', 'diagnose', str(tmp_path / 'ci_null.json'),
                     '--model', 'tied',
                     '--effects', ','.join(EFFECTS), '--out', str(tmp_path / 'ci_null')]) == 0
    null = json.loads((tmp_path / 'ci_null' / 'diagnosis.json').read_text())
    assert (tmp_path / 'ci_null' / 'report.md').exists()
    assert null['verdict'] == 'no significant gap', null['verdict']
    # the shape case through the library
    sim = Simulator(cache, jobs=2, timeout=600, log=None)
    out = {}
    for name, effects, seed in (('ci_shape', {'shape': 1}, 22),):
        doc = synth.synthesize(_truth(name, effects, seed), sim)
        n, rows = parse(doc)
        res = report.analyse(rows, 'tied', sim, effects=EFFECTS)
        report.write_report(res, tmp_path / n, n, sim, time.time() - t0)
        out[name] = res
        assert (tmp_path / n / 'report.md').exists()
    assert not sim.failures, sim.failures
    sh = out['ci_shape']
    # three observables and two baseline parameters leave one dof: the shape signature is mostly absorbed
    # by mu_s and e, and the chi2 may stay below the gap threshold (measured 2026-12-13: "no significant gap",
    # shape first, held-out gap 1.75 -> 0.24); what must hold is the ranking and the held-out shrink
    assert sh['ranking'][0] == 'shape', (sh['verdict'], sh['ranking'])
    assert sh['effects']['shape']['dchi2'] > max(sh['effects'][e]['dchi2'] for e in EFFECTS if e != 'shape')
    assert sh['heldout']['gap_after'] < 0.5 * sh['heldout']['gap_before'], sh['heldout']
    # the plan named exactly the runs simulated since: the cache holds those and no other, none is left
    ran = {}
    for d in (cache / 'runs').iterdir():
        ran[d.name.split('-')[0]] = ran.get(d.name.split('-')[0], 0) + 1
    assert ran == planned, (ran, planned)
    assert set(_plan(tdir, cache).values()) == {0}
    # `make gap-validate` on both cases, as truth files, through the same run cache: the synthetic data and
    # the model-side runs are those above, so it must simulate nothing and reach the same verdicts
    v = subprocess.run(['make', '-s', 'gap-validate', 'TRUTH_DIR=%s' % tdir, 'OUT=%s' % (tmp_path / 'validate'),
                        'CACHE=%s' % cache, 'EFFECTS=%s' % ','.join(EFFECTS), 'JOBS=1'], cwd=ROOT,
                       capture_output=True, text=True, timeout=900)
    assert v.returncode == 0, v.stderr[-2000:]
    summ = json.loads((tmp_path / 'validate' / 'summary.json').read_text())
    cases = {c['case']: c for c in summ['cases']}
    assert summ['new_simulations'] == 0, summ['new_simulations']
    assert cases['ci_null']['verdict'] == null['verdict']
    assert cases['ci_shape']['truth'] == 'shape' and cases['ci_shape']['first_in_order'] == 'shape'
    assert cases['ci_shape']['verdict'] == sh['verdict']
    assert cases['ci_shape']['gap_after'] == pytest.approx(sh['heldout']['gap_after'])
    assert (tmp_path / 'validate' / 'summary.md').exists() and (tmp_path / 'validate' / 'confusion.csv').exists()
    print('CI gap test: %d simulations, %.0f s' % (sim.simulated, time.time() - t0))


@requires_yade
def test_cohesion_raises_the_sliding_angle_of_a_sphere_as_coulomb_says(tmp_path):
    """One sphere, one contact, pull F = B m g: it slides when m g sin(a) = mu (m g cos(a) + B m g),
    i.e. tan(a) = mu (1 + B / cos(a)). contact_laws' cohesion option must give that angle."""
    import math
    from seeddem.runs.runner import run_scene
    mu, B = 0.4, 0.5
    r = run_scene('single_incline.py', dict(fidelity='smoke', body='sphere', mus_seed_wall=mu, mur_seed_wall=0.5,
                                            cohesion_bond=B, seed=1), tmp_path, timeout=300)
    assert r.ok, r.reason
    a = math.radians(r.result['angle_slide_mean_deg'])
    lhs, rhs = math.tan(a), mu * (1 + B / math.cos(a))
    assert lhs == pytest.approx(rhs, rel=0.02), (math.degrees(a), lhs, rhs)
    assert r.result['contact_law']['cohesion']['bond'] == B


@requires_yade
def test_cohesion_holds_the_lifted_pile_together_instead_of_spreading_it(tmp_path):
    """A smoke lift, same seed, bond 0 and 0.3: the pull keeps the pile on the plate, no wider, and steeper.
    Before 2026-12-24 a seed-wall bridge outlived the lifted cylinder with its full pull: bond 0.3 spread the
    base from 30 to 52 mm, lost 9 seeds and lowered the angle by 2.9 deg (docs/VALIDATION.md)."""
    from seeddem.gap.effects import MODELS
    from seeddem.gap.simulate import scene_params
    from seeddem.runs.runner import run_scene
    thetas = MODELS['per_material']['thetas'](['steel'])
    res = {}
    for bond in (0.0, 0.3):
        P = scene_params('lift', {'wall_material': 'steel'}, {}, thetas, 'per_material',
                         effect=('moisture_cohesion', bond) if bond else None, seed=1, tier='smoke')
        r = run_scene('cylinder_lift.py', P, tmp_path / ('b%g' % bond), timeout=900)
        assert r.ok, r.reason
        res[bond] = r.result
    dry, wet = res[0.0], res[0.3]
    assert wet['n_seeds_lost'] == 0
    assert wet['base_radius_m'] < 1.1 * dry['base_radius_m'], (wet['base_radius_m'], dry['base_radius_m'])
    assert wet['repose_angle_deg'] > dry['repose_angle_deg'], (wet['repose_angle_deg'], dry['repose_angle_deg'])
