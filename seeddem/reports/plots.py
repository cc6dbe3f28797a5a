"""PNG plots of the DOE analyses (matplotlib, Agg backend; every file written atomically).

pareto_plot, main_effects_plot, steepest_path_plot, contour_plots, surface_plots, predicted_vs_observed,
rate_vs_speed_plot. Each takes an output path (or directory for the pairwise plots) and returns the path(s).
"""
import itertools
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from seeddem.io import atomic_savefig

DPI = 120


def save_png(fig, path):
    """Write a figure as PNG atomically (DPI, tight box) and close it; returns the path."""
    try:
        return atomic_savefig(fig, Path(path), dpi=DPI, bbox_inches="tight")
    finally:
        plt.close(fig)


def pareto_plot(path, names, t_values, t_crit, t_bonferroni=None, title="Pareto chart of standardised effects",
                dummies=()):
    """Bars of |t| sorted descending (colour = sign, grey = dummy column), with the t critical (and
    Bonferroni) limit."""
    t = np.asarray(t_values, float)
    order = np.argsort(-np.abs(t))
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    colors = ["0.7" if names[i] in dummies else "tab:orange" if t[i] > 0 else "tab:blue" for i in order]
    ax.bar(range(len(t)), np.abs(t[order]), color=colors)
    ax.set_xticks(range(len(t)), [names[i] for i in order])
    ax.axhline(t_crit, color="k", ls="--", lw=1, label=f"t limit {t_crit:.3g}")
    if t_bonferroni is not None:
        ax.axhline(t_bonferroni, color="r", ls=":", lw=1, label=f"Bonferroni limit {t_bonferroni:.3g}")
    ax.set_ylabel("|t| of effect (orange +, blue −, grey dummy)")
    ax.set_title(title)
    ax.legend(fontsize=8)
    return save_png(fig, path)


def main_effects_plot(path, names, coded, y, ylabel="response", title="Main effects"):
    """Mean response at each level of each factor (one small panel per factor)."""
    x = np.asarray(coded, float)
    y = np.asarray(y, float)
    k = x.shape[1]
    fig, axes = plt.subplots(1, k, figsize=(1.6 * k + 1, 3.0), sharey=True, squeeze=False)
    for j, ax in enumerate(axes[0]):
        lv = np.unique(x[:, j])
        ax.plot(lv, [y[x[:, j] == v].mean() for v in lv], "o-")
        ax.axhline(y.mean(), color="0.6", lw=0.8)
        ax.set_title(names[j], fontsize=9)
        ax.set_xticks(lv)
        ax.tick_params(labelsize=7)
    axes[0][0].set_ylabel(ylabel)
    fig.suptitle(title, fontsize=10)
    return save_png(fig, path)


def steepest_path_plot(path, runs_actual, y, names, target=None, tol=None, ylabel="response"):
    """Response along the path (run number) with the factor values annotated."""
    x = np.asarray(runs_actual, float)
    fig, ax = plt.subplots(figsize=(6.0, 3.8))
    n = np.arange(1, len(y) + 1)
    ax.plot(n, y, "o-")
    for i in range(len(y)):
        ax.annotate("\n".join(f"{s}={v:.4g}" for s, v in zip(names, x[i])), (n[i], y[i]), fontsize=7,
                    xytext=(4, -30), textcoords="offset points")
    if target is not None:
        ax.axhline(target, color="k", ls="--", lw=1, label=f"target {target:g}")
        if tol:
            ax.axhspan(target - tol, target + tol, color="0.85", zorder=0)
        ax.legend(fontsize=8)
    ax.set_xticks(n)
    ax.set_xlabel("step")
    ax.set_ylabel(ylabel)
    ax.set_title("Steepest-ascent path")
    return save_png(fig, path)


def _pair_grid(fit, bounds, i, j, n=60, fixed=None):
    b = np.asarray(bounds, float)
    base = fit.center.copy() if fixed is None else np.asarray(fixed, float)
    gi, gj = np.linspace(*b[i], n), np.linspace(*b[j], n)
    A, B = np.meshgrid(gi, gj, indexing="xy")
    pts = np.tile(base, (A.size, 1))
    pts[:, i], pts[:, j] = A.ravel(), B.ravel()
    return A, B, fit.predict(pts).reshape(A.shape)


def contour_plots(out_dir, fit, bounds, response="response", target=None, tol=None, prefix="contour",
                  points=None):
    """One contour plot per factor pair (others at the centre), with the target iso-line (and band)."""
    out_dir = Path(out_dir)
    paths = []
    k = len(fit.symbols)
    for i, j in itertools.combinations(range(k), 2):
        A, B, Z = _pair_grid(fit, bounds, i, j)
        fig, ax = plt.subplots(figsize=(5.0, 4.2))
        cs = ax.contourf(A, B, Z, levels=14, cmap="viridis")
        fig.colorbar(cs, ax=ax, label=response)
        if target is not None and Z.min() <= target <= Z.max():
            ax.contour(A, B, Z, levels=[target], colors="r", linewidths=2)
            if tol:
                lv = [v for v in (target - tol, target + tol) if Z.min() <= v <= Z.max()]
                if lv:
                    ax.contour(A, B, Z, levels=lv, colors="r", linestyles="--", linewidths=1)
        if points is not None:
            p = np.asarray(points, float)
            ax.plot(p[:, i], p[:, j], "k.", ms=4)
        others = [s for m, s in enumerate(fit.symbols) if m not in (i, j)]
        ax.set_xlabel(fit.symbols[i])
        ax.set_ylabel(fit.symbols[j])
        ax.set_title(f"{response}: {fit.symbols[i]}-{fit.symbols[j]}"
                     + (f" ({', '.join(others)} at centre)" if others else ""), fontsize=9)
        paths.append(save_png(fig, out_dir / f"{prefix}_{fit.symbols[i]}{fit.symbols[j]}.png"))
    return paths


def surface_plots(out_dir, fit, bounds, response="response", target=None, prefix="surface"):
    """3-D surface per factor pair (others at the centre), with the target plane."""
    out_dir = Path(out_dir)
    paths = []
    for i, j in itertools.combinations(range(len(fit.symbols)), 2):
        A, B, Z = _pair_grid(fit, bounds, i, j, n=40)
        fig = plt.figure(figsize=(5.4, 4.4))
        ax = fig.add_subplot(projection="3d")
        ax.plot_surface(A, B, Z, cmap="viridis", linewidth=0, antialiased=True, alpha=0.9)
        if target is not None:
            ax.plot_surface(A, B, np.full_like(Z, target), color="r", alpha=0.25)
        ax.set_xlabel(fit.symbols[i])
        ax.set_ylabel(fit.symbols[j])
        ax.set_zlabel(response)
        ax.tick_params(labelsize=7)
        paths.append(save_png(fig, out_dir / f"{prefix}_{fit.symbols[i]}{fit.symbols[j]}.png"))
    return paths


def predicted_vs_observed(path, y, y_pred, labels=None, response="response"):
    y, p = np.asarray(y, float), np.asarray(y_pred, float)
    fig, ax = plt.subplots(figsize=(4.4, 4.2))
    ax.plot(y, p, "o")
    lo, hi = min(y.min(), p.min()), max(y.max(), p.max())
    pad = 0.05 * (hi - lo or 1)
    ax.plot([lo - pad, hi + pad], [lo - pad, hi + pad], "k--", lw=1)
    if labels is not None:
        for a, b, s in zip(y, p, labels):
            ax.annotate(str(s), (a, b), fontsize=6, xytext=(2, 2), textcoords="offset points")
    ax.set_xlabel(f"observed {response}")
    ax.set_ylabel(f"predicted {response}")
    ax.set_title("Predicted vs observed")
    return save_png(fig, path)


def rate_vs_speed_plot(path, series, target=None, target_x=None, xlabel="speed (r/min)",
                       ylabel="metering rate (g/s)"):
    """``series``: {label: (x, y, LinearFit or None[, yerr])}; draws points (with error bars if given), fitted
    lines, target and its speed."""
    fig, ax = plt.subplots(figsize=(5.6, 4.0))
    for label, (x, y, fit, *err) in series.items():
        x, y = np.asarray(x, float), np.asarray(y, float)
        if err and err[0] is not None:
            pts = ax.errorbar(x, y, yerr=err[0], fmt="s", ms=4, capsize=3, label=label).lines[0]
        else:
            pts = ax.plot(x, y, "o", label=label)[0]
        if fit is not None:
            xs = np.linspace(x.min(), x.max(), 50)
            ax.plot(xs, fit.predict(xs), "-", color=pts.get_color(), lw=1,
                    label=f"{label}: y = {fit.slope:.4f}x {fit.intercept:+.3f}, R = {fit.r:.4f}")
    if target is not None:
        ax.axhline(target, color="k", ls="--", lw=1, label=f"target {target:g}")
    if target_x is not None:
        ax.axvline(target_x, color="0.4", ls=":", lw=1, label=f"{target_x:.2f}")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    # beside the axes: inside, the legend of up to 10 series covered the points at the high speeds
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    return save_png(fig, path)
