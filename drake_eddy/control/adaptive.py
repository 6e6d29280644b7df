"""Adaptive estimation of the object's radius and conductivity (physics.md section 8), pure numpy.

Parameters lambda = (r [m], sigma [S/m]). A batch of K samples holds, per control step k: the object
centre p[k] (world, (K, 3)), the measured generalized velocity before and after the step v0, v1
(K, nc), the step ``dt`` (K,) and the command that acted over it: the coil's dipole position (K, 3),
strength M (K,), unit axis (K, 3) and frequency (K,). The model is the controller's belief: the
continuous wrench model with lambda, and the mass matrix M(lambda) of a ``MassModel``.

    acceleration loss  L_a(lambda) = mean_k || (v1 - v0)/dt - M(lambda)^-1 w(p, lambda, eta) ||_Q^2
    force loss         L_f(lambda) = mean_k || M(lambda) (v1 - v0)/dt - w(p, lambda, eta) ||_Q^2

Structure: every continuous-model wrench is r^3 (beta'(X) A + beta''(X) B), with A and B fixed by the
geometry and the command (``wrench_basis``) and X = 2 pi f mu0 sigma r^2, so the residuals and their
derivatives in (r, sigma) are closed form (``residuals``). Optimisers: projected gradient with
backtracking (the paper's), heavy-ball momentum, Gauss-Newton, Newton (``online_step``); box bounds by
projection; and a batch identification with scipy's bounded least squares. Every online step can be guarded by the
information the samples hold (``radius_std``): without excitation the loss is flat up to noise, and a
gradient step would follow the noise.
"""

from dataclasses import dataclass

import numpy as np

from drake_eddy.physics.dipole import MU0
from drake_eddy.physics.mass_model import MassModel  # noqa: F401 (the estimator's mass model, re-exported)
from drake_eddy.physics.wrench_model import (
    canonical_values_from_beta,
    continuous_wrench_from_canonical,
    polarizability_derivative_of_x,
    polarizability_of_x,
)


@dataclass(frozen=True)
class Samples:
    """A batch of K samples (see the module docstring); arrays with leading dimension K."""
    p: np.ndarray
    v0: np.ndarray
    v1: np.ndarray
    dt: np.ndarray
    coil: np.ndarray
    strength: np.ndarray
    axis: np.ndarray
    freq_hz: np.ndarray

    def __len__(self):
        return len(self.dt)

    @property
    def acceleration(self):
        return (self.v1 - self.v0) / self.dt[:, None]


def wrench_basis(samples):
    """(A, B) (K, 6) with the continuous-model wrench = r^3 (beta' A + beta'' B) for every sample."""
    offset = samples.p - samples.coil
    rho = np.linalg.norm(offset, axis=1)
    n = offset / rho[:, None]
    axis = samples.axis / np.linalg.norm(samples.axis, axis=1, keepdims=True)
    a = continuous_wrench_from_canonical(n, axis, canonical_values_from_beta(rho, samples.strength, 1.0, 1.0))
    b = continuous_wrench_from_canonical(n, axis, canonical_values_from_beta(rho, samples.strength, 1.0, 1.0j))
    return a, b


def model_wrench(samples, radius, conductivity, basis=None):
    """The continuous-model wrench [tau; f] (K, 6) of every sample for lambda = (radius, conductivity)."""
    a, b = wrench_basis(samples) if basis is None else basis
    beta = polarizability_of_x(2.0 * np.pi * samples.freq_hz * MU0 * conductivity * radius**2)
    return radius**3 * (beta.real[:, None] * a + beta.imag[:, None] * b)


def window_kernel(times, start, middle, end):
    """Weights (R-1,) of the intervals [times[j-1], times[j]] in the second difference
    p(end) - 2 p(middle) + p(start) = sum_j weight_j a_j for piecewise-constant accelerations a_j
    (a triangle kernel: s - start before the middle, end - s after it; intervals outside get 0)."""
    a, b = times[:-1], times[1:]
    left = np.clip(np.minimum(b, middle) - np.maximum(a, start), 0, None)
    lo, hi = np.maximum(a, start), np.minimum(b, middle)
    weight_left = np.where(left > 0, 0.5 * ((hi - start) ** 2 - (lo - start) ** 2), 0.0)
    lo, hi = np.maximum(a, middle), np.minimum(b, end)
    right = np.clip(hi - lo, 0, None)
    weight_right = np.where(right > 0, 0.5 * ((end - lo) ** 2 - (end - hi) ** 2), 0.0)
    return weight_left + weight_right


@dataclass(frozen=True)
class WindowSamples:
    """Samples over time windows, as the online estimator forms them: per sample the measured
    ``acceleration`` (K, nc) (a kernel-weighted average, see AdaptiveEstimator), the rotation
    ``freq_hz`` (K,), the equally weighted wrench basis ``basis`` = (A, B) (K, 6) and a ``known``
    wrench (K, 6) not scaled by the parameters (the rig's water drag).

    Several frequencies in a window (coils driven at once at distinct frequencies, the 6-DOF stack):
    ``freq_hz`` (K, F) and the basis (K, F, 6), one slot per frequency (unused slots: frequency 0 and a
    zero basis); the model wrench is then the sum over the slots of r^3 (beta'(X_f) A_f + beta''(X_f) B_f)."""
    acceleration: np.ndarray
    freq_hz: np.ndarray
    basis: tuple
    known: np.ndarray

    def __len__(self):
        return len(self.freq_hz)


def residuals(samples, params, mass_model, loss="acceleration", basis=None):
    """(e (K, nc), de/dr (K, nc), de/dsigma (K, nc)) of the ``loss`` ("acceleration" or "force").
    For WindowSamples, their basis and known wrench are used (``basis`` is then ignored); a basis of
    shape (K, F, 6) with frequencies (K, F) sums its F frequency slots (WindowSamples)."""
    radius, conductivity = params
    known = 0.0
    if isinstance(samples, WindowSamples):
        basis, known = samples.basis, samples.known[:, mass_model.components]
    a, b = wrench_basis(samples) if basis is None else basis
    sel = mass_model.components
    a, b = a[..., sel], b[..., sel]
    f = np.asarray(samples.freq_hz, dtype=float)
    if f.ndim == 1:  # one frequency per sample
        f, a, b = f[:, None], a[:, None, :], b[:, None, :]
    x = 2.0 * np.pi * f * MU0 * conductivity * radius**2  # (K, F)
    beta = polarizability_of_x(x)[..., None]
    dbeta = polarizability_derivative_of_x(x)[..., None]
    w_parts = radius**3 * (beta.real * a + beta.imag * b)  # (K, F, nc)
    dw_dx = radius**3 * (dbeta.real * a + dbeta.imag * b)
    w = w_parts.sum(axis=1)
    dw_dr = 3.0 * w / radius + np.sum(dw_dx * (2.0 * x / radius)[..., None], axis=1)
    dw_ds = np.sum(dw_dx * (x / conductivity)[..., None], axis=1) if conductivity > 0 else np.zeros_like(w)
    mass, dmass = mass_model.diagonal(radius)
    acceleration = samples.acceleration
    total = w + known
    if loss == "acceleration":
        e = acceleration - total / mass
        return e, -dw_dr / mass + total * dmass / mass**2, -dw_ds / mass
    if loss == "force":
        return mass * acceleration - total, dmass * acceleration - dw_dr, -dw_ds
    raise ValueError(f"loss must be 'acceleration' or 'force', got {loss!r}")


def loss_and_gradient(samples, params, mass_model, weights=None, loss="acceleration", basis=None):
    """(L, dL/d(r, sigma) (2,)) with L = mean_k sum_j q_j e_kj^2 and q = ``weights`` (nc,) (default 1)."""
    e, de_dr, de_ds = residuals(samples, params, mass_model, loss, basis)
    q = np.ones(e.shape[1]) if weights is None else np.asarray(weights, dtype=float)
    value = float(np.mean(np.sum(q * e * e, axis=1)))
    grad = np.array([np.mean(np.sum(2 * q * e * de_dr, axis=1)), np.mean(np.sum(2 * q * e * de_ds, axis=1))])
    return value, grad


@dataclass(frozen=True)
class Bounds:
    """Box bounds on lambda: radius [m] and conductivity [S/m]; also the optimisers' scale."""
    radius: tuple = (0.005, 0.06)
    conductivity: tuple = (1.0e7, 7.0e7)

    @property
    def low(self):
        return np.array([self.radius[0], self.conductivity[0]])

    @property
    def high(self):
        return np.array([self.radius[1], self.conductivity[1]])

    def project(self, params):
        return np.clip(np.nan_to_num(params, nan=0.0), self.low, self.high)


def _basis(samples):
    return samples.basis if isinstance(samples, WindowSamples) else wrench_basis(samples)


def _weighted_jacobian(samples, params, mass_model, bounds, weights, loss, basis):
    """(sqrt(W) e (K nc,), sqrt(W) J (K nc, 2) in coordinates scaled by ``bounds.high``, weights q (nc,))."""
    e, de_dr, de_ds = residuals(samples, params, mass_model, loss, basis)
    q = np.ones(e.shape[1]) if weights is None else np.asarray(weights, dtype=float)
    sq = np.sqrt(q)
    scale = bounds.high
    J = np.stack([(sq * de_dr).ravel() * scale[0], (sq * de_ds).ravel() * scale[1]], axis=1)
    return (sq * e).ravel(), J, q


def _radius_std_of(J, bounds):
    """The radius' standard deviation [m] from the scaled weighted Jacobian ``J`` (see radius_std)."""
    free = bounds.low < bounds.high
    if not free[0]:
        return 0.0
    information = (J.T @ J)[np.ix_(free, free)]
    if not np.all(np.isfinite(information)):
        return np.inf
    eigenvalues = np.linalg.eigvalsh(information)
    if not eigenvalues[-1] > 0 or eigenvalues[0] <= 1e-12 * eigenvalues[-1]:  # singular to rounding: not determined
        return np.inf
    return float(np.sqrt(max(np.linalg.inv(information)[0, 0], 0.0)) * bounds.high[0])


def radius_std(samples, params, mass_model, bounds, weights=None, loss="acceleration", basis=None):
    """The standard deviation [m] of the radius that the ``samples`` determine at ``params``: with
    ``weights`` the inverse noise variances of the residuals (nc,), (J^T W J)^-1 over the parameters the
    ``bounds`` leave free is the least-squares estimate's covariance. inf when the samples do not
    determine the radius (no excitation), 0 when the bounds hold the radius. Without ``weights`` (unit
    weights) the number has the residuals' units folded in and only compares samples with each other."""
    basis = _basis(samples) if basis is None else basis
    _, J, _ = _weighted_jacobian(samples, params, mass_model, bounds, weights, loss, basis)
    return _radius_std_of(J, bounds)


def projected_gradient_step(samples, params, mass_model, bounds, weights=None, loss="acceleration",
                            initial_step=1.0, max_halvings=30, velocity=None, momentum=0.0, max_radius_std=None):
    """One projected (optionally heavy-ball) gradient step with Armijo backtracking, in coordinates
    scaled by the bounds' upper values. Returns (new params, new velocity, loss before, accepted).
    ``max_radius_std`` [m]: no step (and the velocity reset to zero) when the samples leave the radius
    less certain than that (``radius_std``; ``weights`` should then be inverse noise variances), the
    guard of ``gauss_newton_step``."""
    basis = _basis(samples)
    scale = bounds.high
    value, grad = loss_and_gradient(samples, params, mass_model, weights, loss, basis)
    if max_radius_std is not None and not (
            radius_std(samples, params, mass_model, bounds, weights, loss, basis) <= max_radius_std):
        return np.asarray(params, float), np.zeros(2), value, False
    g = grad * scale  # gradient in scaled coordinates
    g[bounds.low >= bounds.high] = 0.0  # parameters held by the bounds do not move
    if not np.all(np.isfinite(g)) or not np.any(g):
        return np.asarray(params, float), np.zeros(2), value, False
    u = np.asarray(params, dtype=float) / scale
    v = np.zeros(2) if velocity is None else np.asarray(velocity, dtype=float)
    # Heavy ball on unit-length gradients: the velocity is a step in scaled coordinates, so it is
    # mixed with the steepest-descent step of the same first length, not with the raw gradient.
    first = initial_step * 0.1  # a first step that moves u by about 10% of the box, then halvings
    direction = momentum * v / first - g / np.linalg.norm(g)
    if direction @ g >= 0:  # momentum pointing uphill: fall back to plain gradient
        direction = -g / np.linalg.norm(g)
    step = first / max(np.linalg.norm(direction), 1e-300) * min(1.0, np.linalg.norm(direction))
    for _ in range(max_halvings):
        trial = bounds.project((u + step * direction) * scale)
        moved = trial / scale - u
        trial_value, _ = loss_and_gradient(samples, trial, mass_model, weights, loss, basis)
        if trial_value <= value + 1e-4 * (g @ moved) and np.any(moved):
            return trial, moved, value, True
        step *= 0.5
    return np.asarray(params, float), np.zeros(2), value, False


def gauss_newton_step(samples, params, mass_model, bounds, weights=None, loss="acceleration", damping=1e-9,
                      max_halvings=30, max_radius_std=None, max_relative_step=None, min_decrease=1e-6):
    """One projected Gauss-Newton step with backtracking (scaled coordinates). Returns (params, accepted).

    With ``weights`` the inverse noise variances of the residuals, (J^T W J)^-1 is the estimate's
    covariance: ``max_radius_std`` [m] skips the step when the radius it would give is less certain
    than that (too little excitation in the window). ``max_relative_step`` caps each parameter's
    change per step at that fraction of its current value (a trust region against noisy windows). A
    step is accepted when it lowers the loss by at least the fraction ``min_decrease``."""
    basis = _basis(samples)
    r, J, q = _weighted_jacobian(samples, params, mass_model, bounds, weights, loss, basis)
    if max_radius_std is not None and not _radius_std_of(J, bounds) <= max_radius_std:
        return np.asarray(params, float), False
    step = _solve_free(J.T @ J, J.T @ r, bounds, damping)
    return _backtrack(samples, params, step, mass_model, bounds, loss, basis, q, float(r @ r), max_halvings,
                      max_relative_step, min_decrease)


def loss_hessian(samples, params, mass_model, bounds, weights=None, loss="acceleration", basis=None,
                 relative_step=1e-5):
    """(S, g (2,), H (2, 2)) of the summed weighted loss S = sum_k sum_j q_j e_kj^2 / 2 at ``params``, in
    the coordinates u = params / bounds.high: g = J^T e (analytic) and H = J^T J + sum_i e_i d2e_i/du2,
    the second-order term from central differences of the analytic Jacobian (steps of ``relative_step``
    times |u|). Newton's method needs that term; Gauss-Newton drops it."""
    basis = _basis(samples) if basis is None else basis
    r, J, _ = _weighted_jacobian(samples, params, mass_model, bounds, weights, loss, basis)
    scale = bounds.high
    u = np.asarray(params, dtype=float) / scale
    second = np.zeros((2, 2))
    for i in range(2):
        h = relative_step * max(abs(u[i]), 1e-12)
        shift = np.zeros(2)
        shift[i] = h
        _, J_plus, _ = _weighted_jacobian(samples, (u + shift) * scale, mass_model, bounds, weights, loss, basis)
        _, J_minus, _ = _weighted_jacobian(samples, (u - shift) * scale, mass_model, bounds, weights, loss, basis)
        second[i] = r @ ((J_plus - J_minus) / (2.0 * h))  # row i: sum_k e_k d/du_i (de_k/du_j)
    H = J.T @ J + 0.5 * (second + second.T)
    return 0.5 * float(r @ r), J.T @ r, H


def newton_step(samples, params, mass_model, bounds, weights=None, loss="acceleration", max_halvings=30,
                max_radius_std=None, max_relative_step=None, min_decrease=1e-6):
    """One projected Newton step with backtracking (scaled coordinates), the full Hessian of the loss
    (``loss_hessian``): where its free block is not positive definite (away from a minimum, where the
    residuals' curvature dominates) the step is Gauss-Newton's instead, a descent direction.
    ``max_radius_std``, ``max_relative_step`` and ``min_decrease`` as in ``gauss_newton_step``. Returns
    (params, accepted)."""
    basis = _basis(samples)
    r, J, q = _weighted_jacobian(samples, params, mass_model, bounds, weights, loss, basis)
    if max_radius_std is not None and not _radius_std_of(J, bounds) <= max_radius_std:
        return np.asarray(params, float), False
    _, g, H = loss_hessian(samples, params, mass_model, bounds, weights, loss, basis)
    free = bounds.low < bounds.high
    block = H[np.ix_(free, free)]
    if not np.any(free):
        return np.asarray(params, float), False
    if not (np.all(np.isfinite(block)) and np.linalg.eigvalsh(block)[0] > 1e-12 * np.abs(block).max()):
        H = J.T @ J  # not convex here: the Gauss-Newton step
    step = _solve_free(H, g, bounds, 0.0)
    return _backtrack(samples, params, step, mass_model, bounds, loss, basis, q, float(r @ r), max_halvings,
                      max_relative_step, min_decrease)


def _solve_free(H, g, bounds, damping):
    """The step -H^-1 g (2,) over the parameters the ``bounds`` leave free (zero for the others), with
    ``damping`` times trace(H) added on the diagonal."""
    free = bounds.low < bounds.high  # parameters held by the bounds carry no uncertainty
    step = np.zeros(2)
    if np.any(free):  # solve for the free parameters only (r and sigma are strongly correlated)
        regularized = H + damping * np.trace(H) * np.eye(2) + 1e-300 * np.eye(2)
        step[free] = -np.linalg.solve(regularized[np.ix_(free, free)], g[free])
    return step


def _backtrack(samples, params, step, mass_model, bounds, loss, basis, q, value, max_halvings, max_relative_step,
               min_decrease):
    """The projected step ``step`` (scaled coordinates) from ``params``, capped by ``max_relative_step``
    and halved until the summed weighted loss falls below ``value`` (1 - ``min_decrease``). Returns
    (params, accepted)."""
    scale = bounds.high
    u = np.asarray(params, dtype=float) / scale
    if not np.all(np.isfinite(step)):
        return np.asarray(params, float), False
    if max_relative_step is not None:
        limit = max_relative_step * np.abs(u)
        step = step * min(1.0, float(np.min(np.where(step != 0, limit / np.maximum(np.abs(step), 1e-300), np.inf))))
    t = 1.0
    for _ in range(max_halvings):
        trial = bounds.project((u + t * step) * scale)
        trial_e, _, _ = residuals(samples, trial, mass_model, loss, basis)
        moved = np.any(trial != np.asarray(params, dtype=float))
        if float(np.sum(q * trial_e**2)) <= value * (1 - min_decrease) and moved:
            return trial, True
        t *= 0.5
    return np.asarray(params, float), False


METHODS = ("gauss_newton", "newton", "gradient", "momentum")
"""The online optimisers (``online_step``)."""
MOMENTUM = 0.9
"""The heavy-ball coefficient of the "momentum" method."""


def online_step(method, samples, params, mass_model, bounds, weights=None, loss="acceleration", velocity=None,
                max_radius_std=None, max_relative_step=None):
    """One step of the online estimator's ``method`` (METHODS): "gauss_newton" (``gauss_newton_step``),
    "newton" (``newton_step``), "gradient" (projected gradient with backtracking, the paper's) or
    "momentum" (heavy ball, MOMENTUM; ``projected_gradient_step``). ``max_relative_step`` applies to the
    (Gauss-)Newton steps (the gradient methods' first step is 10% of the box). Returns (params,
    velocity (2,): the momentum's, zero for the others)."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if method in ("gauss_newton", "newton"):
        step = gauss_newton_step if method == "gauss_newton" else newton_step
        new, _ = step(samples, params, mass_model, bounds, weights, loss, max_radius_std=max_radius_std,
                      max_relative_step=max_relative_step)
        return new, np.zeros(2)
    new, velocity, _, _ = projected_gradient_step(samples, params, mass_model, bounds, weights, loss, velocity=velocity,
                                                  momentum=MOMENTUM if method == "momentum" else 0.0,
                                                  max_radius_std=max_radius_std)
    return new, velocity


def estimator_update(method, samples, params, mass_model, bounds, weights=None, loss="acceleration", velocity=None,
                     *, estimate_conductivity=True, max_radius_std=None, max_relative_step=None):
    """The online estimators' update (systems.adaptive_estimator, systems.spatial_adaptive_estimator): one
    ``online_step`` within ``bounds``, the conductivity held at ``params[1]`` unless
    ``estimate_conductivity``. Returns (params projected onto the box, velocity (2,)), or None when the
    step is not finite (the estimate is then kept)."""
    if not estimate_conductivity:
        bounds = type(bounds)(radius=bounds.radius, conductivity=(params[1], params[1]))
    new, velocity = online_step(method, samples, params, mass_model, bounds, weights, loss, velocity=velocity,
                                max_radius_std=max_radius_std, max_relative_step=max_relative_step)
    if not np.all(np.isfinite(new)):
        return None
    return bounds.project(new), velocity


def identify_batch(samples, initial, mass_model, bounds, weights=None, loss="acceleration"):
    """Batch identification (the paper's Eq. 20): argmin over the box of the summed loss, by scipy's
    bounded trust-region least squares with the analytic Jacobian, from ``initial``. Returns params."""
    from scipy.optimize import least_squares

    basis = _basis(samples)
    q = np.ones(len(mass_model.components)) if weights is None else np.asarray(weights, dtype=float)
    sq = np.sqrt(q)
    scale = bounds.high
    u0 = bounds.project(initial) / scale
    free = bounds.low < bounds.high  # scipy needs low < high: parameters held by the bounds stay out

    def full(x):
        u = u0.copy()
        u[free] = x
        return u

    def fun(x):
        e, _, _ = residuals(samples, full(x) * scale, mass_model, loss, basis)
        return (sq * e).ravel()

    def jac(x):
        _, de_dr, de_ds = residuals(samples, full(x) * scale, mass_model, loss, basis)
        return np.stack([(sq * de_dr).ravel() * scale[0], (sq * de_ds).ravel() * scale[1]], axis=1)[:, free]

    if not np.any(free):
        return bounds.project(initial)
    result = least_squares(fun, u0[free], jac=jac, bounds=((bounds.low / scale)[free], (bounds.high / scale)[free]),
                           x_scale="jac", xtol=1e-12, ftol=1e-12, gtol=1e-12)
    return bounds.project(full(result.x) * scale)
