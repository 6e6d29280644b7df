"""The planar pose smoother's filter step as one compiled function (systems.pose_smoother.PoseSmoother).

Why compiled: the filter runs at every camera frame on three uncoupled coordinates, a few dozen
multiplications, where Python (or numpy on 3-vectors) spends its time in interpreter and call overhead;
the same closed forms compiled by numba take about a microsecond. Without numba the same source runs as
plain Python (correct, slower). Compiled once and cached on disk (numba ``cache=True``).

The filter: a constant-velocity Kalman filter on [x, y, yaw] with white-acceleration noise, a diagonal
measurement noise and a diagonal initial covariance, so the coordinates never couple and the covariance
stays three 2x2 blocks [[pp, pv], [pv, vv]] (pose, rate) of the 6x6 matrix. Per block, the generic matrix
steps of systems.pose_smoother have closed forms:
- prediction over dt (``constant_velocity_prediction``: P = F P F^T + Q):
  pp + 2 dt pv + dt^2 vv + q dt^3/3, pv + dt vv + q dt^2/2, vv + q dt;
- an unknown acceleration a over dt (``unknown_acceleration_covariance``): + a^2 (dt^4/4, dt^3/2, dt^2);
- the update with H = [I 0] (``kalman_update``, Joseph's form): K = [pp, pv] / (pp + r),
  A P A^T + K r K^T with A = [[1 - K_p, 0], [-K_v, 1]].
tests/systems/test_pose_smoother.py holds the system equal to the matrix filter frame by frame.
"""

import math

try:
    from numba import njit
except ImportError:  # pragma: no cover - numba is a declared dependency
    def njit(*args, **kwargs):
        return args[0] if args and callable(args[0]) else (lambda function: function)

from drake_eddy.signals import MEASUREMENT_POSITION, MEASUREMENT_QUATERNION, MEASUREMENT_SIZE, MEASUREMENT_T_CAPTURE
from drake_eddy.signals import MEASUREMENT_VALID as _VALID

# The posterior vector: [x (6, PlanarState), P (36, row-major), t (the capture time of the last fused frame)]
_P0, _T_FUSED = 6, 42
_T, _PX, _QW = MEASUREMENT_T_CAPTURE, MEASUREMENT_POSITION.start, MEASUREMENT_QUATERNION.start


@njit(cache=True)
def planar_filter_step(m, posterior, p_MBo, q, r, initial_rate_variance, max_acceleration, gate, reacquire_after,
                       out):
    """One PoseSmoother update for the measurement ``m`` (9, signals.MarkerMeasurement) and the posterior
    (43,): returns True with the new posterior in ``out`` (43,), or False when nothing changes (an invalid
    or repeated frame, or an outlier). ``p_MBo`` (3,) the object centre in the marker frame; per coordinate
    [x, y, yaw] (3,): ``q`` the acceleration spectral densities, ``r`` the measurement variances,
    ``initial_rate_variance`` and ``max_acceleration`` (the manoeuvre test's standard deviations);
    ``gate`` the squared Mahalanobis distance, ``reacquire_after`` [s]."""
    t_fused = posterior[_T_FUSED]
    t_capture = m[_T]
    if not t_capture > t_fused:
        return False
    if not m[_VALID] > 0.5:  # signals.measurement_valid: valid, finite, a non-zero quaternion
        return False
    for i in range(MEASUREMENT_SIZE):
        if not math.isfinite(m[i]):
            return False
    w, x, y, z = m[_QW], m[_QW + 1], m[_QW + 2], m[_QW + 3]
    norm2 = w * w + x * x + y * y + z * z
    if not norm2 > 0.0:
        return False
    norm = math.sqrt(norm2)  # geometry.matrix_of_quaternion of the normalised quaternion
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    r00, r01, r02 = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
    r10, r11, r12 = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
    zs = (m[_PX] + (r00 * p_MBo[0] + r01 * p_MBo[1] + r02 * p_MBo[2]),  # p_WBo = p_WM + R_WM p_MBo
          m[_PX + 1] + (r10 * p_MBo[0] + r11 * p_MBo[1] + r12 * p_MBo[2]),
          math.atan2(r10, r00))  # the marker's yaw
    first = not math.isfinite(t_fused)
    gap = t_capture - t_fused
    for k in range(6):
        out[k] = posterior[k]
    pp, pv, vv = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
    for i in range(3):
        pp[i] = posterior[_P0 + 7 * i]
        pv[i] = posterior[_P0 + 6 * i + i + 3]
        vv[i] = posterior[_P0 + 7 * (i + 3)]
    if not first:  # predict to the frame's capture time
        for i in range(3):
            out[i] += gap * out[i + 3]
            a, b, c = pp[i], pv[i], vv[i]
            pp[i] = a + gap * b + gap * (b + gap * c) + q[i] * gap**3 / 3
            pv[i] = b + gap * c + q[i] * gap**2 / 2
            vv[i] = c + q[i] * gap
    innovation = [zs[0] - out[0], zs[1] - out[1], zs[2] - out[2]]
    innovation[2] = (innovation[2] + math.pi) % (2.0 * math.pi) - math.pi  # yaw: the short way round
    if first or gap > reacquire_after:  # (re)initialise: the pose from the frame, the rates unknown
        yaw = zs[2] if first else out[2] + innovation[2]  # unwrapped: the branch nearest the prediction
        out[0], out[1], out[2], out[3], out[4], out[5] = zs[0], zs[1], yaw, 0.0, 0.0, 0.0
        for i in range(3):
            pp[i], pv[i], vv[i] = r[i], 0.0, initial_rate_variance[i]
    else:
        distance = 0.0
        for i in range(3):
            distance += innovation[i] ** 2 / (pp[i] + r[i])  # S is diagonal
        if not distance <= gate:  # a manoeuvre? the covariance an unknown acceleration adds
            distance = 0.0
            for i in range(3):
                a2 = max_acceleration[i] ** 2
                pp[i], pv[i], vv[i] = pp[i] + a2 * gap**4 / 4, pv[i] + a2 * gap**3 / 2, vv[i] + a2 * gap**2
                distance += innovation[i] ** 2 / (pp[i] + r[i])
            if not distance <= gate:
                return False  # an outlier, skipped
        for i in range(3):  # the update, Joseph's form per block
            s = pp[i] + r[i]
            kp, kv = pp[i] / s, pv[i] / s
            keep = 1.0 - kp
            out[i] += kp * innovation[i]
            out[i + 3] += kv * innovation[i]
            pp[i], pv[i], vv[i] = (keep * keep * pp[i] + kp * kp * r[i], keep * (pv[i] - kv * pp[i]) + kp * kv * r[i],
                                   kv * kv * pp[i] - 2.0 * kv * pv[i] + vv[i] + kv * kv * r[i])
    for k in range(_P0, _T_FUSED):
        out[k] = 0.0
    for i in range(3):
        out[_P0 + 7 * i] = pp[i]
        out[_P0 + 6 * i + i + 3] = pv[i]
        out[_P0 + 6 * (i + 3) + i] = pv[i]
        out[_P0 + 7 * (i + 3)] = vv[i]
    out[_T_FUSED] = t_capture
    return True
