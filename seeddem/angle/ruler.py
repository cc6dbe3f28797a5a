"""The digital angle ruler of paper 1's physical test, emulated on a simulated pile.

Paper 1 read its physical piles with a digital angle ruler: the two arms laid along the two flanks, the
repose angle the supplement of the apex angle between them over 2, i.e. the mean of the two flank angles.
It read its simulated piles by image processing (repose_angle.repose_angle_image). A sim-to-real gap can
therefore lie partly in how the angle is read; this module gives the simulated pile the physical reading.

The arm is a rigid straight edge laid on a flank from above: it rests on the highest bumps, that is on the
upper convex hull of the flank's side-view profile, on the hull edge under its middle (a bar lying on a
convex profile tips onto the edge beneath its centre of mass). Per side of a side view:

* the profile is the silhouette's top edge (the same side view, pixel and smoothing as the image estimator);
* the flank is the stretch of it that the image estimator fits on that side (the horizontal range where its
  line lies in the 20-80 % height band, above the one-seed skirt): not the flat cap, not the skirt at the toe;
* the arm's angle is that of the upper-hull edge spanning the flank's median distance from the centre.

The reading is the mean over both sides and ``n_views`` azimuths (4 by default, as the image estimator's).
On a smooth cone all three estimators agree; on a rough flank the ruler reads the envelope of the bumps,
which tilts towards the steeper of the flank's two ends. Pure numpy over the pile's spheres.
"""
import math
import sys

import numpy as np

from seeddem import YADE_SCRIPTS

if str(YADE_SCRIPTS) not in sys.path:
    sys.path.insert(0, str(YADE_SCRIPTS))
import repose_angle as ra  # noqa: E402  (numpy-only module shared with the YADE side)

ESTIMATOR = "seeddem.angle_ruler/1"


def upper_hull(x, z):
    """Indices of the upper convex hull of the points (x sorted ascending), left to right."""
    hull = []
    for i in range(len(x)):
        while len(hull) >= 2:
            j, k = hull[-2], hull[-1]
            # drop k when it lies on or below the chord j -> i
            if (x[k] - x[j]) * (z[i] - z[j]) - (z[k] - z[j]) * (x[i] - x[j]) >= 0:
                hull.pop()
            else:
                break
        hull.append(i)
    return hull


def arm_slope(x, z, x_mid):
    """Slope dz/dx of the upper-hull edge of the points (x, z) that spans x_mid: the arm resting on them."""
    o = np.argsort(x, kind="stable")
    xs, zs = np.asarray(x, float)[o], np.asarray(z, float)[o]
    h = upper_hull(xs, zs)
    if len(h) < 2:
        raise ra.PileError("ruler: fewer than two profile points on the flank")
    for a, b in zip(h[:-1], h[1:]):
        if xs[a] <= x_mid <= xs[b]:
            return float((zs[b] - zs[a]) / (xs[b] - xs[a]))
    a, b = (h[0], h[1]) if x_mid < xs[h[0]] else (h[-2], h[-1])
    return float((zs[b] - zs[a]) / (xs[b] - xs[a]))


def ruler_view(S, azimuth_deg, centre, pixel_m, band, skirt_m, supersample):
    """(left, right) ruler angles of one side view, degrees."""
    th = math.radians(azimuth_deg)
    uc = centre[0] * math.cos(th) + centre[1] * math.sin(th)
    img = ra.side_view(S, azimuth_deg, pixel_m, supersample)
    u, z = ra.top_edge(ra.detect_edges(ra.binarise(img["grey"])), img["u0"], pixel_m)
    w = max(1, int(round(skirt_m / pixel_m)))
    H = float(np.nanmax(ra._running_median(z, w)))
    zlo, zhi = ra._band(H, band, skirt_m, pixel_m)
    out = []
    for sgn, side in ((-1.0, "left"), (1.0, "right")):
        x = sgn * (u - uc)
        # the flank: the points the image estimator fits (between the heights where its line crosses the
        # band), so that the arm lies on the same stretch, not on the flat cap or the skirt at the toe
        m = ra._fit_line(x, np.where(x > 0, z, np.nan), zlo, zhi, "%s edge" % side)[2]
        slope = arm_slope(x[m], z[m], float(np.median(x[m])))
        if not slope < 0:
            raise ra.PileError("ruler: the arm does not fall away from the centre (slope %.3g)" % slope)
        out.append(math.degrees(math.atan(-slope)))
    return out[0], out[1]


def measure_ruler(spheres, n_views=ra.DEFAULTS["n_views"], view_axis=ra.DEFAULTS["view_axis"],
                  pixel_m=ra.DEFAULTS["pixel_m"], band=ra.DEFAULTS["band"], skirt_m=ra.DEFAULTS["skirt_m"],
                  supersample=ra.DEFAULTS["supersample"]):
    """The ruler reading of a pile -> {repose_angle_ruler_deg, _left_deg, _right_deg, views_deg, estimator}."""
    S = ra._checked(spheres)
    c = ra.pile_centre(S)
    skirt = ra.layer_thickness(S) if skirt_m is None else float(skirt_m)
    az0 = ra._azimuth(view_axis)
    views = [ruler_view(S, az0 + 180.0 * v / n_views, c, pixel_m, band, skirt, supersample)
             for v in range(int(n_views))]
    left, right = float(np.mean([v[0] for v in views])), float(np.mean([v[1] for v in views]))
    return {"repose_angle_ruler_deg": 0.5 * (left + right), "repose_angle_ruler_left_deg": left,
            "repose_angle_ruler_right_deg": right, "repose_angle_ruler_views_deg": [list(v) for v in views],
            "ruler_estimator": ESTIMATOR}
