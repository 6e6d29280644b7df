"""Tests of the wrench allocator (the paper's Eq. 17) and the three-mode baseline."""

import numpy as np
import pytest

from drake_eddy.control.allocation import (
    PLANAR_WEIGHTS,
    Allocation,
    allocate,
    allocate_canonical,
    fibonacci_sphere,
    relative_residual,
    scaled_to_authority,
    usable_coils,
)
from drake_eddy.physics.wrench_model import (
    canonical_theta_error,
    canonical_values,
    continuous_wrench,
    continuous_wrench_from_canonical,
)

COILS = np.array([[0.1, 0.1, -0.15], [-0.1, 0.1, -0.15], [-0.1, -0.1, -0.15], [0.1, -0.1, -0.15]])
R, SIGMA, F, M_MAX = 0.02, 5.8e7, 10.0, 40.0
PLANAR = PLANAR_WEIGHTS * np.array([1, 1, 100.0, 1, 1, 1])  # tau_z weighted as at a 0.1 m lever
WEIGHTS = {"full": np.ones(6), "planar": PLANAR}


def random_position(rng):
    return np.array([rng.uniform(-0.2, 0.2), rng.uniform(-0.12, 0.12), -0.03])


def dense_search(p, w_des, weights, count=20000):
    """Global reference: every coil, ``count`` axes, the exact best M^2 for each."""
    dirs = fibonacci_sphere(count)
    best = np.inf
    for coil in COILS:
        offset = p - coil
        rho = np.linalg.norm(offset)
        g = continuous_wrench_from_canonical(np.broadcast_to(offset / rho, dirs.shape), dirs,
                                             canonical_values(rho, 1.0, F, R, SIGMA))
        s = np.clip(np.sum(g * weights * w_des, 1) / np.sum(g * weights * g, 1), 0, M_MAX**2)
        best = min(best, np.min(np.sum(weights * (w_des - s[:, None] * g) ** 2, 1)))
    return best


def check_bounds(result):
    assert np.all(np.isfinite(result.axis)) and np.all(np.isfinite(result.wrench)) and np.isfinite(result.residual)
    assert 0 <= result.dipole_strength <= M_MAX
    assert np.linalg.norm(result.axis) == pytest.approx(1.0)
    assert result.coil in range(len(COILS))


@pytest.mark.parametrize("weights", WEIGHTS, ids=list(WEIGHTS))
def test_recovers_feasible_wrenches(weights):
    rng = np.random.default_rng(0)
    q = WEIGHTS[weights]
    for _ in range(60):
        p = random_position(rng)
        coil, strength = rng.integers(4), rng.uniform(5, 40)
        axis = rng.normal(size=3)
        w_des = continuous_wrench(p - COILS[coil], axis, strength, F, R, SIGMA)
        result = allocate(p, w_des, COILS, R, SIGMA, F, M_MAX, q)
        check_bounds(result)
        assert np.sqrt(result.residual / np.sum(q * w_des**2)) < 1e-6
        # The reported wrench is the model's wrench for the returned decision.
        expected = continuous_wrench(p - COILS[result.coil], result.axis, result.dipole_strength, F, R, SIGMA)
        np.testing.assert_allclose(result.wrench, expected, rtol=1e-9, atol=1e-20)


@pytest.mark.parametrize("weights", WEIGHTS, ids=list(WEIGHTS))
def test_infeasible_wrenches_within_one_percent_of_a_dense_global_search(weights):
    rng = np.random.default_rng(1)
    q = WEIGHTS[weights]
    for _ in range(25):
        p = random_position(rng)
        w_des = rng.normal(size=6) * np.array([3e-6] * 3 + [3e-5] * 3)
        result = allocate(p, w_des, COILS, R, SIGMA, F, M_MAX, q)
        check_bounds(result)
        assert result.residual <= 1.01 * dense_search(p, w_des, q) + 1e-30


def test_strength_bound_binds_for_a_large_request():
    p = np.array([0.0, 0.0, -0.03])
    w_des = continuous_wrench(p - COILS[0], [0, 1.0, 0], M_MAX, F, R, SIGMA) * 9.0  # needs M = 3 m_max
    result = allocate(p, w_des, COILS, R, SIGMA, F, M_MAX, np.ones(6))
    assert result.dipole_strength == pytest.approx(M_MAX)
    check_bounds(result)


def test_zero_request_switches_off_and_deterministic():
    p = np.array([0.02, -0.01, -0.03])
    off = allocate(p, np.zeros(6), COILS, R, SIGMA, F, M_MAX, PLANAR)
    assert off.dipole_strength == 0 and off.residual == 0
    np.testing.assert_array_equal(off.command(4, F), 0)
    # Only unweighted components requested: nothing to do either.
    assert allocate(p, [1e-6, 0, 0, 0, 0, 1e-5], COILS, R, SIGMA, F, M_MAX, PLANAR).dipole_strength == 0
    w_des = np.array([0, 0, 1e-7, 2e-5, -1e-5, 0])
    a, b = (allocate(p, w_des, COILS, R, SIGMA, F, M_MAX, PLANAR) for _ in range(2))
    assert a.coil == b.coil and a.dipole_strength == b.dipole_strength and np.array_equal(a.axis, b.axis)


def test_attraction_cannot_be_made():
    """The induced force repels from every coil at theta = 0: a pull straight down towards the coils
    (the only direction no coil can push) gets the best partial answer, never NaN."""
    p = np.array([0.0, 0.0, -0.03])
    result = allocate(p, [0, 0, 0, 0, 0, -1e-4], COILS, R, SIGMA, F, M_MAX, np.ones(6))
    check_bounds(result)
    assert result.residual <= 1e-8 + 1e-30


def test_command_layout():
    result = Allocation(coil=2, dipole_strength=12.0, axis=np.array([0, 1.0, 0]), wrench=np.zeros(6),
                        residual=0.0, iterations=3)
    command = result.command(4, 10.0).reshape(4, 5)
    np.testing.assert_array_equal(command[2], [12.0, 0, 1, 0, 10.0])
    np.testing.assert_array_equal(command[[0, 1, 3]], 0)


@pytest.mark.parametrize("kwargs, name", [
    (dict(p_W=[np.nan, 0, 0]), "p_W"), (dict(w_des=np.zeros(5)), "w_des"), (dict(w_des=[np.inf] + [0] * 5), "w_des"),
    (dict(m_max=0.0), "m_max"), (dict(weights=-np.ones(6)), "weights"),
    (dict(coil_positions=np.zeros((4, 2))), "coil_positions")])
def test_bad_input(kwargs, name):
    args = dict(p_W=[0, 0, -0.03], w_des=np.ones(6) * 1e-5, coil_positions=COILS, radius=R, conductivity=SIGMA,
                freq_hz=F, m_max=M_MAX, weights=np.ones(6))
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        allocate(**args)


def test_canonical_baseline_uses_only_canonical_poses_and_is_never_better():
    rng = np.random.default_rng(3)
    for _ in range(25):
        p = random_position(rng)
        w_des = rng.normal(size=6) * np.array([3e-6] * 3 + [3e-5] * 3)
        q = PLANAR
        base = allocate_canonical(p, w_des, COILS, R, SIGMA, F, M_MAX, q)
        check_bounds(base)
        if base.dipole_strength > 0:
            assert canonical_theta_error(p - COILS[base.coil], base.axis) < 1e-9
        full = allocate(p, w_des, COILS, R, SIGMA, F, M_MAX, q)
        assert full.residual <= base.residual * (1 + 1e-9) + 1e-30  # the continuous model's set is larger


def test_canonical_baseline_recovers_a_canonical_wrench():
    p = np.array([0.05, 0.02, -0.03])
    offset = p - COILS[1]
    e = np.cross(offset, [0, 0, 1.0])
    w_des = continuous_wrench(offset, e, 30.0, F, R, SIGMA)  # theta = 90 deg: realisable by the baseline
    base = allocate_canonical(p, w_des, COILS, R, SIGMA, F, M_MAX, np.ones(6))
    assert np.sqrt(base.residual / np.sum(w_des**2)) < 1e-4


def test_vanishing_requests_are_finite():
    for scale in (1e-200, 1e-160, 1e-140):
        result = allocate([0.02, 0.0, -0.03], np.array([0, 0, 1, 2, -1, 0]) * scale, COILS, R, SIGMA, F, M_MAX, PLANAR)
        check_bounds(result)


def reduced_derivatives(problem, w):
    """The solver kernel's (s*, cost, basis (K, 3, 2), gradient (K, 2), Hessian (K, 2, 2)) at axes w (K, 3)."""
    from drake_eddy.control import _kernels

    k_ = len(w)
    out = [np.empty(k_), np.empty(k_), np.empty((k_, 3, 2)), np.empty((k_, 2)), np.empty((k_, 2, 2))]
    for k in range(k_):
        b1, b2, grad, hess = np.empty(3), np.empty(3), np.empty(2), np.empty((2, 2))
        out[0][k], out[1][k] = _kernels.reduced_derivatives(problem.g0[k], problem.linear[k], problem.e[k],
                                                            problem.n[k], problem.d, w[k], b1, b2, grad, hess)
        out[2][k], out[3][k], out[4][k] = np.column_stack([b1, b2]), grad, hess
    return out


def test_newton_derivatives_match_finite_differences():
    """The solver's closed-form gradient and Hessian of the reduced cost (s at its clipped
    least-squares value) in the tangent coordinates of the axis, against central differences of that
    cost along w(delta) = (w + B delta)/|w + B delta|, where s is inside its bounds and where it binds."""
    from drake_eddy.control.allocation import _Problem, _unit_canonical

    rng = np.random.default_rng(7)
    for weights in WEIGHTS.values():
        for size in (3e-5, 3e-3):  # s inside (0, 1); s at its bound 1
            p = random_position(rng)
            w_des = rng.normal(size=6) * np.array([size / 10] * 3 + [size] * 3)
            n, c = _unit_canonical(p - COILS, R, SIGMA, F, None)
            every = _Problem(n, c, w_des, weights, M_MAX)
            coil = np.repeat(np.arange(4), 50)
            w = rng.normal(size=(200, 3))
            w /= np.linalg.norm(w, axis=1, keepdims=True)
            s = reduced_derivatives(every.take(coil), w)[0]
            # Four axes per case where s is inside (0, 1) (small request) or binds at 1 (large one).
            pick = np.flatnonzero(((s > 0.05) & (s < 0.95)) if size < 1e-4 else (s == 1))[:4]
            assert len(pick) == 4
            problem, w = every.take(coil[pick]), w[pick]
            s, cost0, basis, grad, hess = reduced_derivatives(problem, w)

            def cost(x, w=w, basis=basis, problem=problem):  # x (4, 2) = delta; s re-optimised per axis
                a = w + np.einsum("kia,ka->ki", basis, x)
                a /= np.linalg.norm(a, axis=1, keepdims=True)
                g = problem.g(a)
                s_best = np.clip(g @ problem.d / np.sum(g * g, 1), 0, 1)
                return problem.cost(s_best, a)

            np.testing.assert_allclose(cost0, cost(np.zeros((4, 2))), rtol=1e-12)
            h = 1e-5
            for i in range(2):
                dx = np.zeros((4, 2))
                dx[:, i] = h
                np.testing.assert_allclose(grad[:, i], (cost(dx) - cost(-dx)) / (2 * h), rtol=1e-6, atol=1e-9)
                for j in range(2):
                    dy = np.zeros((4, 2))
                    dy[:, j] = h
                    fd = (cost(dx + dy) - cost(dx - dy) - cost(-dx + dy) + cost(-dx - dy)) / (4 * h * h)
                    np.testing.assert_allclose(hess[:, i, j], fd, rtol=1e-4, atol=1e-6)


def test_modified_newton_step_closed_form_against_eigh():
    from drake_eddy.control import _kernels

    rng = np.random.default_rng(5)
    for k in range(200):
        a = rng.normal(size=(2, 2))
        hess = a + a.T if k % 3 else np.eye(2) * rng.normal()  # every third: a repeated eigenvalue
        grad, step = rng.normal(size=2), np.empty(2)
        _kernels.modified_newton_step_2(hess, grad, step)
        values, vectors = np.linalg.eigh(hess)
        values = np.maximum(np.abs(values), 1e-8 * max(np.abs(values).max(), 1e-12))
        np.testing.assert_allclose(step, -vectors @ ((vectors.T @ grad) / values), rtol=1e-9, atol=1e-12)


def test_tangent_basis_is_orthonormal_everywhere():
    from drake_eddy.control import _kernels

    w = np.vstack([fibonacci_sphere(500), [[0, 0, 1.0], [0, 0, -1.0], [1.0, 0, 0.0], [0, 1.0, -0.0]]])
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    for v in w:
        b1, b2 = np.empty(3), np.empty(3)
        _kernels.tangent_basis(v, b1, b2)
        frame = np.column_stack([b1, b2, v])
        np.testing.assert_allclose(frame.T @ frame, np.eye(3), atol=1e-14)


@pytest.mark.parametrize("weights", WEIGHTS, ids=list(WEIGHTS))
def test_solver_form_of_the_model_is_the_continuous_model(weights):
    """The solver's g0 + L a + e (n.a)^2 on the weighted rows is the continuous model's wrench at M = 1,
    scaled into the normalised residual space."""
    from drake_eddy.control.allocation import _Problem, _unit_canonical

    rng = np.random.default_rng(11)
    q = WEIGHTS[weights]
    p, w_des = random_position(rng), rng.normal(size=6)
    n, c = _unit_canonical(p - COILS, R, SIGMA, F, None)
    problem = _Problem(n, c, w_des, q, M_MAX)
    axes = fibonacci_sphere(4 * 50).reshape(4, 50, 3)  # 50 axes per coil
    rows = q > 0
    scale = M_MAX**2 * np.sqrt(q[rows]) / np.linalg.norm(np.sqrt(q) * w_des)
    per_axis = type(c)(*(np.asarray(v)[0, :, None] for v in c))  # canonical values (4, 1): F = 1 frequency, 4 coils
    model = continuous_wrench_from_canonical(n[:, None, :], axes, per_axis)[..., rows] * scale
    np.testing.assert_allclose(problem.g(axes), model, rtol=1e-12, atol=1e-12 * np.abs(model).max())


# --- Scale: tiny requests are solved as well as large ones -------------------------------------------

@pytest.mark.parametrize("weights", WEIGHTS, ids=list(WEIGHTS))
def test_same_relative_accuracy_from_1e_14_to_1e_3_newton(weights):
    """The same feasible request scaled from 1e-14 N to 1e-3 N (m_max large enough for all): the
    relative residual stays at the solver's tolerance and M scales as sqrt(|w|) with the same axis."""
    q = WEIGHTS[weights]
    p = np.array([0.02, -0.01, -0.03])
    base = continuous_wrench(p - COILS[1], [0.3, 0.5, 0.8], 30.0, F, R, SIGMA)
    unit_request = base / np.linalg.norm(base[3:])
    m_max = 2000.0  # feasible up to about 0.3 N here
    results = {}
    for exponent in range(-14, -2):
        size = 10.0**exponent
        w_des = unit_request * size
        result = allocate(p, w_des, COILS, R, SIGMA, F, m_max, q)
        assert np.sqrt(result.residual / np.sum(q * w_des**2)) < 1e-7, size
        results[exponent] = result
    reference = results[-6]
    for exponent, result in results.items():
        assert result.coil == reference.coil
        expected = reference.dipole_strength * np.sqrt(10.0 ** (exponent + 6))
        assert result.dipole_strength == pytest.approx(expected, rel=1e-6)
        # The axis is determined up to the model's symmetries; the wrench is what must agree.
        np.testing.assert_allclose(result.wrench / 10.0**exponent, unit_request, rtol=0,
                                   atol=1e-6 * np.abs(unit_request).max())


# --- Validity: the far-field model and the workspace -------------------------------------------------

def test_object_far_outside_the_workspace_switches_everything_off():
    w_des = np.array([0, 0, 1e-7, 2e-5, -1e-5, 0])
    for p in ([2.0, 0.0, -0.03], [0.0, 0.0, 5.0], [0.6, -0.6, -0.03]):
        result = allocate(p, w_des, COILS, R, SIGMA, F, M_MAX, PLANAR)
        assert not result.in_workspace and result.dipole_strength == 0
        assert result.residual == pytest.approx(np.sum(PLANAR * w_des**2))
        np.testing.assert_array_equal(result.command(4, F), 0)
        base = allocate_canonical(p, w_des, COILS, R, SIGMA, F, M_MAX, PLANAR)
        assert not base.in_workspace and base.dipole_strength == 0
    inside = allocate([0.02, 0.0, -0.03], w_des, COILS, R, SIGMA, F, M_MAX, PLANAR)
    assert inside.in_workspace and inside.dipole_strength > 0


def test_max_distance_is_the_stated_bound():
    p = np.array([0.35, 0.1, -0.03])  # 0.275 m from the nearest coil (index 0)
    rho = np.linalg.norm(p - COILS, axis=1)
    assert rho.min() == pytest.approx(np.hypot(0.25, 0.12))
    w_des = np.array([0, 0, 0, -1e-6, 0, 0])
    assert allocate(p, w_des, COILS, R, SIGMA, F, M_MAX, PLANAR).in_workspace  # default 0.5 m
    near = allocate(p, w_des, COILS, R, SIGMA, F, M_MAX, PLANAR, max_distance=rho.min() + 1e-9)
    assert near.in_workspace and near.coil == 0  # only coil 0 is within the bound
    far = allocate(p, w_des, COILS, R, SIGMA, F, M_MAX, PLANAR, max_distance=rho.min() - 1e-9)
    assert not far.in_workspace and far.dipole_strength == 0


def test_a_coil_closer_than_three_radii_is_not_used():
    """The far-field model needs rho >= 3 r: an object 2.5 r above coil 2 gets the best answer of the
    other coils, exactly as if coil 2 were not there."""
    p = COILS[2] + np.array([0.0, 0.0, 2.5 * R])
    assert np.all(usable_coils(p, COILS, R) == [True, True, False, True])
    assert np.all(usable_coils(COILS[2] + [0.0, 0.0, 3.0 * R], COILS, R))  # 3 r itself is valid
    rng = np.random.default_rng(21)
    for _ in range(5):
        w_des = rng.normal(size=6) * np.array([3e-6] * 3 + [3e-5] * 3)
        result = allocate(p, w_des, COILS, R, SIGMA, F, M_MAX, PLANAR)
        others = allocate(p, w_des, COILS[[0, 1, 3]], R, SIGMA, F, M_MAX, PLANAR)
        assert result.coil != 2 and result.in_workspace
        assert result.coil == [0, 1, 3][others.coil] and result.residual == pytest.approx(others.residual, rel=1e-12)


# --- Frequency as a decision ---------------------------------------------------------------------------

BAND = (8.5, 11.5)


@pytest.mark.parametrize("weights", WEIGHTS, ids=list(WEIGHTS))
def test_a_frequency_band_is_never_worse_than_the_fixed_frequency(weights):
    rng = np.random.default_rng(31)
    q = WEIGHTS[weights]
    for k in range(30):
        p = random_position(rng)
        size = [3e-5, 3e-4][k % 2]  # feasible-sized and beyond the coils' reach
        w_des = rng.normal(size=6) * np.array([size / 10] * 3 + [size] * 3)
        fixed = allocate(p, w_des, COILS, R, SIGMA, F, M_MAX, q)
        band = allocate(p, w_des, COILS, R, SIGMA, F, M_MAX, q, freq_bounds_hz=BAND)
        assert BAND[0] <= band.freq_hz <= BAND[1] and fixed.freq_hz == F
        assert band.residual <= fixed.residual * (1 + 1e-9) + 1e-30
        expected = continuous_wrench(p - COILS[band.coil], band.axis, band.dipole_strength, band.freq_hz, R, SIGMA)
        np.testing.assert_allclose(band.wrench, expected, rtol=1e-9, atol=1e-20)


def test_below_the_damping_peak_the_band_top_gives_the_most_force():
    """For the rig's copper sphere X = 1.6-2.1 over the band, where both beta'' (drag, torque) and
    |beta'| (repulsion) grow with X: a request beyond the coils' reach is best served at the band's
    upper edge, at full strength, and better than at 10 Hz."""
    assert 2 * np.pi * BAND[1] * 4e-7 * np.pi * SIGMA * R**2 < 11.6
    rng = np.random.default_rng(41)
    for _ in range(10):
        p = np.array([*rng.uniform(-0.1, 0.1, size=2), -0.03])
        w_des = continuous_wrench(p - COILS[rng.integers(4)], rng.normal(size=3), M_MAX, F, R, SIGMA)
        w_des *= 1e-2 / np.linalg.norm(w_des[3:])  # 0.01 N: 50 times what a coil can do here
        band = allocate(p, w_des, COILS, R, SIGMA, F, M_MAX, PLANAR, freq_bounds_hz=BAND)
        fixed = allocate(p, w_des, COILS, R, SIGMA, F, M_MAX, PLANAR)
        assert fixed.residual > 0.1 * np.sum(PLANAR * w_des**2)  # beyond reach
        assert band.freq_hz == BAND[1] and band.dipole_strength == pytest.approx(M_MAX)
        assert band.residual < fixed.residual
        command = band.command(4).reshape(4, 5)  # the chosen frequency reaches the command
        assert command[band.coil, 4] == BAND[1] and np.count_nonzero(command[:, 0]) == 1


def test_across_the_damping_peak_a_torque_is_largest_at_the_peak_of_beta_imag():
    """Torques scale with beta'' alone, which peaks near X = 11.6: for a 50 mm copper sphere the rig's
    band spans X = 9.7-13.2, and a torque beyond reach is best served where beta'' peaks (found here
    by a dense search over X, independently of the allocator)."""
    from drake_eddy.physics.wrench_model import polarizability_of_x

    radius = 0.05
    x = np.linspace(9.0, 14.0, 50001)
    x_peak = x[np.argmax(polarizability_of_x(x).imag)]
    f_peak = x_peak / (2 * np.pi * 4e-7 * np.pi * SIGMA * radius**2)
    assert BAND[0] + 0.5 < f_peak < BAND[1] - 0.5
    p = np.array([0.01, 0.02, 0.10])  # above the coils, rho >= 3 r
    torque_only = np.array([1.0, 1.0, 1.0, 0, 0, 0])
    w_des = 3.0 * continuous_wrench(p - COILS[0], [0.2, -0.4, 0.9], M_MAX, F, radius, SIGMA)
    w_des[3:] = 0.0
    for step, within in ((0.5, 0.25 + 1e-9), (0.01, 0.005 + 1e-9)):
        band = allocate(p, w_des, COILS, radius, SIGMA, F, M_MAX, torque_only, freq_bounds_hz=BAND, freq_step_hz=step)
        assert abs(band.freq_hz - f_peak) <= within
        assert band.dipole_strength == pytest.approx(M_MAX)


def test_frequency_band_bad_input():
    args = ([0, 0, -0.03], np.ones(6) * 1e-5, COILS, R, SIGMA, F, M_MAX, np.ones(6))
    for bad in ((11.5, 8.5), (-1.0, 2.0), (1.0, np.nan), (1.0,)):
        with pytest.raises(ValueError, match="freq_bounds_hz"):
            allocate(*args, freq_bounds_hz=bad)
    with pytest.raises(ValueError, match="freq_step_hz"):
        allocate(*args, freq_bounds_hz=BAND, freq_step_hz=0.0)


def test_a_canonical_model_passed_in_is_used_as_the_default_one():
    """The pluggable canonical model: passing the truth model explicitly (evaluated through the generic
    path, at every candidate frequency) gives the default's answer; a model that halves every value
    needs sqrt(2) times the strength for the same wrench."""
    from drake_eddy.physics.wrench_model import CanonicalValues

    def halved(*args):
        return CanonicalValues(*(0.5 * np.asarray(v) for v in canonical_values(*args)))

    rng = np.random.default_rng(51)
    for k in range(6):
        p = random_position(rng)
        w_des = rng.normal(size=6) * np.array([3e-6] * 3 + [3e-5] * 3)
        band = BAND if k % 2 else None
        a = allocate(p, w_des, COILS, R, SIGMA, F, M_MAX, PLANAR, freq_bounds_hz=band)
        b = allocate(p, w_des, COILS, R, SIGMA, F, M_MAX, PLANAR, freq_bounds_hz=band, canonical=canonical_values)
        assert (a.coil, a.freq_hz) == (b.coil, b.freq_hz) and a.residual == pytest.approx(b.residual, rel=1e-12)
    feasible = continuous_wrench(np.array([0.01, 0.0, -0.03]) - COILS[0], [0, 1.0, 0.3], 20.0, F, R, SIGMA)
    a = allocate([0.01, 0.0, -0.03], feasible, COILS, R, SIGMA, F, M_MAX, PLANAR)
    b = allocate([0.01, 0.0, -0.03], feasible, COILS, R, SIGMA, F, M_MAX, PLANAR, canonical=halved)
    assert b.dipole_strength == pytest.approx(np.sqrt(2) * a.dipole_strength, rel=1e-6)


def test_a_nonconducting_object_gets_nothing():
    result = allocate([0.02, 0.0, -0.03], [0, 0, 1e-7, 2e-5, 0, 0], COILS, R, 0.0, F, M_MAX, PLANAR)
    assert result.dipole_strength == 0 and result.in_workspace


# --- hysteresis in the coil choice, and requests beyond the coils' authority -------------------------------

def test_a_preferred_coil_that_fits_exactly_is_kept():
    """Small requests: whenever the preferred coil alone meets the request exactly, it answers, exactly."""
    rng = np.random.default_rng(21)
    cases = 0
    for _ in range(10):
        p = np.array([*rng.uniform(-0.05, 0.05, size=2), -0.03])
        w_des = rng.normal(size=6) * np.array([0, 0, 3e-8, 3e-6, 3e-6, 0])
        for coil in range(4):
            alone = allocate(p, w_des, COILS[coil:coil + 1], R, SIGMA, F, M_MAX, PLANAR)
            if relative_residual(alone, w_des, PLANAR) > 1e-6:
                continue  # this coil cannot push that way
            cases += 1
            result = allocate(p, w_des, COILS, R, SIGMA, F, M_MAX, PLANAR, preferred_coil=coil, switch_margin=0.0)
            assert result.coil == coil and relative_residual(result, w_des, PLANAR) < 1e-6
            model = continuous_wrench(p - COILS[coil], result.axis, result.dipole_strength, F, R, SIGMA)
            np.testing.assert_allclose(result.wrench, model, rtol=1e-9, atol=1e-20)
    assert cases >= 20


def test_a_preferred_coil_is_left_only_for_a_better_one_by_the_margin():
    """Requests beyond some coils: the answer's relative residual is within the margin of the best coil's
    (the allocation without preference), and the preferred coil is kept whenever it is within it."""
    rng = np.random.default_rng(22)
    left = kept = 0
    for _ in range(20):
        p = np.array([*rng.uniform(-0.05, 0.05, size=2), -0.03])
        w_des = rng.normal(size=6) * np.array([0, 0, 1e-6, 1e-4, 1e-4, 0])
        free = relative_residual(allocate(p, w_des, COILS, R, SIGMA, F, M_MAX, PLANAR), w_des, PLANAR)
        for coil in range(4):
            alone = relative_residual(allocate(p, w_des, COILS[coil:coil + 1], R, SIGMA, F, M_MAX, PLANAR),
                                      w_des, PLANAR)
            result = allocate(p, w_des, COILS, R, SIGMA, F, M_MAX, PLANAR, preferred_coil=coil, switch_margin=0.05)
            rel = relative_residual(result, w_des, PLANAR)
            assert rel <= free + 0.05 + 1e-9
            if alone <= free + 0.05 - 1e-6:
                assert result.coil == coil
                kept += 1
            elif alone > free + 0.05 + 1e-6:
                assert result.coil != coil
                left += 1
    assert kept > 5 and left > 5


def test_scaled_to_authority_finds_the_largest_fraction_met():
    """A request beyond the coils: the scaled answer meets alpha w_des, and alpha is the largest fraction
    met, against a scan of fractions (each solved alone)."""
    p = np.array([0.02, 0.01, -0.03])
    for w_des in (np.array([0, 0, 1e-6, 1e-3, 4e-4, 0]), np.array([0, 0, -3e-6, -2e-4, 6e-4, 0])):
        def solve(w):
            return allocate(p, w, COILS, R, SIGMA, F, M_MAX, PLANAR)
        result, alpha = scaled_to_authority(solve, w_des, PLANAR)
        assert relative_residual(solve(w_des), w_des, PLANAR) > 0.1  # beyond the coils
        assert relative_residual(result, alpha * w_des, PLANAR) <= 1e-3
        np.testing.assert_allclose(result.wrench[[2, 3, 4]], alpha * w_des[[2, 3, 4]], rtol=2e-3,
                                   atol=2e-3 * np.abs(alpha * w_des).max())
        fractions = np.linspace(0.005, 1.0, 200)
        met = [relative_residual(solve(a * w_des), a * w_des, PLANAR) <= 1e-3 for a in fractions]
        largest = fractions[np.flatnonzero(met)].max()
        assert largest - 1.0 / 64 - 0.005 <= alpha <= largest + 0.005


def test_scaled_to_authority_leaves_feasible_requests_alone():
    w_des = np.array([0, 0, 1e-8, 2e-6, -1e-6, 0])
    p = np.array([0.0, 0.0, -0.03])
    calls = []

    def solve(w):
        calls.append(w)
        return allocate(p, w, COILS, R, SIGMA, F, M_MAX, PLANAR)
    result, alpha = scaled_to_authority(solve, w_des, PLANAR)
    assert alpha == 1.0 and len(calls) == 1 and relative_residual(result, w_des, PLANAR) < 1e-6


def test_hysteresis_bad_input():
    with pytest.raises(ValueError, match="switch_margin"):
        allocate([0, 0, -0.03], [0, 0, 0, 1e-6, 0, 0], COILS, R, SIGMA, F, M_MAX, PLANAR, preferred_coil=0,
                 switch_margin=-1.0)


# --- a strength bound that falls with frequency (the coils' voltage limit) -----------------------------------

def voltage_bound(freqs, volts=24.0, ohms=1.5, henries=0.05, gain=4.94):
    """The rotating-dipole strength [A m^2] a coil of gain a I3 realises at f under a voltage limit, by
    hand: a * V / sqrt(R^2 + (2 pi f L)^2) (rig_config.ElectricalConfig's example: 34 A m^2 at 10 Hz)."""
    freqs = np.asarray(freqs, dtype=float)
    return gain * volts / np.sqrt(ohms**2 + (2 * np.pi * freqs * henries) ** 2)


def test_a_constant_strength_bound_over_frequency_changes_nothing():
    rng = np.random.default_rng(51)
    for _ in range(10):
        p = random_position(rng)
        w_des = rng.normal(size=6) * np.array([1e-6] * 3 + [1e-4] * 3)
        plain = allocate(p, w_des, COILS, R, SIGMA, F, M_MAX, PLANAR, freq_bounds_hz=BAND)
        bounded = allocate(p, w_des, COILS, R, SIGMA, F, M_MAX, PLANAR, freq_bounds_hz=BAND,
                           m_max_at=lambda f: np.full(np.shape(f), 2 * M_MAX))
        assert (bounded.coil, bounded.freq_hz) == (plain.coil, plain.freq_hz)
        np.testing.assert_allclose(bounded.wrench, plain.wrench, rtol=1e-12, atol=1e-24)


def test_a_falling_strength_bound_moves_the_frequency_down_and_meets_what_each_frequency_allows():
    """A request beyond reach with the voltage limit's bound (34 A m^2 at 10 Hz, falling with f): the
    band allocation never asks more than the bound at its frequency, and its residual equals the best of
    the fixed-frequency allocations over the same grid, each at m_max = the bound there (a second
    method). Without the bound the band top (11.5 Hz) would be chosen at 40 A m^2, which those coils
    cannot drive; what they would realise (the strength clipped to the bound) is worse."""
    grid = np.linspace(BAND[0], BAND[1], 7)  # the allocator's 0.5 Hz grid
    rng = np.random.default_rng(52)
    lower = 0
    for _ in range(8):
        p = np.array([*rng.uniform(-0.08, 0.08, size=2), -0.03])
        w_des = np.array([0, 0, 0, *rng.normal(size=2), 0])
        w_des *= 1e-3 / np.linalg.norm(w_des)  # 1 mN, beyond a coil
        bounded = allocate(p, w_des, COILS, R, SIGMA, F, M_MAX, PLANAR, freq_bounds_hz=BAND, m_max_at=voltage_bound)
        assert bounded.dipole_strength <= min(M_MAX, voltage_bound(bounded.freq_hz)) * (1 + 1e-12)
        each = [allocate(p, w_des, COILS, R, SIGMA, f, min(M_MAX, voltage_bound(f)), PLANAR).residual for f in grid]
        assert bounded.residual == pytest.approx(min(each), rel=1e-6)
        plain = allocate(p, w_des, COILS, R, SIGMA, F, M_MAX, PLANAR, freq_bounds_hz=BAND)
        realised = continuous_wrench(p - COILS[plain.coil], plain.axis, min(plain.dipole_strength,
                                     voltage_bound(plain.freq_hz)), plain.freq_hz, R, SIGMA)
        assert bounded.residual <= np.sum(PLANAR * (w_des - realised) ** 2) * (1 + 1e-9)
        lower += bounded.freq_hz < plain.freq_hz
    assert lower >= 4


def test_may_allocate_is_the_safety_rule():
    """Every coil off unless the inputs are finite, the belief physical, the pose fresh and a coil usable."""
    from drake_eddy.control.allocation import may_allocate

    good = dict(w_des=np.full(6, 1e-6), state=np.zeros(6), radius=0.02, conductivity=5.8e7, staleness=0.1,
                max_staleness=0.5, usable=np.array([False, True]))
    assert may_allocate(**good)
    for key, value in (("w_des", np.array([0, 0, np.nan, 0, 0, 0])), ("state", np.array([np.inf, 0, 0, 0, 0, 0])),
                       ("radius", 0.0), ("radius", np.nan), ("conductivity", -1.0), ("staleness", 0.6),
                       ("staleness", np.nan), ("usable", np.zeros(2, dtype=bool))):
        assert not may_allocate(**{**good, key: value}), key
