"""The statistics of the gap diagnosis: small pure functions over numpy arrays (no I/O, no YADE).

Notation (n observables, p baseline parameters):
  y, se     measured means and their standard errors
  f0        model at theta0 (every effect off), mean of R0 replicate runs; sim_sd their scatter
  J         (n, p) finite-difference sensitivities d f / d theta
  scale     (p,) the unit of each parameter for identifiability (e.g. 0.1 for a friction coefficient)
  sim_sd    noise of ONE model run's value (within-run orientation scatter / sqrt(n), or the fill-to-fill scatter)
  C         total covariance: diag(se^2) + corr * s s^T, s = sim_sd sqrt(1/R0 + 1/Rp) (measurement + the noise
            of the model's centre and of the probe runs; corr: the run noise's correlation between the
            observables of one run, the lift's), + the finite-difference noise of J at the fitted shift
  sigma     sqrt(diag C): the total uncertainty per observable (what the report's z divide by)
  W         the whitener, C = L L^T, W = L^-1 (diag(1/sigma) when nothing is correlated)
  Js        W J scale: the standardised Jacobian; every fit and chi2 is taken in this whitened space

Surrogate: f(theta, s) = f0 + J (theta - theta0) + g(s), g piecewise linear in the effect level s through
g(0) = 0 and the simulated probe levels (linear extrapolation beyond the last one, up to the range).

Fixed thresholds (never tuned per case; see docs/guides/gap.md):
"""
import math

import numpy as np
from scipy import stats

ALPHA_GAP = 0.01        # baseline chi2 p-value below this: a significant gap
ALPHA_EFFECT = 0.01     # family-wise level of the effect tests (Bonferroni over the candidates)
ALPHA_FIT = 0.01        # after adding the best effect, its chi2 p-value must be above this to "explain"
PIN_SV = 1.0            # a parameter combination is pinned when its singular value >= 1 (+-1 scale unit)
ISOLABLE_COS = 0.95     # cos of two compensated signatures above this: too alike to tell apart (signed: every
                        # effect level is >= 0, so opposite signatures are told apart by their sign)
CLEAR_MARGIN = 4.0      # best effect's delta-chi2 must beat the runner-up by this to be "clear"
DETECTABLE = 1.0        # |compensated signature| (in sigma) at the top probe below this: invisible
IMPROVES = 1.0          # delta-chi2 below this for every candidate: none improves the fit (a free level fitted
                        # to pure noise lowers chi2 by 1 on average), so the ranking is noise and says nothing
GRID = 121              # levels searched per effect (continuous effects)
RANK_RTOL = 1e-6        # held-out folds: a singular value below this share of the largest is a rank deficiency
NOISE_PASSES = 3        # sigma <-> baseline shift fixed-point passes (J's noise grows with the shift)

THRESHOLDS = dict(ALPHA_GAP=ALPHA_GAP, ALPHA_EFFECT=ALPHA_EFFECT, ALPHA_FIT=ALPHA_FIT, PIN_SV=PIN_SV,
                  ISOLABLE_COS=ISOLABLE_COS, CLEAR_MARGIN=CLEAR_MARGIN, DETECTABLE=DETECTABLE, IMPROVES=IMPROVES,
                  RANK_RTOL=RANK_RTOL)


def total_sigma(se, sim_sd, R0, Rp=None):
    """sqrt(se^2 + sim_sd^2 (1/R0 + 1/Rp)): measurement + the noise of the model's centre (R0 replicate
    runs) + the noise of the probe runs the surrogate interpolates from (Rp; None: not counted). The same
    sigma for the baseline and every candidate, so that their chi2 compare."""
    R0 = np.maximum(np.asarray(R0, float), 1.0)
    inv = 1.0 / R0 if Rp is None else 1.0 / R0 + 1.0 / np.maximum(np.asarray(Rp, float), 1.0)
    return np.sqrt(np.asarray(se, float) ** 2 + np.asarray(sim_sd, float) ** 2 * inv)


def pooled_covariance(groups, m):
    """Within-group covariance of replicate groups [(R_g, m) arrays of m observables], pooled over
    nu = sum(R_g - 1) degrees of freedom (the group means absorb the settings). Returns (cov, nu)."""
    S, nu = np.zeros((m, m)), 0
    for X in groups:
        X = np.asarray(X, float)
        if len(X) < 2:
            continue
        dX = X - X.mean(axis=0)
        S += dX.T @ dX
        nu += len(X) - 1
    return (S / nu if nu else S), nu


def shrink_correlation(R, nu):
    """A sample correlation on nu dof, shrunk towards independence with weight w = (nu - m - 1) / nu
    (m observables): w = 0 until the inverse of the estimate has a finite mean (nu > m + 1; two fills give
    correlations of exactly +-1, whose whitening would be noise), about 0.7 at 13 dof, -> 1."""
    R = np.asarray(R, float)
    m = R.shape[0]
    w = max(0.0, (nu - m - 1) / nu) if nu > 0 else 0.0
    return w * R + (1 - w) * np.eye(m)


def covariance(se, sim_sd, R0, Rp=None, corr=None):
    """diag(se^2) + corr * s s^T with s = sim_sd sqrt(1/R0 + 1/Rp): total_sigma's terms, the model noise
    correlated between rows of one run (corr None: independent; diag equals total_sigma^2)."""
    se = np.asarray(se, float)
    s = total_sigma(np.zeros_like(se), sim_sd, R0, Rp)
    corr = np.eye(len(se)) if corr is None else np.asarray(corr, float)
    return np.diag(se ** 2) + corr * np.outer(s, s)


def jacobian_noise(J_sd, shift, corr=None):
    """Covariance the finite-difference noise of J adds to the prediction f0 + J shift: sum over the
    parameters of shift_j^2 J_sd[:, j] J_sd[:, j]^T, correlated between rows like the run noise."""
    J_sd = np.asarray(J_sd, float)
    a = J_sd * np.asarray(shift, float)[None, :]
    corr = np.eye(J_sd.shape[0]) if corr is None else np.asarray(corr, float)
    return corr * (a @ a.T)


def whitener(C):
    """W = L^-1 with C = L L^T: W r has identity covariance when r has covariance C."""
    return np.linalg.inv(np.linalg.cholesky(np.asarray(C, float)))


def standardise(J, sigma, scale):
    return np.asarray(J, float) * np.asarray(scale, float)[None, :] / np.asarray(sigma, float)[:, None]


def identifiability(Js, names, pin_sv=PIN_SV):
    """SVD of the standardised Jacobian: the parameter combinations the observables pin down.
    Returns dict(sv, combos=[(sv, {name: weight})], pinned (count), condition, unpinned_names)."""
    Js = np.asarray(Js, float)
    if Js.size == 0:
        return dict(sv=np.zeros(0), V=np.zeros((0, 0)), combos=[], pinned=0, condition=float('inf'))
    _, s, Vt = np.linalg.svd(Js, full_matrices=True)
    V = Vt.T                                   # p x p: every direction, pinned or not
    s_all = np.zeros(Js.shape[1])
    s_all[:len(s)] = s
    combos = []
    for k in range(len(s_all)):
        v = V[:, k] * np.sign(V[np.argmax(np.abs(V[:, k])), k])
        combos.append((float(s_all[k]), {n: float(w) for n, w in zip(names, v) if abs(w) >= 0.05}))
    pinned = int(np.sum(s_all >= pin_sv))
    cond = float(s_all[0] / s_all[pinned - 1]) if pinned else float('inf')
    cond_all = float(s_all[0] / s_all[-1]) if s_all[-1] > 0 else float('inf')
    return dict(sv=s_all, V=V, combos=combos, pinned=pinned, condition_pinned=cond, condition=cond_all)


def fit_pinned(r, Js, V, k):
    """Least squares of r ~ Js u restricted to the first k right-singular directions V[:, :k] (the pinned
    combinations; the others stay at the start point). Returns (u, residual)."""
    if k == 0:
        return np.zeros(Js.shape[1]), np.asarray(r, float).copy()
    A = Js @ V[:, :k]
    c, *_ = np.linalg.lstsq(A, r, rcond=None)
    u = V[:, :k] @ c
    return u, r - Js @ u


def projector_out(Js, V, k):
    """I - P, P the orthogonal projector onto span(Js V[:, :k]) (what the pinned parameters can absorb)."""
    n = Js.shape[0]
    if k == 0:
        return np.eye(n)
    A = Js @ V[:, :k]
    Q, _ = np.linalg.qr(A)
    return np.eye(n) - Q @ Q.T


def effect_curve(levels, delta):
    """g(s) for one effect: piecewise linear through (0, 0) and (levels[k], delta[:, k]); linear
    extrapolation with the last segment's slope beyond the last level."""
    lv = np.concatenate([[0.0], np.asarray(levels, float)])
    D = np.hstack([np.zeros((delta.shape[0], 1)), np.asarray(delta, float)])

    def g(s):
        s = float(s)
        if s <= lv[-1]:
            k = int(np.clip(np.searchsorted(lv, s) - 1, 0, len(lv) - 2))
            w = (s - lv[k]) / (lv[k + 1] - lv[k])
            return (1 - w) * D[:, k] + w * D[:, k + 1]
        slope = (D[:, -1] - D[:, -2]) / (lv[-1] - lv[-2])
        return D[:, -1] + slope * (s - lv[-1])
    return g


def chi2_p(chi2, dof):
    return float(stats.chi2.sf(chi2, dof)) if dof > 0 else float('nan')


def baseline_fit(r0, Js, ident):
    """Calibrate the baseline: pinned-subspace Gauss-Newton step from theta0 (one step is exact for the
    linear surrogate). r0: standardised residual at theta0. Returns dict(u, z (standardised residuals),
    chi2, dof, p)."""
    u, z = fit_pinned(r0, Js, ident['V'], ident['pinned'])
    dof = len(z) - ident['pinned']
    chi2 = float(z @ z)
    return dict(u=u, z=z, chi2=chi2, dof=dof, p=chi2_p(chi2, dof))


def fit_with_effect(r0, Js, V, k, gs, lo, hi, discrete_levels=None, grid=GRID):
    """min over s in [lo, hi] and the pinned theta of |r0 - gs(s) - Js u|^2.
    r0: standardised residual at theta0, gs(s): the standardised effect signature. Returns dict(s, u, z,
    chi2, profile=(levels, chi2s))."""
    levels = np.asarray(discrete_levels, float) if discrete_levels is not None else np.linspace(lo, hi, grid)
    best, prof = None, []
    for s in levels:
        u, z = fit_pinned(r0 - gs(s), Js, V, k)
        c = float(z @ z)
        prof.append(c)
        if best is None or c < best['chi2']:
            best = dict(s=float(s), u=u, z=z, chi2=c)
    if discrete_levels is None:          # refine around the grid minimum
        i = int(np.argmin(prof))
        a, b = levels[max(0, i - 1)], levels[min(len(levels) - 1, i + 1)]
        for s in np.linspace(a, b, 21):
            u, z = fit_pinned(r0 - gs(s), Js, V, k)
            c = float(z @ z)
            if c < best['chi2']:
                best = dict(s=float(s), u=u, z=z, chi2=c)
    best['profile'] = (levels, np.array(prof))
    return best


def score_test(z_base, d_perp):
    """Score statistic of an effect with compensated signature d_perp (standardised, at the top probe)
    at s = 0: (d_perp . z)^2 / |d_perp|^2, one-sided (0 when the residual points the other way)."""
    nn = float(d_perp @ d_perp)
    if nn <= 0:
        return 0.0
    a = float(d_perp @ z_base)
    return a * a / nn if a > 0 else 0.0


def cosine(a, b):
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na == 0 or nb == 0:
        return 0.0
    return float(a @ b / (na * nb))


def rms(z):
    z = np.asarray(z, float)
    return float(np.sqrt(np.mean(z * z))) if z.size else float('nan')


def diagnose(y, se, f0, sim_sd, R0, J, scale, names, effects, holdout=None, Rp=None, corr=None, J_sd=None):
    """The whole diagnosis on arrays.

    effects: {name: dict(levels, delta (n, L), lo, hi, discrete)} (delta = raw signature at each level; a
    row of NaN: unknown there, e.g. its probe failed -- the candidate is scored on the other rows).
    holdout: None (leave-one-observable-out for the before/after gap) or a boolean mask of the rows held
    out (calibrated on the others, predicted on these).
    corr: (n, n) correlation of the model's run noise between rows (None: independent); J_sd: (n, p) the
    noise of J (None: none), carried into sigma at the baseline's fitted shift.
    Returns a dict with everything the report shows."""
    y, se, f0 = (np.asarray(a, float) for a in (y, se, f0))
    scale = np.asarray(scale, float)
    n = len(y)
    e0, Jsc = y - f0, np.asarray(J, float) * scale[None, :]
    J_sd = np.zeros_like(Jsc) if J_sd is None else np.asarray(J_sd, float)
    C0 = covariance(se, sim_sd, R0, Rp, corr)
    shift = np.zeros(Jsc.shape[1])
    for _ in range(NOISE_PASSES if np.any(J_sd) else 1):
        # J's noise enters at the shift the baseline fit makes; the same C then serves every candidate
        C = C0 + jacobian_noise(J_sd, shift, corr)
        W = whitener(C)
        Js, r0 = W @ Jsc, W @ e0
        ident = identifiability(Js, names)
        base = baseline_fit(r0, Js, ident)
        shift = base['u'] * scale
    sigma = np.sqrt(np.diag(C))
    base['theta_shift'] = shift
    base['z_rows'] = (e0 - Jsc @ base['u']) / sigma       # per observable (equals z when nothing correlates)
    V, k = ident['V'], ident['pinned']
    K = max(1, len(effects))
    out_eff = {}
    for name, E in effects.items():
        delta = np.asarray(E['delta'], float).reshape(n, -1)
        known = ~np.isnan(delta).any(axis=1)
        g = effect_curve(E['levels'], np.where(known[:, None], delta, 0.0))   # 0 only where never used
        if known.all():
            Wk, r0k, Jsk, zb = W, r0, Js, base['z']
        else:                   # the candidate's evidence from the rows where its signature is known
            Wk = whitener(C[np.ix_(known, known)])
            r0k, Jsk = Wk @ e0[known], Wk @ Jsc[known]
            zb = fit_pinned(r0k, Jsk, V, k)[1]
        gs = (lambda g, Wk, known: (lambda s: Wk @ g(s)[known]))(g, Wk, known)
        top = max(E['levels']) if len(E['levels']) else 0.0
        dk = gs(top) if top else np.zeros(int(known.sum()))
        dk_perp = projector_out(Jsk, V, k) @ dk
        d, d_perp = np.zeros(n), np.zeros(n)
        d[known], d_perp[known] = dk, dk_perp
        disc = [0.0] + list(E['levels']) if E.get('discrete') else None
        fit = fit_with_effect(r0k, Jsk, V, k, gs, E['lo'], E['hi'], disc)
        dchi2 = float(zb @ zb) - fit['chi2']
        dof_after = int(known.sum()) - k - 1
        z = np.full(n, np.nan)
        z[known] = fit['z']
        out_eff[name] = dict(
            level=fit['s'], theta_shift=fit['u'] * scale, z=z, chi2=fit['chi2'],
            dchi2=float(dchi2), p_effect=chi2_p(max(dchi2, 0.0), 1), p_after=chi2_p(fit['chi2'], dof_after),
            dof_after=dof_after, score=score_test(zb, dk_perp), d=d, d_perp=d_perp,
            detectable=float(np.linalg.norm(d_perp)), absorbed=float(1 - np.linalg.norm(d_perp) /
                                                                       max(np.linalg.norm(d), 1e-300)),
            profile=fit['profile'], top_level=top, g=g, known=known)
    ranking = sorted(out_eff, key=lambda e: -out_eff[e]['dchi2'])
    names_e = list(out_eff)
    iso = {}
    for a in names_e:
        for b in names_e:
            if a < b:
                iso[(a, b)] = cosine(out_eff[a]['d_perp'], out_eff[b]['d_perp'])
    alpha_e = ALPHA_EFFECT / K
    gap = base['p'] < ALPHA_GAP if base['dof'] > 0 else bool(base['chi2'] > stats.chi2.ppf(1 - ALPHA_GAP, 1))
    verdict, best, runner = None, (ranking[0] if ranking else None), (ranking[1] if len(ranking) > 1 else None)
    improves = bool(ranking) and out_eff[ranking[0]]['dchi2'] >= IMPROVES
    alike = []
    if best is not None:
        for o in names_e:
            if o != best:
                c = iso[tuple(sorted((best, o)))]
                if c >= ISOLABLE_COS and out_eff[o]['detectable'] >= DETECTABLE:   # signed: levels are >= 0
                    alike.append(o)
    if not gap:
        verdict = 'no significant gap'
    elif best is None:
        verdict = 'none of the candidates explains it'
    elif not improves:
        verdict = 'none of the candidates explains it (no candidate improves the fit)'
    else:
        B = out_eff[best]
        if B['p_effect'] < alpha_e and B['p_after'] >= ALPHA_FIT:
            margin = B['dchi2'] - (out_eff[runner]['dchi2'] if runner else 0.0)
            if margin >= CLEAR_MARGIN and not alike:
                verdict = 'explained by %s' % best
            else:
                close = [o for o in names_e if o != best and (B['dchi2'] - out_eff[o]['dchi2'] < CLEAR_MARGIN
                                                              or o in alike)]
                verdict = 'explained by %s, not told apart from %s' % (best, ', '.join(close))
        elif B['p_effect'] < alpha_e:
            verdict = 'none of the candidates explains it (best: %s, explains part)' % best
        else:
            verdict = 'none of the candidates explains it'
    res = dict(sigma=sigma, C=C, Js=Js, Js_rows=Jsc / sigma[:, None], r0=r0, ident=ident, base=base,
               effects=out_eff, ranking=ranking, isolability=iso, gap=bool(gap), verdict=verdict, best=best,
               improves=improves, alpha_effect=alpha_e, attributed=verdict.startswith('explained by'),
               confident=verdict.startswith('explained by') and 'not told apart' not in verdict)
    res['heldout'] = heldout(e0, Jsc, C, out_eff.get(best), holdout, k)
    return res


def excess_gap(g):
    """The part of an rms studentised gap above the noise floor: sqrt(max(g^2 - 1, 0)). A model that is right
    gives g ~ 1 (studentised residuals have unit variance), so a gap at the floor has nothing to shrink."""
    g = float(g)
    return math.sqrt(max(g * g - 1.0, 0.0)) if math.isfinite(g) else float('nan')


def excess_shrink(gap_before, gap_after):
    """1 - excess(after) / excess(before): the share of the excess gap the recalibration with the effect
    removes (NaN when the baseline gap is at the noise floor: nothing to shrink)."""
    eb, ea = excess_gap(gap_before), excess_gap(gap_after)
    return 1.0 - ea / eb if eb > 0 else float('nan')


def median_shrink(cases):
    """Median shrink over the cases with a significant baseline gap. cases: [(shrink, significant)].
    Returns (median, number of cases it is taken over); NaN shrinks (no excess gap, no identifiable fold)
    are left out. (NaN, 0) when no case qualifies."""
    v = sorted(float(x) for x, sig in cases if sig and x is not None and math.isfinite(float(x)))
    if not v:
        return float('nan'), 0
    return float(np.median(v)), len(v)


def prediction_residual_cov(C, held, train, X):
    """Covariance of the held-out residual r_h = e_h - X_h b, b the generalised least-squares fit of the
    training rows, b = (X_t' C_tt^-1 X_t)^-1 X_t' C_tt^-1 e_t, when e has covariance C:
        C_hh + X_h M X_h' - X_h G C_th - C_ht G' X_h',  M = (X_t' C_tt^-1 X_t)^-1, G = M X_t' C_tt^-1
    (measurement + model noise of the held-out row, plus the uncertainty of the recalibrated prediction, minus
    what the held-out row's noise shares with the training rows). X: (n, q) raw design columns (q = 0: the
    start point predicts, the covariance is C_hh)."""
    C = np.asarray(C, float)
    X = np.asarray(X, float).reshape(C.shape[0], -1)
    Chh = C[np.ix_(held, held)]
    if X.shape[1] == 0:
        return Chh
    Ct = C[np.ix_(train, train)]
    Xt, Xh = X[train], X[held]
    CiX = np.linalg.solve(Ct, Xt)
    M = np.linalg.pinv(Xt.T @ CiX)
    G = M @ CiX.T
    Cth = C[np.ix_(train, held)]
    XGC = Xh @ G @ Cth
    return Chh + Xh @ M @ Xh.T - XGC - XGC.T


def fold_identifiable(Jt, k_full, d_t=None, discrete=False, rtol=RANK_RTOL, min_visible=DETECTABLE):
    """Can a fold's training rows identify what the recalibration fits? Jt: whitened training Jacobian
    (scaled), k_full: the baseline combinations the whole data pin (the fold refits as many); d_t: the effect's
    whitened signature on the training rows at its top probe (None: the baseline only).
    Returns (ok, reason, identifiability of Jt). Not identifiable: the training rows have fewer than k_full
    singular values >= rtol * the largest (rank deficient: a combination would rest on its start value, which
    no predictive sd covers); or the effect's compensated signature (after the k_full combinations) is
    < rtol of the signature (continuous level: a weakly seen level is still identified, its uncertainty is in
    the predictive sd) or < min_visible sigma (discrete level: a choice among probes, no sd to carry it)."""
    idt = identifiability(Jt, ['p%d' % j for j in range(Jt.shape[1])])
    sv = idt['sv']
    rank = int(np.sum(sv >= rtol * sv[0])) if len(sv) and sv[0] > 0 else 0
    if rank < k_full:
        return False, 'the other rows identify %d of the %d baseline combinations' % (rank, k_full), idt
    if d_t is not None:
        nd = float(np.linalg.norm(d_t))
        vis = float(np.linalg.norm(projector_out(Jt, idt['V'], k_full) @ d_t))
        if discrete and vis < min_visible:
            return False, ('the other rows leave %.2f sigma of the effect after the baseline (< %g; a discrete '
                           'level): its level is not identifiable' % (vis, min_visible)), idt
        if not discrete and (nd == 0 or vis < rtol * nd):
            return False, 'the other rows do not see the effect once the baseline is fitted: its level is not identifiable', idt
    return True, '', idt


def heldout(e0, Jsc, C, best, mask=None, k_full=None):
    """Gap before / after on rows not used for the recalibration.
    e0 = y - f0 (raw), Jsc = J * scale, C the total covariance (each training set is whitened with its own
    block of C). A held-out row's z is studentised: its raw prediction error divided by its predictive sd
    (prediction_residual_cov: measurement and model noise plus the recalibrated prediction's uncertainty,
    the effect level's included when it is fitted), so a right model gives z ~ N(0, 1).
    mask None: leave-one-observable-out (each row predicted from a fit to all the others); else the rows
    with mask True are predicted from a fit to the rest. A fold whose training rows cannot identify the
    recalibrated parameters (fold_identifiable; k_full: the combinations the whole data pin) is skipped,
    before and after, with its reason. Rows where the best effect's signature is unknown take no part.
    gap = rms of the studentised held-out residuals; shrink = excess_shrink (the gap above the noise floor).
    Returns dict(z_before, z_after, gap_before, gap_after, shrink, shrink_raw, excess_before, excess_after,
    skipped [(rows, reason)], folds, mode, and the baseline's prediction on every fold it can identify, the ones
    skipped only because the effect is not identifiable there included: error_before (its raw prediction error
    y - y_hat, in the row's units: the predicted value is y - error), z_before_all / gap_before_all)."""
    n = len(e0)
    C = np.asarray(C, float)
    known = best['known'] if best is not None else np.ones(n, bool)
    sets = [np.array([i]) for i in np.flatnonzero(known)] if mask is None else [np.flatnonzero(mask & known)]
    zb, za, zb_all, eb = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
    skipped, folds = [], 0
    if k_full is None:
        W = whitener(C[np.ix_(known, known)])
        k_full = identifiability(W @ Jsc[known], ['p%d' % j for j in range(Jsc.shape[1])])['pinned']
    for held in sets:
        if held.size == 0:
            continue
        train = np.setdiff1d(np.flatnonzero(known), held)
        if train.size == 0:
            skipped.append((held.tolist(), 'no other rows'))
            continue
        Wt = whitener(C[np.ix_(train, train)])
        Jt, rt = Wt @ Jsc[train], Wt @ e0[train]
        g = best['g'] if best is not None else None
        d_t = None
        if best is not None and best.get('top_level'):
            d_t = Wt @ g(best['top_level'])[train]
        ok_b, why, idt = fold_identifiable(Jt, k_full)
        ok = ok_b
        lv = best['profile'][0] if best is not None else None
        disc = list(lv) if lv is not None and len(lv) < 10 else None
        if ok_b and d_t is not None:
            ok, why, _ = fold_identifiable(Jt, k_full, d_t, discrete=disc is not None)
        if not ok:
            skipped.append((held.tolist(), why))
        if not ok_b:
            continue
        Vk = idt['V'][:, :k_full]
        X = Jsc @ Vk                       # raw design of the refitted combinations
        u, _ = fit_pinned(rt, Jt, idt['V'], k_full)
        sd_b = np.sqrt(np.diag(prediction_residual_cov(C, held, train, X)))
        zb_all[held] = (e0[held] - Jsc[held] @ u) / sd_b      # the baseline's prediction, identifiable
        eb[held] = e0[held] - Jsc[held] @ u
        if not ok:
            continue
        folds += 1
        zb[held] = zb_all[held]
        if best is None:
            za[held] = zb[held]
            continue
        gs = (lambda Wt, train: (lambda s: Wt @ g(s)[train]))(Wt, train)
        f = fit_with_effect(rt, Jt, idt['V'], k_full, gs, float(lv[0]), float(lv[-1]), disc)
        Xa = X
        lo, hi = float(lv[0]), float(lv[-1])
        h = 1e-3 * (hi - lo)
        if disc is None and lo + h < f['s'] < hi - h:
            # a fitted continuous level inside its range: its uncertainty is in the prediction (at a bound the
            # level is held there, an active constraint, and adds none: the prediction is the bound's)
            Xa = np.hstack([X, ((g(f['s'] + h) - g(f['s'] - h)) / (2 * h))[:, None]])
        sd_a = np.sqrt(np.diag(prediction_residual_cov(C, held, train, Xa)))
        za[held] = (e0[held] - g(f['s'])[held] - Jsc[held] @ f['u']) / sd_a
    ok = ~np.isnan(zb) & ~np.isnan(za)
    gb, ga = (rms(zb[ok]), rms(za[ok])) if ok.any() else (float('nan'), float('nan'))
    return dict(z_before=zb, z_after=za, error_before=eb, gap_before=gb, gap_after=ga, shrink=excess_shrink(gb, ga),
                z_before_all=zb_all, gap_before_all=rms(zb_all[~np.isnan(zb_all)]) if (~np.isnan(zb_all)).any()
                else float('nan'),
                shrink_raw=(1 - ga / gb) if gb > 0 else float('nan'), excess_before=excess_gap(gb),
                excess_after=excess_gap(ga), skipped=skipped, folds=folds,
                mode='leave-one-out' if mask is None else 'split')
