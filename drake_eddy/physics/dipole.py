"""Point-dipole fields and rotating-dipole phasors (pure numpy).

Conventions (physics.md section 1):
- SI units; positions in metres, dipole moments in A m^2, fields in tesla.
- Time-harmonic quantities are complex phasors with the e^{-i Omega t} convention:
  a(t) = Re(a_tilde exp(-i Omega t)).
- A source dipole of strength M rotating right-handed about the unit axis w_hat is
  m(t) = M (u cos(Omega t) + v sin(Omega t)), (u, v, w_hat) right-handed, whose phasor is
  m_tilde = M (u + i v) exp(i phase).

All functions accept leading batch dimensions and broadcast them.
"""

import numpy as np

MU0 = 4e-7 * np.pi
"""Vacuum permeability mu0 [N A^-2]."""


def check_finite(name, value):
    """Returns ``value`` as a float array; raises ValueError naming ``name`` if any entry is not finite."""
    array = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return array


def check_nonnegative(name, value):
    """Returns ``value`` as a float array; raises ValueError naming ``name`` if any entry is negative or not finite."""
    array = check_finite(name, value)
    if np.any(array < 0):
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return array


def check_vector3(name, value, nonzero=True):
    """Returns ``value`` as a (..., 3) float array; raises ValueError naming ``name`` on a wrong shape,
    a non-finite entry or (``nonzero``) a zero-length vector."""
    array = check_finite(name, value)
    if array.ndim == 0 or array.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (..., 3), got shape {array.shape}")
    if nonzero and np.any(np.linalg.norm(array, axis=-1) == 0.0):
        raise ValueError(f"{name} must be a nonzero vector, got {value!r}")
    return array


def unit(name, value):
    """The validated vector ``value`` (..., 3) normalised to unit length."""
    array = check_vector3(name, value)
    return array / np.linalg.norm(array, axis=-1, keepdims=True)


def cross(a, b):
    """a x b over the last axis (..., 3), broadcasting; a lean np.cross for small batched arrays."""
    a = np.asarray(a)
    b = np.asarray(b)
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=np.result_type(a, b))
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def rotation_basis(axis):
    """Returns (u, v), unit vectors with (u, v, w_hat) right-handed, for rotation axes ``axis`` (..., 3).

    u is the normalised component of the world x axis perpendicular to w_hat (of the world y axis when
    w_hat is within 45 degrees of x), so the basis, and with it the rotation phase, is a deterministic
    function of the axis. Only the relative phase of several same-frequency sources depends on it.
    """
    return unit_rotation_basis(unit("axis", axis))


def unit_rotation_basis(w):
    """``rotation_basis`` for axes ``w`` already of unit length (no validation; for hot loops)."""
    ex = np.array([1.0, 0.0, 0.0])
    ey = np.array([0.0, 1.0, 0.0])
    near_x = np.abs(w[..., 0:1]) > np.sqrt(0.5)
    reference = np.where(near_x, ey, ex)
    u = reference - w * np.sum(reference * w, axis=-1, keepdims=True)
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    v = cross(w, u)
    return u, v


def rotating_dipole_phasor(dipole_strength, axis, phase=0.0):
    """Complex phasor m_tilde = M (u + i v) exp(i phase) [A m^2], shape (..., 3), of a dipole of
    strength ``dipole_strength`` M (...) rotating right-handed about ``axis`` (..., 3)."""
    return unit_rotating_dipole_phasor(dipole_strength, unit("axis", axis), phase)


def unit_rotating_dipole_phasor(dipole_strength, w, phase=0.0):
    """``rotating_dipole_phasor`` for unit axes ``w`` (no validation; for hot loops)."""
    u, v = unit_rotation_basis(w)
    scale = np.asarray(dipole_strength, dtype=float) * np.exp(1j * np.asarray(phase, dtype=float))
    return scale[..., None] * (u + 1j * v)


def rotating_dipole(t, dipole_strength, axis, freq_hz, phase=0.0):
    """Instantaneous moment m(t) = Re(m_tilde exp(-i 2 pi f t)) [A m^2], shape (..., 3)."""
    m_tilde = rotating_dipole_phasor(dipole_strength, axis, phase)
    rotation = np.exp(-2j * np.pi * np.asarray(freq_hz, dtype=float) * np.asarray(t, dtype=float))
    return np.real(m_tilde * rotation[..., None])


def dipole_field(p, m):
    """Field B(p) = mu0/(4 pi) (3 n (n.m) - m)/rho^3 [T] of a point dipole ``m`` (real or complex,
    (..., 3)) at offset ``p`` (..., 3) from the dipole, n = p/rho."""
    p = np.asarray(p, dtype=float)
    rho = np.linalg.norm(p, axis=-1, keepdims=True)
    n = p / rho
    n_dot_m = np.sum(n * m, axis=-1, keepdims=True)
    return MU0 / (4.0 * np.pi) * (3.0 * n * n_dot_m - m) / rho**3


def dipole_field_gradient(p, m):
    """Gradient G[..., i, j] = d B_j / d p_i [T/m] of the field of dipole ``m`` at offset ``p``.

    G_ij = 3 mu0/(4 pi rho^5) (delta_ij (p.m) + p_j m_i + p_i m_j - 5 p_i p_j (p.m)/rho^2); symmetric
    and traceless (the field is curl- and divergence-free outside the source).
    """
    p = np.asarray(p, dtype=float)
    rho2 = np.sum(p * p, axis=-1)[..., None, None]
    p_dot_m = np.sum(p * m, axis=-1)[..., None, None]
    pi_ = p[..., :, None]
    pj = p[..., None, :]
    mi = m[..., :, None]
    mj = m[..., None, :]
    eye = np.eye(3)
    return (3.0 * MU0 / (4.0 * np.pi) / rho2**2.5) * (
        eye * p_dot_m + pj * mi + pi_ * mj - 5.0 * pi_ * pj * p_dot_m / rho2)
