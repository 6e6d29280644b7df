"""Adaptive estimation: loss landscapes (the paper's Fig. 7), gradients, optimisers, bounds, bad data."""

import numpy as np
import pytest

from drake_eddy.control.adaptive import (
    Bounds,
    MassModel,
    Samples,
    WindowSamples,
    estimator_update,
    gauss_newton_step,
    identify_batch,
    loss_and_gradient,
    model_wrench,
    projected_gradient_step,
    radius_std,
    residuals,
    wrench_basis,
)
from drake_eddy.physics.wrench_model import (
    continuous_wrench,
    induced_dipole_wrench,
    polarizability_derivative_of_x,
    polarizability_of_x,
)

COILS = np.array([[0.1, 0.1, -0.15], [-0.1, 0.1, -0.15], [-0.1, -0.1, -0.15], [0.1, -0.1, -0.15]])
R0, SIGMA0, DENSITY = 0.02, 5.8e7, 8960.0


def free_sphere_samples(count=200, noise=0.0, seed=0):
    """Samples of a free copper sphere (the microgravity study): the truth model's accelerations."""
    rng = np.random.default_rng(seed)
    coil = COILS[rng.integers(4, size=count)]
    p = np.column_stack([rng.uniform(-0.15, 0.15, count), rng.uniform(-0.1, 0.1, count), np.full(count, -0.03)])
    axis, strength = rng.normal(size=(count, 3)), rng.uniform(10, 40, count)
    freq, dt = np.full(count, 10.0), np.full(count, 0.2)
    mass, _ = MassModel.sphere(DENSITY).diagonal(R0)
    a = induced_dipole_wrench(p - coil, axis, strength, freq, R0, SIGMA0) / mass
    v0 = rng.normal(scale=1e-3, size=(count, 6))
    v1 = v0 + a * dt[:, None] + rng.normal(scale=noise, size=(count, 6)) * dt[:, None]
    return Samples(p, v0, v1, dt, coil, strength, axis, freq)


def test_polarizability_derivative_matches_finite_differences():
    for x in (1e-3, 0.005, 0.02, 0.5, 1.83, 11.4, 100.0):
        h = 1e-4 * x  # large enough that the closed form's rounding near X = 0.01 does not dominate
        numeric = (polarizability_of_x(x + h) - polarizability_of_x(x - h)) / (2 * h)
        assert polarizability_derivative_of_x(x) == pytest.approx(numeric, rel=1e-5)


def test_wrench_basis_reproduces_the_continuous_model():
    samples = free_sphere_samples(20)
    expected = continuous_wrench(samples.p - samples.coil, samples.axis, samples.strength, samples.freq_hz, 0.017, 4e7)
    np.testing.assert_allclose(model_wrench(samples, 0.017, 4e7), expected, rtol=1e-10, atol=1e-20)


def test_loss_landscape_of_the_free_sphere():
    """The paper's Fig. 7: over radius, the acceleration loss has a single minimum, at the true radius;
    the force loss is smallest at the smallest radius (force and mass both vanish)."""
    samples = free_sphere_samples(noise=2e-6)
    model = MassModel.sphere(DENSITY)
    radii = np.linspace(0.005, 0.06, 441)
    acceleration = np.array([loss_and_gradient(samples, (r, SIGMA0), model, loss="acceleration")[0] for r in radii])
    force = np.array([loss_and_gradient(samples, (r, SIGMA0), model, loss="force")[0] for r in radii])
    minima = np.flatnonzero((acceleration[1:-1] < acceleration[:-2]) & (acceleration[1:-1] < acceleration[2:])) + 1
    print(f"\nacceleration-loss minima at r = {radii[minima]}; force-loss minimum at r = {radii[np.argmin(force)]}")
    assert len(minima) == 1
    assert radii[minima[0]] == pytest.approx(R0, rel=0.02)
    assert np.argmin(force) == 0


@pytest.mark.parametrize("loss", ["acceleration", "force"])
@pytest.mark.parametrize("kind", ["planar", "sphere"])
def test_gradients_match_finite_differences(loss, kind):
    samples = free_sphere_samples(30, noise=1e-6)
    if kind == "planar":
        samples = Samples(samples.p, samples.v0[:, [2, 3, 4]], samples.v1[:, [2, 3, 4]], samples.dt, samples.coil,
                          samples.strength, samples.axis, samples.freq_hz)
        model = MassModel.planar(DENSITY)
    else:
        model = MassModel.sphere(DENSITY)
    for params in ((0.012, 3e7), (0.031, 6.5e7)):
        _, grad = loss_and_gradient(samples, params, model, loss=loss)
        steps = np.array([1e-7, 1e1])
        for i in range(2):
            up, down = np.array(params, float), np.array(params, float)
            up[i] += steps[i]
            down[i] -= steps[i]
            numeric = (loss_and_gradient(samples, up, model, loss=loss)[0]
                       - loss_and_gradient(samples, down, model, loss=loss)[0]) / (2 * steps[i])
            assert grad[i] == pytest.approx(numeric, rel=1e-4, abs=1e-12 * abs(grad).max())


def test_optimisers_recover_the_parameters_and_respect_the_bounds():
    samples = free_sphere_samples()
    model, bounds = MassModel.sphere(DENSITY), Bounds()
    params = np.array([0.01, 3e7])
    for _ in range(30):
        params, _ = gauss_newton_step(samples, params, model, bounds)
    np.testing.assert_allclose(params, [R0, SIGMA0], rtol=1e-3)
    np.testing.assert_allclose(identify_batch(samples, [0.05, 2e7], model, bounds), [R0, SIGMA0], rtol=1e-3)
    # Projected gradient (the paper's) decreases the loss monotonically and stays inside the box.
    params, velocity = np.array([0.05, 6.9e7]), None
    values = []
    for _ in range(40):
        params, velocity, value, _ = projected_gradient_step(samples, params, model, bounds, velocity=velocity)
        values.append(value)
        assert np.all(params >= bounds.low) and np.all(params <= bounds.high)
    assert np.all(np.diff(values) <= 1e-18) and values[-1] < 0.1 * values[0]


def test_adversarial_data_never_leave_the_bounds_or_give_nan():
    rng = np.random.default_rng(1)
    samples = free_sphere_samples(25)
    model, bounds = MassModel.sphere(DENSITY), Bounds()
    wild = Samples(samples.p, samples.v0, samples.v0 + rng.normal(scale=10.0, size=samples.v0.shape), samples.dt,
                   samples.coil, samples.strength, samples.axis, samples.freq_hz)
    params = np.array([0.02, 5e7])
    for _ in range(10):
        params, _ = gauss_newton_step(wild, params, model, bounds)
        params, _, _, _ = projected_gradient_step(wild, params, model, bounds, momentum=0.9)
        assert np.all(np.isfinite(params)) and np.all(params >= bounds.low) and np.all(params <= bounds.high)


def test_no_excitation_leaves_the_estimate_unchanged():
    samples = free_sphere_samples(10)
    quiet = Samples(samples.p, samples.v0, samples.v0, samples.dt, samples.coil, np.zeros(10), samples.axis,
                    samples.freq_hz)
    model, bounds = MassModel.sphere(DENSITY), Bounds()
    params = np.array([0.03, 5e7])
    new, accepted = gauss_newton_step(quiet, params, model, bounds)
    np.testing.assert_array_equal(new, params)
    new, _, value, accepted = projected_gradient_step(quiet, params, model, bounds)
    np.testing.assert_array_equal(new, params)
    assert np.isfinite(value) and not accepted


def test_window_samples_with_a_known_drag_term():
    """WindowSamples: the model adds a known wrench (drag) unscaled by the parameters."""
    samples = free_sphere_samples(15)
    model = MassModel.sphere(DENSITY)
    basis = wrench_basis(samples)
    drag = np.random.default_rng(2).normal(scale=1e-6, size=(15, 6))
    mass, _ = model.diagonal(R0)
    acceleration = (model_wrench(samples, R0, SIGMA0, basis) + drag) / mass
    window = WindowSamples(acceleration=acceleration, freq_hz=samples.freq_hz, basis=basis, known=drag)
    e, _, _ = residuals(window, (R0, SIGMA0), model)
    np.testing.assert_allclose(e, 0, atol=1e-15)
    params = np.array([0.03, SIGMA0])
    fixed = Bounds(conductivity=(SIGMA0, SIGMA0))
    for _ in range(20):
        params, _ = gauss_newton_step(window, params, model, fixed)
    assert params[0] == pytest.approx(R0, rel=1e-6) and params[1] == SIGMA0


def test_holding_sigma_fixed_steps_in_the_radius_alone():
    """r and sigma are nearly collinear (X ~ sigma r^2): with sigma held by its bounds, a Gauss-Newton
    step must be the radius-only one, not the joint step with sigma dropped afterwards."""
    samples = free_sphere_samples(100)
    model = MassModel.planar(DENSITY)
    samples = Samples(samples.p, samples.v0[:, [2, 3, 4]], samples.v0[:, [2, 3, 4]], samples.dt, samples.coil,
                      samples.strength, samples.axis, samples.freq_hz)  # placeholder velocities, set below
    mass, _ = model.diagonal(R0)
    a = model_wrench(samples, R0, SIGMA0)[:, model.components] / mass
    samples = Samples(samples.p, samples.v0, samples.v0 + a * samples.dt[:, None], samples.dt, samples.coil,
                      samples.strength, samples.axis, samples.freq_hz)
    fixed = Bounds(conductivity=(SIGMA0, SIGMA0))
    params, _ = gauss_newton_step(samples, np.array([0.03, SIGMA0]), model, fixed)
    assert abs(params[0] - R0) < 0.3 * abs(0.03 - R0) and params[1] == SIGMA0
    np.testing.assert_allclose(identify_batch(samples, [0.03, SIGMA0], model, fixed), [R0, SIGMA0], rtol=1e-6)
    moved, _, _, _ = projected_gradient_step(samples, np.array([0.03, SIGMA0]), model, fixed)
    assert moved[1] == SIGMA0 and moved[0] < 0.03


def test_radius_std_is_the_spread_of_the_least_squares_radius():
    """radius_std with inverse-variance weights predicts how much the fitted radius varies from one
    noise draw to the next (Monte Carlo over 200 draws, sigma held); too little excitation gives a
    large value, and then every optimiser's guard holds the estimate."""
    noise, model = 2e-5, MassModel.sphere(DENSITY)
    fixed = Bounds(conductivity=(SIGMA0, SIGMA0))
    weights = np.full(6, noise**-2)
    clean, rng = free_sphere_samples(40), np.random.default_rng(7)
    fits = []
    for _ in range(200):  # the same 40 samples, a new draw of the noise each time
        v1 = clean.v1 + rng.normal(scale=noise, size=clean.v1.shape) * clean.dt[:, None]
        noisy = Samples(clean.p, clean.v0, v1, clean.dt, clean.coil, clean.strength, clean.axis, clean.freq_hz)
        fits.append(identify_batch(noisy, [0.03, SIGMA0], model, fixed)[0])
    predicted = radius_std(clean, [R0, SIGMA0], model, fixed, weights)
    print(f"\nradius std: predicted {predicted * 1e6:.3f} um, Monte Carlo {np.std(fits) * 1e6:.3f} um")
    assert np.std(fits) == pytest.approx(predicted, rel=0.12)  # 200 draws: the std's own spread is 5%
    assert np.mean(fits) == pytest.approx(R0, abs=3 * predicted / np.sqrt(200) + 1e-9)
    assert radius_std(free_sphere_samples(40), [R0, SIGMA0], model, Bounds(radius=(R0, R0)), weights) == 0.0
    # Weak coils (1/1000 of the strength): the same noise leaves the radius undetermined.
    weak = free_sphere_samples(40, noise=noise)
    weak = Samples(weak.p, weak.v0, weak.v0 + noise * weak.dt[:, None], weak.dt, weak.coil, weak.strength * 1e-3,
                   weak.axis, weak.freq_hz)
    assert radius_std(weak, [0.03, SIGMA0], model, fixed, weights) > 1e-3
    params = np.array([0.03, SIGMA0])
    for momentum in (0.0, 0.9):
        new, velocity, _, accepted = projected_gradient_step(weak, params, model, fixed, weights, momentum=momentum,
                                                             max_radius_std=1e-3)
        np.testing.assert_array_equal(new, params)
        assert not accepted and not np.any(velocity)
        moved, _, _, _ = projected_gradient_step(weak, params, model, fixed, weights, momentum=momentum)
        assert moved[0] != params[0]  # unguarded, the step follows the noise
    new, accepted = gauss_newton_step(weak, params, model, fixed, weights, max_radius_std=1e-3)
    np.testing.assert_array_equal(new, params)


def test_estimator_update_holds_sigma_when_told_and_keeps_the_estimate_on_a_non_finite_step():
    """estimator_update: with estimate_conductivity=False the conductivity stays at the current estimate
    (not the box's), the radius moves towards the truth; non-finite samples leave the estimate as it was."""
    samples, model, bounds = free_sphere_samples(), MassModel.sphere(DENSITY), Bounds()
    start = np.array([0.03, 4e7])
    for method in ("gauss_newton", "momentum"):
        new, velocity = estimator_update(method, samples, start, model, bounds, estimate_conductivity=False)
        assert new[1] == 4e7 and new[0] < 0.03 and velocity.shape == (2,)
        both, _ = estimator_update(method, samples, start, model, bounds)
        assert both[1] != 4e7 and np.all(both >= bounds.low) and np.all(both <= bounds.high)
    broken = Samples(samples.p, samples.v0, np.full_like(samples.v1, np.nan), samples.dt, samples.coil,
                     samples.strength, samples.axis, samples.freq_hz)
    for method in ("gauss_newton", "gradient"):
        update = estimator_update(method, broken, start, model, bounds)
        assert update is None or np.array_equal(update[0], start)  # never a non-finite estimate
