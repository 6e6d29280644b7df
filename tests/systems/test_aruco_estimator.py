"""Tests of the ArucoEstimator LeafSystem, and the camera path of the control stack."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.sensors import ImageRgba8U

from drake_eddy.control_stack import MakeControlStack, make_aruco_estimator
from drake_eddy.experiment import run_experiment
from drake_eddy.rig import marker_height
from drake_eddy.scenario import load_scenario
from drake_eddy.signals import measurement_pose
from drake_eddy.stations import contract

RIG, SQUARE = "diagrams/rig.yaml", "diagrams/square.yaml"


@pytest.fixture(scope="module")
def frames(render_raft):
    """(image, X_WM, camera config) at the tank centre and 0.15 m along +x."""
    return [(f.image, f.X_WM, f.camera) for f in (render_raft(0.0, 0.0, 0.0), render_raft(0.15, 0.0, 0.0))]


def step(estimator, context, simulator, image, t):
    estimator.get_input_port().FixValue(context, image)
    simulator.AdvanceTo(t)
    measurement = estimator.GetOutputPort("measurement").Eval(context).copy()
    return measurement, estimator.GetOutputPort("counts").Eval(context).copy()


def test_contract_and_measurement(frames):
    image, X_WM, camera = frames[0]
    estimator = make_aruco_estimator(camera)
    assert estimator.get_input_port().get_name() == "rgb_image"
    assert estimator.GetOutputPort("measurement").size() == 9
    assert not estimator.HasDirectFeedthrough(0, 0)
    context = estimator.CreateDefaultContext()
    simulator = Simulator(estimator, context)
    measurement, counts = step(estimator, context, simulator, image, 0.02)  # first update at t = 1/60
    assert measurement[0] == 1 and measurement[1] == pytest.approx(0.0, abs=1e-12)  # captured at t = 0
    assert np.linalg.norm(measurement_pose(measurement).translation() - X_WM.translation()) < 1e-3
    assert measurement_pose(measurement).translation()[2] == pytest.approx(marker_height())
    np.testing.assert_array_equal(counts, [1, 1, 0])


def test_blank_frame_and_impossible_jump_are_rejected(frames):
    (here, _, camera), (there, X_there, _) = frames
    estimator = make_aruco_estimator(camera)
    context = estimator.CreateDefaultContext()
    simulator = Simulator(estimator, context)
    period = 1.0 / camera.fps
    first, _ = step(estimator, context, simulator, here, 0.5 * period + 1e-6)
    blank, counts = step(estimator, context, simulator, ImageRgba8U(camera.width, camera.height), 1.5 * period + 1e-6)
    assert blank[0] == 0 and np.array_equal(blank[2:], first[2:]) and counts[2] == 1
    # 15 cm in one frame is not a raft on water: rejected as an outlier ...
    jumped, counts = step(estimator, context, simulator, there, 2.5 * period + 1e-6)
    assert jumped[0] == 0 and counts[2] == 2
    # ... until the marker has been away long enough (2 s) for the raft to have moved.
    late, _ = step(estimator, context, simulator, there, 2.5 + 0.5 * period)
    assert late[0] == 1
    assert np.linalg.norm(measurement_pose(late).translation() - X_there.translation()) < 1e-3


def test_a_fast_turn_is_followed_and_a_quarter_turn_rejected(render_raft):
    """A raft turning at 3 rad/s (0.1 rad per 30 fps frame) is followed; 90 deg in one frame is not a raft."""
    frames = [render_raft(0.0, 0.0, np.degrees(yaw)) for yaw in (0.0, 0.1, 0.1 + np.pi / 2)]
    camera = frames[0].camera
    estimator = make_aruco_estimator(camera)
    context = estimator.CreateDefaultContext()
    simulator = Simulator(estimator, context)
    period = 1.0 / camera.fps
    results = [step(estimator, context, simulator, frame.image, (k + 0.5) * period + 1e-6)
               for k, frame in enumerate(frames)]
    (first, _), (turned, _), (flipped, counts) = results
    assert first[0] == 1 and turned[0] == 1
    yaw = np.arctan2(*measurement_pose(turned).rotation().matrix()[[1, 0], 0])
    assert yaw == pytest.approx(0.1, abs=0.01)
    assert flipped[0] == 0
    np.testing.assert_array_equal(counts, [3, 2, 1])


def test_stack_switches_coils_off_when_the_camera_loses_the_marker(frames):
    image, _, _ = frames[0]
    scenario = load_scenario(SQUARE, "SquareCopperCamera", "controller: {max_staleness: 0.5}")
    stack = MakeControlStack(scenario)
    simulator = Simulator(stack)
    context = simulator.get_mutable_context()
    port = stack.GetInputPort(contract.CAMERA_IMAGE)
    commands = stack.GetOutputPort(contract.DIPOLE_COMMANDS)
    port.FixValue(context, image)  # the raft at the tank centre, the square starts at (-0.05, -0.05)
    simulator.AdvanceTo(2.0)
    assert np.count_nonzero(commands.Eval(context)) > 0
    port.FixValue(context, ImageRgba8U(scenario.sensor.camera.width, scenario.sensor.camera.height))
    simulator.AdvanceTo(2.0 + 0.5 + 3 * scenario.controller.period)
    np.testing.assert_array_equal(commands.Eval(context), 0)


def test_closed_loop_square_with_the_rendered_camera(tmp_path):
    scenario = load_scenario(SQUARE, "SquareCopperCamera", "duration: 20.0")
    summary = run_experiment(scenario, tmp_path, progress=False)
    tracking = summary["tracking"]
    print(f"\nSquareCopperCamera 20 s: {tracking}, realtime factor {summary['realtime_factor']:.2f}")
    assert tracking["position_error_max_m"] < 3e-3
    assert tracking["heading_error_max_rad"] < np.radians(3)
    counts = np.load(tmp_path / "log.npz")["estimator_counts"][-1]
    assert counts[1] / counts[0] > 0.95  # nearly every frame accepted


def test_latency_and_stamp_jitter(frames):
    """With a latency of 0.1 s (3 frames at 30 fps) the estimator reads each frame then and stamps it
    with its capture time; with a jitter the stamps scatter about those by the stated spread."""
    image, _, camera = frames[0]
    estimator = make_aruco_estimator(camera, latency_s=0.1)
    context = estimator.CreateDefaultContext()
    simulator = Simulator(estimator, context)
    measurement, _ = step(estimator, context, simulator, image, 0.1 + 1e-6)  # the first read: at the latency
    assert measurement[0] == 1 and measurement[1] == pytest.approx(0.0, abs=1e-9)
    jittery = make_aruco_estimator(camera, latency_s=0.05, stamp_jitter_s=0.004, seed=2)
    context = jittery.CreateDefaultContext()
    simulator = Simulator(jittery, context)
    jittery.get_input_port().FixValue(context, image)
    errors = []
    for k in range(60):
        simulator.AdvanceTo(0.05 + k / 30.0 + 1e-6)
        errors.append(jittery.GetOutputPort("measurement").Eval(context)[1] - k / 30.0)
    errors = np.array(errors)
    assert np.std(errors) == pytest.approx(0.004, rel=0.3) and np.abs(errors).max() <= 0.5 / 30.0 + 1e-12
