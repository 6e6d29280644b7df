"""The control stack and the closed loop: contract wiring, safety, and tracking on the square."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_eddy.control_stack import MakeControlStack, allocation_weights, controller_belief, make_trajectory
from drake_eddy.experiment import build_experiment, run_experiment
from drake_eddy.physics.drag import drag_wrench
from drake_eddy.scenario import load_scenario
from drake_eddy.stations import contract

SQUARE = "diagrams/square.yaml"


def test_stack_exports_the_contract_ports():
    scenario = load_scenario(SQUARE, "SquareCopper")
    stack = MakeControlStack(scenario)
    assert stack.GetInputPort(contract.MARKER_MEASUREMENT).size() == 9
    assert stack.GetOutputPort(contract.DIPOLE_COMMANDS).size() == 5 * len(scenario.rig.coils)
    assert not stack.HasDirectFeedthrough(0, stack.GetOutputPort(contract.DIPOLE_COMMANDS).get_index())


def test_known_object_belief_and_weights():
    scenario = load_scenario(SQUARE, "SquareAluminium")
    radius, conductivity, density = controller_belief(scenario)
    assert (radius, conductivity, density) == (0.02, 3.5e7, 2700.0)
    scenario = load_scenario(SQUARE, "SquareCopper", "controller: {radius: 0.03, torque_weight: 25.0}")
    assert controller_belief(scenario)[0] == 0.03
    np.testing.assert_allclose(allocation_weights(scenario.controller), [0, 0, 25, 1, 1, 0])


def test_the_controller_feeds_forward_the_believed_drag():
    """controller.drag (the belief) sets the drag feed-forward; unset, the scenario's drag (the simulator's).
    On the reference, cruising along the first edge, the desired wrenches differ by the difference of the
    two drags at the reference velocity (physics.drag), and feed_forward_drag: false drops it."""
    t = 60.0
    wrenches = {}
    for name, text in (("scenario", ""), ("belief", "controller: {drag: {linear: 0.05, quadratic: 2.0}}"),
                       ("off", "controller: {feed_forward_drag: false}")):
        scenario = load_scenario(SQUARE, "SquareCopper", text)
        controller = MakeControlStack(scenario).GetSubsystemByName("wrench_controller")
        sample = make_trajectory(scenario.trajectory).sample(t)
        context = controller.CreateDefaultContext()
        context.SetTime(t)
        controller.GetInputPort("estimated_state").FixValue(
            context, [*sample.position, sample.yaw, *sample.velocity, sample.yaw_rate])
        controller.GetInputPort("object_parameters").FixValue(context, list(controller_belief(scenario)[:2]))
        wrenches[name] = controller.EvalUniquePeriodicDiscreteUpdate(context).get_vector(0).value().copy()
    V = np.array([0, 0, sample.yaw_rate, *sample.velocity, 0])
    assert np.linalg.norm(sample.velocity) > 0
    d = scenario.drag
    default = drag_wrench(V, d.linear, d.quadratic, d.angular_linear, d.angular_quadratic)
    np.testing.assert_allclose(wrenches["belief"] - wrenches["scenario"],
                               default - drag_wrench(V, 0.05, 2.0, d.angular_linear, d.angular_quadratic),
                               rtol=1e-9, atol=1e-18)
    np.testing.assert_allclose(wrenches["scenario"] - wrenches["off"], -default, rtol=1e-9, atol=1e-18)


def test_lost_marker_switches_the_coils_off():
    """The stack's safety rule end to end: every frame lost after 2 s -> all coils off once the pose is
    older than max_staleness."""
    scenario = load_scenario(SQUARE, "SquareCopper", "duration: 6.0\ncontroller: {max_staleness: 0.5}")
    stack = MakeControlStack(scenario)
    simulator = Simulator(stack)
    context = simulator.get_mutable_context()
    port = stack.GetInputPort(contract.MARKER_MEASUREMENT)
    commands = stack.GetOutputPort(contract.DIPOLE_COMMANDS)
    measurement = np.array([1.0, 0.0, -0.05, -0.04, 0.0105, 1.0, 0, 0, 0])
    for t in np.arange(0.0, 2.0, 1 / 30):
        measurement[1] = t
        port.FixValue(context, measurement)
        simulator.AdvanceTo(t + 1 / 60)
    assert np.count_nonzero(commands.Eval(context)) > 0  # a pose error: some coil is on
    lost = measurement.copy()
    lost[0] = 0.0
    port.FixValue(context, lost)
    simulator.AdvanceTo(2.0 + 0.5 + 2 * scenario.controller.period)
    np.testing.assert_array_equal(commands.Eval(context), 0)
    assert stack.GetOutputPort("staleness").Eval(context)[0] > 0.5


@pytest.fixture(scope="module")
def square_runs(tmp_path_factory):
    """The first edge and corner of SquareCopper (320 s), with both allocators, on the same seed."""
    out = tmp_path_factory.mktemp("square")
    summaries = {}
    for allocator in ("continuous", "canonical"):
        scenario = load_scenario(SQUARE, "SquareCopper",
                                 f"duration: 320.0\ncontroller: {{allocator: {allocator}}}")
        summaries[allocator] = run_experiment(scenario, out / allocator, progress=False)
    return summaries


def test_square_copper_tracks_with_bounded_error(square_runs):
    """The first edge and corner with the default controller (drag feed-forward, integral action, coil
    hysteresis, wrench-gain estimate; issue 15's target for the whole square: 0.25 mm and 0.1 deg mean).
    Measured here: 0.087 mm and 0.037 deg mean, 0.19 coil switches a minute; the paper's PD controller
    (SquareCopperPaperController) measured 0.935 mm and 0.625 deg mean over these 320 s with the foam raft,
    and 130 switches a minute."""
    tracking = square_runs["continuous"]["tracking"]
    print(f"\nSquareCopper (320 s), continuous model: {tracking}")
    assert tracking["position_error_max_m"] < 1.5e-3
    assert tracking["position_error_mean_m"] < 0.2e-3
    assert tracking["heading_error_mean_rad"] < np.radians(0.08)
    assert tracking["heading_error_max_rad"] < np.radians(1)
    assert tracking["coil_switches_per_minute"] < 3  # 130 per minute without hysteresis


# SquareCopper's first 320 s on seed 0 with issue 15's controller (re-measured when the wrench-gain estimate
# and integral_bandwidth 0.1 became the defaults: 0.0870 mm, from 0.0901 mm on main at 51595bc before the
# performance work of issue 17, a change within the noise spread; run_experiment of 320 s, the summary's
# tracking section); and how far seeds 1, 2 and 3 (other draws of the same sensor noise, 0.2 mm and 2 mrad
# per frame) moved these errors from seed 0's there: the largest change the noise alone makes.
REFERENCE_TRACKING = {"position_error_mean_m": 8.702354320809551e-05, "position_error_max_m": 6.723114702233795e-04,
                      "heading_error_mean_rad": 6.46105804320057e-04}
NOISE_SPREAD = {"position_error_mean_m": 5.54e-06, "position_error_max_m": 5.07e-05,
                "heading_error_mean_rad": 4.77e-05}


def test_tracking_errors_on_a_fixed_seed_unchanged_beyond_the_sensor_noise(square_runs):
    """Issue 17: making the loop faster must not change what it computes. On seed 0 the tracking errors
    must stay within the spread that a different draw of the sensor noise causes (NOISE_SPREAD) of the
    reference errors (REFERENCE_TRACKING, see above); the faster loop in fact reproduces them to about
    1e-12 relative (its poses to 1e-15 m), so a larger change means a model changed."""
    tracking = square_runs["continuous"]["tracking"]
    for key, reference in REFERENCE_TRACKING.items():
        print(f"\n{key}: {tracking[key]:.9e} (reference {reference:.9e}, noise spread {NOISE_SPREAD[key]:.2e})")
        assert abs(tracking[key] - reference) <= NOISE_SPREAD[key]


def test_baseline_tracks_worse_than_the_continuous_method(square_runs):
    """The canonical baseline holds the heading worse (0.289 deg against 0.037 deg mean over these 320 s).
    In position it is not worse with the issue-15 controller (0.071 mm against 0.087 mm here): its three
    poses (theta = 0, 90, 180 deg) are where the published model is exact (f_theta = 0), while the
    continuous allocator's arbitrary axes meet the model's f_theta gap; the integral action covers part of
    that gap. So only the heading is asserted, and the position within 2x."""
    ours, base = square_runs["continuous"]["tracking"], square_runs["canonical"]["tracking"]
    print(f"\nSquareCopper 320 s, mean position error: continuous {ours['position_error_mean_m'] * 1e3:.3f} mm, "
          f"canonical {base['position_error_mean_m'] * 1e3:.3f} mm; mean heading error: continuous "
          f"{np.degrees(ours['heading_error_mean_rad']):.3f} deg, "
          f"canonical {np.degrees(base['heading_error_mean_rad']):.3f} deg")
    assert base["heading_error_mean_rad"] > 2 * ours["heading_error_mean_rad"]
    assert ours["position_error_mean_m"] < 2 * base["position_error_mean_m"]


def test_multi_coil_allocator_in_the_loop(tmp_path):
    """The first minute of a Block U (0.1 m) whose corner blends (1e-3 m/s^2 over 0.5 s, at 24 s and
    37 s) ask up to about 300 uN, beyond one coil: with the multi_coil allocator the commands have several
    coils on at times, every active coil within m_max and the rig's frequency band, active coils at least
    1 Hz apart, and the raft feels (the truth model's wrench, logged by the station) at least 1.5x the
    largest force one coil at a time gives it on the same trajectory and seed.

    Tracking through such corners is not better with several coils here: the pose smoother's
    constant-velocity model lags the larger accelerations (its estimate was 0.22 mm off the truth on
    average over 20-60 s, against 0.11 mm with one coil), and the controller acts on that estimate."""
    trajectory = ("{kind: block_u, center: [0.01, -0.01], size: 0.1, speed: 5.0e-4, max_acceleration: 1.0e-3, "
                  "heading_deg: 15.0}")
    start = make_trajectory(load_scenario(SQUARE, "SquareCopper", f"trajectory: {trajectory}").trajectory).sample(0.0)
    text = (f"duration: 60.0\ntrajectory: {trajectory}\nraft: {{variant: planar, initial_xy: "
            f"[{float(start.position[0])!r}, {float(start.position[1])!r}], "
            f"initial_yaw_deg: {float(np.degrees(start.yaw))!r}}}\ncontroller: {{allocator: %s}}")
    for allocator in ("multi_coil", "continuous"):
        run_experiment(load_scenario(SQUARE, "SquareCopper", text % allocator), tmp_path / allocator, progress=False)
    scenario = load_scenario(SQUARE, "SquareCopper", text % "multi_coil")
    log = np.load(tmp_path / "multi_coil" / "log.npz")
    commands = log["commands"].reshape(len(log["commands_t"]), len(scenario.rig.coils), 5)
    active = commands[:, :, 0] > 0
    assert np.mean(active.sum(axis=1) >= 2) > 0.05
    assert np.all(commands[:, :, 0] <= scenario.rig.m_max * (1 + 1e-12))
    lo, hi = scenario.rig.freq_bounds_hz
    freqs = commands[:, :, 4]
    assert np.all((freqs[active] >= lo) & (freqs[active] <= hi))
    for row, on in zip(freqs, active):
        if on.sum() >= 2:
            assert np.min(np.diff(np.sort(row[on]))) >= 1.0 - 1e-9
    largest = {a: np.linalg.norm(np.load(tmp_path / a / "log.npz")["wrench"][:, 3:5], axis=1).max()
               for a in ("multi_coil", "continuous")}
    print(f"\nBlock U corners, 60 s: largest force on the raft {largest['multi_coil'] * 1e6:.0f} uN (multi_coil), "
          f"{largest['continuous'] * 1e6:.0f} uN (one coil)")
    assert largest["multi_coil"] > 1.5 * largest["continuous"]


def test_the_chosen_frequency_respects_the_coils_voltage_limit(tmp_path):
    """Issue 15's point 3 with the realism work's electrical model: with a 24 V supply the strength a
    coil realises falls with frequency (a V / sqrt(R^2 + (2 pi f L)^2): 34.1 A m^2 at 10 Hz, 31.2 at
    11.5 Hz, by hand here); rig.allocator_m_max_at is that bound, and in the loop (one coil choosing its
    frequency, and several coils; a square whose start blends ask more than the coils can give) no
    command asks more than the bound at its own frequency, so the coils realise every command as given."""
    from drake_eddy.rig import allocator_m_max_at

    electrical = "rig: {electrical: {voltage_limit_v: 24.0, inductance_h: 0.05}}"
    scenario = load_scenario(SQUARE, "SquareCopperBand", electrical)
    bound = allocator_m_max_at(scenario.rig)
    freqs = np.array([8.5, 10.0, 11.5])
    np.testing.assert_allclose(bound(freqs), 4.94 * 24.0 / np.hypot(1.5, 2 * np.pi * freqs * 0.05), rtol=1e-12)
    assert allocator_m_max_at(load_scenario(SQUARE, "SquareCopperBand").rig) is None
    for name in ("SquareCopperBand", "SquareCopperMultiCoil"):
        text = f"{electrical}\nduration: 20.0\ntrajectory: {{max_acceleration: 1.0e-3}}"
        run_experiment(load_scenario(SQUARE, name, text), tmp_path / name, progress=False)
        log = np.load(tmp_path / name / "log.npz")
        commands = log["commands"].reshape(len(log["commands_t"]), -1, 5)
        dipoles = log["dipoles"].reshape(len(log["dipoles_t"]), -1, 5)
        on = commands[:, :, 0] > 0
        assert np.any(commands[on, 4] != 10.0)  # the frequency is chosen
        strength = commands[on, 0]
        assert np.all(strength <= bound(commands[on, 4]) * (1 + 1e-9))
        assert np.max(strength / bound(commands[on, 4])) > 0.99  # the bound binds at the start
        # The coils realise what was commanded: where a command has been held for two log samples, the
        # realised dipoles (logged at the same times) are the command.
        np.testing.assert_array_equal(log["dipoles_t"], log["commands_t"])
        held = np.flatnonzero(np.all(commands[2:] == commands[1:-1], axis=(1, 2))
                              & np.all(commands[1:-1] == commands[:-2], axis=(1, 2))) + 2
        held = held[np.any(on[held], axis=1)]
        assert len(held) > 10
        np.testing.assert_allclose(dipoles[held][:, :, 0], commands[held][:, :, 0], rtol=1e-6, atol=1e-9)


def test_every_square_scenario_builds_a_closed_loop():
    for name in ("SquareCopper", "SquareCopperCanonical", "BlockUCopper", "SquareAluminium", "BlockUAluminium",
                 "SquareCopperPaperController", "SquareCopperMultiCoil", "SquareCopperBand"):
        diagram, loggers = build_experiment(load_scenario(SQUARE, name))
        assert "allocation_info" in loggers


def test_block_u_reference_duration():
    trajectory = make_trajectory(load_scenario(SQUARE, "BlockUCopper").trajectory)
    assert trajectory.duration / 60 == pytest.approx(72, rel=0.05)


def test_yaw_loop_settles_after_the_start(tmp_path):
    """The start's yaw transient dies out: mean heading error over 20-40 s of SquareCopper (ideal sensor)
    below 0.05 deg. It was 0.09 deg when the pose smoother's yaw rate lagged (yaw acceleration noise
    1e-7), which with the rendered camera grew into a 1 deg oscillation within a minute."""
    from drake_eddy.experiment import tracking_errors

    scenario = load_scenario(SQUARE, "SquareCopper", "duration: 40.0")
    out = tmp_path / "run"
    run_experiment(scenario, out, progress=False)
    t, _, heading, _ = tracking_errors(scenario, dict(np.load(out / "log.npz")))
    late = np.degrees(heading[t >= 20.0]).mean()
    print(f"\nSquareCopper 20-40 s: mean heading error {late:.3f} deg")
    assert late < 0.05


def test_square_completes_on_three_coils_after_a_coil_fails_mid_run(tmp_path):
    """A coil fails at 100 s of SquareCopper's first edge and corner: the allocator leaves it out and the
    loop carries on with the other three; the log records the failure and the commands."""
    scenario = load_scenario(SQUARE, "SquareCopper",
                             "duration: 320.0\nfaults: {coil_failures: [{coil: 2, start: 100.0, duration: 1.0e9}]}")
    summary = run_experiment(scenario, tmp_path, progress=False)
    tracking = summary["tracking"]
    log = np.load(tmp_path / "log.npz")
    after = log["commands_t"] >= 100.5
    commands = log["commands"].reshape(len(log["commands_t"]), 4, 5)
    health = log["health"].reshape(len(log["health_t"]), 4, 3)
    print(f"\nSquareCopper 320 s, coil 2 failed from 100 s: position error mean "
          f"{tracking['position_error_mean_m'] * 1e3:.3f} mm, max {tracking['position_error_max_m'] * 1e3:.3f} mm; "
          f"heading error mean {np.degrees(tracking['heading_error_mean_rad']):.3f} deg")
    assert np.all(commands[after, 2, 0] == 0) and np.any(commands[~after, 2, 0] > 0)  # it was used before
    assert np.all(health[log["health_t"] >= 100.5, 2, 0] == 0) and np.all(health[log["health_t"] < 99.5, :, 0] == 1)
    assert np.any(commands[after][:, [0, 1, 3], 0] > 0)  # the others carry on
    assert tracking["position_error_max_m"] < 3e-3 and tracking["position_error_mean_m"] < 1.5e-3
