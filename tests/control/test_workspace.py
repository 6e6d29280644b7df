"""The reach of a coil layout (control.workspace): the edge of what the allocator meets, bounded by the
coils' best wrenches, rotation invariant, nothing for one coil in a generic direction."""

import numpy as np
import pytest

from drake_eddy.control.allocation import allocate_multi, fibonacci_sphere
from drake_eddy.control.workspace import (
    balanced_weights,
    below,
    reach_along,
    study_directions,
    tetrahedron,
    worst_case_reach,
)
from drake_eddy.physics.geometry import rpy_matrix
from drake_eddy.physics.wrench_model import canonical_values, continuous_wrench

R, SIGMA, M_MAX, BAND = 0.02, 5.8e7, 40.0, (8.5, 11.5)
WEIGHTS = balanced_weights(0.15)
DIRECTIONS = study_directions(6, seed=3, weights=WEIGHTS)


def test_balanced_weights_count_one_coils_best_torque_as_its_best_force():
    assert WEIGHTS[0] == pytest.approx((9 / (4 * 0.15)) ** 2) and WEIGHTS[3] == 1.0
    c = canonical_values(0.15, 40.0, 10.0, R, SIGMA)
    assert np.sqrt(WEIGHTS[0]) * c.tau_theta_90 == pytest.approx(c.f_phi_90)
    np.testing.assert_allclose(np.linalg.norm(np.sqrt(WEIGHTS) * DIRECTIONS, axis=1), 1.0)


@pytest.mark.parametrize("k", [0, 5, 13])
def test_the_reach_is_the_edge_of_what_is_met(k):
    coils, d = tetrahedron(0.15), DIRECTIONS[k]
    t = reach_along(np.zeros(3), d, coils, R, SIGMA, M_MAX, WEIGHTS, precision=0.005)

    def relative_residual(scale):
        w = scale * d
        result = allocate_multi(np.zeros(3), w, coils, R, SIGMA, BAND, M_MAX, WEIGHTS)
        return np.sqrt(result.residual / np.sum(WEIGHTS * w**2))

    assert t > 1e-5
    assert relative_residual(t) <= 0.01
    assert relative_residual(1.05 * t) > 0.01


def test_the_reach_is_at_most_the_sum_of_the_coils_best_wrenches():
    """|sum_i w_i| <= sum_i max |w_i| (weighted norm): each coil's largest wrench over a dense grid of axes
    and the band's frequencies, at M = m_max, bounds what all of them together can reach."""
    coils = tetrahedron(0.15)
    axes = fibonacci_sphere(4000)
    best = 0.0
    for coil in coils:
        largest = 0.0
        for f in np.arange(8.5, 11.51, 0.5):
            w = continuous_wrench(np.broadcast_to(-coil, axes.shape), axes, M_MAX, f, R, SIGMA)
            largest = max(largest, np.linalg.norm(np.sqrt(WEIGHTS) * w, axis=1).max())
        best += largest
    worst, _, reaches = worst_case_reach(np.zeros(3), coils, R, SIGMA, M_MAX, WEIGHTS, DIRECTIONS)
    assert np.all(reaches <= 1.01 * best) and worst > 0.1 * best


def test_rotating_layout_and_direction_together_keeps_the_reach():
    Q = rpy_matrix([0.3, -1.1, 0.7])
    d = DIRECTIONS[7]
    turned = np.concatenate([Q @ d[:3], Q @ d[3:]])
    base = reach_along(np.zeros(3), d, tetrahedron(0.15), R, SIGMA, M_MAX, WEIGHTS, precision=0.005)
    again = reach_along(np.zeros(3), turned, tetrahedron(0.15) @ Q.T, R, SIGMA, M_MAX, WEIGHTS, precision=0.005)
    assert again == pytest.approx(base, rel=0.02)


def test_one_coil_cannot_meet_a_generic_six_dof_wrench():
    assert reach_along(np.zeros(3), DIRECTIONS[12], below(0.15)[:1], R, SIGMA, M_MAX, WEIGHTS) == 0.0


def test_the_local_search_never_reports_more_than_the_sample():
    coils = below(0.15)
    worst, direction, reaches = worst_case_reach(np.zeros(3), coils, R, SIGMA, M_MAX, WEIGHTS, DIRECTIONS,
                                                 refine_starts=1, refine_iterations=5)
    assert worst <= reaches.min()
    assert reach_along(np.zeros(3), direction, coils, R, SIGMA, M_MAX, WEIGHTS) == pytest.approx(worst, rel=0.02)
