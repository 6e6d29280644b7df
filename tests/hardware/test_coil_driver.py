"""The coil driver's safety, one pass at a time: validation, the rotating field's phase, the watchdog,
heat, read-back and amplifier faults, shutdown; and the LCM messages."""

import filecmp
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from drake_eddy.hardware.coil_driver import CoilDriver, DryRunBackend, EmulatedBackend
from drake_eddy.hardware.messages import command_message, command_rows, detection_measurement, detection_message
from drake_eddy.lcmtypes import coil_command_t, coil_status_t
from drake_eddy.physics.coils import Omnimagnet
from drake_eddy.physics.thermal import ThermalModel

ROOT = Path(__file__).resolve().parents[2]
POSITIONS = [[0.1, 0.1, -0.15], [-0.1, 0.1, -0.15], [-0.1, -0.1, -0.15], [0.1, -0.1, -0.15]]
# A fast thermal model (time constant 2 s) so that heat tests take simulated seconds, not minutes.
FAST = ThermalModel(winding_resistance_ohm=1.5, thermal_resistance_k_per_w=0.4, thermal_capacitance_j_per_k=5.0,
                    ambient_c=25.0, warning_c=70.0, limit_c=90.0, recovery_c=60.0)


def make_driver(backend=None, **kwargs):
    backend = backend or EmulatedBackend(4)
    backend.enable()
    return CoilDriver([Omnimagnet(p_WC=p) for p in POSITIONS], backend, m_max=40.0, max_freq_hz=30.0,
                      **kwargs), backend


def good_command(t=0.0, sequence=1, strength=30.0, axis=(0.0, 0.6, 0.8), freq=10.0, coil=1, rig_id="drake-eddy-rig"):
    commands = np.zeros((4, 5))
    commands[coil] = [strength, *axis, freq]
    return command_message(commands.reshape(-1), t, sequence, validity_s=0.2, rig_id=rig_id)


def dipole_history(backend, coil=1):
    """The dipole m [A m^2] the backend's currents produce, every pass."""
    magnet = Omnimagnet(p_WC=POSITIONS[coil])
    return np.array([magnet.dipole_for_currents(h[coil]) for h in backend.history])


def test_generated_python_matches_the_lcm_definitions(tmp_path):
    lcm_gen = Path(sys.executable).parent / "lcm-gen"
    definitions = sorted(map(str, (ROOT / "hardware/lcmtypes").glob("*.lcm")))
    subprocess.run([str(lcm_gen), "-p", "--ppath", str(tmp_path), *definitions],
                   check=True)
    generated = tmp_path / "lcmtypes"
    committed = ROOT / "drake_eddy/lcmtypes"
    names = sorted(p.name for p in generated.glob("*.py"))
    assert names == sorted(p.name for p in committed.glob("*.py"))
    for name in names:
        assert filecmp.cmp(generated / name, committed / name, shallow=False), name


def test_message_round_trips():
    msg = coil_command_t.decode(good_command(1.5, 7).encode())
    assert msg.sequence == 7 and msg.utime == 1_500_000 and msg.rig_id == "drake-eddy-rig"
    np.testing.assert_allclose(command_rows(msg)[1], [30.0, 0.0, 0.6, 0.8, 10.0])
    measurement = np.array([1.0, 2.25, 0.01, -0.02, 0.0105, 1.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(detection_measurement(detection_message(measurement, 2.3)), measurement)
    driver, _ = make_driver()
    status = coil_status_t.decode(driver.status(0.0).encode())
    assert status.num_coils == 4 and status.rig_id == "drake-eddy-rig" and all(status.healthy)


def test_accepted_command_drives_the_rotating_currents():
    driver, backend = make_driver()
    assert driver.handle_command(good_command(), now=0.0) == (True, "")
    driver.tick(0.0)
    driver.tick(0.025)  # a quarter period at 10 Hz
    m = dipole_history(backend)
    assert np.linalg.norm(m[-1]) == pytest.approx(30.0)
    assert m[-1] @ np.array([0.0, 0.6, 0.8]) == pytest.approx(0.0, abs=1e-9)  # rotating about the axis
    assert np.degrees(np.arccos(m[0] @ m[-1] / 900.0)) == pytest.approx(90.0)  # a quarter turn, right-handed
    assert np.cross(m[0], m[-1]) @ np.array([0.0, 0.6, 0.8]) > 0
    np.testing.assert_array_equal(backend.currents[[0, 2, 3]], 0)


@pytest.mark.parametrize("change, reason", [
    (lambda m: setattr(m, "strength", [np.nan, 30.0, 0.0, 0.0]), "non-finite"),
    (lambda m: setattr(m, "strength", [0.0, 41.0, 0.0, 0.0]), "strength"),
    (lambda m: setattr(m, "strength", [0.0, -1.0, 0.0, 0.0]), "strength"),
    (lambda m: setattr(m, "axis_z", [0.0, 0.9, 0.0, 0.0]), "axis"),
    (lambda m: setattr(m, "freq_hz", [0.0, 50.0, 0.0, 0.0]), "frequency"),
    (lambda m: setattr(m, "validity_us", 5_000_000), "validity"),
    (lambda m: setattr(m, "rig_id", "the-other-rig"), "not this rig"),
    (lambda m: (setattr(m, "num_coils", 5), setattr(m, "strength", [0.0] * 5), setattr(m, "axis_x", [0.0] * 5),
                setattr(m, "axis_y", [0.0] * 5), setattr(m, "axis_z", [0.0] * 5), setattr(m, "freq_hz", [0.0] * 5)),
     "num_coils"),
])
def test_invalid_messages_are_rejected_counted_and_never_reach_the_backend(change, reason):
    driver, backend = make_driver()
    msg = good_command()
    change(msg)
    accepted, why = driver.handle_command(msg, now=0.0)
    assert not accepted and reason in why
    driver.tick(0.01)
    np.testing.assert_array_equal(backend.currents, 0)
    status = driver.status(0.01)
    assert status.rejected_count == 1 and reason in status.last_rejection


def test_stale_and_repeated_commands_are_rejected():
    driver, _ = make_driver()
    assert driver.handle_command(good_command(t=10.0, sequence=1), now=100.0)[0]  # any clock offset
    assert driver.handle_command(good_command(t=10.1, sequence=1), now=100.1) == (False, "sequence not increasing")
    accepted, why = driver.handle_command(good_command(t=10.2, sequence=2), now=100.6)  # 0.4 s late
    assert not accepted and "stale" in why


def test_watchdog_zeroes_the_coils_within_the_validity_window_after_receipt():
    driver, backend = make_driver()
    driver.handle_command(good_command(t=-500.0), now=0.0)  # the sender's clock is irrelevant
    driver.tick(0.19)
    assert np.any(backend.currents != 0)
    driver.tick(0.2001)  # validity 0.2 s after receipt, no newer command
    np.testing.assert_array_equal(backend.currents, 0)
    assert driver.status(0.2001).watchdog_tripped


def test_the_rotation_keeps_turning_across_commands():
    """Commands every 50 ms used to restart the rotation (a 176 deg jump back at each one): now the
    dipole turns 2 pi f dt every pass, whatever the commands, at 10 Hz and after a change to 12 Hz."""
    driver, backend = make_driver()
    dt, sequence = 1e-3, 0
    for k in range(600):
        t = k * dt
        if k % 50 == 0:
            sequence += 1
            driver.handle_command(good_command(t=t, sequence=sequence, freq=10.0 if t < 0.3 else 12.0), now=t)
        driver.tick(t)
    m = dipole_history(backend)
    step = np.degrees(np.arccos(np.clip(np.sum(m[1:] * m[:-1], axis=1) / 900.0, -1, 1)))
    expected = np.where(np.arange(1, 600) * dt <= 0.3, 360 * 10 * dt, 360 * 12 * dt)
    print(f"\nlargest dipole turn between passes: {step.max():.2f} deg (10 Hz: 3.60 deg, 12 Hz: 4.32 deg)")
    np.testing.assert_allclose(step, expected, atol=1e-6)


def test_an_axis_change_turns_the_rotation_plane_without_a_jump():
    driver, backend = make_driver()
    driver.handle_command(good_command(t=0.0, sequence=1, axis=(0.0, 0.0, 1.0)), now=0.0)
    for k in range(40):
        driver.tick(k * 1e-3)
    before = dipole_history(backend)[-1]
    new_axis = np.array([1.0, 0.0, 1.0]) / np.sqrt(2)
    driver.handle_command(good_command(t=0.04, sequence=2, axis=new_axis), now=0.04)
    driver.tick(0.04)
    after = dipole_history(backend)[-1]
    assert after @ new_axis == pytest.approx(0.0, abs=1e-9)  # in the new plane
    # The dipole turned one more pass (3.6 deg about the old axis) and was then projected into the new
    # plane: the closest direction in it to where the dipole was.
    turn = np.radians(3.6)
    turned = np.array([[np.cos(turn), -np.sin(turn), 0], [np.sin(turn), np.cos(turn), 0], [0, 0, 1]]) @ before
    projected = turned - (turned @ new_axis) * new_axis
    np.testing.assert_allclose(after, 30.0 * projected / np.linalg.norm(projected), atol=1e-9)
    assert np.degrees(np.arccos(after @ before / 900.0)) < 40.0  # (the axes are 45 deg apart)


def test_shutdown_inhibits_first_and_zeroes():
    driver, backend = make_driver()
    driver.handle_command(good_command(), now=0.0)
    driver.tick(0.05)
    driver.shutdown()
    np.testing.assert_array_equal(backend.currents, 0)
    assert not backend.enabled
    driver.tick(0.06)
    np.testing.assert_array_equal(backend.currents, 0)


class FailingBackend(EmulatedBackend):
    """An amplifier that raises on set_currents after ``fail_after`` calls, and optionally on inhibit."""

    def __init__(self, fail_after, inhibit_fails=False):
        super().__init__(4)
        self.calls, self.fail_after, self.inhibit_fails, self.inhibited = 0, fail_after, inhibit_fails, 0

    def set_currents(self, currents):
        self.calls += 1
        if self.calls > self.fail_after:
            raise OSError("amplifier bus error")
        super().set_currents(currents)

    def inhibit(self):
        self.inhibited += 1
        if self.inhibit_fails:
            raise OSError("inhibit line stuck")
        super().inhibit()


def test_a_raising_backend_is_inhibited_reported_and_shutdown_still_inhibits():
    """Before: set_currents raising made shutdown() raise before inhibit(), and the amplifiers stayed
    enabled at the last current."""
    backend = FailingBackend(fail_after=10)
    driver, _ = make_driver(backend)
    driver.handle_command(good_command(), now=0.0)
    for k in range(20):
        driver.tick(k * 1e-3)  # never raises
    assert not backend.enabled and backend.inhibited == 1
    status = driver.status(0.02)
    assert not status.enabled and not any(status.healthy) and "amplifier bus error" in status.fault[0]
    driver.shutdown()  # set_currents raises again: inhibit has been called first, and again here
    assert backend.inhibited == 2 and not backend.enabled


def test_shutdown_zeroes_even_when_inhibit_raises():
    backend = FailingBackend(fail_after=10**9, inhibit_fails=True)
    driver, _ = make_driver(backend)
    driver.handle_command(good_command(), now=0.0)
    driver.tick(0.01)
    assert np.any(backend.currents != 0)
    driver.shutdown()
    np.testing.assert_array_equal(backend.history[-1], 0)


def test_dry_run_never_drives():
    backend = DryRunBackend(4)
    driver = CoilDriver([Omnimagnet(p_WC=p) for p in POSITIONS], backend)
    backend.enable()
    driver.handle_command(good_command(), now=0.0)
    driver.tick(0.05)
    np.testing.assert_array_equal(backend.read_currents(), 0)


def run_duty_cycle(driver, strength, seconds, dt=0.01, start=0.0, sequence=1):
    """Commands ``strength`` on coil 1 about z every 50 ms for ``seconds``; returns the next sequence."""
    t = start
    steps = int(round(seconds / dt))
    for k in range(steps):
        t = start + k * dt
        if k % 5 == 0:
            driver.handle_command(good_command(t=t, sequence=sequence, strength=strength, axis=(0, 0, 1)), now=t)
            sequence += 1
        driver.tick(t)
    return sequence, t


def test_heat_derates_then_trips_then_recovers_with_hysteresis():
    """An hour at full strength used to pass without a word. Here the windings' model has a 2 s time
    constant so that the test takes simulated seconds; the driver ticks every 2 ms (50 samples of each
    10 Hz rotation)."""
    driver, backend = make_driver(thermal=FAST)
    dt = 2e-3
    sequence, t = run_duty_cycle(driver, 40.0, 10.0, dt=dt)  # 5 time constants
    hottest = driver.temperatures[1].max()
    expected = 25.0 + 1.5 * (40.0 / 4.94) ** 2 / 2 * 0.4  # 5.7 A rms in two windings: 49 W, 19.7 K above ambient
    print(f"\n40 A m^2 for 5 time constants: hottest winding {hottest:.2f} deg C, steady state {expected:.2f}")
    assert hottest == pytest.approx(expected, abs=0.5) and driver.derating[1] == 1.0
    # Full current (a rig whose m_max allows it): 10.6 A rms, 169 W, would settle 67 K above ambient.
    full = driver.coils[1].max_rotating_dipole_strength([0, 0, 1])
    driver.gate.m_max = full
    derating = []
    for _ in range(30):
        sequence, t = run_duty_cycle(driver, full, 0.2, dt=dt, start=t + dt, sequence=sequence)
        derating.append(driver.derating[1])
    assert min(derating) < 0.9  # derated above 70 deg C ...
    assert 70.0 < driver.temperatures[1].max() < 90.0 and not driver.over_temperature[1]  # ... and never tripped
    status = driver.status(t)
    assert status.derating[1] < 1.0 and status.healthy[1] and status.strength[1] < full
    # Hotter than the limit (say, a blocked fan): off, until the hottest winding is down to 60 deg C.
    driver.temperatures[1] = 91.0
    history = []
    for k in range(int(4.0 / dt)):
        t += dt
        if k % 25 == 0:
            driver.handle_command(good_command(t=t, sequence=sequence, strength=full, axis=(0, 0, 1)), now=t)
            sequence += 1
        driver.tick(t)
        history.append((driver.temperatures[1].max(), bool(driver.over_temperature[1]), driver.rows[1, 0]))
    off = [h for h in history if h[1]]
    assert off and all(strength == 0 for _, _, strength in off[1:])  # off from the pass after the trip
    assert "over temperature" in driver.status(t).fault[1] or not history[-1][1]
    recovered = [i for i in range(1, len(history)) if history[i - 1][1] and not history[i][1]]
    assert recovered and history[recovered[0]][0] <= 60.0 + 0.05  # back at the recovery temperature
    assert min(h[0] for h in off) > 60.0 - 0.05  # not before


class ReadbackBackend(EmulatedBackend):
    """Reads back ``scale`` x the set currents on coil 1 (an open winding: 0), or a fixed value."""

    def __init__(self, scale=1.0, fixed=None):
        super().__init__(4)
        self.scale, self.fixed = scale, fixed

    def read_currents(self):
        currents = self.currents.copy()
        currents[1] *= self.scale
        if self.fixed is not None:
            currents[1, 0] = self.fixed
        return currents


def test_readback_above_the_limit_trips_at_once():
    """Before: 18.2 A read back against a 15 A limit tripped nothing."""
    driver, backend = make_driver(ReadbackBackend(fixed=18.2))
    driver.handle_command(good_command(), now=0.0)
    driver.tick(0.0)
    status = driver.status(0.0)
    assert not status.healthy[1] and "18.20 A above the 15 A limit" in status.fault[1]
    driver.tick(0.001)
    assert np.all(backend.currents[1] == 0) and status.healthy[0]


def test_readback_mismatch_trips_after_a_few_milliseconds():
    driver, backend = make_driver(ReadbackBackend(scale=0.0))  # an open winding
    driver.handle_command(good_command(axis=(0, 0, 1)), now=0.0)
    trips = []
    for k in range(12):
        driver.tick(k * 1e-3)
        trips.append(bool(driver.faults[1]))
    first = trips.index(True)
    assert 4 <= first <= 7  # 5 ms of disagreement (from the first pass with a commanded current)
    assert "open winding" in driver.status(0.012).fault[1]
    np.testing.assert_array_equal(backend.currents[1], 0)


class ChannelFaultBackend(EmulatedBackend):
    def coil_faults(self):
        return ["", "", "over-current latch", ""]


def test_an_amplifier_channel_fault_switches_that_coil_off_only():
    driver, backend = make_driver(ChannelFaultBackend(4))
    commands = np.zeros((4, 5))
    commands[1] = [30.0, 0, 0, 1, 10.0]
    commands[2] = [30.0, 0, 0, 1, 11.0]
    driver.handle_command(command_message(commands.reshape(-1), 0.0, 1, 0.2), now=0.0)
    driver.tick(0.0)
    driver.tick(0.001)
    status = driver.status(0.001)
    assert status.healthy == [True, True, False, True] and "over-current latch" in status.fault[2]
    assert status.strength[2] == 0 and status.strength[1] == 30.0
    assert np.any(backend.currents[1] != 0) and np.all(backend.currents[2] == 0)


def test_the_voltage_limit_caps_the_strength_at_the_commands_frequency():
    """Windings of 1.5 Ohm and 50 mH on 24 V: at 30 Hz a coil carries 24 / 9.54 = 2.51 A, so a 30 A m^2
    command is realised at 4.94 x 2.51 = 12.4 A m^2 (a rotating dipole of constant strength, saturation
    reported); at 2 Hz the full 30 A m^2."""
    coils = [Omnimagnet(p_WC=p, resistance_ohm=1.5, inductance_h=0.05, voltage_limit=24.0) for p in POSITIONS]
    for freq, expected in ((30.0, 4.94 * 24.0 / np.hypot(1.5, 2 * np.pi * 30.0 * 0.05)), (2.0, 30.0)):
        backend = EmulatedBackend(4)
        backend.enable()
        driver = CoilDriver(coils, backend, m_max=40.0, max_freq_hz=30.0)
        assert driver.handle_command(good_command(freq=freq, axis=(0.0, 0.0, 1.0)), now=0.0)[0]
        for k in range(8):
            driver.tick(0.02 * k)  # within the command's 0.2 s validity
        strengths = np.linalg.norm(dipole_history(backend), axis=1)[1:]
        np.testing.assert_allclose(strengths, expected, rtol=1e-9)
        assert driver.saturated[1] == (freq == 30.0)
