"""Shape fidelity of a clump template against its mesh: numbers, pictures, and the fidelity table.

All comparisons are in the template frame (the mesh's principal frame). Monte Carlo estimates carry
their standard errors; surface deviations are computed on surface samples and carry their sampling
spacing (their resolution).
"""
import csv
import io
import math

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from seeddem.io import atomic_savefig
from seeddem.geometry.meshes import Solid, surface_points

MC_POINTS = 200_000        # points for the union volume / inertia / IoU estimates (all spheres)
SURFACE_POINTS = 20_000    # samples on the mesh surface, and on the union surface


# --------------------------------------------------------------------------------------------
# sampling
# --------------------------------------------------------------------------------------------
def _ball_points(n, rng):
    """n points uniform in the unit ball."""
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1)[:, None]
    return v * rng.random(n)[:, None] ** (1.0 / 3.0)


def _sphere_dirs(n, rng):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1)[:, None]


def _inside_any(points, spheres):
    """Boolean: is each point strictly inside at least one of ``spheres``?"""
    out = np.zeros(len(points), bool)
    for x, y, z, r in spheres:
        d = points - (x, y, z)
        out |= np.einsum("ij,ij->i", d, d) < r * r
    return out


def _neighbours(spheres):
    """For each sphere, the indices of the spheres it intersects."""
    c, r = spheres[:, :3], spheres[:, 3]
    pairs = cKDTree(c).query_pairs(2 * r.max(), output_type="ndarray")
    nb = [[] for _ in range(len(spheres))]
    for i, j in pairs:
        if np.linalg.norm(c[i] - c[j]) < r[i] + r[j]:
            nb[i].append(j)
            nb[j].append(i)
    return nb


def _pieces(spheres):
    """Number of connected pieces of the union (spheres linked when they overlap)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    nb = _neighbours(spheres)
    rows = [i for i, js in enumerate(nb) for _ in js]
    cols = [j for js in nb for j in js]
    n = len(spheres)
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    return int(connected_components(graph, directed=False)[0])


def union_samples(spheres, n_total, rng):
    """Stratified Monte Carlo of the union of spheres: sphere i gets n_i points uniform in it
    (n_i ~ its volume); a point counts for sphere i only if it lies in none of spheres 0..i-1, so every
    point of the union is counted exactly once. Returns (points, weights): weight V_i / n_i on counted
    points; sums of weights are union integrals. This is far more precise than sampling a box."""
    r = spheres[:, 3]
    vol = 4.0 / 3.0 * math.pi * r ** 3
    n_i = np.maximum((n_total * vol / vol.sum()).astype(int), 200)
    nb = _neighbours(spheres)
    pts, wts, strata = [], [], []
    for i, (x, y, z, ri) in enumerate(spheres):
        p = (x, y, z) + ri * _ball_points(n_i[i], rng)
        earlier = [j for j in nb[i] if j < i]
        keep = ~_inside_any(p, spheres[earlier]) if earlier else np.ones(len(p), bool)
        pts.append(p[keep])
        wts.append(np.full(keep.sum(), vol[i] / n_i[i]))
        strata.append((vol[i], n_i[i], keep))
    return np.concatenate(pts), np.concatenate(wts), strata


def union_volume(spheres, rng, n_total=100_000):
    """Union volume of ``spheres`` (stratified Monte Carlo, see ``union_samples``)."""
    _, _, strata = union_samples(np.asarray(spheres, float), n_total, rng)
    return _stratified_estimate(strata, [k for _, _, k in strata])[0]


def _stratified_estimate(strata, flags):
    """Sum over strata of V_i * mean(flag), and its standard error, where ``flags`` lists, per
    stratum, the indicator of each of its n_i raw points."""
    est, var = 0.0, 0.0
    for (v, n, _), f in zip(strata, flags):
        p = f.mean()
        est += v * p
        var += v * v * p * (1 - p) / n
    return est, math.sqrt(var)


# --------------------------------------------------------------------------------------------
# the fidelity numbers
# --------------------------------------------------------------------------------------------
def _inertia(points, weights, density):
    """Mass, centroid and inertia tensor about the centroid of a weighted point cloud."""
    mass = density * weights.sum()
    com = (weights[:, None] * points).sum(axis=0) / weights.sum()
    d = points - com
    w = density * weights
    sq = (w * np.einsum("ij,ij->i", d, d)).sum()
    J = sq * np.eye(3) - np.einsum("i,ij,ik->jk", w, d, d)
    return mass, com, J


def _union_surface(spheres, n_total, rng):
    """About ``n_total`` points on the boundary of the union, with its area: points on each sphere's
    surface that are inside no other sphere. A pilot pass measures how much of each sphere's surface
    is exposed, so the points spread evenly over the exposed area (a deeply buried sphere gets few)."""
    r = spheres[:, 3]
    nb = _neighbours(spheres)
    exposed = np.ones(len(spheres))
    for i, (x, y, z, ri) in enumerate(spheres):
        if nb[i]:
            p = (x, y, z) + ri * _sphere_dirs(256, rng)
            exposed[i] = max(np.mean(~_inside_any(p, spheres[nb[i]])), 1.0 / 256)
    a = r ** 2 * exposed
    n_i = np.maximum((n_total * a / a.sum() / exposed).astype(int), 16)
    out, area = [], 0.0
    for i, (x, y, z, ri) in enumerate(spheres):
        p = (x, y, z) + ri * _sphere_dirs(n_i[i], rng)
        if nb[i]:
            p = p[~_inside_any(p, spheres[nb[i]])]
        out.append(p)
        area += 4.0 * math.pi * ri ** 2 * len(p) / n_i[i]
    return np.concatenate(out), area


def _signed_union_distance(points, spheres):
    """min_i (|p - c_i| - r_i): the exact distance to the union for points outside it (> 0)."""
    best = np.full(len(points), np.inf)
    for x, y, z, r in spheres:
        best = np.minimum(best, np.linalg.norm(points - (x, y, z), axis=1) - r)
    return best


def _inside_boundary_distance(points, spheres, p_union):
    """Distance from points inside the union to its boundary, as the smallest of two kinds of
    boundary points: the nearest union-surface sample, and each sphere's radial projection of the
    point where that projection is exposed (inside no other sphere). Both are real boundary points,
    so the result is an upper bound, exact when the nearest boundary point is a radial projection
    (it misses only the seams where spheres meet, to within the sample spacing)."""
    best, _ = cKDTree(p_union).query(points)
    nb = _neighbours(spheres)
    for i, (x, y, z, r) in enumerate(spheres):
        v = points - (x, y, z)
        dist = np.linalg.norm(v, axis=1)
        cand = np.abs(r - dist)
        test = np.flatnonzero((cand < best) & (dist > 0))
        if len(test) == 0:
            continue
        q = (x, y, z) + v[test] * (r / dist[test])[:, None]
        exposed = ~_inside_any(q, spheres[nb[i]]) if nb[i] else np.ones(len(test), bool)
        best[test[exposed]] = cand[test[exposed]]
    return best


def surface_deviation(mesh, spheres, rng, n=SURFACE_POINTS, solid=None):
    """Distances mesh surface -> union surface and union surface -> mesh surface [m].

    mesh -> union: exact (min_i |p - c_i| - r_i) for mesh samples outside the union; for samples
    inside it, see ``_inside_boundary_distance`` (exact or within the sample spacing).
    union -> mesh: exact point-to-triangle distances from the union-surface samples."""
    p_mesh = surface_points(mesh, n, rng)
    p_union, area_union = _union_surface(spheres, n, rng)
    s = _signed_union_distance(p_mesh, spheres)
    d_mesh = np.abs(s)
    inside = s < 0
    if inside.any():
        d_mesh[inside] = _inside_boundary_distance(p_mesh[inside], spheres, p_union)
    _, d_union, _ = (solid or Solid(mesh)).closest(p_union)
    # resolution of the sampled distances: mean spacing of the union-surface samples
    spacing = math.sqrt(area_union / max(len(p_union), 1))
    return {
        "mesh_to_clump_mean_m": float(d_mesh.mean()),
        "mesh_to_clump_max_m": float(d_mesh.max()),
        "clump_to_mesh_mean_m": float(np.mean(d_union)),
        "clump_to_mesh_max_m": float(np.max(d_union)),
        "hausdorff_m": float(max(d_mesh.max(), np.max(d_union))),
        "union_surface_area_m2": float(area_union),
        "mesh_surface_area_m2": float(mesh.area),
        "sample_spacing_m": spacing,
        "n_samples": [int(len(p_mesh)), int(len(p_union))],
    }


def compute_fidelity(mesh, spheres, density, seed=0, n_mc=MC_POINTS, n_surface=SURFACE_POINTS):
    """Fidelity block of a template: ``mesh`` and ``spheres`` ([x, y, z, r] rows) in the template
    frame (mesh principal axes, origin at its centroid), SI units."""
    spheres = np.asarray(spheres, float)
    rng = np.random.default_rng(seed + 7919)  # independent of the packing's own random stream
    solid = Solid(mesh)
    v_mesh = float(mesh.volume)

    pts, wts, strata = union_samples(spheres, n_mc, rng)
    keep_flags = [k for _, _, k in strata]
    v_union, se_union = _stratified_estimate(strata, keep_flags)
    in_mesh = solid.contains(pts)
    # the same raw points, flagged "counted and inside the mesh"
    flags, start = [], 0
    for _, _, k in strata:
        f = k.copy()
        f[k] = in_mesh[start:start + k.sum()]
        start += k.sum()
        flags.append(f)
    v_inter, se_inter = _stratified_estimate(strata, flags)
    denom = v_union + v_mesh - v_inter
    iou = v_inter / denom
    # delta method, ignoring the (positive) covariance of the two estimates: a conservative error
    se_iou = math.hypot((v_union + v_mesh) / denom ** 2 * se_inter, v_inter / denom ** 2 * se_union)

    lo = (spheres[:, :3] - spheres[:, 3:]).min(axis=0)
    hi = (spheres[:, :3] + spheres[:, 3:]).max(axis=0)
    bbox_u = hi - lo
    m_lo, m_hi = mesh.bounds
    bbox_m = m_hi - m_lo

    mp = trimesh.triangles.mass_properties(mesh.triangles, density=density)
    J_mesh = np.asarray(mp["inertia"], float)
    mom_mesh = np.linalg.eigvalsh(J_mesh)
    mass_u, com_u, J_u = _inertia(pts, wts, density)
    mom_u, axes_u = np.linalg.eigh(J_u)
    # YADE puts a clump's frame on the principal axes of its sphere union and uses the diagonal of the
    # mesh tensor in that frame: how much of the mesh tensor is off-diagonal there?
    J_in_clump = axes_u.T @ J_mesh @ axes_u
    offdiag = J_in_clump - np.diag(np.diag(J_in_clump))

    dev = surface_deviation(mesh, spheres, rng, n_surface, solid)
    return {
        "n_spheres": int(len(spheres)),
        # for YADE: the time step scales with the smallest sphere; a clump may be several pieces
        "min_radius_m": float(spheres[:, 3].min()),
        "max_radius_m": float(spheres[:, 3].max()),
        "connected_pieces": _pieces(spheres),
        "union_volume_m3": v_union,
        "union_volume_se_m3": se_union,
        "mesh_volume_m3": v_mesh,
        "volume_ratio": v_union / v_mesh,
        "intersection_volume_m3": v_inter,
        "iou": iou,
        "iou_se": se_iou,
        "bbox_m": bbox_u.tolist(),
        "mesh_bbox_m": bbox_m.tolist(),
        "bbox_ratio": (bbox_u / bbox_m).tolist(),
        "union_mass_kg": mass_u,
        "union_centroid_offset_m": float(np.linalg.norm(com_u)),
        "union_principal_moments_kg_m2": mom_u.tolist(),
        "mesh_principal_moments_kg_m2": mom_mesh.tolist(),
        "inertia_ratio": (mom_u / mom_mesh).tolist(),
        "mesh_inertia_offdiag_in_clump_frame_rel": float(np.abs(offdiag).max() / mom_mesh.min()),
        "surface_deviation": dev,
        "monte_carlo": {"points": int(sum(n for _, n, _ in strata)), "seed": int(seed + 7919),
                        "method": "stratified per sphere (union counted once)"},
        "density_kg_m3": float(density),
    }


# --------------------------------------------------------------------------------------------
# pictures
# --------------------------------------------------------------------------------------------
VIEWS = ((0, 1), (0, 2), (1, 2))  # x-y, x-z, y-z projections
AXIS = "xyz"


def draw_template(mesh, template, path):
    """PNG: the mesh (top row) and the clump (bottom row) in the x-y, x-z and y-z projections of the
    template frame, in mm; the clump's spheres are drawn as their projected circles, over the mesh's
    projected edges for reference."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PatchCollection, PolyCollection
    from matplotlib.patches import Circle

    sph = np.asarray(template["spheres"], float) * 1e3
    tri = mesh.triangles * 1e3
    lo = np.minimum(mesh.bounds[0] * 1e3, (sph[:, :3] - sph[:, 3:]).min(axis=0))
    hi = np.maximum(mesh.bounds[1] * 1e3, (sph[:, :3] + sph[:, 3:]).max(axis=0))
    pad = 0.05 * (hi - lo).max()
    fig, axes = plt.subplots(2, 3, figsize=(12, 8))
    for col, (i, j) in enumerate(VIEWS):
        for row in (0, 1):
            ax = axes[row, col]
            polys = tri[:, :, [i, j]]
            if row == 0:
                ax.add_collection(PolyCollection(polys, facecolors="tan", edgecolors="saddlebrown",
                                                 alpha=0.35, linewidths=0.6))
                ax.set_title(f"mesh, {AXIS[i]}-{AXIS[j]}")
            else:
                ax.add_collection(PolyCollection(polys, facecolors="none", edgecolors="0.5",
                                                 linewidths=0.5, linestyles="dashed"))
                circles = [Circle((s[i], s[j]), s[3]) for s in sph]
                ax.add_collection(PatchCollection(circles, facecolor="tab:blue", edgecolor="navy",
                                                  alpha=0.25, linewidth=0.5))
                ax.set_title(f"clump ({len(sph)} spheres), {AXIS[i]}-{AXIS[j]}")
            ax.set_xlim(lo[i] - pad, hi[i] + pad)
            ax.set_ylim(lo[j] - pad, hi[j] + pad)
            ax.set_aspect("equal")
            ax.set_xlabel(f"{AXIS[i]} [mm]")
            ax.set_ylabel(f"{AXIS[j]} [mm]")
            ax.grid(alpha=0.3)
    f = template.get("fidelity") or {}
    title = f"{template['name']} ({template['method']})"
    if f:
        title += (f": union volume / mesh = {f['volume_ratio']:.3f}, IoU = {f['iou']:.3f}, "
                  f"Hausdorff = {f['surface_deviation']['hausdorff_m'] * 1e3:.2f} mm")
    fig.suptitle(title + "\ntemplate frame: mesh principal axes (x = smallest moment), origin at "
                         "the mesh centroid")
    fig.tight_layout()
    try:
        atomic_savefig(fig, path, dpi=90)
    finally:
        plt.close(fig)
    return path


# --------------------------------------------------------------------------------------------
# the fidelity table
# --------------------------------------------------------------------------------------------
TABLE_COLUMNS = (
    "seed", "template", "method", "n_spheres",
    "union_volume_ratio", "union_volume_ratio_se",
    "bbox_ratio_x", "bbox_ratio_y", "bbox_ratio_z",
    "inertia_ratio_1", "inertia_ratio_2", "inertia_ratio_3",
    "dev_mesh_to_clump_mean_mm", "dev_mesh_to_clump_max_mm",
    "dev_clump_to_mesh_mean_mm", "dev_clump_to_mesh_max_mm", "dev_sample_spacing_mm",
    "iou", "iou_se", "centroid_offset_mm",
)


def fidelity_row(seed_name, template):
    f = template["fidelity"]
    d = f["surface_deviation"]
    v_mesh = f["mesh_volume_m3"]
    return {
        "seed": seed_name,
        "template": template["name"],
        "method": template["method"],
        "n_spheres": f["n_spheres"],
        "union_volume_ratio": f["volume_ratio"],
        "union_volume_ratio_se": f["union_volume_se_m3"] / v_mesh,
        "bbox_ratio_x": f["bbox_ratio"][0],
        "bbox_ratio_y": f["bbox_ratio"][1],
        "bbox_ratio_z": f["bbox_ratio"][2],
        "inertia_ratio_1": f["inertia_ratio"][0],
        "inertia_ratio_2": f["inertia_ratio"][1],
        "inertia_ratio_3": f["inertia_ratio"][2],
        "dev_mesh_to_clump_mean_mm": d["mesh_to_clump_mean_m"] * 1e3,
        "dev_mesh_to_clump_max_mm": d["mesh_to_clump_max_m"] * 1e3,
        "dev_clump_to_mesh_mean_mm": d["clump_to_mesh_mean_m"] * 1e3,
        "dev_clump_to_mesh_max_mm": d["clump_to_mesh_max_m"] * 1e3,
        "dev_sample_spacing_mm": d["sample_spacing_m"] * 1e3,
        "iou": f["iou"],
        "iou_se": f["iou_se"],
        "centroid_offset_mm": f["union_centroid_offset_m"] * 1e3,
    }


def table_csv(rows):
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=TABLE_COLUMNS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


def _md_table(rows):
    head = ("| template | N | union vol / mesh | bbox ratio x, y, z | inertia ratio I1, I2, I3 | "
            "mean dev mm (mesh→clump / clump→mesh) | max dev mm (mesh→clump / clump→mesh) | IoU |")
    lines = [head, "|" + "---|" * 8]
    for r in rows:
        lines.append(
            f"| {r['template']} | {r['n_spheres']} "
            f"| {r['union_volume_ratio']:.3f} ± {r['union_volume_ratio_se']:.3f} "
            f"| {r['bbox_ratio_x']:.3f}, {r['bbox_ratio_y']:.3f}, {r['bbox_ratio_z']:.3f} "
            f"| {r['inertia_ratio_1']:.3f}, {r['inertia_ratio_2']:.3f}, {r['inertia_ratio_3']:.3f} "
            f"| {r['dev_mesh_to_clump_mean_mm']:.3f} / {r['dev_clump_to_mesh_mean_mm']:.3f} "
            f"| {r['dev_mesh_to_clump_max_mm']:.3f} / {r['dev_clump_to_mesh_max_mm']:.3f} "
            f"| {r['iou']:.3f} ± {r['iou_se']:.3f} |")
    return "\n".join(lines)


def table_markdown(groups, notes=""):
    """``groups``: list of (heading, rows)."""
    parts = ["# Clump shape fidelity", "",
             "Generated by `python -m seeddem.geometry.cli build`; do not edit by hand.", "",
             "All comparisons in the template frame (mesh principal axes, x = smallest moment, origin "
             "at the mesh centroid). Ratios are clump / mesh. Union volume and IoU: stratified Monte "
             "Carlo, ± one standard error (IoU's is conservative). Inertia ratios: principal moments "
             "of the sphere union at the mesh's density, sorted, over the mesh's (YADE sets each "
             "clump's mass and inertia from the mesh, so these describe shape only). Surface "
             "deviation: distances between samples of the mesh surface and of the union surface, "
             "both ways; resolution about the sample spacing in fidelity.csv.", ""]
    if notes:
        parts += [notes, ""]
    for heading, rows in groups:
        parts += [f"## {heading}", "", _md_table(rows), ""]
    return "\n".join(parts)
