"""The coil driver: the process next to the amplifiers, and the owner of the rig's safety.

``CoilDriver`` accepts coil commands by the rules of hardware.command_gate (the right rig, valid
values, one controller session at a time, plausible sequences and stamps, judged by receive time in
the driver's clock), turns the accepted command into coil currents every loop pass, and keeps the rig
safe:

- **A rotating field that keeps turning.** Each coil has a phase accumulator, advanced by 2 pi f dt
  every pass: a new command changes a coil's strength, axis and frequency, never its phase, and an axis
  change turns the rotation plane with the dipole staying where it is (projected into the new plane),
  so the field completes its rotations and the time-averaged wrench the controller relies on is the
  one the coils produce. m_k(t) = M_k (u cos(phase_k) + v sin(phase_k)), (u, v) =
  physics.dipole.rotation_basis(axis).
- **Limits.** Whole current vectors are scaled at the current limits (the largest rotating strength
  each coil can hold, physics.coils.Omnimagnet.max_rotating_dipole_strength).
- **The watchdog.** All coils go to zero when no valid command arrived within the last command's
  validity window (after its receipt).
- **Heat.** A first-order thermal model per winding (physics.thermal) fed with the read-back currents:
  the whole current vector of a coil is scaled down above the warning temperature, the coil is switched
  off at the limit and comes back once it has cooled to the recovery temperature.
- **Faults.** A read-back current above the limit, or off its command for longer than a few
  milliseconds (an open winding, an amplifier fault), and an amplifier fault the backend reports, switch
  that coil off for the rest of the run; the controller carries on with the others (the status says
  which, and why). An error raised by the backend inhibits the amplifiers and is reported.
- **Exits.** On every exit path (the end of a run, SIGINT, SIGTERM, SIGHUP, SIGQUIT, an error) the
  driver inhibits the amplifiers first, then zeroes the currents, each in its own guard, and publishes a
  last status with ``enabled`` false. What no process can do for itself (SIGKILL, a hung process, a
  kernel crash) needs an amplifier-side heartbeat: ``backend.heartbeat()`` is called every pass for an
  amplifier whose own watchdog inhibits it when the heartbeats stop.

``run_coil_driver`` is the LCM loop around it: it drains every message each pass (obeying the newest
valid command), survives packets that do not decode (counted, logged at most once a second) and
publish errors (counted, retried), runs on absolute deadlines (overruns counted and reported) and
refuses to start while commands are already streaming (a controller left running).

Backends: ``EmulatedBackend`` keeps the currents in memory (tests, emulation), ``DryRunBackend`` logs
what it would set and never drives. A lab adds its amplifier in one file: a class with ``enable()``,
``inhibit()``, ``set_currents(currents (N, 3) [A])``, ``read_currents()`` and, optionally,
``heartbeat()``, ``coil_faults()`` (a list of N strings, "" for a healthy amplifier channel) and
``drives_hardware = True`` (the driver then refuses to start on a network interface the rig
configuration does not name).
"""

import logging
import math
import signal
import time

import numpy as np

from drake_eddy.hardware.clocks import new_session_id
from drake_eddy.hardware.command_gate import CommandGate
from drake_eddy.hardware.lcm_inbox import Inbox
from drake_eddy.hardware.messages import status_message
from drake_eddy.hardware.ratelimit import RateLimitedLog
from drake_eddy.physics.coils import saturate_currents
from drake_eddy.physics.dipole import unit_rotation_basis
from drake_eddy.signals import AXIS, COMMAND_SIZE, FREQ, STRENGTH

log = logging.getLogger("drake_eddy.coil_driver")


class EmulatedBackend:
    """Amplifiers in memory: the last currents set, and whether they are enabled."""

    drives_hardware = False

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
    """Command acceptance, current computation and safety for ``omnimagnets`` (physics.coils.Omnimagnet)
    on ``backend`` (see the module docstring). ``now`` arguments are the driver's clock [s].

    Limits: ``m_max`` [A m^2], ``max_freq_hz`` [Hz], ``max_validity_s`` (the longest validity window a
    command may ask for), ``max_age_s`` (a command later than that behind its sender's fastest delivery
    is stale), ``rig_id`` (commands for other rigs are rejected). ``thermal``: a
    physics.thermal.ThermalModel (None: no thermal model). Read-back checks: a current above
    ``readback_limit_factor`` x the coil's limit trips at once; one off its command by more than
    ``readback_tolerance_a`` for longer than ``readback_trip_s`` trips. ``CoilDriver.from_rig`` builds
    one from a rig_config.RigConfig.
    """

    def __init__(self, omnimagnets, backend, m_max=40.0, max_freq_hz=30.0, max_validity_s=0.5, max_age_s=0.5, *,
                 rig_id="drake-eddy-rig", thermal=None, readback_tolerance_a=1.0, readback_trip_s=0.005,
                 readback_limit_factor=1.05):
        self.coils = list(omnimagnets)
        self.backend = backend
        n = len(self.coils)
        self.gate = CommandGate(n, rig_id, m_max, max_freq_hz, max_validity_s, max_age_s)
        self.m_max, self.max_freq_hz, self.max_validity_s = float(m_max), float(max_freq_hz), float(max_validity_s)
        self.thermal = thermal
        self.readback_tolerance_a, self.readback_trip_s = float(readback_tolerance_a), float(readback_trip_s)
        self.readback_limit_factor = float(readback_limit_factor)
        self.rows = np.zeros((n, COMMAND_SIZE))  # realised: after current limits, derating and faults
        self.phases = np.zeros(n)
        self._axes = np.tile([0.0, 0.0, 1.0], (n, 1))  # the rotation axis each phase refers to
        self._last_tick = None
        self.saturated = np.zeros(n, dtype=bool)
        self.derating = np.ones(n)
        ambient = thermal.ambient_c if thermal is not None else 25.0
        self.temperatures = np.full((n, 3), float(ambient))
        self.over_temperature = np.zeros(n, dtype=bool)
        self.faults = [""] * n  # latched faults (read-back, amplifier channel); over-temperature recovers
        self._commanded = np.zeros((n, 3))
        self._mismatch_since = np.full(n, np.inf)
        self.amplifier_error = ""
        self.watchdog_tripped = False
        self.decode_errors = self.publish_errors = self.loop_overruns = 0
        self.loop_period_max_s = 0.0
        self.source_id = new_session_id()  # this driver's session
        self._log = RateLimitedLog(log)

    @classmethod
    def from_rig(cls, rig, backend, omnimagnets=None):
        """A driver for a rig_config.RigConfig (its coils unless ``omnimagnets`` is given)."""
        from drake_eddy.rig import make_omnimagnets
        from drake_eddy.rig_config import thermal_model

        return cls(omnimagnets if omnimagnets is not None else make_omnimagnets(rig), backend, rig.m_max,
                   rig.max_freq_hz, rig.max_command_validity_s, rig.max_command_age_s, rig_id=rig.rig_id,
                   thermal=thermal_model(rig), readback_tolerance_a=rig.readback_tolerance_a,
                   readback_trip_s=rig.readback_trip_s, readback_limit_factor=rig.readback_limit_factor)

    # --- commands --------------------------------------------------------------------------------

    @property
    def rejected_count(self):
        return self.gate.rejected_count

    @property
    def last_rejection(self):
        return self.gate.last_rejection

    @property
    def last_sequence(self):
        return self.gate.last_sequence

    def healthy(self):
        """(N,) True for coils the driver may drive (no fault, not over temperature, amplifiers fine)."""
        return np.array([not f for f in self.faults]) & ~self.over_temperature & (not self.amplifier_error)

    def handle_command(self, msg, now):
        """Validates and, if acceptable, adopts ``msg`` received at ``now``; returns (accepted, reason)."""
        accepted, reason = self.gate.consider(msg, now)
        if not accepted:
            self._log.warning("rejected", "rejected command %s from session %s: %s", msg.sequence, msg.source_id,
                              reason)
        else:
            self.watchdog_tripped = False
        return accepted, reason

    def _target_rows(self, now):
        """The rows to realise at ``now``: the held command, each coil limited to the strength its
        currents can rotate at, derated, and off when faulted; also sets the watchdog and saturation."""
        expired = self.gate.expired(now)
        if expired and not self.watchdog_tripped and math.isfinite(self.gate.expires_s):
            log.warning("watchdog: no valid command for longer than its validity; all coils zero")
        self.watchdog_tripped = expired and math.isfinite(self.gate.expires_s)
        rows = self.gate.held_rows(now)
        healthy = self.healthy()
        for k, coil in enumerate(self.coils):
            if rows[k, STRENGTH] > 0 and healthy[k]:
                limit = float(coil.max_rotating_dipole_strength(rows[k, AXIS], rows[k, FREQ]))
                self.saturated[k] = rows[k, STRENGTH] > limit
                rows[k, STRENGTH] = min(rows[k, STRENGTH], limit) * self.derating[k]
            else:
                rows[k] = 0.0
                self.saturated[k] = False
        return rows

    # --- the field -------------------------------------------------------------------------------

    def _advance_phases(self, now):
        """Advances each phase by 2 pi f dt at the frequency that acted since the last pass."""
        dt = 0.0 if self._last_tick is None else max(now - self._last_tick, 0.0)
        self._last_tick = now
        self.phases = np.mod(self.phases + 2.0 * np.pi * self.rows[:, FREQ] * dt, 2.0 * np.pi)
        return dt

    def _turn_rotation_planes(self, rows):
        """Where a coil's axis changes, re-phases it so that its dipole direction stays put: the old
        direction is projected into the new rotation plane."""
        for k in range(len(self.coils)):
            if rows[k, STRENGTH] <= 0:
                continue
            axis = rows[k, AXIS] / np.linalg.norm(rows[k, AXIS])
            if np.allclose(axis, self._axes[k], rtol=0.0, atol=1e-12):
                continue
            u_old, v_old = unit_rotation_basis(self._axes[k])
            direction = u_old * np.cos(self.phases[k]) + v_old * np.sin(self.phases[k])
            u_new, v_new = unit_rotation_basis(axis)
            self.phases[k] = np.arctan2(direction @ v_new, direction @ u_new)
            self._axes[k] = axis

    def dipoles(self):
        """The coils' instantaneous dipoles m_k [A m^2] (N, 3), world frame, at the last pass."""
        out = np.zeros((len(self.coils), 3))
        for k in np.flatnonzero(self.rows[:, STRENGTH] > 0):
            u, v = unit_rotation_basis(self._axes[k])
            out[k] = self.rows[k, STRENGTH] * (u * np.cos(self.phases[k]) + v * np.sin(self.phases[k]))
        return out

    def currents(self, now):
        """Coil currents (N, 3) [A] at ``now``: advances the phases, adopts the held command (zero once
        it expired), and returns the currents of the rotating dipoles."""
        self._advance_phases(now)
        rows = self._target_rows(now)
        self._turn_rotation_planes(rows)
        self.rows = rows
        out = np.zeros((len(self.coils), 3))
        for k, (coil, m) in enumerate(zip(self.coils, self.dipoles())):
            if self.rows[k, STRENGTH] > 0:
                out[k], _ = saturate_currents(coil.currents_for_dipole(m), coil.current_limit)  # a last guard
        return out

    # --- the loop pass ---------------------------------------------------------------------------

    def tick(self, now):
        """One pass at ``now``: sets the backend's currents, reads them back, checks them and updates the
        thermal model. A backend error inhibits the amplifiers and is reported (never raised)."""
        previous = self._last_tick
        currents = self.currents(now)
        if self.amplifier_error:
            return
        try:
            self.backend.set_currents(currents)
            heartbeat = getattr(self.backend, "heartbeat", None)
            if heartbeat is not None:
                heartbeat()
            readback = np.asarray(self.backend.read_currents(), dtype=float).reshape(currents.shape)
            channel_faults = getattr(self.backend, "coil_faults", None)
            channel_faults = channel_faults() if channel_faults is not None else [""] * len(self.coils)
        except Exception as e:  # noqa: BLE001 (any amplifier error: make safe, report, keep running)
            self._amplifier_failed(f"amplifier error: {type(e).__name__}: {e}")
            return
        for k, reason in enumerate(channel_faults):
            if reason and not self.faults[k]:
                self._fault(k, f"amplifier channel fault: {reason}")
        self._check_readback(readback, currents, now)
        self._commanded = currents
        if self.thermal is not None and previous is not None:
            self._heat(readback, now - previous)

    def _check_readback(self, readback, currents, now):
        """Trips a coil whose read-back current is above its limit, or outside the band between the
        previous and the present command (where a current loop that lags lies) by more than the
        tolerance for ``readback_trip_s``."""
        low = np.minimum(self._commanded, currents) - self.readback_tolerance_a
        high = np.maximum(self._commanded, currents) + self.readback_tolerance_a
        for k, coil in enumerate(self.coils):
            if self.faults[k]:
                continue
            peak = np.max(np.abs(readback[k]))
            if peak > self.readback_limit_factor * coil.current_limit:
                self._fault(k, f"read-back current {peak:.2f} A above the {coil.current_limit:g} A limit")
                continue
            error = np.max(np.maximum(readback[k] - high[k], low[k] - readback[k])) + self.readback_tolerance_a
            if error > self.readback_tolerance_a:
                self._mismatch_since[k] = min(self._mismatch_since[k], now)
                if now - self._mismatch_since[k] >= self.readback_trip_s:
                    self._fault(k, f"read-back differs from the command by {error:.2f} A for "
                                   f"{(now - self._mismatch_since[k]) * 1e3:.1f} ms (open winding or amplifier fault)")
            else:
                self._mismatch_since[k] = np.inf

    def _heat(self, readback, dt):
        power = self.thermal.power(readback**2)
        self.temperatures = self.thermal.step(self.temperatures, power, dt)
        hottest = self.temperatures.max(axis=1)
        was = self.over_temperature.copy()
        self.over_temperature = self.thermal.update_faults(self.over_temperature, hottest)
        self.derating = np.where(self.over_temperature, 0.0, self.thermal.derating(hottest))
        for k in np.flatnonzero(self.over_temperature & ~was):
            log.error("coil %d over temperature (%.1f deg C): switched off until it cools to %.0f deg C", k,
                      hottest[k], self.thermal.recovery_c)
        for k in np.flatnonzero(was & ~self.over_temperature):
            log.warning("coil %d cooled to %.1f deg C: back in service", k, hottest[k])

    def _fault(self, k, reason):
        self.faults[k] = reason
        log.error("coil %d switched off: %s", k, reason)

    def _amplifier_failed(self, reason):
        self.amplifier_error = reason
        log.error("%s: inhibiting the amplifiers; restart the driver once the amplifier is fixed", reason)
        try:
            self.backend.inhibit()
        except Exception as e:  # noqa: BLE001
            log.error("inhibit failed too: %s", e)
        self.rows = np.zeros_like(self.rows)

    def enable(self):
        """Enables the amplifiers (a backend error is reported, never raised)."""
        try:
            self.backend.enable()
        except Exception as e:  # noqa: BLE001
            self._amplifier_failed(f"amplifier error on enable: {type(e).__name__}: {e}")

    def fault_strings(self):
        """Why each coil is off ("" for a healthy one)."""
        out = []
        for k, reason in enumerate(self.faults):
            if self.amplifier_error:
                reason = self.amplifier_error
            elif not reason and self.over_temperature[k]:
                reason = f"over temperature ({self.temperatures[k].max():.1f} deg C)"
            out.append(reason)
        return out

    def status(self, now):
        """The coil_status_t at ``now``."""
        try:
            currents = np.asarray(self.backend.read_currents(), dtype=float)
            enabled = bool(self.backend.enabled) and not self.amplifier_error
        except Exception:  # noqa: BLE001
            currents, enabled = np.zeros((len(self.coils), 3)), False
        msg = status_message(self.rows.reshape(-1), now, self.gate.last_sequence, currents, self.saturated, enabled,
                             self.watchdog_tripped, self.gate.rejected_count, self.gate.last_rejection)
        msg.source_id, msg.rig_id, msg.command_source_id = self.source_id, self.gate.rig_id, self.gate.source_id
        msg.phase = self.phases.tolist()
        msg.temperatures_c = self.temperatures.tolist()
        msg.derating = self.derating.tolist()
        msg.healthy = [bool(h) for h in self.healthy()]
        msg.fault = self.fault_strings()
        msg.decode_errors, msg.publish_errors = int(self.decode_errors), int(self.publish_errors)
        msg.loop_overruns, msg.loop_period_max_s = int(self.loop_overruns), float(self.loop_period_max_s)
        msg.m_max, msg.max_freq_hz = self.m_max, self.max_freq_hz
        msg.max_validity_us = int(round(self.max_validity_s * 1e6))
        msg.coil_positions = [c.p_WC.tolist() for c in self.coils]
        return msg

    def shutdown(self):
        """Inhibit the amplifiers, then zero every coil, each in its own guard (one failing never skips
        the other); the driver's rows go to zero."""
        self.rows = np.zeros_like(self.rows)
        self.gate.expires_s = -math.inf
        for step in (self.backend.inhibit, lambda: self.backend.set_currents(np.zeros((len(self.coils), 3)))):
            try:
                step()
            except Exception as e:  # noqa: BLE001 (keep going: the other step may still work)
                log.error("shutdown: %s failed: %s", getattr(step, "__name__", "zeroing"), e)


class CommandsAlreadyStreaming(RuntimeError):
    """The start-up guard saw coil commands before the driver started: a controller is running."""


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT)


def run_coil_driver(driver, lcm_url="memq://", command_channel="COIL_COMMAND", status_channel="COIL_STATUS",
                    rate_hz=1000.0, status_rate_hz=50.0, duration_s=None, listen_before_start_s=0.5, lcm=None,
                    on_loop=None, clock=time.monotonic):
    """The driver loop. Listens ``listen_before_start_s`` s first and raises CommandsAlreadyStreaming if
    any command arrives; then enables the amplifiers and runs at ``rate_hz`` on absolute deadlines until
    ``duration_s`` (None: forever) or a stop signal (SIGINT, SIGTERM, SIGHUP, SIGQUIT). Always inhibits,
    zeroes and publishes a last status on the way out. ``lcm``: an lcm.LCM to use instead of opening
    ``lcm_url`` (python LCM objects are single-threaded: whoever shares one must run in this loop,
    through ``on_loop(now)``, called every pass, start-up listening included). Returns the driver."""
    import lcm as lcm_module

    from drake_eddy.lcmtypes import coil_command_t

    channel = lcm if lcm is not None else lcm_module.LCM(lcm_url)
    inbox = Inbox(channel, command_channel, coil_command_t, log)
    stop = {"signal": None}
    previous = {}
    for sig in STOP_SIGNALS:
        try:
            previous[sig] = signal.signal(sig, lambda number, _: stop.update(signal=number))
        except ValueError:  # not the main thread: no signal handling
            pass

    def decoded():
        """The inbox's commands, decoded; packets that do not decode are counted (and dropped)."""
        messages, bad = inbox.drain()
        driver.decode_errors += bad
        return messages

    def drain(now):
        inbox.pump()
        for msg in decoded():
            driver.handle_command(msg, now)

    def publish_status(now):
        try:
            channel.publish(status_channel, driver.status(now).encode())
        except Exception as e:  # noqa: BLE001 (network down: count, retry at the next status period)
            driver.publish_errors += 1
            driver._log.warning("publish", "status publication failed (%s); retrying", e)

    try:
        deadline = clock() + listen_before_start_s
        streaming = 0
        while clock() < deadline and stop["signal"] is None:
            if on_loop is not None:
                on_loop(clock())
            channel.handle_timeout(10)
            inbox.pump()
            streaming += len(decoded())
        if stop["signal"] is not None:
            return driver
        if streaming:
            raise CommandsAlreadyStreaming(
                f"{streaming} coil commands arrived on {command_channel!r} before start-up: stop the running "
                "controller first")
        driver.enable()
        period, status_period = 1.0 / rate_hz, 1.0 / status_rate_hz
        start = clock()
        next_pass = next_status = start
        last_pass = None
        while stop["signal"] is None and (duration_s is None or clock() - start < duration_s):
            now = clock()
            if last_pass is not None:
                driver.loop_period_max_s = max(driver.loop_period_max_s, now - last_pass)
            last_pass = now
            if on_loop is not None:
                on_loop(now)
            drain(now)
            driver.tick(now)
            if now >= next_status:
                publish_status(now)
                driver.loop_period_max_s = 0.0
                next_status = max(next_status + status_period, now)
            next_pass += period
            late = clock() - next_pass
            if late > period:  # a whole period missed: count it, and keep to the grid from now on
                driver.loop_overruns += 1
                next_pass += math.ceil(late / period) * period
            time.sleep(max(0.0, next_pass - clock()))
    finally:
        if stop["signal"] is not None:
            log.warning("stopping on signal %s", signal.Signals(stop["signal"]).name)
        driver.shutdown()
        publish_status(clock())
        inbox.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return driver
