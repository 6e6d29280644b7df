"""The control stack: marker measurements -> PoseSmoother -> WrenchController -> Allocator -> commands.

``MakeControlStack(scenario)`` returns a Diagram named "control_stack" that connects to a station
(sim or hardware) only through the contract ports of drake_eddy.stations.contract:

- input ``marker.measurement`` (9) with the ideal sensor, or ``camera.rgb_image`` (ImageRgba8U) with
  the rendered (or real) camera, which then goes through the ArucoEstimator first; ``coils.health``
  (3N), the coils' health (the allocator uses the healthy ones only); and, with adaptive estimation,
  ``coils.dipoles`` (5N), the realised dipoles;
- output ``coils.dipole_commands`` (5N), for the station's input of the same name;
- outputs for logs: ``estimated_state`` (6), ``staleness`` (1), ``reference`` (6),
  ``desired_wrench`` (6, asked of the allocator's model), ``allocation_info`` (4),
  ``object_parameters`` (2, the belief) and ``wrench_gains`` (2, [g_tau, g_f]: the controller's estimate
  of the realised-to-model wrench, control.wrench_gain; 1, 1 with ``controller.wrench_gain: null``).
- optional operator inputs (systems.operator_panel; unconnected, the stack runs as without them):
  ``operator.stop`` (1: every coil commanded off, by a CommandGate after the allocator) and
  ``operator.reference_clock`` (signals.ReferenceClock: the clock by which the controller samples its
  trajectory).

Inside, the controller also reads the smoother's ``staleness``, the allocator's last ``allocation_info``
(both state outputs, so no algebraic loop) and the operator's stop: its integral action holds while the
pose is stale or the coils are off (by the allocator or by the operator).

On the free variant (``raft.variant: free``, the microgravity study) the stack is the 6-DOF one
(``_MakeFreeControlStack``): FreePoseSmoother -> SpatialWrenchController -> SpatialAllocator (+
SpatialAdaptiveEstimator), with the same ports, ``estimated_state`` and ``reference`` then 13
(signals.FreeState), ``controller_mode`` (1) instead of ``wrench_gains``; of the operator inputs it has
``operator.stop`` (the SpatialWrenchController keeps its own clock).
"""

import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_eddy.control.adaptive import Bounds
from drake_eddy.control.allocation import PLANAR_WEIGHTS
from drake_eddy.control.trajectories import make_trajectory
from drake_eddy.physics.canonical_model import load_canonical_model
from drake_eddy.physics.mass_model import MassModel
from drake_eddy.rig import (
    MARKER_DICTIONARY,
    MARKER_ID,
    MARKER_SIDE_M,
    allocator_m_max,
    allocator_m_max_at,
    coil_positions,
    controller_belief,
    object_height,
    object_offset_in_marker,
)
from drake_eddy.scenario import integral_bandwidth, wrench_gain_settings
from drake_eddy.stations import contract
from drake_eddy.systems.adaptive_estimator import AdaptiveEstimator
from drake_eddy.systems.allocator import Allocator
from drake_eddy.systems.aruco_estimator import ArucoEstimator
from drake_eddy.systems.command_gate import CommandGate
from drake_eddy.systems.pose_smoother import PoseSmoother
from drake_eddy.systems.wrench_controller import WrenchController

OPERATOR_STOP, OPERATOR_REFERENCE_CLOCK = "operator.stop", "operator.reference_clock"
"""The control stack's optional operator inputs (see the module docstring)."""


def make_aruco_estimator(camera_config, planar=True, calibration_file=None, latency_s=0.0, stamp_jitter_s=0.0,
                         seed=0):
    """The ArucoEstimator for a Drake CameraConfig (intrinsics from its CameraInfo, no distortion, or
    from the OpenCV ``calibration_file``; the pose from its X_PB), reading each frame half a period
    after the camera samples it, or with the camera's ``latency_s`` [s] > 0 that long after
    (realism.camera_delays) and stamping it with its capture time; ``stamp_jitter_s``: the stamps'
    jitter (realism.camera.exposure_jitter_s, seeded by ``seed``); ``planar``: the marker floats flat at
    the raft's top face."""
    from drake_eddy.perception.marker_pose import camera_model
    from drake_eddy.realism import camera_delays

    camera = camera_model(camera_config, calibration_file, planar)
    period = 1.0 / camera.fps
    _, offset, capture_delay = camera_delays(period, latency_s)
    return ArucoEstimator(camera.camera_matrix, camera.dist_coeffs, camera.X_WC, MARKER_SIDE_M, MARKER_DICTIONARY,
                          MARKER_ID, period, offset=offset, capture_delay=capture_delay,
                          image_size=camera.image_size, plane_z=camera.plane_z, stamp_jitter_s=stamp_jitter_s,
                          seed=seed)



def adaptive_weights(sensor_config, baseline):
    """Loss weights for the window accelerations [yaw, x, y]: their inverse noise variances. A second
    difference of poses with raw noise sigma over a half-window ``baseline`` h has noise
    sqrt(6) sigma / h^2 (the smoothed poses are quieter, so this is conservative)."""
    position = max(sensor_config.position_noise_m, 1e-6)
    rotation = max(sensor_config.rotation_noise_rad, 1e-5)
    scale = np.sqrt(6.0) / baseline**2
    return 1.0 / (scale * np.array([rotation, position, position])) ** 2


def allocation_weights(controller_config):
    """The diagonal of Q for the planar rig: (tau_z, f_x, f_y), tau_z scaled by ``torque_weight``."""
    weights = PLANAR_WEIGHTS.copy()
    weights[2] *= controller_config.torque_weight
    return weights


def drag_coefficients(drag_config):
    """The believed water drag (linear, quadratic, angular_linear, angular_quadratic) of a
    scenario.DragConfig (physics.drag.drag_wrench's order)."""
    d = drag_config
    return (d.linear, d.quadratic, d.angular_linear, d.angular_quadratic)


def _export_stack_outputs(builder, gate, smoother, controller, allocator, belief):
    """The outputs both stacks export, in this order: the gated dipole commands (contract.DIPOLE_COMMANDS),
    estimated_state, staleness, reference, desired_wrench, allocation_info and object_parameters."""
    builder.ExportOutput(gate.GetOutputPort("dipole_commands"), contract.DIPOLE_COMMANDS)
    builder.ExportOutput(smoother.GetOutputPort("estimated_state"), "estimated_state")
    builder.ExportOutput(smoother.GetOutputPort("staleness"), "staleness")
    builder.ExportOutput(controller.GetOutputPort("reference"), "reference")
    builder.ExportOutput(controller.GetOutputPort("desired_wrench"), "desired_wrench")
    builder.ExportOutput(allocator.GetOutputPort("allocation_info"), "allocation_info")
    builder.ExportOutput(belief.get_output_port(), "object_parameters")


def MakeControlStack(scenario):
    """The control stack Diagram for ``scenario`` (which must have ``controller`` and ``trajectory``)."""
    config = scenario.controller
    if config is None or scenario.trajectory is None:
        raise ValueError("MakeControlStack needs a scenario with a controller and a trajectory")
    if scenario.raft.variant == "free":
        return _MakeFreeControlStack(scenario)
    builder = DiagramBuilder()
    p_MBo = object_offset_in_marker(scenario.object.shape)
    sensor = scenario.sensor
    camera = sensor.kind != "ideal"
    rate = sensor.camera.fps if camera else sensor.rate_hz
    smoother = builder.AddNamedSystem("pose_smoother", PoseSmoother(
        p_MBo, period=1.0 / rate, position_noise_m=max(sensor.position_noise_m, 1e-5),
        yaw_noise_rad=max(sensor.rotation_noise_rad, 1e-4)))
    if camera:
        realism = scenario.realism.camera
        estimator = builder.AddNamedSystem("aruco_estimator", make_aruco_estimator(
            sensor.camera, planar=scenario.raft.variant == "planar", calibration_file=sensor.calibration_file,
            latency_s=realism.latency_s, stamp_jitter_s=realism.exposure_jitter_s, seed=scenario.seed))
        builder.Connect(estimator.GetOutputPort("measurement"), smoother.GetInputPort("measurement"))
        builder.ExportInput(estimator.GetInputPort("rgb_image"), contract.CAMERA_IMAGE)
        builder.ExportOutput(estimator.GetOutputPort("measurement"), "measurement")
        builder.ExportOutput(estimator.GetOutputPort("counts"), "estimator_counts")
    else:
        builder.ExportInput(smoother.GetInputPort("measurement"), contract.MARKER_MEASUREMENT)
    radius, conductivity, density = controller_belief(scenario)
    rig = scenario.rig
    coils = coil_positions(rig)
    object_z = object_height(scenario.object.shape)
    believed_drag = config.drag if config.drag is not None else scenario.drag
    if config.adaptive is None:
        belief = builder.AddNamedSystem("object_belief", ConstantVectorSource([radius, conductivity]))
    else:
        a = config.adaptive
        drag = drag_coefficients(believed_drag) if a.model_drag else None
        belief = builder.AddNamedSystem("adaptive_estimator", AdaptiveEstimator(
            coils, MassModel.planar(density), Bounds(tuple(a.radius_bounds), tuple(a.conductivity_bounds)),
            (radius, conductivity), config.period, object_z, record_period=rig.coil_period, window=a.window,
            baseline=a.baseline, stride=a.stride, method=a.method, loss=a.loss,
            weights=adaptive_weights(sensor, a.baseline), drag=drag, max_staleness=config.max_staleness,
            estimate_conductivity=a.estimate_conductivity, max_radius_std=a.max_radius_std,
            max_relative_step=a.max_relative_step))
        builder.Connect(smoother.GetOutputPort("estimated_state"), belief.GetInputPort("estimated_state"))
        builder.Connect(smoother.GetOutputPort("staleness"), belief.GetInputPort("staleness"))
        builder.ExportInput(belief.GetInputPort("dipoles"), contract.DIPOLES)
    trajectory = make_trajectory(scenario.trajectory)
    controller = builder.AddNamedSystem("wrench_controller", WrenchController(
        trajectory, config.period, density, config.position_bandwidth, config.yaw_bandwidth, config.damping_ratio,
        drag=drag_coefficients(believed_drag) if config.feed_forward_drag else None,
        integral_bandwidth=integral_bandwidth(scenario), integral_max_acceleration=config.integral_max_acceleration,
        integral_band=config.integral_band, max_staleness=config.max_staleness,
        integral_rate_band=config.integral_rate_band,
        wrench_gain=wrench_gain_settings(config.wrench_gain) if config.wrench_gain is not None else None,
        allocation_weights=allocation_weights(config)))
    allocator = builder.AddNamedSystem("allocator", Allocator(
        coils, rig.freq_hz, allocator_m_max(rig), allocation_weights(config), object_z, config.period,
        method=config.allocator, max_staleness=config.max_staleness, offset=0.5 * config.period,
        canonical=load_canonical_model(config.canonical_model) if config.canonical_model else None,
        freq_bounds_hz=rig.freq_bounds_hz, choose_frequency=config.choose_frequency,
        switch_margin=config.switch_margin, scale_infeasible=config.scale_infeasible,
        m_max_at=allocator_m_max_at(rig)))

    for system in (controller, allocator):
        builder.Connect(smoother.GetOutputPort("estimated_state"), system.GetInputPort("estimated_state"))
        builder.Connect(belief.get_output_port(), system.GetInputPort("object_parameters"))
    builder.Connect(smoother.GetOutputPort("staleness"), allocator.GetInputPort("staleness"))
    builder.Connect(smoother.GetOutputPort("staleness"), controller.GetInputPort("staleness"))
    builder.Connect(allocator.GetOutputPort("allocation_info"), controller.GetInputPort("allocation_info"))
    builder.ExportInput(allocator.GetInputPort("coil_health"), contract.COIL_HEALTH)
    builder.Connect(controller.GetOutputPort("desired_wrench"), allocator.GetInputPort("desired_wrench"))
    # The operator's hooks (systems.operator_panel): a stop that holds every coil off, a reference clock.
    gate = builder.AddNamedSystem("operator_gate", CommandGate(len(coils)))
    builder.Connect(allocator.GetOutputPort("dipole_commands"), gate.GetInputPort("dipole_commands"))
    builder.ExportInput(gate.GetInputPort("stop"), OPERATOR_STOP)
    builder.ConnectInput(OPERATOR_STOP, controller.GetInputPort("stop"))  # the integral holds while stopped
    builder.ExportInput(controller.GetInputPort("reference_clock"), OPERATOR_REFERENCE_CLOCK)
    _export_stack_outputs(builder, gate, smoother, controller, allocator, belief)
    builder.ExportOutput(controller.GetOutputPort("wrench_gains"), "wrench_gains")
    stack = builder.Build()
    stack.set_name("control_stack")
    return stack



# --- The 6-DOF stack (the free variant) ----------------------------------------------------------------


def spatial_allocation_weights(controller_config):
    """The diagonal of Q over [tau; f] for the free object: every row, the torques weighted by
    ``torque_weight`` [m^-2] against the forces."""
    return np.array([controller_config.torque_weight] * 3 + [1.0] * 3)


def _MakeFreeControlStack(scenario):
    """The 6-DOF control stack for ``raft.variant: free`` (module docstring): the ideal pose sensor's
    measurements of the object's own frame -> FreePoseSmoother -> SpatialWrenchController (the believed
    mass and the object's full inertia, control.spatial_tracking) -> SpatialAllocator (all six rows) ->
    coils; with ``controller.adaptive``, the SpatialAdaptiveEstimator learns radius and conductivity."""
    from pydrake.math import RigidTransform

    from drake_eddy.control.spatial_trajectories import make_spatial_trajectory
    from drake_eddy.physics.bodies import PAPER_OBJECTS
    from drake_eddy.physics.mass_model import unit_inertia_of
    from drake_eddy.rig import object_sphere_radius
    from drake_eddy.scenario import SpatialControlConfig
    from drake_eddy.systems.free_pose_smoother import FreePoseSmoother
    from drake_eddy.systems.spatial_allocator import SpatialAllocator
    from drake_eddy.systems.spatial_wrench_controller import SpatialWrenchController

    config = scenario.controller
    spatial = config.spatial or SpatialControlConfig()
    sensor, rig = scenario.sensor, scenario.rig
    builder = DiagramBuilder()
    smoother = builder.AddNamedSystem("pose_smoother", FreePoseSmoother(
        RigidTransform(), period=1.0 / sensor.rate_hz, position_noise_m=max(sensor.position_noise_m, 1e-5),
        rotation_noise_rad=max(sensor.rotation_noise_rad, 1e-4), acceleration_noise=spatial.acceleration_noise,
        angular_acceleration_noise=spatial.angular_acceleration_noise))
    measurement = builder.ExportInput(smoother.GetInputPort("measurement"), contract.MARKER_MEASUREMENT)
    radius, conductivity, density = controller_belief(scenario)
    coils = coil_positions(rig)
    if config.adaptive is None:
        belief = builder.AddNamedSystem("object_belief", ConstantVectorSource([radius, conductivity]))
    else:
        belief = builder.AddNamedSystem("adaptive_estimator", make_spatial_adaptive_estimator(
            scenario, coils, density, (radius, conductivity)))
        builder.ConnectInput(measurement, belief.GetInputPort("measurement"))  # the frames themselves
        builder.Connect(smoother.GetOutputPort("staleness"), belief.GetInputPort("staleness"))
        builder.ExportInput(belief.GetInputPort("dipoles"), contract.DIPOLES)
    shape = scenario.object.shape
    controller = builder.AddNamedSystem("wrench_controller", SpatialWrenchController(
        make_spatial_trajectory(scenario.trajectory), config.period, density, config.position_bandwidth,
        spatial.attitude_bandwidth, config.damping_ratio,
        unit_inertia=unit_inertia_of(PAPER_OBJECTS[shape].properties(), object_sphere_radius(shape)),
        detumble_rate=np.radians(spatial.detumble_rate_deg_s), detumble_dwell=spatial.detumble_dwell_s,
        max_staleness=config.max_staleness))
    allocator = builder.AddNamedSystem("allocator", SpatialAllocator(
        coils, rig.m_max, spatial_allocation_weights(config), config.period, method=spatial.allocator,
        freq_hz=rig.freq_hz, freq_bounds_hz=spatial.freq_bounds_hz, min_separation_hz=spatial.min_separation_hz,
        max_staleness=config.max_staleness, offset=0.5 * config.period,
        canonical=load_canonical_model(config.canonical_model) if config.canonical_model else None))
    for system in (controller, allocator):
        builder.Connect(smoother.GetOutputPort("estimated_state"), system.GetInputPort("estimated_state"))
        builder.Connect(smoother.GetOutputPort("staleness"), system.GetInputPort("staleness"))
        builder.Connect(belief.get_output_port(), system.GetInputPort("object_parameters"))
    builder.ExportInput(allocator.GetInputPort("coil_health"), contract.COIL_HEALTH)
    builder.Connect(controller.GetOutputPort("desired_wrench"), allocator.GetInputPort("desired_wrench"))
    gate = builder.AddNamedSystem("operator_gate", CommandGate(len(coils)))  # the operator's stop
    builder.Connect(allocator.GetOutputPort("dipole_commands"), gate.GetInputPort("dipole_commands"))
    builder.ExportInput(gate.GetInputPort("stop"), OPERATOR_STOP)
    _export_stack_outputs(builder, gate, smoother, controller, allocator, belief)
    builder.ExportOutput(controller.GetOutputPort("controller_mode"), "controller_mode")
    stack = builder.Build()
    stack.set_name("control_stack")
    return stack


def make_spatial_adaptive_estimator(scenario, coils, density, initial):
    """The SpatialAdaptiveEstimator of a free-variant scenario's ``controller.adaptive`` (the believed
    sphere of ``density`` [kg/m^3]: MassModel.sphere; no drag in microgravity, ``model_drag`` is moot),
    starting from ``initial`` (radius [m], conductivity [S/m])."""
    from drake_eddy.control.spatial_adaptive import spatial_adaptive_weights
    from drake_eddy.systems.spatial_adaptive_estimator import SpatialAdaptiveEstimator

    a, config, sensor = scenario.controller.adaptive, scenario.controller, scenario.sensor
    return SpatialAdaptiveEstimator(
        coils, MassModel.sphere(density), Bounds(tuple(a.radius_bounds), tuple(a.conductivity_bounds)), initial,
        config.period, record_period=scenario.rig.coil_period, window=a.window, baseline=a.baseline,
        stride=a.stride, method=a.method, loss=a.loss,
        weights=spatial_adaptive_weights(sensor.position_noise_m, sensor.rotation_noise_rad, a.baseline),
        max_staleness=config.max_staleness, estimate_conductivity=a.estimate_conductivity,
        max_radius_std=a.max_radius_std, max_relative_step=a.max_relative_step)
