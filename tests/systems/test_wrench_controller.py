"""Tests of the WrenchController LeafSystem and its tracking law."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_eddy.control.trajectories import hold, square
from drake_eddy.physics.bodies import RAFT, solid_sphere
from drake_eddy.physics.drag import drag_wrench
from drake_eddy.signals import allocation_off_info
from drake_eddy.systems.wrench_controller import (
    WrenchController,
    integrate_error,
    pid_gains,
    reference_spatial_velocity,
    tracking_wrench,
)


def raft_with_sphere(radius, density):
    """(mass, yaw inertia) of the raft carrying a sphere on its axis, from bodies.py (independent of
    the controller's MassModel)."""
    sphere, raft = solid_sphere(radius, density), RAFT.properties()
    return raft.mass + sphere.mass, raft.inertia[2, 2] + sphere.inertia[2, 2]
DENSITY = 8960.0


def evaluate(controller, state, parameters=(0.02, 5.8e7), t=0.0):
    context = controller.CreateDefaultContext()
    context.SetTime(t)
    controller.GetInputPort("estimated_state").FixValue(context, state)
    controller.GetInputPort("object_parameters").FixValue(context, list(parameters))
    discrete = controller.EvalUniquePeriodicDiscreteUpdate(context)
    return discrete.get_vector(0).value(), discrete.get_vector(1).value()


def test_contract():
    controller = WrenchController(hold([0, 0], 0.0, 10.0), 0.2, DENSITY)
    assert controller.GetInputPort("estimated_state").size() == 6
    assert controller.GetInputPort("object_parameters").size() == 2
    assert controller.GetOutputPort("desired_wrench").size() == 6
    for i in range(controller.num_output_ports()):
        for j in range(controller.num_input_ports()):
            assert not controller.HasDirectFeedthrough(j, i)


def test_pd_law_against_hand_computation():
    controller = WrenchController(hold([0.01, -0.02], 0.5, 100.0), 0.2, DENSITY, position_bandwidth=0.2,
                                  yaw_bandwidth=0.4, damping_ratio=0.7)
    state = np.array([0.0, 0.0, 0.3, 1e-4, -2e-4, 0.01])
    wrench, reference = evaluate(controller, state)
    mass, izz = raft_with_sphere(0.02, DENSITY)
    kp, kd, kp_y, kd_y = 0.04, 0.28, 0.16, 0.56
    np.testing.assert_allclose(wrench[3:5], mass * (kp * (np.array([0.01, -0.02]) - 0) - kd * state[3:5]))
    assert wrench[2] == pytest.approx(izz * (kp_y * 0.2 - kd_y * 0.01))
    np.testing.assert_array_equal(wrench[[0, 1, 5]], 0)
    np.testing.assert_allclose(reference, [0.01, -0.02, 0.5, 0, 0, 0])


def test_feed_forward_and_mass_from_the_believed_radius():
    trajectory = square([0, 0], 0.1, 5e-4, 0.02, 1e-4)
    t = 2.0  # accelerating along the first edge
    sample = trajectory.sample(t)
    on_track = np.array([*sample.position, sample.yaw, *sample.velocity, sample.yaw_rate])
    controller = WrenchController(trajectory, 0.2, DENSITY)
    small, _ = evaluate(controller, on_track, (0.01, 5.8e7), t)
    large, _ = evaluate(controller, on_track, (0.03, 5.8e7), t)
    np.testing.assert_allclose(small[3:5], raft_with_sphere(0.01, DENSITY)[0] * sample.acceleration)
    assert np.linalg.norm(sample.acceleration) > 0
    np.testing.assert_allclose(large[3:5], raft_with_sphere(0.03, DENSITY)[0] * sample.acceleration)
    assert abs(large[3]) > abs(small[3])


def test_yaw_error_is_wrapped():
    sample = hold([0, 0], np.pi - 0.05, 10.0).sample(0.0)
    wrench = tracking_wrench(sample, [0, 0, -np.pi + 0.05, 0, 0, 0], 1.0, 1.0, 0.0, 0.0, 1.0, 0.0)
    assert wrench[2] == pytest.approx(-0.1)  # the short way round, not 2 pi - 0.1


@pytest.mark.parametrize("state, parameters", [
    ([np.nan, 0, 0, 0, 0, 0], (0.02, 5.8e7)), ([0] * 6, (np.nan, 5.8e7)), ([0] * 6, (-0.01, 5.8e7))])
def test_bad_input_gives_zero_wrench(state, parameters):
    controller = WrenchController(hold([0.01, 0], 0.0, 10.0), 0.2, DENSITY)
    wrench, _ = evaluate(controller, np.array(state, dtype=float), parameters)
    np.testing.assert_array_equal(wrench, 0)


def test_bad_construction():
    with pytest.raises(ValueError, match="period"):
        WrenchController(hold([0, 0], 0.0, 1.0), 0.0, DENSITY)


DRAG = (0.02, 0.5, 2e-5, 1e-4)  # linear, quadratic, angular_linear, angular_quadratic


def on_track(sample):
    return np.array([*sample.position, sample.yaw, *sample.velocity, sample.yaw_rate])


@pytest.mark.parametrize("t", [30.0, 250.0])  # cruising along the first edge; turning at the first corner
def test_drag_feed_forward_is_the_drag_at_the_reference_velocity(t):
    """On the reference (no pose error) the wrench is the reference's m a_ref plus what cancels the drag
    at the reference velocity: -drag_wrench([0, 0, yaw_rate, vx, vy, 0]), and by hand
    f = (c1 + c2 |v|) v, tau_z = (c3 + c4 |w|) w."""
    trajectory = square([0, 0], 0.1, 5e-4, 0.02, 1e-4)
    sample = trajectory.sample(t)
    with_drag = WrenchController(trajectory, 0.2, DENSITY, drag=DRAG, integral_bandwidth=0.05)
    without = WrenchController(trajectory, 0.2, DENSITY)
    wrench, _ = evaluate(with_drag, on_track(sample), t=t)
    plain, _ = evaluate(without, on_track(sample), t=t)
    V_ref = np.array([0, 0, sample.yaw_rate, *sample.velocity, 0])
    np.testing.assert_allclose(wrench - plain, -drag_wrench(V_ref, *DRAG), rtol=1e-12, atol=1e-20)
    v, w = np.asarray(sample.velocity), sample.yaw_rate
    by_hand = np.array([0, 0, (DRAG[2] + DRAG[3] * abs(w)) * w, *((DRAG[0] + DRAG[1] * np.linalg.norm(v)) * v), 0])
    np.testing.assert_allclose(wrench - plain, by_hand, rtol=1e-12, atol=1e-20)
    assert np.linalg.norm(by_hand) > 0


def test_integrate_error_steps_bands_and_bounds():
    z = integrate_error(np.zeros(3), [1e-3, -2e-3, 0.01], 0.2, limits=(1.0, 1.0), bands=(5e-3, 0.1))
    np.testing.assert_allclose(z, [2e-4, -4e-4, 2e-3])  # period times the error
    # Outside the band nothing is integrated (per part), and disabled nothing at all.
    np.testing.assert_array_equal(integrate_error(z, [1e-2, 0, 0.01], 0.2, (1, 1), (5e-3, 0.1))[:2], z[:2])
    np.testing.assert_array_equal(integrate_error(z, [1e-3, 0, 0.5], 0.2, (1, 1), (5e-3, 0.1))[2], z[2])
    np.testing.assert_array_equal(integrate_error(z, [1e-3, 0, 0.01], 0.2, (1, 1), (5e-3, 0.1), enabled=False), z)
    # With rate errors: beyond the rate band (per part) nothing is integrated; within it as before.
    rate = dict(rate_bands=(1e-4, 0.01))
    moving = integrate_error(z, [1e-3, 0, 0.01], 0.2, (1, 1), (5e-3, 0.1), rate_error=[2e-4, 0, 0.0], **rate)
    np.testing.assert_array_equal(moving[:2], z[:2])
    assert moving[2] == pytest.approx(z[2] + 0.2 * 0.01)
    turning = integrate_error(z, [1e-3, 0, 0.01], 0.2, (1, 1), (5e-3, 0.1), rate_error=[5e-5, 5e-5, 0.02], **rate)
    assert turning[2] == z[2] and turning[0] == pytest.approx(z[0] + 0.2 * 1e-3)
    # The bound: the norm of the position part, and the yaw part, clipped.
    z = integrate_error([3e-3, 4e-3, 0.0], [1e-3, 1e-3, -0.05], 1.0, limits=(5e-3, 0.02), bands=(1.0, 1.0))
    assert np.linalg.norm(z[:2]) == pytest.approx(5e-3) and z[2] == pytest.approx(-0.02)


def run_alone(controller, state, seconds, staleness=None, coil=None, parameters=(0.02, 5.8e7), stop=None):
    """The controller alone in a Simulator with fixed inputs; returns (integral, desired wrench)."""
    simulator = Simulator(controller)
    context = simulator.get_mutable_context()
    controller.GetInputPort("estimated_state").FixValue(context, state)
    controller.GetInputPort("object_parameters").FixValue(context, list(parameters))
    if staleness is not None:
        controller.GetInputPort("staleness").FixValue(context, [staleness])
    if stop is not None:
        controller.GetInputPort("stop").FixValue(context, [stop])
    if coil is not None:
        info = allocation_off_info()
        info[0] = coil
        controller.GetInputPort("allocation_info").FixValue(context, info)
    simulator.AdvanceTo(seconds)
    return (controller.GetOutputPort("integral").Eval(context).copy(),
            controller.GetOutputPort("desired_wrench").Eval(context).copy())


def test_integral_grows_as_the_error_times_time_then_saturates_at_its_bound():
    """A constant 1 mm, 1 mrad error (inside the band): the integral is period * error per step; after
    a long stall it sits at its bound, where the integral term is exactly the believed mass times
    integral_max_acceleration, however long the stall lasts."""
    controller = WrenchController(hold([1e-3, 0.0], 0.001, 5000.0), 0.2, DENSITY, integral_bandwidth=0.05,
                                  integral_max_acceleration=(2e-5, 4e-4), integral_band=(2e-3, 0.035))
    state = np.zeros(6)
    z, _ = run_alone(controller, state, 10.1)
    steps = 51  # updates at 0, 0.2, ..., 10 s
    np.testing.assert_allclose(z, steps * 0.2 * np.array([1e-3, 0.0, 0.001]), rtol=1e-12)
    mass, izz = raft_with_sphere(0.02, DENSITY)
    ki, ki_yaw = 0.05 * 0.15**2, 0.05 * 0.3**2  # omega_i omega^2
    bounds = [2e-5 / ki, 0.0, 4e-4 / ki_yaw]  # [m s, m s, rad s]: reached after 18 s and 89 s
    kp, kp_yaw = 0.15**2 + 2 * 0.15 * 0.05, 0.3**2 + 2 * 0.3 * 0.05  # omega^2 + 2 zeta omega omega_i
    for seconds in (1000.0, 4000.0):
        z, wrench = run_alone(controller, state, seconds)
        np.testing.assert_allclose(z, bounds, rtol=1e-12)
        pd = np.array([izz * kp_yaw * 0.001, mass * kp * 1e-3])
        np.testing.assert_allclose([wrench[2], wrench[3]], pd + [izz * 4e-4, mass * 2e-5], rtol=1e-9)


def test_catching_up_does_not_wind_up():
    """The raft 1 mm behind a reference moving at 0.5 mm/s while it stands still (as after a Resume):
    with the default rate band of the scenario (1e-4 m/s) nothing is integrated; without a rate band the
    1 mm lag is."""
    trajectory = square([0, 0], 0.1, 5e-4, 0.02, 1e-4)
    sample = trajectory.sample(60.0)
    state = np.array([*(sample.position - [1e-3, 0.0]), sample.yaw, 0.0, 0.0, sample.yaw_rate])
    for band, integrates in (((1e-4, 0.01), False), ((np.inf, np.inf), True)):
        controller = WrenchController(trajectory, 0.2, DENSITY, integral_bandwidth=0.05, integral_rate_band=band)
        context = controller.CreateDefaultContext()
        context.SetTime(60.0)
        controller.GetInputPort("estimated_state").FixValue(context, state)
        controller.GetInputPort("object_parameters").FixValue(context, [0.02, 5.8e7])
        z = controller.EvalUniquePeriodicDiscreteUpdate(context).get_vector(2).value()
        assert (np.linalg.norm(z[:2]) == pytest.approx(0.2 * 1e-3)) if integrates else np.all(z[:2] == 0)


def test_a_stall_outside_the_band_does_not_wind_up():
    """Stuck 1 cm and 0.1 rad off (beyond the 2 mm, 0.035 rad band) for an hour: the integral stays 0."""
    controller = WrenchController(hold([0.01, 0.0], 0.1, 5000.0), 0.2, DENSITY, integral_bandwidth=0.05)
    z, _ = run_alone(controller, np.zeros(6), 3600.0)
    np.testing.assert_array_equal(z, 0)


@pytest.mark.parametrize("inputs", [dict(staleness=0.6), dict(staleness=np.nan), dict(coil=-1), dict(stop=1.0),
                                    dict(stop=np.nan)])
def test_integral_is_held_while_the_pose_is_stale_or_the_coils_are_off(inputs):
    """Stale pose, the allocator's coils off, or the operator's stop (CommandGate's convention: > 0.5 or
    not finite is a stop): nothing is integrated; fresh, on and not stopped, it integrates."""
    controller = WrenchController(hold([1e-3, 0.0], 0.01, 100.0), 0.2, DENSITY, integral_bandwidth=0.05,
                                  max_staleness=0.5)
    z, _ = run_alone(controller, np.zeros(6), 20.0, **inputs)
    np.testing.assert_array_equal(z, 0)
    fresh = {"staleness": dict(staleness=0.1), "coil": dict(coil=2), "stop": dict(stop=0.0)}[next(iter(inputs))]
    z, _ = run_alone(controller, np.zeros(6), 20.0, **fresh)
    assert z[0] > 0 and z[2] > 0


def test_integral_term_follows_the_believed_mass():
    """The same integral, two believed radii: the integral part of the force scales with the believed
    raft-plus-sphere mass (bodies.py), as the PD terms do."""
    trajectory = hold([1e-3, 0.0], 0.0, 1000.0)
    results = {}
    for radius in (0.01, 0.03):
        controller = WrenchController(trajectory, 0.2, DENSITY, integral_bandwidth=0.05)
        with_i = run_alone(controller, np.zeros(6), 20.0, parameters=(radius, 5.8e7))[1]
        no_i = run_alone(WrenchController(trajectory, 0.2, DENSITY), np.zeros(6), 20.0, parameters=(radius, 5.8e7))[1]
        results[radius] = (with_i - no_i)[3] / raft_with_sphere(radius, DENSITY)[0]
        assert results[radius] > 0
    assert results[0.01] == pytest.approx(results[0.03], rel=1e-12)


@pytest.mark.parametrize("kwargs, match", [
    (dict(integral_bandwidth=0.3), "integral_bandwidth"), (dict(integral_bandwidth=-0.1), "integral_bandwidth"),
    (dict(drag=(0.02, 0.5, 2e-5)), "drag"), (dict(drag=(0.02, np.nan, 0, 0)), "drag"),
    (dict(integral_band=(1e-3,)), "integral_band"), (dict(integral_max_acceleration=(-1, 0)), "integral_max"),
    (dict(integral_rate_band=(np.nan, 1.0)), "integral_rate_band")])
def test_bad_integral_and_drag_options(kwargs, match):
    with pytest.raises(ValueError, match=match):
        WrenchController(hold([0, 0], 0.0, 1.0), 0.2, DENSITY, **kwargs)


@pytest.mark.parametrize("omega, zeta, omega_i", [(0.2, 1.0, 0.1), (0.4, 1.0, 0.1), (0.15, 0.7, 0.05), (0.3, 1.0, 0.0)])
def test_pid_gains_place_the_closed_loop_poles(omega, zeta, omega_i):
    """The error's characteristic polynomial s^3 + kd s^2 + kp s + ki has its roots at the PD pair
    -zeta omega +- i omega sqrt(1 - zeta^2) and at -omega_i (numpy's roots, against the placed poles);
    without integral action the PD law kp = omega^2, kd = 2 zeta omega."""
    kp, kd, ki = pid_gains(omega, zeta, omega_i)
    pair = -zeta * omega + 1j * omega * np.sqrt(complex(1 - zeta**2))
    expected = np.sort_complex(np.array([pair, np.conj(pair), -omega_i]))
    np.testing.assert_allclose(np.sort_complex(np.roots([1.0, kd, kp, ki])), expected, atol=1e-6 * omega)
    if omega_i == 0:
        assert (kp, kd, ki) == pytest.approx((omega**2, 2 * zeta * omega, 0.0))
    controller = WrenchController(hold([0, 0], 0.0, 1.0), 0.2, DENSITY, position_bandwidth=omega,
                                  yaw_bandwidth=omega, damping_ratio=zeta, integral_bandwidth=omega_i)
    assert controller.gains == pytest.approx(dict(kp=kp, kd=kd, ki=ki, kp_yaw=kp, kd_yaw=kd, ki_yaw=ki))


def hold_against_a_constant_force(controller, force, seconds, mass, period=0.2, substeps=40):
    """The controller (holding the origin) on a raft of ``mass`` [kg] in x alone, pushed by a constant
    ``force`` [N]: the raft integrated exactly between the controller's updates (zero-order hold, no
    drag, the estimate exact). Returns the x positions [m] after each update."""
    context = controller.CreateDefaultContext()
    controller.GetInputPort("object_parameters").FixValue(context, [0.02, 5.8e7])
    x, v, xs = 0.0, 0.0, []
    for k in range(int(round(seconds / period))):
        context.SetTime(k * period)
        controller.GetInputPort("estimated_state").FixValue(context, [x, 0, 0, v, 0, 0])
        context.SetDiscreteState(controller.EvalUniquePeriodicDiscreteUpdate(context))
        a = (controller.GetOutputPort("desired_wrench").Eval(context)[3] + force) / mass
        x, v = x + v * period + 0.5 * a * period**2, v + a * period
        xs.append(x)
    return np.array(xs)


def test_integral_action_removes_a_constant_force_offset():
    """A constant 10 uN push (the drag at 0.5 mm/s): the PD law settles where its spring balances it,
    x = F / (m kp) (closed form); with integral action the offset decays to nothing, at the placed
    slow pole's rate (after 100 s, 10 time constants, below 1% of the PD offset)."""
    mass = raft_with_sphere(0.02, DENSITY)[0]
    pd = WrenchController(hold([0, 0], 0.0, 1e4), 0.2, DENSITY, position_bandwidth=0.2, yaw_bandwidth=0.4)
    pid = WrenchController(hold([0, 0], 0.0, 1e4), 0.2, DENSITY, position_bandwidth=0.2, yaw_bandwidth=0.4,
                           integral_bandwidth=0.1, integral_max_acceleration=(1e-3, 1e-3))
    offset = 1e-5 / (mass * 0.2**2)
    x_pd = hold_against_a_constant_force(pd, 1e-5, 200.0, mass)
    x_pid = hold_against_a_constant_force(pid, 1e-5, 200.0, mass)
    assert x_pd[-1] == pytest.approx(offset, rel=1e-3)
    assert 0.1 * offset < np.max(np.abs(x_pid)) < offset
    assert abs(x_pid[499]) < 0.01 * offset and abs(x_pid[-1]) < 1e-4 * offset  # 100 s and 200 s


def test_reference_spatial_velocity_layout():
    sample = square([0, 0], 0.1, 5e-4, 0.02, 1e-4).sample(250.0)  # turning at the first corner
    V = reference_spatial_velocity(sample)
    np.testing.assert_array_equal(V, [0, 0, sample.yaw_rate, *sample.velocity, 0])
    assert sample.yaw_rate != 0


def gain_context(controller, state, gain_state=None, residual=None):
    """A context of ``controller`` with fixed inputs, its wrench-gain state set to ``gain_state``, and
    with ``residual`` an allocation info whose coil 0 was on with that residual."""
    context = controller.CreateDefaultContext()
    controller.GetInputPort("estimated_state").FixValue(context, state)
    controller.GetInputPort("object_parameters").FixValue(context, [0.02, 5.8e7])
    if residual is not None:
        info = allocation_off_info()
        info[0], info[1] = 0, residual
        controller.GetInputPort("allocation_info").FixValue(context, info)
    if gain_state is not None:
        context.SetDiscreteState(4, gain_state)  # the gain estimator's state (after wrench, reference,
        # integral and the previous wrench)
        context.SetDiscreteState(6, [0.02, 5.8e7])  # the belief it was estimated with (after the
        # feed-forward parts)
    return context


def test_the_controller_asks_the_model_for_the_tracking_wrench_divided_by_the_gains():
    from drake_eddy.control.wrench_gain import GainSettings, initial_gain_state
    trajectory = hold([0.01, -0.02], 0.5, 100.0)
    state = np.array([0.0, 0.0, 0.3, 1e-4, -2e-4, 0.01])
    plain = WrenchController(trajectory, 0.2, DENSITY)
    with_gains = WrenchController(trajectory, 0.2, DENSITY, wrench_gain=GainSettings())
    gains = initial_gain_state()
    gains[-2:] = [0.5, 2.0]  # g_tau, g_f
    context = gain_context(with_gains, state, gains)
    np.testing.assert_array_equal(with_gains.GetOutputPort("wrench_gains").Eval(context), [0.5, 2.0])
    asked = with_gains.EvalUniquePeriodicDiscreteUpdate(context).get_vector(0).value()
    expected, _ = evaluate(plain, state)
    np.testing.assert_allclose(asked[:3], expected[:3] / 0.5)
    np.testing.assert_allclose(asked[3:], expected[3:] / 2.0)
    assert abs(expected[2]) > 0 and np.linalg.norm(expected[3:5]) > 0
    off = plain.GetOutputPort("wrench_gains").Eval(plain.CreateDefaultContext())
    np.testing.assert_array_equal(off, [1.0, 1.0])  # without an estimate, the model as it is


def test_a_request_the_allocator_did_not_meet_does_not_feed_the_gain_estimate():
    from drake_eddy.control.wrench_gain import GainSettings, initial_gain_state
    weights = np.array([0, 0, 100.0, 1, 1, 0])
    controller = WrenchController(hold([0.01, -0.02], 0.5, 100.0), 0.2, DENSITY, wrench_gain=GainSettings(),
                                  allocation_weights=weights)
    state = np.array([0.0, 0.0, 0.3, 1e-4, -2e-4, 0.01])
    started = initial_gain_state()
    started[0] = 1.0  # one velocity seen since the last restart
    last = np.array([0, 0, 1e-7, 1e-5, -1e-5, 0])
    size = np.sum(weights * last**2)
    for residual, steps in ((1e-4 * size, 2.0), (0.5 * size, 0.0)):  # met: it counts; far off: a restart
        context = gain_context(controller, state, started, residual)
        context.SetDiscreteState(0, last)
        new = controller.EvalUniquePeriodicDiscreteUpdate(context).get_vector(4).value()
        assert new[0] == steps


def test_a_change_of_belief_restarts_the_gain_estimate():
    """The gains compare the coils with the model of the belief they were estimated with: a radius 1 %
    off keeps them, 3 % off starts them over at 1 (as the adaptive estimator moves the belief)."""
    from drake_eddy.control.wrench_gain import GainSettings, initial_gain_state
    from drake_eddy.systems.wrench_controller import BELIEF_CHANGE
    controller = WrenchController(hold([0.01, -0.02], 0.5, 100.0), 0.2, DENSITY, wrench_gain=GainSettings())
    state = np.array([0.0, 0.0, 0.3, 1e-4, -2e-4, 0.01])
    gains = initial_gain_state()
    gains[-2:] = [0.5, 2.0]
    assert BELIEF_CHANGE == 0.02
    for radius, expected in ((0.02 * 1.01, [0.5, 2.0]), (0.02 * 1.03, [1.0, 1.0])):
        context = gain_context(controller, state, gains)
        controller.GetInputPort("object_parameters").FixValue(context, [radius, 5.8e7])
        new = controller.EvalUniquePeriodicDiscreteUpdate(context)
        np.testing.assert_array_equal(new.get_vector(4).value()[-2:], expected)
        belief = new.get_vector(6).value()
        np.testing.assert_array_equal(belief, [0.02, 5.8e7] if expected[0] == 0.5 else [radius, 5.8e7])


def test_the_feed_forward_part_is_the_tracking_wrench_on_the_reference():
    """On the reference (no pose or rate error, no integral) the tracking wrench is its feed-forward part:
    the believed mass matrix times the reference's acceleration plus the drag feed-forward."""
    from drake_eddy.systems.wrench_controller import feed_forward_wrench
    trajectory = square([0, 0], 0.1, 5e-4, 0.02, 1e-4)
    drag = (0.02, 0.5, 2e-5, 0.0)
    for t in (2.0, 100.0):  # accelerating along the first edge, then cruising (the drag alone)
        sample = trajectory.sample(t)
        on_track = np.array([*sample.position, sample.yaw, *sample.velocity, sample.yaw_rate])
        ff = feed_forward_wrench(sample, 0.4, 3e-4, drag)
        np.testing.assert_allclose(tracking_wrench(sample, on_track, 0.4, 3e-4, 0.1, 0.2, 0.3, 0.4, drag=drag), ff,
                                   rtol=1e-12, atol=1e-18)
        expected = np.zeros(6)
        expected[2], expected[3:5] = 3e-4 * sample.yaw_acceleration, 0.4 * sample.acceleration
        np.testing.assert_allclose(ff, expected - drag_wrench(reference_spatial_velocity(sample), *drag), atol=1e-18)
        assert np.linalg.norm(ff) > 0
