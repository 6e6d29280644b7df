"""Reference poses for the free object in six degrees of freedom (the microgravity variant; pure numpy).

World frame W, SI units: the object centre's position p_WB [m], velocity [m/s] and acceleration
[m/s^2]; its orientation R_WB (3x3 rotation matrix), angular velocity w_WB [rad/s] and angular
acceleration [rad/s^2], both in the world frame.

A ``PoseTrajectory`` is a chain of rest-to-rest legs between poses. On a leg from (p0, R0) to
(p1, R1) the object moves along the straight line and turns about the one fixed world axis of
phi = log(R1 R0^T) (the shortest rotation, |phi| <= pi) together, both driven by one path parameter
u(t) in [0, 1]:

    p = p0 + u (p1 - p0),   R = exp(u [phi]x) R0,   v = u' (p1 - p0),   w = u' phi,
    a = u'' (p1 - p0),      alpha = u'' phi

(w = u' phi exactly: exp(u [phi]x) turns about a fixed axis). u follows the planar trajectories'
rest-to-rest profile (trapezoidal rate with sine-squared blends, drake_eddy.control.trajectories) over
a distance of 1, with the cruise rate and the peak acceleration the largest that keep |v| <= ``speed``,
|w| <= ``angular_speed``, |a| <= ``max_acceleration`` and |alpha| <= ``max_angular_acceleration``: the
leg takes as long as the slower of its translation and its rotation. A hold keeps one pose for a given
time. Times are clamped to [0, duration]: before 0 the first pose, after the end the last, at rest.

``Detumble`` is not a function of time: bring the angular velocity to zero, then hold the attitude
reached at ``position`` (None: where the object is first seen); the controller latches that attitude
(systems.spatial_wrench_controller).

Invalid input raises ValueError naming the argument.
"""

from dataclasses import dataclass

import numpy as np

from drake_eddy.control.trajectories import _positive_scalar, _profile, _profile_parameters
from drake_eddy.physics.geometry import exp_rotation, quaternion_of_matrix, rotation_vector, rpy_matrix

_SAME_POSE = 1e-12  # [m] and [rad]: consecutive waypoints closer than this are one pose


def _vector(name, value, size):
    """``value`` as a finite (size,) float array; ValueError naming ``name`` otherwise."""
    array = np.asarray(value, dtype=float)
    if array.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return array


def _rotation(name, value):
    """``value`` as a 3x3 rotation matrix; ValueError naming ``name`` unless it is one (to 1e-9)."""
    R = np.asarray(value, dtype=float)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise ValueError(f"{name} must be a finite 3x3 rotation matrix, got shape {R.shape}")
    if not (np.allclose(R @ R.T, np.eye(3), atol=1e-9) and np.linalg.det(R) > 0):
        raise ValueError(f"{name} must be a rotation matrix (orthonormal, det +1)")
    return R


@dataclass(frozen=True, eq=False)
class PoseReference:
    """The reference at one time ((3,) vectors, ``rotation`` 3x3) or at T times ((T, 3), (T, 3, 3)):
    ``position`` p_WB [m], ``velocity`` [m/s], ``acceleration`` [m/s^2], ``rotation`` R_WB,
    ``angular_velocity`` w_WB [rad/s] and ``angular_acceleration`` [rad/s^2], world frame."""
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    rotation: np.ndarray
    angular_velocity: np.ndarray
    angular_acceleration: np.ndarray

    @property
    def quaternion(self):
        """R_WB as unit quaternions [w, x, y, z] (w >= 0), (4,) or (T, 4)."""
        if self.rotation.ndim == 2:
            return quaternion_of_matrix(self.rotation)
        return np.array([quaternion_of_matrix(R) for R in self.rotation]).reshape(-1, 4)


class PoseTrajectory:
    """A chain of rest-to-rest legs and holds between poses (module docstring). Build it with
    ``from_waypoints`` or ``hold``. Immutable."""

    def __init__(self, legs, positions, rotations):
        """``legs``: dicts (p0 (3,), dp (3,), R0 (3, 3), phi (3,), duration, blend, peak, accel); the
        profile's u runs over [0, 1]; a hold has dp = phi = 0 and accel = 0. Internal."""
        if not legs:
            raise ValueError("legs must not be empty")
        self._durations = np.array([leg["duration"] for leg in legs], dtype=float)
        self._t0 = np.concatenate([[0.0], np.cumsum(self._durations)])
        self._p0 = np.array([leg["p0"] for leg in legs], dtype=float).reshape(-1, 3)
        self._dp = np.array([leg["dp"] for leg in legs], dtype=float).reshape(-1, 3)
        self._R0 = np.array([leg["R0"] for leg in legs], dtype=float).reshape(-1, 3, 3)
        self._phi = np.array([leg["phi"] for leg in legs], dtype=float).reshape(-1, 3)
        self._blend = np.array([leg["blend"] for leg in legs], dtype=float)
        self._peak = np.array([leg["peak"] for leg in legs], dtype=float)
        self._accel = np.array([leg["accel"] for leg in legs], dtype=float)
        self._distance = np.where(self._accel > 0, 1.0, 0.0)
        self._positions = np.asarray(positions, dtype=float).reshape(-1, 3)
        self._rotations = np.asarray(rotations, dtype=float).reshape(-1, 3, 3)
        for array in (self._durations, self._t0, self._p0, self._dp, self._R0, self._phi, self._blend, self._peak,
                      self._accel, self._distance, self._positions, self._rotations):
            array.flags.writeable = False

    @classmethod
    def from_waypoints(cls, positions, rotations, speed, angular_speed, max_acceleration,
                       max_angular_acceleration=None):
        """Rest-to-rest legs through the poses (``positions`` (N, 3) [m], ``rotations`` (N, 3, 3) R_WB),
        each leg moving and turning together (module docstring). ``speed`` [m/s], ``angular_speed``
        [rad/s], ``max_acceleration`` [m/s^2] and ``max_angular_acceleration`` [rad/s^2] (default
        ``angular_speed * max_acceleration / speed``: the turn's blends as long as the move's) bound
        every leg. Consecutive equal poses are merged; fewer than 2 distinct poses raise ValueError."""
        speed = _positive_scalar("speed", speed)
        angular_speed = _positive_scalar("angular_speed", angular_speed)
        max_acceleration = _positive_scalar("max_acceleration", max_acceleration)
        if max_angular_acceleration is None:
            max_angular_acceleration = angular_speed * max_acceleration / speed
        max_angular_acceleration = _positive_scalar("max_angular_acceleration", max_angular_acceleration)
        positions = np.asarray(positions, dtype=float)
        if positions.ndim != 2 or positions.shape[1] != 3 or not np.all(np.isfinite(positions)):
            raise ValueError(f"positions must be a finite (N, 3) array, got shape {positions.shape}")
        rotations = np.asarray(rotations, dtype=float)
        if rotations.shape != (len(positions), 3, 3):
            raise ValueError(f"rotations must have shape ({len(positions)}, 3, 3), got {rotations.shape}")
        rotations = np.array([_rotation(f"rotations[{i}]", R) for i, R in enumerate(rotations)]).reshape(-1, 3, 3)
        legs, kept_p, kept_R = [], positions[:1], rotations[:1]
        for p1, R1 in zip(positions[1:], rotations[1:]):
            p0, R0 = kept_p[-1], kept_R[-1]
            dp, phi = p1 - p0, rotation_vector(R1 @ R0.T)
            length, angle = np.linalg.norm(dp), np.linalg.norm(phi)
            if length <= _SAME_POSE and angle <= _SAME_POSE:
                continue
            rate = min(speed / length if length > 0 else np.inf, angular_speed / angle if angle > 0 else np.inf)
            accel = min(max_acceleration / length if length > 0 else np.inf,
                        max_angular_acceleration / angle if angle > 0 else np.inf)
            duration, blend, peak = _profile_parameters(1.0, rate, accel)
            legs.append(dict(p0=p0, dp=dp, R0=R0, phi=phi, duration=duration, blend=blend, peak=peak, accel=accel))
            kept_p, kept_R = np.vstack([kept_p, p1]), np.concatenate([kept_R, R1[None]])
        if not legs:
            raise ValueError("positions and rotations must hold at least 2 distinct poses")
        return cls(legs, kept_p, kept_R)

    @classmethod
    def hold(cls, position, rotation, duration):
        """Hold the pose (``position`` (3,) [m], ``rotation`` R_WB) for ``duration`` [s] >= 0."""
        position = _vector("position", position, 3)
        rotation = _rotation("rotation", rotation)
        duration = float(np.asarray(duration, dtype=float))
        if not (np.isfinite(duration) and duration >= 0):
            raise ValueError(f"duration must be finite and >= 0, got {duration!r}")
        leg = dict(p0=position, dp=np.zeros(3), R0=rotation, phi=np.zeros(3), duration=duration, blend=0.0,
                   peak=0.0, accel=0.0)
        return cls([leg], position[None], rotation[None])

    @property
    def duration(self):
        """Total time [s]."""
        return float(self._t0[-1])

    @property
    def positions(self):
        """The distinct poses' positions (N, 3) [m], in order (for plotting)."""
        return self._positions

    @property
    def rotations(self):
        """The distinct poses' orientations R_WB (N, 3, 3), in order."""
        return self._rotations

    @property
    def knot_times(self):
        """Leg boundary times (L + 1,) [s]; the object is at rest at each."""
        return self._t0

    def sample(self, t):
        """The PoseReference at time ``t`` [s] (a scalar, clamped to [0, duration])."""
        t = np.asarray(t, dtype=float)
        if t.ndim != 0 or not np.isfinite(t):
            raise ValueError(f"t must be a finite scalar, got {t!r}")
        batch = self.sample_many(t[None])
        return PoseReference(*(np.asarray(getattr(batch, f))[0] for f in PoseReference.__dataclass_fields__))

    def sample_many(self, times):
        """The PoseReference at ``times`` (T,) [s], each clamped to [0, duration]: (T, 3) and (T, 3, 3)."""
        times = np.asarray(times, dtype=float)
        if times.ndim != 1 or not np.all(np.isfinite(times)):
            raise ValueError(f"times must be a finite (T,) array, got shape {times.shape}")
        t = np.clip(times, 0.0, self.duration)
        k = np.clip(np.searchsorted(self._t0, t, side="right") - 1, 0, len(self._durations) - 1)
        tau = np.clip(t - self._t0[k], 0.0, self._durations[k])
        u, du, ddu = _profile(tau, self._durations[k], self._distance[k], self._blend[k], self._peak[k],
                              self._accel[k])
        phi = self._phi[k]
        rotation = np.array([exp_rotation(ui * p) @ R0 for ui, p, R0 in zip(u, phi, self._R0[k])]).reshape(-1, 3, 3)
        return PoseReference(position=self._p0[k] + u[:, None] * self._dp[k], velocity=du[:, None] * self._dp[k],
                             acceleration=ddu[:, None] * self._dp[k], rotation=rotation,
                             angular_velocity=du[:, None] * phi, angular_acceleration=ddu[:, None] * phi)

    def __repr__(self):
        return f"PoseTrajectory(duration={self.duration:.6g} s, legs={len(self._durations)})"


@dataclass(frozen=True)
class Detumble:
    """Despin, then hold the attitude reached, at ``position`` [m] (3,) (None: where the object is
    first seen). Not a function of time: the controller latches the attitude."""
    position: np.ndarray | None = None


def rpy_deg_matrix(rpy_deg):
    """R_WB of roll-pitch-yaw angles [deg] (3,) (Drake's RollPitchYaw: R = Rz(yaw) Ry(pitch) Rx(roll))."""
    return rpy_matrix(np.radians(_vector("rpy_deg", rpy_deg, 3)))


def pose_path(waypoints, speed, angular_speed, max_acceleration, max_angular_acceleration=None):
    """The PoseTrajectory through ``waypoints`` (N, 6) rows [x, y, z (m), roll, pitch, yaw (deg)]."""
    rows = np.asarray(waypoints, dtype=float)
    if rows.ndim != 2 or rows.shape[1] != 6:
        raise ValueError(f"waypoints must have rows [x, y, z, roll_deg, pitch_deg, yaw_deg], got shape {rows.shape}")
    if not np.all(np.isfinite(rows)):
        raise ValueError("waypoints must be finite")
    rotations = np.array([rpy_deg_matrix(row[3:]) for row in rows]).reshape(-1, 3, 3)
    return PoseTrajectory.from_waypoints(rows[:, :3], rotations, speed, angular_speed, max_acceleration,
                                         max_angular_acceleration)


def make_spatial_trajectory(config):
    """The PoseTrajectory (or Detumble) of a scenario's TrajectoryConfig of kind "pose_hold",
    "pose_path" or "detumble" (drake_eddy.scenario.TrajectoryConfig)."""
    rpy = [0.0, 0.0, 0.0] if config.rpy_deg is None else config.rpy_deg
    if config.kind == "pose_hold":
        if config.position is None:
            raise ValueError("position: pose_hold needs the position [x, y, z] to hold")
        return PoseTrajectory.hold(config.position, rpy_deg_matrix(rpy), config.duration)
    if config.kind == "pose_path":
        return pose_path(config.waypoints, config.speed, config.angular_speed, config.max_acceleration,
                         config.max_angular_acceleration)
    if config.kind == "detumble":
        return Detumble(None if config.position is None else _vector("position", config.position, 3))
    raise ValueError(f"trajectory kind must be 'pose_hold', 'pose_path' or 'detumble', got {config.kind!r}")
