"""Wrench allocation: which coils, how strong, about which axes and at which frequencies (the paper's
Eq. 17 and beyond). numpy builds the problems; the iterative inner loops (grid scan, Newton solves) are
compiled with numba in ``_kernels`` (see there for why), no pydrake.

One coil at a time (``allocate``, the paper's decision), for the object at p_W and a desired wrench
w_des = [tau; f] (world, about the object centre):

    min over coil i, M in [0, m_max], unit axis a (and f in a band) of  sum_k q_k (w_des,k - w_k)^2

with w = w(p_W - c_i, M, a, f) the seed's continuous model (``wrench_model.continuous_wrench``) and
q = ``weights`` (the diagonal of Q; the planar rig weights only tau_z, f_x, f_y). Structure used:
- every model wrench is M^2 g(a), with g the wrench at M = 1; the canonical values at M = 1 depend on
  the coil only through rho (and on f), so they are computed once per coil (and frequency) and step;
- g is affine in the axis a plus one quadratic term, g(a) = g0 + L a + e (n . a)^2
  (``continuous_wrench_from_canonical``), with closed-form derivatives; only the weighted rows enter;
- for a fixed axis the best s = M^2 is the clipped least-squares value s*(a), so the solver works on
  the axis alone (variable projection): a Newton method on two tangent coordinates of the axis for
  the reduced cost c(s*(a), a), whose gradient is the full gradient at s* and whose Hessian is the
  Schur complement of the full one (eigenvalue-modified, with a backtracking Armijo line search).
  s is the exact least-squares value at every iterate, so the method has no scale: a request of
  1e-14 N is solved to the same relative accuracy as one of 1e-3 N (a Newton on (s, axis) with s
  scaled to [0, 1] stalled below about 2e-10 N, its s direction dwarfing the axis directions).
- The cost is multimodal in the axis, so the starts are basins: each coil's two lowest local minima
  of the reduced cost on a fixed grid of 1024 axes, plus the four next lowest over all coils, which is
  what brings the result within 1% of a dense global search. The starts run in order of their grid
  cost; one that fits exactly ends the search.
- With ``freq_bounds_hz`` the frequency is a decision too: every start is solved at each frequency of
  a grid over the band (its edges included, and ``freq_hz`` when inside), and the best kept.

- Hysteresis in the coil choice (``preferred_coil``, ``switch_margin``): the last step's coil is solved
  first and kept unless another coil is better by the margin; small requests have exact fits on several
  coils, so without it the choice jumps between them (145 switches a minute on the square).

Several coils at once (``allocate_multi``): coils at distinct frequencies add their time-averaged
wrenches (physics.md section 9), so the predicted wrench is sum_i M_i^2 g_i(a_i, f_i); see there.

A request beyond the coils' authority (``scaled_to_authority``): the largest fraction of it along its
direction that the coils meet, instead of the weighted least-squares compromise.

Validity (physics.md section 2): the model holds in the far field, rho >= 3 r. A coil closer than
``FAR_FIELD_RADII`` r to the object, or farther than ``max_distance`` (default ``MAX_DISTANCE``), is not
used; when no coil is usable the object is outside the workspace: every coil is off and the result
says ``in_workspace=False``. ``allocate_canonical`` is the baseline of Pham et al.: the axis restricted
to put the object at theta = 0, 90 or 180 degrees of its coil.
"""

import functools
from dataclasses import dataclass

import numpy as np

from drake_eddy.control import _kernels
from drake_eddy.physics.dipole import check_finite, check_nonnegative, check_vector3, rotation_basis
from drake_eddy.physics.wrench_model import (
    canonical_values_unchecked,
    continuous_wrench_from_canonical,
    polarizability,
)

PLANAR_WEIGHTS = np.array([0.0, 0.0, 1.0, 1.0, 1.0, 0.0])
"""Weights selecting the planar rig's (tau_z, f_x, f_y); scale tau_z against the forces as needed."""

NEGLIGIBLE_WRENCH = 1e-150  # a weighted desired wrench below this [N] is a request for nothing
FAR_FIELD_RADII = 3.0
"""The model holds for rho >= 3 r (physics.md section 2): a coil nearer than this many radii is not used."""
MAX_DISTANCE = 0.5
"""Default farthest coil distance [m] at which a coil is used. The far-field force falls as rho^-7: at
0.5 m it is (0.15 / 0.5)^7 = 2e-4 of the rig's nominal at 0.15 m, so an object farther than this from
every coil has left any workspace the model is meant for, and all coils stay off."""


@dataclass(frozen=True)
class Allocation:
    """The one-coil decision: ``coil`` index, ``dipole_strength`` M [A m^2], unit ``axis`` (world), the
    rotation frequency ``freq_hz`` [Hz] the prediction is for, the ``wrench`` [tau; f] (6) the
    controller's model predicts for it, ``residual`` = sum_k q_k (w_des,k - wrench_k)^2, the Newton
    ``iterations`` used, and ``in_workspace`` (False: no coil within the model's validity, all off)."""
    coil: int
    dipole_strength: float
    axis: np.ndarray
    wrench: np.ndarray
    residual: float
    iterations: int
    freq_hz: float | None = None
    in_workspace: bool = True

    def command(self, num_coils, freq_hz=None):
        """The (5 num_coils,) command vector [M, w_x, w_y, w_z, f_hz] per coil: this coil on, the rest
        off, at ``freq_hz`` if given, else at the allocation's own ``freq_hz``."""
        freq = self.freq_hz if freq_hz is None else freq_hz
        if freq is None:
            raise ValueError("freq_hz: this allocation carries no frequency, pass one")
        commands = np.zeros((num_coils, 5))
        if self.dipole_strength > 0:
            commands[self.coil] = [self.dipole_strength, *self.axis, freq]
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
_NEIGHBOURS = np.ascontiguousarray(_neighbours(_CANDIDATES, 6))  # (D, 6)
STARTS_PER_COIL = 2  # Newton starts per coil: its two lowest local minima on the candidate grid
EXTRA_STARTS = 4  # and the next lowest local minima over all coils


@functools.lru_cache(maxsize=1024)
def _polarizability(freq_hz, radius, conductivity):
    """beta (complex) of the sphere, memoised: it depends on three numbers only, which change rarely
    between control steps."""
    return complex(polarizability(freq_hz, radius, conductivity))


def _unit_canonical(p, radius, conductivity, freq_hz, canonical):
    """(n (N, 3), canonical values at M = 1, each (F, N)) for the coil offsets p (N, 3) and the
    frequencies ``freq_hz`` (F,) (or a scalar: F = 1)."""
    rho = np.sqrt(np.einsum("ij,ij->i", p, p))
    if not rho.all():
        raise ValueError("p_W coincides with a coil position")
    freq = np.asarray(freq_hz, dtype=float).reshape(-1, 1)
    if canonical is None:
        radius = float(check_nonnegative("radius", radius))
        beta = np.array([_polarizability(f, radius, float(conductivity)) for f in freq[:, 0].tolist()])
        values = canonical_values_unchecked(rho, 1.0, radius, beta[:, None])  # rho > 0, radius >= 0 checked
    else:
        values = canonical(rho, 1.0, freq, radius, conductivity)
    shape = (len(freq), len(rho))
    if any(np.shape(v) != shape for v in values):  # a canonical model may return broadcastable values
        values = type(values)(*(np.broadcast_to(v, shape) for v in values))
    return p / rho[:, None], values


def _take(c, index):
    return type(c)(*(np.asarray(v)[index] for v in c))


def _scaled(c, factor):
    """Canonical values ``c`` (each (F, N)) times ``factor`` (F,) per frequency."""
    factor = np.asarray(factor, dtype=float)[:, None]
    return type(c)(*(np.asarray(v) * factor for v in c))


def _strength_bounds(m_max, m_max_at, freqs):
    """The strength bound [A m^2] at each frequency (F,): min(m_max, m_max_at(freqs)), or m_max."""
    freqs = np.asarray(freqs, dtype=float).reshape(-1)
    if m_max_at is None:
        return np.full(len(freqs), float(m_max))
    at = np.broadcast_to(np.asarray(m_max_at(freqs), dtype=float), freqs.shape)
    if not np.all(np.isfinite(at) & (at > 0)):
        raise ValueError(f"m_max_at must give finite strengths > 0, got {at!r} at {freqs!r} Hz")
    return np.minimum(float(m_max), at)


class _Problem:
    """Subproblems, one per (frequency, coil) of canonical values ``c`` (each (F, N)) flattened in that
    order (K = F N), normalised so that the desired wrench has unit weighted norm and s = M^2 / m_max^2
    lies in [0, 1], restricted to the weighted rows (R). For a unit axis a the unit-strength wrench is
    g(a) = g0 + L a + e (n . a)^2 (``_kernels.build_problem``), g0 (K, R), ``linear`` L (K, R, 3),
    e (K, R), n (K, 3); ``d`` (R,) the normalised desired wrench.
    """

    def __init__(self, n, c, w_des, weights, m_max):
        rows = np.flatnonzero(weights > 0)
        sqrt_q = np.sqrt(weights[rows])
        scale = np.linalg.norm(sqrt_q * w_des[rows])
        self.d = sqrt_q * w_des[rows] / scale
        canonical = np.stack([c.tau_rho_0, c.tau_theta_90, c.f_rho_0, c.f_rho_90, c.f_phi_90], axis=-1)
        canonical = np.ascontiguousarray(canonical, dtype=float).reshape(-1, 5)
        coil_of = np.arange(len(canonical)) % len(n)
        self.n = np.ascontiguousarray(n[coil_of], dtype=float)
        self.g0, self.linear, self.e = (np.empty((len(canonical), len(rows))), np.empty((len(canonical), len(rows), 3)),
                                        np.empty((len(canonical), len(rows))))
        _kernels.build_problem(np.ascontiguousarray(n, dtype=float), canonical, coil_of, rows,
                               sqrt_q * m_max**2 / scale, self.g0, self.linear, self.e)

    def take(self, index):
        """The subproblems ``index`` (K',) of this one."""
        sub = object.__new__(_Problem)
        sub.d = self.d
        sub.n, sub.g0, sub.linear, sub.e = self.n[index], self.g0[index], self.linear[index], self.e[index]
        return sub

    def g(self, w):
        """Unit-strength wrenches of the K subproblems: (K, R) for one axis each, w (K, 3), or (K, T, R)
        for T trial axes each, w (K, T, 3)."""
        trials = w if w.ndim == 3 else w[:, None, :]
        cos_t = np.einsum("ki,kti->kt", self.n, trials)
        g = (self.g0[:, None, :] + np.einsum("krj,ktj->ktr", self.linear, trials)
             + self.e[:, None, :] * (cos_t * cos_t)[..., None])
        return g if w.ndim == 3 else g[:, 0, :]

    def cost(self, s, w):
        r = self.d - s[..., None] * self.g(w)
        return 0.5 * (r * r).sum(-1)

    def best_s(self, g):
        """Clipped least-squares s in [0, 1] for the (normalised) unit wrenches g (..., R)."""
        return _clipped_ratio(g @ self.d, np.einsum("...r,...r->...", g, g))


def _clipped_ratio(num, den):
    """num / den clipped to [0, 1], and 0 where den = 0 (then num = 0 too): the best s for g.d = num,
    g.g = den."""
    return np.minimum(np.maximum(num / np.maximum(den, 1e-300), 0.0), 1.0)


def _validate(p_W, w_des, coil_positions, m_max, weights):
    p_W = check_vector3("p_W", p_W, nonzero=False).reshape(3)
    w_des = check_finite("w_des", w_des).reshape(-1)
    if w_des.shape != (6,):
        raise ValueError(f"w_des must have 6 entries [tau; f], got {w_des.shape}")
    coils = check_vector3("coil_positions", coil_positions, nonzero=False).reshape(-1, 3)
    if not (np.isfinite(m_max) and m_max > 0):
        raise ValueError(f"m_max must be finite and > 0, got {m_max!r}")
    weights = check_finite("weights", np.ones(6) if weights is None else weights).reshape(-1)  # None: all 1
    if weights.shape != (6,) or np.any(weights < 0):
        raise ValueError(f"weights must be 6 non-negative numbers, got {weights!r}")
    return p_W, w_des, coils, weights


def _frequency_band(freq_bounds_hz):
    """(lo, hi) [Hz] from ``freq_bounds_hz``, checked: finite, 0 <= lo <= hi."""
    band = check_finite("freq_bounds_hz", freq_bounds_hz).reshape(-1)
    if band.shape != (2,) or not 0 <= band[0] <= band[1]:
        raise ValueError(f"freq_bounds_hz must be (lo, hi) with 0 <= lo <= hi, got {freq_bounds_hz!r}")
    return float(band[0]), float(band[1])


def usable_coils(p_W, coil_positions, radius, max_distance=MAX_DISTANCE):
    """Mask (N,) of the coils the model may use for the object at ``p_W`` [m]: FAR_FIELD_RADII
    ``radius`` <= rho <= ``max_distance`` [m], rho the distance from the coil centre."""
    if not (max_distance > 0):
        raise ValueError(f"max_distance must be > 0, got {max_distance!r}")
    rho = np.linalg.norm(np.asarray(p_W, dtype=float) - np.asarray(coil_positions, dtype=float), axis=-1)
    return (rho >= FAR_FIELD_RADII * radius) & (rho <= max_distance)


def _off(residual, freq_hz=None, in_workspace=True):
    return Allocation(coil=0, dipole_strength=0.0, axis=np.array([0.0, 0.0, 1.0]), wrench=np.zeros(6),
                      residual=float(residual), iterations=0, freq_hz=freq_hz, in_workspace=in_workspace)


def allocation_starts(n, c, w_des, weights, m_max):
    """The Newton starts: (coil index (S,), s = M^2/m_max^2 (S,), unit axis (S, 3)), or None when no
    coil can help. ``n`` (N, 3) unit offsets of the object from the coils, ``c`` their canonical
    values at M = 1.

    The local minima of the reduced cost (best s per axis) on a fixed grid of axes: each coil's
    STARTS_PER_COIL lowest, plus the EXTRA_STARTS next lowest over all coils. The cost is multimodal
    in the axis and the lowest grid points often lie outside the best basin, so starts are basins,
    not just low values.
    """
    return _starts(_Problem(n, c, w_des, weights, m_max))


def _starts(grid):
    """``allocation_starts`` for the per-coil problem ``grid`` (N subproblems), ordered by their grid
    cost (lowest first)."""
    costs, s_grid, is_min = _kernels.grid_scan(grid.g0, grid.linear, grid.e, grid.n, grid.d, _CANDIDATES,
                                               _NEIGHBOURS)
    coil, axis = _kernels.select_starts(costs, is_min, STARTS_PER_COIL, EXTRA_STARTS)
    if len(coil) == 0:
        return None
    return coil, s_grid[coil, axis], _CANDIDATES[axis]


def _frequencies(freq_hz, freq_bounds_hz, freq_step_hz):
    """The candidate frequencies (F,) [Hz] and the index of the reference one (where the starts are
    found): ``freq_hz`` alone without a band; else a uniform grid over the band, edges included,
    spacing at most ``freq_step_hz``, plus ``freq_hz`` when inside (the reference is ``freq_hz``
    clipped into the band)."""
    if freq_bounds_hz is None:
        return np.array([float(freq_hz)]), 0
    lo, hi = _frequency_band(freq_bounds_hz)
    if not (np.isfinite(freq_step_hz) and freq_step_hz > 0):
        raise ValueError(f"freq_step_hz must be finite and > 0, got {freq_step_hz!r}")
    count = int(np.ceil((hi - lo) / freq_step_hz - 1e-9)) + 1 if hi > lo else 1
    grid = np.linspace(lo, hi, count)
    reference = min(max(float(freq_hz), lo), hi)
    freqs = np.unique(np.append(grid, reference))
    return freqs, int(np.searchsorted(freqs, reference))


def allocate(p_W, w_des, coil_positions, radius, conductivity, freq_hz, m_max, weights=None,
             canonical=None, max_iterations=30, tolerance=1e-8, freq_bounds_hz=None, freq_step_hz=0.5,
             max_distance=MAX_DISTANCE, preferred_coil=None, switch_margin=0.0, m_max_at=None):
    """The paper's allocation (Eq. 17) with the continuous model: see the module docstring.

    ``p_W`` [m] the object centre, ``w_des`` [tau; f] [N m, N] (world, about the object centre),
    ``coil_positions`` (N, 3) [m], object ``radius`` [m] and ``conductivity`` [S/m], rotation
    ``freq_hz``, strength bound ``m_max`` [A m^2], ``weights`` the diagonal of Q (6). Returns an
    Allocation; a zero (weighted) desired wrench gives M = 0. Deterministic; never NaN.
    A Newton start stops after ``max_iterations``, or when the gradient norm falls below ``tolerance``
    or its cost decrease below ``tolerance``^2 (both in the normalised problem, where the desired
    wrench has unit weighted norm: the default leaves a relative residual below 1e-8 on a feasible
    request of any size).

    ``freq_bounds_hz`` (lo, hi) [Hz]: None keeps the frequency at ``freq_hz``; a band makes it a
    decision: every start is solved at each frequency of a grid over the band with spacing at most
    ``freq_step_hz`` [Hz] (edges and, when inside, ``freq_hz`` included) and the best is kept, its
    frequency in the result's ``freq_hz``. ``max_distance`` [m]: see ``usable_coils``. ``m_max_at``: the
    strength bound as a function of frequency (an array of frequencies [Hz] -> the bound at each
    [A m^2], e.g. the coils' voltage limit: rig.allocator_m_max_at); the bound at f is then
    min(m_max, m_max_at(f)), so a frequency the coils cannot drive as hard loses what it cannot deliver.

    Hysteresis in the coil choice: with ``preferred_coil`` (an index into ``coil_positions``, e.g. the
    coil of the last control step; None: no preference) its starts are solved first, so that among exact
    fits it wins, and it is kept unless another coil's relative residual (the weighted residual norm over
    the weighted norm of w_des) is lower by more than ``switch_margin`` (>= 0). An unusable preferred coil
    is ignored.
    """
    p_W, w_des, coils, weights = _validate(p_W, w_des, coil_positions, m_max, weights)
    if not (np.isfinite(switch_margin) and switch_margin >= 0):
        raise ValueError(f"switch_margin must be finite and >= 0, got {switch_margin!r}")
    freqs, ref = _frequencies(freq_hz, freq_bounds_hz, freq_step_hz)
    nothing = float(np.sum(weights * w_des**2))
    usable = np.flatnonzero(usable_coils(p_W, coils, radius, max_distance))
    if len(usable) == 0:
        return _off(nothing, float(freqs[ref]), in_workspace=False)
    if np.linalg.norm(np.sqrt(weights) * w_des) < NEGLIGIBLE_WRENCH:
        return _off(nothing, float(freqs[ref]))
    n, c = _unit_canonical(p_W - coils[usable], radius, conductivity, freqs, canonical)  # c: (F, N)
    bounds = _strength_bounds(m_max, m_max_at, freqs)  # (F,)
    problem = _Problem(n, _scaled(c, (bounds / m_max) ** 2), w_des, weights, m_max)  # subproblems (F, N)
    num_usable = len(usable)
    one_frequency = len(freqs) == 1  # (then the reference's subproblems are the whole problem)
    starts = _starts(problem if one_frequency else problem.take(ref * num_usable + np.arange(num_usable)))
    if starts is None:  # no coil can push towards w_des: switch off
        return _off(nothing, float(freqs[ref]))
    coil_of, _, w0 = starts
    preferred = np.flatnonzero(usable == preferred_coil) if preferred_coil is not None else []
    if len(preferred):  # the preferred coil's starts first (stable), so that an exact fit by it ends the search
        first = np.argsort(coil_of != preferred[0], kind="stable")
        coil_of, w0 = coil_of[first], w0[first]
    # Every start at every candidate frequency (the reference first, so that ties keep it).
    if one_frequency:
        index, starts_w = coil_of, w0
    else:
        order = np.concatenate([[ref], np.delete(np.arange(len(freqs)), ref)])
        index = (order[:, None] * num_usable + coil_of[None, :]).reshape(-1)
        starts_w = np.tile(w0, (len(order), 1))
    sub = problem.take(index)
    s, w, cost, iterations = _kernels.newton(sub.g0, sub.linear, sub.e, sub.n, sub.d, starts_w, max_iterations,
                                             tolerance)
    best = int(np.argmin(cost))
    if len(preferred):
        mine = np.flatnonzero(index % num_usable == preferred[0])
        kept = int(mine[np.argmin(cost[mine])]) if len(mine) else best
        if np.sqrt(2.0 * cost[kept]) <= np.sqrt(2.0 * cost[best]) + switch_margin:  # costs: normalised, |d| = 1
            best = kept
    f_index, coil = divmod(int(index[best]), num_usable)
    strength = float(bounds[f_index] * np.sqrt(s[best]))
    axis = w[best] / np.linalg.norm(w[best])
    wrench = strength**2 * continuous_wrench_from_canonical(n[coil], axis, _take(c, (f_index, coil)))
    residual = float(np.sum(weights * (w_des - wrench) ** 2))
    return Allocation(coil=int(usable[coil]), dipole_strength=strength, axis=axis, wrench=wrench,
                      residual=residual, iterations=iterations, freq_hz=float(freqs[f_index]))


def canonical_axes(n, count=360):
    """Axes (N, 2 + count, 3) that put the object at a canonical position of each coil: +n (theta = 0),
    -n (180 deg) and ``count`` axes perpendicular to n (90 deg), for unit offsets n (N, 3)."""
    e1, e2 = rotation_basis(n)
    alpha = 2.0 * np.pi * np.arange(count) / count
    ring = np.cos(alpha)[None, :, None] * e1[:, None, :] + np.sin(alpha)[None, :, None] * e2[:, None, :]
    return np.concatenate([n[:, None, :], -n[:, None, :], ring], axis=1)


def allocate_canonical(p_W, w_des, coil_positions, radius, conductivity, freq_hz, m_max, weights=None,
                       canonical=None, ring_points=360, refinements=12, max_distance=MAX_DISTANCE):
    """The baseline of Pham et al.: like ``allocate`` but each coil's axis must put the object at
    theta = 0, 90 or 180 deg (axis parallel, antiparallel or perpendicular to the offset).

    theta = 0 and 180 deg are single axes; theta = 90 deg is a ring of axes, searched on
    ``ring_points`` angles and refined by ``refinements`` golden-section steps around the best one.
    The best s = M^2 is closed form for each axis. ``iterations`` reports the refinements. The same
    coils as ``allocate``'s are usable (``usable_coils``).
    """
    p_W, w_des, coils, weights = _validate(p_W, w_des, coil_positions, m_max, weights)
    nothing = float(np.sum(weights * w_des**2))
    usable = np.flatnonzero(usable_coils(p_W, coils, radius, max_distance))
    if len(usable) == 0:
        return _off(nothing, float(freq_hz), in_workspace=False)
    if np.linalg.norm(np.sqrt(weights) * w_des) < NEGLIGIBLE_WRENCH:
        return _off(nothing, float(freq_hz))
    n, c = _unit_canonical(p_W - coils[usable], radius, conductivity, freq_hz, canonical)
    num_coils = len(usable)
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
    wrench = strength**2 * continuous_wrench_from_canonical(n[coil], axis, _take(c, (0, coil)))
    residual = float(np.sum(weights * (w_des - wrench) ** 2))
    return Allocation(coil=int(usable[coil]), dipole_strength=strength, axis=axis, wrench=wrench,
                      residual=residual, iterations=refinements, freq_hz=float(freq_hz))


# --- Several coils at once ------------------------------------------------------------------------------

MIN_SEPARATION_HZ = 1.0
"""Default smallest frequency difference [Hz] between active coils: cross terms of two sources at f1 and
f2 oscillate at |f1 - f2| and average out over 1/|f1 - f2| (physics.md section 9)."""


@dataclass(frozen=True)
class MultiAllocation:
    """Several coils' decision: ``commands`` (N, 5) rows [M, w_x, w_y, w_z, f_hz] per coil (M = 0 and
    zeros for an inactive coil), the model's predicted total ``wrench`` [tau; f] (6) (the sum of the
    active coils' continuous-model wrenches), ``residual`` = sum_k q_k (w_des,k - wrench_k)^2, the Newton
    ``iterations`` used (one-coil and joint solves together) and ``in_workspace`` (as ``Allocation``)."""
    commands: np.ndarray
    wrench: np.ndarray
    residual: float
    iterations: int
    in_workspace: bool = True

    @property
    def active(self):
        """Indices of the coils that are on."""
        return np.flatnonzero(self.commands[:, 0] > 0)

    @property
    def coil(self):
        """The strongest coil's index (0 when all are off, like ``Allocation``)."""
        return int(np.argmax(self.commands[:, 0]))

    @property
    def dipole_strength(self):
        """The strongest coil's M [A m^2] (0 when all are off)."""
        return float(self.commands[:, 0].max())

    def command(self, num_coils=None, freq_hz=None):
        """The (5 N,) command vector, ``commands`` flattened. ``num_coils``, if given, must be N; every coil
        has its own frequency, so ``freq_hz`` must be None (it exists for ``Allocation.command``'s
        signature)."""
        if num_coils is not None and num_coils != len(self.commands):
            raise ValueError(f"num_coils must be {len(self.commands)}, got {num_coils!r}")
        if freq_hz is not None:
            raise ValueError("freq_hz: each coil of a MultiAllocation has its own frequency; pass None")
        return self.commands.reshape(-1).copy()


def frequency_slots(freq_bounds_hz, count, min_separation_hz, capacity):
    """``count`` frequencies (count,) [Hz] within the band, ``min_separation_hz`` apart (a comb), placed
    where the total ``capacity`` (a function of frequency (F,) -> (F,)) is largest, and ordered by
    capacity, highest first. The comb's spacing is exactly the separation: wider spacing only moves
    frequencies away from the best one."""
    lo, hi = freq_bounds_hz
    span = hi - lo - (count - 1) * min_separation_hz
    if span < -1e-9 * max(hi, 1.0):
        raise ValueError(f"freq_bounds_hz: {count} frequencies {min_separation_hz} Hz apart do not fit in "
                         f"({lo}, {hi})")
    offsets = lo + np.linspace(0.0, max(span, 0.0), 61)
    combs = np.minimum(offsets[:, None] + min_separation_hz * np.arange(count), hi)  # (61, count)
    values = capacity(combs.reshape(-1)).reshape(combs.shape)
    best = int(np.argmax(values.sum(axis=1)))
    return combs[best][np.argsort(-values[best], kind="stable")]


def _capacity(rho, radius, conductivity, canonical, reference_hz):
    """Capacity of a frequency: the mean over the five canonical values of |value(f)| / |value(f_ref)|
    (at M = 1 and distance ``rho``): for the truth model (2 |beta'(f)| / |beta'_ref| + 3 beta''(f) /
    beta''_ref) / 5, which grows with f wherever both parts do (X below about 11.6)."""
    def capacity(freqs):
        _, c = _unit_canonical(np.array([[0.0, 0.0, rho]]), radius, conductivity,
                               np.append(freqs, reference_hz), canonical)
        values = np.abs(np.stack([v[:, 0] for v in c], axis=1))  # (F + 1, 5)
        return np.mean(values[:-1] / np.maximum(values[-1], 1e-300), axis=1)
    return capacity


def _one_coil(sub, target, max_iterations, tolerance):
    """The best (s, axis, cost) of one coil (``sub``, one subproblem) for the normalised ``target``
    (R,), from its grid basins: the one-coil allocation on a residual."""
    costs, s_grid, is_min = _kernels.grid_scan(sub.g0, sub.linear, sub.e, sub.n, target, _CANDIDATES,
                                               _NEIGHBOURS)
    coil, axis = _kernels.select_starts(costs, is_min, STARTS_PER_COIL, 0)
    if len(coil) == 0:
        return 0.0, _CANDIDATES[0], 0.5 * float(target @ target), 0
    k = np.zeros(len(coil), dtype=np.int64)
    s, w, cost, iterations = _kernels.newton(sub.g0[k], sub.linear[k], sub.e[k], sub.n[k], target,
                                             _CANDIDATES[axis], max_iterations, tolerance)
    best = int(np.argmin(cost))
    return float(s[best]), w[best], float(cost[best]), iterations


def allocate_multi(p_W, w_des, coil_positions, radius, conductivity, freq_bounds_hz, m_max,
                   weights=None, canonical=None, min_separation_hz=MIN_SEPARATION_HZ,
                   max_iterations=100, tolerance=1e-8, freq_step_hz=0.5, max_distance=MAX_DISTANCE,
                   preferred_coil=None, switch_margin=0.0, single_tolerance=None, m_max_at=None):
    """Several coils at once, each at its own frequency within ``freq_bounds_hz`` (lo, hi) [Hz], active
    coils at least ``min_separation_hz`` apart, so that their time-averaged wrenches add (physics.md
    section 9):

        min over M_i in [0, m_max], unit axes a_i, frequencies f_i of
            sum_k q_k (w_des,k - sum_i M_i^2 g_i(a_i, f_i)_k)^2

    with g_i the continuous model's unit-strength wrench of coil i. Arguments as ``allocate``; returns a
    MultiAllocation. Structure used:
    - frequencies enter only through the canonical values, and distinct frequencies must be assigned:
      at most K = floor((hi - lo) / separation) + 1 coils can be on; the K frequencies are a comb of
      that spacing placed where the canonical values are largest (``frequency_slots``; for the rig's
      copper sphere the band's top), and the coils are ranked by what each alone can do for w_des,
      the most capable getting the highest-capacity frequency;
    - for fixed axes and frequencies the s_i = M_i^2 are a bounded linear least-squares problem, and
      each coil's wrench is the one-coil structure g0 + L a + e (n.a)^2: the joint solve is a projected,
      damped Newton over all (s_i, a_i) (``_kernels.joint_newton``), from starts built with the one-coil
      solver: greedy (each coil in rank order takes what it can of what the others left), equal shares
      (each coil aims at w_des / K), and the one-coil allocation itself;
    - the one-coil allocation over the band (``allocate`` with ``freq_bounds_hz``) is a candidate too,
      so the result is never worse than it; when it meets w_des it is the answer: exactly (``tolerance``),
      or with ``single_tolerance`` within that relative residual (``relative_residual``; e.g.
      MET_TOLERANCE, so that several coils come on only for requests one coil does not meet, which
      keeps "met" monotone in the request's size for ``scaled_to_authority``). ``preferred_coil`` and
      ``switch_margin`` are its hysteresis in the coil choice (see ``allocate``);
    - ``m_max_at``: the strength bound as a function of frequency (see ``allocate``): each slot's coil
      is bounded by min(m_max, m_max_at(f)), and the slots are placed by the capacity times that bound
      squared.
    """
    p_W, w_des, coils, weights = _validate(p_W, w_des, coil_positions, m_max, weights)
    if not (np.isfinite(switch_margin) and switch_margin >= 0):
        raise ValueError(f"switch_margin must be finite and >= 0, got {switch_margin!r}")
    if single_tolerance is not None and not (np.isfinite(single_tolerance) and single_tolerance >= 0):
        raise ValueError(f"single_tolerance must be finite and >= 0 (or None), got {single_tolerance!r}")
    lo, hi = _frequency_band(freq_bounds_hz)
    if not (np.isfinite(min_separation_hz) and min_separation_hz > 0):
        raise ValueError(f"min_separation_hz must be finite and > 0, got {min_separation_hz!r}")
    num_coils = len(coils)
    nothing = float(np.sum(weights * w_des**2))
    usable = np.flatnonzero(usable_coils(p_W, coils, radius, max_distance))

    def result(strengths, axes, freqs, coil_index, wrench, iterations, in_workspace=True):
        commands = np.zeros((num_coils, 5))
        for m, a, f, i in zip(strengths, axes, freqs, coil_index):
            if m > 0:
                commands[i] = [m, *a, f]
        residual = float(np.sum(weights * (w_des - wrench) ** 2))
        return MultiAllocation(commands=commands, wrench=wrench, residual=residual, iterations=int(iterations),
                               in_workspace=in_workspace)

    if len(usable) == 0:
        return result([], [], [], [], np.zeros(6), 0, in_workspace=False)
    if np.linalg.norm(np.sqrt(weights) * w_des) < NEGLIGIBLE_WRENCH:
        return result([], [], [], [], np.zeros(6), 0)
    count = min(len(usable), int(np.floor((hi - lo) / min_separation_hz + 1e-9)) + 1)
    n, _ = _unit_canonical(p_W - coils[usable], radius, conductivity, [hi], canonical)
    rho = float(np.median(np.linalg.norm(p_W - coils[usable], axis=1)))
    plain = _capacity(rho, radius, conductivity, canonical, 0.5 * (lo + hi))

    def capacity(freqs):  # what a frequency can do at the strength the coils realise there
        return plain(freqs) * (_strength_bounds(m_max, m_max_at, freqs) / m_max) ** 2
    slots = frequency_slots((lo, hi), count, min_separation_hz, capacity)
    bounds = _strength_bounds(m_max, m_max_at, slots)
    single = allocate(p_W, w_des, coils, radius, conductivity, slots[0], m_max, weights, canonical=canonical,
                      max_iterations=max_iterations, tolerance=tolerance, freq_bounds_hz=(lo, hi),
                      freq_step_hz=freq_step_hz, max_distance=max_distance, preferred_coil=preferred_coil,
                      switch_margin=switch_margin, m_max_at=m_max_at)
    as_multi = result([single.dipole_strength], [single.axis], [single.freq_hz], [single.coil], single.wrench,
                      single.iterations)
    enough = tolerance if single_tolerance is None else max(tolerance, single_tolerance)
    if count == 1 or single.residual <= enough**2 * nothing:
        return as_multi
    # Every usable coil at every slot: subproblem slot * U + coil.
    num_usable = len(usable)
    n, c = _unit_canonical(p_W - coils[usable], radius, conductivity, slots, canonical)
    problem = _Problem(n, _scaled(c, (bounds / m_max) ** 2), w_des, weights, m_max)
    d = problem.d
    top = problem.take(np.arange(num_usable))
    costs, _, _ = _kernels.grid_scan(top.g0, top.linear, top.e, top.n, d, _CANDIDATES, _NEIGHBOURS)
    rank = np.argsort(costs.min(axis=1), kind="stable")[:count]  # most capable first
    joint = problem.take(np.arange(count) * num_usable + rank)  # coil rank[j] at slots[j]
    iterations = single.iterations
    starts = []
    # Greedy: each coil in rank order takes what it can of what the others left.
    s0, w0, target = np.zeros(count), np.tile([0.0, 0.0, 1.0], (count, 1)), d.copy()
    for j in range(count):
        s0[j], w0[j], _, used = _one_coil(joint.take([j]), target, max_iterations, tolerance)
        target = target - s0[j] * joint.g(w0[j][None])[0]
        iterations += used
    starts.append((s0, w0))
    # Equal shares.
    s0, w0 = np.zeros(count), np.tile([0.0, 0.0, 1.0], (count, 1))
    for j in range(count):
        s0[j], w0[j], _, used = _one_coil(joint.take([j]), d / count, max_iterations, tolerance)
        iterations += used
    starts.append((s0, w0))
    # The one-coil allocation, where its coil is among the ranked ones.
    where = np.flatnonzero(usable[rank] == single.coil)
    if single.dipole_strength > 0 and len(where):
        s0, w0 = np.zeros(count), np.tile([0.0, 0.0, 1.0], (count, 1))
        s0[where[0]], w0[where[0]] = min(1.0, (single.dipole_strength / bounds[where[0]]) ** 2), single.axis
        starts.append((s0, w0))
    best = None
    for s0, w0 in starts:
        s, w, cost, used = _kernels.joint_newton(joint.g0, joint.linear, joint.e, joint.n, d, s0, w0,
                                                 max_iterations, tolerance)
        iterations += used
        if best is None or cost < best[2]:
            best = (s, w, cost)
    s, w, _ = best
    strengths = bounds * np.sqrt(s)
    axes = w / np.linalg.norm(w, axis=1, keepdims=True)
    wrench = np.zeros(6)
    for j in range(count):
        if strengths[j] > 0:
            wrench += strengths[j] ** 2 * continuous_wrench_from_canonical(n[rank[j]], axes[j], _take(c, (j, rank[j])))
    multi = result(strengths, axes, slots, usable[rank], wrench, iterations)
    return multi if multi.residual < single.residual else as_multi


def may_allocate(w_des, state, radius, conductivity, staleness, max_staleness, usable):
    """The allocators' safety rule (systems.allocator, systems.spatial_allocator): True only when the
    request ``w_des``, the estimated ``state``, the believed ``radius`` [m] and ``conductivity`` [S/m] and
    the pose's ``staleness`` [s] are all finite, radius > 0, conductivity >= 0, the pose is at most
    ``max_staleness`` s old and some coil is ``usable`` (bool (N,)); otherwise every coil goes off."""
    inputs = np.concatenate([np.ravel(w_des), np.ravel(state), [radius, conductivity, staleness]])
    return bool(np.all(np.isfinite(inputs)) and radius > 0 and conductivity >= 0 and staleness <= max_staleness
                and np.any(usable))


# --- Requests beyond the coils' authority -----------------------------------------------------------------

def relative_residual(result, w_des, weights):
    """sqrt(residual / sum_k q_k w_des,k^2) of an allocation ``result`` for ``w_des``: the weighted error's
    norm relative to the weighted request's (0 for a zero request)."""
    size = float(np.sum(np.asarray(weights, dtype=float) * np.asarray(w_des, dtype=float) ** 2))
    return float(np.sqrt(result.residual / size)) if size > 0 else 0.0


MET_TOLERANCE = 1e-3
"""The relative residual (``relative_residual``) within which an allocation meets its request
(``scaled_to_authority``; ``allocate_multi``'s ``single_tolerance`` in the Allocator)."""


def scaled_to_authority(solve, w_des, weights, tolerance=MET_TOLERANCE, bisections=6):
    """The allocation of the largest fraction alpha w_des (0 < alpha <= 1) the coils can meet, for a request
    beyond their authority: ``solve(w)`` (a function of a desired wrench (6) returning an Allocation or
    MultiAllocation, e.g. ``allocate`` with everything else fixed) is called on w_des first; if its
    relative residual (``relative_residual``) is above ``tolerance``, alpha is searched by bisection
    (``bisections`` steps on [0, 1], the first trial at the fraction of w_des the least-squares answer
    delivers along it) for the largest alpha met within ``tolerance``. Returns (result, alpha).

    Scaling keeps the request's direction: the least-squares answer to an infeasible request trades the
    rows against each other by their weights (on the planar rig, a yaw torque kick for a little more force),
    the scaled one delivers less of every row. Every model wrench is M^2 g(a), so a met request stays met
    when scaled down (the feasible set is star-shaped about 0) and the bisection is sound. When no trial
    is met (a direction no coil can push in), the least-squares answer is returned with alpha 1."""
    w_des = np.asarray(w_des, dtype=float)
    weights = np.asarray(weights, dtype=float)
    result = solve(w_des)
    if relative_residual(result, w_des, weights) <= tolerance:
        return result, 1.0
    size = float(np.sum(weights * w_des**2))
    lo, hi, best = 0.0, 1.0, None
    alpha = float(np.clip(np.sum(weights * result.wrench * w_des) / size, 0.0, 1.0))
    for _ in range(bisections + 1):
        if not lo < alpha < hi:
            alpha = 0.5 * (lo + hi)
        trial = solve(alpha * w_des)
        if relative_residual(trial, alpha * w_des, weights) <= tolerance:
            lo, best = alpha, trial
        else:
            hi = alpha
        alpha = 0.5 * (lo + hi)
    return (result, 1.0) if best is None else (best, lo)
