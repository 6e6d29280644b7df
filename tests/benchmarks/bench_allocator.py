"""Allocator benchmark (`make bench`): our Newton against scipy's SLSQP on the same problems and the
same starts, measured in one run; the several-coil allocator's force reach against the paper's one-coil
allocation; and the simulated Block U's wall time.

Reports median solve times (per problem the best of a few runs, each method in its own loop), their
ratio and the residuals side by side; results also go to out/bench/allocator.json,
out/bench/multi_coil.json and out/bench/block_u.json. Targets: one coil (issue 17): <= 1 ms median for
4 coils, >= 50x faster than SLSQP at equal or better residual, within 1% of a dense global search
(the in-loop median is bench_performance.py's); several coils (issue 15): median solve <= 5 ms for 4
coils, largest pure planar force met within 1% >= 1.3x the one-coil allocation's on average and never
smaller; Block U (72 min) under 3 min wall.
"""

import json
import time
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from drake_eddy.control import allocation
from drake_eddy.control.allocation import PLANAR_WEIGHTS, allocate, allocate_multi, allocation_starts
from drake_eddy.physics.wrench_model import canonical_values, continuous_wrench, continuous_wrench_from_canonical

COILS = np.array([[0.1, 0.1, -0.15], [-0.1, 0.1, -0.15], [-0.1, -0.1, -0.15], [0.1, -0.1, -0.15]])
R, SIGMA, F, M_MAX = 0.02, 5.8e7, 10.0, 40.0
WEIGHTS = PLANAR_WEIGHTS * np.array([1, 1, 100.0, 1, 1, 1])
BAND = (8.5, 11.5)


def problems(count, seed=0):
    rng = np.random.default_rng(seed)
    for k in range(count):
        p = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-0.12, 0.12), -0.03])
        if k % 2:
            w_des = continuous_wrench(p - COILS[rng.integers(4)], rng.normal(size=3), rng.uniform(5, 40), F, R, SIGMA)
        else:
            w_des = rng.normal(size=6) * np.array([3e-6] * 3 + [3e-5] * 3)
        yield p, w_des


def slsqp(p, w_des):
    """SLSQP over (M, psi, xi), axis (sin psi cos xi, sin psi sin xi, cos psi), from allocate's starts."""
    n, c = allocation._unit_canonical(p - COILS, R, SIGMA, F, None)
    coil_of, s0, w0 = allocation_starts(n, c, w_des, WEIGHTS, M_MAX)
    scale = np.sum(WEIGHTS * w_des**2)
    best = np.inf
    for coil, s, w in zip(coil_of, s0, w0):
        def cost(x, coil=coil):
            axis = np.array([np.sin(x[1]) * np.cos(x[2]), np.sin(x[1]) * np.sin(x[2]), np.cos(x[1])])
            model = continuous_wrench(p - COILS[coil], axis, x[0], F, R, SIGMA)
            return np.sum(WEIGHTS * (w_des - model) ** 2) / scale
        x0 = [M_MAX * np.sqrt(s), np.arccos(np.clip(w[2], -1, 1)), np.arctan2(w[1], w[0])]
        result = minimize(cost, x0, method="SLSQP", bounds=[(0, M_MAX), (0, np.pi), (-np.pi, np.pi)],
                          options=dict(ftol=1e-14, maxiter=200))
        best = min(best, result.fun * scale)
    return best


def dense_search(p, w_des, count=20000):
    """The global reference: every coil, ``count`` axes (a Fibonacci sphere), the exact best M^2 in
    [0, m_max^2] for each (least squares in s = M^2, clipped); the lowest weighted squared residual."""
    axes = allocation.fibonacci_sphere(count)
    best = np.inf
    for coil in COILS:
        offset = p - coil
        rho = np.linalg.norm(offset)
        g = continuous_wrench_from_canonical(np.broadcast_to(offset / rho, axes.shape), axes,
                                             canonical_values(rho, 1.0, F, R, SIGMA))
        s = np.clip(np.sum(g * WEIGHTS * w_des, 1) / np.maximum(np.sum(g * WEIGHTS * g, 1), 1e-300), 0, M_MAX**2)
        best = min(best, np.min(np.sum(WEIGHTS * (w_des - s[:, None] * g) ** 2, 1)))
    return best


def best_times(solvers, cases, rounds):
    """Per solver: (per-case results, per-case best wall time). Each round runs every solver over all
    cases in its own loop (so none runs with another's data in the caches), and the rounds alternate
    the solvers so that a drift in the machine's speed reaches all of them alike."""
    times = [np.full(len(cases), np.inf) for _ in solvers]
    results = [[] for _ in solvers]
    for k in range(rounds):
        for solve, best, out in zip(solvers, times, results):
            for i, (p, w_des) in enumerate(cases):
                start = time.perf_counter()
                result = solve(p, w_des)
                best[i] = min(best[i], time.perf_counter() - start)
                if k == 0:
                    out.append(result)
    return list(zip(results, times))


def test_allocator_against_slsqp():
    cases = list(problems(100))
    (ours, ours_t), (theirs_r, theirs_t) = best_times(
        [lambda p, w_des: allocate(p, w_des, COILS, R, SIGMA, F, M_MAX, WEIGHTS), slsqp], cases, rounds=3)
    ours_r = [a.residual for a in ours]
    scales = [np.sum(WEIGHTS * w_des**2) for _, w_des in cases]
    ours_r, theirs_r, scales = map(np.array, (ours_r, theirs_r, scales))
    result = {
        "problems": len(ours_t),
        "newton_median_s": float(np.median(ours_t)),
        "slsqp_median_s": float(np.median(theirs_t)),
        "speedup_median": float(np.median(theirs_t) / np.median(ours_t)),
        "newton_relative_residual_median": float(np.median(ours_r / scales)),
        "slsqp_relative_residual_median": float(np.median(theirs_r / scales)),
        "fraction_newton_equal_or_better": float(np.mean(ours_r <= theirs_r * (1 + 1e-6) + 1e-12 * scales)),
    }
    # Optimality against a dense global search (every coil, 20000 axes each, the exact best M^2 per axis):
    # within 1% of its residual (or both below 1e-12 of the request: a feasible request met).
    dense = np.array([dense_search(p, w_des) for p, w_des in cases])
    within = ours_r <= 1.01 * dense + 1e-12 * scales
    result["fraction_within_1pct_of_dense_search"] = float(np.mean(within))
    result["worst_residual_over_dense"] = float(np.max((ours_r - 1e-12 * scales) / np.maximum(dense, 1e-300)))
    print("\nallocator benchmark (4 coils, planar weights, 100 problems, half feasible):")
    for key, value in result.items():
        print(f"  {key:<36s} {value:.4g}")
    print(f"  target: median <= 1 ms ({result['newton_median_s'] * 1e3:.3f} ms), >= 50x SLSQP "
          f"({result['speedup_median']:.0f}x), within 1% of a dense global search "
          f"({result['fraction_within_1pct_of_dense_search']:.0%} of the problems)")
    out = Path("out/bench")
    out.mkdir(parents=True, exist_ok=True)
    (out / "allocator.json").write_text(json.dumps(result, indent=2))
    assert result["newton_median_s"] <= 1e-3 and result["speedup_median"] >= 50.0  # issue 17's targets
    assert result["fraction_within_1pct_of_dense_search"] == 1.0 and result["fraction_newton_equal_or_better"] == 1.0


def largest_force_met(solve, p, direction, lo=1e-7, hi=1e-2, halvings=18):
    """The largest pure planar force (magnitude F [N] along the unit ``direction`` (2,), zero torque
    asked) that ``solve(p, w_des)`` meets within 1%: sqrt(residual) <= 0.01 F, residual the weighted
    squared error (tau_z weighted 100, so the torque error counts at a 0.1 m lever; sum q w_des^2 =
    F^2). Met-ness is monotone in F for an exact allocator (scaling every M^2 by c < 1 scales the
    error by c), so the largest such F is found by bisection on log F between ``lo`` (met) and ``hi``
    (not met), to a relative precision of ln(hi / lo) / 2^halvings (4e-5 here)."""
    def met(force):
        w_des = np.array([0.0, 0.0, 0.0, force * direction[0], force * direction[1], 0.0])
        return np.sqrt(solve(p, w_des).residual) <= 0.01 * force
    assert met(lo) and not met(hi)
    for _ in range(halvings):
        mid = np.sqrt(lo * hi)
        lo, hi = (mid, hi) if met(mid) else (lo, mid)
    return lo


def test_multi_coil_reach_and_time():
    """Over a 5 x 5 grid of object positions across the rig's 0.1 m square (z = -0.03 m) and 12 force
    directions: the largest pure planar force each allocator meets within 1% (``largest_force_met``),
    the several-coil one with frequencies in 8.5-11.5 Hz against the paper's one coil at 10 Hz; and the
    several-coil solve time on the 100 allocator problems and on planar forces at the rig's reach."""
    def one(p, w_des):
        return allocate(p, w_des, COILS, R, SIGMA, F, M_MAX, WEIGHTS)

    def multi(p, w_des):
        return allocate_multi(p, w_des, COILS, R, SIGMA, BAND, M_MAX, WEIGHTS)

    ratios, reach_one, reach_multi = [], [], []
    start = time.perf_counter()
    for x in np.linspace(-0.05, 0.05, 5):
        for y in np.linspace(-0.05, 0.05, 5):
            for angle in np.arange(12) * np.pi / 6:
                p, direction = np.array([x, y, -0.03]), np.array([np.cos(angle), np.sin(angle)])
                reach_one.append(largest_force_met(one, p, direction))
                reach_multi.append(largest_force_met(multi, p, direction))
                ratios.append(reach_multi[-1] / reach_one[-1])
    reach_time = time.perf_counter() - start
    rng = np.random.default_rng(1)
    forces = [(np.array([*rng.uniform(-0.05, 0.05, 2), -0.03]), np.array([0, 0, 0, *rng.normal(size=2) * 2e-4, 0]))
              for _ in range(100)]
    cases = list(problems(100)) + forces
    [(_, times)] = best_times([multi], cases, rounds=3)
    ratios = np.array(ratios)
    result = {
        "positions": 25, "directions": 12,
        "force_ratio_mean": float(ratios.mean()), "force_ratio_min": float(ratios.min()),
        "force_ratio_median": float(np.median(ratios)), "force_ratio_max": float(ratios.max()),
        "one_coil_force_median_N": float(np.median(reach_one)),
        "multi_coil_force_median_N": float(np.median(reach_multi)),
        "multi_median_s": float(np.median(times)), "multi_median_allocator_problems_s": float(np.median(times[:100])),
        "multi_median_planar_forces_s": float(np.median(times[100:])), "multi_max_s": float(times.max()),
        "reach_search_wall_s": reach_time,
    }
    print("\nseveral-coil allocator (4 coils, 8.5-11.5 Hz, >= 1 Hz apart) against one coil at 10 Hz:")
    for key, value in result.items():
        print(f"  {key:<36s} {value:.4g}")
    print(f"  target: force ratio mean >= 1.3 ({ratios.mean():.2f}), never < 1 (min {ratios.min():.2f}); "
          f"median solve <= 5 ms ({result['multi_median_s'] * 1e3:.2f} ms)")
    out = Path("out/bench")
    out.mkdir(parents=True, exist_ok=True)
    (out / "multi_coil.json").write_text(json.dumps(result, indent=2))
    assert ratios.mean() >= 1.3
    assert ratios.min() >= 1.0 - 1e-4  # never smaller, up to the bisection's precision (4e-5)
    assert result["multi_median_s"] <= 5e-3


def test_block_u_wall_time(tmp_path):
    from drake_eddy.experiment import run_experiment
    from drake_eddy.scenario import load_scenario

    scenario = load_scenario("diagrams/square.yaml", "BlockUCopper")
    summary = run_experiment(scenario, tmp_path, progress=True)
    result = {key: summary[key] for key in ("sim_time_s", "wall_time_s", "realtime_factor")}
    result["tracking"] = summary["tracking"]
    result["target_wall_s"] = 180.0
    print(f"\nBlock U (ideal sensor): {summary['sim_time_s']:.0f} s simulated in {summary['wall_time_s']:.1f} s wall "
          f"({summary['realtime_factor']:.1f}x realtime; target: under 180 s), "
          f"mean position error {summary['tracking']['position_error_mean_m'] * 1e3:.3f} mm")
    out = Path("out/bench")
    out.mkdir(parents=True, exist_ok=True)
    (out / "block_u.json").write_text(json.dumps(result, indent=2))
