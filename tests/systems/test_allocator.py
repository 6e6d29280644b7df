"""Tests of the Allocator LeafSystem: it solves the pure problem, and its safety rule."""

import numpy as np
import pytest

from drake_eddy.control.allocation import PLANAR_WEIGHTS, allocate, allocate_canonical, allocate_multi
from drake_eddy.physics.wrench_model import continuous_wrench
from drake_eddy.signals import make_health
from drake_eddy.systems.allocator import Allocator

COILS = np.array([[0.1, 0.1, -0.15], [-0.1, 0.1, -0.15], [-0.1, -0.1, -0.15], [0.1, -0.1, -0.15]])
WEIGHTS = PLANAR_WEIGHTS * np.array([1, 1, 100, 1, 1, 1])
W_DES = np.array([0, 0, 2e-7, 3e-5, -1e-5, 0])
STATE = np.array([0.03, -0.01, 0.2, 0, 0, 0])


BAND = (8.5, 11.5)


def make(method="continuous", **options):
    return Allocator(COILS, 10.0, 40.0, WEIGHTS, -0.03, 0.2, method=method, max_staleness=0.5, **options)


def update(allocator, w_des=W_DES, state=STATE, parameters=(0.02, 5.8e7), staleness=0.03, healthy=None,
           context=None):
    context = allocator.CreateDefaultContext() if context is None else context
    if healthy is not None:
        allocator.GetInputPort("coil_health").FixValue(context, make_health(healthy, np.ones(4), np.full(4, 30.0)))
    allocator.GetInputPort("desired_wrench").FixValue(context, w_des)
    allocator.GetInputPort("estimated_state").FixValue(context, state)
    allocator.GetInputPort("object_parameters").FixValue(context, list(parameters))
    allocator.GetInputPort("staleness").FixValue(context, [staleness])
    discrete = allocator.EvalUniquePeriodicDiscreteUpdate(context)
    return discrete.get_vector(0).value().reshape(4, 5), discrete.get_vector(1).value()


def test_contract():
    allocator = make()
    assert allocator.GetOutputPort("dipole_commands").size() == 20
    assert allocator.GetOutputPort("allocation_info").size() == 4
    for i in range(allocator.num_output_ports()):
        for j in range(allocator.num_input_ports()):
            assert not allocator.HasDirectFeedthrough(j, i)
    context = allocator.CreateDefaultContext()
    np.testing.assert_array_equal(allocator.GetOutputPort("dipole_commands").Eval(context), 0)


@pytest.mark.parametrize("method, solve", [("continuous", allocate), ("canonical", allocate_canonical)])
def test_commands_match_the_pure_allocation(method, solve):
    commands, info = update(make(method))
    expected = solve([0.03, -0.01, -0.03], W_DES, COILS, 0.02, 5.8e7, 10.0, 40.0, WEIGHTS)
    np.testing.assert_allclose(commands.reshape(-1), expected.command(4, 10.0))
    assert info[0] == expected.coil and info[1] == pytest.approx(expected.residual)
    assert info[3] > 0  # solve time
    assert np.count_nonzero(commands[:, 0]) == 1


@pytest.mark.parametrize("change", [
    dict(w_des=np.array([np.nan, 0, 0, 0, 0, 0])), dict(state=np.array([np.inf, 0, 0, 0, 0, 0])),
    dict(parameters=(np.nan, 5.8e7)), dict(parameters=(0.0, 5.8e7)), dict(staleness=0.51),
    dict(staleness=np.nan)])
def test_safety_rule_switches_all_coils_off(change):
    commands, info = update(make(), **change)
    np.testing.assert_array_equal(commands, 0)
    assert info[0] == -1


def test_bad_construction():
    with pytest.raises(ValueError, match="method"):
        make("fea")


def test_an_unhealthy_coil_is_never_used_and_the_others_carry_on():
    rng = np.random.default_rng(3)
    allocator = make()
    used = set()
    for _ in range(30):
        state = np.array([rng.uniform(-0.06, 0.06), rng.uniform(-0.06, 0.06), 0, 0, 0, 0])
        w_des = rng.normal(size=6) * np.array([0, 0, 3e-7, 3e-5, 3e-5, 0])
        everyone, _ = update(allocator, w_des, state)
        without_0, info = update(allocator, w_des, state, healthy=[False, True, True, True])
        assert np.all(without_0[0] == 0)
        if info[0] >= 0:
            used.add(int(info[0]))
            # The same answer as solving over the three healthy coils alone.
            result = allocate([state[0], state[1], -0.03], w_des, COILS[1:], 0.02, 5.8e7, 10.0, 40.0, WEIGHTS)
            np.testing.assert_allclose(without_0[1:], result.command(3).reshape(3, 5), atol=1e-12)
        np.testing.assert_array_equal(update(allocator, w_des, state, healthy=[True] * 4)[0], everyone)
    assert used and 0 not in used
    commands, info = update(allocator, healthy=[False] * 4)
    assert info[0] == -1 and np.all(commands == 0)


def test_multi_coil_commands_are_allocate_multis_within_limits_and_band():
    """A request beyond one coil's reach: the Allocator's commands are allocate_multi's (over the healthy
    coils, mapped back), several coils on, none above m_max, frequencies within the band and 1 Hz apart;
    the realised total (the continuous model summed over the coils) is the prediction."""
    allocator = make("multi_coil", freq_bounds_hz=BAND)
    rng = np.random.default_rng(5)
    several = 0
    for healthy in ([True] * 4, [True, False, True, True]):
        for _ in range(6):
            state = np.array([*rng.uniform(-0.05, 0.05, size=2), 0.0, 0, 0, 0])
            w_des = rng.normal(size=6) * np.array([0, 0, 3e-6, 3e-4, 3e-4, 0])
            commands, info = update(allocator, w_des, state, healthy=healthy)
            used = np.flatnonzero(healthy)
            p = [state[0], state[1], -0.03]
            expected = allocate_multi(p, w_des, COILS[used], 0.02, 5.8e7, BAND, 40.0, WEIGHTS)
            np.testing.assert_allclose(commands[used], expected.commands, atol=1e-12)
            assert np.all(commands[~np.asarray(healthy)] == 0)
            active = np.flatnonzero(commands[:, 0] > 0)
            several += len(active) > 1
            assert np.all(commands[:, 0] <= 40.0 * (1 + 1e-12))
            freqs = commands[active, 4]
            assert np.all((freqs >= BAND[0]) & (freqs <= BAND[1]))
            assert len(freqs) < 2 or np.min(np.diff(np.sort(freqs))) >= 1.0 - 1e-9
            total = sum((continuous_wrench(np.array(p) - COILS[i], commands[i, 1:4], commands[i, 0], commands[i, 4],
                                           0.02, 5.8e7) for i in active), np.zeros(6))
            np.testing.assert_allclose(total, expected.wrench, rtol=1e-9, atol=1e-15)
            assert info[0] == used[expected.coil] and info[0] == np.argmax(commands[:, 0])
            assert info[1] == pytest.approx(np.sum(WEIGHTS * (w_des - total) ** 2), rel=1e-9)
    assert several >= 6  # the requests need several coils at once


def test_choose_frequency_is_allocate_over_the_band():
    allocator = make(freq_bounds_hz=BAND, choose_frequency=True)
    commands, info = update(allocator)
    expected = allocate([0.03, -0.01, -0.03], W_DES, COILS, 0.02, 5.8e7, 10.0, 40.0, WEIGHTS, freq_bounds_hz=BAND)
    np.testing.assert_allclose(commands.reshape(-1), expected.command(4))
    on = commands[commands[:, 0] > 0]
    assert len(on) == 1 and BAND[0] <= on[0, 4] <= BAND[1]


def test_hysteresis_keeps_the_last_coil_while_it_fits():
    """Small requests any coil can meet exactly: without hysteresis the chosen coil jumps between steps;
    with it the coil of the first step is kept, and every step still meets its request."""
    rng = np.random.default_rng(11)
    w_list = [rng.normal(size=6) * np.array([0, 0, 3e-8, 3e-6, 3e-6, 0]) for _ in range(40)]
    coils = {}
    for margin in (None, 0.05):
        allocator = make(switch_margin=margin)
        context = allocator.CreateDefaultContext()
        chosen = []
        for w_des in w_list:
            _, info = update(allocator, w_des, context=context)
            context.SetDiscreteState(allocator.EvalUniquePeriodicDiscreteUpdate(context))
            chosen.append(info[0])
            assert info[1] <= 1e-12 * np.sum(WEIGHTS * w_des**2)  # met
        coils[margin] = np.array(chosen)
    switches = {m: np.count_nonzero(np.diff(c)) for m, c in coils.items()}
    assert switches[None] >= 5 and switches[0.05] == 0


def test_infeasible_request_is_scaled_along_its_direction():
    """A request ten times beyond the coils: scaled, the realised wrench is a fraction of the request
    (parallel to it); the least-squares compromise is not."""
    w_des = np.array([0, 0, 2e-6, 2e-3, 1e-3, 0])
    p = np.array([0.03, -0.01, -0.03])
    for scale in (False, True):
        commands, info = update(make(scale_infeasible=scale), w_des)
        i = int(info[0])
        realised = continuous_wrench(p - COILS[i], commands[i, 1:4], commands[i, 0], commands[i, 4], 0.02, 5.8e7)
        rows = WEIGHTS > 0
        alpha = np.sum(WEIGHTS * realised * w_des) / np.sum(WEIGHTS * w_des**2)
        off_direction = np.linalg.norm(np.sqrt(WEIGHTS[rows]) * (realised - alpha * w_des)[rows])
        relative = off_direction / np.linalg.norm(np.sqrt(WEIGHTS[rows]) * alpha * w_des[rows])
        assert 0 < alpha < 0.5
        assert (relative <= 1e-3) == scale
        assert info[1] == pytest.approx(np.sum(WEIGHTS * (w_des - realised) ** 2), rel=1e-9)


@pytest.mark.parametrize("options, match", [
    (dict(method="multi_coil"), "freq_bounds_hz"), (dict(choose_frequency=True), "freq_bounds_hz"),
    (dict(method="canonical", freq_bounds_hz=BAND, choose_frequency=True), "choose_frequency"),
    (dict(freq_bounds_hz=(11.0, 9.0)), "freq_bounds_hz"), (dict(switch_margin=-0.1), "switch_margin")])
def test_bad_options(options, match):
    with pytest.raises(ValueError, match=match):
        make(**options)


def test_a_strength_bound_over_frequency_bounds_the_band_allocators():
    """m_max_at (the coils' voltage limit: falling with f) for the allocators that choose the frequency:
    every active coil within the bound at its frequency, for requests beyond the coils; an m_max_at that
    is not positive over the band is refused."""
    def bound(freqs):
        return 4.94 * 24.0 / np.sqrt(1.5**2 + (2 * np.pi * np.asarray(freqs, dtype=float) * 0.05) ** 2)
    rng = np.random.default_rng(8)
    for options in (dict(method="multi_coil"), dict(choose_frequency=True)):
        allocator = make(**options, freq_bounds_hz=BAND, m_max_at=bound, scale_infeasible=True)
        for _ in range(5):
            state = np.array([*rng.uniform(-0.05, 0.05, size=2), 0.0, 0, 0, 0])
            commands, _ = update(allocator, rng.normal(size=6) * np.array([0, 0, 3e-6, 3e-4, 3e-4, 0]), state)
            on = commands[:, 0] > 0
            assert np.any(on) and np.all(commands[on, 0] <= bound(commands[on, 4]) * (1 + 1e-12))
    with pytest.raises(ValueError, match="m_max_at"):
        make(choose_frequency=True, freq_bounds_hz=BAND, m_max_at=lambda f: np.zeros(np.shape(f)))
