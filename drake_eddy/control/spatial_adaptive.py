"""Samples for estimating the free object's radius and conductivity in six degrees of freedom (pure numpy).

The planar estimator's windows (systems.adaptive_estimator), for the free object: rotation separates r
from sigma (physics.md section 2: the translational acceleration tells X = 2 pi f mu0 sigma r^2 given the
density, the angular one g(X) / r^2), so the windows carry all six components [alpha; a] and both
parameters are estimated.

Records, one every coil period (the interval just ended had one set of dipoles): the time, the
object's estimated position p [m] and orientation R_WB (quaternion), its accumulated rotation vector
theta [rad] (world frame: theta_j = theta_(j-1) + log(R_j R_(j-1)^T), the integral of w dt; a rotation
never wraps, and a pose's noise n_j enters theta_j as n_j - n_0, it does not accumulate), and per
frequency slot the coils' continuous-model wrench basis at that pose: the wrench of the coils at
frequency f is r^3 (beta'(X_f) A_f + beta''(X_f) B_f) (control.adaptive.wrench_basis; coils at the same
frequency add their bases: the continuous model adds their wrenches).

Window samples: ``window`` windows ``stride`` rows apart, each 2 ``baseline`` rows long; a window's
measured acceleration is the second difference of [theta; p] over half its length h,
(x(t2) - 2 x(t1) + x(t0)) / h^2 (exact for piecewise-constant accelerations, with the triangle kernel of
adaptive_estimator.window_kernel on the model side), in the order [alpha; a] of the wrench [tau; f]
and of physics.mass_model.MassModel.sphere. For a sphere the Euler equation has no gyroscopic term, so
I alpha = tau; theta's second difference is the kernel-weighted mean of alpha up to the commutator of
the rotations within one record (|w|^2 dt^2: 3e-4 rad/s^2 at 20 deg/s, far below a coil's torque).
"""

import numpy as np

from drake_eddy.control.adaptive import WindowSamples, window_kernel
from drake_eddy.physics.geometry import matrix_of_quaternion, quaternion_of_matrix, rotation_vector
from drake_eddy.physics.wrench_model import canonical_values_from_beta, continuous_wrench_from_canonical

HEAD = 12
"""A record's leading fields: [valid, t, p (3), q (4), theta (3)]."""
SLOT = 13
"""A frequency slot's fields: [f_hz, A (6), B (6)]."""
RECORD_VALID, RECORD_TIME = 0, 1
"""Indices of a record's validity flag and time [s]."""
_VALID, _T, _P, _Q, _THETA = RECORD_VALID, RECORD_TIME, slice(2, 5), slice(5, 9), slice(9, 12)


def record_size(slots):
    """Numbers in one record with ``slots`` frequency slots."""
    return HEAD + SLOT * int(slots)


def _slot_fields(record, slots):
    """(frequencies (..., S), A (..., S, 6), B (..., S, 6)) views of records (..., record_size)."""
    body = record[..., HEAD:HEAD + SLOT * slots].reshape(record.shape[:-1] + (slots, SLOT))
    return body[..., 0], body[..., 1:7], body[..., 7:13]


def spatial_record(t, valid, p, R, previous, strengths, axes, freqs, coil_positions, slots):
    """One record (record_size(slots),) at time ``t`` [s] for the estimate (``p`` [m], ``R`` R_WB), after
    the record ``previous`` (None: the first; theta starts at zero), for the active dipoles held over the
    interval just ended: ``strengths`` M [A m^2] (N,), unit ``axes`` (N, 3), ``freqs`` [Hz] (N,) of the
    coils at ``coil_positions`` (N, 3) [m] (inactive coils: M = 0). Coils at one frequency share a
    slot; more distinct frequencies than ``slots`` raise ValueError. ``valid`` False marks the record
    unusable (a stale or non-finite estimate)."""
    row = np.zeros(record_size(slots))
    row[_VALID], row[_T] = float(bool(valid)), t
    p, R = np.asarray(p, dtype=float), np.asarray(R, dtype=float)
    row[_P], row[_Q] = p, quaternion_of_matrix(R)
    if previous is not None:
        R_prev = matrix_of_quaternion(previous[_Q])
        row[_THETA] = previous[_THETA] + rotation_vector(R @ R_prev.T)
    f_slots, a_slots, b_slots = _slot_fields(row, slots)
    active = np.flatnonzero(np.asarray(strengths, dtype=float) > 0)
    frequencies = sorted({float(freqs[k]) for k in active})
    if len(frequencies) > slots:
        raise ValueError(f"slots: {len(frequencies)} distinct frequencies {frequencies} do not fit in {slots} slots")
    for k in active:
        offset = p - np.asarray(coil_positions[k], dtype=float)
        rho = np.linalg.norm(offset)
        if rho == 0:
            continue
        n, axis = offset / rho, np.asarray(axes[k], dtype=float) / np.linalg.norm(axes[k])
        i = frequencies.index(float(freqs[k]))
        f_slots[i] = freqs[k]
        a_slots[i] += continuous_wrench_from_canonical(n, axis, canonical_values_from_beta(rho, strengths[k], 1.0, 1.0))
        b_slots[i] += continuous_wrench_from_canonical(n, axis, canonical_values_from_beta(rho, strengths[k], 1.0, 1j))
    return row


def spatial_records(times, positions, rotations, valid, strengths, axes, freqs, coil_positions, slots):
    """Records (T, record_size) of a whole log: ``times`` (T,) [s], positions (T, 3), rotations (T, 3, 3),
    ``valid`` (T,) bool, and per time the held dipoles' ``strengths`` (T, N), ``axes`` (T, N, 3), ``freqs``
    (T, N) (for a sweep's batch identification from a run's log; the estimator records the same online)."""
    records, previous = [], None
    for k in range(len(times)):
        previous = spatial_record(times[k], valid[k], positions[k], rotations[k], previous, strengths[k], axes[k],
                                  freqs[k], coil_positions, slots)
        records.append(previous)
    return np.array(records).reshape(len(times), record_size(slots))


def spatial_window_samples(records, slots, window, baseline_rows, stride_rows, phase=0):
    """The control.adaptive.WindowSamples (acceleration [alpha; a] (K, 6), frequencies (K, F), basis
    (K, F, 6) each, no known wrench) of ``records`` (R, record_size(slots); oldest first), the newest
    window first (module docstring), or None when no window is usable. The newest window ends ``phase``
    rows before the newest record (the estimator anchors its windows to a fixed grid of records, so
    that a window, once complete, stays the same sample). A window is used when all its records are
    valid with increasing times and its dipoles were on for at least half its intervals."""
    records = np.asarray(records, dtype=float)
    b = int(baseline_rows)
    accelerations, bases = [], []
    for i in range(int(window)):
        end = len(records) - 1 - int(phase) - i * int(stride_rows)
        start = end - 2 * b
        if start < 0:
            break
        rows = records[start:end + 1]
        t = rows[:, _T]
        if not np.all(rows[:, _VALID] > 0) or not np.all(np.diff(t) > 0):
            continue
        f, a, bb = _slot_fields(rows[1:], slots)  # (R-1, S), (R-1, S, 6): each interval's dipoles
        on = np.any(f > 0, axis=1)
        if on.mean() < 0.5:
            continue
        kernel = window_kernel(t, t[0], t[b], t[-1])
        h2 = (0.5 * (t[-1] - t[0])) ** 2
        x = np.concatenate([rows[:, _THETA], rows[:, _P]], axis=1)  # [theta; p]: the [alpha; a] order
        accelerations.append((x[-1] - 2.0 * x[b] + x[0]) / h2)
        frequencies = np.unique(f[f > 0])
        weighted = kernel[:, None, None] / h2
        bases.append([(u, np.sum(np.where((f == u)[..., None], a, 0.0) * weighted, axis=(0, 1)),
                       np.sum(np.where((f == u)[..., None], bb, 0.0) * weighted, axis=(0, 1))) for u in frequencies])
    if not accelerations:
        return None
    width = max(len(parts) for parts in bases)
    freq = np.zeros((len(bases), width))
    basis_a, basis_b = np.zeros((len(bases), width, 6)), np.zeros((len(bases), width, 6))
    for k, parts in enumerate(bases):
        for j, (u, a_sum, b_sum) in enumerate(parts):
            freq[k, j], basis_a[k, j], basis_b[k, j] = u, a_sum, b_sum
    return WindowSamples(acceleration=np.array(accelerations), freq_hz=freq, basis=(basis_a, basis_b),
                         known=np.zeros((len(bases), 6)))


def spatial_adaptive_weights(position_noise_m, rotation_noise_rad, baseline):
    """Loss weights (6,) for the window accelerations [alpha (3); a (3)]: their inverse noise variances.
    A second difference of poses with noise sigma over a half-window ``baseline`` h [s] has noise
    sqrt(6) sigma / h^2 (the smoothed poses are quieter, so this is conservative)."""
    position = max(float(position_noise_m), 1e-6)
    rotation = max(float(rotation_noise_rad), 1e-5)
    scale = np.sqrt(6.0) / baseline**2
    return 1.0 / (scale * np.array([rotation] * 3 + [position] * 3)) ** 2
