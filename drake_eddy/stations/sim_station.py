"""The simulated rig as one Diagram: plant, coils, eddy-current wrench, water drag and the camera."""

import numpy as np
from pydrake.geometry import (ColorRenderCamera, DepthRenderCamera, MakeRenderEngineVtk, MeshcatVisualizer,
                              MeshcatVisualizerParams, RenderCameraCore, RenderEngineVtkParams)
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import ExternallyAppliedSpatialForceMultiplexer
from pydrake.systems.framework import DiagramBuilder
from pydrake.common.value import Value
from pydrake.systems.primitives import ZeroOrderHold
from pydrake.systems.sensors import CameraInfo, ImageRgba8U, RgbdSensor

from drake_eddy.physics.anisotropic import EquivalentEllipsoid
from drake_eddy.physics.bodies import PAPER_OBJECTS
from drake_eddy.physics.coils import Omnimagnet
from drake_eddy.stations import contract
from drake_eddy.stations.raft_plant import AddRaftPlant, coil_pose, object_sphere_radius
from drake_eddy.systems.coil_array import CoilArray
from drake_eddy.systems.eddy_current_wrench import EddyCurrentWrench
from drake_eddy.systems.marker_sensor import MarkerSensor
from drake_eddy.systems.meshcat_overlays import CoilOverlay
from drake_eddy.systems.water_drag import WaterDrag


def make_omnimagnets(rig):
    """The Omnimagnets (drake_eddy.physics.coils) of a RigConfig, in port order."""
    return [Omnimagnet(p_WC=c.position, gain=c.gain, current_limit=c.current_limit,
                       R_WC=coil_pose(c).rotation().matrix()) for c in rig.coils]


def object_parameters(scenario):
    """(radius [m], conductivity [S/m]) of the simulator's wrench model for ``scenario``'s object."""
    radius = scenario.object.radius or object_sphere_radius(scenario.object.shape)
    conductivity = scenario.object.conductivity or PAPER_OBJECTS[scenario.object.shape].material.conductivity
    return radius, conductivity


def camera_intrinsics_and_pose(camera_config):
    """(CameraInfo, X_WC) of the colour camera of a Drake CameraConfig (its parent frame: the world)."""
    color, _ = camera_config.MakeCameras()
    X_WC = camera_config.X_PB.GetDeterministicValue().multiply(color.core().sensor_pose_in_camera_body())
    return color.core().intrinsics(), X_WC


def wrench_model_of(scenario):
    """(EddyCurrentWrench model, ellipsoid or None) for the scenario's object: "truth" is the sphere
    model for spheres and the anisotropic equivalent-ellipsoid model for the cylinder and the cuboid."""
    spec = PAPER_OBJECTS[scenario.object.shape]
    if scenario.object.model != "truth" or spec.shape == "sphere":
        return scenario.object.model, None
    d = spec.dimensions
    if spec.shape == "cuboid":
        return "anisotropic", EquivalentEllipsoid.of_box(d["lx"], d["ly"], d["lz"])
    return "anisotropic", EquivalentEllipsoid.of_cylinder(d["radius"], d["length"])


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


def add_rendered_camera(builder, station_plant, camera_config):
    """Adds RenderEngineVtk, an RgbdSensor from a Drake CameraConfig (``vtk_cameras``) and a zero-order
    hold sampling its colour image every 1/fps s (only colour is rendered); returns the hold, whose
    output is the image."""
    scene_graph = station_plant.scene_graph
    if not scene_graph.HasRenderer(camera_config.renderer_name):
        scene_graph.AddRenderer(camera_config.renderer_name, MakeRenderEngineVtk(RenderEngineVtkParams()))
    color, depth = vtk_cameras(camera_config)
    sensor = builder.AddNamedSystem("camera", RgbdSensor(
        scene_graph.world_frame_id(), camera_config.X_PB.GetDeterministicValue(), color, depth))
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    image = Value[ImageRgba8U](ImageRgba8U(camera_config.width, camera_config.height))
    hold = builder.AddNamedSystem("camera_sampler", ZeroOrderHold(1.0 / camera_config.fps, image))
    builder.Connect(sensor.color_image_output_port(), hold.get_input_port())
    return hold


def MakeSimStation(scenario, meshcat=None):
    """The simulated station for ``scenario`` (drake_eddy.scenario.Scenario): a Diagram named "station"
    exporting the contract ports of drake_eddy.stations.contract plus sim-only ``truth.*`` outputs.

    Inside: the raft plant (drake_eddy.stations.raft_plant), CoilArray (the rig's limits),
    EddyCurrentWrench on the object (``scenario.object.model``, truth by default: anisotropic for
    the nonspherical objects, see ``wrench_model_of``), WaterDrag on the raft
    (planar variant) and the sensor: the ideal MarkerSensor or a rendered RgbdSensor. With ``meshcat``,
    the scene (illustration geometry) is drawn, with an arrow per coil and the object's path.
    """
    builder = DiagramBuilder()
    station_plant = AddRaftPlant(builder, scenario)
    plant = station_plant.plant
    rig = scenario.rig
    omnimagnets = make_omnimagnets(rig)
    coil_positions = np.array([c.position for c in rig.coils], dtype=float)

    coils = builder.AddNamedSystem("coils", CoilArray(
        omnimagnets, m_max=rig.m_max, period=rig.coil_period, max_freq_hz=rig.max_freq_hz,
        current_lag_time_constant=rig.current_lag_time_constant))
    radius, conductivity = object_parameters(scenario)
    model, ellipsoid = wrench_model_of(scenario)
    wrench = builder.AddNamedSystem("eddy_current_wrench", EddyCurrentWrench(
        station_plant.object.index(), coil_positions, radius, conductivity, model=model, ellipsoid=ellipsoid))
    builder.Connect(coils.get_output_port(), wrench.GetInputPort("dipoles"))
    builder.Connect(plant.get_body_poses_output_port(), wrench.GetInputPort("body_poses"))

    force_sources = [wrench.GetOutputPort("spatial_forces")]
    if scenario.raft.variant == "planar":
        d = scenario.drag
        drag = builder.AddNamedSystem("water_drag", WaterDrag(
            station_plant.raft.index(), d.linear, d.quadratic, d.angular_linear, d.angular_quadratic))
        builder.Connect(plant.get_body_spatial_velocities_output_port(), drag.get_input_port())
        force_sources.append(drag.get_output_port())
    forces = builder.AddNamedSystem("forces", ExternallyAppliedSpatialForceMultiplexer(len(force_sources)))
    for i, source in enumerate(force_sources):
        builder.Connect(source, forces.get_input_port(i))
    builder.Connect(forces.get_output_port(), plant.get_applied_spatial_force_input_port())

    builder.ExportInput(coils.get_input_port(), contract.DIPOLE_COMMANDS)
    builder.ExportOutput(coils.get_output_port(), contract.DIPOLES)

    sensor = scenario.sensor
    raft_index = station_plant.raft.index()
    if sensor.kind == "ideal":
        marker = builder.AddNamedSystem("marker_sensor", MarkerSensor(
            raft_index, station_plant.X_RM, sensor.rate_hz, sensor.position_noise_m, sensor.rotation_noise_rad,
            sensor.dropout_probability, scenario.seed))
        builder.Connect(plant.get_body_poses_output_port(), marker.get_input_port())
        builder.ExportOutput(marker.get_output_port(), contract.MARKER_MEASUREMENT)
    else:
        camera = add_rendered_camera(builder, station_plant, sensor.camera)
        builder.ExportOutput(camera.get_output_port(), contract.CAMERA_IMAGE)

    rate = sensor.rate_hz if sensor.kind == "ideal" else sensor.camera.fps
    truth_marker = builder.AddNamedSystem("truth_marker", MarkerSensor(raft_index, station_plant.X_RM, rate))
    builder.Connect(plant.get_body_poses_output_port(), truth_marker.get_input_port())
    builder.ExportOutput(truth_marker.get_output_port(), "truth.marker_pose")
    builder.ExportOutput(plant.get_state_output_port(), "truth.state")
    builder.ExportOutput(plant.get_body_poses_output_port(), "truth.body_poses")
    builder.ExportOutput(wrench.GetOutputPort("wrench"), "truth.wrench")

    if meshcat is not None:
        period = meshcat_period(scenario)
        MeshcatVisualizer.AddToBuilder(builder, station_plant.scene_graph, meshcat,
                                       MeshcatVisualizerParams(publish_period=period))
        add_coil_overlay(builder, meshcat, coils, plant, station_plant, coil_positions, rig.m_max, period)

    station = builder.Build()
    station.set_name("station")
    return station


def meshcat_period(scenario):
    """Meshcat's publish period [s]: 0.1 s, or longer so a long run records at most ~1500 frames."""
    return max(0.1, scenario.duration / 1500.0)


def add_coil_overlay(builder, meshcat, coils, plant, station_plant, coil_positions, m_max, period):
    """Per-coil axis arrows and the object's path in Meshcat."""
    overlay = builder.AddNamedSystem("coil_overlay", CoilOverlay(
        meshcat, coil_positions, m_max, station_plant.object.index(), publish_period=period))
    builder.Connect(coils.get_output_port(), overlay.GetInputPort("dipoles"))
    builder.Connect(plant.get_body_poses_output_port(), overlay.GetInputPort("body_poses"))


def get_plant(station):
    """The MultibodyPlant inside a sim station."""
    return station.GetSubsystemByName("plant")


def set_initial_velocity(station, root_context, scenario):
    """Sets the raft's initial velocity [vx, vy (m/s), yaw rate (rad/s)] from ``scenario.raft``."""
    plant = get_plant(station)
    plant_context = plant.GetMyMutableContextFromRoot(root_context)
    vx, vy, wz = scenario.raft.initial_velocity
    if scenario.raft.variant == "planar":
        plant.SetVelocities(plant_context, [vx, vy, wz])
    else:
        plant.SetFreeBodySpatialVelocity(plant_context, plant.GetBodyByName("raft"),
                                         SpatialVelocity(w=[0, 0, wz], v=[vx, vy, 0]))
