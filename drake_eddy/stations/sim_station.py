"""The simulated rig as one Diagram: plant, coils, eddy-current wrench, water drag and the camera."""

from pydrake.common.value import Value
from pydrake.geometry import (
    CalcVolume,
    ColorRenderCamera,
    DepthRenderCamera,
    MakeRenderEngineVtk,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    RenderCameraCore,
    RenderEngineVtkParams,
    Rgba,
    Role,
)
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import ExternallyAppliedSpatialForceMultiplexer
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import ZeroOrderHold
from pydrake.systems.sensors import CameraInfo, ImageRgba8U, RgbdSensor

from drake_eddy.realism import true_coil_positions, true_drag, truth_errors
from drake_eddy.rig import (
    initial_spatial_velocity,
    make_omnimagnets,
    object_parameters,
    wrench_model_of,
)
from drake_eddy.rig_config import thermal_model
from drake_eddy.stations import contract
from drake_eddy.stations.raft_plant import AddRaftPlant
from drake_eddy.systems.camera_blackout import CameraBlackout
from drake_eddy.systems.coil_array import CoilArray
from drake_eddy.systems.coil_overlay import CoilOverlay
from drake_eddy.systems.dipole_errors import DipoleErrors
from drake_eddy.systems.eddy_current_wrench import EddyCurrentWrench
from drake_eddy.systems.frame_delay import FrameDelay
from drake_eddy.systems.marker_sensor import MarkerSensor
from drake_eddy.systems.raft_tilt import RaftTilt
from drake_eddy.systems.water_disturbance import WaterDisturbance
from drake_eddy.systems.water_drag import WaterDrag

VTK_PRINCIPAL_POINT_OFFSET_PX = -0.5
"""Where RenderEngineVtk (Drake 1.58) draws the principal point, relative to its CameraInfo's
(center_x, center_y), in OpenCV's pixel convention (integer coordinates at pixel centres), in both
axes: measured by tests/stations/test_sim_station.py, which fails if a Drake release changes it (the
subject of Drake's pull request #10190)."""


def _shifted_core(core, offset_px):
    info = core.intrinsics()
    shifted = CameraInfo(info.width(), info.height(), info.focal_x(), info.focal_y(),
                         info.center_x() + offset_px, info.center_y() + offset_px)
    return RenderCameraCore(core.renderer_name(), shifted, core.clipping(), core.sensor_pose_in_camera_body())


def vtk_cameras(camera_config):
    """(ColorRenderCamera, DepthRenderCamera) of a Drake CameraConfig for RenderEngineVtk, with the
    intrinsics given to the renderer shifted by -VTK_PRINCIPAL_POINT_OFFSET_PX so that the rendered
    image has the CameraInfo the config declares: the images are then those of an ideal camera with the
    intrinsics the estimator is given, as a calibrated camera's are on the rig."""
    color, depth = camera_config.MakeCameras()
    shift = -VTK_PRINCIPAL_POINT_OFFSET_PX
    return (ColorRenderCamera(_shifted_core(color.core(), shift), color.show_window()),
            DepthRenderCamera(_shifted_core(depth.core(), shift), depth.depth_range()))


def hide_translucent_from_cameras(station_plant):
    """Removes the perception role of every translucent geometry of the plant (perception diffuse
    alpha < 1: the tank's water, bottom and walls); illustration (Meshcat) keeps them. Returns the
    colour (Rgba, opaque) the camera should clear to: the largest such geometry's (the water's), or None
    if there is none.

    Why: software OpenGL (what RenderEngineVtk gets on a machine without a GPU) shades every pixel of
    the tank's large translucent faces, in several depth-peeling passes: a 640x480 frame of the rig took
    22 ms with them and about a third of that without. Seen from above through the water, they only tint
    what lies below the raft's marker, which the marker detection never reads; clearing to the water's
    colour keeps the image's look."""
    scene_graph, plant = station_plant.scene_graph, station_plant.plant
    inspector = scene_graph.model_inspector()
    largest, colour = -1.0, None
    for geometry_id in inspector.GetAllGeometryIds(Role.kPerception):
        properties = inspector.GetPerceptionProperties(geometry_id)
        if not properties.HasProperty("phong", "diffuse"):
            continue
        diffuse = properties.GetProperty("phong", "diffuse")
        if diffuse.a() >= 1.0:
            continue
        volume = CalcVolume(inspector.GetShape(geometry_id))
        if volume > largest:
            largest, colour = volume, Rgba(diffuse.r(), diffuse.g(), diffuse.b(), 1.0)
        scene_graph.RemoveRole(plant.get_source_id(), geometry_id, Role.kPerception)
    return colour


def AddRenderedCamera(builder, station_plant, camera_config):
    """Adds RenderEngineVtk, an RgbdSensor from a Drake CameraConfig (``vtk_cameras``) and a zero-order
    hold sampling its colour image every 1/fps s (only colour is rendered); returns the hold, whose
    output is the image (the pinhole image: AddCameraRealism adds the lens, the latency and the drops).
    The camera does not render translucent geometry; it clears to the water's colour instead
    (``hide_translucent_from_cameras``)."""
    scene_graph = station_plant.scene_graph
    background = hide_translucent_from_cameras(station_plant)
    if not scene_graph.HasRenderer(camera_config.renderer_name):
        params = RenderEngineVtkParams()
        if background is not None:
            params.default_clear_color = background.rgba[:3]
        scene_graph.AddRenderer(camera_config.renderer_name, MakeRenderEngineVtk(params))
    color, depth = vtk_cameras(camera_config)
    sensor = builder.AddNamedSystem("camera", RgbdSensor(
        scene_graph.world_frame_id(), camera_config.X_PB.GetDeterministicValue(), color, depth))
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    image = Value[ImageRgba8U](ImageRgba8U(camera_config.width, camera_config.height))
    hold = builder.AddNamedSystem("camera_sampler", ZeroOrderHold(1.0 / camera_config.fps, image))
    builder.Connect(sensor.color_image_output_port(), hold.get_input_port())
    return hold


def AddCameraRealism(builder, scenario, image):
    """The rendered camera's non-idealities after its sampler's output port ``image``: the lens
    (LensDistortion with ``realism.camera.distortion`` and the camera's own intrinsics), the latency
    (``realism.camera_delays``: extra zero-order holds delaying every frame by whole periods; the stack's
    estimator reads the rest of the latency later in the period), the scenario's sensor blackouts and
    dropped frames (CameraBlackout). Returns the output port of the last stage."""
    from drake_eddy.perception.marker_pose import camera_matrix_from_info
    from drake_eddy.realism import camera_delays
    from drake_eddy.rig import camera_intrinsics_and_pose

    camera = scenario.sensor.camera
    r = scenario.realism.camera
    if r.distortion:
        from drake_eddy.systems.lens_distortion import LensDistortion

        info, _ = camera_intrinsics_and_pose(camera)
        lens = builder.AddNamedSystem("lens_distortion", LensDistortion(
            camera_matrix_from_info(info), r.distortion, camera.width, camera.height))
        builder.Connect(image, lens.get_input_port())
        image = lens.get_output_port()
    period = 1.0 / camera.fps
    extra_holds, _, _ = camera_delays(period, r.latency_s)
    model = Value[ImageRgba8U](ImageRgba8U(camera.width, camera.height))
    for k in range(extra_holds):
        hold = builder.AddNamedSystem(f"camera_latency_{k}", ZeroOrderHold(period, model))
        builder.Connect(image, hold.get_input_port())
        image = hold.get_output_port()
    blackouts = [(b.start, b.duration) for b in scenario.faults.sensor_blackouts]
    if blackouts or scenario.sensor.dropout_probability > 0:
        blackout = builder.AddNamedSystem("camera_blackout", CameraBlackout(
            camera.width, camera.height, blackouts, drop_probability=scenario.sensor.dropout_probability,
            period=period, seed=scenario.seed))
        builder.Connect(image, blackout.get_input_port())
        image = blackout.get_output_port()
    return image


def sensor_period(scenario):
    """The period [s] of the station's sensor: 1 / ``sensor.rate_hz`` (ideal) or 1 / ``camera.fps``."""
    sensor = scenario.sensor
    return 1.0 / (sensor.rate_hz if sensor.kind == "ideal" else sensor.camera.fps)


def plant_time_step(scenario):
    """The plant's step [s]. A discrete plant holds over each step the state of the step's end, so a
    frame sampled between steps would show the pose of up to one step after its stamp (the simulator
    would be optimistic about latency). The ideal MarkerSensor interpolates between steps (see its
    ``plant_time_step``), so with it the plant steps at ``scenario.time_step``, for speed. A rendered
    image cannot be interpolated: with the rendered camera the plant steps at the largest
    camera period / 2^m (m = 0, 1, ...) not above ``scenario.time_step``, so that every frame falls on a
    step, sampled simultaneously with the plant's update: it shows the state at its stamp. (The halvings
    are exact in floating point, so frame and step times are the same numbers. Default: 1/30 s; the
    rendering costs far more than the 1.5 times as many plant steps.)"""
    if scenario.sensor.kind == "ideal":
        return scenario.time_step
    period = sensor_period(scenario)
    step = period
    while step > scenario.time_step * (1.0 + 1e-12):
        step *= 0.5
    return step


class SimStation(Diagram):
    """The simulated station for a scenario (see ``MakeSimStation``), with what it is made of:
    ``raft_plant`` (stations.raft_plant.RaftPlant: plant, scene graph, bodies), ``plant``, ``coils``
    (CoilArray) and ``eddy_current_wrench`` (EddyCurrentWrench), for the experiment runner (initial
    velocity, the mid-run radius step) and tests. These are references to subsystems; all state is in
    the Context."""

    def __init__(self, scenario, meshcat=None):
        super().__init__()
        builder = DiagramBuilder()
        self.raft_plant = AddRaftPlant(builder, scenario, time_step=plant_time_step(scenario))
        self.plant = self.raft_plant.plant
        self.coils, self.eddy_current_wrench = _AddSimStationSystems(builder, scenario, self.raft_plant, meshcat)
        builder.BuildInto(self)
        self.set_name("station")


def MakeSimStation(scenario, meshcat=None):
    """The simulated station for ``scenario`` (drake_eddy.scenario.Scenario): a Diagram (SimStation)
    named "station" exporting the contract ports of drake_eddy.stations.contract plus sim-only
    ``truth.*`` outputs.

    Inside: the raft plant (drake_eddy.stations.raft_plant), stepping at ``plant_time_step`` (every frame
    shows the state at its stamp), CoilArray (the rig's limits),
    EddyCurrentWrench on the object (``scenario.object.model``, truth by default: anisotropic for
    the nonspherical objects, see rig.wrench_model_of), WaterDrag on the raft
    (planar variant) and the sensor: the ideal MarkerSensor or a rendered RgbdSensor. With ``meshcat``,
    the scene (illustration geometry) is drawn, with an arrow per coil and the object's path.
    """
    return SimStation(scenario, meshcat)


def _AddSimStationSystems(builder, scenario, station_plant, meshcat):
    """Adds the coils, the wrench, the drag, the water, the sensors and the ports around
    ``station_plant``; returns (CoilArray, EddyCurrentWrench).

    The truth differs from the scenario's (believed) values by ``realism`` (drake_eddy.realism): the
    coil stage realises the commands with the believed Omnimagnets (as the coil driver does; with
    ``rig.electrical``'s voltage limit and ``realism.coils.current_noise_a``) and reports those dipoles;
    DipoleErrors turns them into the true ones (gain and axis errors) for the wrench, which acts from the
    true coil positions; the drag has the true coefficients; WaterDisturbance pushes the raft and
    RaftTilt tilts what the wrench and the ideal sensor see."""
    plant = station_plant.plant
    rig = scenario.rig
    realism = scenario.realism
    omnimagnets = make_omnimagnets(rig)
    errors = truth_errors(scenario)
    positions = true_coil_positions(scenario)

    failures = [(f.coil, f.start, f.duration) for f in scenario.faults.coil_failures]
    coils = builder.AddNamedSystem("coils", CoilArray(
        omnimagnets, m_max=rig.m_max, period=rig.coil_period, max_freq_hz=rig.max_freq_hz,
        current_lag_time_constant=rig.current_lag_time_constant, thermal=thermal_model(rig), failures=failures,
        current_noise_a=realism.coils.current_noise_a, seed=scenario.seed))
    true_dipoles = coils.GetOutputPort("dipoles")
    if errors.any_dipole_error:
        dipole_errors = builder.AddNamedSystem("dipole_errors", DipoleErrors(errors.gain_factors,
                                                                             errors.axis_rotations))
        builder.Connect(true_dipoles, dipole_errors.get_input_port())
        true_dipoles = dipole_errors.get_output_port()
    body_poses = plant.get_body_poses_output_port()
    water = realism.water
    if water.tilt_std_rad > 0 and scenario.raft.variant == "planar":
        tilt = builder.AddNamedSystem("raft_tilt", RaftTilt(
            [station_plant.raft.index(), station_plant.object.index()], water.tilt_std_rad,
            water.tilt_time_constant_s, water.period_s, scenario.seed))
        builder.Connect(body_poses, tilt.get_input_port())
        body_poses = tilt.get_output_port()
    radius, conductivity = object_parameters(scenario)
    model, ellipsoid = wrench_model_of(scenario)
    wrench = builder.AddNamedSystem("eddy_current_wrench", EddyCurrentWrench(
        station_plant.object.index(), positions, radius, conductivity, model=model, ellipsoid=ellipsoid))
    builder.Connect(true_dipoles, wrench.GetInputPort("dipoles"))
    builder.Connect(body_poses, wrench.GetInputPort("body_poses"))
    # The object's spin changes the currents induced in it (the planar raft's yaw rate too).
    builder.Connect(plant.get_body_spatial_velocities_output_port(), wrench.GetInputPort("body_spatial_velocities"))

    force_sources = [wrench.GetOutputPort("spatial_forces")]
    if scenario.raft.variant == "planar":
        drag = builder.AddNamedSystem("water_drag", WaterDrag(station_plant.raft.index(), **true_drag(scenario)))
        builder.Connect(plant.get_body_spatial_velocities_output_port(), drag.get_input_port())
        force_sources.append(drag.get_output_port())
        if water.force_std_n > 0 or water.torque_std_nm > 0:
            disturbance = builder.AddNamedSystem("water_disturbance", WaterDisturbance(
                station_plant.raft.index(), water.force_std_n, water.torque_std_nm, water.time_constant_s,
                water.period_s, scenario.seed))
            force_sources.append(disturbance.get_output_port())
    forces = builder.AddNamedSystem("forces", ExternallyAppliedSpatialForceMultiplexer(len(force_sources)))
    for i, source in enumerate(force_sources):
        builder.Connect(source, forces.get_input_port(i))
    builder.Connect(forces.get_output_port(), plant.get_applied_spatial_force_input_port())

    builder.ExportInput(coils.get_input_port(), contract.DIPOLE_COMMANDS)
    builder.ExportOutput(coils.GetOutputPort("dipoles"), contract.DIPOLES)
    builder.ExportOutput(coils.GetOutputPort("health"), contract.COIL_HEALTH)

    sensor = scenario.sensor
    raft_index = station_plant.raft.index()
    blackouts = [(b.start, b.duration) for b in scenario.faults.sensor_blackouts]
    if sensor.kind == "ideal":
        marker = builder.AddNamedSystem("marker_sensor", MarkerSensor(
            raft_index, station_plant.X_RM, sensor.rate_hz, sensor.position_noise_m, sensor.rotation_noise_rad,
            sensor.dropout_probability, scenario.seed, planar=scenario.raft.variant == "planar",
            plant_time_step=plant.time_step(), blackouts=blackouts,
            stamp_jitter_s=realism.camera.exposure_jitter_s, truth_output=True))
        builder.Connect(body_poses, marker.get_input_port())
        truth = marker.GetOutputPort("truth_measurement")  # the noise-free frames of the same sensor
        measurement = marker.GetOutputPort("measurement")
        if realism.camera.latency_s > 0:
            delay = builder.AddNamedSystem("sensor_latency", FrameDelay(1.0 / sensor.rate_hz,
                                                                        realism.camera.latency_s))
            builder.Connect(measurement, delay.get_input_port())
            measurement = delay.get_output_port()
        builder.ExportOutput(measurement, contract.MARKER_MEASUREMENT)
    else:
        image = AddRenderedCamera(builder, station_plant, sensor.camera).get_output_port()
        builder.ExportOutput(AddCameraRealism(builder, scenario, image), contract.CAMERA_IMAGE)

        truth_marker = builder.AddNamedSystem("truth_marker", MarkerSensor(
            raft_index, station_plant.X_RM, 1.0 / sensor_period(scenario), plant_time_step=plant.time_step()))
        builder.Connect(body_poses, truth_marker.get_input_port())
        truth = truth_marker.get_output_port()
    builder.ExportOutput(truth, "truth.marker_pose")
    builder.ExportOutput(plant.get_state_output_port(), "truth.state")
    builder.ExportOutput(plant.get_body_poses_output_port(), "truth.body_poses")
    builder.ExportOutput(wrench.GetOutputPort("wrench"), "truth.wrench")

    if meshcat is not None:
        period = meshcat_period(scenario)
        MeshcatVisualizer.AddToBuilder(builder, station_plant.scene_graph, meshcat,
                                       MeshcatVisualizerParams(publish_period=period))
        AddCoilOverlay(builder, meshcat, coils, plant, station_plant, positions, rig.m_max, period)
    return coils, wrench


def meshcat_period(scenario):
    """Meshcat's publish period [s]: 0.1 s, or longer so a long run records at most ~1500 frames."""
    return max(0.1, scenario.duration / 1500.0)


def AddCoilOverlay(builder, meshcat, coils, plant, station_plant, positions, m_max, period):
    """Per-coil axis arrows and the object's path in Meshcat."""
    overlay = builder.AddNamedSystem("coil_overlay", CoilOverlay(
        meshcat, positions, m_max, station_plant.object.index(), publish_period=period))
    builder.Connect(coils.GetOutputPort("dipoles"), overlay.GetInputPort("dipoles"))
    builder.Connect(plant.get_body_poses_output_port(), overlay.GetInputPort("body_poses"))


def get_plant(station):
    """The MultibodyPlant inside a SimStation."""
    return station.plant


def set_initial_velocity(station, root_context, scenario):
    """Sets the object's initial velocity (rig.initial_spatial_velocity: ``raft.initial_spatial_velocity``
    [w; v] (rad/s, m/s, world), else ``raft.initial_velocity`` [vx, vy, yaw rate]) in the SimStation
    ``station``'s part of ``root_context``: the planar raft's [vx, vy, yaw rate], or the free object's
    spatial velocity at its centre."""
    plant = station.plant
    plant_context = plant.GetMyMutableContextFromRoot(root_context)
    V = initial_spatial_velocity(scenario)
    if scenario.raft.variant == "planar":
        plant.SetVelocities(plant_context, [V[3], V[4], V[2]])
    else:
        plant.SetFreeBodySpatialVelocity(plant_context, station.raft_plant.raft, SpatialVelocity(w=V[:3], v=V[3:]))
