"""Eddy-current force and torque on a conducting sphere near rotating dipole sources (pure numpy).

Three models (physics.md sections 2-4), all time-averaged over one rotation and all returning the
wrench as a Drake SpatialForce vector ``[tau; f]`` (..., 6) in the world frame, torque about the sphere
centre, SI units (N m, N):

- ``induced_dipole_wrench`` / ``induced_dipole_wrench_multi``: the truth model used by the simulator.
  The sphere carries the induced moment m_s = (4 pi r^3/mu0) beta(X) B of the classical polarizability;
  force and torque are the phasor averages of m_s . grad B and m_s x B. A spinning sphere
  (``angular_velocity``) responds to each circular component of the field at its own frequency in the
  sphere's frame (physics.md section 9, ``spin_split``).
- ``instantaneous_induced_dipole_wrench``: the same model's wrench at given times, not averaged: the
  beat of sources at different frequencies (measured on the rig in
  tests/physics/test_wrench_model.py::TestBeat: up to about 12 micrometres of raft motion).
- ``continuous_wrench``: the seed paper's continuous-position model (its Eqs. 2-16, f_theta = 0), the
  controller's belief, interpolating five canonical values from a pluggable canonical model.
- ``canonical_position_wrench``: the earlier three-mode model of Pham et al., defined only where the
  sphere sits at theta = 0, 90 or 180 degrees from the source's rotation axis.

Arguments: ``p`` is the sphere centre minus the source dipole centre [m] (..., 3); ``axis`` the
source's rotation axis (..., 3), normalised inside; ``dipole_strength`` M [A m^2] >= 0;
``freq_hz`` the rotation frequency f [Hz] >= 0; ``radius`` r [m] >= 0; ``conductivity`` sigma
[S/m] >= 0; ``angular_velocity`` [rad/s] (..., 3) the object's spin w_WB, world frame (None: at rest).
Leading batch dimensions broadcast. Invalid input raises ValueError naming the argument.

A source at f = 0 is static: the dipole Re(m_tilde) = M (u cos(phase) - v sin(phase)) (what
``dipole.rotating_dipole`` gives at every t, M u for phase 0), a real field, not a phasor. Its wrench
is the instantaneous (constant) one, m_s . grad B and m_s x B without the factor 1/2 of a phasor
average; it is zero unless the object spins (a nonmagnetic conductor ignores a static field at rest).
Translation is neglected: the object's speed v (mm/s) against the field pattern's w rho (m/s) changes
the induced field by v / (w rho) ~ 1e-4.
"""

from typing import Callable, NamedTuple

import numpy as np

from drake_eddy.physics import _kernels
from drake_eddy.physics.dipole import (
    MU0,
    check_finite,
    check_nonnegative,
    check_vector3,
    cross,
    dipole_field,
    dipole_field_gradient,
    unit,
    unit_rotating_dipole_phasor,
)

_SERIES_BELOW_X = 0.01  # below this X the closed form loses digits to cancellation; use the series


def dimensionless_frequency(freq_hz, radius, conductivity):
    """X = Omega mu0 sigma r^2 = 2 (r/delta)^2 (dimensionless), Omega = 2 pi f, delta the skin depth."""
    f = check_nonnegative("freq_hz", freq_hz)
    r = check_nonnegative("radius", radius)
    sigma = check_nonnegative("conductivity", conductivity)
    return 2.0 * np.pi * f * MU0 * sigma * r**2


def polarizability_of_x(x):
    """beta(X) = -1/2 [1 - 3/(kr)^2 + 3 cot(kr)/(kr)], (kr)^2 = i X, for X >= 0 (complex, same shape).

    beta' < 0 (repulsion), beta'' > 0 (drag along the rotation). For X < 0.01 the Taylor series
    beta = z/30 + z^2/315 + z^3/3150 + z^4/31185 (z = i X) replaces the closed form, whose terms of
    size 3/X cancel there.
    """
    x = check_nonnegative("X", x)
    small = x < _SERIES_BELOW_X
    z2 = 1j * np.where(small, 1.0, x)  # (kr)^2; placeholder 1 where the series is used
    kr = np.sqrt(z2)  # principal root: Im(kr) > 0, so exp(2 i kr) decays for large X
    e = np.exp(2j * kr)
    cot = 1j * (e + 1.0) / (e - 1.0)
    closed = -0.5 * (1.0 - 3.0 / z2 + 3.0 * cot / kr)
    zs = 1j * x
    series = zs / 30.0 + zs**2 / 315.0 + zs**3 / 3150.0 + zs**4 / 31185.0
    return np.where(small, series, closed)


def polarizability_of_signed_x(x):
    """beta at a signed dimensionless frequency X (any real, same shape): beta(X) for X >= 0 and
    conj(beta(-X)) for X < 0, the response of a real system to a field rotating the other way."""
    x = check_finite("X", x)
    beta = polarizability_of_x(np.abs(x))
    return np.where(x < 0, np.conj(beta), beta)


def spin_split(b, angular_velocity):
    """Split a field phasor ``b`` (..., 3) about the spin ``angular_velocity`` (..., 3) [rad/s].

    Returns (b_par, b_co, b_ctr, spin_rate): with s = angular_velocity / |angular_velocity|, b_par =
    s (s . b) keeps the source frequency w in the spinning object's frame; b_co = (b_perp + i s x b)/2
    rotates right-handed about s (with the spin) and appears there at w - spin_rate; b_ctr = (b_perp -
    i s x b)/2 rotates the other way and appears at w + spin_rate. b_par + b_co + b_ctr = b; spin_rate =
    |angular_velocity| (...) [rad/s]. Where the spin is zero, s is taken as z (the split is then arbitrary
    but all three parts see the same frequency)."""
    omega = np.asarray(angular_velocity, dtype=float)
    rate = np.sqrt(np.sum(omega * omega, axis=-1))
    s = np.where((rate > 0)[..., None], omega / np.where(rate > 0, rate, 1.0)[..., None], [0.0, 0.0, 1.0])
    b_par = s * np.sum(s * b, axis=-1, keepdims=True)
    b_perp = b - b_par
    s_cross_b = 1j * cross(s, b)
    return b_par, 0.5 * (b_perp + s_cross_b), 0.5 * (b_perp - s_cross_b), rate


def spinning_response(b, angular_velocity, freq_hz, beta_of_freq):
    """Induced-moment factor of a spinning object: beta_of_freq(f) b_par + beta_of_freq(f - Omega/2pi)
    b_co + beta_of_freq(f + Omega/2pi) b_ctr (``spin_split``). ``beta_of_freq``: signed frequencies [Hz]
    (3, ...) (the three parts' frequencies stacked first) -> polarizabilities (3, ...) that broadcast with
    b's parts; a negative frequency must give the complex conjugate."""
    b_par, b_co, b_ctr, rate = spin_split(b, angular_velocity)
    shift = rate / (2.0 * np.pi)
    beta = beta_of_freq(np.stack(np.broadcast_arrays(freq_hz + 0.0 * shift, freq_hz - shift, freq_hz + shift)))
    return beta[0] * b_par + beta[1] * b_co + beta[2] * b_ctr


def polarizability_derivative_of_x(x):
    """d beta / d X (complex, same shape) for X >= 0: with z = kr, z^2 = i X,
    d beta/dz = -1/2 [6/z^3 - 3 (z csc^2 z + cot z)/z^2] and dz/dX = i/(2 z); below X = 0.01 the
    derivative of the Taylor series, i (1/30 + 2 z/315 + 3 z^2/3150 + 4 z^3/31185) with z = i X."""
    x = check_nonnegative("X", x)
    small = x < _SERIES_BELOW_X
    z2 = 1j * np.where(small, 1.0, x)
    kr = np.sqrt(z2)
    e = np.exp(2j * kr)
    cot = 1j * (e + 1.0) / (e - 1.0)
    csc2 = 1.0 + cot**2
    dbeta_dz = -0.5 * (6.0 / kr**3 - 3.0 * (kr * csc2 + cot) / z2)
    closed = dbeta_dz * 1j / (2.0 * kr)
    zs = 1j * x
    series = 1j * (1.0 / 30.0 + 2.0 * zs / 315.0 + 3.0 * zs**2 / 3150.0 + 4.0 * zs**3 / 31185.0)
    return np.where(small, series, closed)


def polarizability(freq_hz, radius, conductivity):
    """Complex polarizability beta(X) of a conducting sphere (physics.md section 2)."""
    return polarizability_of_x(dimensionless_frequency(freq_hz, radius, conductivity))


class CanonicalValues(NamedTuple):
    """The five canonical components at distance rho (each an array of the broadcast batch shape).

    f_rho_0, f_rho_90 [N]: radial force at theta = 0 and 90 deg; f_phi_90 [N]: azimuthal force at
    90 deg; tau_rho_0 [N m]: radial torque at 0 deg; tau_theta_90 [N m]: polar torque at 90 deg.
    """
    f_rho_0: np.ndarray
    f_rho_90: np.ndarray
    f_phi_90: np.ndarray
    tau_rho_0: np.ndarray
    tau_theta_90: np.ndarray


CanonicalModel = Callable[..., CanonicalValues]
"""A canonical model: ``(rho, dipole_strength, freq_hz, radius, conductivity) -> CanonicalValues``."""


def canonical_values(rho, dipole_strength, freq_hz, radius, conductivity):
    """The truth (far-field induced-dipole) canonical values, closed form (physics.md section 2):

    F0 = mu0 M^2 r^3 / rho^7, T0 = mu0 M^2 r^3 / rho^6,
    f_rho_0 = -(3 beta'/(8 pi)) 2 F0, f_rho_90 = -(3 beta'/(8 pi)) 5 F0, f_phi_90 = (9 beta''/(8 pi)) F0,
    tau_rho_0 = (beta''/(4 pi)) T0, tau_theta_90 = (beta''/(2 pi)) T0.
    """
    r = check_nonnegative("radius", radius)
    return canonical_values_from_beta(rho, dipole_strength, r, polarizability(freq_hz, r, conductivity))


def canonical_values_from_beta(rho, dipole_strength, radius, beta):
    """The canonical values for a given polarizability ``beta`` (complex): every one is linear in beta'
    or beta'' and scales with r^3, which the adaptive estimator's derivatives in (r, sigma) use."""
    rho = check_nonnegative("rho", rho)
    if np.any(rho == 0):
        raise ValueError("rho must be > 0 (the sphere cannot sit at the dipole)")
    m = check_nonnegative("dipole_strength", dipole_strength)
    return canonical_values_unchecked(rho, m, np.asarray(radius, dtype=float), np.asarray(beta, dtype=complex))


def canonical_values_unchecked(rho, m, r, beta):
    """``canonical_values_from_beta`` without argument checks (float arrays, rho > 0, m >= 0; complex
    beta), for a caller that validated them (the allocator, every control step)."""
    t0 = MU0 * m**2 * r**3 / rho**6
    f0 = t0 / rho
    repulsion = -3.0 * beta.real / (8.0 * np.pi) * f0
    return CanonicalValues(
        f_rho_0=2.0 * repulsion,
        f_rho_90=5.0 * repulsion,
        f_phi_90=9.0 * beta.imag / (8.0 * np.pi) * f0,
        tau_rho_0=beta.imag / (4.0 * np.pi) * t0,
        tau_theta_90=beta.imag / (2.0 * np.pi) * t0,
    )


def induced_dipole_wrench_multi(p, axes, dipole_strengths, freqs_hz, radius, conductivity, phases=None,
                                angular_velocity=None):
    """Truth wrench [tau; f] (..., 6) on the sphere from S sources at once.

    ``p`` (..., S, 3): sphere centre minus each source centre; ``axes`` (..., S, 3); ``dipole_strengths``,
    ``freqs_hz`` and ``phases`` [rad] (..., S); ``angular_velocity`` (..., 3) [rad/s], world frame, the
    sphere's spin (None or zero: at rest, exactly the non-spinning model). Sources at the same frequency
    interfere: their field phasors (with the rotation phases of ``dipole.rotating_dipole_phasor``) add
    before the force and torque are formed. Sources at different frequencies add their time-averaged
    wrenches.

    Spin (physics.md section 9; exact within the point-dipole model): the total field phasor B of a
    frequency group (w = 2 pi f) splits about the spin axis s into B_par, B_co, B_ctr (``spin_split``);
    in the sphere's frame they appear at w, w - Omega and w + Omega, so m_s = (4 pi r^3/mu0) [beta(w) B_par
    + beta(w - Omega) B_co + beta(w + Omega) B_ctr] (beta at a negative frequency: the conjugate), all
    at w again in the world, and the phasor averages apply unchanged. A static source (f = 0, module
    docstring) gives a spinning sphere the eddy-current braking m_s x B, along s -(2 pi/15) sigma r^5
    Omega |B_perp|^2 for X = Omega mu0 sigma r^2 << 1.
    """
    p = check_vector3("p", p)
    if np.any(np.linalg.norm(p, axis=-1) == 0):
        raise ValueError("p must be nonzero: the sphere centre cannot sit at a dipole")
    axes = check_vector3("axis", axes)
    m = check_nonnegative("dipole_strength", dipole_strengths)
    f = check_nonnegative("freq_hz", freqs_hz)
    r = check_nonnegative("radius", radius)
    sigma = check_nonnegative("conductivity", conductivity)
    phases = np.zeros_like(f) if phases is None else check_finite("phases", phases)
    if angular_velocity is not None:
        angular_velocity = check_vector3("angular_velocity", angular_velocity, nonzero=False)
    return induced_dipole_wrench_unchecked(p, axes, m, f, r, sigma, phases, angular_velocity=angular_velocity)


def sphere_moment_function(r, sigma, angular_velocity=None):
    """``moment_of_field(freq_hz, B)`` of the sphere (radius ``r`` [m], conductivity ``sigma`` [S/m],
    spin ``angular_velocity`` (..., 3) [rad/s] world frame or None) for ``induced_wrench``: the induced
    moment phasor m_s (..., 3) [A m^2] for the field phasor B (..., 3) [T] at ``freq_hz``."""
    r = np.asarray(r, dtype=float)
    scale = 4.0 * np.pi * r**3 / MU0  # induced moment per unit beta and field
    x_per_hz = 2.0 * np.pi * MU0 * np.asarray(sigma, dtype=float) * r**2
    if angular_velocity is None or not np.any(angular_velocity):
        def moment(freq, b):
            return (scale * polarizability_of_x(freq * x_per_hz))[..., None] * b
    else:
        def moment(freq, b):
            beta = lambda f: (scale * polarizability_of_signed_x(f * x_per_hz))[..., None]
            return spinning_response(b, angular_velocity, freq, beta)
    return moment


def induced_dipole_wrench_unchecked(p, axes, m, f, r, sigma, phases, angular_velocity=None):
    """``induced_dipole_wrench_multi`` without argument checks, for a caller that validated its inputs
    (float arrays; p nonzero, axes nonzero, m, f, r, sigma >= 0, phases finite, angular_velocity finite
    (..., 3) or None): the simulator's per-step path. One object (p (S, 3), scalar r and sigma, spin (3,)
    or None) goes through the compiled form of the same model (``_kernels.truth_wrench``); batches through
    ``induced_wrench`` with ``sphere_moment_function``."""
    p, axes = np.asarray(p, dtype=float), np.asarray(axes, dtype=float)
    spin = _NO_SPIN if angular_velocity is None else np.asarray(angular_velocity, dtype=float)
    if p.ndim == 2 and axes.shape == p.shape and spin.shape == (3,) and np.ndim(r) == 0 and np.ndim(sigma) == 0:
        rows = (len(p),)
        m, f, phases = (np.ascontiguousarray(np.broadcast_to(x, rows) if np.shape(x) != rows else x, dtype=float)
                        for x in (m, f, phases))
        out = np.empty(6)
        _kernels.truth_wrench(np.ascontiguousarray(p), np.ascontiguousarray(axes), m, f, phases, float(r), float(sigma),
                              np.ascontiguousarray(spin), out)
        return out
    return induced_wrench(p, axes, m, f, phases, sphere_moment_function(r, sigma, angular_velocity))


_NO_SPIN = np.zeros(3)


def source_field_phasors(p, axes, m, phases):
    """Field and gradient phasors of S rotating sources at the object (unchecked inputs): B (..., S, 3)
    [T] and G (..., S, 3, 3) [T/m], G[..., i, j] = d B_j / d p_i."""
    w = axes / np.linalg.norm(axes, axis=-1, keepdims=True)
    m_tilde = unit_rotating_dipole_phasor(m, w, phases)  # (..., S, 3)
    return dipole_field(p, m_tilde), dipole_field_gradient(p, m_tilde)


def frequency_groups(f, field, gradient):
    """Yields (freq [Hz], B (..., 3), G (..., 3, 3)) per distinct source frequency: the summed field and
    gradient phasors of the sources at that frequency (which interfere with each other). A static group
    (freq 0) gets the real field and gradient (``Re`` of the phasors: the static dipoles' fields)."""
    f = np.broadcast_to(f, field.shape[:-1])
    for freq in np.unique(f):
        same = (f == freq)[..., None]
        b = np.sum(np.where(same, field, 0.0), axis=-2)
        g = np.sum(np.where(same[..., None], gradient, 0.0), axis=-3)
        if freq == 0:
            b, g = b.real.astype(complex), g.real.astype(complex)
        yield freq, b, g


def induced_wrench(p, axes, m, f, phases, moment_of_field):
    """Time-averaged wrench [tau; f] (..., 6) on an induced point dipole from S rotating sources
    (unchecked inputs as in ``induced_dipole_wrench_unchecked``). ``moment_of_field(freq, B)`` gives the
    induced moment phasor m_s (..., 3) for the total field phasor B (..., 3) of the sources at ``freq``:
    F_i = 1/2 Re(sum_j m_s,j conj(d_i B_j)), tau = 1/2 Re(m_s x conj(B)), summed over frequencies. The
    static group (freq 0: real B, real m_s) has no 1/2: F_i = sum_j m_s,j d_i B_j, tau = m_s x B."""
    field, gradient = source_field_phasors(p, axes, m, phases)
    wrench = 0.0
    for freq, b, g in frequency_groups(f, field, gradient):
        moment = moment_of_field(freq, b)
        weight = 0.5 if freq > 0 else 1.0
        force = weight * np.real(np.einsum("...j,...ij->...i", moment, np.conj(g)))
        torque = weight * np.real(cross(moment, np.conj(b)))
        wrench = wrench + np.concatenate([torque, force], axis=-1)
    return wrench + np.zeros(field.shape[:-2] + (6,))


def induced_dipole_wrench(p, axis, dipole_strength, freq_hz, radius, conductivity, angular_velocity=None):
    """Truth wrench [tau; f] (..., 6) on the sphere from one rotating source (physics.md section 2);
    ``angular_velocity`` (..., 3) [rad/s]: the sphere's spin, world frame (see
    ``induced_dipole_wrench_multi``; None or zero: at rest)."""
    p = np.asarray(p, dtype=float)[..., None, :]
    axis = np.asarray(axis, dtype=float)[..., None, :]
    m = np.asarray(dipole_strength, dtype=float)[..., None]
    f = np.asarray(freq_hz, dtype=float)[..., None]
    return induced_dipole_wrench_multi(p, axis, m, f, radius, conductivity, angular_velocity=angular_velocity)


def instantaneous_induced_dipole_wrench(t, p, axes, dipole_strengths, freqs_hz, radius, conductivity, phases=None,
                                        angular_velocity=None):
    """The truth model's instantaneous (not time-averaged) wrench [tau; f] (..., T, 6) at times ``t`` (T,)
    [s] on the sphere from S sources (arguments as ``induced_dipole_wrench_multi``; t = 0 is when source
    k's dipole is Re(m_tilde_k), as in ``dipole.rotating_dipole``).

    Method (steady state, exact within the point-dipole model): per frequency group k (the sources at
    f_k, whose fields add as phasors), the induced moment phasor m_k is the averaged model's (spin
    included), so m(t) = sum_k Re(m_k e^{-i w_k t}), B(t) = sum_k Re(B_k e^{-i w_k t}) and G(t) (the field
    gradient) likewise, a static group (f = 0) constant; then F_i(t) = sum_j m_j(t) dB_j/dp_i(t) and
    tau(t) = m(t) x B(t). Within a group the product oscillates at 2 f_k about the averaged wrench; between
    groups k != l the cross terms oscillate at |f_k - f_l| (the beat) and f_k + f_l and average to zero,
    so the mean over a common period of all sources is ``induced_dipole_wrench_multi``.
    """
    t = check_finite("t", t)
    if t.ndim != 1:
        raise ValueError(f"t must be a 1-D array of times, got shape {t.shape}")
    p = check_vector3("p", p)
    if np.any(np.linalg.norm(p, axis=-1) == 0):
        raise ValueError("p must be nonzero: the sphere centre cannot sit at a dipole")
    axes = check_vector3("axis", axes)
    m = check_nonnegative("dipole_strength", dipole_strengths)
    f = check_nonnegative("freq_hz", freqs_hz)
    r = check_nonnegative("radius", radius)
    sigma = check_nonnegative("conductivity", conductivity)
    phases = np.zeros_like(f) if phases is None else check_finite("phases", phases)
    if angular_velocity is not None:
        angular_velocity = check_vector3("angular_velocity", angular_velocity, nonzero=False)
    moment_of_field = sphere_moment_function(r, sigma, angular_velocity)
    field, gradient = source_field_phasors(p, axes, m, phases)
    moment_t = field_t = gradient_t = 0.0
    for freq, b, g in frequency_groups(f, field, gradient):
        rotation = np.exp(-2j * np.pi * freq * t)  # (T,)
        moment_t = moment_t + np.real(moment_of_field(freq, b)[..., None, :] * rotation[:, None])
        field_t = field_t + np.real(b[..., None, :] * rotation[:, None])
        gradient_t = gradient_t + np.real(g[..., None, :, :] * rotation[:, None, None])
    torque = cross(moment_t, field_t)
    force = np.einsum("...j,...ij->...i", moment_t, gradient_t)
    return np.concatenate([torque, force], axis=-1)


def spherical_frame(p, axis):
    """Spherical frame of the sphere about a source (seed Fig. 2).

    Returns (rho, theta, i_rho, i_theta, i_phi): rho = |p| [m], theta = atan2(|w x p|, w . p) in
    [0, pi], i_rho = p/rho, i_phi = (w x p)/|w x p|, i_theta = i_phi x i_rho. On the axis
    (theta = 0 or pi) i_phi and i_theta are undefined and returned as zero vectors.
    """
    p = check_vector3("p", p)
    rho = np.linalg.norm(p, axis=-1)
    if np.any(rho == 0):
        raise ValueError("p must be nonzero: the sphere centre cannot sit at the dipole")
    w = unit("axis", axis)
    w_cross_p = cross(w, p)
    s = np.linalg.norm(w_cross_p, axis=-1)
    theta = np.arctan2(s, np.sum(w * p, axis=-1))
    i_rho = p / rho[..., None]
    on_axis = s <= 1e-12 * rho
    i_phi = np.where(on_axis[..., None], 0.0, w_cross_p / np.where(on_axis, 1.0, s)[..., None])
    i_theta = cross(i_phi, i_rho)
    return rho, theta, i_rho, i_theta, i_phi


def continuous_wrench_from_canonical(n, axis, c, f_theta_correction=False):
    """The continuous model's wrench [tau; f] (..., 6) for unit direction ``n`` = p/rho (..., 3), unit
    rotation axis ``axis`` (..., 3) and canonical values ``c`` (CanonicalValues at that rho).

    With cos(theta) = w . n, i_phi sin(theta) = w x n and i_theta sin(theta) = cos(theta) n - w, the
    seed's Eqs. 2-16 are polynomials in w, smooth on the axis too:
    tau = (tau_rho_0 + tau_theta_90) cos(theta) n - tau_theta_90 w,
    f = [(f_rho_0 - f_rho_90)/2 (2 cos^2(theta) - 1) + (f_rho_0 + f_rho_90)/2] n + f_phi_90 (w x n).
    The allocator optimises over w with this form and its derivatives.
    """
    n = np.asarray(n, dtype=float)
    w = np.asarray(axis, dtype=float)
    values = (c.f_rho_0, c.f_rho_90, c.f_phi_90, c.tau_rho_0, c.tau_theta_90)
    if n.shape == (3,) == w.shape and all(np.ndim(v) == 0 for v in values):
        return _continuous_wrench_one(n.tolist(), w.tolist(), [float(v) for v in values], f_theta_correction)
    cos_t = (w[..., 0] * n[..., 0] + w[..., 1] * n[..., 1] + w[..., 2] * n[..., 2])[..., None]
    f0, f90 = np.asarray(c.f_rho_0)[..., None], np.asarray(c.f_rho_90)[..., None]
    t0, t90 = np.asarray(c.tau_rho_0)[..., None], np.asarray(c.tau_theta_90)[..., None]
    shape = np.broadcast_shapes(n.shape, w.shape, f0.shape)
    out = np.empty(shape[:-1] + (6,))
    out[..., :3] = (t0 + t90) * cos_t * n - t90 * w
    f_rho = 0.5 * (f0 - f90) * (2.0 * cos_t * cos_t - 1.0) + 0.5 * (f0 + f90)
    out[..., 3:] = f_rho * n + np.asarray(c.f_phi_90)[..., None] * cross(w, n)
    if f_theta_correction:
        # f_theta i_theta = -((f_rho_90 - f_rho_0)/6) sin(2 theta) i_theta = -((f90 - f0)/3) cos (cos n - w)
        out[..., 3:] -= (f90 - f0) / 3.0 * cos_t * (cos_t * n - w)
    return out


def _continuous_wrench_one(n, w, c, f_theta_correction):
    """``continuous_wrench_from_canonical`` of one direction and axis (lists of floats), the same operations
    in Python floats (a single wrench costs numpy more in calls than in arithmetic)."""
    f0, f90, f_phi, t0, t90 = c  # f_rho_0, f_rho_90, f_phi_90, tau_rho_0, tau_theta_90
    cos_t = w[0] * n[0] + w[1] * n[1] + w[2] * n[2]
    f_rho = 0.5 * (f0 - f90) * (2.0 * cos_t * cos_t - 1.0) + 0.5 * (f0 + f90)
    cross = (w[1] * n[2] - w[2] * n[1], w[2] * n[0] - w[0] * n[2], w[0] * n[1] - w[1] * n[0])
    torque = [(t0 + t90) * cos_t * n[i] - t90 * w[i] for i in range(3)]
    force = [f_rho * n[i] + f_phi * cross[i] for i in range(3)]
    if f_theta_correction:
        force = [force[i] - (f90 - f0) / 3.0 * cos_t * (cos_t * n[i] - w[i]) for i in range(3)]
    return np.array(torque + force)


def continuous_wrench(p, axis, dipole_strength, freq_hz, radius, conductivity, canonical=None,
                      f_theta_correction=False):
    """The seed's continuous-position model, wrench [tau; f] (..., 6) (physics.md section 3):

    f_rho = (c0 - c90)/2 cos(2 theta) + (c0 + c90)/2 with c0, c90 = f_rho_0, f_rho_90;
    f_phi = f_phi_90 sin(theta); tau_rho = tau_rho_0 cos(theta); tau_theta = tau_theta_90 sin(theta);
    f_theta = tau_phi = 0; f = f_rho i_rho + f_phi i_phi, tau = tau_rho i_rho + tau_theta i_theta.
    On the axis this is f = f_rho i_rho, tau = tau_rho i_rho. (Evaluated in the equivalent polynomial
    form of ``continuous_wrench_from_canonical``.)

    ``canonical``: canonical model ``(rho, M, f, r, sigma) -> CanonicalValues`` (default: the truth
    ``canonical_values``). ``f_theta_correction``: add the physical f_theta =
    -((f_rho_90 - f_rho_0)/6) sin(2 theta) along i_theta, which the published model omits (off by default).
    """
    p = check_vector3("p", p)
    rho = np.linalg.norm(p, axis=-1)
    if np.any(rho == 0):
        raise ValueError("p must be nonzero: the sphere centre cannot sit at the dipole")
    w = unit("axis", axis)
    canonical = canonical_values if canonical is None else canonical
    c = canonical(rho, dipole_strength, freq_hz, radius, conductivity)
    return continuous_wrench_from_canonical(p / rho[..., None], w, c, f_theta_correction)


CANONICAL_THETAS = (0.0, 0.5 * np.pi, np.pi)
"""The three canonical positions of Pham et al.'s model [rad]."""


def canonical_theta_error(p, axis):
    """Distance [rad] of theta from the nearest canonical angle (0, 90 or 180 deg), shape (...)."""
    _, theta, _, _, _ = spherical_frame(p, axis)
    return np.min(np.abs(theta[..., None] - np.asarray(CANONICAL_THETAS)), axis=-1)


def canonical_position_wrench(p, axis, dipole_strength, freq_hz, radius, conductivity, canonical=None,
                              tolerance_rad=1e-6):
    """The three-mode model of Pham et al. (physics.md section 4), wrench [tau; f] (..., 6).

    Defined only at theta = 0 (f = f_rho_0 i_rho, tau = tau_rho_0 i_rho), theta = 180 deg (tau reversed)
    and theta = 90 deg (f = f_rho_90 i_rho + f_phi_90 i_phi, tau = tau_theta_90 i_theta), where it equals
    the continuous model. Raises ValueError when any pose is more than ``tolerance_rad`` from canonical.
    """
    error = canonical_theta_error(p, axis)
    if np.any(error > tolerance_rad):
        raise ValueError(
            f"axis does not put the sphere at a canonical position (theta 0, 90 or 180 deg): "
            f"largest deviation {np.degrees(np.max(error)):.4g} deg > tolerance "
            f"{np.degrees(tolerance_rad):.4g} deg")
    return continuous_wrench(p, axis, dipole_strength, freq_hz, radius, conductivity, canonical=canonical)
