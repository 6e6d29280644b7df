"""MarkerSensor: an ideal overhead marker sensor (true marker pose plus seeded noise and dropouts)."""

import numpy as np
from pydrake.common.cpp_param import List
from pydrake.common.value import Value
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from drake_eddy.physics.geometry import exp_rotation, matrix_of_quaternion, quaternion_of_matrix, rotation_vector
from drake_eddy.signals import MarkerMeasurement, invalid_measurement, make_measurement

JITTER_STREAM = 0x5717
"""The first entry of the stamp jitter's generator seed (an ideal sensor's and the camera estimator's)."""


class MarkerSensor(LeafSystem):
    """The true pose of a marker frame M fixed on body B, with noise, sampled every 1/``rate_hz`` s.

    Input port ``body_poses``: the MultibodyPlant's ``body_poses`` (``List[RigidTransform]``).
    Output port ``measurement`` (9): signals.MarkerMeasurement; a discrete state (zero-order hold, no
    direct feedthrough), initially invalid.

    Noise per frame: position p_WM + N(0, ``position_noise_m``^2 I3) [m]; orientation R_WM composed
    with the rotation exp([r]x), r ~ N(0, ``rotation_noise_rad``^2 I3) [rad], expressed in the world
    frame; the frame is lost (valid = 0) with probability ``dropout_probability``. Frame k's draws come
    from numpy's generator seeded with (``seed``, k), so a run is reproducible and stateless.
    ``planar``: the body cannot tilt (the water rig's raft on its planar joint), so the rotation noise is
    its yaw part alone, r = (0, 0, r_z): tilt noise would move the object centre p_WM + R_WM p_MBo that
    a smoother computes by |p_MBo| times the tilt (81 um for 2 mrad on the copper sphere's raft), a
    noise the planar rig does not have (the same draws, so positions are those of the 3-D variant).

    ``plant_time_step`` [s]: the step of the discrete plant whose poses the sensor reads, or None (a
    continuous plant, or steps on which every frame falls). A discrete plant holds over each step the
    state of the step's end, so a frame sampled between steps would show the pose of up to one step
    later than its stamp. The sensor then also samples the pose at every step (simultaneously with the
    plant's update, so it sees the state at that time) and a frame at t interpolates between the pose
    of the last step t_m and the held one, which is that of t_m + h: p = p_m + s (p_h - p_m),
    R = exp(s log(R_h R_m^T)) R_m with s = (t - t_m) / h, the discrete plant's own constant-velocity
    motion over a step. The frame then shows the pose at its stamp.
    ``blackouts``: (start [s], duration [s]) pairs during which every frame is lost (fault injection).
    ``stamp_jitter_s`` [s]: exposure jitter, the frame's stamp t_capture in error against the time whose
    pose it shows by N(0, ``stamp_jitter_s``^2), clipped to +-half a period (from a generator seeded
    with (JITTER_STREAM, ``seed``, frame), so the other draws are those without jitter).
    """

    def __init__(self, body_index, X_BM=RigidTransform(), rate_hz=30.0, position_noise_m=0.0,
                 rotation_noise_rad=0.0, dropout_probability=0.0, seed=0, planar=False, plant_time_step=None,
                 blackouts=(), stamp_jitter_s=0.0):
        super().__init__()
        for name, value in (("position_noise_m", position_noise_m), ("rotation_noise_rad", rotation_noise_rad)):
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz must be finite and > 0, got {rate_hz!r}")
        if not 0 <= dropout_probability < 1:
            raise ValueError(f"dropout_probability must be in [0, 1), got {dropout_probability!r}")
        if plant_time_step is not None and not (np.isfinite(plant_time_step) and plant_time_step > 0):
            raise ValueError(f"plant_time_step must be None or finite and > 0, got {plant_time_step!r}")
        self._body_index = int(body_index)
        self._X_BM = X_BM
        self._period = 1.0 / rate_hz
        self._sigma_p = float(position_noise_m)
        self._sigma_r = float(rotation_noise_rad)
        self._dropout = float(dropout_probability)
        self._seed = int(seed)
        if not (np.isfinite(stamp_jitter_s) and stamp_jitter_s >= 0):
            raise ValueError(f"stamp_jitter_s must be finite and >= 0, got {stamp_jitter_s!r}")
        self._jitter = float(stamp_jitter_s)
        self._blackouts = [(float(start), float(start) + float(duration)) for start, duration in blackouts]
        self._rotation_axes = np.array([0.0, 0.0, 1.0]) if planar else np.ones(3)
        self._poses = self.DeclareAbstractInputPort("body_poses", Value[List[RigidTransform]]())
        self._state = self.DeclareDiscreteState(invalid_measurement())
        self.DeclareStateOutputPort("measurement", self._state)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self._step = None if plant_time_step is None else float(plant_time_step)
        if self._step is not None:  # [t_m (-inf: none yet), p_WM (3), quaternion (4)] at the last plant step
            self._at_step = self.DeclareDiscreteState(np.array([-np.inf, 0, 0, 0, 1, 0, 0, 0]))
            self.DeclarePeriodicDiscreteUpdateEvent(self._step, 0.0, self._sample_step)

    def _marker_pose(self, context):
        """(p_WM (3,), R_WM (3, 3)) now; with a plant step, interpolated to the current time."""
        X_WM = self._poses.Eval(context)[self._body_index].multiply(self._X_BM)
        p, R = X_WM.translation(), X_WM.rotation().matrix()
        if self._step is None:
            return p, R
        t_m, *memory = context.get_discrete_state(self._at_step).get_value()
        if not np.isfinite(t_m):
            return p, R
        s = float(np.clip((context.get_time() - t_m) / self._step, 0.0, 1.0))
        p_m, R_m = np.array(memory[:3]), matrix_of_quaternion(memory[3:])
        return p_m + s * (p - p_m), exp_rotation(s * rotation_vector(R @ R_m.T)) @ R_m

    def _sample_step(self, context, discrete_state):
        X_WM = self._poses.Eval(context)[self._body_index].multiply(self._X_BM)
        discrete_state.get_mutable_vector(self._at_step).set_value(
            [context.get_time(), *X_WM.translation(), *quaternion_of_matrix(X_WM.rotation().matrix())])

    def _update(self, context, discrete_state):
        t = context.get_time()
        frame = int(round(t / self._period))
        rng = np.random.default_rng([self._seed, frame])
        out = discrete_state.get_mutable_vector(self._state)
        blacked_out = any(start <= t < end for start, end in self._blackouts)
        if rng.uniform() < self._dropout or blacked_out:
            lost = MarkerMeasurement(context.get_discrete_state(self._state).get_value().copy())
            lost.valid = 0.0
            out.set_value(lost[:])
            return
        p_WM, R_WM = self._marker_pose(context)
        R_WM = exp_rotation(self._sigma_r * self._rotation_axes * rng.standard_normal(3)) @ R_WM
        p_WM = p_WM + self._sigma_p * rng.standard_normal(3)
        stamp = t
        if self._jitter > 0:
            draw = np.random.default_rng([JITTER_STREAM, self._seed, frame]).standard_normal()
            stamp = t + float(np.clip(self._jitter * draw, -0.5 * self._period, 0.5 * self._period))
        out.set_value(make_measurement(True, stamp, p_WM, quaternion_of_matrix(R_WM)))
