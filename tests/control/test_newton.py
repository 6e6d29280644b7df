"""Newton's method for the adaptive estimate (control.adaptive.newton_step, loss_hessian) and the online
step's dispatch (online_step): the Hessian against second differences of the loss itself, Newton's
quadratic convergence to the minimiser of a loss with residuals left at its minimum (where Gauss-Newton
converges only linearly), the fall-back where the Hessian is not positive definite, and the methods'
names."""

import numpy as np
import pytest

from drake_eddy.control.adaptive import (
    METHODS,
    Bounds,
    MassModel,
    Samples,
    gauss_newton_step,
    identify_batch,
    loss_hessian,
    model_wrench,
    newton_step,
    online_step,
    residuals,
)

COILS = np.array([[0.1, 0.1, -0.15], [-0.1, 0.1, -0.15], [-0.1, -0.1, -0.15], [0.1, -0.1, -0.15]])
DENSITY, TRUTH = 2700.0, np.array([0.02, 3.5e7])
MODEL, BOUNDS = MassModel.sphere(DENSITY), Bounds()


def samples_of(noise, count=120, seed=0):
    """A free aluminium sphere's samples whose accelerations are the continuous model's at TRUTH (the
    model the estimator fits), plus white noise of ``noise`` times each component's RMS."""
    rng = np.random.default_rng(seed)
    coil = COILS[rng.integers(4, size=count)]
    p = np.column_stack([rng.uniform(-0.1, 0.1, count), rng.uniform(-0.1, 0.1, count), np.full(count, -0.03)])
    axis, strength, freq, dt = rng.normal(size=(count, 3)), rng.uniform(10, 40, count), np.full(count, 10.0), \
        np.full(count, 0.2)
    base = Samples(p, np.zeros((count, 6)), np.zeros((count, 6)), dt, coil, strength, axis, freq)
    mass, _ = MODEL.diagonal(TRUTH[0])
    a = model_wrench(base, *TRUTH) / mass
    a = a + noise * np.sqrt(np.mean(a**2, axis=0)) * rng.normal(size=a.shape)
    return Samples(p, np.zeros((count, 6)), a * dt[:, None], dt, coil, strength, axis, freq)


def summed_loss(samples, u, loss):
    """S(u) = sum e^2 / 2 at the scaled parameters u (params / BOUNDS.high), from the residuals alone."""
    e, _, _ = residuals(samples, np.asarray(u) * BOUNDS.high, MODEL, loss)
    return 0.5 * float(np.sum(e * e))


@pytest.mark.parametrize("loss", ["acceleration", "force"])
@pytest.mark.parametrize("params", [(0.014, 2.2e7), (0.027, 5.5e7)])
def test_hessian_matches_second_differences_of_the_loss(loss, params):
    samples = samples_of(noise=3.0)
    value, g, H = loss_hessian(samples, params, MODEL, BOUNDS, loss=loss)
    u = np.asarray(params) / BOUNDS.high
    assert value == pytest.approx(summed_loss(samples, u, loss), rel=1e-12)
    h = 1e-3 * u
    numeric_H = np.zeros((2, 2))
    numeric_g = np.zeros(2)
    for i in range(2):
        ei = np.eye(2)[i] * h[i]
        numeric_g[i] = (summed_loss(samples, u + ei, loss) - summed_loss(samples, u - ei, loss)) / (2 * h[i])
        for j in range(2):
            ej = np.eye(2)[j] * h[j]
            numeric_H[i, j] = (summed_loss(samples, u + ei + ej, loss) - summed_loss(samples, u + ei - ej, loss)
                               - summed_loss(samples, u - ei + ej, loss)
                               + summed_loss(samples, u - ei - ej, loss)) / (4 * h[i] * h[j])
    np.testing.assert_allclose(g, numeric_g, rtol=1e-5, atol=1e-9 * np.abs(g).max())
    np.testing.assert_allclose(H, numeric_H, rtol=1e-4, atol=1e-6 * np.abs(H).max())
    assert np.abs(H - H.T).max() <= 1e-12 * np.abs(H).max()


def test_newton_converges_quadratically_to_the_batch_minimiser():
    """Noisy data (residuals left at the minimum, where Gauss-Newton's J^T J is not the Hessian): from a
    point off the minimiser by a relative e0, one Newton step leaves an error of at most 3 e0^2 (the
    quadratic convergence), and five steps from 10% off reach scipy's batch minimiser (identify_batch)
    to the precision the loss determines it (its flat direction is flat to rounding below ~1e-6)."""
    samples = samples_of(noise=3.0, seed=3)
    best = identify_batch(samples, TRUTH, MODEL, BOUNDS)
    params = best * np.array([1.1, 0.9])
    for _ in range(5):
        params, _ = newton_step(samples, params, MODEL, BOUNDS, min_decrease=0.0)
    np.testing.assert_allclose(params, best, rtol=1e-5)
    errors = []
    for e0 in (3e-2, 1e-2):
        moved, accepted = newton_step(samples, params * np.array([1 + e0, 1 - e0]), MODEL, BOUNDS, min_decrease=0.0)
        errors.append(np.max(np.abs(moved / params - 1.0)))
        assert accepted and errors[-1] <= 3 * e0**2
    print(f"\nNewton from 3% and 1% off the minimiser: {errors[0]:.2e}, {errors[1]:.2e}")


def test_where_the_hessian_is_not_convex_newton_takes_the_gauss_newton_step():
    samples = samples_of(noise=3.0, seed=3)
    indefinite = []
    for r in np.linspace(0.006, 0.06, 28):
        for sigma in np.linspace(1.1e7, 6.9e7, 12):
            _, _, H = loss_hessian(samples, (r, sigma), MODEL, BOUNDS)
            if np.linalg.eigvalsh(H)[0] <= 0:
                indefinite.append((r, sigma))
    assert indefinite, "no point with an indefinite Hessian in the box"
    for params in indefinite[:: max(1, len(indefinite) // 5)]:
        np.testing.assert_array_equal(newton_step(samples, params, MODEL, BOUNDS)[0],
                                      gauss_newton_step(samples, params, MODEL, BOUNDS, damping=0.0)[0])


def test_newton_respects_held_parameters_the_trust_region_and_the_guard():
    samples = samples_of(noise=0.2)
    held = Bounds(radius=BOUNDS.radius, conductivity=(4.0e7, 4.0e7))
    new, accepted = newton_step(samples, (0.03, 4.0e7), MODEL, held)
    assert accepted and new[1] == 4.0e7 and new[0] != 0.03
    new, _ = newton_step(samples, (0.03, 5.0e7), MODEL, BOUNDS, max_relative_step=0.05)
    assert np.all(np.abs(new / [0.03, 5.0e7] - 1.0) <= 0.05 + 1e-12)
    quiet = Samples(samples.p, samples.v0, samples.v1, samples.dt, samples.coil, np.zeros(len(samples)),
                    samples.axis, samples.freq_hz)
    new, accepted = newton_step(quiet, (0.03, 5.0e7), MODEL, BOUNDS, max_radius_std=1e-3)
    assert not accepted and np.array_equal(new, [0.03, 5.0e7])


def test_online_step_dispatches_the_methods():
    samples = samples_of(noise=0.2)
    params = np.array([0.03, 5.0e7])
    assert set(METHODS) == {"gauss_newton", "newton", "gradient", "momentum"}
    np.testing.assert_array_equal(online_step("newton", samples, params, MODEL, BOUNDS)[0],
                                  newton_step(samples, params, MODEL, BOUNDS)[0])
    np.testing.assert_array_equal(online_step("gauss_newton", samples, params, MODEL, BOUNDS)[0],
                                  gauss_newton_step(samples, params, MODEL, BOUNDS)[0])
    _, plain = online_step("gradient", samples, params, MODEL, BOUNDS)
    moved, velocity = online_step("momentum", samples, params, MODEL, BOUNDS)
    assert np.any(velocity != 0) and np.allclose(velocity, moved / BOUNDS.high - params / BOUNDS.high)
    with pytest.raises(ValueError, match="method"):
        online_step("newtn", samples, params, MODEL, BOUNDS)
