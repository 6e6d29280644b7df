"""Omnimagnet current map and saturation (pure numpy; physics.md section 6).

An Omnimagnet's far field is a point dipole m = R_WC A i, with i [A] the three coil currents, A
[A m^2/A] its 3x3 gain matrix in the coil frame C (A = a I3 with a = 4.94 "estimate" or 8.15
"tuned" in public lab code) and R_WC the coil frame's orientation in the world. Each coil current is
limited to |i_k| <= i_max (amplifiers: 15 A).

A rotating dipole m(t) = M (u cos(Omega t) + v sin(Omega t)) needs the currents
i(t) = A^-1 R_WC^T m(t), two of them in quadrature. When a limit binds, the whole current vector is
scaled (clipping each coil separately would turn the dipole): instantaneously by ``saturate_currents``,
and for a whole rotation by ``max_rotating_dipole_strength``, the largest M whose currents stay within
the limits at every phase, so the realised dipole still rotates at constant strength about the
commanded axis.

Electrical windings (``winding_impedance``, ``voltage_limited_current``): each winding has resistance R
[Ohm] and inductance L [H]; a rotating dipole drives it with a sinusoid of amplitude |I| at f, which
needs the amplitude |V| = |I| sqrt(R^2 + (2 pi f L)^2) from the amplifier. With a voltage limit V_max
the usable current amplitude is min(i_max, V_max / |Z(f)|), so the dipole a coil can realise falls
with frequency (the three windings are taken as equal and orthogonal: no mutual inductance).
"""

import math
from dataclasses import dataclass, field

import numpy as np

from drake_eddy.physics.dipole import (
    check_finite,
    check_nonnegative,
    check_vector3,
    rotating_dipole,
    rotation_basis,
)

ESTIMATED_GAIN = 4.94  # A m^2 per A, public lab code ("estimate")
TUNED_GAIN = 8.15  # A m^2 per A, public lab code ("tuned")


def winding_impedance(freq_hz, resistance_ohm, inductance_h):
    """|Z| = sqrt(R^2 + (2 pi f L)^2) [Ohm] (broadcast shape) of a winding of resistance ``resistance_ohm``
    and inductance ``inductance_h`` [H] at ``freq_hz`` [Hz] (all finite and >= 0)."""
    f = check_nonnegative("freq_hz", freq_hz)
    r = check_nonnegative("resistance_ohm", resistance_ohm)
    inductance = check_nonnegative("inductance_h", inductance_h)
    return np.hypot(r, 2.0 * np.pi * f * inductance)


def voltage_limited_current(freq_hz, resistance_ohm, inductance_h, voltage_limit, current_limit=np.inf):
    """The largest sinusoidal current amplitude [A] (broadcast shape) a winding can carry at ``freq_hz``:
    min(``current_limit``, ``voltage_limit`` / |Z(f)|) (``winding_impedance``); ``voltage_limit`` [V] > 0
    (inf: none). A winding of zero impedance (R = 0 and f L = 0) is limited by the current alone."""
    v = np.asarray(voltage_limit, dtype=float)
    if np.any(np.isnan(v)) or np.any(v <= 0):
        raise ValueError(f"voltage_limit must be > 0 V (inf: none), got {voltage_limit!r}")
    z = winding_impedance(freq_hz, resistance_ohm, inductance_h)
    by_voltage = np.divide(v, z, out=np.full(np.broadcast(v, z).shape, np.inf), where=z > 0)
    return np.minimum(current_limit, by_voltage)


@dataclass(frozen=True)
class Omnimagnet:
    """One Omnimagnet: gain matrix ``gain`` A (3x3, coil frame) [A m^2/A], per-coil current limit
    ``current_limit`` [A], orientation ``R_WC`` (3x3 rotation, coil frame in world) and position
    ``p_WC`` [m] of its centre in the world. Electrical: each winding's ``resistance_ohm`` R [Ohm] and
    ``inductance_h`` L [H] against the amplifier's ``voltage_limit`` [V] (inf: none, the default; then R
    and L do not matter): at f the current amplitude is limited to ``current_limit_at(f)``."""
    p_WC: np.ndarray
    gain: np.ndarray = field(default_factory=lambda: ESTIMATED_GAIN * np.eye(3))
    current_limit: float = 15.0
    R_WC: np.ndarray = field(default_factory=lambda: np.eye(3))
    resistance_ohm: float = 0.0
    inductance_h: float = 0.0
    voltage_limit: float = math.inf

    def __post_init__(self):
        object.__setattr__(self, "p_WC", check_vector3("p_WC", self.p_WC, nonzero=False).reshape(3))
        gain = check_finite("gain", self.gain)
        if gain.ndim == 0:
            gain = float(gain) * np.eye(3)
        if gain.shape != (3, 3) or abs(np.linalg.det(gain)) < 1e-12:
            raise ValueError(f"gain must be a positive scalar or an invertible 3x3 matrix, got {self.gain!r}")
        object.__setattr__(self, "gain", gain)
        limit = float(check_finite("current_limit", self.current_limit))
        if limit <= 0:
            raise ValueError(f"current_limit must be > 0 A, got {self.current_limit!r}")
        object.__setattr__(self, "current_limit", limit)
        R = check_finite("R_WC", self.R_WC)
        if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
            raise ValueError(f"R_WC must be a 3x3 rotation matrix, got {self.R_WC!r}")
        object.__setattr__(self, "R_WC", R)
        for name in ("resistance_ohm", "inductance_h"):
            value = float(check_finite(name, getattr(self, name)))
            if value < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
            object.__setattr__(self, name, value)
        voltage = float(self.voltage_limit)
        if math.isnan(voltage) or voltage <= 0:
            raise ValueError(f"voltage_limit must be > 0 V (inf: none), got {self.voltage_limit!r}")
        object.__setattr__(self, "voltage_limit", voltage)

    def current_limit_at(self, freq_hz=None):
        """The largest current amplitude [A] of each winding for a sinusoid at ``freq_hz`` [Hz] (an array
        of its shape): ``voltage_limited_current`` of the windings; None, or no voltage limit: the float
        ``current_limit`` (the coil driver's 1 kHz loop calls this)."""
        if freq_hz is None or math.isinf(self.voltage_limit):
            return self.current_limit
        return voltage_limited_current(freq_hz, self.resistance_ohm, self.inductance_h, self.voltage_limit,
                                       self.current_limit)

    def currents_for_dipole(self, m_W):
        """Coil currents i = A^-1 R_WC^T m [A] (..., 3) producing the world-frame dipole ``m_W`` (..., 3)."""
        m_C = np.asarray(m_W, dtype=float) @ self.R_WC  # rows: R_WC^T m
        return np.linalg.solve(self.gain, m_C[..., None])[..., 0]

    def dipole_for_currents(self, currents):
        """World-frame dipole m = R_WC A i [A m^2] (..., 3) for coil currents ``currents`` (..., 3)."""
        i = np.asarray(currents, dtype=float)
        return i @ (self.R_WC @ self.gain).T

    def rotating_currents(self, t, dipole_strength, axis, freq_hz, phase=0.0):
        """Unsaturated currents i(t) [A] (..., 3) for a dipole rotating about ``axis`` (world)."""
        return self.currents_for_dipole(rotating_dipole(t, dipole_strength, axis, freq_hz, phase))

    def max_rotating_dipole_strength(self, axis, freq_hz=None):
        """Largest M [A m^2] (...) whose rotating currents stay within the limit at every phase.

        Per unit M the currents are i(t) = a cos(Omega t) + b sin(Omega t), a = A^-1 R^T u,
        b = A^-1 R^T v, so coil k peaks at sqrt(a_k^2 + b_k^2); M_max = i_max / max_k of that peak.
        With ``freq_hz`` [Hz], i_max is ``current_limit_at(freq_hz)`` (the voltage limit at f).
        """
        a, b = self._unit_rotating_currents(axis)
        peak_per_unit_m = np.max(np.hypot(a, b), axis=-1)
        return self.current_limit_at(freq_hz) / peak_per_unit_m

    def max_rotating_dipole_strength_any_axis(self, freq_hz=None):
        """The largest M [A m^2] the coil realises whatever the rotation axis (the minimum over axes of
        ``max_rotating_dipole_strength``): coil k's peak per unit M is sqrt(|g_k|^2 - (g_k . w)^2), g_k
        the k-th row of A^-1 R_WC^T, largest (|g_k|) for an axis w normal to g_k, so the bound is
        i_max / max_k |g_k|. For A = a I3: a i_max."""
        rows = np.linalg.inv(self.gain) @ self.R_WC.T
        return self.current_limit_at(freq_hz) / np.max(np.linalg.norm(rows, axis=1))

    def rotating_mean_square_currents(self, axis, dipole_strength):
        """Mean over a rotation of each coil's squared current [A^2] (..., 3) for a dipole of strength
        ``dipole_strength`` M rotating about ``axis``: M^2 (a_k^2 + b_k^2) / 2 (the thermal model's input)."""
        a, b = self._unit_rotating_currents(axis)
        return 0.5 * np.asarray(dipole_strength, dtype=float)[..., None] ** 2 * (a * a + b * b)

    def _unit_rotating_currents(self, axis):
        """(a, b): the currents per unit M of the rotating dipole's cos and sin parts, i(t) = M (a cos + b sin)."""
        u, v = rotation_basis(axis)
        return self.currents_for_dipole(u), self.currents_for_dipole(v)


def saturate_currents(currents, current_limit):
    """Scales the whole current vector (..., 3) so no |i_k| exceeds ``current_limit`` [A].

    Returns (saturated currents, scale in (0, 1]); the scale is 1 where no limit binds. Scaling the
    vector keeps the dipole's direction, where clipping each coil would turn it.
    """
    i = check_finite("currents", currents)
    peak = np.max(np.abs(i), axis=-1, keepdims=True)
    scale = np.minimum(1.0, current_limit / np.where(peak > 0, peak, 1.0))
    return i * scale, scale[..., 0]
