"""CoilArray: the Omnimagnets' command-to-dipole stage (amplifier limits and current lag)."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_eddy.physics.checks import check_positive, check_positives
from drake_eddy.physics.coils import Omnimagnet
from drake_eddy.signals import AXIS, COMMAND_SIZE, FREQ, STRENGTH, active_rows, coil_rows, make_health

NOISE_STREAM = 0xC011
"""The first entry of the current noise's generator seed (keeps it apart from the other seeded draws)."""


def realisable_dipoles(commands, coils, m_max, max_freq_hz=np.inf):
    """The dipoles (N, 5) the coils can realise for ``commands`` (N, 5) = [M, w_x, w_y, w_z, f_hz] rows.

    Per coil: M is clamped to ``m_max`` [A m^2] and to the largest strength whose rotating currents stay
    within the coil's current limits at the command's frequency (``Omnimagnet.max_rotating_dipole_strength``
    with the frequency: the amplifier's voltage limit against the windings' impedance); the axis is
    normalised (world frame). A coil whose command is non-finite, has M <= 0, a zero axis, a negative
    frequency or one above ``max_freq_hz`` is off: its row is all zeros.
    """
    commands = coil_rows(commands, len(coils))
    out = np.zeros_like(commands)
    for k in np.flatnonzero(active_rows(commands) & (commands[:, FREQ] <= max_freq_hz)):
        m, axis, freq = commands[k, STRENGTH], commands[k, AXIS], commands[k, FREQ]
        axis = axis / np.sqrt(axis @ axis)
        m = min(m, m_max, float(coils[k].max_rotating_dipole_strength(axis, freq)))
        out[k] = [m, *axis, freq]
    return out


MEMO_SIZE = 64
"""CoilArray's memo of pure functions of the command: at most this many values."""

class CoilArray(LeafSystem):
    """N Omnimagnets driven by rotating-dipole commands: the amplifiers' limits, the current loop's lag,
    the windings' heat and the coils' faults, as the coil driver has them on the rig.

    Input port ``dipole_commands`` (5N): per coil [M [A m^2], w_x, w_y, w_z (rotation axis, world),
    f [Hz]]; M = 0 switches a coil off.
    Output ports (discrete states updated every ``period`` seconds; zero-order hold, no direct
    feedthrough):
    - ``dipoles`` (5N): the realised dipoles in the same layout. Realisation is ``realisable_dipoles``:
      M clamped to ``m_max`` and to the current limits, axis normalised; an invalid command (NaN, zero
      axis, negative M or frequency, frequency above ``max_freq_hz``) switches that coil off.
    - ``health`` (3N): per coil signals.CoilHealth [healthy, derating, temperature_c].

    With ``current_lag_time_constant`` tau > 0 [s], the coil currents are modelled as a first-order lag:
    the steady rotating dipole is attenuated by 1/sqrt(1 + (2 pi f tau)^2) and M approaches its target
    as M += (1 - exp(-period/tau)) (M_target - M) per update. The axis and frequency switch at once (the
    lag acts on the strength only; for tau ~ 1 ms and control periods of tens of ms the difference is
    negligible). All coils start off.

    ``thermal`` (a physics.thermal.ThermalModel, or None for none): the windings heat with the
    mean-square currents of the realised rotating dipoles (Omnimagnet.rotating_mean_square_currents)
    over each period; above the warning temperature the coil's strength is scaled by the model's
    derating (currents scale with M), at the limit the coil is off until it has cooled to the recovery
    temperature, as in the coil driver. ``failures``: (coil, start [s], duration [s]) triples during
    which a coil has failed (fault injection: it is off and reported unhealthy).

    ``current_noise_a`` sigma [A]: the amplifiers' current noise, as seen through the time-averaged
    wrench model: each update, each active coil's strength gets an independent error of sigma times the
    coil's dipole per ampere of its most loaded winding for that axis (M_limit(axis) / current_limit),
    M >= 0 kept (the noise's quadrature part, which would make the dipole elliptical, and its broadband
    part, whose wrench scales with sigma^2, are not modelled). Draws from numpy's generator seeded with
    (NOISE_STREAM, ``seed``, update index): reproducible and stateless. The realised (noisy) dipoles are
    what the station reports, as the rig's driver reports its read-back currents.
    """

    def __init__(self, coils, m_max=40.0, period=1e-3, max_freq_hz=np.inf, current_lag_time_constant=0.0,
                 thermal=None, failures=(), current_noise_a=0.0, seed=0):
        super().__init__()
        self._coils = tuple(c if isinstance(c, Omnimagnet) else Omnimagnet(p_WC=c) for c in coils)
        if not self._coils:
            raise ValueError("coils must name at least one Omnimagnet")
        check_positives(m_max=m_max, period=period)
        if not (max_freq_hz > 0):
            raise ValueError(f"max_freq_hz must be > 0, got {max_freq_hz!r}")
        if not (np.isfinite(current_lag_time_constant) and current_lag_time_constant >= 0):
            raise ValueError(f"current_lag_time_constant must be >= 0 s, got {current_lag_time_constant!r}")
        n = len(self._coils)
        self._failures = []
        for coil, start, duration in failures:
            if not (0 <= int(coil) < n) or not (np.isfinite(start) and np.isfinite(duration) and duration > 0):
                raise ValueError(f"coil failure ({coil!r}, {start!r}, {duration!r}) needs a coil in [0, {n}) and a "
                                 "finite start and duration > 0")
            self._failures.append((int(coil), float(start), float(start) + float(duration)))
        self._m_max = float(m_max)
        self._max_freq_hz = float(max_freq_hz)
        self._period = float(period)
        self._tau = float(current_lag_time_constant)
        self._alpha = 1.0 if self._tau == 0 else 1.0 - np.exp(-period / self._tau)
        self._thermal = thermal
        self._noise = check_positive("current_noise_a", current_noise_a, allow_zero=True)
        self._seed = int(seed)
        size = COMMAND_SIZE * n
        self._memo = {}  # realisable targets and unit mean-square currents: pure functions memoised, not state
        self._no_derating, self._none_failed = np.ones(n), np.zeros(n, dtype=bool)
        self._commands = self.DeclareVectorInputPort("dipole_commands", size)
        self._dipoles = self.DeclareDiscreteState(size)
        ambient = thermal.ambient_c if thermal is not None else 25.0
        # [temperatures (N, 3) deg C, over-temperature flags (N)]
        self._thermal_state = self.DeclareDiscreteState(np.concatenate([np.full(3 * n, ambient), np.zeros(n)]))
        self._health = self.DeclareDiscreteState(make_health(np.ones(n), np.ones(n), np.full(n, ambient)))
        self.DeclareStateOutputPort("dipoles", self._dipoles)
        self.DeclareStateOutputPort("health", self._health)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)

    @property
    def coils(self):
        """The Omnimagnets, in port order."""
        return self._coils

    def num_coils(self):
        return len(self._coils)

    def failed(self, t):
        """(N,) True for the coils that have failed at time ``t`` (the fault injection)."""
        failed = np.zeros(len(self._coils), dtype=bool)
        for coil, start, end in self._failures:
            failed[coil] |= start <= t < end
        return failed

    def _memoised(self, key, compute):
        """``compute()``, remembered under ``key`` (at most MEMO_SIZE values, then forgotten all at once)."""
        value = self._memo.get(key)
        if value is None:
            if len(self._memo) >= MEMO_SIZE:
                self._memo.clear()
            value = self._memo[key] = compute()
        return value

    def _realisable(self, command):
        """``realisable_dipoles`` of ``command`` (5N,), memoised on the command's bytes (a pure function of
        the command, which the controller changes a few times a second while this runs every period)."""
        return self._memoised(command.tobytes(), lambda: realisable_dipoles(command, self._coils, self._m_max,
                                                                          self._max_freq_hz)).copy()

    def _unit_mean_square(self, k, axis):
        """2 ``rotating_mean_square_currents`` (3,) [A^2] of coil k at unit strength about ``axis``,
        memoised on the axis (M^2 / 2 times it is the mean square at strength M)."""
        coil = self._coils[k]
        return self._memoised((k, axis.tobytes()), lambda: 2.0 * coil.rotating_mean_square_currents(axis, 1.0))

    def _update(self, context, discrete_state):
        n = len(self._coils)
        target = self._realisable(self._commands.Eval(context))
        thermal = context.get_discrete_state(self._thermal_state).get_value()
        temperatures, over = thermal[:3 * n].reshape(n, 3), thermal[3 * n:] > 0.5
        any_over = over.any()
        hottest = temperatures.max(axis=1)
        derating = self._no_derating
        # (below the warning temperature the derating is exactly 1: skipped)
        if self._thermal is not None and (any_over or hottest.max() > self._thermal.warning_c):
            derating = np.where(over, 0.0, self._thermal.derating(hottest))
            target[:, STRENGTH] *= derating
        failed = self.failed(context.get_time()) if self._failures else self._none_failed
        off = failed | over
        if off.any():
            target[off] = 0.0
        if self._tau > 0:
            previous = context.get_discrete_state(self._dipoles).get_value().reshape(target.shape)
            target[:, STRENGTH] /= np.sqrt(1.0 + (2.0 * np.pi * target[:, FREQ] * self._tau) ** 2)
            # A coil switched off decays about its previous axis and frequency.
            decaying = (target[:, STRENGTH] == 0) & (previous[:, STRENGTH] > 0)
            target[decaying, 1:] = previous[decaying, 1:]
            target[:, STRENGTH] = previous[:, STRENGTH] + self._alpha * (target[:, STRENGTH] - previous[:, STRENGTH])
            target[target[:, STRENGTH] < 1e-9 * self._m_max] = 0.0  # fully decayed: off
        if self._noise > 0:
            target = self._add_current_noise(target, context.get_time())
        if self._thermal is not None:  # heat over the coming period with the currents now realised
            mean_square = np.zeros((n, 3))
            for k in np.flatnonzero(target[:, STRENGTH] > 0):
                # = rotating_mean_square_currents(axis, M): M^2 (a_k^2 + b_k^2) / 2
                mean_square[k] = 0.5 * target[k, STRENGTH] ** 2 * self._unit_mean_square(k, target[k, AXIS])
            temperatures = self._thermal.step(temperatures, self._thermal.power(mean_square), self._period)
            hottest = temperatures.max(axis=1)
            if any_over or hottest.max() >= self._thermal.limit_c:  # (else no coil faults: skipped)
                over = self._thermal.update_faults(over, hottest)
        discrete_state.get_mutable_vector(self._dipoles).set_value(target.reshape(-1))
        thermal = np.empty(4 * n)
        thermal[:3 * n], thermal[3 * n:] = temperatures.reshape(-1), over
        discrete_state.get_mutable_vector(self._thermal_state).set_value(thermal)
        discrete_state.get_mutable_vector(self._health).set_value(make_health(~(failed | over), derating, hottest))

    def _add_current_noise(self, rows, t):
        rng = np.random.default_rng([NOISE_STREAM, self._seed, int(round(t / self._period))])
        draws = rng.standard_normal(len(self._coils))
        for k in np.flatnonzero(rows[:, STRENGTH] > 0):
            coil = self._coils[k]
            per_ampere = float(coil.max_rotating_dipole_strength(rows[k, AXIS])) / coil.current_limit
            rows[k, STRENGTH] = max(0.0, rows[k, STRENGTH] + self._noise * per_ampere * draws[k])
        return rows
