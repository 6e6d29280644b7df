"""Rotations and angles shared by every layer (pure numpy).

Rotation matrices are 3x3 arrays R_AB (columns: B's axes in A); quaternions are [w, x, y, z] with
w >= 0 not enforced; rotation vectors r = angle * unit axis [rad]. Angles in radians. Functions that
take a rotation accept a 3x3 array or anything with a ``matrix()`` method (pydrake's RotationMatrix).
"""

import math

import numpy as np


def wrap_angle(angle):
    """``angle`` [rad] wrapped to [-pi, pi) (array or scalar)."""
    return (np.asarray(angle, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


def as_matrix(R):
    """A 3x3 float array of a rotation given as an array or an object with ``matrix()``."""
    return np.asarray(R.matrix() if hasattr(R, "matrix") else R, dtype=float)


def yaw_of(R):
    """Yaw [rad] about the world z axis of a rotation R_WB: atan2(R[1, 0], R[0, 0])."""
    R = as_matrix(R)
    return float(np.arctan2(R[1, 0], R[0, 0]))


def yaw_of_quaternions(q):
    """Yaw [rad] (rotation about world z) of unit quaternions q = [w, x, y, z] (..., 4)."""
    w, x, y, z = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def skew(v):
    """[v]x (..., 3, 3), so that [v]x a = v x a."""
    v = np.asarray(v, dtype=float)
    out = np.zeros(v.shape + (3,))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def exp_rotation(r):
    """The rotation matrix exp([r]x) (3x3) of a rotation vector ``r`` (3,) [rad] (Rodrigues)."""
    r = np.asarray(r, dtype=float).reshape(3)
    angle = np.linalg.norm(r)
    K = skew(r)
    if angle < 1e-8:  # second-order series: exact to rounding at this size
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + np.sin(angle) / angle * K + (1.0 - np.cos(angle)) / angle**2 * K @ K


def left_jacobian(r):
    """The left Jacobian J_l(r) (3x3) of SO(3) at the rotation vector ``r`` (3,) [rad]: to first order in a
    small rotation vector e, exp([r + e]x) = exp([J_l(r) e]x) exp([r]x), and
    log(exp([r + e]x) exp(-[r]x)) = J_l(r) e. J_l(r) = I + (1 - cos a)/a^2 [r]x + (a - sin a)/a^3 [r]x^2,
    a = |r|; I + [r]x / 2 to first order (the integral of exp(s [r]x) over s in [0, 1])."""
    r = np.asarray(r, dtype=float).reshape(3)
    angle = np.linalg.norm(r)
    K = skew(r)
    if angle < 1e-5:  # series: the next terms are O(angle^4)
        return np.eye(3) + (0.5 - angle**2 / 24.0) * K + (1.0 / 6.0 - angle**2 / 120.0) * K @ K
    return np.eye(3) + (1.0 - np.cos(angle)) / angle**2 * K + (angle - np.sin(angle)) / angle**3 * K @ K


def rotation_vector(R):
    """The rotation vector (3,) [rad] of a rotation (the log map; angle in [0, pi])."""
    R = as_matrix(R)
    axis_sin = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])  # axis sin(angle)
    angle = np.arctan2(np.linalg.norm(axis_sin), 0.5 * (np.trace(R) - 1.0))  # accurate near 0 and pi
    if angle < 1e-6:
        return axis_sin * (1.0 + angle**2 / 6.0)  # angle / sin(angle) to second order
    if np.pi - angle > 1e-6:
        return axis_sin * (angle / np.sin(angle))
    # Near a half turn: the axis from the symmetric part, R + I = 2 a a^T; its sign from axis_sin.
    B = 0.5 * (R + np.eye(3))
    k = int(np.argmax(np.diag(B)))
    axis = B[:, k] / np.sqrt(max(B[k, k], 1e-300))
    if axis @ axis_sin < 0:
        axis = -axis
    return angle * axis / np.linalg.norm(axis)


def matrix_of_quaternion(q):
    """The rotation matrix (3x3) of a quaternion [w, x, y, z] (normalised here)."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def quaternion_of_matrix(R):
    """The unit quaternion [w, x, y, z] (w >= 0) of a rotation (Shepperd's method)."""
    R = as_matrix(R)
    trace = np.trace(R)
    if trace > 0:
        s = 2.0 * np.sqrt(1.0 + trace)
        q = np.array([0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = np.empty(4)
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def rpy_matrix(rpy):
    """R = Rz(yaw) Ry(pitch) Rx(roll) of roll-pitch-yaw angles ``rpy`` (3,) [rad] (Drake's RollPitchYaw)."""
    r, p, y = np.asarray(rpy, dtype=float).reshape(3)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


# Quaternions [w, x, y, z] with float arithmetic: a per-frame sensor composes a few rotations, where
# 3x3 numpy products and the log map cost microseconds each in call overhead. Same rotations as the
# matrix forms above (q_a * q_b is R_a R_b), to rounding.

def _floats(v):
    """The entries of a small array or sequence as Python floats (scalar arithmetic on them is cheap)."""
    return v.tolist() if isinstance(v, np.ndarray) else [float(x) for x in v]


def _product(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def _normalised(q, sign=1.0):
    scale = sign / math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return np.array([scale * q[0], scale * q[1], scale * q[2], scale * q[3]])


def quaternion_multiply(a, b):
    """The Hamilton product a * b (4,) of quaternions [w, x, y, z]: the rotation R_a R_b."""
    return np.array(_product(_floats(a), _floats(b)))


def quaternion_of_rotation_vector(r):
    """The unit quaternion (4,) of exp([r]x), r (3,) [rad] (the quaternion form of ``exp_rotation``)."""
    x, y, z = _floats(r)
    angle = math.sqrt(x * x + y * y + z * z)
    k = math.sin(0.5 * angle) / angle if angle > 1e-8 else 0.5 - angle * angle / 48.0
    return np.array([math.cos(0.5 * angle), k * x, k * y, k * z])


def quaternion_interpolate(q0, q1, s):
    """The unit quaternion (4,) of exp(s log(R_1 R_0^T)) R_0, the rotation a fraction ``s`` of the
    shortest way from R_0 to R_1 (slerp), for unit quaternions ``q0``, ``q1`` [w, x, y, z] (either sign)."""
    w0, x0, y0, z0 = _floats(q0)
    w1, x1, y1, z1 = _floats(q1)
    # d = q1 * conj(q0), the rotation R_1 R_0^T, on the branch w >= 0 (the log's angle in [0, pi])
    dw = w1 * w0 + x1 * x0 + y1 * y0 + z1 * z0
    dx = -w1 * x0 + x1 * w0 - y1 * z0 + z1 * y0
    dy = -w1 * y0 + x1 * z0 + y1 * w0 - z1 * x0
    dz = -w1 * z0 - x1 * y0 + y1 * x0 + z1 * w0
    if dw < 0.0:
        dw, dx, dy, dz = -dw, -dx, -dy, -dz
    sine = math.sqrt(dx * dx + dy * dy + dz * dz)  # sin of half the angle
    half = math.atan2(sine, dw)
    k = math.sin(s * half) / sine if sine > 1e-12 else s
    return _normalised(_product((math.cos(s * half), k * dx, k * dy, k * dz), (w0, x0, y0, z0)))


def canonical_quaternion(q):
    """``q`` (4,) [w, x, y, z] normalised, with w >= 0 (the sign ``quaternion_of_matrix`` returns)."""
    q = _floats(q)
    return _normalised(q, 1.0 if q[0] >= 0 else -1.0)
