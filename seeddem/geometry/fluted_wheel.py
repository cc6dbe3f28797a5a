"""The fluted-wheel seed metering device of paper 2 as trimesh meshes and STL files.

    python -m seeddem.geometry.fluted_wheel [--out geometry/device] [--groove-radius-mm 3] [--groove-count 20]
        [--wheel-diameter-mm 60] [--wheel-length-mm 20] [--box-height-mm 80] [--brush-angle-deg 40] ...

The layout (every dimension a parameter, paper 2's values as defaults) is defined once, in
``yade_scripts/fluted_device.py`` (stdlib only, so the YADE scene and the parameter checks use the very
same triangles); this module turns it into trimesh meshes, checks them and writes
``<out>/<part>_mm.stl`` (millimetres, as CAD tools expect), ``device.json`` (parameters in SI, the wheel
checks, what each file is) and ``checks.md``.

Wheel checks, from the mesh alone: watertight and consistently wound; the groove count and radius
recovered from the vertices (circle fits); the groove volume per revolution (the cylinder pi R^2 L_w minus
the mesh's volume) against paper 2's z_w (pi r_w^2 / 2) L_w and the exact lens area of a groove circle
centred on the rim.
"""
import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
import trimesh

from seeddem import GEOMETRY_DIR
from seeddem import YADE_SCRIPTS
from seeddem.errors import InputError
from seeddem.io import atomic_write_bytes, atomic_write_json, atomic_write_text

if str(YADE_SCRIPTS) not in sys.path:
    sys.path.insert(0, str(YADE_SCRIPTS))
import fluted_device as FD  # noqa: E402  (stdlib-only module shared with the YADE side)

DEVICE_DIR = GEOMETRY_DIR / "device"
MM = 1e-3


def device_params(params=None):
    """Merged and checked device parameters (SI); bad input -> InputError naming the field."""
    try:
        return FD.check(params)
    except FD.DeviceError as e:
        raise InputError(e.field, e.message) from None


def _mesh(tris):
    tris = np.asarray(tris, float)
    return trimesh.Trimesh(vertices=tris.reshape(-1, 3), faces=np.arange(3 * len(tris)).reshape(-1, 3),
                           process=True)


def build(params=None):
    """{part: trimesh.Trimesh} (metres) of the device: wheel, brush (closed solids), box, outlet,
    side_walls (open surfaces)."""
    d = device_params(params)
    tris = FD.triangles(d)
    return {name: _mesh(sum((tris[p] for p in parts), [])) for name, parts in FD.STL_PARTS.items()}


def _fit_circle(xz):
    """Algebraic (Kasa) circle fit: centre (x, z), radius."""
    x, z = xz[:, 0], xz[:, 1]
    A = np.column_stack([2 * x, 2 * z, np.ones_like(x)])
    b = x * x + z * z
    (cx, cz, c), *_ = np.linalg.lstsq(A, b, rcond=None)
    return np.array([cx, cz]), float(np.sqrt(c + cx * cx + cz * cz))


def section_loop(mesh, y):
    """The closed outline of ``mesh`` cut by the plane y = const, as ordered (x, z) points (the cut's
    segments chained end to end)."""
    seg = trimesh.intersections.mesh_plane(mesh, plane_normal=[0, 1, 0], plane_origin=[0, y, 0])
    if len(seg) == 0:
        raise InputError("mesh", f"the plane y = {y} does not cut the wheel")
    key = lambda p: (round(p[0], 10), round(p[2], 10))
    nxt = {}
    for a, b in seg:
        nxt.setdefault(key(a), []).append(key(b))
        nxt.setdefault(key(b), []).append(key(a))
    first = key(seg[0][0])
    loop, prev, cur = [first], None, first
    while True:
        cand = [q for q in nxt[cur] if q != prev]
        if not cand:
            break
        prev, cur = cur, cand[0]
        if cur == first:
            break
        loop.append(cur)
    # keep the cut's points that are mesh vertices (x, z): the others are where the cut crosses a quad's
    # diagonal, mid-way along a profile edge
    vk = {key(p) for p in np.asarray(mesh.vertices)}
    return np.array([p for p in loop if p in vk], float)


def wheel_checks(wheel, params=None):
    """Checks of a wheel mesh (metres, axis along y through the origin) from the mesh itself:
    closed surface, groove count and radii (circle fits to the runs of vertices below the rim along the
    mid-length cut), groove volume per revolution (pi R^2 L - mesh volume - the lands' facet slivers)
    against the analytic z_w (pi r_w^2 / 2) L_w."""
    d = device_params(params)
    v = np.asarray(wheel.vertices)
    xz = v[:, [0, 2]]
    rho = np.hypot(xz[:, 0], xz[:, 1])
    R = float(rho.max())
    y0, y1 = float(v[:, 1].min()), float(v[:, 1].max())
    L = y1 - y0
    loop = section_loop(wheel, 0.5 * (y0 + y1))                 # (x, z) around the wheel, in order
    rc = np.hypot(loop[:, 0], loop[:, 1])
    inside = rc < R * (1 - 1e-6)
    if inside.all() or not inside.any():
        groups = [list(range(len(loop)))] if inside.all() else []
    else:
        start = int(np.argmax(~inside))                           # walk the loop from a rim point
        order = [(start + i) % len(loop) for i in range(len(loop))]
        groups, cur = [], []
        for i in order:
            if inside[i]:
                cur.append(i)
            elif cur:
                groups.append(cur)
                cur = []
        if cur:
            groups.append(cur)
    cap = loop
    ang = loop[:, 0]
    radii, centre_r = [], []
    for g in groups:
        # the groove's rim corners belong to its circle too: the neighbours on the rim
        idx = [(g[0] - 1) % len(ang)] + g + [(g[-1] + 1) % len(ang)]
        c, r = _fit_circle(cap[idx])
        radii.append(r)
        centre_r.append(float(np.hypot(*c)))
    # groove volume below the rim circle: the cylinder minus the mesh, less the slivers between the rim
    # circle and the lands' chords (consecutive rim vertices), which are faceting, not grooves
    sliver = 0.0
    for i in range(len(loop)):
        j = (i + 1) % len(loop)
        if not inside[i] and not inside[j]:
            dl = abs(math.atan2(loop[i, 0] * loop[j, 1] - loop[i, 1] * loop[j, 0], loop[i] @ loop[j]))
            sliver += 0.5 * R * R * (dl - math.sin(dl))
    v_groove = math.pi * R * R * L - float(wheel.volume) - sliver * L
    v_analytic = FD.groove_volume_per_rev(d)
    v_exact = FD.groove_volume_per_rev(d, exact=True)
    return {
        "watertight": bool(wheel.is_watertight), "winding_consistent": bool(wheel.is_winding_consistent),
        "volume_m3": float(wheel.volume), "n_triangles": int(len(wheel.faces)),
        "diameter_m": 2 * R, "length_m": L,
        "groove_count": len(groups), "groove_count_expected": d["groove_count"],
        "groove_radius_mean_m": float(np.mean(radii)) if radii else float("nan"),
        "groove_radius_min_m": float(np.min(radii)) if radii else float("nan"),
        "groove_radius_max_m": float(np.max(radii)) if radii else float("nan"),
        "groove_radius_expected_m": d["groove_radius"],
        "groove_centre_radius_mean_m": float(np.mean(centre_r)) if centre_r else float("nan"),
        "groove_volume_per_rev_mesh_m3": v_groove,
        "groove_volume_per_rev_analytic_m3": v_analytic,
        "groove_volume_per_rev_exact_m3": v_exact,
        "groove_volume_mesh_vs_analytic": v_groove / v_analytic,
        "groove_volume_exact_vs_analytic": v_exact / v_analytic,
        "groove_volume_mesh_vs_exact": v_groove / v_exact,
        "analytic": "z_w (pi r_w^2 / 2) L_w (paper 2's semicircular grooves)",
        "exact": "z_w x (lens of the groove circle, centred on the rim, inside the wheel disc) x L_w",
    }


def checks_markdown(c, d):
    mm = lambda v: f"{1e3 * v:.4f}"
    cm3 = lambda v: f"{1e6 * v:.4f}"
    rows = [
        ("watertight / consistently wound", f"{c['watertight']} / {c['winding_consistent']}"),
        ("triangles", c["n_triangles"]),
        ("diameter, working length (mm)", f"{mm(c['diameter_m'])}, {mm(c['length_m'])}"),
        ("grooves found in the mesh (expected)", f"{c['groove_count']} ({c['groove_count_expected']})"),
        ("groove radius from circle fits, mean [min, max] (mm)",
         f"{mm(c['groove_radius_mean_m'])} [{mm(c['groove_radius_min_m'])}, {mm(c['groove_radius_max_m'])}] "
         f"(expected {mm(c['groove_radius_expected_m'])})"),
        ("groove centres at radius (mm)", mm(c["groove_centre_radius_mean_m"])),
        ("groove volume per revolution, mesh (cm³)", cm3(c["groove_volume_per_rev_mesh_m3"])),
        ("analytic z_w·(π r_w²/2)·L_w (cm³)", cm3(c["groove_volume_per_rev_analytic_m3"])),
        ("exact lens area × z_w × L_w (cm³)", cm3(c["groove_volume_per_rev_exact_m3"])),
        ("mesh / analytic", f"{c['groove_volume_mesh_vs_analytic']:.4f}"),
        ("exact / analytic (a groove circle centred on the rim loses the part outside the disc)",
         f"{c['groove_volume_exact_vs_analytic']:.4f}"),
        ("mesh / exact (chords of the discretised arcs)", f"{c['groove_volume_mesh_vs_exact']:.4f}"),
    ]
    lines = [f"# Fluted wheel: d_w {1e3 * d['wheel_diameter']:g} mm, L_w {1e3 * d['wheel_length']:g} mm, "
             f"r_w {1e3 * d['groove_radius']:g} mm, z_w {d['groove_count']}", "",
             "| check | value |", "|---|---|"]
    lines += [f"| {a} | {b} |" for a, b in rows]
    return "\n".join(lines) + "\n"


def write_device(out=DEVICE_DIR, params=None):
    """Build, check and write the device's STL files (mm), device.json and checks.md into ``out``."""
    d = device_params(params)
    meshes = build(d)
    c = wheel_checks(meshes["wheel"], d)
    out = Path(out)
    files = {}
    for name, m in meshes.items():
        mm = m.copy()
        mm.apply_scale(1.0 / MM)
        p = atomic_write_bytes(out / f"{name}_mm.stl", trimesh.exchange.stl.export_stl(mm))
        files[name] = {"file": p.name, "triangles": int(len(m.faces)), "closed": bool(m.is_watertight),
                       "parts": list(FD.STL_PARTS[name])}
    L = FD.layout(d)
    info = {
        "schema": "seeddem.metering_device/1",
        "units": "STL files in millimetres; every value here SI (m)",
        "frame": "wheel axis along y through the origin, x across, z up; the wheel top moves towards +x",
        "params": d, "files": files,
        "layout": {k: v for k, v in L.items() if k not in ("brush_u", "brush_t")},
        "box_volume_m3": FD.box_volume(d),
        "wheel_checks": c,
        "note": "the wheel's and the brush's end caps lie on the side walls; YADE scenes leave them out",
    }
    atomic_write_json(out / "device.json", info)
    atomic_write_text(out / "checks.md", checks_markdown(c, d))
    return info


def load_wheel_stl(path):
    """A wheel STL in mm -> trimesh in metres."""
    m = trimesh.load(str(path), file_type="stl", force="mesh", process=True)
    m.apply_scale(MM)
    return m


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m seeddem.geometry.fluted_wheel", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=str(DEVICE_DIR))
    mm_keys = {"wheel_diameter": 60, "wheel_length": 20, "groove_radius": 3, "box_height": 80, "seal_gap": 1,
               "brush_gap": 0.5, "brush_length": 12, "brush_thickness": 4, "outlet_gap": 10, "outlet_depth": 15,
               "tube_clearance": 10, "monitor_offset": 10}
    for k in mm_keys:
        ap.add_argument("--" + k.replace("_", "-") + "-mm", type=float, default=None, dest=k,
                        help=f"{k} in mm (default {1e3 * FD.DEFAULTS[k]:g})")
    ap.add_argument("--groove-count", type=int, default=None)
    ap.add_argument("--brush-angle-deg", type=float, default=None)
    a = ap.parse_args(argv)
    params = {k: getattr(a, k) * MM for k in mm_keys if getattr(a, k) is not None}
    if a.groove_count is not None:
        params["groove_count"] = a.groove_count
    if a.brush_angle_deg is not None:
        params["brush_angle_deg"] = a.brush_angle_deg
    try:
        info = write_device(a.out, params)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    c = info["wheel_checks"]
    print(f"{a.out}: wheel watertight {c['watertight']}, {c['groove_count']} grooves of r "
          f"{1e3 * c['groove_radius_mean_m']:.4f} mm, groove volume/rev {1e6 * c['groove_volume_per_rev_mesh_m3']:.4f} "
          f"cm3 (analytic {1e6 * c['groove_volume_per_rev_analytic_m3']:.4f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
