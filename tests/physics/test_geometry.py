"""Rotations in numpy against pydrake's (RollPitchYaw, AngleAxis, quaternions) as the second method."""

import numpy as np
import pytest
from pydrake.common.eigen_geometry import AngleAxis, Quaternion
from pydrake.math import RollPitchYaw, RotationMatrix

from drake_eddy.physics.geometry import (
    canonical_quaternion,
    exp_rotation,
    left_jacobian,
    matrix_of_quaternion,
    quaternion_interpolate,
    quaternion_multiply,
    quaternion_of_matrix,
    quaternion_of_rotation_vector,
    rotation_vector,
    rpy_matrix,
    wrap_angle,
    yaw_of,
    yaw_of_quaternions,
)

RNG = np.random.default_rng(7)
VECTORS = [RNG.normal(size=3) * s for s in (1e-10, 1e-3, 0.5, 2.0, 3.0)] + [np.array([np.pi - 1e-9, 0, 0]),
                                                                            np.array([0, 0, np.pi])]


@pytest.mark.parametrize("r", VECTORS)
def test_exp_and_log_agree_with_angle_axis(r):
    angle = np.linalg.norm(r)
    expected = RotationMatrix(AngleAxis(angle, r / angle)).matrix()
    np.testing.assert_allclose(exp_rotation(r), expected, atol=1e-14)
    back = rotation_vector(expected)
    np.testing.assert_allclose(exp_rotation(back), expected, atol=1e-12)
    if angle < np.pi - 1e-6:
        np.testing.assert_allclose(back, r, atol=1e-12)


@pytest.mark.parametrize("rpy", [RNG.uniform(-3, 3, 3) for _ in range(5)] + [np.array([0, np.pi / 2, 0])])
def test_rpy_quaternion_and_yaw_against_drake(rpy):
    R = RollPitchYaw(rpy).ToRotationMatrix()
    np.testing.assert_allclose(rpy_matrix(rpy), R.matrix(), atol=1e-14)
    q = quaternion_of_matrix(R.matrix())
    drake_q = R.ToQuaternion()
    np.testing.assert_allclose(np.abs(q), np.abs([drake_q.w(), drake_q.x(), drake_q.y(), drake_q.z()]), atol=1e-12)
    np.testing.assert_allclose(matrix_of_quaternion(q), R.matrix(), atol=1e-12)
    np.testing.assert_allclose(RotationMatrix(Quaternion(q)).matrix(), R.matrix(), atol=1e-12)
    assert yaw_of(R) == pytest.approx(yaw_of_quaternions(q), abs=1e-12)


def test_wrap_and_yaw():
    np.testing.assert_allclose(wrap_angle([np.pi, -np.pi, 3 * np.pi / 2, 0.1]), [-np.pi, -np.pi, -np.pi / 2, 0.1])
    assert yaw_of(RotationMatrix.MakeZRotation(2.5)) == pytest.approx(2.5)


@pytest.mark.parametrize("r", VECTORS[:5] + [np.array([1e-6, -2e-6, 3e-6])])
def test_left_jacobian_by_finite_differences(r):
    """log(exp([r + h e_i]x) exp(-[r]x)) / h -> J_l(r) e_i; and the closed form of J_l is the mean of
    exp(s [r]x) over s in [0, 1] (midpoint rule)."""
    h = 1e-6
    numeric = np.column_stack([(rotation_vector(exp_rotation(r + h * e) @ exp_rotation(r).T)
                                - rotation_vector(exp_rotation(r - h * e) @ exp_rotation(r).T)) / (2 * h)
                               for e in np.eye(3)])
    np.testing.assert_allclose(left_jacobian(r), numeric, atol=1e-8)
    s = (np.arange(2000) + 0.5) / 2000
    mean = np.mean([exp_rotation(si * r) for si in s], axis=0)
    np.testing.assert_allclose(left_jacobian(r), mean, atol=1e-6)


@pytest.mark.parametrize("r", VECTORS)
def test_quaternion_forms_against_the_matrix_forms_and_drake(r):
    """exp of a rotation vector, products and the geodesic interpolation, as quaternions, against
    exp_rotation, matrix products and exp(s log(R_1 R_0^T)) R_0, and against Drake's Quaternion."""
    q = quaternion_of_rotation_vector(r)
    np.testing.assert_allclose(matrix_of_quaternion(q), exp_rotation(r), atol=1e-14)
    q0 = quaternion_of_matrix(exp_rotation(RNG.normal(size=3)))
    product = quaternion_multiply(q, q0)
    drake = Quaternion(q).multiply(Quaternion(q0)).wxyz()
    np.testing.assert_allclose(product, drake, atol=1e-15)
    np.testing.assert_allclose(matrix_of_quaternion(product), exp_rotation(r) @ matrix_of_quaternion(q0), atol=1e-14)
    R0, R1 = matrix_of_quaternion(q0), matrix_of_quaternion(product)
    for s in (0.0, 0.3, 1.0):
        expected = exp_rotation(s * rotation_vector(R1 @ R0.T)) @ R0
        for sign in (1.0, -1.0):  # either sign of either quaternion is the same rotation
            got = matrix_of_quaternion(quaternion_interpolate(sign * q0, -sign * product, s))
            np.testing.assert_allclose(got, expected, atol=1e-8 if np.linalg.norm(r) > np.pi - 1e-6 else 1e-13)
    canonical = canonical_quaternion(-2.0 * product)
    assert canonical[0] >= 0 and np.linalg.norm(canonical) == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(matrix_of_quaternion(canonical), matrix_of_quaternion(product), atol=1e-15)


def test_the_marker_sensors_compiled_frame_against_the_quaternion_functions():
    """physics._kernels.marker_frame (the ideal sensor's interpolation and noise, compiled) against
    quaternion_interpolate, quaternion_of_rotation_vector, quaternion_multiply and canonical_quaternion."""
    from drake_eddy.physics import _kernels

    rng = np.random.default_rng(3)
    axes = np.array([0.0, 0.0, 1.0])
    for _ in range(50):
        q_m, q = (quaternion_of_matrix(exp_rotation(rng.normal(size=3))) for _ in range(2))
        q = -q if rng.uniform() < 0.5 else q  # either sign
        p_m, p = rng.normal(size=3), rng.normal(size=3)
        t_m, step, t = 1.0, 0.05, 1.0 + rng.uniform(-0.01, 0.06)
        draws = rng.normal(size=6)
        truth, measured = np.empty(7), np.empty(7)
        _kernels.marker_frame(p, q, np.array([t_m, *p_m, *q_m]), t, step, draws, 2e-4, 2e-3, axes, truth, measured)
        s = min(max((t - t_m) / step, 0.0), 1.0)
        q_t = canonical_quaternion(quaternion_interpolate(q_m, q, s))
        np.testing.assert_allclose(truth, [*(p_m + s * (p - p_m)), *q_t], atol=1e-15)
        q_n = canonical_quaternion(quaternion_multiply(quaternion_of_rotation_vector(2e-3 * axes * draws[:3]), q_t))
        np.testing.assert_allclose(measured, [*(truth[:3] + 2e-4 * draws[3:]), *q_n], atol=1e-15)
        _kernels.marker_frame(p, q, np.full(8, -np.inf), t, step, np.zeros(0), 0.0, 0.0, axes, truth, measured)
        np.testing.assert_allclose(truth, [*p, *canonical_quaternion(q)], atol=1e-15)  # no step sampled yet
        np.testing.assert_array_equal(measured, truth)
