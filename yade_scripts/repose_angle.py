"""Repose angle of a pile of spheres: the paper's side-view image estimator and a 3-D surface estimator.

numpy + stdlib only: the cylinder-lift scene imports this module inside YADE's own Python (Debian
numpy 1.24, no scipy); the analysis layer (seeddem.angle_cli) imports it from the venv.

A pile is an array of spheres ``(x, y, z, r)`` in metres, z up, the plate at z = 0 (extra columns are
ignored). Spheres lying wholly below the plate (fallen off it) are dropped and counted.

Estimators
----------
``repose_angle_image``   paper 1, "Measurement of repose angle of simulation test" (Fig. 5): the side view
                         (orthographic projection along a horizontal view axis) is rendered as a grey image
                         (coverage of each pixel by the sphere discs, ``supersample``^2 samples a pixel),
                         binarised (grey >= 0.5), its edges detected (morphological gradient: foreground
                         pixels with a background 4-neighbour), the top edge taken per column, and a
                         straight line fitted to the left and to the right slope. Angle = mean of both.
``repose_angle_surface`` 3-D: the pile's top view is rasterised as a height map (the highest sphere surface
                         above each dr_m x dr_m cell: the outer envelope seen from above, as a laser scan
                         would see it) and split into ``n_sectors`` azimuthal wedges about the pile centre.
                         Per wedge a line z = H0_s - tan(alpha_s) rho is fitted through its cells over the
                         flank band, dropping the cells that look through a gap between surface seeds into
                         a deeper layer (more than 3 robust s.d. below the line); the pile's alpha is the
                         pooled fit with one slope for all wedges and one intercept per wedge (an off-centre
                         axis shifts intercepts, not the slope); 95 % CI = alpha +- t(0.975, n-1) x the
                         jackknife standard error over wedges (delete one wedge at a time).
                         Why cells and not the highest point per (wedge, radial bin): a wedge's bin holds a
                         number of surface seeds that grows with the radius, so its maximum rises with the
                         radius and flattens the fit (2-5 deg low on the synthetic cones of the tests);
                         cells have equal area at every radius. The radial profile reported is the median
                         over wedges of the mean cell height per radial bin.

Known bias of the image estimator (tests/test_repose_angle.py piles, radii 1-2 mm, rough surface layer):
about -0.3 deg, one view scattering by ~0.4 deg. The silhouette is the highest seed along each line of
sight, and the number of seeds competing for it grows with the distance from the axis (about as its square
root), so the edge rises slightly towards the foot. The surface estimator has no such growth (bias < 0.1 deg).

Flank band (both estimators): the fit uses the part of the edge/envelope whose height lies in
``[max(band[0] * H, skirt_m), band[1] * H]`` where H is the pile height seen by that estimator. The top
20 % (flat or rounded cap left by the cone opening) and the foot (the one-seed-thick skirt and the toe) are
excluded. The band is in height, not in radius, because the skirt changes the pile's radial extent a lot but
its height hardly at all; ``skirt_m`` (default: one layer = 2 x the 90th-percentile sphere radius) keeps the
lower edge above the skirt for small piles, where 20 % of H is less than one seed. The fit is done twice:
first on the points inside the height band, then on the points inside the horizontal range where that
first line lies in the band (selection on the regressor, so roughness at the band edges does not flatten
the slope). Of the bands tried on synthetic piles with a small (15 %), a wide (40 %) flat top and a small
pile (R 35 mm, 30 %) - (0.2, 0.8), (0.25, 0.75), (0.3, 0.7), (0.2, 0.7), and (0.2, 0.8) with a 1.5-layer
floor - the default gave the lowest rms error for both estimators: narrower bands cut the shoulder and toe
bias by a tenth of a degree but add more scatter than that.

Centre: volume-weighted (r^3) centroid in x, y of the spheres whose top lies in the upper 30 % of the pile
(the peak region), not the centroid of the whole pile (which moves off the apex on an asymmetric pile).
"""
import math

import numpy as np

ESTIMATOR = 'seeddem.repose_angle/1'

DEFAULTS = {
    'pixel_m': 2e-4,          # image resolution (m per pixel)
    'supersample': 3,         # grey rendering: supersample^2 coverage samples per pixel
    'band': (0.2, 0.8),       # flank band, fractions of the pile height
    'skirt_m': None,          # lower band floor; None: one layer = 2 * 90th-percentile sphere radius
    'view_axis': 'y',         # single view: 'y' (image axis u = x), 'x' (u = y) or an azimuth in deg
    'n_views': 4,             # views over 180 deg for the azimuth-averaged image angle
    'n_sectors': 16,          # azimuthal wedges of the surface estimator
    'dr_m': 5e-4,             # radial bin of the surface envelope
}

MIN_SPHERES = 20
MIN_FIT_POINTS = 6

# two-sided 95 % Student-t quantiles t(0.975, df), df = 1..30; beyond 30 a Cornish-Fisher expansion
_T975 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
         2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
         2.052, 2.048, 2.045, 2.042]


class PileError(ValueError):
    """The pile cannot be measured (empty, too few spheres, too flat or too small to fit a flank)."""


def t975(df):
    if df < 1:
        raise PileError('t quantile needs at least 1 degree of freedom')
    if df <= 30:
        return _T975[int(df) - 1]
    z = 1.959964
    return z + (z ** 3 + z) / (4 * df) + (5 * z ** 5 + 16 * z ** 3 + 3 * z) / (96 * df ** 2)


# ----------------------------------------------------------------------------------------------- input
def as_spheres(spheres):
    """(N, >=4) array -> (N, 4) float array of spheres above the plate; raises PileError on bad input."""
    try:
        S = np.asarray(spheres, dtype=float)
    except (TypeError, ValueError):
        raise PileError('spheres must be a numeric (N, 4) array of x, y, z, r') from None
    if S.size == 0:
        raise PileError('empty pile: no spheres')
    if S.ndim != 2 or S.shape[1] < 4:
        raise PileError('spheres must be an (N, 4) array of x, y, z, r, got shape %s' % (S.shape,))
    S = S[:, :4]
    if not np.all(np.isfinite(S)):
        raise PileError('spheres contain NaN or infinite values')
    if np.any(S[:, 3] <= 0):
        raise PileError('sphere radii must be > 0 (min %.3g m)' % S[:, 3].min())
    above = S[:, 2] + S[:, 3] > 0
    if not above.any():
        raise PileError('empty pile: none of the %d spheres lies above the plate (z + r > 0)' % len(S))
    return S[above]


def _checked(spheres):
    S = as_spheres(spheres)
    if len(S) < MIN_SPHERES:
        raise PileError('pile too small to fit: %d spheres above the plate, need at least %d'
                        % (len(S), MIN_SPHERES))
    return S


def layer_thickness(S):
    """One layer of particles: 2 x the 90th-percentile sphere radius (the default skirt height)."""
    return 2.0 * float(np.percentile(S[:, 3], 90))


def pile_centre(spheres):
    """(x, y) of the pile axis: r^3-weighted centroid of the spheres whose top is in the upper 30 %."""
    S = _checked(spheres)
    top = S[:, 2] + S[:, 3]
    h = float(np.percentile(top, 99.5))
    sel = top >= 0.7 * h
    if sel.sum() < 3:
        sel = top >= np.sort(top)[-3]
    w = S[sel, 3] ** 3
    return float(np.sum(w * S[sel, 0]) / w.sum()), float(np.sum(w * S[sel, 1]) / w.sum())


def _band(H, band, skirt_m, pixel):
    lo_f, hi_f = float(band[0]), float(band[1])
    if not (0.0 <= lo_f < hi_f <= 1.0):
        raise PileError('band must be two fractions 0 <= lo < hi <= 1, got %r' % (band,))
    zlo, zhi = max(lo_f * H, skirt_m), hi_f * H
    if zhi - zlo < max(4 * pixel, 0.05 * H):
        raise PileError('pile too small to fit: flank band [%.2f, %.2f] mm is empty (pile height %.2f mm, '
                        'skirt floor %.2f mm)' % (1e3 * zlo, 1e3 * zhi, 1e3 * H, 1e3 * skirt_m))
    return zlo, zhi


def _fit_line(x, z, zlo, zhi, what):
    """Two-pass least-squares line z = a + b x over the band (see module docstring); x > 0 on the flank."""
    m = np.isfinite(z) & (z >= zlo) & (z <= zhi)
    if m.sum() < MIN_FIT_POINTS:
        raise PileError('pile too small to fit: %d %s points in the flank band, need %d'
                        % (int(m.sum()), what, MIN_FIT_POINTS))
    b, a = np.polyfit(x[m], z[m], 1)
    if b < 0:   # the flank must fall away from the centre
        xa, xb = (zhi - a) / b, (zlo - a) / b
        m2 = np.isfinite(z) & (x >= xa) & (x <= xb)
        if m2.sum() >= MIN_FIT_POINTS:
            m = m2
            b, a = np.polyfit(x[m], z[m], 1)
    if not b < 0:
        raise PileError('no slope: the %s in the flank band does not fall away from the centre' % what)
    res = z[m] - (a + b * x[m])
    return float(a), float(b), m, float(np.sqrt(np.mean(res ** 2)))


# ----------------------------------------------------------------------------------------------- image
def _azimuth(view_axis):
    if isinstance(view_axis, str):
        if view_axis not in ('x', 'y'):
            raise PileError("view_axis must be 'x', 'y' or an azimuth in degrees, got %r" % view_axis)
        return 0.0 if view_axis == 'y' else 90.0
    return float(view_axis)


def side_view(spheres, azimuth_deg=0.0, pixel_m=DEFAULTS['pixel_m'], supersample=DEFAULTS['supersample']):
    """Orthographic side view: the image's horizontal axis is u = x cos(az) + y sin(az), rows are z >= 0.

    Returns dict(grey (nz, nu) coverage in [0, 1], u0 (u of the left pixel edge), pixel_m); row j spans
    z in [j, j + 1) * pixel_m, column i spans u in u0 + [i, i + 1) * pixel_m."""
    S = as_spheres(spheres)
    if len(S) == 0:
        raise PileError('empty pile: no spheres above the plate')
    p = float(pixel_m)
    ss = int(supersample)
    th = math.radians(azimuth_deg)
    u = S[:, 0] * math.cos(th) + S[:, 1] * math.sin(th)
    z, r = S[:, 2], S[:, 3]
    u0 = math.floor(float(np.min(u - r)) / p) * p - 2 * p
    nu = int(math.ceil((float(np.max(u + r)) - u0) / p)) + 2
    nz = int(math.ceil(float(np.max(z + r)) / p)) + 2
    if nu * nz > 4e7 / ss ** 2:
        raise PileError('side view of %d x %d pixels is too large: use a coarser pixel' % (nu, nz))
    f = p / ss
    uc = u0 + (np.arange(nu * ss) + 0.5) * f
    zc = (np.arange(nz * ss) + 0.5) * f
    fine = np.zeros((nz * ss, nu * ss), dtype=bool)
    i0 = np.maximum(np.floor((u - r - u0) / f).astype(int), 0)
    i1 = np.minimum(np.ceil((u + r - u0) / f).astype(int) + 1, nu * ss)
    j0 = np.maximum(np.floor((z - r) / f).astype(int), 0)
    j1 = np.minimum(np.ceil((z + r) / f).astype(int) + 1, nz * ss)
    for k in np.argsort(-(z + r)):      # order is irrelevant for a union; top-down reads better
        du = uc[i0[k]:i1[k]] - u[k]
        dz = zc[j0[k]:j1[k]] - z[k]
        fine[j0[k]:j1[k], i0[k]:i1[k]] |= (dz[:, None] ** 2 + du[None, :] ** 2) <= r[k] ** 2
    grey = fine.reshape(nz, ss, nu, ss).mean(axis=(1, 3))
    return {'grey': grey, 'u0': u0, 'pixel_m': p}


def binarise(grey, threshold=0.5):
    return grey >= threshold


def detect_edges(binary):
    """Edge map: foreground pixels with at least one background 4-neighbour (outside counts as background)."""
    b = np.pad(binary, 1, constant_values=False)
    interior = b[1:-1, 1:-1] & b[:-2, 1:-1] & b[2:, 1:-1] & b[1:-1, :-2] & b[1:-1, 2:]
    return binary & ~interior


def top_edge(edges, u0, pixel_m):
    """Top boundary per column: (u of the column centre, z of the top of the highest edge pixel; NaN if none)."""
    nz, nu = edges.shape
    has = edges.any(axis=0)
    jtop = nz - 1 - np.argmax(edges[::-1, :], axis=0)
    u = u0 + (np.arange(nu) + 0.5) * pixel_m
    z = np.where(has, (jtop + 1) * pixel_m, np.nan)
    return u, z


def _running_median(z, w):
    if w <= 1:
        return z
    h = w // 2
    zp = np.pad(z, h, mode='edge')
    win = np.lib.stride_tricks.sliding_window_view(zp, 2 * h + 1) if hasattr(np.lib.stride_tricks,
                                                                                 'sliding_window_view') \
        else np.array([zp[i:i + 2 * h + 1] for i in range(len(z))])
    return np.nanmedian(win, axis=1)


def repose_angle_image(spheres, view_axis=DEFAULTS['view_axis'], pixel=DEFAULTS['pixel_m'],
                       band=DEFAULTS['band'], skirt_m=DEFAULTS['skirt_m'], supersample=DEFAULTS['supersample'],
                       centre=None, keep_image=True):
    """Paper 1's side-view estimator for one view. ``view_axis``: 'y' (look along y; left = -x side), 'x'
    (look along x; left = -y side) or the azimuth (deg) of the image's horizontal axis u.

    Returns dict: angle_left_deg, angle_right_deg, angle_deg (mean), height_m (image pile height: max of the
    top edge after a running median over one layer, so a lone seed on top does not count), band_m [lo, hi],
    centre_u_m, azimuth_deg, lines {'left'|'right': {slope, intercept_m, u_range_m, angle_deg, n_points,
    rms_m}} (z = intercept + slope * u, u in image coordinates), edge_u_m / edge_z_m (top edge per column),
    and, with keep_image, grey / binary / edges arrays and u0_m, pixel_m for drawing Fig. 5."""
    S = _checked(spheres)
    az = _azimuth(view_axis)
    cx, cy = centre if centre is not None else pile_centre(S)
    th = math.radians(az)
    uc = cx * math.cos(th) + cy * math.sin(th)
    img = side_view(S, az, pixel, supersample)
    grey = img['grey']
    binary = binarise(grey)
    edges = detect_edges(binary)
    u, z = top_edge(edges, img['u0'], pixel)
    skirt = layer_thickness(S) if skirt_m is None else float(skirt_m)
    w = max(1, int(round(skirt / pixel)))
    H = float(np.nanmax(_running_median(z, w)))
    zlo, zhi = _band(H, band, skirt, pixel)
    out = {'azimuth_deg': az, 'view_axis': view_axis, 'centre_u_m': uc, 'height_m': H,
           'band_m': [zlo, zhi], 'skirt_m': skirt, 'pixel_m': float(pixel), 'lines': {}}
    for side, sgn in (('left', -1.0), ('right', 1.0)):
        x = sgn * (u - uc)                      # distance from the centre, positive on this side
        zz = np.where(x > 0, z, np.nan)
        a, b, m, rms = _fit_line(x, zz, zlo, zhi, '%s edge' % side)
        # back to image coordinates: z = a + b * sgn * (u - uc)
        slope = b * sgn
        out['lines'][side] = {'slope': slope, 'intercept_m': a - slope * uc,
                              'u_range_m': [float(u[m].min()), float(u[m].max())],
                              'angle_deg': math.degrees(math.atan(-b)), 'n_points': int(m.sum()), 'rms_m': rms}
    out['angle_left_deg'] = out['lines']['left']['angle_deg']
    out['angle_right_deg'] = out['lines']['right']['angle_deg']
    out['angle_deg'] = 0.5 * (out['angle_left_deg'] + out['angle_right_deg'])
    out['edge_u_m'] = u
    out['edge_z_m'] = z
    if keep_image:
        out.update(grey=grey, binary=binary, edges=edges, u0_m=img['u0'])
    return out


# --------------------------------------------------------------------------------------------- surface
def height_map(S, cell_m):
    """Top view of the pile: the highest sphere surface over each (x, y) cell centre (NaN: bare plate).

    Returns (xc (nx,), yc (ny,), hmap (nx, ny))."""
    x, y, z, r = S[:, 0], S[:, 1], S[:, 2], S[:, 3]
    c = float(cell_m)
    x0 = math.floor(float(np.min(x - r)) / c) * c - c
    y0 = math.floor(float(np.min(y - r)) / c) * c - c
    nx = int(math.ceil((float(np.max(x + r)) - x0) / c)) + 2
    ny = int(math.ceil((float(np.max(y + r)) - y0) / c)) + 2
    if nx * ny > 2e7:
        raise PileError('height map of %d x %d cells is too large: use a coarser dr_m' % (nx, ny))
    xc = x0 + (np.arange(nx) + 0.5) * c
    yc = y0 + (np.arange(ny) + 0.5) * c
    m = int(math.ceil(2 * float(r.max()) / c)) + 2
    off = np.arange(m)
    flat = np.full(nx * ny, -np.inf)
    ix0 = np.floor((x - r - x0) / c).astype(int)
    iy0 = np.floor((y - r - y0) / c).astype(int)
    for chunk in range(0, len(S), 4096):               # bounded memory: 4096 spheres x m^2 cells at a time
        sl = slice(chunk, chunk + 4096)
        ix = np.clip(ix0[sl, None] + off[None, :], 0, nx - 1)            # (n, m)
        iy = np.clip(iy0[sl, None] + off[None, :], 0, ny - 1)
        d2 = (r[sl, None, None] ** 2 - (xc[ix][:, :, None] - x[sl, None, None]) ** 2
              - (yc[iy][:, None, :] - y[sl, None, None]) ** 2)              # (n, m, m)
        ok = d2 >= 0
        val = z[sl, None, None] + np.sqrt(np.where(ok, d2, 0.0))
        idx = ix[:, :, None] * ny + iy[:, None, :]
        np.maximum.at(flat, idx[ok], val[ok])
    hmap = flat.reshape(nx, ny)
    hmap[~np.isfinite(hmap)] = np.nan
    return xc, yc, hmap


def _cells(S, centre, n_sectors, dr_m):
    """Covered height-map cells: (rho, sector, height) of each cell centre about the pile centre."""
    xc, yc, hm = height_map(S, dr_m)
    X, Y = np.meshgrid(xc - centre[0], yc - centre[1], indexing='ij')
    rho = np.hypot(X, Y).ravel()
    sect = (np.floor((np.arctan2(Y, X).ravel() + math.pi) / (2 * math.pi) * n_sectors).astype(int)) % n_sectors
    h = hm.ravel()
    cov = np.isfinite(h)
    return rho[cov], sect[cov], h[cov], rho, sect


def sector_envelopes(S, centre, n_sectors, dr_m):
    """Outer surface per azimuthal wedge and radial bin of dr_m: the mean height of the pile's top view (the
    highest sphere surface above each cell of dr_m x dr_m) over the covered cells whose centres fall in the
    bin; NaN where under half of the bin's cells are covered. Returns (rho_c (nb,), env (n_sectors, nb))."""
    rho, sect, h, rho_all, sect_all = _cells(S, centre, n_sectors, dr_m)
    nb = int(math.ceil(float(rho_all.max()) / dr_m)) + 1
    ng = n_sectors * nb
    idx_all = sect_all * nb + np.minimum((rho_all / dr_m).astype(int), nb - 1)
    idx = sect * nb + np.minimum((rho / dr_m).astype(int), nb - 1)
    n_all = np.bincount(idx_all, minlength=ng)
    n_cov = np.bincount(idx, minlength=ng)
    s_h = np.bincount(idx, weights=h, minlength=ng)
    ok = (n_cov > 0) & (n_cov >= 0.5 * n_all)
    env = np.full(ng, np.nan)
    env[ok] = s_h[ok] / n_cov[ok]
    return (np.arange(nb) + 0.5) * dr_m, env.reshape(n_sectors, nb)


def radial_profile(rho_c, env):
    """Median over sectors of the envelope per radial bin, where at least half of the sectors have data."""
    n_ok = np.sum(np.isfinite(env), axis=0)
    keep = n_ok >= max(1, (env.shape[0] + 1) // 2)
    prof = np.full(len(rho_c), np.nan)
    if keep.any():
        prof[keep] = np.nanmedian(env[:, keep], axis=0)
    return prof


def _fit_cells(rho, h, zlo, zhi, what, n_iter=4, k_low=3.0):
    """Line h = a + b rho through a sector's top-view cells over the flank band, trimming the cells that look
    through a gap between surface seeds into a deeper layer: two-pass band selection (as _fit_line), then
    refits that drop cells more than k_low robust standard deviations (1.4826 MAD) below the line. The rule
    depends on the residual only, so it removes the same share of cells at every radius."""
    a, b, m, _ = _fit_line(rho, h, zlo, zhi, what)
    inside = m.copy()
    keep = inside
    for _ in range(n_iter):
        res = h - (a + b * rho)
        r_in = res[inside]
        med = float(np.median(r_in))
        sig = 1.4826 * float(np.median(np.abs(r_in - med)))
        keep = inside & (res >= med - k_low * sig)
        if keep.sum() < MIN_FIT_POINTS:
            raise PileError('pile too small to fit: %d %s cells in the flank band' % (int(keep.sum()), what))
        b, a = np.polyfit(rho[keep], h[keep], 1)
    if not b < 0:
        raise PileError('no slope: the %s in the flank band does not fall away from the centre' % what)
    return float(a), float(b), keep


def repose_angle_surface(spheres, n_sectors=DEFAULTS['n_sectors'], dr_m=DEFAULTS['dr_m'], band=DEFAULTS['band'],
                         skirt_m=DEFAULTS['skirt_m'], centre=None):
    """3-D cone fit to the pile's top view (height map) over all azimuths (see the module docstring).

    Per sector, a line is fitted through the height-map cells of that wedge (not through one envelope point
    per radial bin: the highest point of a wedge's bin rises with the number of seeds in it, which grows
    with the radius, and flattens the flank by 2-5 deg on the synthetic cones; cells have equal area).
    One slope for all sectors with one intercept per sector; 95 % CI from the jackknife over sectors.

    Returns dict: angle_deg, ci95_deg [lo, hi], se_deg, slope (dz/drho), sector_angles_deg, intercept_m
    (median of the per-sector intercepts H0_s), height_m (max of the radial profile: the median over
    sectors, so one seed on top does not count), band_m, skirt_m, centre_m, profile_r_m / profile_z_m
    (radial profile, covered bins only), rho_c_m / env_m (per-sector envelopes, arrays)."""
    S = _checked(spheres)
    n_sectors = int(n_sectors)
    if n_sectors < 3:
        raise PileError('n_sectors must be >= 3 for a confidence interval, got %d' % n_sectors)
    dr_m = float(dr_m)
    c = centre if centre is not None else pile_centre(S)
    rho_c, env = sector_envelopes(S, c, n_sectors, dr_m)
    prof = radial_profile(rho_c, env)
    if not np.any(np.isfinite(prof)):
        raise PileError('pile too small to fit: no radial bin is covered in half of the sectors')
    H = float(np.nanmax(prof))
    skirt = layer_thickness(S) if skirt_m is None else float(skirt_m)
    zlo, zhi = _band(H, band, skirt, dr_m / 4)
    rho, sect, h, _, _ = _cells(S, c, n_sectors, dr_m)
    sxx, sxy, a_s, b_s = [], [], [], []
    for s in range(n_sectors):
        ms = sect == s
        a, b, keep = _fit_cells(rho[ms], h[ms], zlo, zhi, 'sector %d surface' % s)
        xs, zs = rho[ms][keep], h[ms][keep]
        sxx.append(float(np.sum((xs - xs.mean()) ** 2)))
        sxy.append(float(np.sum((xs - xs.mean()) * (zs - zs.mean()))))
        a_s.append(a)
        b_s.append(b)
    sxx, sxy = np.array(sxx), np.array(sxy)
    k = sxy.sum() / sxx.sum()                     # common slope, one intercept per sector
    alpha = math.degrees(math.atan(-k))
    jack = np.array([math.degrees(math.atan(-(sxy.sum() - sxy[i]) / (sxx.sum() - sxx[i])))
                     for i in range(n_sectors)])
    se = math.sqrt((n_sectors - 1) / n_sectors * float(np.sum((jack - jack.mean()) ** 2)))
    t = t975(n_sectors - 1)
    good = np.isfinite(prof)
    return {'angle_deg': alpha, 'ci95_deg': [alpha - t * se, alpha + t * se], 'se_deg': se, 'slope': float(k),
            'sector_angles_deg': [math.degrees(math.atan(-b)) for b in b_s],
            'intercept_m': float(np.median(a_s)), 'height_m': H, 'band_m': [zlo, zhi], 'skirt_m': skirt,
            'centre_m': [float(c[0]), float(c[1])], 'n_sectors': n_sectors, 'dr_m': dr_m,
            'profile_r_m': rho_c[good], 'profile_z_m': prof[good], 'rho_c_m': rho_c, 'env_m': env}


def base_radius(S, centre, layer):
    """Radius containing 95 % of the foot layer: the 95th percentile of rho + r over the spheres whose lowest
    point is within a quarter layer of the plate (the spheres standing on it, skirt included)."""
    rho = np.hypot(S[:, 0] - centre[0], S[:, 1] - centre[1])
    foot = (S[:, 2] - S[:, 3]) <= 0.25 * layer
    if foot.sum() < 3:
        foot = np.ones(len(S), dtype=bool)
    return float(np.percentile(rho[foot] + S[foot, 3], 95))


# ------------------------------------------------------------------------------------------ measurement
def measure_pile(spheres, pixel_m=DEFAULTS['pixel_m'], band=DEFAULTS['band'], skirt_m=DEFAULTS['skirt_m'],
                 view_axis=DEFAULTS['view_axis'], n_views=DEFAULTS['n_views'], n_sectors=DEFAULTS['n_sectors'],
                 dr_m=DEFAULTS['dr_m'], supersample=DEFAULTS['supersample']):
    """Both estimators on one pile -> a JSON-ready dict (plain floats, lists, strings).

    repose_angle_deg is the paper's image estimator (mean of the left and right slopes of a side view)
    applied to ``n_views`` photographs at azimuths 180/n_views deg apart, starting at ``view_axis``:
    repose_angle_left_deg / _right_deg are the means of the left / right slopes over the views, and
    repose_angle_deg their mean. Why several views: one view of a pile of ~1000 seeds sees a few dozen
    surface seeds per flank, and its left-right difference and fill-to-fill scatter are dominated by which
    seeds happen to form the silhouette (quick tier, 3 fills: one view 26.7 +- 1.9 deg with up to 4.5 deg
    left-right, four views 26.9 +- 0.9 deg); a researcher photographing a small heap from four sides does
    the same. n_views=1 is the paper's single photograph; its values are always reported as
    repose_angle_single_view_deg (_left_deg, _right_deg). repose_angle_image_views_deg lists [left, right]
    per view. Raises PileError (a ValueError) naming the reason when the pile is empty or too small."""
    S0 = as_spheres(spheres)
    n_all = int(np.asarray(spheres, dtype=float).shape[0])
    S = _checked(S0)
    c = pile_centre(S)
    skirt = layer_thickness(S) if skirt_m is None else float(skirt_m)
    az0 = _azimuth(view_axis)
    n_views = int(n_views)
    if n_views < 1:
        raise PileError('n_views must be >= 1, got %d' % n_views)
    views = []
    for v in range(n_views):
        im = repose_angle_image(S, az0 + 180.0 * v / n_views, pixel_m, band, skirt, supersample, c,
                                keep_image=False)
        views.append(im)
    im = views[0]
    sf = repose_angle_surface(S, n_sectors, dr_m, band, skirt, c)
    H = sf['height_m']
    R = base_radius(S, c, skirt)
    tan_a = -sf['slope']
    return {
        'repose_angle_deg': float(np.mean([v['angle_deg'] for v in views])),
        'repose_angle_left_deg': float(np.mean([v['angle_left_deg'] for v in views])),
        'repose_angle_right_deg': float(np.mean([v['angle_right_deg'] for v in views])),
        'repose_angle_single_view_deg': im['angle_deg'],
        'repose_angle_single_view_left_deg': im['angle_left_deg'],
        'repose_angle_single_view_right_deg': im['angle_right_deg'],
        'repose_angle_image_views_deg': [[v['angle_left_deg'], v['angle_right_deg']] for v in views],
        'repose_angle_image_view_azimuths_deg': [v['azimuth_deg'] for v in views],
        'repose_angle_image_azimuth_mean_deg': float(np.mean([v['angle_deg'] for v in views])),
        'image_lines': {s: {'slope': im['lines'][s]['slope'], 'intercept_m': im['lines'][s]['intercept_m'],
                            'u_range_m': im['lines'][s]['u_range_m'], 'n_points': im['lines'][s]['n_points'],
                            'rms_m': im['lines'][s]['rms_m']} for s in ('left', 'right')},
        'image_height_m': im['height_m'],
        'image_band_m': im['band_m'],
        'repose_angle_surface_deg': sf['angle_deg'],
        'repose_angle_surface_ci95_deg': sf['ci95_deg'],
        'repose_angle_surface_se_deg': sf['se_deg'],
        'repose_angle_surface_sectors_deg': sf['sector_angles_deg'],
        'surface_intercept_m': sf['intercept_m'],
        'surface_band_m': sf['band_m'],
        'pile_height_m': H,
        'base_radius_m': R,
        'cone_base_radius_m': sf['intercept_m'] / tan_a,
        'radial_profile': {'r_m': [float(v) for v in sf['profile_r_m']],
                           'z_m': [float(v) for v in sf['profile_z_m']]},
        'atan_h_over_r_deg': math.degrees(math.atan2(H, R)),
        'centre_m': [float(c[0]), float(c[1])],
        'n_spheres': int(len(S)),
        'n_spheres_below_plate': n_all - int(len(S0)),
        'angle_estimator': ESTIMATOR,
        'angle_settings': {
            'pixel_m': float(pixel_m), 'supersample': int(supersample), 'band_frac': [float(band[0]), float(band[1])],
            'skirt_m': skirt, 'skirt_default': skirt_m is None, 'view_axis': view_axis,
            'view_azimuth_deg': az0, 'n_views': n_views, 'n_sectors': int(n_sectors), 'dr_m': float(dr_m),
            'ci': 'jackknife over sectors, t(0.975, n_sectors - 1)',
            'base_radius': '95th percentile of rho + r over spheres with z - r <= skirt_m / 4',
            'pile_height': 'max over radius of the median-over-sectors envelope',
        },
    }
