"""Typed scenario configuration, loaded from YAML with pydrake's ``yaml_load_typed``.

A scenario file (``diagrams/*.yaml``) is a mapping from scenario names to ``Scenario`` entries, like
Drake's hardware_sim; an entry may start from another with a YAML merge key (``<<: *anchor``).
``load_scenario`` checks every key against the schema first, so an unknown key or a value of the wrong
type is a ``ScenarioError`` naming the key's dotted path, the scenario and the file. Units are SI;
angles in degrees where the field name says ``deg``.
"""

import math
from dataclasses import dataclass, field
from typing import List, Optional

import yaml
from pydrake.common.schema import Rotation, Transform
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.math import RollPitchYaw
from pydrake.systems.analysis import SimulatorConfig
from pydrake.systems.sensors import CameraConfig

from drake_eddy.config_schema import check_schema, read_yaml
from drake_eddy.models_path import project_file
from drake_eddy.physics.bodies import PAPER_OBJECTS
from drake_eddy.realism import RealismConfig, realism_problems
from drake_eddy.rig_config import CoilConfig, RigConfig, rig_problems  # noqa: F401 (CoilConfig: part of the schema)


class ScenarioError(ValueError):
    """A scenario that cannot be loaded or does not make sense; the message names key and file."""


@dataclass
class ObjectConfig:
    """The manipulated object: ``shape`` is a key of ``bodies.PAPER_OBJECTS`` (copper_sphere,
    aluminium_sphere, aluminium_cylinder, copper_cuboid). ``radius`` [m] and ``conductivity`` [S/m]
    are the truth wrench model's sphere parameters; by default the object's own radius (for a
    nonsphere: the radius of the sphere of equal volume) and its material's conductivity. ``model`` is
    the simulator's wrench model: "truth" or "continuous". ``radius_step_time`` [s] and
    ``radius_step_to`` [m]: the true radius changes abruptly then (the wrench model's radius and the
    object body's mass and inertia, a sphere of the material; the paper's design study)."""
    shape: str = "copper_sphere"
    radius: Optional[float] = None
    conductivity: Optional[float] = None
    model: str = "truth"
    radius_step_time: Optional[float] = None
    radius_step_to: Optional[float] = None


@dataclass
class RaftConfig:
    """The floating raft. ``variant``: "planar" (x, y, yaw on the water surface) or "free" (the
    microgravity study: the object alone as a free 6-DOF body, no raft, zero gravity, no drag).
    Initial pose and velocity in the world: ``initial_xy`` [m], ``initial_yaw_deg`` [deg],
    ``initial_velocity`` [vx, vy (m/s), yaw rate (rad/s)]. The free variant's full pose:
    ``initial_position`` [x, y, z] [m] of the object centre (default [initial_xy, the height it would
    hang at under the raft]) and ``initial_rpy_deg`` [roll, pitch, yaw] [deg] (Drake's RollPitchYaw;
    default [0, 0, initial_yaw_deg]); ``initial_spatial_velocity`` [w_x, w_y, w_z, v_x, v_y, v_z]
    (rad/s, m/s, world frame, Drake's SpatialVelocity order; the free object's centre, or on the planar
    raft only w_z, v_x, v_y) replaces ``initial_velocity`` when given."""
    variant: str = "planar"
    initial_xy: List[float] = field(default_factory=lambda: [0.0, 0.0])
    initial_yaw_deg: float = 0.0
    initial_velocity: List[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    initial_position: Optional[List[float]] = None
    initial_rpy_deg: Optional[List[float]] = None
    initial_spatial_velocity: Optional[List[float]] = None


@dataclass
class DragConfig:
    """Water drag on the raft (planar variant): force -(linear + quadratic |v|) v [N] on the in-plane
    velocity v, torque -(angular_linear + angular_quadratic |w_z|) w_z [N m] on the yaw rate.
    Units: N s/m, N s^2/m^2, N m s, N m s^2. The defaults are assumed values ("little drag"), not
    measured ones: the foam raft with the copper sphere (0.32 kg, 1.05e-4 kg m^2) coasts with time
    constants of about 16 s in translation and 5 s in yaw."""
    linear: float = 0.02
    quadratic: float = 0.5
    angular_linear: float = 2e-5
    angular_quadratic: float = 0.0


def _default_camera():
    # 0.56 m above the water, looking straight down (camera z along world -z), 30 fps.
    return CameraConfig(
        width=640, height=480, fps=30.0, name="overhead_camera", renderer_name="overhead_vtk",
        renderer_class="RenderEngineVtk",
        X_PB=Transform(translation=[0.0, 0.0, 0.56], rotation=Rotation(RollPitchYaw([math.pi, 0.0, 0.0]))))


@dataclass
class SensorConfig:
    """How the station sees the raft. ``kind``: "ideal" (the true marker pose plus seeded Gaussian
    noise, ``position_noise_m`` [m] per axis and ``rotation_noise_rad`` [rad] per axis of a rotation
    vector, frames lost with ``dropout_probability``, at ``rate_hz``) or "rendered" (an RgbdSensor
    rendering ``camera``, a Drake CameraConfig, with RenderEngineVtk at ``camera.fps``). On the rig
    (hardware station), "ideal" means marker detections over LCM and "rendered" the camera ``device``
    (an OpenCV VideoCapture index such as "0", or a video file) read in-process at ``camera.fps``, with
    the intrinsics of ``calibration_file`` (an OpenCV YAML from ``drake-eddy calibrate-camera``; None:
    those of ``camera``) and the camera pose ``camera.X_PB``."""
    kind: str = "ideal"
    rate_hz: float = 30.0
    position_noise_m: float = 2e-4
    rotation_noise_rad: float = 2e-3
    dropout_probability: float = 0.0
    camera: CameraConfig = field(default_factory=_default_camera)
    device: str = "0"
    calibration_file: Optional[str] = None


@dataclass
class OpenLoopStep:
    """From ``start`` [s] on (until the next step's start), the coil ``commands``, one row
    [M, w_x, w_y, w_z, f_hz] per coil (missing rows: coil off; no rows: all off)."""
    start: float = 0.0
    commands: List[List[float]] = field(default_factory=list)


@dataclass
class OpenLoopConfig:
    """Fixed coil commands, one row [M, w_x, w_y, w_z, f_hz] per coil (missing rows: coil off), or a
    ``schedule`` of OpenLoopStep (starts increasing; before the first start the ``commands``)."""
    commands: List[List[float]] = field(default_factory=list)
    schedule: List[OpenLoopStep] = field(default_factory=list)


@dataclass
class TrajectoryConfig:
    """The reference for the object centre (drake_eddy.control.trajectories): ``kind`` "square" (edges at
    constant heading, turning in place at the corners to face the next edge), "block_u" (the letter's
    outline at constant heading) or "hold". ``center`` [m], ``size`` [m] (square side, U height),
    cruise ``speed`` [m/s], ``yaw_rate`` [rad/s], ``max_acceleration`` [m/s^2], ``heading_deg`` [deg]
    (the square's first edge direction, the U's constant heading, the hold's yaw), ``duration`` [s]
    (hold and pose_hold).

    The free variant's kinds (drake_eddy.control.spatial_trajectories): "pose_hold" (hold
    ``position`` [x, y, z] [m] and ``rpy_deg`` [3] [deg], default level), "pose_path" (rest to rest
    through ``waypoints``, rows [x, y, z, roll_deg, pitch_deg, yaw_deg], moving and turning together
    along each leg, at most ``speed`` [m/s] and ``angular_speed`` [rad/s], accelerations at most
    ``max_acceleration`` [m/s^2] and ``max_angular_acceleration`` [rad/s^2], default angular_speed *
    max_acceleration / speed) and "detumble" (bring the angular velocity to zero, then hold the attitude
    reached, at ``position``, by default where the object is first seen)."""
    kind: str = "square"
    center: List[float] = field(default_factory=lambda: [0.0, 0.0])
    size: float = 0.1
    speed: float = 5e-4
    yaw_rate: float = 0.02
    max_acceleration: float = 1e-4
    heading_deg: float = 0.0
    duration: float = 60.0
    position: Optional[List[float]] = None
    rpy_deg: Optional[List[float]] = None
    waypoints: List[List[float]] = field(default_factory=list)
    angular_speed: float = 0.05
    max_angular_acceleration: Optional[float] = None


@dataclass
class WrenchGainConfig:
    """Online estimates of the gains between the wrench the coils realise and the one the controller's
    sphere model predicts, one for the yaw torque and one for the planar force (control.wrench_gain;
    systems.wrench_controller divides its request by them): a low-pass filter of ``filter_time`` [s] on
    both sides of the raft's dynamics, least squares forgetting over ``forgetting_time`` [s], a gain
    accepted when its standard error is at most ``max_std``, and kept within ``bounds`` [lo, hi]."""
    filter_time: float = 5.0
    forgetting_time: float = 300.0
    max_std: float = 0.05
    bounds: List[float] = field(default_factory=lambda: [1.0 / 3.0, 3.0])


@dataclass
class AdaptiveConfig:
    """Online estimation of the object's radius and conductivity (drake_eddy.systems.adaptive_estimator):
    ``method`` "gauss_newton", "newton", "gradient" (projected gradient with backtracking, the paper's) or
    "momentum" (control.adaptive.online_step); ``loss`` "acceleration" or "force"; the most recent
    ``window`` samples, each a time window of 2 ``baseline`` s, ``stride`` s apart; box bounds [m] and
    [S/m]; ``estimate_conductivity`` false holds sigma at the controller's belief; ``model_drag``: the
    estimator knows the water drag (the controller's believed drag, ``controller.drag``, by default the
    scenario's drag coefficients, as calibrated on the rig);
    ``max_radius_std`` [m]: a step is taken only when the window determines the radius at least this well;
    ``max_relative_step``: a (Gauss-)Newton step changes each parameter by at most this fraction of its
    value (a trust region that also averages the windows' noise over steps). The estimate starts from
    ``controller.radius`` / ``controller.conductivity``."""
    method: str = "gauss_newton"
    loss: str = "acceleration"
    window: int = 25
    baseline: float = 5.0
    stride: float = 2.0
    model_drag: bool = True
    max_radius_std: float = 1.0e-3
    radius_bounds: List[float] = field(default_factory=lambda: [0.005, 0.06])
    conductivity_bounds: List[float] = field(default_factory=lambda: [1.0e7, 7.0e7])
    estimate_conductivity: bool = True
    max_relative_step: float = 0.1


@dataclass
class SpatialControlConfig:
    """The 6-DOF control stack's own settings (``raft.variant: free``; control_stack._MakeFreeControlStack):
    ``allocator`` "multi_coil" (several coils at once at distinct frequencies within ``freq_bounds_hz``
    [Hz], at least ``min_separation_hz`` apart: control.allocation.allocate_multi) or "continuous" (one
    coil at ``rig.freq_hz``: allocate); ``attitude_bandwidth`` [rad/s], the attitude loop's natural
    frequency (the position loop's is ``controller.position_bandwidth``); detumble: the attitude is
    latched once the estimated |w| stayed below ``detumble_rate_deg_s`` [deg/s] for ``detumble_dwell_s``
    [s]. The pose smoother (systems.free_pose_smoother) models white accelerations of spectral densities
    ``acceleration_noise`` [m^2 s^-3] and ``angular_acceleration_noise`` [rad^2 s^-3]."""
    allocator: str = "multi_coil"
    freq_bounds_hz: List[float] = field(default_factory=lambda: [8.5, 11.5])
    min_separation_hz: float = 1.0
    attitude_bandwidth: float = 0.3
    detumble_rate_deg_s: float = 0.2
    detumble_dwell_s: float = 2.0
    acceleration_noise: float = 1.0e-8
    angular_acceleration_noise: float = 1.0e-5


@dataclass
class ControllerConfig:
    """The control stack: discrete ``period`` [s]; ``allocator`` "continuous" (the paper's: one coil at a
    time), "canonical" (the three-mode baseline of Pham et al.) or "multi_coil" (several coils at once,
    each at its own frequency within ``rig.freq_bounds_hz``, at least 1 Hz apart:
    control.allocation.allocate_multi); PD gains from natural frequencies [rad/s] and a damping
    ratio (defaults 0.15 and 0.3 rad/s, the paper's: the pose smoother's bandwidth, about 0.9 rad/s in
    position with the ideal sensor's 0.2 mm noise and 0.6 rad/s with the camera's 0.5 mm, leaves no
    phase margin for more; at 0.2 and 0.4 rad/s the camera loop rang at about 0.6 rad/s);
    ``torque_weight`` [m^-2], the weight of tau_z against f_x, f_y in the allocation (the planar
    rig weights only these three); ``max_staleness`` [s], the pose age beyond which all coils go off.

    The tracking law (systems.wrench_controller; the paper's controller is PD with the reference's
    feed-forward acceleration, ``feed_forward_drag: false, integral_bandwidth: 0, switch_margin: null``):
    ``feed_forward_drag`` (default true): add the wrench that cancels the believed water drag at the
    reference velocity; ``drag`` (a DragConfig, default null: the scenario's ``drag``, the one the
    simulator applies): the water drag the control stack believes, for the feed-forward and the
    adaptive estimator's drag model (set it to study a raft whose drag is not known exactly);
    ``integral_bandwidth`` [rad/s] (default null: ``integral_bandwidth(scenario)``, 0.1 with pose noise up
    to 0.3 mm and 0.05 above; 0: none; at most min(position_bandwidth,
    yaw_bandwidth)): integral action, the gains placing the closed loop's poles at the PD pair and at
    -integral_bandwidth (wrench_controller.pid_gains), the integral held while the pose is stale or the
    coils are off (by the allocator or the operator), integrating only while the error is within
    ``integral_band`` ([m, rad], default [2e-3, 0.035]) and the rate error within ``integral_rate_band``
    ([m/s, rad/s], default [1e-4, 0.01]: steady tracking, not a raft catching up), and contributing at most
    ``integral_max_acceleration`` ([m/s^2, rad/s^2], default [1e-4, 5e-3], times the believed mass and
    inertia). ``wrench_gain`` (a WrenchGainConfig, on by default; null: off): online estimates of the gains
    between the wrench the coils realise and the one the belief predicts, for the yaw torque and the planar
    force (a nonspherical object realises about 0.58 of the sphere model's torque and 1.2 of its force),
    by which the controller divides its request (planar stack only). ``switch_margin`` (default 0.05; null:
    none): hysteresis in the coil choice of the
    continuous and multi_coil allocators: the last step's coil is kept unless another coil's relative
    residual is lower by more than this. ``choose_frequency`` (default false): the continuous (one-coil)
    allocator chooses the rotation frequency within ``rig.freq_bounds_hz`` (otherwise ``rig.freq_hz``).
    ``canonical_model``: a canonical model fitted to measured wrenches (``drake-eddy fit-canonical``; a
    path loaded by physics.canonical_model.load_canonical_model) for the allocator, instead of the
    far-field sphere's canonical values (the adaptive estimator keeps the sphere's, whose radius and
    conductivity it estimates). The believed object ``radius`` [m], ``conductivity`` [S/m] and
    ``density`` [kg/m^3] default to the
    simulator's object (a known object). ``spatial``: the 6-DOF stack's settings (free variant; None:
    SpatialControlConfig's defaults)."""
    period: float = 0.2
    allocator: str = "continuous"
    position_bandwidth: float = 0.15
    yaw_bandwidth: float = 0.3
    damping_ratio: float = 1.0
    torque_weight: float = 100.0
    max_staleness: float = 0.5
    feed_forward_drag: bool = True
    drag: Optional[DragConfig] = None
    integral_bandwidth: Optional[float] = None
    integral_max_acceleration: List[float] = field(default_factory=lambda: [1.0e-4, 5.0e-3])
    integral_band: List[float] = field(default_factory=lambda: [2.0e-3, 0.035])
    integral_rate_band: List[float] = field(default_factory=lambda: [1.0e-4, 0.01])
    switch_margin: Optional[float] = 0.05
    scale_infeasible: bool = True
    choose_frequency: bool = False
    radius: Optional[float] = None
    conductivity: Optional[float] = None
    density: Optional[float] = None
    canonical_model: Optional[str] = None
    adaptive: Optional[AdaptiveConfig] = None
    wrench_gain: Optional[WrenchGainConfig] = field(default_factory=WrenchGainConfig)
    spatial: Optional[SpatialControlConfig] = None


@dataclass
class CoilFailureConfig:
    """Coil ``coil`` (port index) fails at ``start`` [s] for ``duration`` [s]: it is off and reported
    unhealthy, as the coil driver reports an amplifier fault."""
    coil: int = 0
    start: float = 0.0
    duration: float = 1.0e9


@dataclass
class BlackoutConfig:
    """The sensor sees nothing from ``start`` [s] for ``duration`` [s] (ideal sensor: invalid frames;
    rendered camera: black frames)."""
    start: float = 0.0
    duration: float = 1.0


@dataclass
class FaultsConfig:
    """Faults injected into the simulated rig: ``coil_failures`` and ``sensor_blackouts``."""
    coil_failures: List[CoilFailureConfig] = field(default_factory=list)
    sensor_blackouts: List[BlackoutConfig] = field(default_factory=list)


@dataclass
class Scenario:
    """One runnable experiment: the rig, the object on its raft, the water, the sensor, what drives the
    coils (``open_loop`` commands, or the ``controller`` tracking the ``trajectory``), the plant's
    ``time_step`` [s] (with the rendered camera the largest step, the sim station stepping at the
    camera period / 2^m not above it: stations.sim_station.plant_time_step) and the ``simulator``
    settings, the simulated
    ``duration`` [s], the ``seed`` of every random draw, the ``faults`` injected into the simulated rig
    and its non-idealities, ``realism`` (drake_eddy.realism: all off by default)."""
    rig: RigConfig = field(default_factory=RigConfig)
    object: ObjectConfig = field(default_factory=ObjectConfig)
    raft: RaftConfig = field(default_factory=RaftConfig)
    drag: DragConfig = field(default_factory=DragConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    open_loop: Optional[OpenLoopConfig] = None
    controller: Optional[ControllerConfig] = None
    trajectory: Optional[TrajectoryConfig] = None
    time_step: float = 0.05
    simulator: SimulatorConfig = field(default_factory=SimulatorConfig)
    faults: FaultsConfig = field(default_factory=FaultsConfig)
    duration: float = 60.0
    seed: int = 0
    realism: RealismConfig = field(default_factory=RealismConfig)


SPATIAL_KINDS = ("pose_hold", "pose_path", "detumble")
"""The trajectory kinds of the free variant (6-DOF)."""


def _numbers(name, value, count, problems, positive=False):
    """Appends a problem unless ``value`` is a list of ``count`` finite numbers (> 0 with ``positive``)."""
    if len(value) != count or not all(math.isfinite(v) for v in value):
        problems.append(f"{name}: needs {count} finite numbers, got {value!r}")
    elif positive and not all(v > 0 for v in value):
        problems.append(f"{name}: needs {count} numbers > 0, got {value!r}")


QUIET_POSE_NOISE_M = 3e-4
"""The declared pose noise [m] (``sensor.position_noise_m``) up to which the integral action's default
bandwidth is the faster one (``integral_bandwidth``)."""


def integral_bandwidth(scenario):
    """The controller's integral bandwidth [rad/s]: ``controller.integral_bandwidth``, or by default 0.1 rad/s
    when the pose noise the scenario declares (``sensor.position_noise_m``) is at most QUIET_POSE_NOISE_M
    (the ideal sensor's 0.2 mm) and 0.05 rad/s above it (the camera's 0.5 mm: with its noise and frame
    delay the faster integral's stiffer PD gains rang at 0.5 rad/s, 0.35 mm mean error over
    SquareCopperCamera's square against 0.21 mm), at most min(position_bandwidth, yaw_bandwidth)."""
    c = scenario.controller
    if c.integral_bandwidth is not None:
        return float(c.integral_bandwidth)
    default = 0.1 if scenario.sensor.position_noise_m <= QUIET_POSE_NOISE_M else 0.05
    return min(default, c.position_bandwidth, c.yaw_bandwidth)


def wrench_gain_settings(config):
    """The control.wrench_gain.GainSettings of a WrenchGainConfig (ValueError naming the bad value)."""
    from drake_eddy.control.wrench_gain import GainSettings
    return GainSettings(float(config.filter_time), float(config.forgetting_time), float(config.max_std),
                        tuple(config.bounds))


def _wrench_gain_problems(scenario):
    """The checks of ``controller.wrench_gain``: valid settings, and other than the defaults only on the
    planar stack (the 6-DOF stack has no wrench-gain estimate and ignores the default)."""
    try:
        wrench_gain_settings(scenario.controller.wrench_gain)
    except (TypeError, ValueError) as error:
        return [f"controller.wrench_gain: {error}"]
    if scenario.raft.variant == "free" and scenario.controller.wrench_gain != WrenchGainConfig():
        return ["controller.wrench_gain: only the planar controller estimates wrench gains (the free "
                "variant's 6-DOF stack has none: leave the default or set null)"]
    return []


def _free_variant_problems(scenario):
    """The 6-DOF keys' checks: the raft's pose and velocity, the free trajectory kinds, the spatial
    controller settings, and which combinations the variants take."""
    problems = []
    raft, free = scenario.raft, scenario.raft.variant == "free"
    for key, count in (("initial_position", 3), ("initial_rpy_deg", 3), ("initial_spatial_velocity", 6)):
        value = getattr(raft, key)
        if value is not None:
            _numbers(f"raft.{key}", value, count, problems)
    _numbers("raft.initial_xy", raft.initial_xy, 2, problems)
    _numbers("raft.initial_velocity", raft.initial_velocity, 3, problems)
    if not math.isfinite(raft.initial_yaw_deg):
        problems.append(f"raft.initial_yaw_deg: must be finite, got {raft.initial_yaw_deg!r}")
    if not free:
        for key in ("initial_position", "initial_rpy_deg"):
            if getattr(raft, key) is not None:
                problems.append(f"raft.{key}: the planar raft floats on the water; give initial_xy and "
                                f"initial_yaw_deg (raft.{key} is for the free variant)")
        V = raft.initial_spatial_velocity
        if V is not None and len(V) == 6 and any(V[i] != 0 for i in (0, 1, 5)):
            problems.append(f"raft.initial_spatial_velocity: the planar raft has only w_z, v_x and v_y "
                            f"(w_x, w_y, v_z must be 0), got {V!r}")
    if raft.initial_spatial_velocity is not None and any(v != 0 for v in raft.initial_velocity):
        problems.append("raft.initial_spatial_velocity and raft.initial_velocity: give one of them")
    if free and scenario.sensor.kind != "ideal":
        problems.append("sensor.kind: the free object carries no marker: the free variant needs the ideal pose "
                        "sensor (kind: ideal)")
    trajectory = scenario.trajectory
    if trajectory is not None:
        spatial = trajectory.kind in SPATIAL_KINDS
        if free and not spatial:
            problems.append(f"trajectory.kind: {trajectory.kind!r} is planar; the free variant takes "
                            f"{', '.join(SPATIAL_KINDS)}")
        if spatial and not free:
            problems.append(f"trajectory.kind: {trajectory.kind!r} needs raft.variant: free")
        if spatial:
            if trajectory.position is not None:
                _numbers("trajectory.position", trajectory.position, 3, problems)
            if trajectory.rpy_deg is not None:
                _numbers("trajectory.rpy_deg", trajectory.rpy_deg, 3, problems)
            if trajectory.kind == "pose_hold" and trajectory.position is None:
                problems.append("trajectory.position: pose_hold needs the position [x, y, z] to hold")
            if trajectory.kind == "pose_path":
                if len(trajectory.waypoints) < 2:
                    problems.append("trajectory.waypoints: pose_path needs at least 2 rows "
                                    "[x, y, z, roll_deg, pitch_deg, yaw_deg]")
                for i, row in enumerate(trajectory.waypoints):
                    _numbers(f"trajectory.waypoints[{i}]", row, 6, problems)
                for key in ("speed", "angular_speed", "max_acceleration"):
                    _numbers(f"trajectory.{key}", [getattr(trajectory, key)], 1, problems, positive=True)
                if trajectory.max_angular_acceleration is not None:
                    _numbers("trajectory.max_angular_acceleration", [trajectory.max_angular_acceleration], 1,
                             problems, positive=True)
            if trajectory.kind != "pose_path" and trajectory.waypoints:
                problems.append(f"trajectory.waypoints: only pose_path takes waypoints, not {trajectory.kind!r}")
    controller = scenario.controller
    if controller is not None and free:
        if controller.allocator != "continuous":
            problems.append(f"controller.allocator: {controller.allocator!r}: the free variant's allocator is "
                            "chosen by controller.spatial.allocator")
    if controller is not None and controller.spatial is not None:
        c = controller.spatial
        if c.allocator not in ("multi_coil", "continuous"):
            problems.append(f"controller.spatial.allocator: {c.allocator!r} is not 'multi_coil' or 'continuous'")
        if len(c.freq_bounds_hz) != 2 or not (0 < c.freq_bounds_hz[0] <= c.freq_bounds_hz[1]):
            problems.append(f"controller.spatial.freq_bounds_hz: needs [low, high] with 0 < low <= high, "
                            f"got {c.freq_bounds_hz!r}")
        elif c.freq_bounds_hz[1] > scenario.rig.max_freq_hz:
            problems.append(f"controller.spatial.freq_bounds_hz: {c.freq_bounds_hz[1]} Hz is above rig.max_freq_hz "
                            f"({scenario.rig.max_freq_hz} Hz)")
        for key in ("min_separation_hz", "attitude_bandwidth", "detumble_rate_deg_s", "detumble_dwell_s",
                    "acceleration_noise", "angular_acceleration_noise"):
            _numbers(f"controller.spatial.{key}", [getattr(c, key)], 1, problems, positive=True)
    return problems


def _validate(scenario, where):
    """Semantic checks the schema cannot express."""
    problems = []
    if scenario.object.shape not in PAPER_OBJECTS:
        problems.append(f"object.shape: {scenario.object.shape!r} is not one of {sorted(PAPER_OBJECTS)}")
    if scenario.object.model not in ("truth", "continuous"):
        problems.append(f"object.model: {scenario.object.model!r} is not 'truth' or 'continuous'")
    if scenario.raft.variant not in ("planar", "free"):
        problems.append(f"raft.variant: {scenario.raft.variant!r} is not 'planar' or 'free'")
    if scenario.sensor.kind not in ("ideal", "rendered"):
        problems.append(f"sensor.kind: {scenario.sensor.kind!r} is not 'ideal' or 'rendered'")
    problems += rig_problems(scenario.rig)
    problems += realism_problems(scenario)
    for name in ("time_step", "duration", "sensor.rate_hz"):
        value = scenario
        for part in name.split("."):
            value = getattr(value, part)
        if not (math.isfinite(value) and value > 0):
            problems.append(f"{name}: must be finite and > 0, got {value!r}")
    for key in ("radius", "conductivity"):
        value = getattr(scenario.object, key)
        if value is not None and not (math.isfinite(value) and value > 0):
            problems.append(f"object.{key}: must be finite and > 0, got {value!r}")
    if not 0 <= scenario.sensor.dropout_probability < 1:
        problems.append(f"sensor.dropout_probability: must be in [0, 1), got {scenario.sensor.dropout_probability!r}")
    if scenario.controller is not None:
        if scenario.open_loop is not None:
            problems.append("open_loop and controller: give one driver, not both")
        if scenario.trajectory is None:
            problems.append("controller: needs a trajectory")
        c = scenario.controller
        if c.allocator not in ("continuous", "canonical", "multi_coil"):
            problems.append(f"controller.allocator: {c.allocator!r} is not 'continuous', 'canonical' or "
                            "'multi_coil'")
        if c.choose_frequency and c.allocator != "continuous":
            problems.append(f"controller.choose_frequency: only the continuous allocator chooses a frequency "
                            f"(multi_coil always does, canonical never), got allocator {c.allocator!r}")
        for key in ("period", "position_bandwidth", "yaw_bandwidth", "damping_ratio", "max_staleness"):
            value = getattr(c, key)
            if not (math.isfinite(value) and value > 0):
                problems.append(f"controller.{key}: must be finite and > 0, got {value!r}")
        limit = min(c.position_bandwidth, c.yaw_bandwidth)
        if c.integral_bandwidth is not None and not (math.isfinite(c.integral_bandwidth)
                                                     and 0 <= c.integral_bandwidth <= limit):
            problems.append(f"controller.integral_bandwidth: must be >= 0 and at most "
                            f"min(position_bandwidth, yaw_bandwidth) = {limit:g} rad/s, got {c.integral_bandwidth!r}")
        for key in ("integral_max_acceleration", "integral_band", "integral_rate_band"):
            pair = getattr(c, key)
            if len(pair) != 2 or not all(math.isfinite(v) and v >= 0 for v in pair):
                problems.append(f"controller.{key}: needs [position, yaw], finite and >= 0, got {pair!r}")
        if c.switch_margin is not None and not (math.isfinite(c.switch_margin) and c.switch_margin >= 0):
            problems.append(f"controller.switch_margin: must be finite and >= 0 (or null: none), "
                            f"got {c.switch_margin!r}")
        if c.drag is not None:
            for key in ("linear", "quadratic", "angular_linear", "angular_quadratic"):
                value = getattr(c.drag, key)
                if not (math.isfinite(value) and value >= 0):
                    problems.append(f"controller.drag.{key}: must be finite and >= 0, got {value!r}")
        for key in ("radius", "conductivity", "density"):
            value = getattr(scenario.controller, key)
            if value is not None and not (math.isfinite(value) and value > 0):
                problems.append(f"controller.{key}: must be finite and > 0, got {value!r}")
    if scenario.controller is not None and scenario.controller.wrench_gain is not None:
        problems.extend(_wrench_gain_problems(scenario))
    if scenario.controller is not None and scenario.controller.adaptive is not None:
        a = scenario.controller.adaptive
        if a.method not in ("gauss_newton", "newton", "gradient", "momentum"):
            problems.append(f"controller.adaptive.method: {a.method!r} is not gauss_newton, newton, gradient or "
                            "momentum")
        if a.loss not in ("acceleration", "force"):
            problems.append(f"controller.adaptive.loss: {a.loss!r} is not 'acceleration' or 'force'")
        for key in ("radius_bounds", "conductivity_bounds"):
            pair = getattr(a, key)
            if len(pair) != 2 or not (0 < pair[0] <= pair[1]):
                problems.append(f"controller.adaptive.{key}: needs [low, high] with 0 < low <= high, got {pair!r}")
        if a.window < 1:
            problems.append(f"controller.adaptive.window: must be >= 1, got {a.window!r}")
        for key in ("baseline", "stride", "max_relative_step"):
            if not (math.isfinite(getattr(a, key)) and getattr(a, key) > 0):
                problems.append(f"controller.adaptive.{key}: must be finite and > 0, got {getattr(a, key)!r}")
    if (scenario.object.radius_step_time is None) != (scenario.object.radius_step_to is None):
        problems.append("object.radius_step_time and object.radius_step_to: give both or neither")
    if (scenario.object.radius_step_time is not None and scenario.object.shape in PAPER_OBJECTS
            and PAPER_OBJECTS[scenario.object.shape].shape != "sphere"):
        problems.append("object.radius_step_time: a radius step needs a sphere (the anisotropic model has no radius)")
    if scenario.trajectory is not None and scenario.trajectory.kind not in SPATIAL_KINDS:
        if scenario.trajectory.kind not in ("square", "block_u", "hold"):
            problems.append(f"trajectory.kind: {scenario.trajectory.kind!r} is not 'square', 'block_u' or 'hold' "
                            f"(or, on the free variant, one of {', '.join(SPATIAL_KINDS)})")
        if len(scenario.trajectory.center) != 2:
            problems.append("trajectory.center: needs 2 numbers [x, y]")
    problems += _free_variant_problems(scenario)
    if scenario.open_loop is not None:
        if len(scenario.open_loop.commands) > len(scenario.rig.coils):
            problems.append("open_loop.commands: more rows than coils")
        for i, row in enumerate(scenario.open_loop.commands):
            if len(row) != 5:
                problems.append(f"open_loop.commands[{i}]: needs 5 numbers [M, w_x, w_y, w_z, f_hz], got {row!r}")
        starts = [step.start for step in scenario.open_loop.schedule]
        if not all(math.isfinite(t) and t >= 0 for t in starts) or any(b <= a for a, b in zip(starts, starts[1:])):
            problems.append(f"open_loop.schedule: starts must be finite, >= 0 and increasing, got {starts!r}")
        for i, step in enumerate(scenario.open_loop.schedule):
            if len(step.commands) > len(scenario.rig.coils):
                problems.append(f"open_loop.schedule[{i}].commands: more rows than coils")
            for j, row in enumerate(step.commands):
                if len(row) != 5:
                    problems.append(f"open_loop.schedule[{i}].commands[{j}]: needs 5 numbers [M, w_x, w_y, w_z, "
                                    f"f_hz], got {row!r}")
    for i, failure in enumerate(scenario.faults.coil_failures):
        if not 0 <= failure.coil < len(scenario.rig.coils):
            problems.append(f"faults.coil_failures[{i}].coil: {failure.coil} is not a coil index "
                            f"(0..{len(scenario.rig.coils) - 1})")
    for i, fault in enumerate(list(scenario.faults.coil_failures) + list(scenario.faults.sensor_blackouts)):
        if not (math.isfinite(fault.start) and fault.start >= 0 and math.isfinite(fault.duration)
                and fault.duration > 0):
            problems.append(f"faults: entry {i} needs a finite start >= 0 and duration > 0, got {fault!r}")
    if problems:
        raise ScenarioError(f"{where}:\n  " + "\n  ".join(problems))
    return scenario


def load_scenario(filename=None, scenario_name=None, scenario_text=None):
    """Loads ``scenario_name`` from ``filename`` (a mapping of named scenarios; a relative name not found
    from the working directory is looked up in the project, project_file), then applies the YAML
    mapping ``scenario_text`` on top (Drake hardware_sim's --scenario_text). Either may be omitted;
    with neither, the defaults. Raises ScenarioError naming the key, the scenario and the file."""
    scenario = Scenario()
    where = "defaults"
    if filename is not None:
        where = f"{filename}, scenario {scenario_name!r}"
        try:
            raw = read_yaml(project_file(filename).read_text())
        except (OSError, yaml.YAMLError) as e:
            raise ScenarioError(f"{filename}: cannot read the scenario file: {e}") from e
        if not isinstance(raw, dict) or scenario_name not in raw:
            names = sorted(raw) if isinstance(raw, dict) else []
            raise ScenarioError(f"{filename}: no scenario named {scenario_name!r} (there are: {', '.join(names)})")
        source = dict(filename=str(project_file(filename)), child_name=scenario_name)
        scenario = _load_checked(raw[scenario_name], where, source, scenario)
    if scenario_text:
        where_text = f"{where} + --scenario_text"
        try:
            raw = read_yaml(scenario_text)
        except yaml.YAMLError as e:
            raise ScenarioError(f"{where_text}: not valid YAML: {e}") from e
        scenario = _load_checked(raw, where_text, dict(data=scenario_text), scenario)
        where = where_text
    return _validate(scenario, where)


def _load_checked(raw, where, source, defaults):
    errors = []
    check_schema(raw if raw is not None else {}, Scenario, "", errors)
    if errors:
        raise ScenarioError(f"{where}:\n  " + "\n  ".join(errors))
    try:
        return yaml_load_typed(schema=Scenario, defaults=defaults, **source)
    except (RuntimeError, ValueError, TypeError) as e:
        raise ScenarioError(f"{where}: {e}") from e


def scenario_names(filename):
    """The scenario names in a scenario file, in file order (YAML anchors' helper entries included)."""
    return list(read_yaml(project_file(filename).read_text()))


def dump_scenario(scenario):
    """The effective scenario as YAML text (every field, defaults included)."""
    return yaml_dump_typed(scenario)
