"""The microgravity variant end to end: the schema's names, the 6-DOF stack's contract, every scenario of
diagrams/microgravity.yaml running, the 6-DOF summary, and the hold and detumble targets (issue 14)."""

import json

import numpy as np
import pytest

from drake_eddy.analysis import angular_rates, detumble_summary, spatial_tracking_errors
from drake_eddy.control_stack import MakeControlStack
from drake_eddy.experiment import run_experiment
from drake_eddy.physics.geometry import quaternion_of_matrix, rotation_vector, rpy_matrix
from drake_eddy.scenario import ScenarioError, dump_scenario, load_scenario, scenario_names
from drake_eddy.signals import make_measurement

MICROGRAVITY = "diagrams/microgravity.yaml"
SCHEMA = """
raft: {variant: free, initial_position: [0.01, -0.02, 0.005], initial_rpy_deg: [5.0, -10.0, 20.0],
       initial_spatial_velocity: [0.1, -0.2, 0.3, 0.001, 0.0, -0.002]}
trajectory: {kind: pose_path, waypoints: [[0, 0, 0, 0, 0, 0], [0.01, 0, 0, 0, 0, 30]], speed: 1.0e-3,
             angular_speed: 0.05}
"""


def test_the_schema_has_exactly_these_names():
    scenario = load_scenario(MICROGRAVITY, "MicrogravityHold", SCHEMA)
    raft = scenario.raft
    assert raft.initial_position == [0.01, -0.02, 0.005] and raft.initial_rpy_deg == [5.0, -10.0, 20.0]
    assert raft.initial_spatial_velocity == [0.1, -0.2, 0.3, 0.001, 0.0, -0.002]
    assert scenario.trajectory.waypoints[1] == [0.01, 0, 0, 0, 0, 30] and scenario.trajectory.angular_speed == 0.05
    hold = load_scenario(MICROGRAVITY, "MicrogravityHold",
                         "trajectory: {kind: pose_hold, position: [0.0, 0.01, 0.0], rpy_deg: [0.0, 0.0, 45.0]}")
    assert hold.trajectory.position == [0.0, 0.01, 0.0] and hold.trajectory.rpy_deg == [0.0, 0.0, 45.0]
    assert load_scenario(MICROGRAVITY, "MicrogravityHold", "trajectory: {kind: detumble}").trajectory.kind == "detumble"
    again = load_scenario(scenario_text=dump_scenario(scenario))
    assert dump_scenario(again) == dump_scenario(scenario)


def test_the_free_variant_keeps_the_earlier_keys():
    """Without the new keys the free object starts where it would hang under the raft, turned by
    initial_yaw_deg, moving at initial_velocity."""
    from drake_eddy.rig import free_initial_pose, initial_spatial_velocity, object_height

    scenario = load_scenario("diagrams/rig.yaml", "OpenLoopCopperFree",
                             "raft: {initial_xy: [0.01, 0.02], initial_yaw_deg: 30.0,"
                             " initial_velocity: [1e-3, 0, 0.2]}")
    p, R = free_initial_pose(scenario)
    np.testing.assert_allclose(p, [0.01, 0.02, object_height("copper_sphere")])
    np.testing.assert_allclose(R, rpy_matrix([0, 0, np.radians(30)]), atol=1e-15)
    np.testing.assert_allclose(initial_spatial_velocity(scenario), [0, 0, 0.2, 1e-3, 0, 0])


@pytest.mark.parametrize("text, key", [
    ("raft: {initial_position: [0.0, 0.0]}", "raft.initial_position"),
    ("raft: {initial_rpy_deg: [0.0, .nan, 0.0]}", "raft.initial_rpy_deg"),
    ("raft: {initial_spatial_velocity: [0, 0, 1]}", "raft.initial_spatial_velocity"),
    ("raft: {initial_spatial_velocity: [0, 0, 1, 0, 0, 0], initial_velocity: [0, 0, 1]}", "raft.initial_velocity"),
    ("trajectory: {kind: pose_hold, position: null}", "trajectory.position"),
    ("trajectory: {kind: pose_hold, position: [0, 0, 0], rpy_deg: [0, 0]}", "trajectory.rpy_deg"),
    ("trajectory: {kind: pose_path, waypoints: [[0, 0, 0, 0, 0, 0]]}", "trajectory.waypoints"),
    ("trajectory: {kind: pose_path, waypoints: [[0, 0, 0, 0, 0, 0], [1, 0, 0, 0, 0]]}", "trajectory.waypoints[1]"),
    ("trajectory: {kind: pose_path, waypoints: [[0, 0, 0, 0, 0, 0], [0.01, 0, 0, 0, 0, 0]], angular_speed: 0.0}",
     "trajectory.angular_speed"),
    ("trajectory: {kind: square}", "trajectory.kind"),
    ("trajectory: {kind: detumble, waypoints: [[0, 0, 0, 0, 0, 0]]}", "trajectory.waypoints"),
    ("sensor: {kind: rendered}", "sensor.kind"),
    ("controller: {allocator: canonical}", "controller.allocator"),
    ("controller: {spatial: {allocator: many}}", "controller.spatial.allocator"),
    ("controller: {spatial: {freq_bounds_hz: [12.0, 8.0]}}", "controller.spatial.freq_bounds_hz"),
    ("controller: {spatial: {attitude_bandwidth: -1.0}}", "controller.spatial.attitude_bandwidth"),
    ("controller: {spatial: {atitude_bandwidth: 1.0}}", "controller.spatial.atitude_bandwidth"),
])
def test_bad_input_is_a_value_error_naming_the_key(text, key):
    with pytest.raises(ValueError, match=key.replace(".", r"\.").replace("[", r"\[")) as error:
        load_scenario(MICROGRAVITY, "MicrogravityHold", text)
    assert isinstance(error.value, ScenarioError) and "microgravity.yaml" in str(error.value)


@pytest.mark.parametrize("text, key", [
    ("raft: {initial_position: [0, 0, 0]}", "raft.initial_position"),
    ("raft: {initial_spatial_velocity: [0.1, 0, 0, 0, 0, 0]}", "raft.initial_spatial_velocity"),
    ("trajectory: {kind: detumble}", "trajectory.kind"),
])
def test_the_planar_raft_refuses_the_free_keys(text, key):
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        load_scenario("diagrams/square.yaml", "SquareCopper", text)


def test_free_stack_contract():
    """The 6-DOF stack exports the contract's ports, the operator's stop and the planar stack's log
    outputs, with the free state's sizes, plus controller_mode; the planar stack's sizes are unchanged."""
    free = MakeControlStack(load_scenario(MICROGRAVITY, "MicrogravityAdaptive"))
    inputs = {free.get_input_port(i).get_name(): free.get_input_port(i).size() for i in range(free.num_input_ports())}
    assert inputs == {"marker.measurement": 9, "coils.dipoles": 20, "coils.health": 12, "operator.stop": 1}
    outputs = {free.get_output_port(i).get_name(): free.get_output_port(i).size()
               for i in range(free.num_output_ports())}
    assert outputs == {"coils.dipole_commands": 20, "estimated_state": 13, "staleness": 1, "reference": 13,
                       "desired_wrench": 6, "allocation_info": 4, "object_parameters": 2, "controller_mode": 1}
    planar = MakeControlStack(load_scenario("diagrams/square.yaml", "SquareCopper"))
    assert planar.GetOutputPort("estimated_state").size() == 6 and planar.GetOutputPort("reference").size() == 6
    assert not planar.HasOutputPort("controller_mode")


@pytest.mark.parametrize("name", scenario_names(MICROGRAVITY)[1:])  # the first entry is the shared base
def test_every_scenario_runs(name, tmp_path):
    """A few seconds of each scenario end to end: the run folder, finite 6-DOF tracking numbers, the coils
    within m_max, the detumble section where the object starts turning."""
    scenario = load_scenario(MICROGRAVITY, name, "duration: 4.0")
    summary = run_experiment(scenario, tmp_path, progress=False)
    assert json.loads((tmp_path / "summary.json").read_text()) == summary
    tracking = summary["tracking"]
    for key in ("position_error_final_m", "orientation_error_mean_rad", "heading_error_mean_rad"):
        assert tracking[key] is None or np.isfinite(tracking[key]), key
    assert ("detumble" in summary) == (name in ("MicrogravityDetumble", "RaftDetumble"))
    log = np.load(tmp_path / "log.npz")
    assert np.all(log["dipoles"].reshape(len(log["dipoles"]), -1, 5)[:, :, 0] <= scenario.rig.m_max + 1e-9)
    if scenario.raft.variant == "free":
        assert log["estimated_state"].shape[1] == 13 and log["reference"].shape[1] == 13
        assert summary["allocator"]["active_fraction"] > 0.5


def test_hold_meets_its_target(tmp_path):
    """MicrogravityHold: from 10.2 mm and 20.3 deg off, within 1 mm and 1 deg at the end (60 s)."""
    summary = run_experiment(load_scenario(MICROGRAVITY, "MicrogravityHold"), tmp_path, progress=False)
    tracking = summary["tracking"]
    print(f"\nMicrogravityHold: final {tracking['position_error_final_m'] * 1e3:.3f} mm, "
          f"{np.degrees(tracking['orientation_error_final_rad']):.3f} deg")
    assert tracking["position_error_final_m"] < 1e-3 and tracking["orientation_error_final_rad"] < np.radians(1.0)
    assert tracking["position_error_max_m"] == pytest.approx(np.linalg.norm([0.008, -0.005, 0.004]), rel=0.05)


def test_detumble_meets_its_target(tmp_path):
    """MicrogravityDetumble: from 20 deg/s to below 0.5 deg/s, the position held within 10 mm (40 s)."""
    summary = run_experiment(load_scenario(MICROGRAVITY, "MicrogravityDetumble", "duration: 40.0"), tmp_path,
                             progress=False)
    detumble = summary["detumble"]
    print(f"\nMicrogravityDetumble: {np.degrees(detumble['initial_rate_rad_s']):.2f} -> "
          f"{np.degrees(detumble['final_rate_rad_s']):.3f} deg/s after {detumble['time_to_rate_s']} s, "
          f"held within {detumble['max_displacement_m'] * 1e3:.2f} mm")
    assert detumble["initial_rate_rad_s"] == pytest.approx(np.radians(20), rel=0.05)
    assert detumble["final_rate_rad_s"] < np.radians(0.5) and detumble["time_to_rate_s"] < 30.0
    assert detumble["max_displacement_m"] < 0.010
    assert summary["tracking"]["orientation_error_final_rad"] < np.radians(1.0)  # the attitude it reached, held


@pytest.mark.parametrize("text", [
    "object: {shape: aluminium_sphere}\n"
    "raft: {variant: free, initial_position: [-0.012, 0.008, -0.006], initial_rpy_deg: [-25.0, 15.0, 30.0]}",
    "object: {shape: copper_cuboid}\n"
    "raft: {variant: free, initial_position: [0.006, 0.006, -0.006], initial_rpy_deg: [0.0, 20.0, 10.0]}",
], ids=["aluminium_15mm_44deg", "cuboid"])
def test_hold_meets_its_target_for_other_objects_and_offsets(text, tmp_path):
    """The hold's target, 1 mm and 1 deg at the end, from other starts and for other objects: an aluminium
    sphere from 15.6 mm and 44 deg off, the copper cuboid (anisotropic truth model, a sphere of equal
    volume believed) from 10.4 mm and 22 deg."""
    scenario = load_scenario(MICROGRAVITY, "MicrogravityHold", text)
    tracking = run_experiment(scenario, tmp_path, progress=False)["tracking"]
    p0 = np.array(scenario.raft.initial_position)
    assert tracking["position_error_max_m"] == pytest.approx(np.linalg.norm(p0), rel=0.05)
    assert tracking["position_error_final_m"] < 1e-3 and tracking["orientation_error_final_rad"] < np.radians(1.0)


@pytest.mark.parametrize("text, rate_deg_s", [
    ("object: {shape: aluminium_sphere}\nraft: {variant: free, initial_position: [0.01, 0.0, -0.01], "
     "initial_rpy_deg: [10.0, 20.0, 30.0], initial_spatial_velocity: [-0.4275, 0.2138, 0.2138, 0.0, 0.0, 0.0]}", 30.0),
    ("object: {shape: copper_sphere, radius: 0.015}\nraft: {variant: free, initial_position: [0.0, 0.0, 0.0], "
     "initial_rpy_deg: [0.0, 0.0, 0.0], initial_spatial_velocity: [0.0, 0.0, 0.1745, 0.001, 0.0, 0.0]}", 10.0),
], ids=["aluminium_30deg_s_off_centre", "copper_15mm_about_z_drifting"])
def test_detumble_meets_its_target_for_other_objects_and_spins(text, rate_deg_s, tmp_path):
    """The detumble's target for other objects and spins: an aluminium sphere at 30 deg/s about
    (-2, 1, 1) / sqrt(6), started off the centre, and a 15 mm copper sphere at 10 deg/s about z drifting
    at 1 mm/s: below 0.5 deg/s, the position held within 10 mm of the start (30 s)."""
    scenario = load_scenario(MICROGRAVITY, "MicrogravityDetumble", text + "\nduration: 30.0")
    detumble = run_experiment(scenario, tmp_path, progress=False)["detumble"]
    assert detumble["initial_rate_rad_s"] == pytest.approx(np.radians(rate_deg_s), rel=0.05)
    assert detumble["final_rate_rad_s"] < np.radians(0.5) and detumble["time_to_rate_s"] < 20.0
    assert detumble["max_displacement_m"] < 0.010


def test_detumble_summary_of_a_known_motion():
    """A body turning about a fixed axis at 0.3 rad/s slowing linearly to rest at 10 s and drifting
    10 mm: the rates from the logged poses, the time it stays below 0.5 deg/s, the displacement."""
    scenario = load_scenario(MICROGRAVITY, "MicrogravityDetumble")
    t = np.arange(0.0, 20.0, 0.1)
    axis = np.array([1.0, -2.0, 3.0]) / np.sqrt(14)
    angle = np.where(t < 10, 0.3 * t - 0.015 * t**2, 1.5)  # w = 0.3 - 0.03 t, zero from 10 s
    from drake_eddy.physics.geometry import exp_rotation

    rows = [make_measurement(True, tk, [0.0, 0.001 * min(tk, 10.0), 0.0], quaternion_of_matrix(exp_rotation(a * axis)))
            for tk, a in zip(t, angle)]
    data = {"marker_pose": np.array(rows), "marker_pose_t": t}
    t_rate, rate = angular_rates(scenario, data)
    np.testing.assert_allclose(rate, np.where(t_rate < 10.05, 0.3 - 0.03 * (t_rate - 0.05), 0.0), atol=1e-9)  # mid-step
    summary = detumble_summary(scenario, data)
    # |w| = 0.3 - 0.03 t falls below 0.5 deg/s at 9.71 s; the rate sampled at t - 0.05 s stays below from
    # the first log time after that.
    assert summary["time_to_rate_s"] == pytest.approx(9.8)
    assert summary["initial_rate_rad_s"] == pytest.approx(0.3 - 0.03 * 0.05)
    assert summary["max_displacement_m"] == pytest.approx(0.01) and summary["final_rate_rad_s"] == 0.0


def test_tracking_errors_against_a_pose_path():
    """A body that lags its pose path by a known rotation and offset: the 3-D angle and distance."""
    scenario = load_scenario(MICROGRAVITY, "MicrogravityPath")
    from drake_eddy.control.spatial_trajectories import make_spatial_trajectory
    from drake_eddy.physics.geometry import exp_rotation

    trajectory = make_spatial_trajectory(scenario.trajectory)
    t = np.linspace(0.0, 100.0, 51)
    reference = trajectory.sample_many(t)
    tilt = exp_rotation([0.0, 0.02, 0.0])
    rows = [make_measurement(True, tk, p + [0.001, 0.0, 0.0], quaternion_of_matrix(tilt @ R))
            for tk, p, R in zip(t, reference.position, reference.rotation)]
    _, position, orientation, heading, _ = spatial_tracking_errors(scenario, {"marker_pose": np.array(rows),
                                                                              "marker_pose_t": t})
    np.testing.assert_allclose(position, 0.001, atol=1e-12)
    np.testing.assert_allclose(orientation, 0.02, atol=1e-9)
    assert np.all(heading <= 0.02 + 1e-12)
    assert np.linalg.norm(rotation_vector(tilt)) == pytest.approx(0.02)


def test_the_operator_page_stops_the_free_objects_coils(meshcat, monkeypatch):
    """``run --meshcat`` on the free variant: the operator's page (Stop coils and Resume, no Pause) holds
    every coil off through the 6-DOF stack's operator.stop and gives them back on Resume; the replay's
    legend is the microgravity one."""
    from pydrake.systems.analysis import Simulator

    from drake_eddy import operator_page
    from drake_eddy.experiment import BuildExperiment
    from drake_eddy.meshcat_view import MICROGRAVITY_VIEW_LEGEND, RIG_VIEW_LEGEND, scene_legend
    from drake_eddy.signals import coil_rows
    from drake_eddy.systems.operator_panel import PAUSE_BUTTON, RESUME_BUTTON, STOP_BUTTON, OperatorPanel

    clicks = {}

    class Buttons:  # what the panel reads of Meshcat, pressed by the test
        def AddButton(self, name, keycode=""):
            meshcat.AddButton(name, keycode)
            clicks[name] = 0

        def GetButtonClicks(self, name):
            return clicks[name]

    meshcat.Delete()
    meshcat.DeleteAddedControls()
    monkeypatch.setattr(operator_page, "OperatorPanel", lambda _, *args, **kwargs: OperatorPanel(Buttons(), *args,
                                                                                                 **kwargs))
    scenario = load_scenario(MICROGRAVITY, "MicrogravityHold", "duration: 12.0")
    experiment = BuildExperiment(scenario, meshcat, operator=True)
    assert set(clicks) == {STOP_BUTTON, RESUME_BUTTON} and PAUSE_BUTTON not in clicks
    simulator = Simulator(experiment.diagram)
    simulator.AdvanceTo(4.01)
    clicks[STOP_BUTTON] += 1
    simulator.AdvanceTo(8.01)
    clicks[RESUME_BUTTON] += 1
    simulator.AdvanceTo(scenario.duration)
    log = experiment.loggers["commands"].FindLog(simulator.get_context())
    t, strengths = log.sample_times(), np.array([coil_rows(row)[:, 0].max() for row in log.data().T])
    assert strengths[(t > 2.0) & (t < 4.0)].min() > 0 and np.all(strengths[(t > 4.06) & (t < 8.04)] == 0.0)
    assert strengths[t > 9.0].max() > 0
    assert scene_legend(scenario) == MICROGRAVITY_VIEW_LEGEND != RIG_VIEW_LEGEND
    meshcat.DeleteAddedControls()
