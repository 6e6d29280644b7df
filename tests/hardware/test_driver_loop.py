"""The coil driver's LCM loop (memq://, in one process): the watchdog measured, the start-up guard,
every exit path inhibiting and zeroing, hostile and foreign packets, a flood of invalid commands, a
network that fails, a controller restarted mid-run."""

import logging
import os
import signal
import time

import lcm
import numpy as np
import pytest

from drake_eddy.hardware.coil_driver import CoilDriver, CommandsAlreadyStreaming, EmulatedBackend, run_coil_driver
from drake_eddy.hardware.messages import command_message
from drake_eddy.lcmtypes import coil_status_t, marker_detection_t
from drake_eddy.physics.coils import Omnimagnet

POSITIONS = [[0.1, 0.1, -0.15], [-0.1, 0.1, -0.15], [-0.1, -0.1, -0.15], [0.1, -0.1, -0.15]]


def make_driver(backend=None):
    backend = backend or EmulatedBackend(4)
    return CoilDriver([Omnimagnet(p_WC=p) for p in POSITIONS], backend, m_max=40.0, max_freq_hz=30.0), backend


def good_command(t, sequence, source_id=1, strength=30.0):
    commands = np.zeros((4, 5))
    commands[1] = [strength, 0.0, 0.6, 0.8, 10.0]
    return command_message(commands.reshape(-1), t, sequence, validity_s=0.2, source_id=source_id)


class Controller:
    """Publishes a good command every ``period`` s from ``start`` s after the loop starts, for ``count``
    commands (session ``source_id``); a hook for the loop's on_loop."""

    def __init__(self, channel, period=0.02, start=0.1, count=10, source_id=1, clock_offset=0.0):
        self.channel, self.period, self.start, self.count = channel, period, start, count
        self.source_id, self.clock_offset = source_id, clock_offset
        self.sent, self.last, self.t0 = 0, None, None

    def __call__(self, now):
        self.t0 = self.t0 if self.t0 is not None else now
        due = self.last is None or now - self.last >= self.period
        if now - self.t0 >= self.start and self.sent < self.count and due:
            self.sent += 1
            self.last = now
            message = good_command(now + self.clock_offset, self.sent, self.source_id)
            self.channel.publish("COIL_COMMAND", message.encode())


def statuses_of(channel):
    out = []
    channel.subscribe("COIL_STATUS", lambda _, data: out.append((time.monotonic(), coil_status_t.decode(data))))
    return out


def deliver(channel):
    """Dispatches what is still queued on a memq channel (the driver's last status, after its loop)."""
    while channel.handle_timeout(0) > 0:
        pass


def test_driver_loop_watchdog_measured_and_startup_guard():
    channel = lcm.LCM("memq://")
    statuses = statuses_of(channel)
    driver, backend = make_driver()
    controller = Controller(channel, start=0.15, clock_offset=-1000.0)  # the controller's clock: 1000 s behind
    run_coil_driver(driver, lcm=channel, duration_s=0.9, listen_before_start_s=0.05, rate_hz=500.0,
                    on_loop=controller)
    deliver(channel)
    on = [t for t, s in statuses if s.strength[1] > 0]
    zero_after = [t for t, s in statuses if s.strength[1] == 0 and on and t > on[-1]]
    assert on and zero_after and controller.sent == 10 and driver.rejected_count == 0
    delay = zero_after[0] - controller.last
    print(f"\nwatchdog: coils reported at zero {delay:.3f} s after the last command (validity 0.2 s)")
    assert delay < 0.2 + 0.1  # the validity window, plus a status period (20 ms) and scheduling slack
    assert any(s.watchdog_tripped for _, s in statuses)
    np.testing.assert_array_equal(backend.currents, 0)  # exit zeroed ...
    assert not backend.enabled  # ... and inhibited
    last = statuses[-1][1]
    assert not last.enabled and all(v == 0 for v in last.strength)  # a last status says so
    # Start-up guard: commands already streaming -> refuse to start; the amplifiers are never enabled.
    driver2, backend2 = make_driver()
    streaming = Controller(channel, period=0.0, start=0.0, count=10**6, source_id=2)
    with pytest.raises(CommandsAlreadyStreaming):
        run_coil_driver(driver2, lcm=channel, duration_s=0.5, listen_before_start_s=0.1, on_loop=streaming)
    assert not backend2.enabled and not np.any(backend2.history)


@pytest.mark.parametrize("stop_signal", [signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT, signal.SIGINT])
def test_every_stop_signal_inhibits_and_zeroes(stop_signal):
    """SIGHUP (a closed terminal or SSH session) used to kill the driver without zeroing."""
    channel = lcm.LCM("memq://")
    statuses = statuses_of(channel)
    driver, backend = make_driver()
    controller = Controller(channel, period=0.005, start=0.06, count=30)

    def loop(now):
        controller(now)
        if controller.sent == 30:
            controller.sent += 1
            os.kill(os.getpid(), stop_signal)  # the lab's "stop" while the coils are driven

    previous = signal.getsignal(stop_signal)
    started = time.monotonic()
    run_coil_driver(driver, lcm=channel, duration_s=5.0, listen_before_start_s=0.02, on_loop=loop)
    deliver(channel)
    assert time.monotonic() - started < 4.0  # the signal ended the loop, not the duration
    assert any(np.any(h != 0) for h in backend.history)  # the coils were driven ...
    np.testing.assert_array_equal(backend.currents, 0)  # ... and are zero and inhibited now
    assert not backend.enabled and not statuses[-1][1].enabled
    assert signal.getsignal(stop_signal) == previous  # the previous handler is restored


def test_a_signal_during_startup_listening_exits_cleanly_without_enabling():
    """Ctrl-C during the start-up listening used to give a traceback."""
    channel = lcm.LCM("memq://")
    driver, backend = make_driver()
    fired = []

    def interrupt(now):
        if not fired:
            fired.append(now)
            os.kill(os.getpid(), signal.SIGINT)

    run_coil_driver(driver, lcm=channel, duration_s=1.0, listen_before_start_s=2.0, on_loop=interrupt)
    assert fired and not backend.enabled and not np.any(backend.history)


class BusErrorBackend(EmulatedBackend):
    def __init__(self):
        super().__init__(4)
        self.calls = 0

    def set_currents(self, currents):
        self.calls += 1
        if self.calls > 50:
            raise OSError("amplifier bus error")
        super().set_currents(currents)


def test_a_raising_backend_mid_run_leaves_the_driver_running_inhibited():
    channel = lcm.LCM("memq://")
    statuses = statuses_of(channel)
    driver, backend = make_driver(BusErrorBackend())
    run_coil_driver(driver, lcm=channel, duration_s=1.0, listen_before_start_s=0.02,
                    on_loop=Controller(channel, period=0.01, start=0.05, count=30))
    assert not backend.enabled
    reported = [s for _, s in statuses if not s.enabled and "amplifier bus error" in s.fault[1]]
    assert len(reported) >= 5  # it kept publishing its status after the fault


def test_hostile_and_foreign_packets_are_counted_and_the_valid_commands_obeyed():
    """One malformed packet used to kill the driver with a decode error."""
    channel = lcm.LCM("memq://")
    driver, backend = make_driver()
    rng = np.random.default_rng(5)
    good = good_command(0.0, 1).encode()
    foreign = marker_detection_t().encode()  # another LCM type on the channel
    hostile = ([rng.bytes(int(n)) for n in rng.integers(0, 300, 400)]  # random bytes
               + [good[:int(n)] for n in rng.integers(0, len(good) - 1, 400)]  # truncated commands
               + [foreign] * 200)
    controller = Controller(channel, period=0.02, start=0.05, count=20)
    sent = {"bad": 0}

    def loop(now):
        controller(now)
        for _ in range(6):
            if sent["bad"] < len(hostile):
                channel.publish("COIL_COMMAND", hostile[sent["bad"]])
                sent["bad"] += 1

    run_coil_driver(driver, lcm=channel, duration_s=0.6, listen_before_start_s=0.01, on_loop=loop)
    assert sent["bad"] == 1000
    print(f"\n1000 hostile packets: {driver.decode_errors} counted as undecodable, "
          f"{driver.gate.accepted_count} of {controller.sent} good commands obeyed")
    assert driver.decode_errors == 1000 and driver.gate.accepted_count == controller.sent == 20
    assert any(np.any(h != 0) for h in backend.history)


def test_a_flood_of_invalid_commands_does_not_shut_out_the_controller(caplog):
    """Under a 10 kHz flood of invalid commands, 4 of a good 20 Hz controller's 160 commands used to get
    through, and the driver wrote 731 KB of warnings in 8 s."""
    channel = lcm.LCM("memq://")
    driver, _ = make_driver()
    invalid = good_command(0.0, 1, source_id=1)
    invalid.strength = [0.0, 99.0, 0.0, 0.0]  # above m_max
    invalid = invalid.encode()
    controller = Controller(channel, period=0.05, start=0.05, count=40)
    flood = {"sent": 0, "t0": None}

    def loop(now):
        controller(now)
        flood["t0"] = flood["t0"] or now
        target = int((now - flood["t0"]) * 10_000)  # 10 kHz
        while flood["sent"] < target:
            channel.publish("COIL_COMMAND", invalid)
            flood["sent"] += 1

    # 40 commands 50 ms apart end at 2.0 s; the 0.6 s beyond leave room for a loaded machine's late loops
    with caplog.at_level(logging.WARNING, logger="drake_eddy.coil_driver"):
        run_coil_driver(driver, lcm=channel, duration_s=2.6, listen_before_start_s=0.01, on_loop=loop)
    logged = sum(len(r.getMessage()) for r in caplog.records)
    print(f"\nflood: {flood['sent']} invalid commands in 2.6 s; {driver.gate.accepted_count} of {controller.sent} "
          f"good ones obeyed; {driver.rejected_count} rejected; {logged} bytes of log")
    assert flood["sent"] > 5_000 and controller.sent == 40  # 10 kHz asked; a loaded machine makes fewer
    assert driver.gate.accepted_count == 40
    assert logged < 5_000  # rate-limited: about one line a second


class DroppingLcm:
    """An lcm.LCM whose publish raises for the ``drop`` window of its uses (a 2 s network drop)."""

    def __init__(self, drop=(0.2, 0.5)):
        self._lcm, self._drop, self._t0 = lcm.LCM("memq://"), drop, time.monotonic()
        self.failed = 0

    def publish(self, channel, data):
        elapsed = time.monotonic() - self._t0
        if self._drop[0] <= elapsed < self._drop[1]:
            self.failed += 1
            raise OSError("Network is unreachable")
        self._lcm.publish(channel, data)

    def __getattr__(self, name):
        return getattr(self._lcm, name)


def test_a_network_drop_is_counted_not_fatal():
    """A 2 s network drop used to kill the driver (publish raised)."""
    channel = DroppingLcm()
    statuses = statuses_of(channel)
    driver, _ = make_driver()
    run_coil_driver(driver, lcm=channel, duration_s=0.8, listen_before_start_s=0.01)
    deliver(channel)
    assert channel.failed > 5 and driver.publish_errors == channel.failed
    assert statuses and statuses[-1][1].publish_errors == channel.failed  # reported once it is back


def test_a_restarted_controller_is_obeyed_after_the_old_session_expires():
    """Restarting the rig process used to have all of the new run's commands rejected as stale."""
    channel = lcm.LCM("memq://")
    driver, _ = make_driver()
    first = Controller(channel, period=0.02, start=0.05, count=10, source_id=41, clock_offset=3000.0)
    second = Controller(channel, period=0.02, start=0.6, count=10, source_id=42, clock_offset=0.0)

    def loop(now):
        first(now)
        second(now)

    run_coil_driver(driver, lcm=channel, duration_s=1.0, listen_before_start_s=0.01, on_loop=loop)
    assert driver.gate.accepted_count == 20 and driver.gate.source_id == 42 and driver.rejected_count == 0


def test_cli_commands_check_their_arguments(capsys):
    from drake_eddy import cli

    assert cli.main(["coil-driver", "--lcm_url", "memq://", "--scenario_name", "Nope"]) == 2
    assert "no scenario named 'Nope'" in capsys.readouterr().err
    # A short dry run on memq: starts (nothing streaming), stops, zeroes.
    assert cli.main(["coil-driver", "--lcm_url", "memq://", "--duration", "0.2"]) == 0
    assert "zeroed and inhibited" in capsys.readouterr().out
    assert cli.main(["rig", "--lcm_url", "memq://", "--scenario_name", "SquareCopperCamera"]) == 2
    assert cli.main(["emulate", "--lcm_url", "memq://", "--scenario_name", "SquareCopper", "--duration", "0.5"]) == 0
