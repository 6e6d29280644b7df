"""Wrench allocation: which coil, how strong and about which axis (the paper's Eq. 17), pure numpy.

Problem, for the object at p_W and a desired wrench w_des = [tau; f] (world, about the object centre):

    min over coil i, M in [0, m_max], unit axis a of  sum_k q_k (w_des,k - w_k(p_W - c_i, M, a))^2

with w the seed's continuous model (``wrench_model.continuous_wrench``) and q = ``weights`` (the
diagonal of Q; the planar rig weights only tau_z, f_x, f_y). Structure used:
- every model wrench is M^2 g(a), with g the wrench at M = 1; the canonical values at M = 1 depend on
  the coil only through rho, so they are computed once per coil and step;
- g is a quadratic polynomial in the axis a (``continuous_wrench_from_canonical``), with closed-form
  first and second derivatives;
- for a fixed axis the best s = M^2 is the clipped least-squares value, so the axis search starts
  from the best of a fixed set of directions per coil.
The solver is a projected Newton method on x = (s / m_max^2, two tangent coordinates of the axis on
the unit sphere), with eigenvalue-modified Hessians and a backtracking (Armijo) line search, vectorised
over its starts. The paper starts twice per coil; the cost is multimodal in the axis, so here the
starts are basins: each coil's two lowest local minima of the reduced cost on a fixed grid of 1024 axes,
plus the four next lowest over all coils, which is what brings the result within 1% of a dense global
search. Starts stop early once
another has converged and they are not closing the gap. ``allocate_canonical`` is the baseline of Pham et al.: the axis restricted to put the object at
theta = 0, 90 or 180 degrees of its coil.
"""

from dataclasses import dataclass

import numpy as np

from drake_eddy.physics.dipole import check_finite, check_vector3, rotation_basis, unit_rotation_basis
from drake_eddy.physics.wrench_model import canonical_values, continuous_wrench_from_canonical

PLANAR_WEIGHTS = np.array([0.0, 0.0, 1.0, 1.0, 1.0, 0.0])
"""Weights selecting the planar rig's (tau_z, f_x, f_y); scale tau_z against the forces as needed."""

NEGLIGIBLE_WRENCH = 1e-150  # a weighted desired wrench below this [N] is a request for nothing
_STEPS = 0.5 ** np.arange(12)  # backtracking line-search step lengths; a start that fails them all stops
_ARMIJO = 1e-4


@dataclass(frozen=True)
class Allocation:
    """The allocator's decision: ``coil`` index, ``dipole_strength`` M [A m^2], unit ``axis`` (world),
    the ``wrench`` [tau; f] (6) the controller's model predicts for it, ``residual`` = sum_k q_k
    (w_des,k - wrench_k)^2 and the Newton ``iterations`` used."""
    coil: int
    dipole_strength: float
    axis: np.ndarray
    wrench: np.ndarray
    residual: float
    iterations: int

    def command(self, num_coils, freq_hz):
        """The (5 num_coils,) command vector [M, w_x, w_y, w_z, f_hz] per coil: this coil on, the rest off."""
        commands = np.zeros((num_coils, 5))
        if self.dipole_strength > 0:
            commands[self.coil] = [self.dipole_strength, *self.axis, freq_hz]
        return commands.reshape(-1)


def fibonacci_sphere(count):
    """``count`` nearly uniform unit vectors (count, 3) on the sphere (golden-angle spiral)."""
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    phi = np.pi * (3.0 - np.sqrt(5.0)) * k
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)


def _neighbours(points, count):
    """Indices (P, count) of each point's nearest other points."""
    distance = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=-1)
    return np.argsort(distance, axis=1, kind="stable")[:, 1:count + 1]


_CANDIDATES = fibonacci_sphere(1024)
_NEIGHBOURS = _neighbours(_CANDIDATES, 6)
STARTS_PER_COIL = 2  # Newton starts per coil: its two lowest local minima on the candidate grid
EXTRA_STARTS = 4  # and the next lowest local minima over all coils


def _unit_canonical(p, radius, conductivity, freq_hz, canonical):
    """(n (N,3), canonical values at M = 1 (N,)) for the coil offsets p (N,3)."""
    rho = np.linalg.norm(p, axis=-1)
    if np.any(rho == 0):
        raise ValueError("p_W coincides with a coil position")
    model = canonical_values if canonical is None else canonical
    return p / rho[:, None], model(rho, 1.0, freq_hz, radius, conductivity)


def _take(c, index):
    return type(c)(*(np.asarray(v)[index] for v in c))


def _jacobian(n, w, c):
    """d g / d a (K, 6, 3) of the unit-strength continuous wrench at axis a = w."""
    cos_t = np.sum(w * n, axis=-1)
    nn = n[:, :, None] * n[:, None, :]
    t0, t90, f0, f90, fphi = c.tau_rho_0, c.tau_theta_90, c.f_rho_0, c.f_rho_90, c.f_phi_90
    d_tau = (t0 + t90)[:, None, None] * nn - t90[:, None, None] * np.eye(3)
    n_cross = np.zeros(n.shape + (3,))  # [n]x, so that w x n = -[n]x w
    n_cross[:, 0, 1], n_cross[:, 0, 2] = -n[:, 2], n[:, 1]
    n_cross[:, 1, 0], n_cross[:, 1, 2] = n[:, 2], -n[:, 0]
    n_cross[:, 2, 0], n_cross[:, 2, 1] = -n[:, 1], n[:, 0]
    d_f = (2.0 * (f0 - f90) * cos_t)[:, None, None] * nn - fphi[:, None, None] * n_cross
    return np.concatenate([d_tau, d_f], axis=1)


class _Problem:
    """K independent subproblems (coil k's offset, a starting axis), normalised so that the desired
    wrench has unit weighted norm and s = M^2 / m_max^2 lies in [0, 1]."""

    def __init__(self, n, c, w_des, weights, m_max):
        self.n, self.c = n, c
        self.sqrt_q = np.sqrt(weights)
        scale = np.linalg.norm(self.sqrt_q * w_des)
        self.scale = scale
        self.d = self.sqrt_q * w_des / scale
        self.gain = self.sqrt_q * m_max**2 / scale  # maps g to the normalised residual space

    def subset(self, index):
        """The same problem restricted to subproblems ``index``."""
        sub = object.__new__(_Problem)
        sub.n, sub.c = self.n[index], _take(self.c, index)
        sub.sqrt_q, sub.scale, sub.d, sub.gain = self.sqrt_q, self.scale, self.d, self.gain
        return sub

    def g(self, w):
        return continuous_wrench_from_canonical(self.n, w, self.c) * self.gain

    def cost(self, s, w):
        r = self.d - s[..., None] * self.g(w)
        return 0.5 * np.sum(r * r, axis=-1)

    def best_s(self, g):
        """Clipped least-squares s in [0, 1] for the (normalised) unit wrenches g (..., 6)."""
        den = np.einsum("...r,...r->...", g, g)
        num = g @ self.d
        return np.clip(np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0), 0.0, 1.0)


def _derivatives(problem, s, w):
    """(tangent basis B (K,3,2), gradient (K,3), Hessian (K,3,3)) of the cost in (s, delta) at delta = 0."""
    k = len(s)
    n, c = problem.n, problem.c
    eye2 = np.eye(2)
    u, v = unit_rotation_basis(w)
    basis = np.stack([u, v], axis=-1)  # (K, 3, 2), orthonormal, perpendicular to w
    g = problem.g(w)
    jac = _jacobian(n, w, c) * problem.gain[None, :, None]
    g1 = jac @ basis  # (K, 6, 2): d g / d delta
    # Second derivative of g(w(delta)), w(delta) = (w + B delta)/|w + B delta|, at delta = 0:
    # only f_rho is quadratic in w (4 A (n.a)(n.b) n, A = (f0 - f90)/2), plus the retraction's -w.
    nb = np.einsum("ki,kia->ka", n, basis)
    curvature = np.zeros((k, 6))
    curvature[:, 3:] = (2.0 * (c.f_rho_0 - c.f_rho_90))[:, None] * n
    g2 = (curvature * problem.gain)[:, :, None, None] * (nb[:, None, :, None] * nb[:, None, None, :])
    g2 = g2 - (jac @ w[:, :, None])[:, :, :, None] * eye2
    r = problem.d - s[:, None] * g
    jr = np.concatenate([-g[:, :, None], -s[:, None, None] * g1], axis=2)  # (K, 6, 3)
    grad = np.einsum("kri,kr->ki", jr, r)
    hess = np.einsum("kri,krj->kij", jr, jr)
    rg1 = -np.einsum("kr,kra->ka", r, g1)
    hess[:, 0, 1:] += rg1
    hess[:, 1:, 0] += rg1
    hess[:, 1:, 1:] += -s[:, None, None] * np.einsum("kr,krab->kab", r, g2)
    return basis, grad, hess


def _newton(problem, s, w, max_iterations, tolerance):
    """Projected Newton on (s, tangent coordinates of w) for every subproblem; returns
    (s, w, cost, iterations) with ``iterations`` the most any subproblem took."""
    s, w = s.copy(), w.copy()
    cost = problem.cost(s, w)
    active = np.ones(len(s), dtype=bool)
    iterations = 0
    for _ in range(max_iterations):
        index = np.flatnonzero(active)
        if len(index) == 0:
            break
        iterations += 1
        sub = problem.subset(index)
        si, wi, ci = s[index], w[index], cost[index]
        basis, grad, hess = _derivatives(sub, si, wi)
        # Projection: s at a bound with the gradient pushing outward stays there.
        fixed = ((si <= 0.0) & (grad[:, 0] > 0)) | ((si >= 1.0) & (grad[:, 0] < 0))
        hess[fixed, 0, :] = 0.0
        hess[fixed, :, 0] = 0.0
        hess[fixed, 0, 0] = 1.0
        grad[fixed, 0] = 0.0
        values, vectors = np.linalg.eigh(hess)
        floor = 1e-8 * np.maximum(np.max(np.abs(values), axis=-1, keepdims=True), 1e-12)
        values = np.maximum(np.abs(values), floor)
        step = -np.einsum("kij,kj,klj,kl->ki", vectors, 1.0 / values, vectors, grad)
        turn = np.einsum("kia,ka->ki", basis, step[:, 1:])
        # Backtracking (Armijo) line search on the projected step, halving where it fails.
        accepted = np.zeros(len(index), dtype=bool)
        new_s, new_w, new_cost = si.copy(), wi.copy(), ci.copy()
        pending = np.arange(len(index))
        for t in _STEPS:
            s_try = np.clip(si[pending] + t * step[pending, 0], 0.0, 1.0)
            w_try = wi[pending] + t * turn[pending]
            w_try /= np.linalg.norm(w_try, axis=-1, keepdims=True)
            c_try = sub.subset(pending).cost(s_try, w_try)
            decrease = grad[pending, 0] * (s_try - si[pending]) + t * np.sum(grad[pending, 1:] * step[pending, 1:], axis=-1)
            ok = c_try <= ci[pending] + _ARMIJO * decrease
            rows = pending[ok]
            new_s[rows], new_w[rows], new_cost[rows] = s_try[ok], w_try[ok], c_try[ok]
            accepted[rows] = True
            pending = pending[~ok]
            if len(pending) == 0:
                break
        progress = ci - new_cost
        s[index], w[index], cost[index] = new_s, new_w, new_cost
        active[index] = accepted & (np.linalg.norm(grad, axis=-1) > tolerance) & (progress > tolerance**2)
        best = np.argmin(cost)
        if cost[best] < tolerance**2:
            break  # an exact fit: nothing can do better
        if not active[best]:
            # The best start has converged. A start still converging stops once it is above the best by
            # more than three times its last improvement (it will not overtake at that pace).
            slow = cost[index] - 3.0 * progress > cost[best]
            active[index[slow]] = False
    return s, w, cost, iterations


def _validate(p_W, w_des, coil_positions, m_max, weights):
    p_W = check_vector3("p_W", p_W, nonzero=False).reshape(3)
    w_des = check_finite("w_des", w_des).reshape(-1)
    if w_des.shape != (6,):
        raise ValueError(f"w_des must have 6 entries [tau; f], got {w_des.shape}")
    coils = check_vector3("coil_positions", coil_positions, nonzero=False).reshape(-1, 3)
    if not (np.isfinite(m_max) and m_max > 0):
        raise ValueError(f"m_max must be finite and > 0, got {m_max!r}")
    weights = check_finite("weights", weights).reshape(-1)
    if weights.shape != (6,) or np.any(weights < 0):
        raise ValueError(f"weights must be 6 non-negative numbers, got {weights!r}")
    return p_W, w_des, coils, weights


def _off(num_coils, residual):
    return Allocation(coil=0, dipole_strength=0.0, axis=np.array([0.0, 0.0, 1.0]), wrench=np.zeros(6),
                      residual=float(residual), iterations=0)


def allocation_starts(n, c, w_des, weights, m_max):
    """The Newton starts: (coil index (S,), s = M^2/m_max^2 (S,), unit axis (S, 3)), or None when no
    coil can help. ``n`` (N, 3) unit offsets of the object from the coils, ``c`` their canonical
    values at M = 1.

    The local minima of the reduced cost (best s per axis) on a fixed grid of axes: each coil's
    STARTS_PER_COIL lowest, plus the EXTRA_STARTS next lowest over all coils. The cost is multimodal
    in the axis and the lowest grid points often lie outside the best basin, so starts are basins,
    not just low values.
    """
    num_coils = len(n)
    cand = _CANDIDATES
    grid = _Problem(n[:, None, :], type(c)(*(np.asarray(v)[:, None] for v in c)), w_des, weights, m_max)
    g = grid.g(cand[None, :, :])  # (N, D, 6), broadcast over coils and axes
    s_grid = grid.best_s(g)
    r = grid.d - s_grid[..., None] * g
    costs = 0.5 * np.einsum("nkr,nkr->nk", r, r)
    coil_of = np.repeat(np.arange(num_coils), len(cand))
    s_all, w_all = s_grid.reshape(-1), np.tile(cand, (num_coils, 1))
    off = s_all.reshape(costs.shape) <= 0.0  # flat regions where the coil cannot help (M = 0)
    is_min = (costs <= np.min(costs[:, _NEIGHBOURS], axis=2)) & ~off
    ranked = np.where(is_min, costs, np.inf)
    order = np.argsort(ranked, axis=1, kind="stable")
    per_coil = order[:, :STARTS_PER_COIL]  # the paper's two starts per coil, as basins
    chosen = (np.arange(num_coils)[:, None] * len(cand) + per_coil).reshape(-1)
    remaining = np.isfinite(ranked.reshape(-1))
    remaining[chosen] = False
    rest = np.flatnonzero(remaining)
    extra = rest[np.argsort(ranked.reshape(-1)[rest], kind="stable")[:EXTRA_STARTS]]
    index = np.concatenate([chosen, extra])
    index = index[np.isfinite(ranked.reshape(-1)[index])]
    if len(index) == 0:
        return None
    return coil_of[index], s_all[index], w_all[index]


def allocate(p_W, w_des, coil_positions, radius, conductivity, freq_hz, m_max, weights=np.ones(6),
             canonical=None, max_iterations=30, tolerance=1e-10):
    """The paper's allocation (Eq. 17) with the continuous model: see the module docstring.

    ``p_W`` [m] the object centre, ``w_des`` [tau; f] [N m, N] (world, about the object centre),
    ``coil_positions`` (N, 3) [m], object ``radius`` [m] and ``conductivity`` [S/m], rotation
    ``freq_hz``, strength bound ``m_max`` [A m^2], ``weights`` the diagonal of Q (6). Returns an
    Allocation; a zero (weighted) desired wrench gives M = 0. Deterministic; never NaN.
    """
    p_W, w_des, coils, weights = _validate(p_W, w_des, coil_positions, m_max, weights)
    if np.linalg.norm(np.sqrt(weights) * w_des) < NEGLIGIBLE_WRENCH:
        return _off(len(coils), float(np.sum(weights * w_des**2)))
    n, c = _unit_canonical(p_W - coils, radius, conductivity, freq_hz, canonical)
    num_coils = len(coils)
    starts = allocation_starts(n, c, w_des, weights, m_max)
    if starts is None:  # no coil can push towards w_des: switch off
        return _off(num_coils, float(np.sum(weights * w_des**2)))
    coil_of, s0, w0 = starts
    problem = _Problem(n[coil_of], _take(c, coil_of), w_des, weights, m_max)
    s, w, cost, iterations = _newton(problem, s0, w0, max_iterations, tolerance)
    best = int(np.argmin(cost))
    coil = int(coil_of[best])
    strength = float(m_max * np.sqrt(s[best]))
    axis = w[best] / np.linalg.norm(w[best])
    wrench = strength**2 * continuous_wrench_from_canonical(n[coil], axis, _take(c, coil))
    residual = float(np.sum(weights * (w_des - wrench) ** 2))
    return Allocation(coil=coil, dipole_strength=strength, axis=axis, wrench=wrench, residual=residual,
                      iterations=iterations)


def canonical_axes(n, count=360):
    """Axes (N, 2 + count, 3) that put the object at a canonical position of each coil: +n (theta = 0),
    -n (180 deg) and ``count`` axes perpendicular to n (90 deg), for unit offsets n (N, 3)."""
    e1, e2 = rotation_basis(n)
    alpha = 2.0 * np.pi * np.arange(count) / count
    ring = np.cos(alpha)[None, :, None] * e1[:, None, :] + np.sin(alpha)[None, :, None] * e2[:, None, :]
    return np.concatenate([n[:, None, :], -n[:, None, :], ring], axis=1)


def allocate_canonical(p_W, w_des, coil_positions, radius, conductivity, freq_hz, m_max, weights=np.ones(6),
                       canonical=None, ring_points=360, refinements=12):
    """The baseline of Pham et al.: like ``allocate`` but each coil's axis must put the object at
    theta = 0, 90 or 180 deg (axis parallel, antiparallel or perpendicular to the offset).

    theta = 0 and 180 deg are single axes; theta = 90 deg is a ring of axes, searched on
    ``ring_points`` angles and refined by ``refinements`` golden-section steps around the best one.
    The best s = M^2 is closed form for each axis. ``iterations`` reports the refinements.
    """
    p_W, w_des, coils, weights = _validate(p_W, w_des, coil_positions, m_max, weights)
    if np.linalg.norm(np.sqrt(weights) * w_des) < NEGLIGIBLE_WRENCH:
        return _off(len(coils), float(np.sum(weights * w_des**2)))
    n, c = _unit_canonical(p_W - coils, radius, conductivity, freq_hz, canonical)
    num_coils = len(coils)
    axes = canonical_axes(n, ring_points)  # (N, A, 3)
    count = axes.shape[1]
    rep = type(c)(*(np.repeat(np.asarray(x), count) for x in c))
    problem = _Problem(np.repeat(n, count, axis=0), rep, w_des, weights, m_max)
    flat = axes.reshape(-1, 3)
    s = problem.best_s(problem.g(flat))
    cost = problem.cost(s, flat).reshape(num_coils, count)
    # Refine each coil's best ring angle by golden section within one grid spacing.
    e1, e2 = rotation_basis(n)
    ring_cost = cost[:, 2:]
    k = np.argmin(ring_cost, axis=1)
    spacing = 2.0 * np.pi / ring_points
    lo, hi = (k - 1) * spacing, (k + 1) * spacing
    per_coil = _Problem(n, c, w_des, weights, m_max)

    def ring_eval(alpha):
        a = np.cos(alpha)[:, None] * e1 + np.sin(alpha)[:, None] * e2
        sa = per_coil.best_s(per_coil.g(a))
        return per_coil.cost(sa, a), a, sa

    ratio = (np.sqrt(5.0) - 1.0) / 2.0
    for _ in range(refinements):
        a1, a2 = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
        c1, _, _ = ring_eval(a1)
        c2, _, _ = ring_eval(a2)
        left = c1 < c2
        hi = np.where(left, a2, hi)
        lo = np.where(left, lo, a1)
    ring_best, ring_axis, ring_s = ring_eval(0.5 * (lo + hi))
    use_grid = ring_cost[np.arange(num_coils), k] < ring_best
    ring_best = np.where(use_grid, ring_cost[np.arange(num_coils), k], ring_best)
    grid_axis = axes[np.arange(num_coils), 2 + k]
    ring_axis = np.where(use_grid[:, None], grid_axis, ring_axis)
    ring_s = np.where(use_grid, s.reshape(num_coils, count)[np.arange(num_coils), 2 + k], ring_s)
    # Compare the three modes per coil, then the coils.
    mode_cost = np.stack([cost[:, 0], cost[:, 1], ring_best], axis=1)
    mode_axis = np.stack([axes[:, 0], axes[:, 1], ring_axis], axis=1)
    s_grid = s.reshape(num_coils, count)
    mode_s = np.stack([s_grid[:, 0], s_grid[:, 1], ring_s], axis=1)
    coil, mode = np.unravel_index(int(np.argmin(mode_cost)), mode_cost.shape)
    strength = float(m_max * np.sqrt(mode_s[coil, mode]))
    axis = mode_axis[coil, mode]
    wrench = strength**2 * continuous_wrench_from_canonical(n[coil], axis, _take(c, coil))
    residual = float(np.sum(weights * (w_des - wrench) ** 2))
    return Allocation(coil=int(coil), dipole_strength=strength, axis=axis, wrench=wrench, residual=residual,
                      iterations=refinements)
