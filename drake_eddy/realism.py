"""The simulated rig's non-idealities: the ``realism`` section of a scenario and what it implies.

Everything here is off by default. A scenario's values (``rig``, ``drag``, ``object``, ``sensor``) are
what the lab knows: its calibration, which the control stack uses. ``realism`` says how the simulated
truth differs from it and what the rig does that an ideal one would not:

- ``calibration_errors`` (CalibrationErrorsConfig): the true coil gains, coil axes and positions, water
  drag and the object's place in the raft differ from the scenario's by seeded random errors
  (``truth_errors``); the sim station is built from the truth, the control stack from the scenario.
- ``coils`` (CoilRealismConfig): the amplifiers' current noise (the windings' voltage limit is a rig
  property: ``rig.electrical``; the current loop's lag is ``rig.current_lag_time_constant``).
- ``camera`` (CameraRealismConfig): latency, exposure jitter and lens distortion (dropped frames:
  ``sensor.dropout_probability``, for both sensor kinds).
- ``water`` (WaterConfig): a slow random disturbance force and torque, and the raft's tilt.

The draws use numpy generators seeded with (a stream constant, ``scenario.seed``, ...), so a scenario
and its seed fix the truth; nothing here imports pydrake.
"""

import math
from dataclasses import dataclass, field
from typing import List

import numpy as np

from drake_eddy.physics.geometry import exp_rotation

CALIBRATION_STREAM = 0xCA1B
"""The first entry of the calibration errors' generator seed (keeps the draws apart from the others)."""


@dataclass
class CalibrationErrorsConfig:
    """How far the true rig is from the scenario's (the calibrated) values, as standard deviations of
    seeded random errors drawn once per run (``truth_errors``).

    ``coil_gain_std``: relative error of each coil's gain (true gain matrix = exp(e) times the believed,
    e ~ N(0, std^2), one per coil); ``coil_axis_std_deg`` [deg]: each coil frame's misalignment (a
    rotation vector with N(0, std^2) components, world frame); ``coil_position_std_m`` [m]: each dipole
    centre's error, per axis; ``drag_std``: relative error of each drag coefficient (log-normal like the
    gain); ``object_offset_std_m`` [m]: the object centre's offset from the raft's axis, per horizontal
    axis (the raft frame), the controller believing it centred.

    Suggested values (the Realistic scenarios): 1% gain, 1 deg axis, 1 mm position, the residuals
    ``drake-eddy calibrate-coils`` leaves (0.5% gain from 60 samples per coil, tests/calibration; the
    rest assumed); 10% drag (``identify-drag`` on a coast-down determines each term to a few percent, a
    tracking run's quadratic term is left at its prior: assumed); 1 mm object offset (assumed: a
    hand-placed object)."""
    coil_gain_std: float = 0.0
    coil_axis_std_deg: float = 0.0
    coil_position_std_m: float = 0.0
    drag_std: float = 0.0
    object_offset_std_m: float = 0.0


@dataclass
class CoilRealismConfig:
    """``current_noise_a`` [A]: the standard deviation of the amplifiers' current noise per update of the
    coil stage (systems.coil_array.CoilArray). Suggested 0.05 A (assumed: 0.3% of the 15 A range)."""
    current_noise_a: float = 0.0


@dataclass
class CameraRealismConfig:
    """The camera's timing and lens.

    ``latency_s`` [s]: from a frame's exposure to its measurement being available to the control stack
    (0: the ideal sensor's frames at once, the rendered camera's half a period after capture, as
    before). Frames keep the stamp of their capture: the stack knows the latency (a lab measures it), and
    its smoother fuses each frame at its capture time. Suggested 0.1 s (assumed: a USB camera and
    detection, 3 frames at 30 fps).
    ``exposure_jitter_s`` [s]: the standard deviation of the error of a frame's stamp against its true
    exposure time (the host stamps a frame by its arrival; transfer and scheduling jitter), clipped to
    +-half a frame period. Suggested 0.003 s (assumed).
    ``distortion``: the true lens's OpenCV distortion coefficients [k1, k2, p1, p2(, k3)] applied to the
    rendered image (systems.lens_distortion.LensDistortion); the estimator undistorts with
    ``sensor.calibration_file`` (without one it assumes no distortion). Empty: a pinhole camera. Rendered
    camera only. Suggested [-0.12, 0.05, 0.0005, -0.0003, 0.0] (assumed: a typical webcam lens, a few
    pixels at the image corners)."""
    latency_s: float = 0.0
    exposure_jitter_s: float = 0.0
    distortion: List[float] = field(default_factory=list)


@dataclass
class WaterConfig:
    """The water's slow motion (systems.water_disturbance.WaterDisturbance, systems.raft_tilt.RaftTilt),
    each an Ornstein-Uhlenbeck process (stationary from t = 0, seeded).

    ``force_std_n`` [N] per horizontal axis and ``torque_std_nm`` [N m] about z, with the correlation
    time ``time_constant_s`` [s]: the disturbance on the raft. Suggested 2e-6 N and 2e-8 N m over 30 s
    (assumed: convection currents of about 0.1 mm/s against the raft's linear drag of 0.02 N s/m, and a
    vorticity of 1 mrad/s against its 2e-5 N m s: a tenth of the eddy forces of a square run).
    ``tilt_std_rad`` [rad] per horizontal axis (roll and pitch about the raft's centre) with
    ``tilt_time_constant_s`` [s]: the raft tilts; the plant stays planar, the tilt shows in the marker
    pose the ideal sensor sees and in where the object is for the eddy wrench (RaftTilt). Suggested
    0.002 rad over 5 s (assumed: ripples and menisci).
    ``period_s`` [s]: the processes' update period."""
    force_std_n: float = 0.0
    torque_std_nm: float = 0.0
    time_constant_s: float = 30.0
    tilt_std_rad: float = 0.0
    tilt_time_constant_s: float = 5.0
    period_s: float = 0.1


@dataclass
class RealismConfig:
    """The non-idealities of the simulated rig (see the module's docstring); all off by default."""
    calibration_errors: CalibrationErrorsConfig = field(default_factory=CalibrationErrorsConfig)
    coils: CoilRealismConfig = field(default_factory=CoilRealismConfig)
    camera: CameraRealismConfig = field(default_factory=CameraRealismConfig)
    water: WaterConfig = field(default_factory=WaterConfig)


def realism_problems(scenario):
    """The semantic problems (list of strings, dotted keys) of ``scenario.realism``."""
    r = scenario.realism
    problems = []
    values = {f"calibration_errors.{k}": v for k, v in vars(r.calibration_errors).items()}
    values.update({"coils.current_noise_a": r.coils.current_noise_a, "camera.latency_s": r.camera.latency_s,
                   "camera.exposure_jitter_s": r.camera.exposure_jitter_s, "water.force_std_n": r.water.force_std_n,
                   "water.torque_std_nm": r.water.torque_std_nm, "water.tilt_std_rad": r.water.tilt_std_rad})
    for key, value in values.items():
        if not (math.isfinite(value) and value >= 0):
            problems.append(f"realism.{key}: must be finite and >= 0, got {value!r}")
    for key in ("time_constant_s", "tilt_time_constant_s", "period_s"):
        value = getattr(r.water, key)
        if not (math.isfinite(value) and value > 0):
            problems.append(f"realism.water.{key}: must be finite and > 0, got {value!r}")
    if r.camera.distortion and (len(r.camera.distortion) not in (4, 5, 8)
                                or not all(math.isfinite(v) for v in r.camera.distortion)):
        problems.append(f"realism.camera.distortion: needs 4, 5 or 8 finite OpenCV coefficients [k1, k2, p1, p2, "
                        f"k3, ...], got {r.camera.distortion!r}")
    if r.camera.distortion and scenario.sensor.kind != "rendered":
        problems.append("realism.camera.distortion: the lens distorts the rendered camera's images; the ideal "
                        "sensor has none (set sensor.kind: rendered)")
    if scenario.raft.variant != "planar" and (r.water.force_std_n or r.water.torque_std_nm or r.water.tilt_std_rad):
        problems.append("realism.water: the water moves the planar raft; the free variant has no water")
    return problems


@dataclass(frozen=True)
class TruthErrors:
    """The drawn calibration errors of a scenario (``truth_errors``): per coil the ``gain_factors`` (N,)
    (true gain = factor x believed), the axis misalignments ``axis_rotations`` (N, 3, 3) (R_err, world:
    a realised dipole's true axis is R_err times the reported one) and the ``position_offsets`` (N, 3)
    [m] (true centre - believed); the ``drag_factors`` {term: factor} and the object centre's
    ``object_offset`` (3,) [m] in the raft frame (true - believed, z = 0)."""
    gain_factors: np.ndarray
    axis_rotations: np.ndarray
    position_offsets: np.ndarray
    drag_factors: dict
    object_offset: np.ndarray

    @property
    def any_dipole_error(self):
        """True if a realised dipole differs from the reported one (a gain or an axis error)."""
        return bool(np.any(self.gain_factors != 1.0) or np.any(self.axis_rotations != np.eye(3)))


DRAG_TERMS = ("linear", "quadratic", "angular_linear", "angular_quadratic")


def truth_errors(scenario):
    """The TruthErrors of ``scenario`` (its ``realism.calibration_errors`` and ``seed``): every draw is
    made whatever the standard deviations (a zero std gives no error), from one generator seeded with
    (CALIBRATION_STREAM, seed), in a fixed order: gains, axes, positions (per coil), drag (per term),
    the object offset; so one error source's draws do not depend on the others being on."""
    c = scenario.realism.calibration_errors
    n = len(scenario.rig.coils)
    rng = np.random.default_rng([CALIBRATION_STREAM, int(scenario.seed)])
    gain = np.exp(c.coil_gain_std * rng.standard_normal(n))
    axis_vectors = np.radians(c.coil_axis_std_deg) * rng.standard_normal((n, 3))
    rotations = np.array([exp_rotation(r) if np.any(r) else np.eye(3) for r in axis_vectors])
    positions = c.coil_position_std_m * rng.standard_normal((n, 3))
    drag = dict(zip(DRAG_TERMS, np.exp(c.drag_std * rng.standard_normal(len(DRAG_TERMS)))))
    offset = np.array([*(c.object_offset_std_m * rng.standard_normal(2)), 0.0])
    return TruthErrors(gain, rotations, positions, {k: float(v) for k, v in drag.items()}, offset)


def true_coil_positions(scenario):
    """The true dipole centres p_WC (N, 3) [m]: the scenario's plus the drawn position errors."""
    from drake_eddy.rig import coil_positions

    return coil_positions(scenario.rig) + truth_errors(scenario).position_offsets


def true_drag(scenario):
    """The true drag coefficients {term: value} (DRAG_TERMS): the scenario's times the drawn factors."""
    factors = truth_errors(scenario).drag_factors
    return {term: getattr(scenario.drag, term) * factors[term] for term in DRAG_TERMS}


def true_object_offset_in_marker(scenario):
    """p_MBo [m] (3,) of the true object centre in the marker frame: rig.object_offset_in_marker (the
    believed, centred object) plus the drawn offset."""
    from drake_eddy.rig import object_offset_in_marker

    return object_offset_in_marker(scenario.object.shape) + truth_errors(scenario).object_offset


def camera_delays(period, latency_s):
    """How the rendered camera realises a latency: (extra_holds, read_offset [s], capture_delay [s]).

    The camera samples a frame every ``period`` s at t_k = k period; ``extra_holds`` zero-order holds
    after its own delay each frame by whole periods, and the estimator reads every period at
    ``read_offset`` in [0, period) and stamps the frame read at t with t - ``capture_delay``: the
    frame's age, ``latency_s`` = extra_holds period + read_offset. ``latency_s`` 0: the earlier
    pipeline, read and stamped half a period after capture (0, period / 2, period / 2)."""
    if not (math.isfinite(period) and period > 0):
        raise ValueError(f"period must be finite and > 0, got {period!r}")
    if not (math.isfinite(latency_s) and latency_s >= 0):
        raise ValueError(f"latency_s must be finite and >= 0, got {latency_s!r}")
    if latency_s == 0:
        return 0, 0.5 * period, 0.5 * period
    holds = int(math.floor(latency_s / period + 1e-9))
    offset = max(0.0, latency_s - holds * period)
    if offset < 1e-9 * period:
        offset = 0.0
    return holds, offset, holds * period + offset
