"""Sphere packings of a seed mesh, as clump templates (schema in docs/ARCHITECTURE.md).

Two methods:

* ``paper_fill`` -- paper 1's EDEM recipe: fill the seed with non-overlapping spheres of radius
  0.3 mm (a particle-factory fill: every sphere wholly inside the mesh), then double every radius
  about its centre so the overlapping spheres close the gaps and round the surface;
* ``fit_spheres`` -- N spheres optimised to reproduce the mesh (volume IoU, bounding box, volume).

Both work in the mesh's principal frame (origin at the centroid, axes by ascending moment), which is
the template frame, and are deterministic for a given ``seed``.
"""
import json
import math
from pathlib import Path

import numpy as np
from scipy.cluster.vq import kmeans2
from scipy.optimize import minimize
from scipy.spatial import cKDTree
from scipy.special import expit

from seeddem.errors import InputError, require_range
from seeddem.geometry.meshes import DEFAULT_DENSITY, Solid, mesh_properties, principal_transform

SCHEMA = "seeddem.clump_template/1"
FRAME = "mesh principal axes, origin at the mesh centroid"
# Fields every template must carry (the YADE side, yade_scripts/seedclumps.py, checks a subset).
REQUIRED_TEMPLATE_FIELDS = ("schema", "name", "method", "settings", "density_kg_m3", "frame", "mesh",
                            "spheres", "fidelity")
REQUIRED_MESH_FIELDS = ("volume_m3", "mass_kg", "bbox_m", "principal_moments_kg_m2")
MAX_SPHERES = 50

# Coordinates are stored rounded to 0.1 nm so regenerated templates diff cleanly; the fidelity
# block is computed from the rounded spheres.
_ROUND_M = 10


# --------------------------------------------------------------------------------------------
# shared helpers
# --------------------------------------------------------------------------------------------
def _check_seed(seed):
    return require_range("seed", seed, lo=0, hi=2 ** 32 - 1, integer=True)


def _prepare(mesh, density):
    """Validate, and return (mesh properties, mesh in its principal frame, Solid of it)."""
    props = mesh_properties(mesh, density)  # raises InputError for open meshes, bad density
    pm = mesh.copy()
    pm.apply_transform(principal_transform(mesh))
    return props, pm, Solid(pm)


def _template(name, method, settings, props, spheres, source, fidelity):
    return {
        "schema": SCHEMA,
        "name": name,
        "method": method,
        "settings": settings,
        "density_kg_m3": props["density_kg_m3"],
        "frame": FRAME,
        "mesh": {
            "source": None if source is None else str(source),
            "volume_m3": props["volume_m3"],
            "mass_kg": props["mass_kg"],
            "bbox_m": props["bbox_m"],
            "principal_moments_kg_m2": props["principal_moments_kg_m2"],
            "surface_area_m2": props["surface_area_m2"],
            "equivalent_diameter_m": props["equivalent_diameter_m"],
            # to map the template back onto the source mesh: x_source = centroid + axes^T x_frame
            "centroid_in_source_m": props["centroid_m"],
            "axes_in_source": props["principal_axes"],
        },
        "spheres": spheres,
        "fidelity": fidelity,
    }


def _finish(name, method, settings, props, pm, spheres, source, density, fidelity, seed):
    spheres = np.round(np.asarray(spheres, float), _ROUND_M)
    fid = None
    if fidelity:
        from seeddem.geometry.report import compute_fidelity  # report imports nothing from here
        fid = compute_fidelity(pm, spheres, density, seed=seed)
    return _template(name, method, settings, props, spheres.tolist(), source, fid)


# --------------------------------------------------------------------------------------------
# paper 1: particle-factory fill, then double the radii
# --------------------------------------------------------------------------------------------
def _allowed_points(solid, r, n, rng):
    """``n`` uniform points where a sphere of radius ``r`` fits wholly inside the mesh."""
    pilot = solid.sample_inside(4000, rng)
    frac = np.mean(solid.depth_fast(pilot) >= r)
    if frac == 0:
        raise InputError("fill_radius", f"must be smaller than the mesh's inradius, got {r!r} m "
                                        "(no sphere of that radius fits inside the mesh)")
    out, have = [], 0
    while have < n:
        q = solid.sample_inside(min(int((n - have) / frac * 1.2) + 64, 200_000), rng)
        q = q[solid.depth_fast(q) >= r]
        out.append(q)
        have += len(q)
    return np.concatenate(out)[:n]


def _rsa(existing, candidates, min_dist):
    """Random sequential addition: accept each candidate farther than ``min_dist`` from all."""
    kept = [] if existing is None else list(existing)
    for c in candidates:
        if kept and np.min(np.linalg.norm(np.asarray(kept) - c, axis=1)) < min_dist:
            continue
        kept.append(c)
    return np.asarray(kept)


def _fill_energy(x, r, solid):
    """Soft-sphere energy (in units of r^2) of overlaps plus wall penetrations; zero exactly when the
    spheres are disjoint and wholly inside. Its minimiser is a jammed-style packing."""
    X = x.reshape(-1, 3)
    grad = np.zeros_like(X)
    energy = 0.0
    pairs = cKDTree(X).query_pairs(2 * r, output_type="ndarray")
    if len(pairs):
        i, j = pairs[:, 0], pairs[:, 1]
        d = X[j] - X[i]
        dist = np.linalg.norm(d, axis=1)
        ov = 2 * r - dist
        energy += float((ov ** 2).sum())
        f = (2 * ov / np.maximum(dist, 1e-300))[:, None] * d
        np.add.at(grad, i, f)
        np.add.at(grad, j, -f)
    e_wall, g_wall = solid.wall_penalty(X, r)
    return (energy + e_wall) / r ** 2, ((grad + g_wall) / r ** 2).ravel()


def _relax(X, r, solid):
    # the caller accepts a relaxed packing only through its measured overlap (_violation), so an iteration cap
    # reached here cannot pass a bad packing
    res = minimize(_fill_energy, X.ravel(), args=(r, solid), jac=True, method="L-BFGS-B",
                   options={"maxiter": 3000, "gtol": 1e-14, "ftol": 1e-16})
    return res.x.reshape(-1, 3)


def _violation(X, r, solid, exact=False):
    """Largest pair overlap and largest wall penetration, in units of r (the wall measured with the
    depth the energy used, or exactly)."""
    pairs = cKDTree(X).query_pairs(2 * r, output_type="ndarray")
    ov = 0.0
    if len(pairs):
        ov = float((2 * r - np.linalg.norm(X[pairs[:, 1]] - X[pairs[:, 0]], axis=1)).max())
    depth = solid.depth(X) if exact else solid.depth_fast(X)
    wall = float(max(0.0, (r - depth).max()))
    return ov / r, wall / r


def _exact_cleanup(X, r, solid, tol):
    """Make the fill exact: move any centre less than r deep (the energy may have used the
    approximate distance field) to depth r, then drop the spheres that now overlap most until none
    overlaps by more than ``tol`` r."""
    X = solid.push_inside(X, r)
    while len(X) > 1:
        pairs = cKDTree(X).query_pairs(2 * r * (1 - tol), output_type="ndarray")
        if len(pairs) == 0:
            break
        X = np.delete(X, np.argmax(np.bincount(pairs.ravel(), minlength=len(X))), axis=0)
    return X


def _gap_candidates(X, pool, m, r):
    """The ``m`` pool points farthest from any centre (the biggest holes), mutually >= r apart."""
    dist, _ = cKDTree(X).query(pool)
    picked = []
    for k in np.argsort(-dist, kind="stable"):
        if len(picked) == m:
            break
        if all(np.linalg.norm(pool[k] - p) >= r for p in picked):
            picked.append(pool[k])
    return np.asarray(picked)


def dense_fill(solid, r, rng, tol=1e-4, batch=8, retries=3):
    """Dense random packing of disjoint spheres of radius ``r`` wholly inside ``solid``.

    Random sequential addition alone saturates far below a poured-and-settled fill (about 0.25 of
    the seed's volume here, against 0.5+), so we then grow the packing: put
    ``batch`` new spheres into the largest holes, minimise the overlap energy, keep the result if it is
    overlap-free (to ``tol`` r), otherwise halve the batch; stop when even single insertions fail
    ``retries`` times. Returns (centres, stats)."""
    X = _rsa(None, _allowed_points(solid, r, 20000, rng), 2 * r)
    n_rsa = len(X)
    fails = 0
    while batch >= 1:
        pool = _allowed_points(solid, r, 4000, rng)
        Y = _relax(np.vstack([X, _gap_candidates(X, pool, batch, r)]), r, solid)
        ov, wall = _violation(Y, r, solid)
        if ov < tol and wall < tol:
            X, fails = Y, 0
            continue
        if batch > 1:
            batch //= 2
        else:
            fails += 1
            if fails >= retries:
                break
    n_relaxed = len(X)
    X = _exact_cleanup(X, r, solid, tol)
    ov, wall = _violation(X, r, solid, exact=True)
    return X, {"n_rsa": n_rsa, "n_dropped_in_cleanup": n_relaxed - len(X), "max_overlap_rel": ov,
               "max_wall_penetration_rel": wall}


def paper_fill(mesh, fill_radius=0.3e-3, seed=1, density=DEFAULT_DENSITY, name="paper", source=None,
               fidelity=True):
    """Paper 1's clump: a dense fill of disjoint spheres of radius ``fill_radius`` [m] wholly inside
    the mesh, then every radius doubled about its centre. Returns a template dict; its settings
    report the sphere count, the fill's packing fraction and the union volume of the doubled
    spheres (the fidelity block has the full comparison)."""
    fill_radius = require_range("fill_radius", fill_radius, lo=0.0, lo_open=True, hi=0.1)
    seed = _check_seed(seed)
    props, pm, solid = _prepare(mesh, density)
    rng = np.random.default_rng(seed)
    centres, stats = dense_fill(solid, fill_radius, rng)
    spheres = np.column_stack([centres, np.full(len(centres), 2.0 * fill_radius)])
    n = len(spheres)
    settings = {
        "description": "particle-factory style fill of disjoint spheres wholly inside the mesh, "
                       "then radii doubled (paper 1)",
        "fill_radius_m": fill_radius,
        "radius_factor": 2.0,
        "sphere_radius_m": 2.0 * fill_radius,
        "seed": seed,
        "algorithm": "random sequential addition, then insertion into the largest holes with "
                     "soft-sphere energy minimisation (L-BFGS) until no sphere can be added",
        "n_spheres": n,
        "n_spheres_rsa": stats["n_rsa"],
        "n_dropped_in_cleanup": stats["n_dropped_in_cleanup"],
        "fill_packing_fraction": n * (4.0 / 3.0) * math.pi * fill_radius ** 3 / props["volume_m3"],
        "fill_max_overlap_rel": stats["max_overlap_rel"],
        "fill_max_wall_penetration_rel": stats["max_wall_penetration_rel"],
    }
    tpl = _finish(name, "paper", settings, props, pm, spheres, source, density, fidelity, seed)
    if tpl["fidelity"] is not None:
        settings["union_volume_m3"] = tpl["fidelity"]["union_volume_m3"]
    return tpl


# --------------------------------------------------------------------------------------------
# fit: N spheres optimised against the mesh
# --------------------------------------------------------------------------------------------
FIT_DEFAULTS = {
    "n_points": 12000,       # volume sample points (see _fit_samples)
    "margin": 0.15,          # the sampled box is the bounding box grown by this x largest dimension
    "band": 0.1,             # points this close to the surface (x largest dimension) all kept ...
    "far_keep": 0.25,        # ... farther ones with this probability
    # Continuation: the union's soft membership sigmoid((r - |p - c|) / tau) is sharpened stage by
    # stage (tau relative to the largest dimension), each stage on more of the sample points.
    "tau": (0.05, 0.02, 0.008, 0.004),
    "stage_points": (0.25, 0.5, 1.0, 1.0),
    "maxiter": (300, 300, 200, 200),
    "beta": 4.0,             # sharpness of the soft maximum over spheres (log-sum-exp)
    # Weight of the squared support-plane mismatch (6 bbox faces), per stage: off while the spheres
    # find the bulk of the seed (a strong pull to the box's faces first traps small N in poor
    # minima), then on. Scaled by min(1, (N / bbox_full_n)^2): a few spheres cannot reach a sharp
    # seed's tips without bloating the volume, so for small N the box is a weak wish, from N = 8 a
    # target (met to about 2 % on the papers' seeds).
    "w_bbox": (0.0, 2.0, 20.0, 20.0),
    "bbox_full_n": 8,
    "w_volume": 5.0,         # weight of the squared relative union-volume mismatch
    # Finally scale all radii by one common factor (within +-10 %) so that the union volume, by
    # stratified Monte Carlo, equals the mesh volume: the sampled objective leaves a bias of a few %.
    "match_volume": True,
    "w_centre": 100.0,       # weight of the squared depth of sphere centres outside the mesh
    # Each sphere should overlap its nearest neighbour by at least `link` (x largest dimension), so
    # the clump is one piece: the bbox term otherwise parks lone small spheres in the sharp tips.
    "w_link": 20.0,
    "link": 0.02,
    # Radius bounds relative to the largest dimension. The floor matters: without it the bbox term
    # is "won" by specks parked on the box's faces, and a speck would also cut YADE's critical time
    # step (which scales with the smallest radius).
    "r_min": 0.04,
    "r_max": 0.6,
}


class _FitProblem:
    """Loss = -soft IoU(union, mesh) + w_volume (dV/V)^2 + w_bbox sum_6 (support mismatch)^2
    + w_link sum_i (gap to nearest sphere + link)_+^2 + w_centre sum_i (centre outside depth)^2,
    in coordinates scaled by the largest bounding dimension L, with its analytic gradient. Points
    carry volume weights, so sums over them are volume integrals."""

    def __init__(self, points, inside, weights, support, v_mesh, cfg, solid, scale):
        self.P, self.m, self.w = points, inside, weights
        self.support, self.v_mesh, self.cfg = support, v_mesh, cfg
        self.solid, self.scale = solid, scale
        self.tau, self.w_bbox = cfg["tau"][0], cfg["w_bbox"][0]

    def loss(self, x):
        cfg, P, m, w = self.cfg, self.P, self.m, self.w
        X = x.reshape(-1, 4)
        c, r = X[:, :3], X[:, 3]
        d = P[:, None, :] - c[None]
        dist = np.sqrt(np.einsum("pnk,pnk->pn", d, d)) + 1e-12
        s = (r[None] - dist) / self.tau
        # u = sigmoid(soft max_i s_i): a point is in the union as much as it is in its best sphere
        # (a product-of-complements union inflates where many fuzzy spheres overlap).
        beta = cfg["beta"]
        smax = s.max(axis=1)
        e = np.exp(beta * (s - smax[:, None]))
        z = e.sum(axis=1)
        u = expit(smax + np.log(z) / beta)
        soft = e / z[:, None]
        inter = (w * m * u).sum()
        union = (w * (m + u - m * u)).sum()
        v_u = (w * u).sum()
        iou = inter / union
        dv = (v_u - self.v_mesh) / self.v_mesh
        loss = -iou + cfg["w_volume"] * dv ** 2
        dloss_du = -w * (m * union - inter * (1 - m)) / union ** 2 \
            + cfg["w_volume"] * 2 * dv / self.v_mesh * w
        ds = (dloss_du * u * (1 - u))[:, None] * soft / self.tau  # d loss / d (r_i - dist)
        g_r = ds.sum(axis=0)
        g_c = np.einsum("pn,pnk->nk", ds, d / dist[:, :, None])
        # bounding box: soft-max support of the union on each of the 6 faces vs the mesh's
        ext = np.concatenate([c + r[:, None], r[:, None] - c], axis=1)  # N x 6: +x,+y,+z,-x,-y,-z
        bt = 0.01
        top = ext.max(axis=0)
        ee = np.exp((ext - top) / bt)
        h = top + bt * np.log(ee.sum(axis=0))
        res = h - self.support
        loss += self.w_bbox * float((res ** 2).sum())
        dh = 2 * self.w_bbox * res * ee / ee.sum(axis=0)
        g_c += dh[:, :3] - dh[:, 3:]
        g_r += dh.sum(axis=1)
        # every sphere overlaps its nearest neighbour (one-piece clump)
        if len(r) > 1 and cfg["w_link"] > 0:
            diff = c[:, None, :] - c[None, :, :]
            dist_c = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff) + 1e-18)  # > 0 if centres coincide
            gap = dist_c - r[:, None] - r[None, :]
            np.fill_diagonal(gap, np.inf)
            j = np.argmin(gap, axis=1)
            i = np.arange(len(r))
            short = np.maximum(gap[i, j] + cfg["link"], 0.0)
            loss += cfg["w_link"] * float((short ** 2).sum())
            k = 2 * cfg["w_link"] * short
            u = diff[i, j] / dist_c[i, j][:, None]  # d gap / d c_i
            np.add.at(g_c, i, k[:, None] * u)
            np.add.at(g_c, j, -k[:, None] * u)
            np.add.at(g_r, i, -k)
            np.add.at(g_r, j, -k)
        # centres stay inside the mesh, so no sphere floats free of the seed
        e_c, g_cc = self.solid.wall_penalty(c * self.scale, 0.0)
        loss += cfg["w_centre"] * e_c / self.scale ** 2
        g_c += cfg["w_centre"] * g_cc / self.scale
        return float(loss), np.concatenate([g_c, g_r[:, None]], axis=1).ravel()


def _fit_samples(solid, lo, hi, cfg, rng):
    """Volume-weighted sample points in the bounding box grown by ``margin``.

    What decides the IoU is where the union's surface sits, so points within ``band`` of the mesh
    surface are all kept and farther ones only with probability ``far_keep``; each point's weight is
    (box volume / points drawn) / its keep probability, so weighted sums stay unbiased volume
    integrals. Returns (points shuffled, inside flags, weights, box)."""
    L = float((hi - lo).max())
    margin = cfg["margin"] * L
    blo, bhi = lo - margin, hi + margin
    v_box = float(np.prod(bhi - blo))
    band, q_far = cfg["band"] * L, cfg["far_keep"]
    # expected kept fraction, from a pilot sample, to draw about n_points in one go
    pilot = rng.uniform(blo, bhi, size=(2000, 3))
    near = np.abs(solid.depth_fast(pilot)) < band
    n_raw = int(cfg["n_points"] / (near.mean() + q_far * (1 - near.mean())))
    q = rng.uniform(blo, bhi, size=(n_raw, 3))
    d = solid.depth_fast(q)
    p_keep = np.where(np.abs(d) < band, 1.0, q_far)
    kept = rng.random(n_raw) < p_keep
    q, d, p_keep = q[kept], d[kept], p_keep[kept]
    inside = d > 0 if solid.planes else solid.contains(q)  # exact near the surface
    w = v_box / n_raw / p_keep
    return q, inside.astype(float), w, (blo, bhi)


def _subset(P, m, w, frac):
    """The first ``frac`` of the (already random-order) points, weights rescaled to keep integrals."""
    k = max(int(len(P) * frac), 1)
    return P[:k], m[:k], w[:k] * (len(P) / k)


def _initial_spheres(solid, p_in, n, seed, scale):
    """k-means of the interior points gives N well-spread centres; each starts as the largest sphere
    that fits at its centre (so the optimiser grows spheres outward rather than shrinking them)."""
    if n == 1:
        cent = p_in.mean(axis=0, keepdims=True)
    else:
        cent, _ = kmeans2(p_in / scale, n, seed=seed, minit="++", iter=20)
        cent = cent * scale
    rad = np.maximum(solid.depth(cent), 0.02 * scale)
    return np.column_stack([cent, rad])


def _match_volume(spheres, v_target, seed, iterations=4):
    """Scale every radius by a common factor s (clipped to [0.9, 1.1]) so the union volume equals
    ``v_target``. Fixed-point iteration on s <- s (v_target / V(s))^(1/3), with the same random
    numbers for every V(s) so the estimate varies smoothly with s."""
    from seeddem.geometry.report import union_volume
    s = 1.0
    for _ in range(iterations):
        trial = spheres * [1, 1, 1, s]
        v = union_volume(trial, np.random.default_rng(seed + 104729))
        s = float(np.clip(s * (v_target / v) ** (1.0 / 3.0), 0.9, 1.1))
    return spheres * [1, 1, 1, s], s


def fit_spheres(mesh, n_spheres, seed=0, density=DEFAULT_DENSITY, name=None, source=None,
                fidelity=True, **overrides):
    """N spheres (1 <= N <= 50) whose union reproduces the mesh: maximise the volume IoU with the
    mesh while matching its bounding box and volume (see ``_FitProblem``). ``overrides`` change
    ``FIT_DEFAULTS``. Returns a template dict in the principal frame."""
    if isinstance(n_spheres, bool) or not isinstance(n_spheres, (int, np.integer)) \
            or not 1 <= n_spheres <= MAX_SPHERES:
        raise InputError("n_spheres", f"must be an integer in [1, {MAX_SPHERES}], got {n_spheres!r}")
    n_spheres = int(n_spheres)
    seed = _check_seed(seed)
    unknown = set(overrides) - set(FIT_DEFAULTS)
    if unknown:
        raise InputError(sorted(unknown)[0], f"not a fit setting; allowed: {sorted(FIT_DEFAULTS)}")
    cfg = {**FIT_DEFAULTS, **overrides}
    props, pm, solid = _prepare(mesh, density)
    rng = np.random.default_rng(seed)
    lo, hi = pm.bounds
    L = float((hi - lo).max())
    P_all, m_all, w_all, (blo, bhi) = _fit_samples(solid, lo, hi, cfg, rng)
    P_all, w_all = P_all / L, w_all / L ** 3
    p_init = solid.sample_inside(4000, rng)
    bounds = [b for _ in range(n_spheres)
              for b in list(zip(blo / L, bhi / L)) + [(cfg["r_min"], cfg["r_max"])]]
    lo_b, hi_b = np.array(bounds).T
    support = np.r_[hi, -lo] / L
    bbox_scale = min(1.0, (n_spheres / cfg["bbox_full_n"]) ** 2)
    history = []

    def stage(x, k):
        P, m, w = _subset(P_all, m_all, w_all, cfg["stage_points"][k])
        prob = _FitProblem(P, m, w, support, props["volume_m3"] / L ** 3, cfg, solid, L)
        prob.tau, prob.w_bbox = cfg["tau"][k], cfg["w_bbox"][k] * bbox_scale
        res = minimize(prob.loss, x, jac=True, method="L-BFGS-B", bounds=bounds,
                       options={"maxiter": cfg["maxiter"][k]})
        return res, len(P)

    x = np.clip(_initial_spheres(solid, p_init, n_spheres, seed, L).ravel() / L, lo_b, hi_b)
    for k in range(len(cfg["tau"])):
        res, npts = stage(x, k)
        x = res.x
        # a continuation stage may stop at its iteration cap by design; recorded, and the template's fit is
        # judged by the IoU computed afterwards, not by the optimiser's own verdict
        history.append({"tau_rel": cfg["tau"][k], "points": npts, "iterations": int(res.nit),
                        "loss": float(res.fun), "converged": bool(res.success), "message": str(res.message)})
    spheres = x.reshape(-1, 4) * L
    spheres = spheres[np.argsort(-spheres[:, 3], kind="stable")]  # largest first, for readability
    radius_scale = 1.0
    if cfg["match_volume"]:
        spheres, radius_scale = _match_volume(spheres, props["volume_m3"], seed)
    settings = {
        "description": "N spheres optimised to maximise the volume IoU with the mesh, with "
                       "penalties on volume, bounding box, detached spheres and centres outside the "
                       "mesh; radii finally scaled to match the mesh volume",
        "n_spheres": n_spheres,
        "seed": seed,
        "optimiser": "scipy L-BFGS-B, soft-IoU continuation",
        "init": "k-means of interior points, inscribed radii",
        **{k: (list(v) if isinstance(v, tuple) else v) for k, v in cfg.items()},
        "stages": history,
        "radius_scale_applied": radius_scale,
    }
    name = name or f"fit{n_spheres}"
    return _finish(name, "fit", settings, props, pm, spheres, source, density, fidelity, seed)


# --------------------------------------------------------------------------------------------
# loading
# --------------------------------------------------------------------------------------------
def validate_template(t, where="template"):
    """Check a template dict has every required field and sane spheres; raise InputError."""
    if not isinstance(t, dict):
        raise InputError("template", f"must be a JSON object, in {where}")
    for k in REQUIRED_TEMPLATE_FIELDS:
        if k not in t:
            raise InputError(k, f"missing field in template {where}")
    if t["schema"] != SCHEMA:
        raise InputError("schema", f"must be {SCHEMA!r}, got {t['schema']!r} in {where}")
    if not isinstance(t["mesh"], dict):
        raise InputError("mesh", f"must be an object, in {where}")
    for k in REQUIRED_MESH_FIELDS:
        if k not in t["mesh"]:
            raise InputError(f"mesh.{k}", f"missing field in template {where}")
    try:
        sph = np.asarray(t["spheres"], dtype=float)
    except (TypeError, ValueError):
        sph = np.zeros((0, 0))
    if sph.ndim != 2 or sph.shape[1] != 4 or len(sph) < 1:
        raise InputError("spheres", f"must be a list of at least one [x, y, z, r] in metres, in {where}")
    if not np.all(np.isfinite(sph)) or np.any(sph[:, 3] <= 0):
        raise InputError("spheres", f"radii must be > 0 and all values finite, in {where}")
    for k in ("density_kg_m3",):
        v = t[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
            raise InputError(k, f"must be a number > 0, got {v!r} in {where}")
    v = t["mesh"]["volume_m3"]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
        raise InputError("mesh.volume_m3", f"must be a number > 0, got {v!r} in {where}")
    return t


def load_template(path):
    """Read a clump template JSON file and validate it (``validate_template``)."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise InputError("template", f"cannot read {path} ({e.strerror})") from None
    try:
        t = json.loads(text)
    except ValueError as e:
        raise InputError("template", f"{path} is not valid JSON ({e})") from None
    return validate_template(t, str(path))
