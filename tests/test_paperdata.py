"""The papers' printed results against what their own printed data give.

Every expected value below is the paper's printed number (seeddem.papers.paperdata), never this package's output.
Where a printed value does NOT follow from the printed data, the test says so explicitly.
"""
import numpy as np
import pytest
from scipy import stats as sps

from seeddem.stats import doe
from seeddem import stats
from seeddem.papers import paperdata as P

TARGET = 25.25
BBD_LOW, BBD_HIGH = [0.36, 0.032, 0.45], [0.60, 0.064, 0.55]


def _bbd():
    t = np.array([r[:4] for r in P.TABLE5_BBD])
    return t[:, :3], t[:, 3], np.array([P.num(r[4]) for r in P.TABLE5_BBD])


def _pb_anova():
    return stats.pb_anova(np.array(P.TABLE2_PB_DESIGN), P.TABLE2_REPOSE_DEG, P.TABLE2_COLUMNS, dummies=("J", "K", "L"))


# ---------------------------------------------------------------------------------------------- helpers

def test_matches_printed_uses_the_printed_precision():
    assert P.matches_printed(4.104, "4.10") and not P.matches_printed(4.106, "4.10")
    assert P.matches_printed(0.0421, "0.042") and not P.matches_printed(0.0426, "0.042")
    assert P.matches_printed(3e-5, "< 0.0001") and not P.matches_printed(2e-4, "< 0.0001")
    assert P.decimals("0.085") == 3 and P.num("/") is None


# ---------------------------------------------------------------------------------------------- paper 1

def test_physical_and_validation_summaries():
    trials = np.array(P.PHYSICAL_REPOSE_TRIALS_DEG)
    assert P.matches_printed(trials.mean(), P.PHYSICAL_REPOSE_MEAN_DEG)
    assert P.matches_printed(trials.std(ddof=1), P.PHYSICAL_REPOSE_SD_DEG)      # sample sd
    assert not P.matches_printed(trials.std(ddof=0), P.PHYSICAL_REPOSE_SD_DEG)  # not the population sd
    val = np.array(P.VALIDATION_REPOSE_DEG)
    assert P.matches_printed(val.mean(), P.VALIDATION_MEAN_DEG)
    assert P.matches_printed(stats.relative_error_pct(val.mean(), TARGET), P.VALIDATION_ERROR_PCT)


def test_table2_is_a_valid_plackett_burman_design():
    x = np.array(P.TABLE2_PB_DESIGN)
    assert x.shape == (12, 11) and len(P.TABLE2_REPOSE_DEG) == 12
    assert doe.is_balanced(x) and doe.is_orthogonal(x)
    assert np.array_equal(doe.cross_products(x), 12 * np.eye(11))
    # same 12 runs as the standard cyclic generator ++-+++---+- (Design-Expert only reorders them)
    assert doe.same_runs(doe.plackett_burman(11), x)


def test_table3_reproduced_from_table2_to_printed_precision():
    an = _pb_anova()
    mismatches = []
    for src, printed in P.TABLE3_ANOVA.items():
        r = an.row(src)
        for key, val in (("effect", r.effect), ("ss", r.ss), ("contribution_pct", r.contribution_pct),
                         ("F", r.f), ("p", r.p)):
            if printed[key] is not None and not P.matches_printed(val, printed[key]):
                mismatches.append((src, key, printed[key], val))
    assert mismatches == []
    # the model Design-Expert used: all 8 real factors, 3 df error from the dummies J, K, L
    assert an.row("Model").df == 8 and an.row("Residual").df == 3


def test_table3_key_numbers():
    an = _pb_anova()
    assert round(an.row("D").effect, 2) == 3.71 and round(an.row("F").effect, 2) == -0.84
    assert round(an.row("H").effect, 2) == 1.27
    assert (round(an.row("D").p, 4), round(an.row("F").p, 4), round(an.row("H").p, 4)) == (0.0002, 0.0124, 0.0038)
    assert round(an.row("Model").f, 2) == 84.79 and round(an.row("Model").p, 4) == 0.0019
    sig = {r.source for r in an.rows if r.source in "ABCDEFGH" and r.p < 0.05}
    assert sig == set(P.SIGNIFICANT_FACTORS)


def test_table4_relative_errors_run4_is_misprinted():
    """Runs 1-3 follow from the angle and 25.25 deg; run 4 does not: |26.52 - 25.25| / 25.25 = 5.03 %, printed 5.00."""
    ok = [P.matches_printed(stats.relative_error_pct(r[3], TARGET), r[4]) for r in P.TABLE4_STEEPEST]
    assert ok == [True, True, True, False]
    assert round(float(stats.relative_error_pct(26.52, TARGET)), 2) == 5.03


def test_table4_path_is_not_steepest_ascent_and_leaves_table1():
    t1 = {s: (lo, hi) for s, _, lo, hi, _ in P.TABLE1_PB_FACTORS}
    path = np.array([r[:3] for r in P.TABLE4_STEEPEST])
    assert np.allclose(path, doe.steepest_by_hand([0.24, 0.016, 0.40], [0.12, 0.016, 0.05], 4))
    # F's screening effect is negative, yet the paper's path raises F
    assert P.num(P.TABLE3_ANOVA["F"]["effect"]) < 0 and np.all(np.diff(path[:, 2]) > 0)
    # "fell in the range of ... Table 1" - D and H do not
    assert path[:, 0].max() > t1["D"][1] and path[:, 1].max() > t1["H"][1]


def test_table5_relative_errors_follow_from_angles():
    _, ang, _ = _bbd()
    assert all(P.matches_printed(stats.relative_error_pct(a, TARGET), r[4]) for a, r in zip(ang, P.TABLE5_BBD))


def test_table5_is_a_box_behnken_design():
    x, _, _ = _bbd()
    coded = (x - np.array([0.48, 0.048, 0.5])) / np.array([0.12, 0.016, 0.05])
    assert doe.same_runs(coded, doe.box_behnken(3, 3))


def test_honest_fit_of_table5_does_not_give_table6():
    x, _, rel = _bbd()
    fit = stats.rsm_fit(x, rel, BBD_LOW, BBD_HIGH, "DHF")
    an = stats.anova_table(fit)
    # the expected values computed here from Table 5 alone, independently of seeddem.stats
    z = (x - (np.array(BBD_LOW) + BBD_HIGH) / 2) / ((np.array(BBD_HIGH) - BBD_LOW) / 2)
    m = np.column_stack([np.ones(15), z, z[:, 0] * z[:, 1], z[:, 0] * z[:, 2], z[:, 1] * z[:, 2], z ** 2])
    coef = np.linalg.lstsq(m, rel, rcond=None)[0]
    rss = float(np.sum((rel - m @ coef) ** 2))
    centre = rel[np.all(np.abs(z) < 1e-9, axis=1)]
    ss_pe = float(np.sum((centre - centre.mean()) ** 2))
    f_lof = ((rss - ss_pe) / 3) / (ss_pe / 2)
    assert len(centre) == 3 and fit.rss == pytest.approx(rss, rel=1e-9)             # 3.5416
    assert an.stats["R²"] == pytest.approx(1 - rss / np.sum((rel - rel.mean()) ** 2), rel=1e-9)   # 0.9706
    assert an.row("Pure Error").ss == pytest.approx(ss_pe, rel=1e-9)   # centre points 1.19, 0.71, 0.40
    assert P.matches_printed(an.row("Pure Error").ss, P.TABLE6_ANOVA["Pure Error"]["ss"])
    assert (an.row("Lack of Fit").df, an.row("Pure Error").df) == (3, 2)
    assert an.row("Lack of Fit").f == pytest.approx(f_lof, rel=1e-9)                 # 6.785
    assert an.row("Lack of Fit").p == pytest.approx(float(sps.f.sf(f_lof, 3, 2)), rel=1e-9)   # 0.1312
    # what does agree with Table 6: D, D^2 (partial SS), the pure error and the corrected total
    for src in ("D", "D^2"):
        assert P.matches_printed(an.row(src).ss, P.TABLE6_ANOVA[src.replace("^", "")]["ss"])
    assert P.matches_printed(an.row("Cor Total").ss, P.TABLE6_ANOVA["Cor Total"]["ss"])
    # what does not: model, residual, lack of fit, R² and the H/F terms
    for src in ("Model", "Residual", "Lack of Fit", "H", "F", "HF", "F^2"):
        assert not P.matches_printed(an.row(src).ss, P.TABLE6_ANOVA[src.replace("^", "")]["ss"])
    assert not P.matches_printed(an.stats["R²"], P.TABLE6_R2)


def test_equation1_is_inconsistent_with_its_own_data():
    x, _, rel = _bbd()
    eq = [P.num(P.EQUATION1[t]) for t in P.EQUATION1_TERMS]
    chk = stats.compare_published_equation(eq, x, rel, reported_residual_ss=0.57)
    assert not chk.consistent and len(chk.reasons) == 2
    # the same figures by hand from Table 5 and the printed equation (1), with numpy only
    D, H, F = x.T
    M = np.column_stack([np.ones(15), D, H, F, D * H, D * F, H * F, D ** 2, H ** 2, F ** 2])
    res = rel - M @ np.array(eq)
    rss = float(res @ res)
    ls_rss = float(np.sum((rel - M @ np.linalg.lstsq(M, rel, rcond=None)[0]) ** 2))
    assert chk.residual_ss == pytest.approx(rss, rel=1e-9)              # 20.02 (paper: 0.57)
    assert chk.ls_residual_ss == pytest.approx(ls_rss, rel=1e-9)        # 3.54: no coefficients reach 0.57
    assert chk.max_abs_residual == pytest.approx(float(np.max(np.abs(res))), rel=1e-9)
    assert chk.r2_implied == pytest.approx(1 - rss / float(np.sum((rel - rel.mean()) ** 2)), rel=1e-9)
    assert ls_rss > 0.57 * 6 and rss > 30 * 0.57


def test_reassigned_table5_reproduces_table6_and_equation1():
    """Not in the paper: with seven responses moved between runs of equal D level, every Table 6 entry and
    every coefficient of equation (1) follows to printed precision (see paperdata.TABLE5_REASSIGNMENT)."""
    x, _, rel = _bbd()
    y = rel[list(P.TABLE5_REASSIGNMENT)]
    assert sorted(P.TABLE5_REASSIGNMENT) == list(range(15))
    z = np.round((x - [0.48, 0.048, 0.5]) / [0.12, 0.016, 0.05])
    assert all(z[i, 0] == z[j, 0] for i, j in enumerate(P.TABLE5_REASSIGNMENT))   # only within a D level
    fit = stats.rsm_fit(x, y, BBD_LOW, BBD_HIGH, "DHF")
    an = stats.anova_table(fit)
    bad = []
    for r in an.rows:
        printed = P.TABLE6_ANOVA[r.source.replace("^", "")]
        for key, v in (("ss", r.ss), ("ms", r.ms), ("F", r.f), ("p", r.p)):
            if printed[key] is not None and not P.matches_printed(v, printed[key]):
                bad.append((r.source, key))
    assert bad == []
    assert P.matches_printed(an.stats["R²"], P.TABLE6_R2) and P.matches_printed(an.stats["Adjusted R²"], P.TABLE6_ADJ_R2)
    assert all(P.matches_printed(a, P.EQUATION1[t]) for a, t in zip(fit.coef_actual, P.EQUATION1_TERMS))
    eq = [P.num(P.EQUATION1[t]) for t in P.EQUATION1_TERMS]
    assert stats.compare_published_equation(eq, x, y, reported_residual_ss=0.57).consistent


def test_reassignment_search_finds_it():
    x, _, rel = _bbd()
    fit = stats.rsm_fit(x, rel, BBD_LOW, BBD_HIGH, "DHF")
    names = [n.replace("^", "") for n in fit.names[1:]]
    printed = [P.TABLE6_ANOVA[n]["ss"] for n in names]
    z = np.round(fit.x_coded)
    groups = [[i for i in range(15) if z[i, 0] == lv and np.any(z[i] != 0)] for lv in (-1, 0, 1)]
    found = stats.find_response_reassignments(fit.x_coded, rel, groups, fit.terms, [P.num(s) for s in printed],
                                              [0.5 * 10.0 ** -P.decimals(s) for s in printed])
    assert any(np.array_equal(p, P.TABLE5_REASSIGNMENT) for p in found)
    assert not any(np.array_equal(p, np.arange(15)) for p in found)   # the printed order is not among them


def test_paper_optimum_is_not_the_minimum_of_equation1():
    x, _, rel = _bbd()
    fit = stats.rsm_fit(x, rel[list(P.TABLE5_REASSIGNMENT)], BBD_LOW, BBD_HIGH, "DHF")  # = equation (1)
    opt = np.array([[P.OPTIMUM[s] for s in "DHF"]])
    assert abs(fit.predict(opt)[0]) < 0.05                       # phi ~ 0 at the reported point
    xo, yo = stats.rsm_optimum(fit, np.array([BBD_LOW, BBD_HIGH]).T, "min")
    assert yo < -0.5                                             # the quadratic goes negative elsewhere
    assert abs(xo[0] - P.OPTIMUM["D"]) > 0.05


# ---------------------------------------------------------------------------------------------- paper 2

def test_table8_range_analysis_matches_print():
    ra = stats.range_analysis(P.P2_TABLE8_LEVELS, P.P2_TABLE8_RATE_G_S, goal="max")
    got = {"K1": ra.K[0], "K2": ra.K[1], "k1": ra.k[0], "k2": ra.k[1], "R": ra.R}
    for key, printed in P.P2_TABLE8_PRINTED.items():
        for j, s in enumerate(printed):
            assert P.matches_printed(got[key][j], s), (key, "ABC"[j], s, got[key][j])
    # hand sums: A 0.40+1.95=2.35, 0.74+3.36=4.10; C level 1 = runs 1,4 -> 3.76, level 2 = runs 2,3 -> 2.69
    assert np.allclose(ra.K, [[2.35, 1.14, 3.76], [4.10, 5.31, 2.69]])
    assert np.allclose(ra.k, ra.K / 2)
    assert tuple("ABC"[j] for j in ra.order) == P.P2_TABLE8_ORDER
    assert dict(zip("ABC", ra.optimal)) == P.P2_TABLE8_OPTIMUM


def test_table8_printed_R_are_differences_of_rounded_k():
    """Exact R = 0.875, 2.085, 0.535 (all rounding ties); the printed 0.87, 2.09, 0.53 equal k2 - k1 of the
    printed (rounded) k, so they follow from the data only via rounded intermediates."""
    ra = stats.range_analysis(P.P2_TABLE8_LEVELS, P.P2_TABLE8_RATE_G_S)
    assert np.allclose(ra.R, [0.875, 2.085, 0.535])
    k1 = np.array([P.num(s) for s in P.P2_TABLE8_PRINTED["k1"]])
    k2 = np.array([P.num(s) for s in P.P2_TABLE8_PRINTED["k2"]])
    assert np.allclose(np.abs(k2 - k1), [P.num(s) for s in P.P2_TABLE8_PRINTED["R"]])


def test_l4_third_column_is_the_ab_interaction():
    coded = 2 * np.array(P.P2_TABLE8_LEVELS) - 3
    assert np.array_equal(coded[:, 2], -coded[:, 0] * coded[:, 1])
    assert np.array_equal(np.array(P.P2_TABLE8_LEVELS), doe.orthogonal_l4())


def test_table9_contradicts_the_l4_optimum_c1():
    r16, r20 = np.array(P.P2_TABLE9_RATE_G_S[16]), np.array(P.P2_TABLE9_RATE_G_S[20])
    assert np.all(r20 > r16) and P.P2_TABLE8_OPTIMUM["C"] == 1


def test_repeated_settings_give_different_rates():
    # Table 8 run 2 (24.25 r/min, 3 mm, 20) vs Table 9; run 4 (55.67 r/min, 3 mm, 16) vs Table 9
    assert P.P2_TABLE8_RATE_G_S[1] == 1.95 and P.P2_TABLE9_RATE_G_S[20][0] == 2.02
    assert P.P2_TABLE8_RATE_G_S[3] == 3.36 and P.P2_TABLE9_RATE_G_S[16][2] == 3.39


def test_table9_lines_and_target_speed():
    f20 = stats.linear_fit(P.P2_TABLE9_SPEED_RPM, P.P2_TABLE9_RATE_G_S[20])
    f16 = stats.linear_fit(P.P2_TABLE9_SPEED_RPM, P.P2_TABLE9_RATE_G_S[16])
    assert f20.r > P.P2_FIG10_MIN_R and f16.r > P.P2_FIG10_MIN_R
    # the expected lines from Table 9 by numpy's own least squares (slope 0.076689, intercept 0.06459; 0.056352)
    b20, a20 = np.polyfit(P.P2_TABLE9_SPEED_RPM, P.P2_TABLE9_RATE_G_S[20], 1)
    b16, _ = np.polyfit(P.P2_TABLE9_SPEED_RPM, P.P2_TABLE9_RATE_G_S[16], 1)
    assert f20.slope == pytest.approx(b20, rel=1e-9) and f20.intercept == pytest.approx(a20, rel=1e-9)
    assert f16.slope == pytest.approx(b16, rel=1e-9)
    s20 = float(stats.inverse_linear(f20, P.P2_TARGET_RATE_G_S))
    assert s20 == pytest.approx((P.P2_TARGET_RATE_G_S - a20) / b20, rel=1e-9)        # 48.58 r/min
    # the paper's 47.85 r/min comes from the unpublished Fig. 10 sweep; the Table 9 line is 0.73 r/min higher
    assert abs(s20 - P.P2_TARGET_SPEED_RPM) > 0.5
    assert float(stats.inverse_linear(f16, P.P2_TARGET_RATE_G_S)) > max(P.P2_TABLE9_SPEED_RPM)
