"""The simulated station: open-loop physics, drag, stillness, time-step independence, the camera."""

import cv2
import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RotationMatrix
from pydrake.systems.analysis import Simulator

from drake_eddy.models_gen import MARKER_DICTIONARY, MARKER_ID
from drake_eddy.physics.bodies import PAPER_OBJECTS, RAFT, combine
from drake_eddy.physics.drag import drag_wrench
from drake_eddy.scenario import load_scenario
from drake_eddy.stations import contract
from drake_eddy.stations.sim_station import MakeSimStation, get_plant, set_initial_velocity

RIG = "diagrams/rig.yaml"
NO_DRAG = "drag: {linear: 0.0, quadratic: 0.0, angular_linear: 0.0, angular_quadratic: 0.0}\n"
COMMAND = np.zeros(20)
COMMAND[:5] = [40.0, 0.0, 1.0, 0.0, 10.0]  # coil 0 spins about world y


def composite(shape):
    """Mass, COM and inertia about the COM (raft frame R) of raft plus object, from bodies.py alone."""
    spec = PAPER_OBJECTS[shape]
    half_height = spec.bounding_box()[2] / 2
    p_RBo = np.array([0.0, 0.0, -RAFT.dimensions["length"] / 2 - half_height])
    properties, p_RCcm = combine([(RAFT.properties(), np.zeros(3)), (spec.properties(), p_RBo)])
    return properties.mass, p_RCcm, properties.inertia, p_RBo


def simulate(scenario, command, times):
    station = MakeSimStation(scenario)
    simulator = Simulator(station)
    context = simulator.get_mutable_context()
    station.GetInputPort(contract.DIPOLE_COMMANDS).FixValue(context, command)
    set_initial_velocity(station, context, scenario)
    out = []
    for t in times:
        simulator.AdvanceTo(t)
        out.append(dict(state=station.GetOutputPort("truth.state").Eval(context).copy(),
                        wrench=station.GetOutputPort("truth.wrench").Eval(context).copy()))
    return station, out


def step_times(scenario, start, end):
    """The plant's step times k h in [start, end] (h = plant_time_step) and h."""
    from drake_eddy.stations.sim_station import plant_time_step

    h = plant_time_step(scenario)
    return [k * h for k in range(int(round(start / h)), int(round(end / h)) + 1)], h


@pytest.mark.parametrize("shape", ["copper_sphere", "copper_cuboid"])
def test_planar_open_loop_moves_as_the_truth_wrench_predicts(shape):
    """Over 2 s the velocity changes by the impulse of the truth wrench over the mass matrix of raft
    plus object (bodies.py): the plant applies at each step the wrench of the state at the step's start,
    so the impulse is h times the sum of the wrenches sampled at the steps."""
    scenario = load_scenario(RIG, "OpenLoopCopper", NO_DRAG + f"object: {{shape: {shape}}}")
    times, h = step_times(scenario, 1.0, 3.0)
    _, out = simulate(scenario, COMMAND, times)
    mass, _, inertia, _ = composite(shape)
    impulse = h * np.sum([sample["wrench"] for sample in out[:-1]], axis=0)
    dv = out[-1]["state"][3:] - out[0]["state"][3:]  # planar joint: [vx, vy, yaw rate]
    np.testing.assert_allclose(dv[:2], impulse[3:5] / mass, rtol=1e-6)
    assert dv[2] == pytest.approx(impulse[2] / inertia[2, 2], rel=1e-6)
    assert np.linalg.norm(impulse[3:5]) > 2e-5  # the test is not vacuous


@pytest.mark.parametrize("shape", ["copper_sphere", "copper_cuboid"])
def test_free_open_loop_moves_as_the_truth_wrench_predicts(shape):
    """The free object alone (no raft, no gravity, no drag): the changes of its linear momentum and of
    its angular momentum about its centre (world frame, I_W = R I R^T as it turns; the cuboid's I is not
    isotropic) are the impulses of the force and of the torque, the wrench sampled at the plant's steps;
    the mass and inertia are the object's own (bodies.py)."""
    scenario = load_scenario(RIG, "OpenLoopCopperFree", f"time_step: 0.002\nobject: {{shape: {shape}}}\n"
                             "raft: {initial_spatial_velocity: [0.0, 0.2, 0.3, 0.0, 0.0, 0.0]}")
    times, h = step_times(scenario, 0.5, 1.5)
    _, out = simulate(scenario, COMMAND, times)
    properties = PAPER_OBJECTS[shape].properties()

    def momenta(sample):  # free body: q = [quaternion, p_WBo], v = [w_WB, v_WBo]
        state = sample["state"]
        R_WB = RotationMatrix(Quaternion(state[:4] / np.linalg.norm(state[:4]))).matrix()
        w, v = state[7:10], state[10:13]
        return properties.mass * v, R_WB @ properties.inertia @ R_WB.T @ w

    impulse = h * np.sum([sample["wrench"] for sample in out[:-1]], axis=0)  # [torque about the centre; force]
    (p0, L0), (p1, L1) = momenta(out[0]), momenta(out[-1])
    np.testing.assert_allclose(p1 - p0, impulse[3:], rtol=2e-3, atol=2e-3 * np.abs(impulse[3:]).max())
    np.testing.assert_allclose(L1 - L0, impulse[:3], rtol=2e-3, atol=2e-3 * np.abs(impulse[:3]).max())
    assert abs(impulse[5]) > 1e-6  # free variant: the vertical force acts too (no water, no gravity)


def test_free_variant_is_the_object_alone_at_its_initial_pose():
    """raft.initial_position and initial_rpy_deg place the object's centre; there is no raft or tank,
    the one free body is the object, and the sensor reads the object's own frame."""
    from pydrake.math import RollPitchYaw

    scenario = load_scenario(RIG, "OpenLoopCopperFree",
                             "raft: {initial_position: [0.01, -0.02, 0.03], initial_rpy_deg: [10.0, -20.0, 30.0]}\n"
                             "sensor: {position_noise_m: 0.0, rotation_noise_rad: 0.0}")
    station, (sample,) = simulate(scenario, COMMAND * 0, [0.1])
    plant = station.plant
    assert not plant.HasModelInstanceNamed("raft") and not plant.HasModelInstanceNamed("tank")
    assert plant.num_positions() == 7 and plant.gravity_field().gravity_vector().tolist() == [0, 0, 0]
    assert station.raft_plant.raft.index() == station.raft_plant.object.index()
    state = sample["state"]
    np.testing.assert_allclose(state[4:7], [0.01, -0.02, 0.03], atol=1e-12)
    R = RotationMatrix(Quaternion(state[:4])).matrix()
    np.testing.assert_allclose(R, RollPitchYaw(np.radians([10.0, -20.0, 30.0])).ToRotationMatrix().matrix(),
                               atol=1e-12)


def test_zero_command_raft_does_not_move():
    scenario = load_scenario(RIG, "OpenLoopCopper")
    _, (a,) = simulate(scenario, np.zeros(20), [10.0])
    np.testing.assert_array_equal(a["state"], 0)
    np.testing.assert_array_equal(a["wrench"], 0)


def test_drag_only_velocity_decays_as_the_drag_law_says():
    from scipy.integrate import solve_ivp

    scenario = load_scenario(RIG, "OpenLoopCopper", "raft: {initial_velocity: [0.004, -0.003, 0.05]}\ntime_step: 0.002")
    times = [5.0, 10.0, 20.0]
    _, out = simulate(scenario, np.zeros(20), times)
    mass, _, inertia, _ = composite("copper_sphere")
    d = scenario.drag

    def rhs(t, v):
        wrench = drag_wrench(np.array([0, 0, v[2], v[0], v[1], 0]), d.linear, d.quadratic, d.angular_linear,
                             d.angular_quadratic)
        return [wrench[3] / mass, wrench[4] / mass, wrench[2] / inertia[2, 2]]

    reference = solve_ivp(rhs, (0, 20), [0.004, -0.003, 0.05], t_eval=times, rtol=1e-10, atol=1e-14).y.T
    # Within the plant's time-discretisation error: the drag acts as an explicit force, an error of about
    # h t / (2 tau^2) in the velocity, 7e-4 at 20 s for h = 0.002 s and the light raft's 5.3 s yaw tau.
    for sample, expected in zip(out, reference):
        np.testing.assert_allclose(sample["state"][3:], expected, rtol=1e-3, atol=0)
    assert np.linalg.norm(out[-1]["state"][3:5]) < 0.6 * 0.005  # it really decayed


def test_result_does_not_change_when_the_steps_shrink():
    base = "duration: 20.0\n"
    coarse = load_scenario(RIG, "OpenLoopCopper", base)
    fine = load_scenario(RIG, "OpenLoopCopper", base + "time_step: 0.0125\nrig: {coil_period: 0.0125}\n")
    _, (a,) = simulate(coarse, COMMAND, [20.0])
    _, (b,) = simulate(fine, COMMAND, [20.0])
    displacement = np.linalg.norm(b["state"][:2])
    assert displacement > 1e-3
    assert np.linalg.norm(a["state"][:2] - b["state"][:2]) < 0.01 * displacement
    assert abs(a["state"][2] - b["state"][2]) < 0.01 * abs(b["state"][2])


def test_plant_step():
    """The ideal sensor interpolates between steps, so the plant keeps the scenario's step; with the
    rendered camera, the largest camera period / 2^m not above time_step: frame times are step times,
    bit for bit."""
    from drake_eddy.stations.sim_station import plant_time_step, sensor_period

    for text in ("", "time_step: 0.01", "sensor: {rate_hz: 15.0}"):
        scenario = load_scenario(RIG, "OpenLoopCopper", text)
        assert plant_time_step(scenario) == scenario.time_step
    for text, period, expected in [("", 1 / 30, 1 / 30), ("time_step: 0.01", 1 / 30, 1 / 120),
                                   ("time_step: 0.0125", 1 / 30, 1 / 120), ("time_step: 0.1", 1 / 30, 1 / 30),
                                   ("sensor: {camera: {fps: 15.0}}", 1 / 15, 1 / 30),
                                   ("sensor: {camera: {fps: 10.0}}", 0.1, 0.05)]:
        scenario = load_scenario(RIG, "OpenLoopCopperCamera", text)
        step = plant_time_step(scenario)
        assert sensor_period(scenario) == period and step == expected, text
        ratio = round(period / step)
        assert all(k * period == (k * ratio) * step for k in range(1, 5000)), text


def moving_raft(variant, kind, frames, text=""):
    """Measurements (frames, 9) of a raft coasting at constant velocity (no drag, coils off, no noise)
    through the station's ideal sensor or the rendered camera and the control stack's ArucoEstimator,
    and the raft's velocity [vx, vy, yaw rate]; each frame read a quarter period after the next one is
    due, so that every frame has been delivered."""
    from pydrake.systems.framework import DiagramBuilder

    from drake_eddy.control_stack import make_aruco_estimator
    from drake_eddy.scenario import load_scenario as load

    velocity = (0.05, -0.02, 0.3)
    scenario = load(RIG, "OpenLoopCopperFree" if variant == "free" else "OpenLoopCopper", NO_DRAG + (
        f"raft: {{variant: {variant}, initial_velocity: {list(velocity)}}}\n"
        f"sensor: {{kind: {kind}, position_noise_m: 0.0, rotation_noise_rad: 0.0}}\n" + text))
    builder = DiagramBuilder()
    station = builder.AddSystem(MakeSimStation(scenario))
    if kind == "rendered":
        reader = builder.AddSystem(make_aruco_estimator(scenario.sensor.camera))
        builder.Connect(station.GetOutputPort(contract.CAMERA_IMAGE), reader.GetInputPort("rgb_image"))
        port = reader.GetOutputPort("measurement")
    else:
        reader, port = station, station.GetOutputPort(contract.MARKER_MEASUREMENT)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    station.GetInputPort(contract.DIPOLE_COMMANDS).FixValue(station.GetMyMutableContextFromRoot(context), COMMAND * 0)
    set_initial_velocity(station, context, scenario)
    out = []
    for k in range(1, frames + 1):
        simulator.AdvanceTo((k + 0.75) / 30.0)
        out.append(port.Eval(reader.GetMyContextFromRoot(context)).copy())
    return np.array(out), np.array(velocity), scenario


@pytest.mark.parametrize("variant", ["planar", "free"])
def test_ideal_frames_show_the_pose_at_their_stamp(variant):
    """Issue 20: the frame stamped t shows the pose at t. With the plant's sampled output ports and its
    0.05 s step, frames showed the pose 17, 33 and 50 ms after their stamp (the state at the step's
    end); now (the sensor interpolating between the plant's steps) the coasting raft is measured where
    it was at t_capture, to rounding."""
    from drake_eddy.rig import marker_height, object_height

    frames, velocity, scenario = moving_raft(variant, "ideal", 30)
    t = frames[:, 1]
    assert np.all(frames[:, 0] == 1) and np.allclose(np.diff(t), 1 / 30)
    np.testing.assert_allclose(frames[:, 2:4], np.outer(t, velocity[:2]), rtol=0, atol=1e-12)
    z = object_height(scenario.object.shape) if variant == "free" else marker_height()  # free: the object's frame
    np.testing.assert_allclose(frames[:, 4], z, atol=1e-12)
    yaw = 2 * np.arctan2(frames[:, 8], frames[:, 5])  # rotation about z alone: q = (cos, 0, 0, sin)(yaw / 2)
    expected = velocity[2] * t
    if variant == "free":  # its quaternion steps q += h/2 [0, w] q, normalised: 2 atan(w h / 2) per step
        from drake_eddy.stations.sim_station import plant_time_step

        h = plant_time_step(scenario)
        expected = t / h * 2 * np.arctan(velocity[2] * h / 2)  # 3e-5 below w t; a frame's lead was 1e-2 rad
    np.testing.assert_allclose(yaw, expected, atol=1e-12)


def test_rendered_frames_show_the_pose_at_their_stamp():
    """End to end through the rendered camera and the ArucoEstimator: the marker position measured in a
    frame, against the true position at the frame's t_capture, converted to a time along the velocity:
    on average 0 (it was 16 ms ahead: frames showed the future)."""
    frames, velocity, _ = moving_raft("planar", "rendered", 45)
    valid = frames[:, 0] == 1
    assert valid.mean() > 0.9
    t = frames[valid, 1]
    error = frames[valid, 2:4] - np.outer(t, velocity[:2])
    lead = error @ velocity[:2] / (velocity[:2] @ velocity[:2])  # [s]: > 0 shows a later pose
    print(f"\nrendered frames' lead over their stamps: mean {lead.mean() * 1e3:.2f} ms, std {lead.std() * 1e3:.2f} ms")
    assert abs(lead.mean()) < 0.004


def test_ideal_sensor_object_centre_noise_on_the_planar_raft():
    """Issue 20: the planar raft cannot tilt, so the ideal sensor's rotation noise is yaw only, and the
    object centre a smoother computes, p_WM + R_WM p_MBo, has the position noise alone (200 um); tilt
    noise of 2 mrad through |p_MBo| = 40.5 mm added 81 um in quadrature (216 um)."""
    from drake_eddy.rig import object_offset_in_marker
    from drake_eddy.signals import measurement_rotation

    scenario = load_scenario(RIG, "OpenLoopCopper", "duration: 40.0")
    station = MakeSimStation(scenario)
    simulator = Simulator(station)
    context = simulator.get_mutable_context()
    station.GetInputPort(contract.DIPOLE_COMMANDS).FixValue(context, np.zeros(20))
    p_MBo = object_offset_in_marker(scenario.object.shape)
    centres, yaws, normals = [], [], []
    for k in range(1200):
        simulator.AdvanceTo((k + 0.5) / 30.0)
        m = station.GetOutputPort(contract.MARKER_MEASUREMENT).Eval(context)
        R_WM = measurement_rotation(m)
        centres.append(m[2:5] + R_WM @ p_MBo)
        yaws.append(np.arctan2(R_WM[1, 0], R_WM[0, 0]))
        normals.append(R_WM[:, 2])
    centres = np.array(centres)
    sigma = scenario.sensor.position_noise_m
    print(f"\nobject centre noise [um]: {centres[:, :2].std(axis=0) * 1e6}")
    np.testing.assert_allclose(centres[:, :2].std(axis=0), sigma, rtol=0.04)  # 1200 frames: 2% spread
    assert np.std(yaws) == pytest.approx(scenario.sensor.rotation_noise_rad, rel=0.06)
    np.testing.assert_allclose(normals, np.tile([0.0, 0.0, 1.0], (1200, 1)), atol=1e-15)  # no tilt


def project(camera_config, p_W):
    """Pixel (u, v) of world point p_W in the overhead camera (pinhole, Drake's camera frame)."""
    color, _ = camera_config.MakeCameras()
    info = color.core().intrinsics()
    X_WC = camera_config.X_PB.GetDeterministicValue().multiply(color.core().sensor_pose_in_camera_body())
    p_C = X_WC.inverse().multiply(p_W)
    return np.array([info.focal_x() * p_C[0] / p_C[2] + info.center_x(),
                     info.focal_y() * p_C[1] / p_C[2] + info.center_y()])


@pytest.mark.parametrize("xy, yaw_deg", [((0.0, 0.0), 0.0), ((0.12, -0.08), 30.0), ((-0.2, 0.1), -75.0)])
def test_rendered_camera_shows_the_marker_where_the_pose_says(xy, yaw_deg):
    scenario = load_scenario(RIG, "OpenLoopCopperCamera",
                             f"raft: {{initial_xy: [{xy[0]}, {xy[1]}], initial_yaw_deg: {yaw_deg}}}")
    station = MakeSimStation(scenario)
    simulator = Simulator(station)
    context = simulator.get_mutable_context()
    station.GetInputPort(contract.DIPOLE_COMMANDS).FixValue(context, np.zeros(20))
    simulator.AdvanceTo(1e-3)  # the camera's first frame, at t = 0
    image = station.GetOutputPort(contract.CAMERA_IMAGE).Eval(context)
    rgb = np.asarray(image.data)[:, :, :3]
    assert rgb.shape == (scenario.sensor.camera.height, scenario.sensor.camera.width, 3)
    gray = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(MARKER_DICTIONARY))
    corners, ids, _ = detector.detectMarkers(gray)
    assert ids is not None and list(ids.ravel()) == [MARKER_ID]
    corners = corners[0].reshape(4, 2)
    plant = get_plant(station)
    X_WM = plant.GetFrameByName("marker").CalcPoseInWorld(plant.GetMyContextFromRoot(context))
    np.testing.assert_allclose(corners.mean(axis=0), project(scenario.sensor.camera, X_WM.translation()), atol=1.0)
    # Corner 0 -> 1 runs along the marker's +x axis: the image shows the raft's yaw.
    tip = project(scenario.sensor.camera, X_WM.multiply([0.02, 0, 0]))
    seen = corners[1] - corners[0]
    expected = tip - project(scenario.sensor.camera, X_WM.translation())
    angle = np.degrees(np.arccos(np.clip(seen @ expected / np.linalg.norm(seen) / np.linalg.norm(expected), -1.0, 1.0)))
    assert angle < 2.0


def lit_centre(color_camera):
    """(x, y) midpoint of the lit pixel range [OpenCV pixel coordinates] of a 20 mm white plate 0.5 m
    ahead on the optical axis, rendered by RenderEngineVtk with ``color_camera``. The plate has hard
    edges, so a pixel is lit when its centre falls on it: the midpoint is where the renderer puts the
    optical axis."""
    from pydrake.geometry import (
        Box,
        GeometryId,
        MakeRenderEngineVtk,
        PerceptionProperties,
        RenderEngineVtkParams,
        RenderLabel,
        Rgba,
    )
    from pydrake.math import RigidTransform
    from pydrake.systems.sensors import ImageRgba8U

    engine = MakeRenderEngineVtk(RenderEngineVtkParams(default_clear_color=[0, 0, 0]))
    props = PerceptionProperties()
    props.AddProperty("phong", "diffuse", Rgba(1, 1, 1, 1))
    props.AddProperty("label", "id", RenderLabel(1))
    X_CS = color_camera.core().sensor_pose_in_camera_body()
    engine.RegisterVisual(GeometryId.get_new_id(), Box(0.02, 0.02, 1e-3), props,
                          X_CS.multiply(RigidTransform([0, 0, 0.5])),
                          False)
    engine.UpdateViewpoint(X_CS)
    info = color_camera.core().intrinsics()
    image = ImageRgba8U(info.width(), info.height())
    engine.RenderColorImage(color_camera, image)
    ys, xs = np.nonzero(np.asarray(image.data)[:, :, 0] > 0)
    return 0.5 * (xs.min() + xs.max()), 0.5 * (ys.min() + ys.max())


def test_rendered_camera_has_the_declared_principal_point():
    """RenderEngineVtk draws the optical axis VTK_PRINCIPAL_POINT_OFFSET_PX from its CameraInfo's centre
    (this fails if a Drake release changes that); the sim station's cameras compensate, so the rendered
    image has the intrinsics the scenario declares."""
    from pydrake.geometry import ClippingRange, ColorRenderCamera, RenderCameraCore
    from pydrake.math import RigidTransform
    from pydrake.systems.sensors import CameraInfo

    from drake_eddy.stations.sim_station import VTK_PRINCIPAL_POINT_OFFSET_PX, vtk_cameras

    for centre in [(319.5, 239.5), (300.0, 250.0)]:
        info = CameraInfo(640, 480, 579.4, 579.4, *centre)
        raw = ColorRenderCamera(RenderCameraCore("vtk", info, ClippingRange(0.01, 10.0), RigidTransform()), False)
        assert lit_centre(raw) == (centre[0] + VTK_PRINCIPAL_POINT_OFFSET_PX, centre[1] + VTK_PRINCIPAL_POINT_OFFSET_PX)
    config = load_scenario("diagrams/square.yaml", "SquareCopperCamera").sensor.camera
    declared = config.MakeCameras()[0].core().intrinsics()
    color, depth = vtk_cameras(config)
    assert lit_centre(color) == (declared.center_x(), declared.center_y())
    assert depth.core().intrinsics().center_x() == color.core().intrinsics().center_x()


def test_the_camera_does_not_render_the_translucent_tank_but_clears_to_the_water_colour():
    """hide_translucent_from_cameras: no translucent perception geometry is left (the tank's water,
    bottom and walls keep their illustration role for Meshcat), and the camera's background, where the
    water was, is the water's colour from models/tank.sdf (0.35, 0.6, 0.9), unlit."""
    from pydrake.geometry import Role


    scenario = load_scenario(RIG, "OpenLoopCopperCamera")
    station = MakeSimStation(scenario)
    inspector = station.raft_plant.scene_graph.model_inspector()
    perceived = [inspector.GetName(g) for g in inspector.GetAllGeometryIds(Role.kPerception)]
    illustrated = [inspector.GetName(g) for g in inspector.GetAllGeometryIds(Role.kIllustration)]
    assert "tank::water" in illustrated and not any(name.startswith("tank::") for name in perceived)
    assert "raft::marker" in perceived and any(name.endswith("::coils") for name in perceived)
    simulator = Simulator(station)
    context = simulator.get_mutable_context()
    station.GetInputPort(contract.DIPOLE_COMMANDS).FixValue(context, np.zeros(20))
    simulator.AdvanceTo(1e-3)  # the camera's first frame, at t = 0
    image = np.asarray(station.GetOutputPort(contract.CAMERA_IMAGE).Eval(context).data)
    corner = image[2, 2, :3].astype(float)  # the tank's corner: nothing in front of the water
    np.testing.assert_allclose(corner, 255 * np.array([0.35, 0.6, 0.9]), atol=1.5)
