"""MarkerSensor: an ideal overhead marker sensor (true marker pose plus seeded noise and dropouts)."""

import numpy as np
from pydrake.common.cpp_param import List
from pydrake.common.value import Value
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from drake_eddy.physics import _kernels
from drake_eddy.signals import MarkerMeasurement, invalid_measurement, make_measurement

_NO_DRAWS, _NO_MEMORY = np.zeros(0), np.full(8, -np.inf)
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
    ``truth_output``: also an output port ``truth_measurement`` (9), the same frames without noise,
    dropouts, blackouts or jitter (valid from the first frame, stamped with the frame's time): what a
    second, noise-free MarkerSensor would give, from the same samples of the plant (one system instead
    of two reading and interpolating the same poses).
    """

    def __init__(self, body_index, X_BM=RigidTransform(), rate_hz=30.0, position_noise_m=0.0,
                 rotation_noise_rad=0.0, dropout_probability=0.0, seed=0, planar=False, plant_time_step=None,
                 blackouts=(), stamp_jitter_s=0.0, truth_output=False):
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
        self._random = self._sigma_p > 0 or self._sigma_r > 0 or self._dropout > 0
        if not (np.isfinite(stamp_jitter_s) and stamp_jitter_s >= 0):
            raise ValueError(f"stamp_jitter_s must be finite and >= 0, got {stamp_jitter_s!r}")
        self._jitter = float(stamp_jitter_s)
        self._blackouts = [(float(start), float(start) + float(duration)) for start, duration in blackouts]
        self._rotation_axes = np.array([0.0, 0.0, 1.0]) if planar else np.ones(3)
        self._poses = self.DeclareAbstractInputPort("body_poses", Value[List[RigidTransform]]())
        self._state = self.DeclareDiscreteState(invalid_measurement())
        self.DeclareStateOutputPort("measurement", self._state)
        self._truth = None
        if truth_output:
            self._truth = self.DeclareDiscreteState(invalid_measurement())
            self.DeclareStateOutputPort("truth_measurement", self._truth)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self._step = None if plant_time_step is None else float(plant_time_step)
        if self._step is not None:  # [t_m (-inf: none yet), p_WM (3), quaternion (4)] at the last plant step
            self._at_step = self.DeclareDiscreteState(np.array([-np.inf, 0, 0, 0, 1, 0, 0, 0]))
            self.DeclarePeriodicDiscreteUpdateEvent(self._step, 0.0, self._sample_step)

    def _frame(self, context, draws=_NO_DRAWS):
        """(truth, measured), each (7,) [p_WM (3), q_WM (4)]: the pose at the current time (interpolated
        from the last plant step with a plant step) and the same with the noise of ``draws`` (6,) [rotation
        (3), position (3)] standard normals (empty: none). physics._kernels.marker_frame."""
        X_WM = self._poses.Eval(context)[self._body_index].multiply(self._X_BM)
        memory = context.get_discrete_state(self._at_step).get_value() if self._step is not None else _NO_MEMORY
        truth, measured = np.empty(7), np.empty(7)
        _kernels.marker_frame(X_WM.translation(), X_WM.rotation().ToQuaternion().wxyz(), memory, context.get_time(),
                              self._step or 0.0, draws, self._sigma_p, self._sigma_r, self._rotation_axes, truth,
                              measured)
        return truth, measured

    def _sample_step(self, context, discrete_state):
        X_WM = self._poses.Eval(context)[self._body_index].multiply(self._X_BM)
        memory = np.empty(8)
        memory[0], memory[1:4] = context.get_time(), X_WM.translation()
        memory[4:] = X_WM.rotation().ToQuaternion().wxyz()
        discrete_state.get_mutable_vector(self._at_step).set_value(memory)

    def _update(self, context, discrete_state):
        t = context.get_time()
        frame = int(round(t / self._period))
        out = discrete_state.get_mutable_vector(self._state)
        lost = any(start <= t < end for start, end in self._blackouts)
        # Frame k's draws (a noise-free sensor without dropouts needs none): dropout, rotation, position.
        rng = np.random.default_rng([self._seed, frame]) if self._random else None
        if rng is not None:
            lost = rng.uniform() < self._dropout or lost
        if self._truth is not None or not lost:
            # the rotation draws, then the position draws (one call: the same stream as two of 3)
            draws = rng.standard_normal(6) if rng is not None and not lost else _NO_DRAWS
            truth, measured = self._frame(context, draws)
        if self._truth is not None:
            discrete_state.get_mutable_vector(self._truth).set_value(make_measurement(True, t, truth[:3], truth[3:]))
        if lost:
            lost = MarkerMeasurement(context.get_discrete_state(self._state).get_value().copy())
            lost.valid = 0.0
            out.set_value(lost[:])
            return
        stamp = t
        if self._jitter > 0:
            draw = np.random.default_rng([JITTER_STREAM, self._seed, frame]).standard_normal()
            stamp = t + float(np.clip(self._jitter * draw, -0.5 * self._period, 0.5 * self._period))
        out.set_value(make_measurement(True, stamp, measured[:3], measured[3:]))
