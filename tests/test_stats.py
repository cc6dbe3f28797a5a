"""Statistics on synthetic data with known answers (independent of the papers)."""
import numpy as np
import scipy.optimize
import pytest

from seeddem.stats import doe
from seeddem import stats
from seeddem.reports import tables
from seeddem.errors import InputError


def _rng():
    return np.random.default_rng(12345)


# ---------------------------------------------------------------------------------------------- screening

def test_pb_effects_of_an_additive_model_are_exact():
    x = doe.plackett_burman(11)
    y = 10 + 2.0 * x[:, 0] - 0.5 * x[:, 3] + 0.25 * x[:, 7]
    eff = stats.pb_effects(x, y)
    expect = np.zeros(11)
    expect[[0, 3, 7]] = [4.0, -1.0, 0.5]                      # effect = 2 x coefficient
    assert np.allclose(eff, expect, atol=1e-12)
    assert np.allclose(stats.pb_sum_of_squares(x, y), 12 * expect ** 2 / 4)


def test_pb_anova_error_from_dummies_and_t_equals_sqrt_f():
    x = doe.plackett_burman(11)
    y = 5 + 1.0 * x[:, 0] + 0.3 * x[:, 1] + _rng().normal(0, 0.1, 12)
    names = list("ABCDEFGHJKL")
    an = stats.pb_anova(x, y, names, dummies=("J", "K", "L"))
    res = an.row("Residual")
    assert res.df == 3
    assert res.ss == pytest.approx(sum(an.row(d).ss for d in "JKL"))
    assert an.row("Model").ss + res.ss == pytest.approx(an.row("Cor Total").ss)
    assert sum(an.row(n).contribution_pct for n in names) == pytest.approx(100.0)
    tn, t, tcrit, tbonf = stats.standardized_effects(an)
    for n, tv in zip(tn, t):
        r = an.row(n)
        if np.isfinite(r.f):
            assert tv ** 2 == pytest.approx(r.f)
    assert tcrit == pytest.approx(3.182446, abs=1e-5) and tbonf > tcrit      # t(0.975, 3)
    red = stats.pb_anova(x, y, names, dummies=("J", "K", "L"), model_terms=("A", "B"))
    assert red.row("Residual").df == 9 and red.row("Model").df == 2


def test_pb_anova_with_a_missing_run_uses_least_squares():
    x = doe.plackett_burman(11)
    y = 10 + 2.0 * x[:, 0] - 0.5 * x[:, 3] + _rng().normal(0, 0.01, 12)
    an = stats.pb_anova(x[1:], y[1:], list("ABCDEFGHJKL"), dummies=("J", "K", "L"), model_terms=("A", "D"))
    assert an.row("A").effect == pytest.approx(4.0, abs=0.05) and an.row("D").effect == pytest.approx(-1.0, abs=0.05)
    assert an.row("Residual").df == 11 - 1 - 2
    with pytest.raises(InputError):
        stats.pb_anova(x[:5], y[:5], list("ABCDEFGHJKL"), dummies=("J", "K", "L"))


def test_pb_anova_input_errors():
    x = doe.plackett_burman(3, 8)
    with pytest.raises(InputError) as exc:
        stats.pb_anova(x, np.ones(7), list("ABC"))          # 8 runs, 7 responses
    assert exc.value.field == "coded"
    with pytest.raises(InputError) as exc:
        stats.pb_anova(x, np.arange(8.0), list("ABC"), dummies=("Z",))
    assert exc.value.field == "dummies"


# ---------------------------------------------------------------------------------------------- RSM

def _known_quadratic():
    low, high = np.array([0.36, 0.032, 0.45]), np.array([0.60, 0.064, 0.55])
    terms = stats.model_terms(3)
    coef_actual = np.array([302.95, -218.92, -902.19, -886.67, 62.5, 102.5, 1162.5, 143.17, 2799.48, 784.67])
    coded = doe.box_behnken(3, 3)
    x = (low + high) / 2 + coded * (high - low) / 2
    y = stats.model_matrix(x, terms) @ coef_actual
    return x, y, low, high, terms, coef_actual


def test_rsm_recovers_a_known_quadratic_to_1e8():
    x, y, low, high, terms, a = _known_quadratic()
    fit = stats.rsm_fit(x, y, low, high, "DHF")
    assert np.allclose(fit.coef_actual, a, rtol=1e-8, atol=1e-8)
    b = stats.actual_to_coded_coefficients(a, terms, fit.center, fit.half_range)
    assert np.allclose(fit.coef_coded, b, rtol=1e-8, atol=1e-8)
    assert fit.rss < 1e-16 * max(1.0, float(y @ y))
    pts = np.array([[0.4, 0.05, 0.47], [0.59, 0.033, 0.54]])
    assert np.allclose(fit.predict(pts), stats.model_matrix(pts, terms) @ a)


def test_coded_actual_conversion_round_trip_with_random_coefficients():
    rng = _rng()
    terms = stats.model_terms(4)
    c, h = rng.uniform(-2, 2, 4), rng.uniform(0.1, 3, 4)
    b = rng.normal(size=len(terms))
    a = stats.coded_to_actual_coefficients(b, terms, c, h)
    assert np.allclose(stats.actual_to_coded_coefficients(a, terms, c, h), b, atol=1e-10)
    x = rng.normal(size=(20, 4))
    assert np.allclose(stats.model_matrix(x, terms) @ a, stats.model_matrix((x - c) / h, terms) @ b)
    with pytest.raises(InputError):
        stats.coded_to_actual_coefficients([1.0, 2.0], [(), (0, 0)], c[:1], h[:1])   # not hierarchical


def test_anova_partial_ss_lack_of_fit_and_press():
    rng = _rng()
    x = doe.box_behnken(3, 3)
    y = 1 + x[:, 0] + 0.5 * x[:, 0] ** 2 + 0.3 * x[:, 1] * x[:, 2] + rng.normal(0, 0.1, 15)
    y[-3:] = [1.19, 0.71, 0.40]                                   # centre points
    fit = stats.rsm_fit(x, y, [-1] * 3, [1] * 3)
    an = stats.anova_table(fit)
    # partial SS = drop-the-term refit = b^2 / [(X'X)^-1]_jj
    m = stats.model_matrix(fit.x_coded, fit.terms)
    cjj = np.diag(np.linalg.inv(m.T @ m))[1:]
    assert np.allclose(stats.partial_sum_of_squares(fit), fit.coef_coded[1:] ** 2 / cjj)
    pe = an.row("Pure Error")
    assert pe.ss == pytest.approx(np.var([1.19, 0.71, 0.40]) * 3) and pe.df == 2
    lof = an.row("Lack of Fit")
    assert lof.ss + pe.ss == pytest.approx(fit.rss) and lof.df == 3
    assert lof.f == pytest.approx((lof.ss / 3) / (pe.ss / 2))
    # PRESS against explicit leave-one-out refits
    loo = 0.0
    for i in range(15):
        keep = np.arange(15) != i
        coef, *_ = np.linalg.lstsq(m[keep], y[keep], rcond=None)
        loo += (y[i] - m[i] @ coef) ** 2
    assert stats.press(fit) == pytest.approx(loo)
    st = an.stats
    sst = ((y - y.mean()) ** 2).sum()
    assert st["R²"] == pytest.approx(1 - fit.rss / sst)
    assert st["Adjusted R²"] == pytest.approx(1 - (fit.rss / 5) / (sst / 14))
    assert st["Predicted R²"] == pytest.approx(1 - loo / sst)


def test_rsm_optimum_finds_interior_and_boundary_optima():
    x = doe.box_behnken(3, 3)
    y = 5 + (x[:, 0] - 0.3) ** 2 + 2 * (x[:, 1] + 0.2) ** 2 + 0.5 * x[:, 2]   # min at (0.3, -0.2, -1)
    fit = stats.rsm_fit(x, y, [-1] * 3, [1] * 3)
    xo, yo = stats.rsm_optimum(fit, [[-1, 1]] * 3, "min")
    assert np.allclose(xo, [0.3, -0.2, -1.0], atol=1e-5) and yo == pytest.approx(4.5, abs=1e-8)
    xm, ym = stats.rsm_optimum(fit, [[-1, 1]] * 3, "max")
    # max at the corner (-1, 1, 1): 5 + 1.3^2 + 2 * 1.2^2 + 0.5 = 10.07
    assert np.allclose(xm, [-1.0, 1.0, 1.0], atol=1e-6) and ym == pytest.approx(10.07, abs=1e-8)


def test_target_region_of_a_linear_response_is_a_slab():
    x = doe.box_behnken(3, 3)
    y = 10 + 2.0 * x[:, 0] + 0.01 * _rng().normal(size=15)
    fit = stats.rsm_fit(x, y, [-1] * 3, [1] * 3, "ABC", order="linear")
    reg = stats.target_region(fit, [[-1, 1]] * 3, target=10.0, tol=0.2, n_grid=41)
    assert reg.dimension == 2
    assert reg.extent_pct[0] < 15 and reg.extent_pct[1] == pytest.approx(100) and reg.extent_pct[2] == pytest.approx(100)
    assert abs(reg.normal_coded[0]) > 0.99
    assert abs(reg.principal_axes[0, -1]) > 0.99                  # thinnest principal axis is along A
    assert reg.thickness_coded == pytest.approx(0.2, rel=0.05)
    assert "2-D surface" in reg.statement() and "cap" not in reg.statement()
    empty = stats.target_region(fit, [[-1, 1]] * 3, target=100.0, tol=0.1)
    assert len(empty.points) == 0


def test_compare_published_equation_flags_only_real_mismatches():
    x, y, low, high, terms, a = _known_quadratic()
    y = y + _rng().normal(0, 0.3, y.size)
    fit = stats.rsm_fit(x, y, low, high)
    ok = stats.compare_published_equation(np.round(fit.coef_actual, 2), x, y, coeff_decimals=2)
    assert ok.consistent and ok.residual_ss <= ok.rounding_ss_bound
    bad = fit.coef_actual.copy()
    bad[6] += 500.0                                               # a wrong HF coefficient
    chk = stats.compare_published_equation(bad, x, y)
    assert not chk.consistent and chk.residual_ss > chk.ls_residual_ss
    low_report = stats.compare_published_equation(fit.coef_actual, x, y, reported_residual_ss=fit.rss / 10)
    assert not low_report.consistent and "below the least-squares minimum" in low_report.reasons[0]


def test_find_response_reassignments_recovers_a_shuffle():
    x = doe.box_behnken(3, 3)
    true_y = 3 + x[:, 0] - x[:, 1] * x[:, 2] + 0.7 * x[:, 1] ** 2 + np.linspace(0, 0.05, 15)
    fit = stats.rsm_fit(x, true_y, [-1] * 3, [1] * 3)
    printed = stats.partial_sum_of_squares(fit)
    perm = np.arange(15)
    perm[[8, 9]] = [9, 8]                                         # two runs with x0 = 0 swapped
    shuffled = true_y[perm]
    groups = [[i for i in range(12) if x[i, 0] == lv] for lv in (-1, 0, 1)]
    found = stats.find_response_reassignments(x, shuffled, groups, fit.terms, printed, 1e-9)
    assert any(np.allclose(shuffled[p], true_y) for p in found)


# ---------------------------------------------------------------------------------------------- orthogonal / lines

def test_range_analysis_min_max_and_unequal_counts():
    lv = np.array([[1, 1], [1, 2], [2, 1], [2, 2], [3, 1], [3, 2]])
    y = np.array([1.0, 2.0, 5.0, 6.0, 3.0, 3.0])
    ra = stats.range_analysis(lv, y, goal="max")
    assert np.allclose(ra.K[:, 0], [3, 11, 6]) and np.isnan(ra.K[2, 1])
    assert np.allclose(ra.k[:2, 1], [3.0, 11 / 3])
    assert np.allclose(ra.R, [4.0, 11 / 3 - 3]) and ra.order == (0, 1)
    assert ra.optimal == (2, 2)
    assert stats.range_analysis(lv, y, goal="min").optimal == (1, 1)
    with pytest.raises(InputError):
        stats.range_analysis(lv, y, goal="best")


def test_range_analysis_se_of_R_from_replicates():
    l4 = np.array([[1, 1, 1], [1, 2, 2], [2, 1, 2], [2, 2, 1]])
    assert np.all(np.isnan(stats.range_analysis(l4, [1.0, 2.0, 3.0, 4.0]).R_se))     # one run per row
    lv = np.vstack([l4, l4])
    y = np.array([1.0, 2.0, 3.0, 4.0, 1.2, 2.4, 2.8, 4.0])    # second fills: +0.2, +0.4, -0.2, 0
    ra = stats.range_analysis(lv, y)
    # pooled within-row variance: (0.02 + 0.08 + 0.02 + 0) / 4 rows of 1 df each; each k averages 4 runs
    s = np.sqrt((0.02 + 0.08 + 0.02) / 4)
    assert ra.replicate_dof == 4
    assert np.allclose(ra.R_se, s * np.sqrt(1 / 4 + 1 / 4))
    (a, b, d, se, resolved), _ = stats.order_steps(ra)
    assert (a, b) == ra.order[:2] and d == pytest.approx(ra.R[a] - ra.R[b]) and se == pytest.approx(s * np.sqrt(2 * 0.5))
    assert resolved == (d > 2 * se)
    h, rows = tables.range_analysis_rows(ra, ["A", "B", "C"])
    assert [r for r in rows if r[0].startswith("se(R)")][0][1] == pytest.approx(ra.R_se[0])
    # a third fill of row 4 only: k averages row means, so factor C (rows 1 and 4 at level 1) stays balanced
    lv3, y3 = np.vstack([lv, l4[3:]]), np.append(y, 6.0)
    ra3 = stats.range_analysis(lv3, y3)
    means = np.array([1.1, 2.2, 2.9, (4 + 4 + 6) / 3])
    assert ra3.k[0, 2] == pytest.approx((means[0] + means[3]) / 2) and ra3.K[0, 2] == pytest.approx(ra3.k[0, 2] * 5)
    s3 = np.sqrt((0.02 + 0.08 + 0.02 + np.var([4, 4, 6], ddof=1) * 2) / 5)
    assert ra3.R_se[2] == pytest.approx(s3 * np.sqrt((1 / 2 + 1 / 3) / 4 + (1 / 2 + 1 / 2) / 4))


def test_linear_fit_and_inverse():
    x = np.array([1.0, 2.0, 3.0, 4.0])
    y = 0.5 + 2.0 * x + np.array([0.01, -0.02, 0.02, -0.01])
    f = stats.linear_fit(x, y)
    slope, icpt = np.polyfit(x, y, 1)
    assert f.slope == pytest.approx(slope) and f.intercept == pytest.approx(icpt)
    assert f.r == pytest.approx(np.corrcoef(x, y)[0, 1]) and f.r2 == pytest.approx(f.r ** 2)
    assert float(stats.inverse_linear(f, f.predict(2.5))) == pytest.approx(2.5)
    with pytest.raises(InputError):
        stats.linear_fit([1.0, 1.0], [2.0, 3.0])


# ---------------------------------------------------------------------------------------------- tables

def test_tables_layout_and_atomic_files(tmp_path):
    x = doe.box_behnken(3, 3)
    y = 1 + x[:, 0] + 0.5 * x[:, 0] ** 2 + _rng().normal(0, 0.1, 15)
    fit = stats.rsm_fit(x, y, [-1] * 3, [1] * 3, "DHF")
    an = stats.anova_table(fit)
    csv_p, md_p = tables.write_anova(tmp_path / "anova", an)
    md = md_p.read_text()
    assert "| Source | Sum of Squares | df | Mean Square | F-value | p-value |" in md
    assert "Lack of Fit" in md and "Pure Error" in md and "Cor Total" in md and "significant" in md
    first = csv_p.read_text().splitlines()[1].split(",")
    assert first[0] == "Model" and float(first[1]) == pytest.approx(an.row("Model").ss, rel=1e-15)
    assert tables.fmt_p(3e-6) == "< 0.0001" and tables.fmt_p(0.01234) == "0.0123"
    text = tables.write_rsm_report(tmp_path / "rsm", fit, an, "y")
    assert (tmp_path / "rsm_coefficients_coded.md").exists() and "Adeq Precision" in text
    h, rows = tables.coefficient_rows(fit)
    assert h[1] == "Coefficient Estimate" and rows[1][6] == pytest.approx(1.0)   # orthogonal: VIF 1 for D
    assert not list(tmp_path.glob("*.tmp"))


# ---------------------------------------------------------------------------------------------- optimiser failure
# (issue 27) An optimiser's failure must be reported, never silently replaced. These tests force scipy's
# optimisers to fail, as SLSQP does on some numeric kernels (OpenBLAS Haswell/Zen: "Iteration limit reached").

def _paper1_bbd_fit():
    from seeddem.papers import paperdata as P
    x = np.array([row[:3] for row in P.TABLE5_BBD], float)
    y = np.array([row[3] for row in P.TABLE5_BBD], float)
    return stats.rsm_fit(x, y, [0.36, 0.032, 0.45], [0.6, 0.064, 0.55], "DHF"), [[0.36, 0.6], [0.032, 0.064],
                                                                               [0.45, 0.55]]


def _failing(monkeypatch, fail):
    """Make scipy.optimize.minimize (as stats uses it) return a failed result whenever fail(method, call) holds."""
    from scipy import optimize as so
    real, calls = so.minimize, []

    def fake(fun, x0, *a, method=None, **kw):
        calls.append(method)
        r = real(fun, x0, *a, method=method, **kw)
        if fail(method, len(calls) - 1):
            r.success, r.message, r.x = False, "Iteration limit reached (forced by the test)", np.asarray(x0) + 1e-3
        return r
    monkeypatch.setattr(scipy.optimize, "minimize", fake)
    return calls


def test_nearest_centre_optimum_ignores_a_start_that_did_not_converge(monkeypatch):
    fit, bounds = _paper1_bbd_fit()
    clean = stats.optimum_nearest_centre(fit, bounds, 25.25, 0.0098)
    _failing(monkeypatch, lambda method, call: call == 0)       # the start nearest the centre fails
    found = stats.optimum_nearest_centre(fit, bounds, 25.25, 0.0098)
    assert found.reached and found.method == "SLSQP" and found.start != 0
    assert not found.starts[0]["converged"] and "Iteration limit" in found.starts[0]["message"]
    assert abs(found.predicted - 25.25) <= stats.TARGET_ACCEPT
    assert np.allclose(found.x, clean.x, rtol=1e-6)


def test_nearest_centre_optimum_polishes_with_trust_constr_when_slsqp_fails(monkeypatch):
    fit, bounds = _paper1_bbd_fit()
    clean = stats.optimum_nearest_centre(fit, bounds, 25.25, 0.0098)
    _failing(monkeypatch, lambda method, call: method == "SLSQP")
    found = stats.optimum_nearest_centre(fit, bounds, 25.25, 0.0098)
    assert found.reached and found.method == "trust-constr"
    assert found.record()["n_converged"] >= 1 and abs(found.predicted - 25.25) <= stats.TARGET_ACCEPT
    assert np.allclose(found.x, clean.x, rtol=1e-5)


def test_nearest_centre_fallback_is_reported_as_approximate(monkeypatch):
    fit, bounds = _paper1_bbd_fit()
    _failing(monkeypatch, lambda method, call: True)
    found = stats.optimum_nearest_centre(fit, bounds, 25.25, 0.0098)
    assert not found.reached and found.start is None and "no start converged" in found.method
    assert found.miss == pytest.approx(abs(found.predicted - 25.25)) and found.miss > 0
    assert found.record()["n_converged"] == 0 and len(found.starts) == 16      # 8 SLSQP + 8 trust-constr


def test_rsm_optimum_raises_when_no_start_converges(monkeypatch):
    from seeddem.errors import OptimiserFailure
    fit, bounds = _paper1_bbd_fit()
    _failing(monkeypatch, lambda method, call: True)
    with pytest.raises(OptimiserFailure, match="no start converged"):
        stats.rsm_optimum(fit, bounds, "min")
