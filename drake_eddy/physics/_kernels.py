"""The truth model's wrench on a sphere as one compiled loop (``wrench_model.induced_dipole_wrench_unchecked``
for a single object: p (S, 3), scalar radius and conductivity, one spin vector).

Why compiled: the simulator evaluates the truth wrench at every plant step for one object and one to four
sources, so the numpy composition (``induced_wrench`` with ``sphere_moment_function``: about 150 numpy
calls on arrays of 3 to 9 numbers) spends its time in per-call overhead, about 0.3 ms; the same formulas
as scalar loops compiled by numba take a few microseconds. It is the same model, step for step: field
and gradient phasors of each rotating source (``dipole.dipole_field``, ``dipole.dipole_field_gradient``
with ``dipole.unit_rotating_dipole_phasor``), sources summed per distinct frequency (``frequency_groups``,
a static group real), the induced moment from the polarizability (``polarizability_of_x``; with spin the
three parts of ``spin_split`` at their own signed frequencies, ``spinning_response``) and the phasor
averages of force and torque (``induced_wrench``). tests/physics/test_wrench_model.py holds the two
equal on random sources, frequencies (static, repeated, in the series range) and spins.

Without numba the same source runs as plain Python (correct, slower): numba is a dependency, the
fallback only keeps an unusual install working. Compiled once and cached on disk (numba ``cache=True``).
"""

import cmath
import math

import numpy as np

try:
    from numba import njit
except ImportError:  # pragma: no cover - numba is a declared dependency
    def njit(*args, **kwargs):
        return args[0] if args and callable(args[0]) else (lambda function: function)

_MU0 = 4e-7 * np.pi  # = dipole.MU0 (numba freezes module globals as constants)
_SERIES_BELOW_X = 0.01  # = wrench_model._SERIES_BELOW_X
_SQRT_HALF = math.sqrt(0.5)


@njit(cache=True, inline="always")
def _polarizability(x):
    """beta at a signed dimensionless frequency x (``wrench_model.polarizability_of_signed_x``)."""
    a = abs(x)
    if a < _SERIES_BELOW_X:
        z = 1j * a
        beta = z / 30.0 + z**2 / 315.0 + z**3 / 3150.0 + z**4 / 31185.0
    else:
        z2 = 1j * a
        kr = cmath.sqrt(z2)
        e = cmath.exp(2j * kr)
        cot = 1j * (e + 1.0) / (e - 1.0)
        beta = -0.5 * (1.0 - 3.0 / z2 + 3.0 * cot / kr)
    return beta.conjugate() if x < 0.0 else beta


@njit(cache=True)
def truth_wrench(p, axes, m, f, phases, radius, conductivity, spin, out):
    """The time-averaged wrench [tau; f] (6,) into ``out`` on a sphere of ``radius`` [m] and
    ``conductivity`` [S/m] spinning at ``spin`` (3,) [rad/s] from S rotating sources: ``p`` (S, 3) the
    sphere centre minus each source [m] (nonzero), ``axes`` (S, 3) nonzero, ``m`` (S,) [A m^2], ``f`` (S,)
    [Hz] >= 0, ``phases`` (S,) [rad]. Unchecked inputs, float64."""
    count = p.shape[0]
    k_field = _MU0 / (4.0 * np.pi)
    fields = np.zeros((count, 3), dtype=np.complex128)
    gradients = np.zeros((count, 3, 3), dtype=np.complex128)
    mt = np.zeros(3, dtype=np.complex128)
    for k in range(count):
        norm = math.sqrt(axes[k, 0] ** 2 + axes[k, 1] ** 2 + axes[k, 2] ** 2)
        w0, w1, w2 = axes[k, 0] / norm, axes[k, 1] / norm, axes[k, 2] / norm
        if abs(w0) > _SQRT_HALF:  # dipole.unit_rotation_basis: u from world y near x, else from world x
            r0, r1 = 0.0, 1.0
        else:
            r0, r1 = 1.0, 0.0
        dot = r0 * w0 + r1 * w1
        u0, u1, u2 = r0 - w0 * dot, r1 - w1 * dot, -w2 * dot
        un = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
        u0, u1, u2 = u0 / un, u1 / un, u2 / un
        v0, v1, v2 = w1 * u2 - w2 * u1, w2 * u0 - w0 * u2, w0 * u1 - w1 * u0
        scale = m[k] * cmath.exp(1j * phases[k])
        mt[0], mt[1], mt[2] = scale * (u0 + 1j * v0), scale * (u1 + 1j * v1), scale * (u2 + 1j * v2)
        px, py, pz = p[k, 0], p[k, 1], p[k, 2]
        rho2 = px * px + py * py + pz * pz
        rho = math.sqrt(rho2)
        n0, n1, n2 = px / rho, py / rho, pz / rho
        n_dot_m = n0 * mt[0] + n1 * mt[1] + n2 * mt[2]
        rho3 = rho**3
        fields[k, 0] = k_field * (3.0 * n0 * n_dot_m - mt[0]) / rho3
        fields[k, 1] = k_field * (3.0 * n1 * n_dot_m - mt[1]) / rho3
        fields[k, 2] = k_field * (3.0 * n2 * n_dot_m - mt[2]) / rho3
        p_dot_m = px * mt[0] + py * mt[1] + pz * mt[2]
        c = 3.0 * _MU0 / (4.0 * np.pi) / rho2**2.5
        for i in range(3):
            for j in range(3):
                g = (p_dot_m if i == j else 0.0) + p[k, j] * mt[i]
                gradients[k, i, j] = c * (g + p[k, i] * mt[j] - 5.0 * p[k, i] * p[k, j] * p_dot_m / rho2)
    x_per_hz = 2.0 * np.pi * _MU0 * conductivity * radius**2
    scale_m = 4.0 * np.pi * radius**3 / _MU0
    rate = math.sqrt(spin[0] ** 2 + spin[1] ** 2 + spin[2] ** 2)
    shift = rate / (2.0 * np.pi)
    if rate > 0.0:
        s0, s1, s2 = spin[0] / rate, spin[1] / rate, spin[2] / rate
    else:
        s0, s1, s2 = 0.0, 0.0, 1.0
    for k in range(6):
        out[k] = 0.0
    done = np.zeros(count, dtype=np.bool_)
    b = np.zeros(3, dtype=np.complex128)
    g = np.zeros((3, 3), dtype=np.complex128)
    moment = np.zeros(3, dtype=np.complex128)
    for _ in range(count):  # the frequency groups, lowest frequency first (as np.unique orders them)
        first = -1
        for k in range(count):
            if not done[k] and (first < 0 or f[k] < f[first]):
                first = k
        if first < 0:
            break
        freq = f[first]
        b[:] = 0.0
        g[:, :] = 0.0
        for k in range(count):
            if not done[k] and f[k] == freq:
                done[k] = True
                for i in range(3):
                    b[i] += fields[k, i]
                    for j in range(3):
                        g[i, j] += gradients[k, i, j]
        if freq == 0.0:  # static sources: the real field
            for i in range(3):
                b[i] = b[i].real
                for j in range(3):
                    g[i, j] = g[i, j].real
        if rate > 0.0:  # spin_split and spinning_response
            s_dot_b = s0 * b[0] + s1 * b[1] + s2 * b[2]
            par0, par1, par2 = s0 * s_dot_b, s1 * s_dot_b, s2 * s_dot_b
            x0, x1, x2 = (1j * (s1 * b[2] - s2 * b[1]), 1j * (s2 * b[0] - s0 * b[2]), 1j * (s0 * b[1] - s1 * b[0]))
            beta_par = scale_m * _polarizability(freq * x_per_hz)
            beta_co = scale_m * _polarizability((freq - shift) * x_per_hz)
            beta_ctr = scale_m * _polarizability((freq + shift) * x_per_hz)
            moment[0] = beta_par * par0 + beta_co * (0.5 * (b[0] - par0 + x0)) + beta_ctr * (0.5 * (b[0] - par0 - x0))
            moment[1] = beta_par * par1 + beta_co * (0.5 * (b[1] - par1 + x1)) + beta_ctr * (0.5 * (b[1] - par1 - x1))
            moment[2] = beta_par * par2 + beta_co * (0.5 * (b[2] - par2 + x2)) + beta_ctr * (0.5 * (b[2] - par2 - x2))
        else:
            beta = scale_m * _polarizability(freq * x_per_hz)
            for i in range(3):
                moment[i] = beta * b[i]
        weight = 0.5 if freq > 0.0 else 1.0
        cb0, cb1, cb2 = b[0].conjugate(), b[1].conjugate(), b[2].conjugate()
        out[0] += weight * (moment[1] * cb2 - moment[2] * cb1).real
        out[1] += weight * (moment[2] * cb0 - moment[0] * cb2).real
        out[2] += weight * (moment[0] * cb1 - moment[1] * cb0).real
        for i in range(3):
            force = 0.0j
            for j in range(3):
                force += moment[j] * g[i, j].conjugate()
            out[3 + i] += weight * force.real


# --- The ideal marker sensor's frame, and the quaternion arithmetic it needs (the compiled twins of
# geometry.quaternion_multiply, quaternion_of_rotation_vector, quaternion_interpolate and
# canonical_quaternion, which stay pure Python for the layers that must not load numba) ---

@njit(cache=True)
def quaternion_product(aw, ax, ay, az, bw, bx, by, bz):
    """The Hamilton product a * b (the rotation R_a R_b) as a tuple (w, x, y, z)."""
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


@njit(cache=True)
def quaternion_exp(x, y, z):
    """The unit quaternion of exp([r]x), r = (x, y, z) [rad]."""
    angle = math.sqrt(x * x + y * y + z * z)
    k = math.sin(0.5 * angle) / angle if angle > 1e-8 else 0.5 - angle * angle / 48.0
    return math.cos(0.5 * angle), k * x, k * y, k * z


@njit(cache=True)
def quaternion_normalised(w, x, y, z, sign):
    scale = sign / math.sqrt(w * w + x * x + y * y + z * z)
    return scale * w, scale * x, scale * y, scale * z


@njit(cache=True)
def quaternion_slerp(w0, x0, y0, z0, w1, x1, y1, z1, s):
    """The unit quaternion of exp(s log(R_1 R_0^T)) R_0 (the shortest way; either sign of either input)."""
    # d = q1 * conj(q0), the rotation R_1 R_0^T, on the branch w >= 0 (the log's angle in [0, pi])
    dw = w1 * w0 + x1 * x0 + y1 * y0 + z1 * z0
    dx = -w1 * x0 + x1 * w0 - y1 * z0 + z1 * y0
    dy = -w1 * y0 + x1 * z0 + y1 * w0 - z1 * x0
    dz = -w1 * z0 - x1 * y0 + y1 * x0 + z1 * w0
    if dw < 0.0:
        dw, dx, dy, dz = -dw, -dx, -dy, -dz
    sine = math.sqrt(dx * dx + dy * dy + dz * dz)  # sin of half the angle
    half = math.atan2(sine, dw)
    k = math.sin(s * half) / sine if sine > 1e-12 else s
    pw, px, py, pz = quaternion_product(math.cos(s * half), k * dx, k * dy, k * dz, w0, x0, y0, z0)
    return quaternion_normalised(pw, px, py, pz, 1.0)


@njit(cache=True)
def marker_frame(p, q, memory, t, step, draws, sigma_p, sigma_r, axes, truth, measured):
    """The ideal marker sensor's frame at time ``t`` (systems.marker_sensor.MarkerSensor): the pose p (3,)
    [m], q (4,) of the plant's held state, interpolated with the discrete plant's ``step`` [s] (> 0) from
    ``memory`` [t_m, p (3), q (4)], the pose at its last step t_m (-inf: none; ``step`` 0: no
    interpolation): p_m + s (p - p_m) and the geodesic exp(s log(R R_m^T)) R_m, s = (t - t_m) / step in
    [0, 1]. Into ``truth`` (7,) [p, q]; into ``measured`` (7,) the same with the frame's noise when
    ``draws`` (6,) are given (empty: none): R composed with exp([sigma_r axes * draws[:3]]x) (world
    frame), p + sigma_p draws[3:]. Quaternions normalised with w >= 0."""
    px, py, pz = p[0], p[1], p[2]
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    if step > 0.0 and math.isfinite(memory[0]):
        s = min(max((t - memory[0]) / step, 0.0), 1.0)
        px, py, pz = (memory[1] + s * (px - memory[1]), memory[2] + s * (py - memory[2]),
                      memory[3] + s * (pz - memory[3]))
        qw, qx, qy, qz = quaternion_slerp(memory[4], memory[5], memory[6], memory[7], qw, qx, qy, qz, s)
    tw, tx, ty, tz = quaternion_normalised(qw, qx, qy, qz, 1.0 if qw >= 0.0 else -1.0)
    truth[0], truth[1], truth[2], truth[3], truth[4], truth[5], truth[6] = px, py, pz, tw, tx, ty, tz
    if draws.shape[0] == 6:
        if sigma_r > 0.0:
            nw, nx, ny, nz = quaternion_exp(sigma_r * axes[0] * draws[0], sigma_r * axes[1] * draws[1],
                                            sigma_r * axes[2] * draws[2])
            qw, qx, qy, qz = quaternion_product(nw, nx, ny, nz, qw, qx, qy, qz)
        px, py, pz = px + sigma_p * draws[3], py + sigma_p * draws[4], pz + sigma_p * draws[5]
    mw, mx, my, mz = quaternion_normalised(qw, qx, qy, qz, 1.0 if qw >= 0.0 else -1.0)
    measured[0], measured[1], measured[2], measured[3], measured[4], measured[5], measured[6] = (px, py, pz, mw, mx,
                                                                                                 my, mz)
