"""The coil driver: the process next to the amplifiers, and the owner of the rig's safety.

``CoilDriver`` validates every coil_command_t, turns the accepted one into coil currents every tick
(rotating-dipole currents, whole-vector scaling at the current limits), zeroes all coils when
commands stop for longer than their validity window (the watchdog), and zeroes and inhibits the
amplifiers on shutdown. ``run_coil_driver`` is the LCM loop around it: it refuses to start while
commands are already streaming (a controller left running) and shuts down on exit or SIGINT/SIGTERM.

Backends (``CoilBackend``): ``EmulatedBackend`` keeps the currents in memory (tests, emulation),
``DryRunBackend`` logs what it would set and never drives. A lab adds its amplifier in one file: a
class with ``enable()``, ``inhibit()``, ``set_currents(currents (N, 3) [A])`` and ``read_currents()``.
"""

import logging
import signal
import time

import numpy as np

from drake_eddy.hardware.messages import command_rows, status_message
from drake_eddy.physics.coils import saturate_currents
from drake_eddy.physics.dipole import rotating_dipole

log = logging.getLogger("drake_eddy.coil_driver")
AXIS_TOLERANCE = 1e-3  # |norm(axis) - 1| accepted for an active coil


class EmulatedBackend:
    """Amplifiers in memory: the last currents set, and whether they are enabled."""

    def __init__(self, num_coils):
        self.currents = np.zeros((num_coils, 3))
        self.enabled = False
        self.history = []  # (currents) for tests: every set_currents call

    def enable(self):
        self.enabled = True

    def inhibit(self):
        self.enabled = False
        self.currents = np.zeros_like(self.currents)

    def set_currents(self, currents):
        currents = np.asarray(currents, dtype=float)
        self.currents = currents.copy() if self.enabled else np.zeros_like(currents)
        self.history.append(self.currents.copy())

    def read_currents(self):
        return self.currents.copy()


class DryRunBackend(EmulatedBackend):
    """Logs the currents it would set (at most once a second) and never drives anything."""

    def __init__(self, num_coils):
        super().__init__(num_coils)
        self._last_log = -np.inf

    def set_currents(self, currents):
        now = time.monotonic()
        if now - self._last_log > 1.0:
            self._last_log = now
            log.info("dry run: would set currents [A] %s", np.round(np.asarray(currents), 3).tolist())
        self.currents = np.zeros_like(np.asarray(currents, dtype=float))


class CoilDriver:
    """Validation, current computation and safety for ``omnimagnets`` (physics.coils.Omnimagnet).

    Limits: ``m_max`` [A m^2], ``max_freq_hz`` [Hz], ``max_validity_s`` (the longest validity window a
    command may ask for) and ``max_age_s``: a command is stale when it arrives more than that later
    than the quickest command so far did (its latency, now - utime, above the smallest latency seen;
    this needs no synchronised clocks). ``now`` is the driver's clock in seconds.
    """

    def __init__(self, omnimagnets, backend, m_max=40.0, max_freq_hz=30.0, max_validity_s=0.5, max_age_s=0.5):
        self.coils = list(omnimagnets)
        self.backend = backend
        self.m_max, self.max_freq_hz = float(m_max), float(max_freq_hz)
        self.max_validity_s, self.max_age_s = float(max_validity_s), float(max_age_s)
        n = len(self.coils)
        self.rows = np.zeros((n, 5))  # the accepted command, as realised (strength after limits)
        self.phases = np.zeros(n)
        self.command_time = 0.0  # the accepted command's utime [s]
        self.expires = -np.inf
        self.last_sequence = -1
        self.rejected_count = 0
        self.last_rejection = ""
        self.saturated = np.zeros(n, dtype=bool)
        self.watchdog_tripped = False
        self.min_latency = np.inf  # smallest now - utime seen [s]

    def validate(self, msg, now):
        """The reason ``msg`` must be rejected, or "" if it is acceptable."""
        n = len(self.coils)
        if msg.num_coils != n:
            return f"num_coils {msg.num_coils} != {n} known coils"
        rows = command_rows(msg)
        if not np.all(np.isfinite(rows)) or not np.all(np.isfinite(msg.phase)):
            return "non-finite value"
        strength, axis, freq = rows[:, 0], rows[:, 1:4], rows[:, 4]
        if np.any(strength < 0) or np.any(strength > self.m_max):
            return f"strength outside [0, {self.m_max:g}] A m^2"
        active = strength > 0
        if np.any(np.abs(np.linalg.norm(axis[active], axis=1) - 1.0) > AXIS_TOLERANCE):
            return "axis not a unit vector"
        if np.any((freq[active] <= 0) | (freq[active] > self.max_freq_hz)):
            return f"frequency outside (0, {self.max_freq_hz:g}] Hz"
        validity = msg.validity_us * 1e-6
        if not 0 < validity <= self.max_validity_s:
            return f"validity window {validity:g} s outside (0, {self.max_validity_s:g}] s"
        latency = now - msg.utime * 1e-6
        self.min_latency = min(self.min_latency, latency)
        if latency - self.min_latency > min(self.max_age_s, validity):
            return "stale command"
        if msg.sequence <= self.last_sequence:
            return "sequence not increasing"
        return ""

    def handle_command(self, msg, now):
        """Validates and, if acceptable, adopts ``msg``; returns (accepted, reason)."""
        reason = self.validate(msg, now)
        if reason:
            self.rejected_count += 1
            self.last_rejection = reason
            log.warning("rejected command %s: %s", msg.sequence, reason)
            return False, reason
        rows = command_rows(msg)
        for k, coil in enumerate(self.coils):
            if rows[k, 0] > 0:
                limit = coil.max_rotating_dipole_strength(rows[k, 1:4])
                self.saturated[k] = rows[k, 0] > limit
                rows[k, 0] = min(rows[k, 0], limit)
            else:
                rows[k] = 0.0
                self.saturated[k] = False
        self.rows = rows
        self.phases = np.asarray(msg.phase, dtype=float)
        self.command_time = msg.utime * 1e-6
        self.expires = now + msg.validity_us * 1e-6
        self.last_sequence = msg.sequence
        self.watchdog_tripped = False
        return True, ""

    def currents(self, now):
        """Coil currents (N, 3) [A] at ``now``: zero once the command expired (watchdog)."""
        n = len(self.coils)
        if now > self.expires:
            if not self.watchdog_tripped and np.isfinite(self.expires):
                log.warning("watchdog: no valid command for longer than its validity; all coils zero")
            self.watchdog_tripped = np.isfinite(self.expires)
            self.rows = np.zeros((n, 5))
            return np.zeros((n, 3))
        out = np.zeros((n, 3))
        t = now - self.command_time
        for k, coil in enumerate(self.coils):
            m, axis, freq = self.rows[k, 0], self.rows[k, 1:4], self.rows[k, 4]
            if m > 0:
                currents = coil.currents_for_dipole(rotating_dipole(t, m, axis, freq, self.phases[k]))
                out[k], _ = saturate_currents(currents, coil.current_limit)  # a last guard; never binds
        return out

    def tick(self, now):
        """Sets the backend's currents for ``now``."""
        self.backend.set_currents(self.currents(now))

    def status(self, now):
        return status_message(self.rows.reshape(-1), now, self.last_sequence, self.backend.read_currents(),
                              self.saturated, self.backend.enabled, self.watchdog_tripped, self.rejected_count,
                              self.last_rejection)

    def shutdown(self):
        """Zero every coil and inhibit the amplifiers."""
        self.rows = np.zeros_like(self.rows)
        self.expires = -np.inf
        self.backend.set_currents(np.zeros((len(self.coils), 3)))
        self.backend.inhibit()


class CommandsAlreadyStreaming(RuntimeError):
    """The start-up guard saw coil commands before the driver started: a controller is running."""


def run_coil_driver(driver, lcm_url="memq://", command_channel="COIL_COMMAND", status_channel="COIL_STATUS",
                    rate_hz=1000.0, status_rate_hz=50.0, duration_s=None, listen_before_start_s=0.5, lcm=None,
                    on_loop=None):
    """The driver loop. Listens ``listen_before_start_s`` s first and raises CommandsAlreadyStreaming if
    any command arrives; then enables the amplifiers and runs at ``rate_hz`` until ``duration_s`` (None:
    forever), SIGINT or SIGTERM. Always zeroes and inhibits on the way out. ``lcm``: an lcm.LCM to use
    instead of opening ``lcm_url`` (python LCM objects are single-threaded: whoever shares one must run
    in this loop, through ``on_loop(now)``, called every iteration, start-up listening included)."""
    import lcm as lcm_module

    from drake_eddy.lcmtypes import coil_command_t

    channel = lcm if lcm is not None else lcm_module.LCM(lcm_url)
    inbox = []
    subscription = channel.subscribe(command_channel, lambda _, data: inbox.append(coil_command_t.decode(data)))
    stop = {"now": False}
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            previous[sig] = signal.signal(sig, lambda *_: stop.update(now=True))
        except ValueError:  # not the main thread: no signal handling
            pass
    try:
        deadline = time.monotonic() + listen_before_start_s
        while time.monotonic() < deadline:
            if on_loop is not None:
                on_loop(time.monotonic())
            channel.handle_timeout(10)
        if inbox:
            raise CommandsAlreadyStreaming(
                f"{len(inbox)} coil commands arrived on {command_channel!r} before start-up: stop the running "
                "controller first")
        driver.backend.enable()
        start = time.monotonic()
        period, status_period = 1.0 / rate_hz, 1.0 / status_rate_hz
        next_status = start
        while not stop["now"] and (duration_s is None or time.monotonic() - start < duration_s):
            if on_loop is not None:
                on_loop(time.monotonic())
            channel.handle_timeout(0)
            now = time.monotonic()
            while inbox:
                driver.handle_command(inbox.pop(0), now)
            driver.tick(now)
            if now >= next_status:
                channel.publish(status_channel, driver.status(now).encode())
                next_status += status_period
            time.sleep(max(0.0, period - (time.monotonic() - now)))
    finally:
        driver.shutdown()
        channel.unsubscribe(subscription)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return driver
