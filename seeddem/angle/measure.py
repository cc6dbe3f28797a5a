"""Repose angle of a pile CSV: both estimators, the result JSON and the paper-style figures.

    python -m seeddem.angle.measure PILE.csv --out DIR [--pixel-mm 0.2] [--band 0.2 0.8] [--skirt-mm auto]
                                [--view-axis y] [--n-views 4] [--n-sectors 16] [--dr-mm 0.5]

PILE.csv has a header naming at least the columns x, y, z, r (metres; z up, plate at z = 0); other columns
(``clump``, ...) are ignored. Writes ``DIR/angle.json`` (``repose_angle.measure_pile``'s dict),
``DIR/angle_image.png`` (paper 1 Fig. 5: grey side view, binary, edges, fitted flank lines with their
angles) and ``DIR/angle_profile.png`` (radial height profile with the surface cone fit), and prints both
angles. Bad input: one-line ``InputError`` on stderr, exit status 2, nothing written.

``plot_pile(spheres, measurement, out_dir)`` writes the two PNGs for a pile measured elsewhere (the
cylinder-lift post-processing).
"""
import argparse
import csv
import io
import math
import sys
from pathlib import Path

import numpy as np

from seeddem import YADE_SCRIPTS
from seeddem.errors import InputError, require_range
from seeddem.io import atomic_write_bytes, atomic_write_json

if str(YADE_SCRIPTS) not in sys.path:
    sys.path.insert(0, str(YADE_SCRIPTS))
import repose_angle  # noqa: E402  (numpy-only module shared with the YADE side)

REQUIRED = ("x", "y", "z", "r")
IMAGE_PNG = "angle_image.png"
PROFILE_PNG = "angle_profile.png"
RESULT_JSON = "angle.json"


# ------------------------------------------------------------------------------------------------ input
def _is_number(s):
    try:
        float(s)
        return True
    except ValueError:
        return False


def read_pile_csv(path):
    """The (N, 4) sphere array of a pile file; InputError on bad input.

    Comma-separated with a header line naming x, y, z, r (any order, other columns ignored), or - as other DEM
    tools write them - a headerless file whose first four columns are x y z r, separated by commas or blanks."""
    path = Path(path)
    if not path.is_file():
        raise InputError("PILE", f"file not found: {str(path)!r}")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as e:
        raise InputError("PILE", f"cannot read {str(path)!r} as UTF-8 text: {e.__class__.__name__}") from None
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise InputError("PILE", f"empty file {str(path)!r}: expected a header line x,y,z,r and data rows")
    if "," in lines[0]:
        rows = [(n, row) for n, row in enumerate(csv.reader(io.StringIO(text)), start=1)
                if row and any(c.strip() for c in row) and not row[0].lstrip().startswith("#")]
    else:
        rows = [(n, ln.split()) for n, ln in enumerate(text.splitlines(), start=1)
                if ln.strip() and not ln.lstrip().startswith("#")]
    first = [c.strip() for c in rows[0][1]]
    if len(first) >= 4 and all(_is_number(c) for c in first):      # headerless: x y z r first
        rows = [(0, ["x", "y", "z", "r"] + [f"col{j}" for j in range(5, len(first) + 1)])] + rows
    header = [c.strip().lower() for c in rows[0][1]]
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise InputError("columns", f"must include x, y, z, r (header line, or a headerless file whose first four "
                                    f"columns are x y z r), missing {', '.join(missing)}; got {','.join(header)!r}")
    col = [header.index(c) for c in REQUIRED]
    data = rows[1:]
    if not data:
        raise InputError("PILE", f"no spheres: {str(path)!r} has a header but no data rows")
    out = np.empty((len(data), 4))
    for k, (n, row) in enumerate(data):
        if len(row) != len(header):
            raise InputError(f"line {n}", f"expected {len(header)} fields as in the first line, got {len(row)}")
        for j, (name, c) in enumerate(zip(REQUIRED, col)):
            s = row[c].strip()
            try:
                v = float(s)
            except ValueError:
                raise InputError(f"{name} (line {n})", f"must be a number, got {s!r}") from None
            if not math.isfinite(v):
                raise InputError(f"{name} (line {n})", f"must be a finite number, got {s!r}")
            if name == "r":
                require_range(f"r (line {n})", v, lo=0, lo_open=True)
            out[k, j] = v
    return out


# ------------------------------------------------------------------------------------------------ plots
def _figure(w, h):
    from matplotlib.figure import Figure
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    fig = Figure(figsize=(w, h))
    FigureCanvasAgg(fig)
    return fig


def _png(fig, dpi=110):
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def _settings(measurement):
    s = measurement.get("angle_settings", {})
    d = repose_angle.DEFAULTS
    return dict(pixel=s.get("pixel_m", d["pixel_m"]), band=tuple(s.get("band_frac", d["band"])),
                skirt_m=s.get("skirt_m", d["skirt_m"]), supersample=s.get("supersample", d["supersample"]),
                view_axis=s.get("view_azimuth_deg", s.get("view_axis", d["view_axis"])))


def render_image_png(spheres, measurement):
    """Paper 1 Fig. 5 for this pile: (a) grey side view, (b) binary, (c) edges, (d) top edge + fitted lines."""
    st = _settings(measurement)
    im = repose_angle.repose_angle_image(spheres, st["view_axis"], st["pixel"], st["band"], st["skirt_m"],
                                         st["supersample"], centre=measurement.get("centre_m"))
    p = im["pixel_m"]
    nz, nu = im["grey"].shape
    ext = [1e3 * im["u0_m"], 1e3 * (im["u0_m"] + nu * p), 0.0, 1e3 * nz * p]
    fig = _figure(11, 6.4)
    gs = fig.add_gridspec(2, 3, height_ratios=[1, 2.2])
    axs = [fig.add_subplot(gs[0, k]) for k in range(3)] + [fig.add_subplot(gs[1, :])]
    titles = ["(a) side view, grey (pixel coverage)", "(b) binary (grey >= 0.5)", "(c) edge detection"]
    for ax, arr, t in zip(axs[:3], (im["grey"], im["binary"], im["edges"]), titles):
        ax.imshow(1.0 - arr.astype(float), origin="lower", extent=ext, cmap="gray", vmin=0, vmax=1,
                  interpolation="nearest", aspect="equal")
        ax.set_title(t, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.set_aspect("auto")
    ax = axs[3]
    ax.imshow(np.where(im["binary"], 0.82, 1.0), origin="lower", extent=ext, cmap="gray", vmin=0, vmax=1,
              interpolation="nearest", aspect="equal")
    u, z = 1e3 * im["edge_u_m"], 1e3 * im["edge_z_m"]
    ax.plot(u, z, ".", ms=1.5, color="k", label="top edge")
    colours = {"left": "tab:blue", "right": "tab:red"}
    for side in ("left", "right"):
        L = im["lines"][side]
        ua, ub = L["u_range_m"]
        uu = np.linspace(ua, ub, 2)
        ax.plot(1e3 * uu, 1e3 * (L["intercept_m"] + L["slope"] * uu), "-", lw=2.2, color=colours[side],
                label="%s slope %.2f deg" % (side, L["angle_deg"]))
        # extend the fitted line thinly to the plate and to the pile height
        ue = np.array([(0.0 - L["intercept_m"]) / L["slope"], (im["height_m"] - L["intercept_m"]) / L["slope"]])
        ax.plot(1e3 * ue, 1e3 * (L["intercept_m"] + L["slope"] * ue), "--", lw=0.8, color=colours[side])
        um = 0.5 * (ua + ub)
        ax.annotate("%.2f°" % L["angle_deg"], (1e3 * um, 1e3 * (L["intercept_m"] + L["slope"] * um)),
                    textcoords="offset points", xytext=(-40 if side == "left" else 10, 8), color=colours[side],
                    fontsize=10, fontweight="bold")
    for zb in im["band_m"]:
        ax.axhline(1e3 * zb, color="0.5", lw=0.6, ls=":")
    ax.axvline(1e3 * im["centre_u_m"], color="0.5", lw=0.6, ls="-.")
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(0, ext[3] * 1.25)
    ax.set_aspect("equal")
    ax.set_xlabel("u [mm] (horizontal axis of the view, azimuth %.0f deg)" % im["azimuth_deg"])
    ax.set_ylabel("z [mm]")
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title("(d) repose angle %.2f deg = mean of left %.2f and right %.2f (flank band %.1f-%.1f mm dotted)"
                 % (im["angle_deg"], im["angle_left_deg"], im["angle_right_deg"], 1e3 * im["band_m"][0],
                    1e3 * im["band_m"][1]), fontsize=8)
    fig.tight_layout()
    return _png(fig)


def render_profile_png(spheres, measurement):
    """Radial height profile (per-sector envelopes and their median) with the surface cone fit."""
    st = measurement.get("angle_settings", {})
    d = repose_angle.DEFAULTS
    sf = repose_angle.repose_angle_surface(spheres, st.get("n_sectors", d["n_sectors"]), st.get("dr_m", d["dr_m"]),
                                           tuple(st.get("band_frac", d["band"])), st.get("skirt_m", d["skirt_m"]),
                                           centre=measurement.get("centre_m"))
    fig = _figure(8, 4.6)
    ax = fig.add_subplot(1, 1, 1)
    rc = 1e3 * sf["rho_c_m"]
    for k, env in enumerate(sf["env_m"]):
        ax.plot(rc, 1e3 * env, "-", lw=0.5, color="0.75", label="sector envelopes (%d)" % sf["n_sectors"]
                if k == 0 else None)
    ax.plot(1e3 * sf["profile_r_m"], 1e3 * sf["profile_z_m"], "-", lw=1.8, color="k",
            label="radial profile (median over sectors)")
    k = sf["slope"]
    a = sf["intercept_m"]
    zlo, zhi = sf["band_m"]
    r_band = np.array([(zhi - a) / k, (zlo - a) / k])
    r_full = np.array([0.0, -a / k])
    ax.plot(1e3 * r_full, 1e3 * (a + k * r_full), "--", lw=0.8, color="tab:red")
    lo, hi = sf["ci95_deg"]
    ax.plot(1e3 * r_band, 1e3 * (a + k * r_band), "-", lw=2.5, color="tab:red",
            label="cone fit %.2f deg (95 %% CI %.2f-%.2f)" % (sf["angle_deg"], lo, hi))
    for zb in (zlo, zhi):
        ax.axhline(1e3 * zb, color="0.5", lw=0.6, ls=":")
    H, R = measurement["pile_height_m"], measurement["base_radius_m"]
    ax.plot([0, 1e3 * R], [1e3 * H, 0], ":", color="tab:blue", lw=1,
            label="atan(H/R) = %.2f deg (H %.1f mm, R %.1f mm)" % (measurement["atan_h_over_r_deg"], 1e3 * H, 1e3 * R))
    ax.set_xlim(0, 1e3 * max(float(np.nanmax(sf["profile_r_m"])), R) * 1.08)
    ax.set_ylim(0, 1e3 * max(H, a) * 1.25)
    ax.set_xlabel("radius from the pile axis [mm]")
    ax.set_ylabel("height [mm]")
    ax.set_title("surface estimator: top-view height map, %d sectors, flank band %.1f-%.1f mm (dotted)"
                 % (sf["n_sectors"], 1e3 * zlo, 1e3 * zhi), fontsize=9)
    ax.legend(fontsize=7, loc="upper right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return _png(fig)


def render_pngs(spheres, measurement):
    return {IMAGE_PNG: render_image_png(spheres, measurement), PROFILE_PNG: render_profile_png(spheres, measurement)}


def plot_pile(spheres, measurement, out_dir):
    """Write DIR/angle_image.png and DIR/angle_profile.png for a pile and its measure_pile() dict (each file
    atomically; both are rendered before either is written). Returns {name: path}."""
    pngs = render_pngs(np.asarray(spheres, dtype=float), measurement)
    out_dir = Path(out_dir)
    return {name: atomic_write_bytes(out_dir / name, data) for name, data in pngs.items()}


# -------------------------------------------------------------------------------------------------- CLI
def _parser():
    p = argparse.ArgumentParser(prog="python -m seeddem.angle.measure", description=__doc__.split("\n\n")[0])
    p.add_argument("pile", metavar="PILE.csv", help="sphere CSV with header x,y,z,r (metres)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    p.add_argument("--pixel-mm", default="0.2", help="side-view image resolution, mm per pixel (0.2)")
    p.add_argument("--band", nargs=2, default=["0.2", "0.8"], metavar=("LO", "HI"),
                   help="flank band, fractions of the pile height (0.2 0.8)")
    p.add_argument("--skirt-mm", default="auto",
                   help="lower band floor in mm; auto = one layer = 2 x 90th-percentile sphere radius")
    p.add_argument("--view-axis", default="y", help="single view: y, x or an azimuth in degrees (y)")
    p.add_argument("--n-views", default="4", help="views over 180 deg for the azimuth-averaged image angle (4)")
    p.add_argument("--n-sectors", default="16", help="azimuthal sectors of the surface estimator (16)")
    p.add_argument("--dr-mm", default="0.5", help="surface estimator height-map cell, mm (0.5)")
    return p


def _options(a):
    lo = require_range("--band LO", a.band[0], lo=0, hi=1, hi_open=True)
    hi = require_range("--band HI", a.band[1], lo=0, hi=1, lo_open=True)
    if not lo < hi:
        raise InputError("--band", f"must be LO < HI, got {a.band[0]} {a.band[1]}")
    if a.view_axis in ("x", "y"):
        view = a.view_axis
    else:
        try:
            view = require_range("--view-axis", a.view_axis, lo=-360, hi=360)
        except InputError:
            raise InputError("--view-axis", f"must be x, y or an azimuth in degrees in [-360, 360], "
                                            f"got {a.view_axis!r}") from None
    skirt = None if a.skirt_mm == "auto" else 1e-3 * require_range("--skirt-mm", a.skirt_mm, lo=0, hi=100)
    return dict(pixel_m=1e-3 * require_range("--pixel-mm", a.pixel_mm, lo=0.01, hi=5),
                band=(lo, hi), skirt_m=skirt, view_axis=view,
                n_views=require_range("--n-views", a.n_views, lo=1, hi=36, integer=True),
                n_sectors=require_range("--n-sectors", a.n_sectors, lo=3, hi=90, integer=True),
                dr_m=1e-3 * require_range("--dr-mm", a.dr_mm, lo=0.05, hi=5))


def run(pile, out, **opts):
    """Measure PILE.csv and write the three outputs into OUT; returns the measurement dict."""
    S = read_pile_csv(pile)
    try:
        M = repose_angle.measure_pile(S, **opts)
    except ValueError as e:
        raise InputError("pile", str(e)) from None
    M["pile_csv"] = str(pile)
    pngs = render_pngs(S, M)               # everything computed before anything is written
    out = Path(out)
    atomic_write_json(out / RESULT_JSON, M)
    for name, data in pngs.items():
        atomic_write_bytes(out / name, data)
    return M


def main(argv=None):
    a = _parser().parse_args(argv)
    try:
        M = run(a.pile, a.out, **_options(a))
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    lo, hi = M["repose_angle_surface_ci95_deg"]
    print(f"image   (paper 1, one view): {M['repose_angle_deg']:.2f} deg "
          f"(left {M['repose_angle_left_deg']:.2f}, right {M['repose_angle_right_deg']:.2f}; "
          f"mean over {len(M['repose_angle_image_views_deg'])} views {M['repose_angle_image_azimuth_mean_deg']:.2f})")
    print(f"surface (3-D cone fit):      {M['repose_angle_surface_deg']:.2f} deg (95 % CI {lo:.2f}-{hi:.2f})")
    print(f"pile height {1e3 * M['pile_height_m']:.1f} mm, base radius {1e3 * M['base_radius_m']:.1f} mm, "
          f"atan(H/R) {M['atan_h_over_r_deg']:.2f} deg, {M['n_spheres']} spheres")
    print(f"wrote {Path(a.out) / RESULT_JSON}, {IMAGE_PNG}, {PROFILE_PNG}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
