"""The emulated digital angle ruler (seeddem.angle.ruler): the arm's geometry by hand, and the reading on
synthetic piles of known construction angle (tests/test_repose_angle.py builds them)."""
import math

import numpy as np
import pytest

from seeddem.angle import ruler as ar

from test_repose_angle import synthetic_pile


def test_upper_hull_keeps_only_the_points_a_straight_edge_can_touch():
    x = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    z = np.array([4.0, 2.0, 2.5, 1.0, 0.0])        # (1, 2) lies below the chord (0, 4) - (2, 2.5)
    assert ar.upper_hull(x, z) == [0, 2, 4]


def test_the_arm_lies_on_the_hull_edge_under_its_middle():
    # a flank falling at slope -1 with one bump standing 0.5 above it at x = 3: an arm centred at x = 2
    # bridges from the top (0, 5) to the bump (3, 2.5); centred at x = 4 it bridges the bump to the toe (6, -1)
    x = np.arange(7.0)
    z = 5.0 - x
    z[3] += 0.5
    assert ar.arm_slope(x, z, 2.0) == pytest.approx(-2.5 / 3)
    assert ar.arm_slope(x, z, 4.0) == pytest.approx(-3.5 / 3)
    assert ar.arm_slope(x[::-1], z[::-1], 2.0) == pytest.approx(-2.5 / 3)       # order of the points is free


@pytest.mark.parametrize("alpha", [20.0, 25.0, 32.0])
def test_the_ruler_reads_the_construction_angle_of_a_rough_cone(alpha):
    m = ar.measure_ruler(synthetic_pile(alpha, seed=1))
    assert m["repose_angle_ruler_deg"] == pytest.approx(alpha, abs=0.6)     # measured: within 0.4 deg
    assert len(m["repose_angle_ruler_views_deg"]) == 4 and m["ruler_estimator"] == ar.ESTIMATOR


def test_the_ruler_tells_the_two_flanks_of_an_asymmetric_pile_apart():
    m = ar.measure_ruler(synthetic_pile(22.0, alpha_right_deg=30.0, seed=2), n_views=1, view_axis="y")
    assert m["repose_angle_ruler_left_deg"] == pytest.approx(22.0, abs=1.5)
    assert m["repose_angle_ruler_right_deg"] == pytest.approx(30.0, abs=1.5)
    assert m["repose_angle_ruler_deg"] == pytest.approx(0.5 * (m["repose_angle_ruler_left_deg"]
                                                                + m["repose_angle_ruler_right_deg"]))


def test_a_pile_too_small_for_a_flank_is_refused_with_the_reason():
    S = np.array([[0.0, 0.0, 0.002, 0.002], [0.003, 0.0, 0.002, 0.002]])
    with pytest.raises(ValueError, match="too small|flank"):
        ar.measure_ruler(S)
