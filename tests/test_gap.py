"""Gap diagnosis (issue 6): the statistics on a test double of the simulator (no YADE).

``FakeSimulator`` (test double, this file only) maps scene parameters to observables with a known smooth
law plus seeded noise, so each statement of the method can be checked against the truth it was given.
"""
import math
from pathlib import Path

import numpy as np
import pytest

from seeddem.gap import diagnose as D
from seeddem.gap import cli as gap_cli
from seeddem.gap import designs, report, simulate, synth
from seeddem.gap.data import parse
from seeddem.gap.simulate import model_table

LEVEL = {'paper1_fit8': 0, 'paper1_fit4': 1, 'paper1_fit2': 2, 'paper1_fit1': 3}


class FakeSimulator:
    """Test double of seeddem.gap.simulate.Simulator: an analytic 'scene' per experiment."""

    def __init__(self, noise=1.0):
        self.noise = noise
        self.cache_dir = Path('fake')
        self.simulated, self.wall_s, self.asked, self.cost_s, self.failures = 0, 0.0, set(), {}, {}

    def run(self, requests):
        out = []
        for exp, P in requests:
            rng = np.random.default_rng(P['seed'] * 7919 + len(P['template'] if 'template' in P else ''))
            key = str(sorted(P.items()))
            self.asked.add(key)
            self.simulated += 1
            tpl = Path(P.get('template', 'geometry/templates/paper1_fit4.json')).stem
            lv = LEVEL[tpl] - (1 if exp == 'lift' else 0)
            bond = P.get('cohesion_bond', 0.0)
            mus_w, mus_s = P['mus_seed_wall'], P.get('mus_seed_seed', 0.56)   # per_material: not set on one seed
            mur = P['mur_seed_seed']
            n = self.noise
            if exp == 'incline':
                a = math.degrees(math.atan(mus_w * (1 + 2.0 * bond))) - 6.0 * lv + 0.3 * n * rng.standard_normal()
                out.append({'runs': [{'angle_deg': a + 0.3 * n * rng.standard_normal()} for _ in range(3)]})
            elif exp == 'drop':
                h = P['drop_height']
                e = 0.6 * P['e_seed_wall'] + 0.04 * lv - bond * 0.01 / h + 0.01 * n * rng.standard_normal()
                out.append({'e_rebound_mean': e, 'e_rebound_se': 0.01 * n,
                            'drops': [{'e_rebound': e + 0.03 * n * rng.standard_normal()} for _ in range(8)]})
            else:
                ang = (8 + 14 * mus_s + 4 * mus_w + 60 * mur + 10 * P.get('size_sd', 0.0) + 25 * bond - 2.5 * lv
                       + 1.0 * P['e_seed_seed'])
                H = 6 + 6 * mus_s + 30 * mur + 8 * P.get('size_sd', 0.0) + 10 * bond
                R = 34 - 4 * mus_s - 20 * mur + 12 * P.get('size_sd', 0.0) - 4 * bond
                out.append({'repose_angle_deg': ang + 0.8 * n * rng.standard_normal(),
                            'repose_angle_surface_deg': ang + 0.3 * n * rng.standard_normal(),
                            'pile_height_m': 1e-3 * (H + 0.1 * n * rng.standard_normal()),
                            'base_radius_m': 1e-3 * (R + 0.5 * n * rng.standard_normal()),
                            'repose_angle_ruler_deg': ang + 0.5 * n * rng.standard_normal()})
        return out


def truth(name, effects=None, overrides=None, mus=0.5, e=0.45, seed=3, design='synthetic'):
    T = {'name': name, 'design': design, 'model': 'tied', 'seed': seed, 'baseline': {'mus': mus, 'e': e},
         'effects': effects or {}, 'replicates': {'incline': 3, 'drop': 3, 'lift': 2},
         'noise': {'sliding_angle_deg': 0.3, 'restitution': 0.01, 'repose_angle_surface_deg': 0.2,
                   'pile_height_mm': 0.1, 'base_radius_mm': 0.3}}
    if overrides:
        T['overrides'] = overrides
    return T


def diagnose_truth(T, sim=None):
    sim = sim or FakeSimulator()
    doc = synth.synthesize(T, sim)
    name, rows = parse(doc)
    return report.analyse(rows, 'tied', sim)


# ------------------------------------------------------------------------------------------------
# the pure functions
# ------------------------------------------------------------------------------------------------
def test_projector_removes_what_the_parameters_can_absorb():
    rng = np.random.default_rng(0)
    Js = rng.normal(size=(8, 2))
    I = D.identifiability(Js, ['a', 'b'])
    P = D.projector_out(Js, I['V'], I['pinned'])
    assert np.allclose(P @ Js, 0, atol=1e-12)
    d = rng.normal(size=8)
    assert abs((P @ d) @ Js[:, 0]) < 1e-10


def test_score_equals_likelihood_ratio_for_a_linear_effect():
    rng = np.random.default_rng(1)
    Js = rng.normal(size=(10, 2))
    I = D.identifiability(Js, ['a', 'b'])
    d = rng.normal(size=10)
    z0 = 3 * d + Js @ np.array([0.5, -0.2]) + 0.1 * rng.normal(size=10)
    base = D.baseline_fit(z0, Js, I)
    P = D.projector_out(Js, I['V'], I['pinned'])
    score = D.score_test(base['z'], P @ d)
    fit = D.fit_with_effect(z0, Js, I['V'], I['pinned'], lambda s: s * d, 0.0, 10.0)
    assert score == pytest.approx(base['chi2'] - fit['chi2'], rel=1e-3)
    assert fit['s'] == pytest.approx(3.0, abs=0.15)


def test_one_repose_angle_pins_one_combination_of_mus_and_mur():
    # one observable sensitive to two parameters: rank 1, the second combination is unpinned
    Js = np.array([[14.0 * 0.1, 60 * 0.01]]) / 0.8
    I = D.identifiability(Js, ['mus', 'mur'])
    assert I['pinned'] == 1
    assert I['sv'][1] == pytest.approx(0.0, abs=1e-12)
    w = I['combos'][0][1]
    assert set(w) == {'mus', 'mur'}


def test_effect_curve_interpolates_and_extrapolates():
    g = D.effect_curve([1.0, 2.0], np.array([[1.0, 3.0]]))
    assert g(0.0)[0] == 0 and g(0.5)[0] == pytest.approx(0.5) and g(1.5)[0] == pytest.approx(2.0)
    assert g(3.0)[0] == pytest.approx(5.0)


def test_total_sigma_adds_simulation_noise():
    s = D.total_sigma([0.3], [0.4], [4])
    assert s[0] == pytest.approx(math.sqrt(0.09 + 0.04))


# ------------------------------------------------------------------------------------------------
# the whole diagnosis on the test double
# ------------------------------------------------------------------------------------------------
def test_null_case_reports_no_significant_gap():
    res = diagnose_truth(truth('null'))
    assert not res['gap'], res['verdict']
    assert res['verdict'] == 'no significant gap'


@pytest.mark.parametrize('effect,level', [('rolling_resistance', 0.08), ('moisture_cohesion', 0.12),
                                          ('wall_friction', 0.25), ('size_dispersion', 0.2), ('shape', 1.0)])
def test_withheld_effect_is_ranked_first_and_the_gap_shrinks(effect, level):
    res = diagnose_truth(truth(effect, {effect: level}))
    assert res['gap']
    assert res['ranking'][0] == effect, (res['verdict'], res['ranking'])
    # measured (2026-12-22): shrink 0.74-1.00, level within 5 % of the truth; tolerances at about twice that
    assert res['heldout']['shrink'] > 0.6, res['heldout']
    assert res['effects'][effect]['level'] == pytest.approx(level, rel=0.10)


def test_wall_friction_is_largely_absorbed_on_single_seed_tests():
    # a single seed on a plate sees only the seed-wall friction: the tied mus absorbs the effect entirely
    sim = FakeSimulator(noise=0.0)
    doc = synth.synthesize(truth('w', {'wall_friction': 0.2}, design='single'), sim)
    name, rows = parse(doc)
    res = report.analyse(rows, 'tied', sim)
    assert res['effects']['wall_friction']['detectable'] < D.DETECTABLE
    assert res['effects']['wall_friction']['absorbed'] > 0.95


def test_out_of_library_effect_is_not_attributed_with_confidence():
    ov = [{'when': {'experiment': 'drop', 'drop_height': 0.02}, 'params': {'e_seed_wall': 0.75}},
          {'when': {'experiment': 'drop', 'drop_height': 0.1}, 'params': {'e_seed_wall': 0.62}}]
    res = diagnose_truth(truth('ool', overrides=ov))
    assert res['gap']
    assert not res['confident'], res['verdict']
    assert res['verdict'].startswith('none of the candidates')


def test_model_side_runs_are_shared_between_cases():
    sim = FakeSimulator()
    rows = designs.skeleton_rows('synthetic')
    model_table(rows, 'tied', sim)
    n1 = len(sim.asked)
    model_table(rows, 'tied', sim)
    assert len(sim.asked) == n1          # identical settings: identical run keys (the cache serves them)


def test_report_is_written(tmp_path):
    sim = FakeSimulator()
    doc = synth.synthesize(truth('rr', {'rolling_resistance': 0.08}), sim)
    name, rows = parse(doc)
    res, path = report.run(rows, name, 'tied', sim, tmp_path / 'rep')
    text = path.read_text()
    assert 'Verdict' in text and 'Identifiability' in text and 'rolling_resistance' in text
    for f in ('residual_map.png', 'ranking.png', 'before_after.png', 'diagnosis.json'):
        assert (tmp_path / 'rep' / f).stat().st_size > 0


def test_holdout_split_predicts_the_lift_from_single_seed_tests():
    sim = FakeSimulator()
    doc = synth.synthesize(truth('rr', {'rolling_resistance': 0.08}), sim)
    name, rows = parse(doc)
    res = report.analyse(rows, 'tied', sim, holdout_experiments=['lift'])
    H = res['heldout']
    assert H['mode'] == 'split'
    assert all(math.isnan(z) for r, z in zip(res['rows'], H['z_before_all']) if r.experiment != 'lift')
    assert H['gap_before_all'] > 2    # single-seed tests say nothing of rolling resistance
    # ... so its level cannot be recalibrated from them: the fold is skipped (with the reason), not scored
    assert H['folds'] == 0 and len(H['skipped']) == 1 and 'not identifiable' in H['skipped'][0][1]
    # ... but the baseline's own prediction of the lift stands (the real case's predicted repose angle)
    lift = [i for i, r in enumerate(res['rows']) if r.experiment == 'lift']
    assert all(math.isnan(H['z_before'][i]) and math.isfinite(H['error_before'][i]) for i in lift)
    assert all(np.sign(H['error_before'][i]) == np.sign(H['z_before_all'][i]) for i in lift)


# ------------------------------------------------------------------------------------------------
# the lift's noise (no common random numbers), failed probes, "no candidate improves the fit"
# ------------------------------------------------------------------------------------------------
class CachedFakeSimulator(FakeSimulator):
    """FakeSimulator with a run cache of CACHED extra model-side lift fills per setting (seeds 1..CACHED),
    like Simulator.replicates / replicate_groups; lifts with template `fail` fail, like a pile that never
    comes to rest."""
    CACHED = 10

    def __init__(self, noise=1.0, fail=()):
        super().__init__(noise)
        self.fail = fail
        self.settings = {}

    def run(self, requests):
        out = super().run(requests)
        for k, (exp, P) in enumerate(requests):
            if exp == 'lift' and Path(P.get('template', 'fit4')).stem in self.fail:
                out[k] = None
            if exp == 'lift' and out[k] is not None:
                self.settings.setdefault(simulate.setting_key(exp, P), dict(P))
        return out

    def replicates(self, exp, P):
        if exp != 'lift' or Path(P.get('template', 'fit4')).stem in self.fail:
            return {}
        seeds = range(1, self.CACHED + 1)
        return dict(zip(seeds, FakeSimulator.run(self, [(exp, dict(P, seed=s)) for s in seeds])))

    def replicate_groups(self, exp):
        return [(P, self.replicates(exp, P)) for (x, _), P in self.settings.items() if x == exp]


def test_shrunk_correlation_is_independence_on_few_fills():
    R = np.array([[1.0, -1.0], [-1.0, 1.0]])          # two fills: a correlation of exactly -1
    assert np.allclose(D.shrink_correlation(R, 1), np.eye(2))
    assert np.allclose(D.shrink_correlation(R, 3), np.eye(2))        # nu <= m + 1: still none
    assert D.shrink_correlation(R, 30)[0, 1] == pytest.approx(-27 / 30)


def test_pooled_covariance_removes_each_groups_mean():
    a = np.array([[1.0, 2.0], [3.0, 4.0]])
    cov, nu = D.pooled_covariance([a, a + 100.0, a[:1]], 2)
    assert nu == 2
    assert cov == pytest.approx(np.array([[2.0, 2.0], [2.0, 2.0]]))


def test_diagonal_covariance_is_the_old_sigma():
    C = D.covariance([0.3, 0.2], [0.4, 0.1], [2, 2], [1, 1])
    assert np.sqrt(np.diag(C)) == pytest.approx(D.total_sigma([0.3, 0.2], [0.4, 0.1], [2, 2], [1, 1]))
    assert C[0, 1] == 0


def test_correlated_noise_mode_is_not_evidence():
    # a residual along the model's correlated noise mode: large in sigma units, small once whitened
    se, sd = np.full(3, 0.1), np.ones(3)
    corr = np.array([[1, 0.9, -0.9], [0.9, 1, -0.9], [-0.9, -0.9, 1]])
    J = np.array([[1.0], [0.0], [0.0]])
    eff = {'a': dict(levels=[1.0], delta=np.array([[0.0], [1.0], [-1.0]]), lo=0.0, hi=2.0, discrete=False)}
    y = np.array([1.0, 1.0, -1.0]) * 1.5
    kw = dict(y=y, se=se, f0=np.zeros(3), sim_sd=sd, R0=np.ones(3), J=J, scale=[1.0], names=['p'], effects=eff)
    diag, white = D.diagnose(**kw), D.diagnose(**kw, corr=corr)
    assert white['base']['chi2'] < 0.5 * diag['base']['chi2']
    assert white['base']['z_rows'] == pytest.approx(
        (y - J[:, 0] * white['base']['theta_shift'][0]) / white['sigma'])


def test_jacobian_noise_widens_sigma_with_the_shift():
    kw = dict(y=np.array([3.0, 3.0, 0.0]), se=np.full(3, 0.1), f0=np.zeros(3), sim_sd=np.full(3, 0.1),
              R0=np.ones(3), J=np.array([[1.0], [1.0], [0.0]]), scale=[1.0], names=['p'], effects={})
    a = D.diagnose(**kw)
    b = D.diagnose(**kw, J_sd=np.array([[0.5], [0.0], [0.0]]))
    assert b['sigma'][0] > a['sigma'][0] + 1.0 and b['sigma'][1] == pytest.approx(a['sigma'][1])


def test_no_candidate_improves_the_fit():
    y = np.array([5.0, -5.0, 5.0, -5.0])
    eff = {'a': dict(levels=[1.0], delta=np.zeros((4, 1)), lo=0.0, hi=1.0, discrete=False)}
    res = D.diagnose(y, np.ones(4), np.zeros(4), np.zeros(4), np.ones(4), np.ones((4, 1)), [1.0], ['p'], eff)
    assert res['gap'] and not res['improves']
    assert res['verdict'] == 'none of the candidates explains it (no candidate improves the fit)'


def test_lift_differences_use_every_cached_centre_fill_and_pooled_noise():
    sim = CachedFakeSimulator()
    rows = designs.skeleton_rows('synthetic')
    T = model_table(rows, 'tied', sim)
    lift = np.array([r.experiment == 'lift' for r in rows])
    assert np.all(T['R0'][lift] == sim.CACHED) and np.all(T['R0'][~lift] == 1)
    assert np.all(T['Rp'][lift] == sim.CACHED) and np.all(T['Rp'][~lift] == 1)
    # every replicate group of the cache is pooled: (settings) x (CACHED - 1) dof
    assert np.all(T['noise_dof'][lift] == len(sim.settings) * (sim.CACHED - 1))
    assert np.all(T['J_sd'][lift, 0] > 0) and np.all(T['J_sd'][~lift] == 0)
    # the signature is the probe's mean minus the mean of ALL centre fills
    P = simulate.scene_params('lift', rows[lift.argmax()].conditions, {}, T['thetas'], 'tied',
                              effect=('size_dispersion', 0.2))
    probe = np.mean([1e3 * r['pile_height_m'] for r in sim.replicates('lift', P).values()])
    i = [k for k, r in enumerate(rows) if r.observable == 'pile_height_mm'][0]
    lv = T['effects']['size_dispersion']['levels'].index(0.2)
    assert T['effects']['size_dispersion']['delta'][i, lv] == pytest.approx(probe - T['f0'][i])
    # a correlation matrix between the lift observables of the point, shrunk (this double: independent noise)
    ix = np.flatnonzero(lift)
    assert np.all(np.abs(T['noise_corr'][np.ix_(ix, ix)]) <= 1 + 1e-12)


def test_failed_probe_is_unknown_not_zero():
    sim = CachedFakeSimulator(fail=('paper1_fit2',))           # the shape level-1 lift probe never rests
    # Bond 0.2: at 0.12 this double's cohesion and size-spread lift signatures tie (delta chi2 35.2 / 35.3)
    # once the lift's mu_s step is MUS_BULK_STEP, so the ranking check below would test a coin toss
    doc = synth.synthesize(truth('mc', {'moisture_cohesion': 0.2}), sim)
    name, rows = parse(doc)
    res = report.analyse(rows, 'tied', sim)
    lift = np.array([r.experiment == 'lift' for r in res['rows']])
    d = res['table']['effects']['shape']['delta'][res['keep']]
    assert np.all(np.isnan(d[lift])) and not np.any(np.isnan(d[~lift]))
    E = res['effects']['shape']
    assert list(E['known']) == list(~lift) and E['dof_after'] == (~lift).sum() - res['ident']['pinned'] - 1
    assert np.all(E['d'][lift] == 0)
    assert res['ranking'][0] == 'moisture_cohesion', res['ranking']


# ------------------------------------------------------------------------------------------------
# the held-out metric (plan item P2): hand-computed numbers
# ------------------------------------------------------------------------------------------------
def test_excess_gap_and_its_shrink():
    assert D.excess_gap(0.8) == 0.0 and D.excess_gap(1.0) == 0.0
    assert D.excess_gap(math.sqrt(5.0)) == pytest.approx(2.0)           # sqrt(5 - 1)
    # before sqrt(5) (excess 2), after sqrt(2) (excess 1): half the excess gap is gone
    assert D.excess_shrink(math.sqrt(5.0), math.sqrt(2.0)) == pytest.approx(0.5)
    assert D.excess_shrink(math.sqrt(5.0), 0.9) == pytest.approx(1.0)  # down to the noise floor
    assert math.isnan(D.excess_shrink(0.9, 0.5))                          # nothing to shrink


def test_median_shrink_only_over_cases_with_a_gap():
    cases = [(0.9, True), (0.1, False), (0.5, True), (float('nan'), True), (0.7, True), (-3.0, False)]
    med, n = D.median_shrink(cases)
    assert n == 3 and med == pytest.approx(0.7)
    assert D.median_shrink([(0.2, True), (0.6, True)]) == (pytest.approx(0.4), 2)
    med, n = D.median_shrink([(0.5, False)])
    assert n == 0 and math.isnan(med)


def test_prediction_residual_variance_adds_the_fits_uncertainty():
    # one parameter (a common offset), two training rows of variance 4 and one held-out row of variance 4:
    # the fitted offset has variance 4/2, so the held-out residual has variance 4 + 2 = 6
    C = 4.0 * np.eye(3)
    X = np.ones((3, 1))
    V = D.prediction_residual_cov(C, np.array([2]), np.array([0, 1]), X)
    assert V[0, 0] == pytest.approx(6.0)
    # no fitted parameter: just the row's own variance
    assert D.prediction_residual_cov(C, np.array([2]), np.array([0, 1]), np.zeros((3, 0)))[0, 0] == 4.0
    # the held-out row's noise shares 1 with each training row: 4 + 2 - 2 * (1/2)(1 + 1) = 4
    C2 = C.copy()
    C2[2, :2] = C2[:2, 2] = 1.0
    assert D.prediction_residual_cov(C2, np.array([2]), np.array([0, 1]), X)[0, 0] == pytest.approx(4.0)


def test_fold_without_what_pins_a_parameter_is_skipped():
    # rows 0, 1 see parameter a, row 2 sees b only: holding out row 2 leaves b unidentified
    Js = np.array([[1.0, 0.0], [2.0, 0.0], [0.0, 3.0]])
    ok, why, _ = D.fold_identifiable(Js[:2], 2)
    assert not ok and 'identify 1 of the 2' in why
    assert D.fold_identifiable(Js[1:], 2)[0]
    # an effect that only the baseline's own directions carry on the training rows: not identifiable
    ok, why, _ = D.fold_identifiable(Js[1:], 2, d_t=np.array([1.0, 1.0]))
    assert not ok and 'not identifiable' in why
    # a discrete level needs >= DETECTABLE sigma left after the baseline; a continuous one only a nonzero part
    Js3 = np.array([[1.0], [0.0], [0.0]])
    assert not D.fold_identifiable(Js3, 1, d_t=np.array([0.0, 0.5, 0.0]), discrete=True)[0]
    assert D.fold_identifiable(Js3, 1, d_t=np.array([0.0, 0.5, 0.0]), discrete=False)[0]


def test_heldout_studentises_and_skips_unidentifiable_folds():
    # rows 0, 1, 2 measure the same offset p (sigma 1 each), row 3 sees nothing of it. A residual of +3 in
    # row 0: held out, the others predict 0 with variance 1 + 1/2, so z = 3 / sqrt(1.5); row 3 (J = 0) is
    # predicted by the start point: z = its residual, 0
    e0 = np.array([3.0, 0.0, 0.0, 0.0])
    J = np.array([[1.0], [1.0], [1.0], [0.0]])
    H = D.heldout(e0, J, np.eye(4), None)
    assert H['z_before'][0] == pytest.approx(3.0 / math.sqrt(1.5))
    assert H['z_before'][1] == pytest.approx(-1.5 / math.sqrt(1.5))       # offset (3 + 0) / 2 = 1.5
    assert H['folds'] == 4 and not H['skipped']
    # the raw prediction error, not z times the row's sigma: row 0 is predicted 0, so its error is 3 (z 2.45)
    assert H['error_before'][0] == pytest.approx(3.0) and H['error_before'][1] == pytest.approx(-1.5)
    # only row 0 sees the parameter: holding it out leaves nothing to fit it on
    H = D.heldout(e0, np.array([[1.0], [0.0], [0.0], [0.0]]), np.eye(4), None)
    assert H['folds'] == 3 and len(H['skipped']) == 1 and H['skipped'][0][0] == [0]
    assert math.isnan(H['z_before'][0])


# ------------------------------------------------------------------------------------------------
# the detectability rule (plan item P5): hand-computed numbers
# ------------------------------------------------------------------------------------------------
def _rule_table(d):
    """Two lift rows, one baseline parameter that moves both alike, an effect moving them apart by +-d per
    0.1 of moisture_cohesion: the baseline absorbs nothing of it, lambda(s) = 2 (d s / 0.1)^2 / se^2."""
    from types import SimpleNamespace
    th = SimpleNamespace(name='p', scale=1.0, start=0.0)
    eff = {'moisture_cohesion': {'levels': [0.1], 'delta': np.array([[d], [-d]])}}
    table = dict(f0=np.zeros(2), thetas=[th], J=np.ones((2, 1)), sim_sd=np.zeros(2), R0=np.ones(2),
                 Rp=np.ones(2), noise_corr=np.eye(2), effects=eff, lift_row=np.ones(2, bool))
    rows = [simulate_row('lift', o) for o in ('pile_height_mm', 'base_radius_mm')]
    truth = {'replicates': {'lift': 1}, 'noise': {'pile_height_mm': 1.0, 'base_radius_mm': 1.0},
             'stated_sd': {'pile_height_mm': 1.0, 'base_radius_mm': 1.0}}
    return table, rows, truth


def simulate_row(exp, obs):
    from seeddem.gap.data import Obs
    return Obs(exp, 'p', obs, {'wall_material': 'steel'}, float('nan'), float('nan'), float('nan'), 0)


def test_noncentrality_is_the_compensated_signature_squared():
    from seeddem.gap import detect
    table, rows, truth = _rule_table(10.0)
    se = detect.expected_se(rows, table, truth)
    assert list(se) == [1.0, 1.0]                                       # one fill: the stated sd
    lam = detect.noncentrality(table, se, 'moisture_cohesion', [0.01, 0.1])
    assert lam == pytest.approx([2.0, 200.0])                           # 2 (100 s)^2
    # a signature the baseline can mimic (both rows alike) adds nothing
    table['effects']['moisture_cohesion']['delta'] = np.array([[10.0], [10.0]])
    assert detect.noncentrality(table, se, 'moisture_cohesion', [0.1]) == pytest.approx([0.0], abs=1e-9)


def test_noncentrality_of_a_pure_noise_signature_is_zero_on_average():
    """A lift signature is a difference of fill means: its own noise must not read as an effect. With no effect
    at all (the probe differs from the centre by fill noise only) the rule's unclipped lambda averages 0, at the
    probe level and beyond it (where the noise grows with (s / p)^2); the square alone averages tr(A S A^T) > 0."""
    from seeddem.gap import detect
    table, rows, truth = _rule_table(0.0)
    table.update(sim_sd=np.full(2, 2.0), R0=np.full(2, 8.0), Rp=np.full(2, 4.0))
    se = detect.expected_se(rows, table, truth)
    s_diff = 2.0 * np.sqrt(1 / 8 + 1 / 4)                     # sd of (probe mean - centre mean)
    rng = np.random.default_rng(5)
    lam, raw, clipped = [], [], []
    for _ in range(4000):
        table['effects']['moisture_cohesion']['delta'] = rng.normal(0, s_diff, (2, 1))
        lam.append(detect.noncentrality(table, se, 'moisture_cohesion', [0.1, 0.2], clip=False))
        clipped.append(detect.noncentrality(table, se, 'moisture_cohesion', [0.1, 0.2]))
        table['lift_row'] = np.zeros(2, bool)                 # the same signature without the correction
        raw.append(detect.noncentrality(table, se, 'moisture_cohesion', [0.1, 0.2], clip=False))
        table['lift_row'] = np.ones(2, bool)
    lam, raw, clipped = np.array(lam), np.array(raw), np.array(clipped)
    se_mean = raw.std(axis=0) / np.sqrt(len(raw))
    assert np.all(np.abs(lam.mean(axis=0)) < 4 * se_mean), (lam.mean(axis=0), se_mean)
    assert raw.mean(axis=0)[0] > 10 * se_mean[0] and raw.mean(axis=0)[1] == pytest.approx(4 * raw.mean(axis=0)[0], rel=0.01)
    assert np.all(clipped >= 0) and np.all(clipped == np.maximum(lam, 0))


def test_rule_levels_smallest_detectable_and_high():
    from seeddem.gap import detect
    table, rows, truth = _rule_table(10.0)
    r = detect.rule_levels(table, rows, truth, 'moisture_cohesion')
    # lambda = 20000 s^2 >= 20.7 from s = 0.0322 (rounded up to 0.035); >= 60 from 0.0548 (-> 0.055)
    assert r['detectable'] and r['low'] == pytest.approx(0.035) and r['high'] == pytest.approx(0.055)
    assert r['lam_low'] == pytest.approx(20000 * 0.035 ** 2) and r['lam_low'] >= detect.LAMBDA_DETECT
    # lambda 2 (10 s)^2 <= 18 over the range (max 0.3): not detectable with one fill; with 5 fills (se^2 =
    # 1/5 of the noise sd^2) lambda max = 90: the hint names 5 fills
    table, rows, truth = _rule_table(1.0)
    r = detect.rule_levels(table, rows, truth, 'moisture_cohesion')
    assert not r['detectable'] and r['lam_max'] == pytest.approx(18.0)
    assert r['fills_needed'] == 5 and '5 lift fills' in r['hint']
    # 0.18 N at most: not with 40 fills either
    table, rows, truth = _rule_table(0.1)
    r = detect.rule_levels(table, rows, truth, 'moisture_cohesion')
    assert not r['detectable'] and r['fills_needed'] is None and 'not with up to 40' in r['hint']


def test_the_tier_sets_the_lift_and_leaves_the_single_seed_tests():
    from seeddem.gap.effects import MODELS
    th = MODELS['tied']['thetas'](['steel'])
    smoke = simulate.scene_params('lift', {'wall_material': 'steel'}, {}, th, 'tied')
    quick = simulate.scene_params('lift', {'wall_material': 'steel'}, {}, th, 'tied', tier='quick')
    assert (smoke['fidelity'], smoke['n_seeds']) == ('smoke', 150)
    assert (quick['fidelity'], quick['n_seeds']) == ('quick', 1000)
    assert quick['rest_basis'] == 'pile'
    assert {k: v for k, v in quick.items() if k not in ('fidelity', 'n_seeds', 'rest_basis')} == \
        {k: v for k, v in smoke.items() if k not in ('fidelity', 'n_seeds')}
    for exp in ('incline', 'drop'):
        assert simulate.scene_params(exp, {'wall_material': 'steel'}, {}, th, 'tied', tier='quick') == \
            simulate.scene_params(exp, {'wall_material': 'steel'}, {}, th, 'tied')


def test_an_unknown_tier_is_refused_naming_the_field():
    from seeddem.errors import InputError
    with pytest.raises(InputError, match='tier.*smoke, quick'):
        simulate.Simulator('fake', tier='paper')


def test_a_suite_runs_at_its_truth_files_tier_and_refuses_a_mixed_one():
    from seeddem.errors import InputError
    from seeddem.gap.cli import suite_tier
    quick = [synth.load_truth(p) for p in sorted(Path('designs/gap/truth_quick').glob('*.toml'))]
    assert len(quick) >= 6 and suite_tier(quick) == 'quick'
    assert suite_tier([synth.load_truth('designs/gap/truth/null.toml')]) == 'smoke'
    with pytest.raises(InputError, match='tier'):
        suite_tier(quick, 'smoke')


def test_mass_basis_effect_gives_the_mesh_mass_and_only_at_its_two_levels():
    from seeddem.gap.effects import EFFECTS
    P = {}
    EFFECTS['mass_basis'].apply(P, 1.0, 'cylinder_lift.py')
    assert P['mass_basis'] == 'mesh'
    with pytest.raises(ValueError, match='mass_basis'):
        EFFECTS['mass_basis'].apply(P, 0.5, 'cylinder_lift.py')


def test_the_real_case_reports_prediction_evidence_and_failures(tmp_path, monkeypatch):
    """The real case end to end on the test double: every split's verdict, the best candidate and the runner-up
    with their evidence, the predicted repose angle (the ruler, as paper 1 read its physical piles)."""
    from seeddem.gap import realcase
    sim = FakeSimulator()
    sim.failures['lift-x'] = 'not in the cache or archive (offline)'
    monkeypatch.setattr(realcase, 'Simulator', lambda *a, **k: sim)
    lines = realcase.run(tmp_path, tier='quick')
    text = '\n'.join(lines)
    assert text.count('Evidence: best ') == 3 and text.count('; runner-up ') == 3
    # the double's single-seed tests cannot pin its lift's seed-seed friction: no prediction, the reason, and
    # the start point's reading, labelled as such
    assert 'No prediction of the repose angle (repose_angle_ruler_deg) from the single-seed tests: the other rows ' \
           'identify 7 of the 8 baseline combinations. At the start point (mus_seed_seed 0.56)' in text
    assert 'quick model' in text and '1000 seeds' in text
    assert '1 model-side run(s) failed or missing' in text
    assert lines[0].startswith('**Provisional: 1 model-side run(s) failed or missing')
    assert 'nan' not in text
    # each split's report linked relative to the summary, so the links hold where make gap-archive copies it
    assert 'Report: [physical-holdout-lift/report.md](physical-holdout-lift/report.md)' in text
    assert sorted(p.name for p in tmp_path.iterdir()) == ['physical', 'physical-holdout-incline-drop',
                                                           'physical-holdout-lift']


def test_restitution_gets_a_lift_finite_difference_at_quick_only():
    from seeddem.gap.effects import MODELS
    e = [t for t in MODELS['per_material']['thetas'](['steel']) if t.name == 'e_seed_seed'][0]
    assert not e.acts('cylinder_lift.py', {'wall_material': 'steel'})
    assert e.acts('cylinder_lift.py', {'wall_material': 'steel'}, 'quick')
    assert not e.acts('single_incline.py', {'wall_material': 'steel'}, 'quick')


def test_the_real_case_reports_are_archived_whole(tmp_path):
    from seeddem.gap.realcase import archive_report
    out = tmp_path / 'physical-quick'
    (out / 'physical').mkdir(parents=True)
    (out / 'summary.md').write_text('# the real case\n')
    (out / 'physical' / 'report.md').write_text('report\n')
    (out / 'physical' / 'scratch.tmp').write_text('not archived\n')
    with pytest.raises(FileNotFoundError, match='summary.md'):
        archive_report(tmp_path / 'nothing', tmp_path / 'a' / 'report')
    dest = archive_report(out, tmp_path / 'a' / 'report')
    assert (dest / 'physical' / 'report.md').exists() and not (dest / 'physical' / 'scratch.tmp').exists()
    (out / 'summary.md').write_text('# again\n')
    assert (archive_report(out, dest) / 'summary.md').read_text() == '# again\n'
    assert sorted(p.name for p in (tmp_path / 'a').iterdir()) == ['report']


def test_an_offline_simulator_simulates_nothing_and_names_what_it_lacks(tmp_path, monkeypatch):
    monkeypatch.setenv('SEEDDEM_CATALOGUE', str(tmp_path / 'cat.sqlite'))
    from seeddem.gap.effects import MODELS
    th = MODELS['tied']['thetas'](['steel'])
    P = simulate.scene_params('drop', {'wall_material': 'steel', 'drop_height': 0.5}, {}, th, 'tied')
    sim = simulate.Simulator(tmp_path / 'cache', offline=True, log=None)
    assert sim.run([('drop', P)]) == [None]
    assert sim.simulated == 0 and list(sim.failures.values()) == ['not in the cache or archive (offline)']


def test_the_predicted_repose_angle_line_says_where_it_comes_from():
    """realcase._predicted_lift: a prediction when the single-seed tests identify the lift's combinations; else
    the start point's reading with heldout's reason; nothing numeric without a model value."""
    from types import SimpleNamespace as NS
    from seeddem.gap.realcase import _predicted_lift
    rows = [NS(experiment='drop', observable='restitution', mean=0.46, sd=0.03),
            NS(experiment='lift', observable='repose_angle_ruler_deg', mean=25.25, sd=0.49)]
    res = dict(rows=rows, keep=np.array([True, True]), names=['mus_seed_seed', 'e_wall'],
               theta0=np.array([0.56, 0.5]), sigma=np.array([0.04, 1.5]),
               table=dict(f0=np.array([0.3, 29.0]), J=np.array([[0.0, 0.1], [5.0, 0.0]])),
               heldout=dict(error_before=np.array([np.nan, -2.0]), z_before_all=np.array([np.nan, -1.25]),
                            skipped=[]))
    assert _predicted_lift(res, 'quick') == [
        '  Predicted repose angle (repose_angle_ruler_deg) from the single-seed tests: 27.25 deg (quick model) '
        'against the measured 25.25 ± 0.49 deg (+1.2 predictive sd).']
    res['heldout'].update(error_before=np.array([np.nan, np.nan]),
                          skipped=[([1], 'the other rows identify 1 of the 2 baseline combinations')])
    line, = _predicted_lift(res, 'quick')
    assert 'No prediction' in line and 'identify 1 of the 2' in line and '(mus_seed_seed 0.56)' in line
    assert 'reads 29.00 deg' in line and 'model sigma 1.50 deg' in line
    res['table']['f0'][1] = np.nan
    assert _predicted_lift(res, 'quick') == [
        '  No predicted repose angle (repose_angle_ruler_deg): the other rows identify 1 of the 2 baseline '
        'combinations.']


def test_a_none_verdict_names_the_experiment_that_would_decide_it():
    """realcase._next_experiment: the lift parameter no single-seed row measures, the rows the best candidate
    still misses, the pile's scale below the full cone, and the invisible candidate's separating experiment."""
    from types import SimpleNamespace as NS
    from seeddem.gap.realcase import _next_experiment
    rows = [NS(experiment='drop', point='aluminium', observable='restitution'),
            NS(experiment='lift', point='cone', observable='repose_angle_ruler_deg')]
    res = dict(rows=rows, keep=np.array([True, True]), names=['mus_seed_seed', 'e_wall'], best='shape',
               table=dict(J=np.array([[0.0, 0.1], [5.0, 0.0]])),
               effects=dict(shape=dict(z=np.array([3.1, 0.2]), detectable=5.0),
                            wall_friction=dict(z=np.array([1.0, 1.0]), detectable=0.3)))
    line, = _next_experiment(res, 'quick')
    assert line.startswith('  Next, to decide it: a test that measures mus_seed_seed on its own')
    assert 'e_wall' not in line                                   # the drop measures it
    assert 'shape still misses by more than 2 sigma: drop aluminium restitution (+3.1)' in line
    assert 'FIDELITY=full_cone' in line and 'at quick is the pile' in line
    assert 'for wall_friction, invisible on this plan: a second lift condition' in line
    res['table']['J'][0, 0] = 0.2                                 # now a single-seed row measures it too
    res['effects']['shape']['z'][0] = 1.0
    res['effects']['wall_friction']['detectable'] = 2.0
    assert _next_experiment(res, 'full_cone') == []


def test_a_levels_table_with_missing_runs_says_it_is_provisional():
    T = synth.load_truth(Path(__file__).resolve().parents[1] / 'designs/gap/truth_quick/quick_null.toml')
    R = {'shape': dict(detectable=True, low=1, lam_low=30.0, high=1, lam_high=30.0, lam_max=30.0, hint='')}
    assert 'Provisional' not in gap_cli.levels_text(T, 'p.toml', R, {})
    text = gap_cli.levels_text(T, 'p.toml', R, {'lift-a': 'not run: drained (x)', 'lift-b': 'not run: drained (x)'})
    assert '**Provisional: 2 model-side run(s) failed or missing (2 x not run: drained (x))' in text
    assert '| shape | roundness 0-2 | 1 (30.0) |' in text
