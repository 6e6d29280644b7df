"""Tests of the CoilArray LeafSystem (Drake's pattern: contract, fixed inputs, discrete update, bad input)."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_eddy.physics.coils import Omnimagnet
from drake_eddy.physics.thermal import ThermalModel
from drake_eddy.systems.coil_array import CoilArray, realisable_dipoles

POSITIONS = [[0.1, 0.1, -0.15], [-0.1, 0.1, -0.15], [-0.1, -0.1, -0.15], [0.1, -0.1, -0.15]]


def make(**kwargs):
    return CoilArray([Omnimagnet(p_WC=p) for p in POSITIONS], **kwargs)


def updated(system, command):
    context = system.CreateDefaultContext()
    system.get_input_port().FixValue(context, np.asarray(command, dtype=float).reshape(-1))
    state = system.EvalUniquePeriodicDiscreteUpdate(context)
    return state.get_vector(0).value().reshape(-1, 5), context  # group 0: the realised dipoles


def test_contract():
    system = make()
    assert system.num_input_ports() == 1 and system.num_output_ports() == 2
    assert system.get_input_port().get_name() == "dipole_commands"
    assert system.get_input_port().size() == 20
    assert system.GetOutputPort("dipoles").get_name() == "dipoles"
    assert system.GetOutputPort("dipoles").size() == 20
    assert system.GetOutputPort("health").size() == 12
    assert not system.HasDirectFeedthrough(0, 0) and not system.HasDirectFeedthrough(0, 1)
    context = system.CreateDefaultContext()
    np.testing.assert_array_equal(system.GetOutputPort("dipoles").Eval(context), 0)  # coils start off
    np.testing.assert_array_equal(system.GetOutputPort("health").Eval(context).reshape(4, 3)[:, :2], 1)  # healthy


def test_realises_valid_commands():
    command = np.zeros((4, 5))
    command[1] = [25.0, 0.0, 0.0, 2.0, 10.0]  # unnormalised axis
    command[3] = [90.0, 1.0, 1.0, 0.0, 12.0]  # above m_max
    dipoles, _ = updated(make(), command)
    np.testing.assert_allclose(dipoles[1], [25.0, 0, 0, 1, 10.0])
    np.testing.assert_allclose(dipoles[3], [40.0, 1 / np.sqrt(2), 1 / np.sqrt(2), 0, 12.0])
    np.testing.assert_array_equal(dipoles[[0, 2]], 0)


def test_current_limit_binds():
    coils = [Omnimagnet(p_WC=p, current_limit=2.0) for p in POSITIONS]
    system = CoilArray(coils)
    command = np.tile([40.0, 0.0, 0.0, 1.0, 10.0], (4, 1))
    dipoles, _ = updated(system, command)
    expected = coils[0].max_rotating_dipole_strength([0, 0, 1.0])
    assert expected < 40.0
    np.testing.assert_allclose(dipoles[:, 0], expected)
    np.testing.assert_allclose(dipoles, realisable_dipoles(command, coils, 40.0))


@pytest.mark.parametrize("bad_row", [
    [np.nan, 0, 0, 1, 10], [20, np.nan, 0, 1, 10], [20, 0, 0, 0, 10], [-5, 0, 0, 1, 10],
    [20, 0, 0, 1, -1], [20, 0, 0, 1, np.inf], [20, 0, 0, 1, 500.0]])
def test_invalid_command_switches_that_coil_off(bad_row):
    command = np.tile([20.0, 0.0, 0.0, 1.0, 10.0], (4, 1))
    command[2] = bad_row
    dipoles, _ = updated(make(max_freq_hz=100.0), command)
    np.testing.assert_array_equal(dipoles[2], 0)
    np.testing.assert_allclose(dipoles[[0, 1, 3], 0], 20.0)


def test_zero_order_hold_at_the_coil_period():
    system = make(period=0.01)
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    port = system.get_input_port()
    port.FixValue(context, np.tile([10.0, 0, 0, 1, 10.0], 4))
    simulator.AdvanceTo(0.005)  # the update at t = 0 has latched the first command
    np.testing.assert_allclose(system.GetOutputPort("dipoles").Eval(context)[0], 10.0)
    port.FixValue(context, np.tile([30.0, 0, 0, 1, 10.0], 4))
    simulator.AdvanceTo(0.009)
    np.testing.assert_allclose(system.GetOutputPort("dipoles").Eval(context)[0], 10.0)  # held
    simulator.AdvanceTo(0.011)
    np.testing.assert_allclose(system.GetOutputPort("dipoles").Eval(context)[0], 30.0)


def test_first_order_current_lag():
    tau, period, f = 1e-3, 2.5e-4, 10.0
    system = make(period=period, current_lag_time_constant=tau)
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    system.get_input_port().FixValue(context, np.tile([40.0, 0, 0, 1, f], 4))
    attenuation = 1 / np.sqrt(1 + (2 * np.pi * f * tau) ** 2)
    for k in (1, 4, 40):
        simulator.AdvanceTo((k - 0.5) * period)  # k updates, at t = 0, ..., (k - 1) period
        m = system.GetOutputPort("dipoles").Eval(context)[0]
        assert m == pytest.approx(40.0 * attenuation * (1 - np.exp(-k * period / tau)), rel=1e-9)
    # Switched off, the strength decays about the old axis (never a strength without an axis).
    system.get_input_port().FixValue(context, np.zeros(20))
    simulator.AdvanceTo(40.5 * period)
    row = system.GetOutputPort("dipoles").Eval(context)[:5]
    assert 0 < row[0] < 40.0 * attenuation
    np.testing.assert_allclose(row[1:], [0, 0, 1, f])


@pytest.mark.parametrize("kwargs, name", [
    (dict(m_max=0.0), "m_max"), (dict(period=-1.0), "period"), (dict(current_lag_time_constant=np.nan), "current_lag"),
    (dict(max_freq_hz=0.0), "max_freq_hz")])
def test_bad_construction(kwargs, name):
    with pytest.raises(ValueError, match=name):
        make(**kwargs)


def test_wrong_command_size_is_an_error():
    system = make()
    context = system.CreateDefaultContext()
    with pytest.raises(RuntimeError, match="size=20"):
        system.get_input_port().FixValue(context, np.zeros(7))


FAST = ThermalModel(winding_resistance_ohm=1.5, thermal_resistance_k_per_w=0.4, thermal_capacitance_j_per_k=5.0,
                    ambient_c=25.0, warning_c=70.0, limit_c=90.0, recovery_c=60.0)


def run(system, command, seconds, period):
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    system.get_input_port().FixValue(context, np.asarray(command, dtype=float).reshape(-1))
    samples = []
    for t in (np.arange(int(round(seconds / period))) + 0.5) * period:  # between updates: no tie at an update
        simulator.AdvanceTo(t)
        samples.append((t, system.GetOutputPort("dipoles").Eval(context).copy(),
                        system.GetOutputPort("health").Eval(context).copy()))
    return samples


def test_windings_heat_to_the_thermal_models_steady_state():
    """The same model as the coil driver's, fed with the rotating dipole's mean-square currents."""
    system = make(thermal=FAST, period=0.05)
    command = np.zeros((4, 5))
    command[0] = [40.0, 0.0, 0.0, 1.0, 10.0]  # about z: two windings at 8.1 A amplitude
    t, dipoles, health = run(system, command, 12.0, 0.05)[-1]
    steady = 25.0 + 1.5 * (40.0 / 4.94) ** 2 / 2 * 0.4
    assert health[2] == pytest.approx(steady, abs=0.05) and health[0] == 1.0 and health[1] == 1.0
    assert dipoles[0] == 40.0


def test_a_hot_coil_derates_and_an_overheated_one_is_off_until_it_cools():
    system = make(thermal=FAST, period=0.05, m_max=80.0)
    command = np.zeros((4, 5))
    command[0] = [80.0, 0.0, 0.0, 1.0, 10.0]  # clamped to the current limit: 74 A m^2, 169 W per winding
    samples = run(system, command, 15.0, 0.05)
    temperatures = np.array([h[2] for _, _, h in samples])
    derating = np.array([h[1] for _, _, h in samples])
    strength = np.array([d[0] for _, d, _ in samples])
    assert temperatures.max() < 90.0 and derating.min() < 0.9  # derated below the limit: never tripped
    np.testing.assert_allclose(strength, 74.1 * derating, rtol=1e-9)  # the whole current vector scaled
    context = system.CreateDefaultContext()
    system.get_input_port().FixValue(context, command.reshape(-1))
    thermal = context.get_mutable_discrete_state(1)
    thermal.SetFromVector(np.concatenate([np.full(12, 95.0), np.zeros(4)]))  # overheated windings
    simulator = Simulator(system, context)
    healthy, strengths = [], []
    for t in np.arange(0.05, 4.0, 0.05):
        simulator.AdvanceTo(t)
        healthy.append(system.GetOutputPort("health").Eval(context)[0])
        strengths.append(system.GetOutputPort("dipoles").Eval(context)[0])
    off = np.flatnonzero(np.array(healthy) == 0)
    assert len(off) > 10 and all(strengths[k + 1] == 0 for k in off[:-1])  # off while over temperature
    assert healthy[-1] == 1.0  # back once cooled to the recovery temperature


def test_an_injected_coil_failure_switches_that_coil_off_for_its_window():
    system = make(period=0.05, failures=[(2, 1.0, 0.5)])
    command = np.zeros((4, 5))
    command[2] = [30.0, 0.0, 0.0, 1.0, 10.0]
    samples = run(system, command, 2.0, 0.05)
    for t, dipoles, health in samples:
        update = round(t / 0.05 - 0.5) * 0.05  # the outputs at t hold the last update, at or before t
        failed = 1.0 - 1e-9 <= update < 1.5 - 1e-9  # the updates within [1.0, 1.5) see the coil failed
        assert (dipoles[10] == 0) == failed and (health[6] == 0) == failed, t
    with pytest.raises(ValueError, match="coil failure"):
        make(failures=[(7, 0.0, 1.0)])


# --- realism (issue 13): the windings' voltage limit and the current noise -----------------------------

def test_voltage_limit_lowers_the_realised_strength_with_frequency():
    """24 V against 1.5 Ohm and 50 mH: M(f) = 4.94 V / sqrt(R^2 + (2 pi f L)^2), capped by m_max and the
    15 A limit: 40 (m_max) at 2 Hz, 34.06 at 10 Hz, 18.35 at 20 Hz, 12.42 at 30 Hz (hand numbers)."""
    coils = [Omnimagnet(p_WC=p, resistance_ohm=1.5, inductance_h=0.05, voltage_limit=24.0) for p in POSITIONS]
    system = CoilArray(coils, m_max=40.0)
    freqs = [2.0, 10.0, 20.0, 30.0]
    command = np.array([[40.0, 0.0, 0.0, 1.0, f] for f in freqs])
    dipoles, _ = updated(system, command)
    closed = [min(40.0, 4.94 * min(15.0, 24.0 / np.hypot(1.5, 2 * np.pi * f * 0.05))) for f in freqs]
    np.testing.assert_allclose(dipoles[:, 0], closed, rtol=1e-12)
    np.testing.assert_allclose(dipoles[:, 0], [40.0, 34.056, 18.354, 12.423], atol=1e-3)
    np.testing.assert_array_equal(dipoles[:, 4], freqs)  # the frequency is kept, the strength falls


def test_current_noise_has_the_stated_spread_and_is_seeded():
    """sigma = 0.05 A on a winding of 4.94 A m^2/A (axis z: each winding carries M / a): the strength
    errors over 400 updates have the standard deviation 4.94 x 0.05 = 0.247 A m^2 and mean 0; the same
    seed repeats them, another seed does not."""
    def strengths(seed):
        system = make(period=0.05, current_noise_a=0.05, seed=seed)
        context = system.CreateDefaultContext()
        system.get_input_port().FixValue(context, np.tile([20.0, 0.0, 0.0, 1.0, 10.0], 4))
        values = []
        for k in range(100):
            context.SetTime(0.05 * k)
            state = system.EvalUniquePeriodicDiscreteUpdate(context).get_vector(0).value()
            values.append(state.reshape(4, 5)[:, 0].copy())
        return np.array(values).ravel()

    errors = strengths(3) - 20.0
    assert np.std(errors) == pytest.approx(4.94 * 0.05, rel=0.1)  # 400 samples: 3.5% standard error
    assert abs(np.mean(errors)) < 3 * 4.94 * 0.05 / np.sqrt(len(errors))
    np.testing.assert_array_equal(strengths(3), strengths(3))
    assert not np.array_equal(strengths(3), strengths(4))
    np.testing.assert_array_equal(updated(make(current_noise_a=0.0), np.tile([20.0, 0, 0, 1, 10.0], 4))[0][:, 0], 20.0)
    with pytest.raises(ValueError, match="current_noise_a"):
        make(current_noise_a=-0.1)
