"""PoseSmoother: marker measurements to the object's planar pose and velocity (Kalman filter)."""

import math

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_eddy.control import _filter_kernels
from drake_eddy.physics.checks import check_positives
from drake_eddy.signals import (
    MEASUREMENT_SIZE,
    PLANAR_POSE,
    PLANAR_VELOCITY,
    STATE_SIZE,
)

NEVER = 1e9  # staleness [s] before the first valid measurement


def constant_velocity_prediction(pose_dim, dt, spectral_density):
    """(F, Q) of a constant-velocity model over ``dt`` [s] for a state [pose (pose_dim), rate (pose_dim)]
    driven by white accelerations of spectral densities ``spectral_density`` (pose_dim,): F = [[I, dt I],
    [0, I]], Q = q [[dt^3/3, dt^2/2], [dt^2/2, dt]] per coordinate (the exact discretisation)."""
    n = pose_dim
    F = np.eye(2 * n)
    F[:n, n:] = dt * np.eye(n)
    q = np.diag(np.asarray(spectral_density, dtype=float))
    Q = np.block([[q * dt**3 / 3, q * dt**2 / 2], [q * dt**2 / 2, q * dt]])
    return F, Q


def unknown_acceleration_covariance(pose_dim, dt, max_acceleration):
    """The covariance (2 pose_dim square) that an unknown constant acceleration of standard deviation
    ``max_acceleration`` (pose_dim,) acting over ``dt`` [s] adds to a state [pose, rate]: the pose moves
    a dt^2 / 2 and the rate a dt, so per coordinate a^2 [[dt^4/4, dt^3/2], [dt^3/2, dt^2]]."""
    a2 = np.diag(np.asarray(max_acceleration, dtype=float) ** 2)
    return np.block([[a2 * dt**4 / 4, a2 * dt**3 / 2], [a2 * dt**3 / 2, a2 * dt**2]])


def kalman_update(P, innovation, H, R):
    """(correction K innovation, posterior covariance) of a linear Kalman update of a state with
    covariance ``P`` by a measurement z = H x + noise (covariance ``R``), innovation z - H x; the
    covariance in Joseph's form (symmetric and positive definite even with a broad prior)."""
    S = H @ P @ H.T + R
    K = np.linalg.solve(S, H @ P).T
    A = np.eye(len(P)) - K @ H
    P = A @ P @ A.T + K @ R @ K.T
    return K @ innovation, 0.5 * (P + P.T)


_X, _T_FUSED = slice(0, 6), 42  # the posterior state: [PlanarState (6), covariance (36), time of the posterior]
_P = slice(6, 42)


class PoseSmoother(LeafSystem):
    """A constant-velocity Kalman filter on the planar pose (x, y, yaw) of the object.

    Input port ``measurement`` (9): marker measurements (signals.MarkerMeasurement). Each new valid frame
    (t_capture later than the last fused) is turned into the object centre's pose, p_WBo = p_WM + R_WM
    p_MBo (``p_MBo``: the object centre in the marker frame) and the marker's yaw, and fused at its
    capture time: the estimate is predicted from the last fused frame's capture time to t_capture,
    updated, and held there (the filter's state is the posterior at the last fused capture time).
    Invalid or repeated frames are skipped. A frame whose innovation's squared Mahalanobis distance
    exceeds ``gate`` is tested again as a manoeuvre: against the prediction with the covariance that an
    unknown acceleration of up to ``max_acceleration`` [m/s^2] and ``max_yaw_acceleration`` [rad/s^2]
    (standard deviations) since the last fused frame adds; a frame within the gate then is fused with
    that covariance (the filter catches up), one outside it is an outlier and skipped. After
    ``reacquire_after`` s without a fused frame, the next frame (re)initialises the filter (yaw kept
    unwrapped: the branch nearest the prediction).
    Output ports (computed from the state and the time only, so no direct feedthrough):
    ``estimated_state`` (6, signals.PlanarState) [x, y, yaw, vx, vy, yaw_rate], the posterior predicted
    from its capture time to the current time at constant velocity, yaw unwrapped (continuous across
    +-pi): the frame's age (the camera's latency, the sampling delay) is predicted away, not lagged
    behind; ``staleness`` (1), the time [s] since the capture of the last frame fused (1e9 before the
    first): frames rejected as outliers count as missing, so a stream of outliers switches the coils
    off like a lost marker.

    Model: white-noise acceleration of spectral density ``acceleration_noise`` [m^2 s^-3] (and
    ``yaw_acceleration_noise`` [rad^2 s^-3]); measurement noise ``position_noise_m`` [m] and
    ``yaw_noise_rad`` [rad]. Looks for a new frame every ``period`` [s]. All these covariances are
    diagonal, so x, y and yaw never couple: the covariance stays three 2x2 blocks (pose, rate) and each
    step of the matrix filter is done in closed form per block, compiled (control._filter_kernels; the same
    numbers as the matrix steps, to rounding). (Re)initialisation: the pose from
    the frame and the velocity unknown, zero with standard deviations ``max_speed`` [m/s] and
    ``max_yaw_rate`` [rad/s], the largest physical rates, so the next frame fixes the velocity (a
    two-point start) whatever the raft does: a raft already turning fast is locked onto at once. (With
    a 0.1 rad/s prior, as before, the yaw innovation of a raft turning faster than about 0.6 rad/s
    outgrew the gate, every later frame was rejected and each re-initialisation reset the rate to 0.)
    The default yaw acceleration noise puts the filter's yaw bandwidth near 3 rad/s (with 2 mrad at
    30 Hz), ten times the controller's yaw bandwidth: at 1e-7 (about 0.9 rad/s) the lag of its yaw rate
    left the yaw loop ringing, and with the camera's angle-dependent yaw errors the ringing grew
    (tests/test_control_stack.py). Sustained angular accelerations above about 0.1 rad/s^2 (a raft
    spinning at 1 rad/s slowed by the water and the coils) build a lag beyond that model's gate: the
    manoeuvre test fuses such a frame after one or a few rejected ones, where before frames were
    rejected for ``reacquire_after`` s, and the coils went off.
    """

    def __init__(self, p_MBo=(0.0, 0.0, 0.0), period=1.0 / 30.0, position_noise_m=2e-4, yaw_noise_rad=2e-3,
                 acceleration_noise=1e-9, yaw_acceleration_noise=1e-5, gate=25.0, reacquire_after=1.0,
                 max_speed=0.05, max_yaw_rate=10.0, max_acceleration=0.02, max_yaw_acceleration=2.0):
        super().__init__()
        check_positives(period=period, position_noise_m=position_noise_m, yaw_noise_rad=yaw_noise_rad,
                        acceleration_noise=acceleration_noise, yaw_acceleration_noise=yaw_acceleration_noise,
                        gate=gate, reacquire_after=reacquire_after, max_speed=max_speed, max_yaw_rate=max_yaw_rate,
                        max_acceleration=max_acceleration, max_yaw_acceleration=max_yaw_acceleration)
        self._p_MBo = np.asarray(p_MBo, dtype=float).reshape(3)
        self._R = np.diag([position_noise_m**2, position_noise_m**2, yaw_noise_rad**2])
        self._r = np.diag(self._R).copy()  # per coordinate [x, y, yaw]
        self._q = np.array([acceleration_noise, acceleration_noise, yaw_acceleration_noise], dtype=float)
        self._initial_rate_variance = np.array([max_speed**2, max_speed**2, max_yaw_rate**2], dtype=float)
        self._max_acceleration = np.array([max_acceleration, max_acceleration, max_yaw_acceleration], dtype=float)
        self._gate, self._reacquire_after = float(gate), float(reacquire_after)
        self._measurement = self.DeclareVectorInputPort("measurement", MEASUREMENT_SIZE)
        # One state group (read and written once per update): [x (6), P (36, row-major), the capture time of
        # the last fused frame, the time of the posterior (-inf: none yet)]
        self._posterior = self.DeclareDiscreteState(np.concatenate([np.zeros(STATE_SIZE),
                                                                    np.eye(STATE_SIZE).reshape(-1), [-np.inf]]))
        self.DeclareVectorOutputPort("estimated_state", STATE_SIZE, self._calc_estimate,
                                     prerequisites_of_calc={self.time_ticket(), self.xd_ticket()})
        self.DeclareVectorOutputPort("staleness", 1, self._calc_staleness,
                                     prerequisites_of_calc={self.time_ticket(), self.xd_ticket()})
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)

    def posterior(self, context):
        """(x (6,) PlanarState, P (6, 6), t [s]): the filter's estimate and covariance at the capture
        time t of the last fused frame (t = -inf before the first)."""
        posterior = context.get_discrete_state(self._posterior).get_value()
        return (posterior[_X].copy(), posterior[_P].reshape(STATE_SIZE, STATE_SIZE).copy(),
                float(posterior[_T_FUSED]))

    def _update(self, context, discrete_state):
        posterior = context.get_discrete_state(self._posterior).get_value()
        out = np.empty(len(posterior))
        if _filter_kernels.planar_filter_step(self._measurement.Eval(context), posterior, self._p_MBo, self._q,
                                              self._r, self._initial_rate_variance, self._max_acceleration,
                                              self._gate, self._reacquire_after, out):
            discrete_state.get_mutable_vector(self._posterior).set_value(out)

    def _calc_estimate(self, context, output):
        # The posterior, predicted from its capture time to the current time (constant velocity).
        posterior = context.get_discrete_state(self._posterior).get_value()
        x, t_fused = posterior[_X].copy(), posterior[_T_FUSED]
        if math.isfinite(t_fused):
            x[PLANAR_POSE] += x[PLANAR_VELOCITY] * max(context.get_time() - t_fused, 0.0)
        output.SetFromVector(x)

    def _calc_staleness(self, context, output):
        t_fused = context.get_discrete_state(self._posterior).get_value()[_T_FUSED]
        output.SetFromVector([context.get_time() - t_fused if math.isfinite(t_fused) else NEVER])
