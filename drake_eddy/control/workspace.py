"""What a coil layout can do at a point: the largest wrench it meets in every direction (pure numpy).

Used to choose the microgravity coil layout (diagrams/microgravity.yaml, README "Microgravity"): for a
direction d of the 6-D wrench [tau; f], ``reach_along`` is the largest t such that the allocator meets
t d within a relative residual ``tolerance`` (|W^(1/2) (w - t d)| <= tolerance |W^(1/2) t d|); the
worst case over many directions is the radius of the largest ball of wrenches (in the weighted norm)
that the layout and allocator deliver in full. Every wrench of the model scales with M^2 and the
coils' wrenches at distinct frequencies add, so the reachable set is a cone cut off by m_max: along a
ray it is an interval [0, t_max], which bisection finds (up to the allocator's optimality).

Weights: torque and force have different units; ``balanced_weights(rho)`` measures torque in units of
one coil's best torque per unit of its best force at the distance rho, tau_theta(90) / f_phi(90) =
(4/9) rho (physics.md section 2: beta''/(2 pi) T0 against 9 beta''/(8 pi) T0 / rho), so that a unit
ball asks as much of the coils in torque as in force.

``python -m drake_eddy.control.workspace`` prints the comparison of the candidate layouts.
"""

import numpy as np

from drake_eddy.control.allocation import MIN_SEPARATION_HZ, allocate, allocate_multi


def balanced_weights(rho):
    """The diagonal of Q (6,) over [tau; f] that counts a torque of (4/9) rho [m] N m as much as a force
    of 1 N: [(9 / (4 rho))^2] * 3 + [1] * 3 [m^-2 and 1]."""
    if not (np.isfinite(rho) and rho > 0):
        raise ValueError(f"rho must be finite and > 0, got {rho!r}")
    return np.array([(9.0 / (4.0 * rho)) ** 2] * 3 + [1.0] * 3)


def study_directions(count=200, seed=0, weights=None):
    """Unit directions (12 + count, 6) of the wrench space in the ``weights``' norm (|W^(1/2) d| = 1): the
    twelve signed axes (pure torques and forces) and ``count`` random ones (seeded, uniform on the
    sphere of the weighted space)."""
    q = np.ones(6) if weights is None else np.asarray(weights, dtype=float)
    rng = np.random.default_rng(seed)
    unit = np.vstack([np.eye(6), -np.eye(6), rng.normal(size=(int(count), 6))])
    unit /= np.linalg.norm(unit, axis=1, keepdims=True)
    return unit / np.sqrt(q)


def _meets(p_W, wrench, coils, radius, conductivity, m_max, weights, freq_bounds_hz, tolerance, multi,
           min_separation_hz):
    if multi:
        result = allocate_multi(p_W, wrench, coils, radius, conductivity, freq_bounds_hz, m_max, weights,
                                min_separation_hz=min_separation_hz)
    else:
        result = allocate(p_W, wrench, coils, radius, conductivity, float(np.mean(freq_bounds_hz)), m_max, weights)
    return result.residual <= tolerance**2 * float(np.sum(weights * wrench**2))


def reach_along(p_W, direction, coil_positions, radius, conductivity, m_max, weights, freq_bounds_hz=(8.5, 11.5),
                tolerance=0.01, multi=True, min_separation_hz=MIN_SEPARATION_HZ, lowest=1e-12, highest=1.0,
                precision=0.01):
    """The largest t (in units of ``direction``, [N] and [N m] for a unit direction in newtons) such that
    the allocation of t ``direction`` (6,) at ``p_W`` [m] meets it within ``tolerance`` (module
    docstring): the multi-coil allocator over ``freq_bounds_hz`` [Hz] (``multi``), else one coil at the
    band's middle. Geometric bisection between ``lowest`` and ``highest`` to a ratio of 1 +
    ``precision``; 0 if even ``lowest`` is not met."""
    direction = np.asarray(direction, dtype=float).reshape(6)
    weights = np.asarray(weights, dtype=float).reshape(6)
    coils = np.asarray(coil_positions, dtype=float).reshape(-1, 3)

    def meets(t):
        return _meets(p_W, t * direction, coils, radius, conductivity, m_max, weights, freq_bounds_hz, tolerance,
                      multi, min_separation_hz)

    if not meets(lowest):
        return 0.0
    lo, hi = lowest, highest
    if meets(hi):
        return hi
    while hi / lo > 1.0 + precision:
        mid = np.sqrt(lo * hi)
        lo, hi = (mid, hi) if meets(mid) else (lo, mid)
    return lo


def worst_case_reach(p_W, coil_positions, radius, conductivity, m_max, weights, directions, refine_starts=0,
                     refine_iterations=40, seed=0, **kwargs):
    """(the smallest reach, its direction (6,), the reaches (K,) along ``directions`` (K, 6) of unit
    weighted norm): the radius of the largest ball of wrenches, in the weighted norm, met everywhere.

    The minimum over a finite sample of a 6-D sphere overestimates the true one; with
    ``refine_starts`` > 0 a random local search (``refine_iterations`` trials, a step shrinking by 7%
    after each failure, seeded by ``seed``) from each of the lowest sampled directions looks for lower
    reaches. ``kwargs`` go to ``reach_along``."""
    weights = np.asarray(weights, dtype=float).reshape(6)
    scale = np.sqrt(weights)
    directions = np.asarray(directions, dtype=float).reshape(-1, 6)

    def reach(d):
        return reach_along(p_W, d, coil_positions, radius, conductivity, m_max, weights, **kwargs)

    reaches = np.array([reach(d) for d in directions])
    k = int(np.argmin(reaches))
    worst, worst_direction = float(reaches[k]), directions[k]
    rng = np.random.default_rng(seed)
    for start in np.argsort(reaches, kind="stable")[:refine_starts]:
        u, value, step = directions[start] * scale, reaches[start], 0.3
        for _ in range(refine_iterations):
            trial = u + step * rng.normal(size=6)
            trial /= np.linalg.norm(trial)
            trial_value = reach(trial / scale)
            if trial_value < value:
                u, value = trial, trial_value
            else:
                step *= 0.93
        if value < worst:
            worst, worst_direction = float(value), u / scale
    return worst, worst_direction, reaches


def tetrahedron(distance):
    """A regular tetrahedron of coil positions (4, 3) [m] at ``distance`` [m] from the origin: the cube's
    corners (+-1, +-1, +-1) / sqrt(3) with an even number of minus signs."""
    return distance / np.sqrt(3.0) * np.array([[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0],
                                               [-1.0, -1.0, 1.0]])


def octahedron(distance):
    """Six coil positions (6, 3) [m] on the axes, +-``distance`` along x, y and z."""
    return distance * np.vstack([np.eye(3), -np.eye(3)])


def cube_corners(distance):
    """Eight coil positions (8, 3) [m], the cube's corners at ``distance`` from the origin."""
    return distance / np.sqrt(3.0) * np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)],
                                              dtype=float)


def ring(distance):
    """Four coil positions (4, 3) [m] around the object in one plane: +-``distance`` along x and y."""
    return distance * np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def below(distance):
    """The water rig's four coils (4, 3) [m] under the object, (+-0.10, +-0.10, -0.15) scaled to
    ``distance`` from the origin."""
    rig = np.array([[0.10, 0.10, -0.15], [-0.10, 0.10, -0.15], [-0.10, -0.10, -0.15], [0.10, -0.10, -0.15]])
    return rig * distance / np.linalg.norm(rig[0])


LAYOUTS = {"tetrahedron (4)": tetrahedron, "ring in a plane (4)": ring, "below, as the water rig (4)": below,
           "octahedron (6)": octahedron, "cube corners (8)": cube_corners}
"""The candidate layouts of the microgravity study: name -> function of the distance [m]."""


def layout_study(distance=0.15, radius=0.02, conductivity=5.8e7, m_max=40.0, freq_bounds_hz=(8.5, 11.5),
                 count=200, seed=0, tolerance=0.01, refine_starts=4, precision=0.005):
    """{layout name: (worst-case reach refined, worst over the sampled directions, median)} [N, in the
    balanced weights' norm] at the centre of every LAYOUTS candidate at ``distance`` [m] (the copper
    sphere by default), over ``study_directions(count, seed)`` (``worst_case_reach``)."""
    weights = balanced_weights(distance)
    directions = study_directions(count, seed, weights)
    table = {}
    for name, layout in LAYOUTS.items():
        worst, _, reaches = worst_case_reach(np.zeros(3), layout(distance), radius, conductivity, m_max, weights,
                                             directions, refine_starts=refine_starts, seed=seed,
                                             freq_bounds_hz=freq_bounds_hz, tolerance=tolerance, precision=precision)
        table[name] = (worst, float(reaches.min()), float(np.median(reaches)))
    return table


if __name__ == "__main__":  # pragma: no cover - the study's table, for the README
    for layout, (worst, sampled, median) in layout_study().items():
        print(f"{layout:30s} worst {worst:.3g} N (sampled {sampled:.3g} N), median {median:.3g} N")
