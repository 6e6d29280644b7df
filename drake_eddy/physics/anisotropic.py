"""Anisotropic induced-dipole truth model for nonspherical objects (an approximation; pure numpy).

A conducting body in a uniform time-harmonic field B is modelled by its induced moment in its body
frame B: m_s = (4 pi r_eq^3 / mu0) diag(beta_x, beta_y, beta_z) B_B, with r_eq the radius of the sphere
of equal volume. Each principal polarizability is the sphere's, rescaled for an equivalent ellipsoid
(semi-axes a_x, a_y, a_z of the object's volume and proportions):

    beta_i(X) = c_i beta(kappa_i X),   c_i = (2/3) / (1 - N_i),   kappa_i = a_j a_k / r_eq^2,

with N_i the ellipsoid's demagnetizing factors (sum 1) and X = 2 pi f mu0 sigma r_eq^2. c_i makes the
high-frequency (perfectly diamagnetic) limit that of the ellipsoid, -V/(1 - N_i) per unit H; kappa_i
scales the eddy-current relaxation by the area of the current loops in the plane normal to axis i.
For a sphere N_i = 1/3 and kappa_i = 1: the model is then exactly the sphere's (``wrench_model``).
Force and torque follow from the same point-dipole averages; an anisotropic moment is not parallel
to the field, which gives the alignment torque a sphere cannot have. This is an engineering
approximation (equivalent ellipsoid, one relaxation mode per axis), not a solution of the eddy-current
problem in a cylinder or cuboid; it keeps the far-field scalings and the symmetries right.
"""

from dataclasses import dataclass

import numpy as np
from scipy.integrate import quad

from drake_eddy.physics.dipole import MU0, check_nonnegative
from drake_eddy.physics.wrench_model import induced_wrench, polarizability_of_x


def demagnetizing_factors(semi_axes):
    """N (3,) of an ellipsoid with semi-axes (a, b, c) [m]: N_i = (abc/2) int_0^inf ds /
    ((s + a_i^2) sqrt((s + a^2)(s + b^2)(s + c^2))); they sum to 1 (a sphere: 1/3 each)."""
    a = np.asarray(semi_axes, dtype=float)
    if a.shape != (3,) or np.any(~np.isfinite(a)) or np.any(a <= 0):
        raise ValueError(f"semi_axes must be 3 positive numbers, got {semi_axes!r}")
    if np.allclose(a, a[0], rtol=0, atol=0):
        return np.full(3, 1.0 / 3.0)
    scale = a.max()
    a = a / scale  # dimensionless integral
    product = a.prod()

    def factor(i):
        integrand = lambda s: 1.0 / ((s + a[i] ** 2) * np.sqrt(np.prod(s + a**2)))
        value, _ = quad(integrand, 0.0, np.inf, limit=200, epsabs=0, epsrel=1e-12)
        return 0.5 * product * value

    return np.array([factor(i) for i in range(3)])


@dataclass(frozen=True)
class EquivalentEllipsoid:
    """The anisotropic polarizability of a body: equivalent-ellipsoid ``semi_axes`` [m] (body frame),
    with ``gains`` c_i and ``relaxation`` kappa_i (see the module docstring)."""
    semi_axes: np.ndarray
    gains: np.ndarray
    relaxation: np.ndarray

    @staticmethod
    def of_semi_axes(semi_axes):
        a = np.asarray(semi_axes, dtype=float)
        n = demagnetizing_factors(a)
        r_eq = np.cbrt(a.prod())
        relaxation = np.array([a[1] * a[2], a[0] * a[2], a[0] * a[1]]) / r_eq**2
        return EquivalentEllipsoid(a, (2.0 / 3.0) / (1.0 - n), relaxation)

    @staticmethod
    def of_box(lx, ly, lz):
        """The ellipsoid of a box's proportions and volume (semi-axes (6/pi)^(1/3) l/2)."""
        return EquivalentEllipsoid.of_semi_axes(np.cbrt(6.0 / np.pi) * 0.5 * np.array([lx, ly, lz]))

    @staticmethod
    def of_cylinder(radius, length):
        """The ellipsoid of a cylinder's (axis along z) proportions and volume (semi-axes (3/2)^(1/3) x
        (r, r, L/2))."""
        return EquivalentEllipsoid.of_semi_axes(np.cbrt(1.5) * np.array([radius, radius, 0.5 * length]))

    @property
    def equivalent_radius(self):
        """r_eq [m], the radius of the sphere of the same volume."""
        return float(np.cbrt(np.prod(self.semi_axes)))

    def polarizabilities(self, freq_hz, conductivity):
        """(beta_x, beta_y, beta_z) (..., 3) complex, in the body frame."""
        x = 2.0 * np.pi * np.asarray(freq_hz, float) * MU0 * conductivity * self.equivalent_radius**2
        return self.gains * polarizability_of_x(np.asarray(x)[..., None] * self.relaxation)


def anisotropic_wrench_multi(p, axes, dipole_strengths, freqs_hz, R_WB, ellipsoid, conductivity, phases=None):
    """Truth wrench [tau; f] (6) on a body with polarizability ``ellipsoid`` (EquivalentEllipsoid) and
    orientation ``R_WB`` (3x3) from S sources: ``p`` (S, 3) body centre minus source centres, ``axes``
    (S, 3), strengths and frequencies (S,), ``conductivity`` [S/m]. Torque about the body centre, world
    frame; same-frequency sources interfere as in ``wrench_model.induced_dipole_wrench_multi``."""
    sigma = float(check_nonnegative("conductivity", conductivity))
    R = np.asarray(R_WB, dtype=float).reshape(3, 3)
    scale = 4.0 * np.pi * ellipsoid.equivalent_radius**3 / MU0
    f = np.asarray(freqs_hz, dtype=float)
    phases = np.zeros_like(f) if phases is None else np.asarray(phases, dtype=float)

    def moment(freq, b):
        beta = ellipsoid.polarizabilities(freq, sigma)
        return scale * ((b @ R) * beta) @ R.T  # R diag(beta) R^T b

    return induced_wrench(np.asarray(p, float), np.asarray(axes, float), np.asarray(dipole_strengths, float), f,
                          phases, moment)
