"""MarkerSensor: an ideal overhead marker sensor (true marker pose plus seeded noise and dropouts)."""

import numpy as np
from pydrake.common.cpp_param import List
from pydrake.common.value import Value
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.common.eigen_geometry import AngleAxis, Quaternion
from pydrake.systems.framework import LeafSystem

MEASUREMENT_SIZE = 9
"""A marker measurement: [valid, t_capture, x, y, z, qw, qx, qy, qz]: the marker frame M's pose X_WM in
the world (position [m], unit quaternion), captured at t_capture [s]. valid = 0: no detection this
frame; the pose fields then repeat the last valid pose (consumers must check ``valid``)."""


def exp_rotation(r):
    """The RotationMatrix exp([r]x) of a rotation vector r (3,) [rad]."""
    angle = np.linalg.norm(r)
    return RotationMatrix(AngleAxis(angle, np.asarray(r) / angle)) if angle > 1e-15 else RotationMatrix()


def yaw_of(R):
    """Yaw [rad] about the world z axis of a rotation (RotationMatrix or 3x3 array)."""
    R = R.matrix() if isinstance(R, RotationMatrix) else np.asarray(R)
    return float(np.arctan2(R[1, 0], R[0, 0]))


def measurement_pose(measurement):
    """X_WM (RigidTransform) from a measurement vector (its quaternion is normalised)."""
    q = np.asarray(measurement[5:9], dtype=float)
    return RigidTransform(Quaternion(q / np.linalg.norm(q)), np.asarray(measurement[2:5], dtype=float))


def pose_measurement(valid, t_capture, X_WM):
    """The measurement vector for pose ``X_WM`` captured at ``t_capture``."""
    q = X_WM.rotation().ToQuaternion()
    return np.array([float(valid), t_capture, *X_WM.translation(), q.w(), q.x(), q.y(), q.z()])


class MarkerSensor(LeafSystem):
    """The true pose of a marker frame M fixed on body B, with noise, sampled every 1/``rate_hz`` s.

    Input port ``body_poses``: the MultibodyPlant's ``body_poses`` (``List[RigidTransform]``).
    Output port ``measurement`` (9): see ``MEASUREMENT_SIZE``; a discrete state (zero-order hold, no
    direct feedthrough), initially invalid.

    Noise per frame: position p_WM + N(0, ``position_noise_m``^2 I3) [m]; orientation R_WM composed
    with the rotation exp([r]x), r ~ N(0, ``rotation_noise_rad``^2 I3) [rad], expressed in the world
    frame; the frame is lost (valid = 0) with probability ``dropout_probability``. Frame k's draws come
    from numpy's generator seeded with (``seed``, k), so a run is reproducible and stateless.
    """

    def __init__(self, body_index, X_BM=RigidTransform(), rate_hz=30.0, position_noise_m=0.0,
                 rotation_noise_rad=0.0, dropout_probability=0.0, seed=0):
        super().__init__()
        for name, value in (("position_noise_m", position_noise_m), ("rotation_noise_rad", rotation_noise_rad)):
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz must be finite and > 0, got {rate_hz!r}")
        if not 0 <= dropout_probability < 1:
            raise ValueError(f"dropout_probability must be in [0, 1), got {dropout_probability!r}")
        self._body_index = int(body_index)
        self._X_BM = X_BM
        self._period = 1.0 / rate_hz
        self._sigma_p = float(position_noise_m)
        self._sigma_r = float(rotation_noise_rad)
        self._dropout = float(dropout_probability)
        self._seed = int(seed)
        self._poses = self.DeclareAbstractInputPort("body_poses", Value[List[RigidTransform]]())
        initial = np.zeros(MEASUREMENT_SIZE)
        initial[5] = 1.0  # identity quaternion, invalid
        state = self.DeclareDiscreteState(initial)
        self.DeclareStateOutputPort("measurement", state)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)

    def _update(self, context, discrete_state):
        t = context.get_time()
        frame = int(round(t / self._period))
        rng = np.random.default_rng([self._seed, frame])
        previous = context.get_discrete_state_vector().value()
        if rng.uniform() < self._dropout:
            lost = previous.copy()
            lost[0] = 0.0
            discrete_state.set_value(lost)
            return
        X_WM = self._poses.Eval(context)[self._body_index].multiply(self._X_BM)
        R_noise = exp_rotation(self._sigma_r * rng.standard_normal(3))
        noisy = RigidTransform(R_noise.multiply(X_WM.rotation()),
                               X_WM.translation() + self._sigma_p * rng.standard_normal(3))
        discrete_state.set_value(pose_measurement(True, t, noisy))
