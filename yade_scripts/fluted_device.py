"""Layout of the external fluted-wheel seed metering device of paper 2 (stdlib ``math`` only).

THE one place that turns the device parameters into geometry. Used by
* ``scene_params`` (checks before YADE starts: groove radius against the tooth pitch, box capacity),
* ``fluted_wheel.py`` (the YADE scene builds its facets from ``triangles()``),
* ``seeddem.geometry.fluted_wheel`` (trimesh meshes, STL files, mesh checks).

Frame (SI, metres): wheel axis along y through the origin, x across the device, z up. The wheel turns
so that its top moves towards +x (rotation about +y): seeds are picked up from the box above, carried in
the grooves past the brush (upper right) and drop out on the right into the outlet; a plane below the
outlet counts them. Profiles are 2-D polylines in the (x, z) plane, extruded over the working length
y in [-L_w/2, L_w/2]; side walls at y = +-L_w/2 confine the working length.

    left wall  x = -(R + seal_gap), from the axis level (its closest point to the wheel) to the box top (the
               seal side: the wheel rises there, so grooves come up empty)
    brush      a strip of thickness brush_thickness at brush_angle_deg from the top towards +x, its outer end
               leaning brush_tilt_deg downstream (a scraper: a radial strip wedges seeds against the groove
               edges), its tip brush_gap above the wheel's lands
    box        between the left wall, the box top (z = box_height) and a right wall that comes down to the
               brush's outer end; its floor is the wheel and the brush's upstream face
    outlet     a roof from the brush's downstream outer corner to the casing x = R + outlet_gap, the casing
               down to z = -(R + outlet_depth) (the seed-tube connector, open at the bottom); on the seal
               side the connector's wall x = -(R + seal_gap + tube_clearance) from the axis level down, joined
               to the left wall by a ledge: a seed a groove carries round the wheel's bottom and throws off
               below the seal falls into the tube (paper 2: the seeds are discharged from the box to the
               seed falling tube connector), not out of the device
    monitor    the counting plane z = -(R + outlet_depth + monitor_offset)
"""
import math

#: parameter defaults (paper 2: d_w 60 mm, L_w 20 mm, r_w 3 mm, z_w 20; the rest are this model's choices)
DEFAULTS = {
    'wheel_diameter': 0.060, 'wheel_length': 0.020, 'groove_radius': 0.003, 'groove_count': 20,
    'groove_segments': 24, 'land_segment_deg': 1.5,
    'box_height': 0.080, 'seal_gap': 0.001,
    'brush_angle_deg': 40.0, 'brush_tilt_deg': 30.0, 'brush_gap': 0.003, 'brush_length': 0.012, 'brush_thickness': 0.004,
    'outlet_gap': 0.010, 'outlet_depth': 0.015, 'tube_clearance': 0.010, 'monitor_offset': 0.010,
    'max_facet': 0.010,
}
KEYS = tuple(DEFAULTS)
#: settled packing fraction of seed clumps assumed by the box-capacity check (random loose packing of
#: bipyramid clumps is ~0.55-0.6; the check refuses loads the box cannot hold even at this fraction)
CAPACITY_FRACTION = 0.55


class DeviceError(ValueError):
    """One-line message naming the field and the accepted range (like scene_params.ParamError)."""

    def __init__(self, field, message):
        self.field = field
        self.message = message
        super().__init__('%s: %s' % (field, message))


def merged(params=None):
    d = dict(DEFAULTS)
    for k in KEYS:
        if params is not None and k in params and params[k] is not None:
            d[k] = params[k]
    return d


def groove_limit(d):
    """Largest groove radius for z semicircular grooves centred on the rim without overlapping:
    2 R sin(pi / (2 z)) (the exact form of half the tooth pitch pi d_w / (2 z_w))."""
    R = d['wheel_diameter'] / 2
    return 2 * R * math.sin(math.pi / (2 * d['groove_count']))


def check(params=None):
    """Check the device parameters together; return the merged dict or raise DeviceError."""
    d = merged(params)
    R = d['wheel_diameter'] / 2
    for k in ('wheel_diameter', 'wheel_length', 'box_height', 'brush_length', 'brush_thickness',
              'outlet_gap', 'outlet_depth', 'tube_clearance', 'monitor_offset', 'max_facet'):
        v = d[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise DeviceError(k, 'must be a number > 0 (m), got %r' % (v,))
    z = d['groove_count']
    if isinstance(z, bool) or not isinstance(z, (int, float)) or z != int(z) or z < 1:
        raise DeviceError('groove_count', 'must be an integer >= 1, got %r' % (z,))
    d['groove_count'] = int(z)
    r = d['groove_radius']
    lim = groove_limit(d)
    if isinstance(r, bool) or not isinstance(r, (int, float)) or not math.isfinite(r) or r <= 0:
        raise DeviceError('groove_radius', 'must be a number in (0, %.6g) m (below half the tooth pitch '
                          'pi d_w/(2 z_w) = %.4g mm for z_w = %d), got %r' % (lim, 1e3 * math.pi * R / z, z, r))
    if r >= lim:
        raise DeviceError('groove_radius', 'must be in (0, %.6g) m: below half the tooth pitch pi d_w/(2 z_w) = '
                          '%.4g mm for d_w = %g mm, z_w = %d (grooves would overlap), got %.6g m = %g mm'
                          % (lim, 1e3 * math.pi * R / z, 1e3 * d['wheel_diameter'], z, r, 1e3 * r))
    for k, lo in (('seal_gap', 0.0), ('brush_gap', 0.0)):
        v = d[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < lo:
            raise DeviceError(k, 'must be a number >= 0 (m), got %r' % (v,))
    tl = d['brush_tilt_deg']
    if isinstance(tl, bool) or not isinstance(tl, (int, float)) or not 0.0 <= tl <= 60.0:
        raise DeviceError('brush_tilt_deg', 'must be a number in [0, 60] deg (0: radial; > 0: outer end leaning '
                          'downstream, a scraper that lifts excess seeds off the lands), got %r' % (tl,))
    a = d['brush_angle_deg']
    if not isinstance(a, (int, float)) or not 5.0 <= a <= 80.0:
        raise DeviceError('brush_angle_deg', 'must be a number in [5, 80] deg (from the top towards the outlet), '
                          'got %r' % (a,))
    gs = d['groove_segments']
    if isinstance(gs, bool) or not isinstance(gs, (int, float)) or gs != int(gs) or not 2 <= gs <= 200:
        raise DeviceError('groove_segments', 'must be an integer in [2, 200], got %r' % (gs,))
    d['groove_segments'] = int(gs)
    if not isinstance(d['land_segment_deg'], (int, float)) or not 0.05 <= d['land_segment_deg'] <= 30:
        raise DeviceError('land_segment_deg', 'must be a number in [0.05, 30] deg, got %r' % (d['land_segment_deg'],))
    L = layout(d)
    if L['box_right_x'] <= L['left_x'] + 0.005:
        raise DeviceError('brush_angle_deg', 'the box between the left wall and the brush is narrower than 5 mm; '
                          'use a larger brush_angle_deg or brush_length')
    if d['box_height'] <= L['brush_outer_z'] + 0.005:
        raise DeviceError('box_height', 'must be at least 5 mm above the brush top (%.4g m), got %r'
                          % (L['brush_outer_z'], d['box_height']))
    if L['casing_x'] <= L['roof_right_x'] + 1e-4 and L['roof_right_x'] > L['casing_x']:
        raise DeviceError('outlet_gap', 'the casing x = R + outlet_gap must lie beyond the brush (%.4g m)'
                          % L['roof_right_x'])
    return d


# ------------------------------------------------------------------------------------------ geometry

def _rot(p, t):
    return (p[0] * t[0], p[1] * t[1])


def layout(d):
    """Key points and lines of the device (metres), from merged parameters."""
    R = d['wheel_diameter'] / 2
    phi = math.radians(d['brush_angle_deg'])
    u = (math.sin(phi), math.cos(phi))          # radial direction of the brush (x, z)
    t = (math.cos(phi), -math.sin(phi))         # direction of the rim's motion there (downstream)
    tau = math.radians(d['brush_tilt_deg'])
    b = (math.cos(tau) * u[0] + math.sin(tau) * t[0], math.cos(tau) * u[1] + math.sin(tau) * t[1])   # along
    nb = (-math.sin(tau) * u[0] + math.cos(tau) * t[0], -math.sin(tau) * u[1] + math.cos(tau) * t[1])  # across
    tb, hb = d['brush_thickness'], d['brush_length']
    # the downstream tip corner is the point nearest the wheel: brush_gap above the lands, on the radial line
    di = ((R + d['brush_gap']) * u[0], (R + d['brush_gap']) * u[1])
    ui = (di[0] - tb * nb[0], di[1] - tb * nb[1])
    brush = [ui, (ui[0] + hb * b[0], ui[1] + hb * b[1]), (di[0] + hb * b[0], di[1] + hb * b[1]), di]
    # (upstream inner, upstream outer, downstream outer, downstream inner)
    left_x = -(R + d['seal_gap'])
    z_out = -(R + d['outlet_depth'])
    casing_x = R + d['outlet_gap']
    tube_left_x = left_x - d['tube_clearance']
    return {
        'R': R, 'brush': brush, 'brush_u': u, 'brush_t': t,
        'left_x': left_x, 'box_top_z': d['box_height'],
        'box_right_x': brush[1][0], 'brush_outer_z': brush[1][1],
        'roof_z': brush[2][1], 'roof_left_x': brush[2][0], 'roof_right_x': casing_x, 'casing_x': casing_x,
        'outlet_z': z_out, 'monitor_z': z_out - d['monitor_offset'], 'tube_left_x': tube_left_x,
        'y_half': d['wheel_length'] / 2,
        'x_min': tube_left_x, 'x_max': max(casing_x, brush[2][0]), 'z_max': d['box_height'],
    }


def wheel_profile(d):
    """Closed polygon (counter-clockwise in (x, z)) of the grooved wheel: lands on the rim, semicircular
    grooves of radius r centred on the rim (each spans pi - alpha of its circle, alpha = 2 asin(r / 2R)),
    groove k centred at angle 2 pi k / z + pi / z (so that no groove is split at angle 0)."""
    R = d['wheel_diameter'] / 2
    r = d['groove_radius']
    z = d['groove_count']
    ng = d['groove_segments']
    alpha = 2 * math.asin(r / (2 * R))
    pts = []
    for k in range(z):
        th = 2 * math.pi * k / z + math.pi / z
        # land from the previous groove's end (th_prev + alpha) to this groove's start (th - alpha)
        a0, a1 = th - 2 * math.pi / z + alpha, th - alpha
        n_land = max(1, int(math.ceil(math.degrees(a1 - a0) / d['land_segment_deg'])))
        for i in range(n_land):
            a = a0 + (a1 - a0) * i / n_land
            pts.append((R * math.cos(a), R * math.sin(a)))
        cx, cz = R * math.cos(th), R * math.sin(th)
        psi0 = th - math.pi / 2 - alpha / 2
        for i in range(ng):
            psi = psi0 - (math.pi - alpha) * i / ng
            pts.append((cx + r * math.cos(psi), cz + r * math.sin(psi)))
    return pts


def groove_area_exact(d):
    """Area of one groove below the rim: the lens of the groove circle (centre on the rim) inside the
    wheel disc."""
    R = d['wheel_diameter'] / 2
    r = d['groove_radius']
    return r * r * math.acos(r / (2 * R)) + R * R * math.acos(1 - r * r / (2 * R * R)) \
        - 0.5 * r * math.sqrt(4 * R * R - r * r)


def groove_volume_per_rev(d, exact=False):
    """Volume the grooves sweep per revolution: z_w (pi r_w^2 / 2) L_w (paper 2's semicircles), or with the
    exact lens area of a groove circle centred on the rim."""
    a = groove_area_exact(d) if exact else math.pi * d['groove_radius'] ** 2 / 2
    return d['groove_count'] * a * d['wheel_length']


def box_polygon(d):
    """The seed box in (x, z), counter-clockwise: left wall down to the axis level, the wheel's rim
    (grooves ignored) up to the brush, the brush's upstream face, the right wall, the top."""
    L = layout(d)
    R = L['R']
    b_in, b_out = L['brush'][0], L['brush'][1]
    a_brush = math.atan2(b_in[1], b_in[0])
    pts = [(L['left_x'], L['box_top_z']), (L['left_x'], 0.0)]
    n = 48
    for i in range(n + 1):               # rim from angle pi (left) clockwise to the brush
        a = math.pi + (a_brush - math.pi) * i / n
        pts.append((R * math.cos(a), R * math.sin(a)))
    pts += [b_in, b_out, (b_out[0], L['box_top_z'])]
    pts.reverse()                        # built clockwise
    return pts


def polygon_area(pts):
    s = 0.0
    for (x1, z1), (x2, z2) in zip(pts, pts[1:] + pts[:1]):
        s += x1 * z2 - x2 * z1
    return 0.5 * s


def point_in_polygon(x, z, pts):
    inside = False
    n = len(pts)
    for i in range(n):
        x1, z1 = pts[i]
        x2, z2 = pts[(i + 1) % n]
        if (z1 > z) != (z2 > z):
            xc = x1 + (z - z1) * (x2 - x1) / (z2 - z1)
            if x < xc:
                inside = not inside
    return inside


def box_volume(d):
    return abs(polygon_area(box_polygon(d))) * d['wheel_length']


def box_capacity(d, seed_volume, fraction=CAPACITY_FRACTION):
    """How many seeds of ``seed_volume`` (m^3) the box holds at packing ``fraction``."""
    return int(box_volume(d) * fraction / seed_volume)


def check_load(d, n_seeds, seed_volume, seed_reach):
    """The box must hold ``n_seeds`` and the working length must fit a seed; raise DeviceError."""
    if d['wheel_length'] < 2 * seed_reach * 1.05:
        raise DeviceError('wheel_length', 'must be at least %.4g m (the seed clump\'s bounding diameter + 5 %%), '
                          'got %r' % (2.1 * seed_reach, d['wheel_length']))
    cap = box_capacity(d, seed_volume)
    if n_seeds > cap:
        raise DeviceError('n_seeds', 'must be at most %d: the box (%.1f cm3, box_height %.4g m) holds %d seeds of '
                          '%.3g mm3 at packing %.2f, got %d; raise box_height or lower n_seeds'
                          % (cap, 1e6 * box_volume(d), d['box_height'], cap, 1e9 * seed_volume,
                             CAPACITY_FRACTION, n_seeds))


# ------------------------------------------------------------------------------------------ triangles

def _extrude(poly, y0, y1, closed, max_len):
    """Quads over y in [y0, y1] of each polyline segment (split to at most max_len), as triangles."""
    tris = []
    segs = list(zip(poly, poly[1:] + (poly[:1] if closed else [])))
    for p, q in segs:
        ln = math.hypot(q[0] - p[0], q[1] - p[1])
        n = max(1, int(math.ceil(ln / max_len - 1e-9)))
        ny = max(1, int(math.ceil((y1 - y0) / max_len - 1e-9)))
        for i in range(n):
            a = (p[0] + (q[0] - p[0]) * i / n, p[1] + (q[1] - p[1]) * i / n)
            b = (p[0] + (q[0] - p[0]) * (i + 1) / n, p[1] + (q[1] - p[1]) * (i + 1) / n)
            for j in range(ny):
                ya, yb = y0 + (y1 - y0) * j / ny, y0 + (y1 - y0) * (j + 1) / ny
                A, B = (a[0], ya, a[1]), (b[0], ya, b[1])
                C, D = (b[0], yb, b[1]), (a[0], yb, a[1])
                tris.append((A, B, C))
                tris.append((A, C, D))
    return tris


def _caps(poly, y0, y1, centre):
    """Fan triangulation of a star-shaped polygon at y0 and y1 (outward normals -y and +y for a
    counter-clockwise (x, z) polygon)."""
    tris = []
    cx, cz = centre
    n = len(poly)
    for i in range(n):
        p, q = poly[i], poly[(i + 1) % n]
        # (x, z) counter-clockwise seen from +y means the (x, y, z) normal of (c, p, q) is -y
        tris.append(((cx, y0, cz), (p[0], y0, p[1]), (q[0], y0, q[1])))
        tris.append(((cx, y1, cz), (q[0], y1, q[1]), (p[0], y1, p[1])))
    return tris


def triangles(params=None):
    """{part: [(p1, p2, p3), ...]} in metres. Closed solids: 'wheel' (lateral surface 'wheel_surface' +
    'wheel_caps'), 'brush' ('brush_surface' + 'brush_caps'). Open surfaces: 'box' (left wall, right wall),
    'outlet' (roof, casing, the tube's seal-side wall and ledge), 'side_walls'. The caps lie on the side walls; scenes leave them out."""
    d = check(params)
    L = layout(d)
    yh = L['y_half']
    ml = d['max_facet']
    wheel = wheel_profile(d)
    # the wheel's lateral faces: one quad per profile segment over the whole length (small AABBs in x-z)
    surf = []
    n = len(wheel)
    for i in range(n):
        p, q = wheel[i], wheel[(i + 1) % n]
        A, B, C, D = (p[0], -yh, p[1]), (q[0], -yh, q[1]), (q[0], yh, q[1]), (p[0], yh, p[1])
        # outward normal: (q - p) x (0, 1, 0) in (x, y, z) for a counter-clockwise (x, z) polygon
        surf.append((A, D, C))
        surf.append((A, C, B))
    brush = L['brush']                       # upstream inner, upstream outer, downstream outer, downstream inner
    bpoly = [brush[0], brush[3], brush[2], brush[1]]   # counter-clockwise in (x, z)
    if polygon_area(bpoly) < 0:
        bpoly.reverse()
    bsurf = []
    for i in range(4):
        p, q = bpoly[i], bpoly[(i + 1) % 4]
        A, B, C, D = (p[0], -yh, p[1]), (q[0], -yh, q[1]), (q[0], yh, q[1]), (p[0], yh, p[1])
        bsurf.append((A, D, C))
        bsurf.append((A, C, B))
    bc = (sum(p[0] for p in bpoly) / 4, sum(p[1] for p in bpoly) / 4)
    left = [(L['left_x'], 0.0), (L['left_x'], L['box_top_z'])]
    right = [(L['box_right_x'], L['box_top_z']), (L['box_right_x'], L['brush_outer_z'])]
    outlet = [(L['roof_left_x'], L['roof_z']), (L['casing_x'], L['roof_z']), (L['casing_x'], L['outlet_z'])]
    tube_left = [(L['left_x'], 0.0), (L['tube_left_x'], 0.0), (L['tube_left_x'], L['outlet_z'])]
    x0, x1 = L['x_min'] - 0.002, L['x_max'] + 0.002
    z0, z1 = L['outlet_z'], L['box_top_z']
    side = []
    for y, flip in ((-yh, False), (yh, True)):
        a, b, c, e = (x0, y, z0), (x1, y, z0), (x1, y, z1), (x0, y, z1)
        if flip:
            side += [(a, c, b), (a, e, c)]
        else:
            side += [(a, b, c), (a, c, e)]
    return {
        'wheel_surface': surf,
        'wheel_caps': _caps(wheel, -yh, yh, (0.0, 0.0)),
        'brush_surface': bsurf,
        'brush_caps': _caps(bpoly, -yh, yh, bc),
        'box': _extrude(left, -yh, yh, False, ml) + _extrude(right, -yh, yh, False, ml),
        'outlet': _extrude(outlet, -yh, yh, False, ml) + _extrude(tube_left, -yh, yh, False, ml),
        'side_walls': side,
    }


#: the device's parts as written to STL (name -> parts of ``triangles()``) and their wall material role
STL_PARTS = {
    'wheel': ('wheel_surface', 'wheel_caps'),
    'brush': ('brush_surface', 'brush_caps'),
    'box': ('box',),
    'outlet': ('outlet',),
    'side_walls': ('side_walls',),
}
