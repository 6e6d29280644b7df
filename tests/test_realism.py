"""The realism section (issue 13): off by default, the seeded truth the sim station is built from
against the believed values the control stack uses, each term's effect on the station checked
independently, and the Realistic scenarios running."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_eddy.control_stack import MakeControlStack
from drake_eddy.physics.drag import drag_wrench
from drake_eddy.physics.geometry import rotation_vector
from drake_eddy.physics.wrench_model import induced_dipole_wrench
from drake_eddy.realism import (
    DRAG_TERMS,
    true_coil_positions,
    true_drag,
    true_object_offset_in_marker,
    truth_errors,
)
from drake_eddy.rig import allocator_m_max, coil_positions, object_offset_in_marker, object_parameters
from drake_eddy.scenario import Scenario, ScenarioError, load_scenario
from drake_eddy.signals import measurement_pose
from drake_eddy.stations import contract
from drake_eddy.stations.sim_station import MakeSimStation

RIG, SQUARE = "diagrams/rig.yaml", "diagrams/square.yaml"
ERRORS = ("realism: {calibration_errors: {coil_gain_std: 0.02, coil_axis_std_deg: 2.0, coil_position_std_m: 0.002, "
          "drag_std: 0.2, object_offset_std_m: 0.003}}")


def test_everything_is_off_by_default():
    scenario = Scenario()
    errors = truth_errors(scenario)
    np.testing.assert_array_equal(errors.gain_factors, 1.0)
    np.testing.assert_array_equal(errors.axis_rotations, np.tile(np.eye(3), (4, 1, 1)))
    np.testing.assert_array_equal(true_coil_positions(scenario), coil_positions(scenario.rig))
    assert true_drag(scenario) == {t: getattr(scenario.drag, t) for t in DRAG_TERMS}
    np.testing.assert_array_equal(true_object_offset_in_marker(scenario), object_offset_in_marker("copper_sphere"))
    assert allocator_m_max(scenario.rig) == scenario.rig.m_max
    station = MakeSimStation(load_scenario(RIG, "OpenLoopCopper"))
    names = {station.GetSubsystemByName(n).get_name() for n in ("coils", "eddy_current_wrench")}
    assert names == {"coils", "eddy_current_wrench"}
    for name in ("dipole_errors", "water_disturbance", "raft_tilt", "sensor_latency", "lens_distortion"):
        assert not station.HasSubsystemNamed(name), name


def test_the_drawn_errors_have_the_stated_spreads_and_are_seeded():
    """Over 500 seeds (2000 coils): log gain factors, axis-misalignment components, position errors, log
    drag factors and object offsets have the stated standard deviations (within 10%); a seed repeats its
    draws, and one source's draws do not change when another is switched on."""
    gains, axes, positions, drag, offsets = [], [], [], [], []
    scenario = load_scenario(RIG, "Rig", ERRORS)
    for seed in range(500):
        scenario.seed = seed
        errors = truth_errors(scenario)
        gains.append(np.log(errors.gain_factors))
        axes.append([rotation_vector(R) for R in errors.axis_rotations])
        positions.append(errors.position_offsets)
        drag.append(np.log(list(errors.drag_factors.values())))
        offsets.append(errors.object_offset)
    assert np.std(gains) == pytest.approx(0.02, rel=0.1)
    assert np.degrees(np.std(axes)) == pytest.approx(2.0, rel=0.1)
    assert np.std(positions) == pytest.approx(0.002, rel=0.1)
    assert np.std(drag) == pytest.approx(0.2, rel=0.1)
    offsets = np.array(offsets)
    assert np.std(offsets[:, :2]) == pytest.approx(0.003, rel=0.1) and np.all(offsets[:, 2] == 0)
    a = truth_errors(load_scenario(RIG, "Rig", "seed: 3\n" + ERRORS))
    b = truth_errors(load_scenario(RIG, "Rig", "seed: 3\nrealism: {calibration_errors: {coil_gain_std: 0.02}}"))
    np.testing.assert_array_equal(a.gain_factors, b.gain_factors)
    other = truth_errors(load_scenario(RIG, "Rig", "seed: 4\n" + ERRORS))
    assert not np.array_equal(a.gain_factors, other.gain_factors)


def test_the_station_is_the_truth_and_the_stack_the_belief():
    """With calibration errors, the station's wrench on the object is the truth model's at the true
    object centre (off the raft's axis) from the true coil centre, of the true dipole (gain and axis
    errors), while the station reports the commanded dipole; its drag has the true coefficients; the
    control stack keeps the scenario's coil positions, m_max and the centred object."""
    text = ERRORS + "\nopen_loop: {commands: [[0, 0, 0, 1, 0], [30.0, 0.6, 0.0, 0.8, 10.0]]}\nseed: 2"
    scenario = load_scenario(RIG, "OpenLoopCopper", text)
    errors = truth_errors(scenario)
    station = MakeSimStation(scenario)
    simulator = Simulator(station)
    context = simulator.get_mutable_context()
    command = np.zeros((4, 5))
    command[1] = [30.0, 0.6, 0.0, 0.8, 10.0]
    station.GetInputPort(contract.DIPOLE_COMMANDS).FixValue(context, command.reshape(-1))
    simulator.AdvanceTo(0.06)  # after the coil stage's update at 0.05 s
    reported = station.GetOutputPort(contract.DIPOLES).Eval(context).reshape(4, 5)
    np.testing.assert_allclose(reported[1], command[1], atol=1e-12)  # the driver reports what it set
    plant = station.plant
    plant_context = plant.GetMyContextFromRoot(context)
    X_WR = plant.EvalBodyPoseInWorld(plant_context, station.raft_plant.raft)
    X_WB = plant.EvalBodyPoseInWorld(plant_context, station.raft_plant.object)
    np.testing.assert_allclose(X_WR.inverse().multiply(X_WB).translation()[:2], errors.object_offset[:2], atol=1e-12)
    true_axis = errors.axis_rotations[1] @ np.array([0.6, 0.0, 0.8])
    radius, sigma = object_parameters(scenario)
    p = X_WB.translation() - (coil_positions(scenario.rig)[1] + errors.position_offsets[1])
    spin = plant.EvalBodySpatialVelocityInWorld(plant_context, station.raft_plant.object).rotational()
    expected = induced_dipole_wrench(p, true_axis, errors.gain_factors[1] * 30.0, 10.0, radius, sigma,
                                     angular_velocity=spin)
    np.testing.assert_allclose(station.GetOutputPort("truth.wrench").Eval(context), expected, rtol=1e-9)
    ideal = induced_dipole_wrench(p, [0.6, 0.0, 0.8], 30.0, 10.0, radius, sigma)
    assert np.linalg.norm(expected - ideal) > 1e-3 * np.linalg.norm(ideal)  # the errors matter
    # drag: the water's true coefficients on a velocity set by hand
    velocity = [0.01, -0.004, 0.3]
    plant.SetVelocities(plant.GetMyMutableContextFromRoot(context), velocity)
    drag = station.GetSubsystemByName("water_drag")
    (force,) = drag.get_output_port().Eval(drag.GetMyContextFromRoot(context))
    V_WR = plant.EvalBodySpatialVelocityInWorld(plant.GetMyContextFromRoot(context), station.raft_plant.raft)
    truth = drag_wrench(V_WR.get_coeffs(), **{t: scenario.drag.__dict__[t] * errors.drag_factors[t] for t in
                                               DRAG_TERMS})
    np.testing.assert_allclose(np.concatenate([force.F_Bq_W.rotational(), force.F_Bq_W.translational()]), truth)
    # the control stack: the scenario's values
    closed = load_scenario(SQUARE, "SquareCopper", ERRORS + "\nseed: 2")
    stack = MakeControlStack(closed)
    np.testing.assert_array_equal(stack.GetSubsystemByName("allocator")._coils, coil_positions(closed.rig))
    np.testing.assert_array_equal(stack.GetSubsystemByName("pose_smoother")._p_MBo,
                                  object_offset_in_marker("copper_sphere"))


def test_allocator_plans_with_the_voltage_limited_strength():
    """24 V, 1.5 Ohm, 50 mH at 10 Hz: 4.94 x 24 / 3.4814 = 34.06 A m^2 for any axis (scalar gain), below
    m_max 40; without the flag, or without a voltage limit, 40."""
    text = "rig: {electrical: {voltage_limit_v: 24.0, inductance_h: 0.05}}"
    scenario = load_scenario(SQUARE, "SquareCopper", text)
    assert allocator_m_max(scenario.rig) == pytest.approx(4.94 * 24.0 / np.hypot(1.5, 2 * np.pi * 10.0 * 0.05))
    assert MakeControlStack(scenario).GetSubsystemByName("allocator")._m_max == pytest.approx(34.056, abs=1e-3)
    unaware = load_scenario(SQUARE, "SquareCopper", "rig: {electrical: {voltage_limit_v: 24.0, "
                                                    "allocator_uses_limit: false}}")
    assert allocator_m_max(unaware.rig) == 40.0
    station = MakeSimStation(unaware)
    (coil,) = station.coils.coils[:1]
    assert coil.voltage_limit == 24.0 and coil.resistance_ohm == 1.5  # the thermal model's winding resistance


def test_water_disturbance_moves_the_raft_as_the_force_says():
    """Coils off, the raft at rest, water forces of 2e-5 N over 10 s: the raft's x and y and yaw follow
    an independent integration (RK4 at 1 ms) of m a = F - drag under the system's own force history
    (rebuilt from its seeded OU recursion)."""
    from drake_eddy.calibration.runs import planar_mass
    from drake_eddy.physics.ou import ou_decay, ou_start, ou_step
    from drake_eddy.systems.water_disturbance import WATER_STREAM

    text = ("open_loop: {commands: []}\nduration: 10\nseed: 6\nrealism: {water: {force_std_n: 2.0e-5, "
            "torque_std_nm: 2.0e-7, time_constant_s: 3.0, period_s: 0.1}}\ntime_step: 0.01")
    scenario = load_scenario(RIG, "OpenLoopCopper", text)
    station = MakeSimStation(scenario)
    simulator = Simulator(station)
    context = simulator.get_mutable_context()
    station.GetInputPort(contract.DIPOLE_COMMANDS).FixValue(context, np.zeros(20))
    std = np.array([2e-5, 2e-5, 2e-7])
    draws = [np.random.default_rng([WATER_STREAM, 6, k]).standard_normal(3) for k in range(102)]
    forces = [ou_start(std, draws[0])]
    for k in range(1, 102):
        forces.append(ou_step(forces[-1], std, ou_decay(0.1, 3.0), draws[k]))
    mass, inertia = planar_mass(scenario)
    d = scenario.drag
    state, h = np.zeros(6), 1e-3  # x, y, yaw, vx, vy, w

    def rates(s, f):
        v, w = s[3:5], s[5]
        a = (f[:2] - (d.linear + d.quadratic * np.linalg.norm(v)) * v) / mass
        return np.array([*v, w, *a, (f[2] - (d.angular_linear + d.angular_quadratic * abs(w)) * w) / inertia])

    for k in range(10000):
        f = forces[int(k * h / 0.1 + 1e-9) + 1]  # the update at 0.1 j gives forces[j + 1] for [0.1 j, 0.1 (j + 1))
        k1 = rates(state, f)
        k2 = rates(state + 0.5 * h * k1, f)
        k3 = rates(state + 0.5 * h * k2, f)
        k4 = rates(state + h * k3, f)
        state = state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    simulator.AdvanceTo(10.0)
    q = station.plant.GetPositions(station.plant.GetMyContextFromRoot(context))
    moved = np.abs(state[:3])
    assert moved[0] > 1e-4 and moved[2] > 1e-3  # it moved
    np.testing.assert_allclose(q, state[:3], rtol=0.01, atol=1e-6)


def test_ideal_sensor_latency_and_jitter_in_the_station():
    """The raft launched at 10 mm/s: with a latency of 0.1 s every measurement is 0.1 s old when it
    arrives and shows the truth at its stamp; with a jitter the stamps scatter about the true times."""
    text = ("open_loop: {commands: []}\nraft: {initial_velocity: [0.01, 0.0, 0.0]}\ndrag: {linear: 0.0, quadratic: "
            "0.0, angular_linear: 0.0}\nsensor: {position_noise_m: 0.0, rotation_noise_rad: 0.0}\nrealism: {camera: "
            "{latency_s: 0.1, exposure_jitter_s: 0.002}}")
    scenario = load_scenario(RIG, "OpenLoopCopper", text)
    station = MakeSimStation(scenario)
    simulator = Simulator(station)
    context = simulator.get_mutable_context()
    station.GetInputPort(contract.DIPOLE_COMMANDS).FixValue(context, np.zeros(20))
    from drake_eddy.stations.sim_station import set_initial_velocity

    set_initial_velocity(station, context, scenario)
    ages, stamp_errors = [], []
    x0 = station.plant.GetPositions(station.plant.GetMyContextFromRoot(context))[0]
    for k in range(10, 40):
        t = k / 30.0 + 1e-4
        simulator.AdvanceTo(t)
        m = station.GetOutputPort(contract.MARKER_MEASUREMENT).Eval(context)
        assert m[0] == 1
        nominal = round((t - 0.1) * 30.0) / 30.0  # the frame captured 0.1 s ago
        ages.append(t - nominal)
        x = measurement_pose(m).translation()[0]
        stamp_errors.append(m[1] - nominal)
        assert x - x0 == pytest.approx(0.01 * nominal, abs=1e-9)  # the pose at its capture time
    np.testing.assert_allclose(ages, 0.1 + 1e-4, atol=1e-9)
    assert 0.001 < np.std(stamp_errors) < 0.003 and np.max(np.abs(stamp_errors)) <= 0.5 / 30.0


def test_rendered_camera_latency_end_to_end():
    """The rendered camera with a latency of 0.1 s and its estimator: each measurement, available 0.1 s
    after its stamp, shows the raft (moving at 10 mm/s) where it was at the stamp, not where it is."""
    from pydrake.systems.framework import DiagramBuilder

    from drake_eddy.control_stack import make_aruco_estimator

    text = ("open_loop: {commands: []}\nraft: {initial_velocity: [0.01, 0.0, 0.0]}\ndrag: {linear: 0.0, quadratic: "
            "0.0, angular_linear: 0.0}\nrealism: {camera: {latency_s: 0.1}}\nduration: 1.0")
    scenario = load_scenario(RIG, "OpenLoopCopperCamera", text)
    builder = DiagramBuilder()
    station = builder.AddSystem(MakeSimStation(scenario))
    estimator = builder.AddSystem(make_aruco_estimator(scenario.sensor.camera, latency_s=0.1))
    builder.Connect(station.GetOutputPort(contract.CAMERA_IMAGE), estimator.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    station.GetInputPort(contract.DIPOLE_COMMANDS).FixValue(station.GetMyMutableContextFromRoot(context), np.zeros(20))
    from drake_eddy.stations.sim_station import set_initial_velocity

    set_initial_velocity(station, context, scenario)
    assert station.HasSubsystemNamed("camera_latency_2") and not station.HasSubsystemNamed("camera_latency_3")
    for t in (0.3 + 1e-4, 0.5 + 1e-4):
        simulator.AdvanceTo(t)
        m = estimator.GetOutputPort("measurement").Eval(estimator.GetMyContextFromRoot(context))
        assert m[0] == 1 and m[1] == pytest.approx(t - 1e-4 - 0.1, abs=1e-9)
        x = measurement_pose(m).translation()[0]
        assert x == pytest.approx(0.01 * m[1], abs=0.3e-3)  # where it was (1 mm from where it is)


@pytest.mark.parametrize("text, key", [
    ("realism: {calibration_errors: {coil_gain_std: -0.1}}", "realism.calibration_errors.coil_gain_std"),
    ("realism: {camera: {latency_s: .nan}}", "realism.camera.latency_s"),
    ("realism: {camera: {distortion: [0.1, 0.2]}}", "realism.camera.distortion"),
    ("realism: {camera: {distortion: [0.1, 0.2, 0.0, 0.0]}}", "the ideal sensor has none"),
    ("realism: {water: {time_constant_s: 0}}", "realism.water.time_constant_s"),
    ("realism: {watr: {}}", "realism.watr"),
    ("rig: {electrical: {voltage_limit_v: -3}}", "rig.electrical.voltage_limit_v"),
    ("open_loop: {schedule: [{start: 5.0}, {start: 1.0}]}", "open_loop.schedule"),
])
def test_bad_realism_values_are_named(text, key):
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        load_scenario(RIG, "OpenLoopCopper", text)


@pytest.mark.parametrize("name", ["SquareCopperRealistic", "SquareAluminiumRealistic"])
def test_realistic_scenarios_run(name, tmp_path):
    """Two seconds of each Realistic scenario (rendered, distorted and delayed camera, calibration
    errors, voltage limit, current noise, water): the estimator accepts frames, the coils run below the
    voltage-limited strength and the object stays near the square's corner."""
    from drake_eddy.experiment import run_experiment

    scenario = load_scenario(SQUARE, name, "duration: 2.0")
    r = scenario.realism
    assert scenario.sensor.kind == "rendered" and r.camera.distortion and r.camera.latency_s > 0
    assert r.calibration_errors.coil_gain_std > 0 and r.water.force_std_n > 0 and r.water.tilt_std_rad > 0
    assert scenario.rig.electrical.voltage_limit_v and r.coils.current_noise_a > 0
    summary = run_experiment(scenario, tmp_path / name, progress=False)
    data = dict(np.load(tmp_path / name / "log.npz"))
    counts = data["estimator_counts"][-1]
    assert counts[1] > 0.7 * counts[0]  # most frames accepted (2% dropped, the first 0.1 s in flight)
    assert data["dipoles"][:, 0::5].max() <= allocator_m_max(scenario.rig) + 1.0  # noise on top of the limit
    assert summary["tracking"]["position_error_max_m"] < 5e-3


ROBUSTNESS = "diagrams/robustness.yaml"
# Each robustness condition and the fields it may change from RobustIdeal (dotted paths).
CONDITION_FIELDS = {
    "RobustCalibration": ["realism.calibration_errors"],
    "RobustCoilErrors": ["realism.calibration_errors"],
    "RobustDragError": ["realism.calibration_errors"],
    "RobustObjectOffset": ["realism.calibration_errors"],
    "RobustElectrical": ["rig.current_lag_time_constant", "rig.electrical", "realism.coils"],
    "RobustElectricalUnaware": ["rig.current_lag_time_constant", "rig.electrical", "realism.coils"],
    "RobustCamera": ["sensor.dropout_probability", "realism.camera"],
    "RobustWater": ["realism.water"],
}


def _get(obj, path):
    for part in path.split("."):
        obj = getattr(obj, part)
    return obj


def _set(obj, path, value):
    *head, last = path.split(".")
    for part in head:
        obj = getattr(obj, part)
    setattr(obj, last, value)


def test_robustness_conditions_are_each_alone_then_all_together():
    """The sweep's table is only as good as its conditions: each differs from RobustIdeal (SquareCopper)
    in its own fields only, and there switches something on; the three kinds of calibration error make
    up RobustCalibration; RobustAll has every condition's values at once."""
    import copy
    from dataclasses import asdict

    from drake_eddy.scenario import dump_scenario

    ideal = load_scenario(ROBUSTNESS, "RobustIdeal")
    assert dump_scenario(ideal) == dump_scenario(load_scenario(SQUARE, "SquareCopper"))
    everything = load_scenario(ROBUSTNESS, "RobustAll")
    for name, fields in CONDITION_FIELDS.items():
        condition = load_scenario(ROBUSTNESS, name)
        assert any(_get(condition, f) != _get(ideal, f) for f in fields), name  # something is on
        reset = copy.deepcopy(condition)
        for f in fields:
            _set(reset, f, copy.deepcopy(_get(ideal, f)))
        assert dump_scenario(reset) == dump_scenario(ideal), name  # nothing else differs
        if name not in ("RobustElectricalUnaware", "RobustCoilErrors", "RobustDragError", "RobustObjectOffset"):
            for f in fields:
                assert _get(everything, f) == _get(condition, f), (name, f)
    unaware = load_scenario(ROBUSTNESS, "RobustElectricalUnaware").rig.electrical
    assert not unaware.allocator_uses_limit and everything.rig.electrical.allocator_uses_limit
    parts = [asdict(load_scenario(ROBUSTNESS, n).realism.calibration_errors)
             for n in ("RobustCoilErrors", "RobustDragError", "RobustObjectOffset")]
    combined = {k: max(p[k] for p in parts) for k in parts[0]}
    assert all(sum(p[k] > 0 for p in parts) == 1 for k in combined)  # each error kind in one part only
    assert combined == asdict(load_scenario(ROBUSTNESS, "RobustCalibration").realism.calibration_errors)
    # and the Realistic scenario has the same non-idealities (its camera besides)
    realistic = load_scenario(SQUARE, "SquareCopperRealistic")
    assert realistic.realism.calibration_errors == everything.realism.calibration_errors
    assert realistic.realism.water == everything.realism.water and realistic.realism.coils == everything.realism.coils
    assert realistic.rig.electrical == everything.rig.electrical
