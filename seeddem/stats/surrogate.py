"""Gaussian-process surrogate of a noisy simulation response, for sequential (adaptive) calibration.

Universal kriging in coded units (each factor -1 .. +1 over its search box): the response is a linear
trend plus a smooth deviation,

    y(x) = b0 + b . x + g(x) + noise,   g ~ GP(0, s_f^2 exp(-|x - x'|^2 / (2 l^2))),   noise ~ N(0, s_n^2),

with the trend coefficients b estimated by generalised least squares and their uncertainty carried into
the prediction variance. Why our own ~100 lines rather than scikit-learn: the linear trend with its
variance (a repose angle is close to linear in friction over a calibration box, so a zero-mean GP would
waste the first runs learning the slope) and a *known* noise variance (the fill-to-fill scatter of the
scene, measured) are not what sklearn's GaussianProcessRegressor models; the maths is a few solves.

Pure functions over numpy arrays: ``gp_fit``, ``gp_predict``, ``band_probability``, ``loo_predictions``,
``loo_residuals``.
"""
import math

import numpy as np
from scipy import linalg, optimize
from scipy.stats import norm

from seeddem.errors import OptimiserFailure

#: prior length scale in coded units: the deviation from the linear trend varies over about the half box
LENGTH_SCALE = 1.0
#: prior amplitude (response units) of that deviation, used until there are enough runs to estimate it
SIGNAL_SD_PRIOR = 1.0
SIGNAL_SD_BOUNDS = (0.05, 10.0)


def rbf(A, B, length_scale):
    A, B = np.atleast_2d(A), np.atleast_2d(B)
    d2 = ((A[:, None, :] - B[None, :, :]) ** 2).sum(axis=2)
    return np.exp(-0.5 * d2 / length_scale ** 2)


def trend_basis(X, linear=True):
    X = np.atleast_2d(X)
    one = np.ones((X.shape[0], 1))
    return np.hstack([one, X]) if linear else one


def _solve_parts(X, y, noise_sd, signal_sd, length_scale, linear):
    n = len(y)
    K = signal_sd ** 2 * rbf(X, X, length_scale) + (noise_sd ** 2 + 1e-10) * np.eye(n)
    cf = linalg.cho_factor(K, lower=True)
    H = trend_basis(X, linear)
    KiH = linalg.cho_solve(cf, H)
    A = H.T @ KiH                                   # H' K^-1 H
    beta = np.linalg.solve(A, KiH.T @ y)
    resid = y - H @ beta
    alpha = linalg.cho_solve(cf, resid)
    return cf, H, A, beta, resid, alpha


def _restricted_nll(log_sf, X, y, noise_sd, length_scale, linear):
    """Negative restricted log likelihood (the trend integrated out) as a function of log signal sd."""
    cf, H, A, beta, resid, alpha = _solve_parts(X, y, noise_sd, math.exp(log_sf), length_scale, linear)
    logdet_K = 2.0 * np.log(np.diag(cf[0])).sum()
    _, logdet_A = np.linalg.slogdet(A)
    return 0.5 * (resid @ alpha + logdet_K + logdet_A)


def gp_fit(X, y, noise_sd, length_scale=LENGTH_SCALE, signal_sd=None, linear=True):
    """Fit the surrogate to runs X (n x d, coded) with responses y (n). noise_sd: the sd of one run about
    the mean response (fill-to-fill scatter). signal_sd None: estimated by restricted maximum likelihood
    once n >= d + 4 (three residual degrees of freedom beyond the trend), else the prior SIGNAL_SD_PRIOR.
    A linear trend needs d + 1 affinely independent runs; with fewer, a constant trend is used."""
    X = np.atleast_2d(np.asarray(X, float))
    y = np.asarray(y, float)
    n, d = X.shape
    if n < 1 or len(y) != n or not np.all(np.isfinite(y)) or not np.all(np.isfinite(X)):
        raise ValueError("gp_fit: need n >= 1 finite runs with one response each")
    # a linear trend needs d + 1 affinely independent runs (replicates of one point do not count)
    linear = bool(linear) and n >= d + 1 and np.linalg.matrix_rank(trend_basis(X, True)) == d + 1
    estimated = False
    if signal_sd is None:
        if n >= d + 4:
            lo, hi = np.log(SIGNAL_SD_BOUNDS)
            res = optimize.minimize_scalar(_restricted_nll, bounds=(lo, hi), method="bounded",
                                           args=(X, y, noise_sd, length_scale, linear))
            if not res.success:      # reported, never replaced by the prior
                raise OptimiserFailure("gp_fit: restricted-likelihood estimate of signal_sd", [str(res.message)])
            signal_sd, estimated = float(math.exp(res.x)), True
        else:
            signal_sd = SIGNAL_SD_PRIOR
    cf, H, A, beta, resid, alpha = _solve_parts(X, y, noise_sd, signal_sd, length_scale, linear)
    return {"X": X, "y": y, "noise_sd": float(noise_sd), "signal_sd": float(signal_sd),
            "signal_sd_estimated": estimated, "length_scale": float(length_scale), "linear": linear,
            "beta": beta, "_cf": cf, "_A": A, "_alpha": alpha}


def gp_predict(model, Xs):
    """Posterior mean and sd of the *mean response* (noise excluded) at Xs (m x d, coded)."""
    Xs = np.atleast_2d(np.asarray(Xs, float))
    sf2 = model["signal_sd"] ** 2
    ks = sf2 * rbf(Xs, model["X"], model["length_scale"])           # m x n
    Hs = trend_basis(Xs, model["linear"])
    H = trend_basis(model["X"], model["linear"])
    mean = Hs @ model["beta"] + ks @ model["_alpha"]
    Kik = linalg.cho_solve(model["_cf"], ks.T)                       # n x m
    var = sf2 - np.einsum("ij,ji->i", ks, Kik)
    U = Hs - (H.T @ Kik).T                                           # m x p
    var = var + np.einsum("ij,ij->i", U, np.linalg.solve(model["_A"], U.T).T)
    return mean, np.sqrt(np.maximum(var, 0.0))


def band_probability(mean, sd, target, tol, noise_sd=0.0):
    """P(target - tol <= Y <= target + tol) for Y ~ N(mean, sd^2 + noise_sd^2): with noise_sd = 0 the
    probability that the mean response lies in the band; with the run noise, that one new run lands in it."""
    s = np.sqrt(np.asarray(sd, float) ** 2 + noise_sd ** 2)
    s = np.maximum(s, 1e-12)
    m = np.asarray(mean, float)
    return norm.cdf((target + tol - m) / s) - norm.cdf((target - tol - m) / s)


def loo_predictions(X, y, noise_sd, length_scale=LENGTH_SCALE, signal_sd=None, linear=True):
    """Leave-one-out: each run's posterior mean and sd from the model fitted to the others (NaN where fewer
    than 2 runs remain)."""
    X = np.atleast_2d(np.asarray(X, float))
    y = np.asarray(y, float)
    mu, sd = np.full(len(y), np.nan), np.full(len(y), np.nan)
    for i in range(len(y)):
        keep = np.arange(len(y)) != i
        if keep.sum() < 2:
            continue
        m = gp_fit(X[keep], y[keep], noise_sd, length_scale, signal_sd, linear)
        (mu[i],), (sd[i],) = gp_predict(m, X[i])
    return mu, sd


def loo_residuals(X, y, noise_sd, length_scale=LENGTH_SCALE, signal_sd=None, linear=True):
    """(observed - leave-one-out prediction) / sqrt(pred var + noise var): ~ N(0, 1) if the model is honest."""
    mu, sd = loo_predictions(X, y, noise_sd, length_scale, signal_sd, linear)
    return (np.asarray(y, float) - mu) / np.sqrt(sd ** 2 + noise_sd ** 2)
