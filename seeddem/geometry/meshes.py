"""Seed meshes: the two papers' bipyramid seeds, user STL files, and their mass properties.

Everything here is SI (metres, kg); STL files on disk are in millimetres, because that is what CAD
users expect (``units`` converts on load, ``save_stl_mm`` on write).

Sources of the seed dimensions:

* paper 1 -- Sun et al., "Construction of a discrete element model of buckwheat seeds": a triangular
  bipyramid, equilateral joint face of side L1 = 5.50 mm, apex heights h1 = 4.22 mm and h2 = 1.31 mm
  over the triangle's centroid (mean of 10 measured seeds).
* paper 2 -- "Design and performance analysis of a seed metering device for a buckwheat seeder",
  Table 1: mean length x width x height 6.35 x 4.12 x 3.90 mm, equivalent diameter 4.67 mm,
  sphericity 74 %, density 1083 kg/m3.
"""
import math
from pathlib import Path

import numpy as np
import trimesh

from seeddem.errors import InputError, require_range
from seeddem.io import atomic_write_bytes

MM = 1e-3
DEFAULT_DENSITY = 1083.0  # kg/m3, paper 2 Table 1

PAPER1_L1 = 5.50 * MM
PAPER1_H1 = 4.22 * MM
PAPER1_H2 = 1.31 * MM
PAPER2_DIMS = (6.35 * MM, 4.12 * MM, 3.90 * MM)  # length, width, height

UNITS = {"mm": 1e-3, "m": 1.0}

# Relative tolerance below which two principal moments count as equal (degenerate axes).
_DEGENERATE_RTOL = 1e-6


# --------------------------------------------------------------------------------------------
# construction
# --------------------------------------------------------------------------------------------
def _bipyramid(base_xy, h_up, h_down):
    """Bipyramid on the triangle ``base_xy`` (3 x 2, in the z = 0 plane, centroid at the origin),
    apexes at (0, 0, +h_up) and (0, 0, -h_down)."""
    b = np.asarray(base_xy, float)
    verts = np.array([[b[0, 0], b[0, 1], 0.0],
                      [b[1, 0], b[1, 1], 0.0],
                      [b[2, 0], b[2, 1], 0.0],
                      [0.0, 0.0, h_up],
                      [0.0, 0.0, -h_down]])
    # Base vertices are counter-clockwise seen from +z, so these windings point outwards.
    faces = np.array([[0, 1, 3], [1, 2, 3], [2, 0, 3],
                      [1, 0, 4], [2, 1, 4], [0, 2, 4]])
    mesh = trimesh.Trimesh(verts, faces, process=True)
    if mesh.volume < 0:  # a clockwise base was passed: flip rather than fail
        mesh.invert()
    return mesh


def _check_dimension(field, value):
    return require_range(field, value, lo=0.0, lo_open=True, hi=1.0)


def paper1_bipyramid(side=PAPER1_L1, h_up=PAPER1_H1, h_down=PAPER1_H2):
    """Paper 1's seed: equilateral joint face of side ``side`` [m], apexes ``h_up`` and ``h_down`` [m]
    above and below its centroid. Volume (sqrt(3)/4) side^2 (h_up + h_down) / 3 (24.145 mm^3 for the
    paper's means). Joint face in the x-y plane, one edge parallel to x, apex axis along z."""
    side = _check_dimension("side", side)
    h_up = _check_dimension("h_up", h_up)
    h_down = _check_dimension("h_down", h_down)
    R = side / math.sqrt(3.0)  # circumradius; vertices at 270, 30, 150 deg -> edge parallel to x
    ang = np.radians([270.0, 30.0, 150.0])
    base = np.column_stack([R * np.cos(ang), R * np.sin(ang)])
    return _bipyramid(base, h_up, h_down)


def bipyramid_from_dimensions(length, width, height, apex_fraction=PAPER1_H1 / (PAPER1_H1 + PAPER1_H2)):
    """A triangular bipyramid whose bounding box is exactly ``length`` x ``width`` x ``height`` [m].

    Choice of family (why): a buckwheat achene is a three-angled nut, triangular in cross-section and
    pointed along its long axis, and paper 1 models it as a bipyramid whose apex axis is the seed's
    length. So the apex axis carries the length, and the joint face (the cross-section) is an isosceles
    triangle with base ``width`` and altitude ``height``:

    * joint face in the y-z plane: vertices (0, -w/2, -h/3), (0, +w/2, -h/3), (0, 0, 2h/3), i.e. its
      centroid at the origin; its y extent is the width and its z extent the height, exactly;
    * apexes on the x axis over that centroid (as in paper 1), at x = +apex_fraction * length and
      x = -(1 - apex_fraction) * length, so the x extent is the length, exactly.

    ``apex_fraction`` defaults to paper 1's split h1 / (h1 + h2) = 4.22 / 5.53 = 0.763 (a long pointed
    tip and a short blunt base). Every section normal to x is a scaled copy of the joint face about the
    x axis, and the shape is mirror-symmetric in y, so the principal axes are exactly x, y, z and the
    bounding box in the principal frame is the same length x width x height. Volume = L W H / 6: a
    bipyramid fills one sixth of its box (paper 2's seeds: 17.0 mm^3, less than paper 1's 24.1 mm^3).
    """
    length = _check_dimension("length", length)
    width = _check_dimension("width", width)
    height = _check_dimension("height", height)
    apex_fraction = require_range("apex_fraction", apex_fraction, lo=0.0, hi=1.0, lo_open=True, hi_open=True)
    # Build with the apex axis along z (as _bipyramid does), then rotate z -> x, x -> y, y -> z.
    base = np.array([[-width / 2, -height / 3], [width / 2, -height / 3], [0.0, 2 * height / 3]])
    mesh = _bipyramid(base, apex_fraction * length, (1 - apex_fraction) * length)
    perm = np.eye(4)
    perm[:3, :3] = [[0, 0, 1], [1, 0, 0], [0, 1, 0]]  # new x = old z, new y = old x, new z = old y
    mesh.apply_transform(perm)
    return mesh


def paper2_bipyramid():
    """Paper 2's seed: ``bipyramid_from_dimensions`` with Table 1's 6.35 x 4.12 x 3.90 mm."""
    return bipyramid_from_dimensions(*PAPER2_DIMS)


# --------------------------------------------------------------------------------------------
# files
# --------------------------------------------------------------------------------------------
def load_stl(path, units="mm"):
    """Load a closed STL surface; ``units`` ('mm' or 'm') is what the file's numbers mean.
    Returns a trimesh in metres. Raises InputError for a missing/unreadable file, a bad unit, or a
    mesh that does not enclose a volume (not watertight)."""
    if units not in UNITS:
        raise InputError("units", f"must be one of {sorted(UNITS)}, got {units!r}")
    path = Path(path)
    if not path.is_file():
        raise InputError("stl", f"no such file: {path}")
    try:
        mesh = trimesh.load(str(path), file_type="stl", force="mesh", process=True)
    except Exception as e:  # trimesh raises assorted types for garbage input
        raise InputError("stl", f"cannot read {path} as STL ({type(e).__name__}: {e})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError("stl", f"{path} contains no triangles")
    mesh.apply_scale(UNITS[units])
    check_closed(mesh, field="stl")
    return mesh


def check_closed(mesh, field="mesh"):
    """A seed mesh must enclose a positive volume: watertight, consistently wound, volume > 0.
    Inverted (inside-out) winding is repaired rather than rejected, since some exporters do it."""
    if not mesh.is_watertight:
        raise InputError(field, "mesh must be watertight (a closed surface), got one with holes or "
                                "open edges")
    if not mesh.is_winding_consistent:
        raise InputError(field, "mesh must have consistently wound faces, got an inconsistent one")
    if mesh.volume < 0:
        mesh.invert()
    if not mesh.volume > 0:
        raise InputError(field, f"mesh volume must be > 0, got {mesh.volume!r} m^3")
    return mesh


def stl_bytes_mm(mesh):
    """Binary STL of ``mesh`` (metres) with coordinates in millimetres."""
    m = mesh.copy()
    m.apply_scale(1.0 / MM)
    return trimesh.exchange.stl.export_stl(m)


def save_stl_mm(mesh, path):
    """Write ``mesh`` (metres) as a binary STL in millimetres, atomically."""
    return atomic_write_bytes(path, stl_bytes_mm(mesh))


# --------------------------------------------------------------------------------------------
# mass properties and the principal frame
# --------------------------------------------------------------------------------------------
def _mass_props(mesh, density):
    mp = trimesh.triangles.mass_properties(mesh.triangles, density=density)
    return float(mp["volume"]), np.asarray(mp["center_mass"], float), np.asarray(mp["inertia"], float)


def _principal_axes(inertia):
    """Principal moments (ascending) and axes (rows), with deterministic choices where the
    eigen-decomposition has none:

    * equal moments (e.g. the equilateral bipyramid's two in-plane axes) span a plane or space in
      which any basis is principal; we take the basis closest to the input coordinate axes, so a mesh
      built on its symmetry axes keeps them (and its bounding box in the principal frame is the
      natural one);
    * each axis points so that its largest component is positive, and the frame is right-handed.
    """
    w, v = np.linalg.eigh(inertia)
    scale = max(abs(w).max(), 1e-300)
    axes = v.T.copy()
    i = 0
    while i < 3:
        j = i + 1
        while j < 3 and abs(w[j] - w[i]) <= _DEGENERATE_RTOL * scale:
            j += 1
        if j - i > 1:
            axes[i:j] = _closest_basis(v[:, i:j])
        i = j
    for k in range(3):
        if axes[k][np.argmax(np.abs(axes[k]))] < 0:
            axes[k] = -axes[k]
    if np.linalg.det(axes) < 0:
        axes[2] = -axes[2]
    return w, axes


def _closest_basis(Q):
    """Orthonormal basis (rows) of span(Q) built from the coordinate axes' projections onto it,
    taking the best-represented axes first and keeping them in coordinate order."""
    P = Q @ Q.T  # projector onto the subspace
    k = Q.shape[1]
    order = np.argsort(-np.linalg.norm(P, axis=0), kind="stable")[:k]
    basis = []
    for idx in sorted(order):
        u = P[:, idx].copy()
        for b in basis:
            u -= (u @ b) * b
        basis.append(u / np.linalg.norm(u))
    return np.array(basis)


def principal_transform(mesh):
    """4x4 transform taking the mesh into its principal frame: origin at the centroid, x/y/z along the
    principal axes with ascending moments (x = smallest moment, usually the long axis)."""
    _, centroid, inertia = _mass_props(mesh, 1.0)
    _, axes = _principal_axes(inertia)
    T = np.eye(4)
    T[:3, :3] = axes
    T[:3, 3] = -axes @ centroid
    return T


def to_principal_frame(mesh):
    """Copy of ``mesh`` moved into its principal frame (see ``principal_transform``)."""
    m = mesh.copy()
    m.apply_transform(principal_transform(mesh))
    return m


def mesh_properties(mesh, density=DEFAULT_DENSITY):
    """Mass and shape properties of a closed mesh (metres) at ``density`` [kg/m3], SI, JSON-ready.

    ``bbox_m`` is the bounding box in the principal frame (axes ordered by ascending moment).
    Two sphericities are reported because the literature uses both:

    * ``sphericity_wadell``: surface of the equal-volume sphere / mesh surface (true sphericity);
    * ``sphericity_geometric_mean``: (L W H)^(1/3) / L from the bounding dimensions, the definition
      behind paper 2's "equivalent diameter 4.67 mm, sphericity 74 %".
    """
    density = require_range("density", density, lo=0.0, lo_open=True)
    check_closed(mesh)
    volume, centroid, inertia = _mass_props(mesh, density)
    moments, axes = _principal_axes(inertia)
    local = (mesh.vertices - centroid) @ axes.T
    bbox = local.max(axis=0) - local.min(axis=0)
    if not np.all(bbox > 0):
        raise InputError("mesh", f"bounding dimensions must all be > 0, got {bbox.tolist()} m")
    area = float(mesh.area)
    d_eq = (6.0 * volume / math.pi) ** (1.0 / 3.0)
    d_geo = float(np.prod(bbox) ** (1.0 / 3.0))
    return {
        "watertight": bool(mesh.is_watertight),
        "convex": bool(mesh.is_convex),
        "n_faces": int(len(mesh.faces)),
        "density_kg_m3": density,
        "volume_m3": volume,
        "mass_kg": density * volume,
        "surface_area_m2": area,
        "centroid_m": centroid.tolist(),
        "bbox_m": bbox.tolist(),
        "principal_moments_kg_m2": moments.tolist(),
        "principal_axes": axes.tolist(),  # rows: frame x, y, z in the mesh's own coordinates
        "equivalent_diameter_m": d_eq,
        "sphericity_wadell": math.pi * d_eq ** 2 / area,
        "geometric_mean_diameter_m": d_geo,
        "sphericity_geometric_mean": d_geo / float(bbox.max()),
    }


def surface_points(mesh, n, rng):
    """n points uniform on the mesh surface (triangles picked by area, uniform barycentrics)."""
    area = mesh.area_faces
    tri = rng.choice(len(area), size=n, p=area / area.sum())
    a, b = rng.random(n), rng.random(n)
    flip = a + b > 1
    a[flip], b[flip] = 1 - a[flip], 1 - b[flip]
    t = mesh.triangles[tri]
    return t[:, 0] + a[:, None] * (t[:, 1] - t[:, 0]) + b[:, None] * (t[:, 2] - t[:, 0])


# --------------------------------------------------------------------------------------------
# point queries against a closed mesh
# --------------------------------------------------------------------------------------------
class ZRayParity:
    """Exact inside test for a closed mesh: a point is inside when the ray from it towards +z crosses
    the surface an odd number of times. Triangles are bucketed on an x-y grid by their bounding
    boxes, so each point is tested against a handful of them; ~100x faster than trimesh's generic ray
    casting without embree. (A ray through an edge or vertex exactly is a measure-zero event for the
    random points used here.)"""

    def __init__(self, triangles):
        self.tri = np.asarray(triangles, float)
        xy = self.tri[:, :, :2]
        self.lo = xy.min(axis=(0, 1))
        self.g = int(np.clip(2 * np.sqrt(len(self.tri)), 8, 256))
        self.h = (xy.max(axis=(0, 1)) - self.lo) / self.g * (1 + 1e-9)
        tlo = self._cell(xy.min(axis=1))
        thi = self._cell(xy.max(axis=1))
        cells, tris = [], []
        for t in range(len(self.tri)):
            ii, jj = np.meshgrid(np.arange(tlo[t, 0], thi[t, 0] + 1),
                                 np.arange(tlo[t, 1], thi[t, 1] + 1), indexing="ij")
            c = (ii * self.g + jj).ravel()
            cells.append(c)
            tris.append(np.full(len(c), t))
        cells, tris = np.concatenate(cells), np.concatenate(tris)
        order = np.argsort(cells, kind="stable")
        self.cell_tris = tris[order]
        self.start = np.searchsorted(cells[order], np.arange(self.g * self.g + 1))

    def _cell(self, xy):
        return np.floor((xy - self.lo) / self.h).astype(int).clip(0, self.g - 1)

    def __call__(self, points):
        p = np.atleast_2d(np.asarray(points, float))
        out = np.zeros(len(p), bool)
        ij = np.floor((p[:, :2] - self.lo) / self.h)
        idx = np.flatnonzero(np.all((ij >= 0) & (ij < self.g), axis=1))
        cell = (ij[idx, 0] * self.g + ij[idx, 1]).astype(int)
        order = np.argsort(cell, kind="stable")
        idx, cell = idx[order], cell[order]
        cuts = np.flatnonzero(np.diff(np.r_[-1, cell, -2]))
        for a, b in zip(cuts[:-1], cuts[1:]):
            c = cell[a]
            T = self.tri[self.cell_tris[self.start[c]:self.start[c + 1]]]
            if len(T):
                out[idx[a:b]] = self._odd_crossings(p[idx[a:b]], T)
        return out

    @staticmethod
    def _odd_crossings(P, T):
        x, y = P[:, 0:1], P[:, 1:2]
        x0, y0, x1, y1 = T[None, :, 0, 0], T[None, :, 0, 1], T[None, :, 1, 0], T[None, :, 1, 1]
        x2, y2 = T[None, :, 2, 0], T[None, :, 2, 1]
        det = (y1 - y2) * (x0 - x2) + (x2 - x1) * (y0 - y2)
        ok = det != 0  # triangles seen edge-on from +z cannot be crossed
        det = np.where(ok, det, 1.0)
        l0 = ((y1 - y2) * (x - x2) + (x2 - x1) * (y - y2)) / det
        l1 = ((y2 - y0) * (x - x2) + (x0 - x2) * (y - y2)) / det
        l2 = 1 - l0 - l1
        z = l0 * T[None, :, 0, 2] + l1 * T[None, :, 1, 2] + l2 * T[None, :, 2, 2]
        hit = ok & (l0 >= 0) & (l1 >= 0) & (l2 > 0) & (z > P[:, 2:3])
        return hit.sum(axis=1) % 2 == 1


class Solid:
    """Inside tests and depths (signed distance to the surface, > 0 inside) for a closed mesh.

    Three paths, chosen by the mesh:

    * convex with few faces (the papers' bipyramids): the mesh is the intersection of its faces'
      half-spaces, so "inside" is a matrix product and the depth of an interior point is the smallest
      plane distance -- exact and fast;
    * otherwise "inside" is a z-ray parity count (``ZRayParity``, exact) and the exact depth comes
      from trimesh's closest points (slow, ~0.1 ms a point), so the hot loops (packing energies,
      sample classification) use ``depth_fast``: a signed distance field on a voxel grid (EDT of the
      filled voxelisation, bias-corrected against exact distances; error ~1 % of the size).
    """

    PLANE_LIMIT = 1000   # faces up to which the half-space path is used
    SDF_CELLS = 96       # voxels along the longest dimension, for the distance field
    _CHUNK = 2_000_000   # points x planes per block, to bound memory

    def __init__(self, mesh):
        self.mesh = mesh
        # trimesh's point-triangle and ray code has absolute tolerances tuned for unit-sized models
        # (at the 1e-3 m scale of a seed its closest points are off by ~1 % of the size), so those
        # queries run on a copy scaled to unit size.
        self._k = 1.0 / float(mesh.extents.max())
        self._unit = mesh.copy()
        self._unit.apply_scale(self._k)
        self.convex = bool(self._unit.is_convex)
        self.planes = self.convex and len(mesh.faces) <= self.PLANE_LIMIT
        self._sdf = None
        if self.planes:
            self._n = np.asarray(mesh.face_normals, float)
            self._d = np.einsum("ij,ij->i", self._n, mesh.triangles[:, 0, :])
        else:
            self._parity = ZRayParity(mesh.triangles)

    # ---- exact queries
    def _plane_depth(self, p):
        step = max(self._CHUNK // len(self._n), 1)
        return np.concatenate([np.min(self._d[None, :] - p[i:i + step] @ self._n.T, axis=1)
                               for i in range(0, len(p), step)]) if len(p) else np.zeros(0)

    def depth(self, points):
        """Signed distance to the surface, > 0 inside. Exact inside; on the half-space path, outside
        it is the largest plane violation (right sign, magnitude <= the true distance)."""
        p = np.atleast_2d(np.asarray(points, float))
        if self.planes:
            return self._plane_depth(p)
        if len(p) == 0:
            return np.zeros(0)
        _, dist, _ = self.closest(p)
        return np.where(self._parity(p), dist, -dist)

    def closest(self, points):
        """Closest surface points [m], their distances [m] and triangle indices (exact)."""
        p = np.atleast_2d(np.asarray(points, float))
        c, dist, tri = trimesh.proximity.closest_point(self._unit, p * self._k)
        return c / self._k, dist / self._k, tri

    def contains(self, points):
        p = np.atleast_2d(np.asarray(points, float))
        if self.planes:
            return self._plane_depth(p) > 0
        return self._parity(p)

    # ---- fast (approximate off the half-space path)
    def _build_sdf(self):
        from scipy.ndimage import distance_transform_edt
        pitch, pad = 1.0 / self.SDF_CELLS, 8
        vox = self._unit.voxelized(pitch=pitch).fill()
        occ = np.pad(np.asarray(vox.matrix, bool), pad)  # plain arrays: trimesh's tracked ones are slow
        inside = distance_transform_edt(occ) - 0.5
        outside = distance_transform_edt(~occ) - 0.5
        self._field = np.where(occ, inside, -outside) * pitch / self._k
        self._origin = (np.asarray(vox.transform, float)[:3, 3] - pad * pitch) / self._k
        self._pitch = pitch / self._k
        self._bias = 0.0
        self._sdf = True
        # voxelisation counts every voxel the surface touches as inside: measure and remove that
        # bias against exact distances near the surface
        rng = np.random.default_rng(0)
        probe = surface_points(self.mesh, 400, rng)
        probe = probe + rng.normal(scale=2 * self._pitch, size=probe.shape)
        self._bias = float(np.median(self._trilinear(probe)[0] - self.depth(probe)))

    def _trilinear(self, p):
        """Field value and gradient at p (NaN outside the grid)."""
        F, h = self._field, self._pitch
        u = (p - self._origin) / h
        i = np.floor(u).astype(int)
        out = np.any((i < 0) | (i > np.array(F.shape) - 2), axis=1)
        i = np.clip(i, 0, np.array(F.shape) - 2)
        f = u - i
        fx, fy, fz = f[:, 0], f[:, 1], f[:, 2]
        x, y, z = i[:, 0], i[:, 1], i[:, 2]
        c = {(a, b, d): F[x + a, y + b, z + d] for a in (0, 1) for b in (0, 1) for d in (0, 1)}
        c00 = c[0, 0, 0] * (1 - fx) + c[1, 0, 0] * fx
        c10 = c[0, 1, 0] * (1 - fx) + c[1, 1, 0] * fx
        c01 = c[0, 0, 1] * (1 - fx) + c[1, 0, 1] * fx
        c11 = c[0, 1, 1] * (1 - fx) + c[1, 1, 1] * fx
        c0 = c00 * (1 - fy) + c10 * fy
        c1 = c01 * (1 - fy) + c11 * fy
        val = c0 * (1 - fz) + c1 * fz - self._bias
        dx = ((c[1, 0, 0] - c[0, 0, 0]) * (1 - fy) * (1 - fz) + (c[1, 1, 0] - c[0, 1, 0]) * fy * (1 - fz)
              + (c[1, 0, 1] - c[0, 0, 1]) * (1 - fy) * fz + (c[1, 1, 1] - c[0, 1, 1]) * fy * fz)
        dy = ((c10 - c00) * (1 - fz) + (c11 - c01) * fz)
        dz = c1 - c0
        grad = np.column_stack([dx, dy, dz]) / h
        val[out] = np.nan
        return val, grad

    def _fast(self, p):
        """Distance-field depth and gradient; points off the grid get exact depth and zero gradient
        (they are far outside, where only the sign matters)."""
        if self._sdf is None:
            self._build_sdf()
        d, g = self._trilinear(p)
        miss = np.flatnonzero(np.isnan(d))
        if len(miss):
            d[miss] = self.depth(p[miss])
            g[miss] = 0.0
        return d, g

    def depth_fast(self, points):
        """``depth`` from the distance field (exact on the half-space path)."""
        p = np.atleast_2d(np.asarray(points, float))
        if self.planes:
            return self._plane_depth(p)
        return self._fast(p)[0]

    def wall_penalty(self, points, margin):
        """E = sum of squared shortfalls of the depth below ``margin`` (zero iff every point is at
        least ``margin`` inside) and dE/dpoints. Half-space path: one term per violated offset plane,
        smooth enough for L-BFGS near edges; otherwise the distance field and its gradient."""
        p = np.atleast_2d(np.asarray(points, float))
        if self.planes:
            viol = np.maximum(p @ self._n.T - (self._d[None, :] - margin), 0.0)
            return float((viol ** 2).sum()), 2.0 * viol @ self._n
        grad = np.zeros_like(p)
        dep, g = self._fast(p)
        bad = np.flatnonzero(dep < margin)
        if len(bad) == 0:
            return 0.0, grad
        short = margin - dep[bad]
        grad[bad] = -2.0 * short[:, None] * g[bad]
        return float((short ** 2).sum()), grad

    def push_inside(self, points, margin, sweeps=30):
        """Move points (if needed) so their exact depth is >= ``margin``; points already that deep
        stay. Half-space path: repeated projection onto the most violated inward-offset plane.
        Otherwise: to ``margin`` below the closest surface point, along its inward face normal."""
        p = np.array(points, float)
        for _ in range(sweeps):
            if self.planes:
                viol = p @ self._n.T - (self._d[None, :] - margin)
                k = np.argmax(viol, axis=1)
                v = viol[np.arange(len(p)), k]
                bad = v > 0
                if not bad.any():
                    break
                p[bad] -= v[bad, None] * self._n[k[bad]]
            else:
                dep = self.depth(p)
                bad = dep < margin * (1 - 1e-9)
                if not bad.any():
                    break
                c, dist, tri = self.closest(p[bad])
                p[bad] = c - self.mesh.face_normals[tri] * margin
        return p

    def sample_inside(self, n, rng, box=None):
        """``n`` points uniform inside the mesh (rejection sampling in ``box`` = its bounds)."""
        lo, hi = (self.mesh.bounds if box is None else box)
        out = []
        have = 0
        frac = max(self.mesh.volume / np.prod(hi - lo), 0.02)
        while have < n:
            m = int((n - have) / frac * 1.2) + 16
            q = rng.uniform(lo, hi, size=(m, 3))
            q = q[self.contains(q)]
            out.append(q)
            have += len(q)
        return np.concatenate(out)[:n]
