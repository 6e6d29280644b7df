"""6-DOF adaptive samples (control.spatial_adaptive): windows from records of a synthetic free sphere
moved by known dipoles (integrated here, independently of the windowing), the accumulated rotation
vector, several frequencies per window, and the identifiability that rotation brings."""

import numpy as np
import pytest

from drake_eddy.control.adaptive import (
    Bounds,
    WindowSamples,
    identify_batch,
    radius_std,
    residuals,
)
from drake_eddy.control.spatial_adaptive import (
    record_size,
    spatial_adaptive_weights,
    spatial_record,
    spatial_records,
    spatial_window_samples,
)
from drake_eddy.physics.geometry import exp_rotation, rotation_vector, rpy_matrix
from drake_eddy.physics.mass_model import MassModel
from drake_eddy.physics.wrench_model import continuous_wrench

TETRA = 0.15 / np.sqrt(3) * np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1.0]])
R_TRUE, SIGMA_TRUE, DENSITY = 0.02, 3.5e7, 2700.0
RECORD, COMMAND = 0.05, 0.2
MASS_MODEL = MassModel.sphere(DENSITY)


def synthetic_run(duration=20.0, seed=0, substeps=50):
    """A free aluminium sphere moved by two coils at a time (9.5 and 10.5 Hz, random axes and strengths,
    new every 0.2 s), integrated with the continuous model, its wrench held over each record interval at
    the pose of the interval's end (as the records have it; predicted at the start's velocity), with
    substeps for the rotation. Returns times (T,), positions (T, 3), rotations (T, 3, 3) and the held
    dipoles per record: strengths (T, 4), axes (T, 4, 3), freqs (T, 4) (row k: held over the interval
    ending at times[k])."""
    rng = np.random.default_rng(seed)
    mass = 4 / 3 * np.pi * R_TRUE**3 * DENSITY
    inertia = 0.4 * mass * R_TRUE**2
    count = int(round(duration / RECORD)) + 1
    times = RECORD * np.arange(count)
    p, R, v, w = np.zeros(3), rpy_matrix([0.2, -0.1, 0.4]), np.zeros(3), np.zeros(3)
    positions, rotations = [p.copy()], [R.copy()]
    strengths, axes, freqs = np.zeros((count, 4)), np.ones((count, 4, 3)), np.zeros((count, 4))
    held = None
    for k in range(1, count):
        if held is None or (k - 1) % int(round(COMMAND / RECORD)) == 0:
            coils = rng.choice(4, size=2, replace=False)
            held = [(c, rng.uniform(20, 40), rng.normal(size=3), f) for c, f in zip(coils, (9.5, 10.5))]
        wrench = np.zeros(6)
        for c, m, axis, f in held:
            strengths[k, c], axes[k, c], freqs[k, c] = m, axis / np.linalg.norm(axis), f
            wrench += continuous_wrench(p + v * RECORD - TETRA[c], axis, m, f, R_TRUE, SIGMA_TRUE)  # at the end
        a, alpha = wrench[3:] / mass, wrench[:3] / inertia
        h = RECORD / substeps
        for _ in range(substeps):
            R = exp_rotation((w + 0.5 * alpha * h) * h) @ R  # a fixed axis over the substep: w changes along alpha
            w = w + alpha * h
        p = p + v * RECORD + 0.5 * a * RECORD**2
        v = v + a * RECORD
        positions.append(p.copy())
        rotations.append(R.copy())
    return times, np.array(positions), np.array(rotations), strengths, axes, freqs


@pytest.fixture(scope="module")
def run():
    return synthetic_run()


def windows(run, window=30, baseline_rows=40, stride_rows=10):
    """The run's windows: 2 x 2 s long, 0.5 s apart."""
    times, positions, rotations, strengths, axes, freqs = run
    records = spatial_records(times, positions, rotations, np.ones(len(times), bool), strengths, axes, freqs,
                              TETRA, 4)
    return spatial_window_samples(records, 4, window, baseline_rows, stride_rows)


def test_windows_are_exact_at_the_true_parameters(run):
    """The second differences of [theta; p] against the kernel-weighted model accelerations: at the truth
    the residuals are below 1e-3 of the accelerations (the rest: the end pose predicted in the
    integration, the rotation's commutators)."""
    samples = windows(run)
    assert len(samples) == 30 and samples.freq_hz.shape[1] == 2
    e, _, _ = residuals(samples, [R_TRUE, SIGMA_TRUE], MASS_MODEL)
    scale = np.sqrt(np.mean(samples.acceleration**2, axis=0))
    assert np.all(np.sqrt(np.mean(e**2, axis=0)) < 1e-3 * scale)
    assert np.all(scale[:3] > 1e-3) and np.all(scale[3:] > 1e-6)  # both rotation and translation excited


def test_batch_identification_recovers_radius_and_conductivity(run):
    """From 30 mm and copper's conductivity, with the weights the estimator uses (inverse noise
    variances: the translation's rows count; unweighted, the rotation's rad/s^2 drown its m/s^2)."""
    samples = windows(run)
    weights = spatial_adaptive_weights(2e-4, 2e-3, 2.0)
    fit = identify_batch(samples, [0.03, 5.8e7], MASS_MODEL, Bounds(), weights)
    np.testing.assert_allclose(fit, [R_TRUE, SIGMA_TRUE], rtol=1e-3)


def test_rotation_is_what_separates_radius_from_conductivity(run):
    """With the rotation's rows left out (weights 0) the radius is not determined at all (only sigma r^2
    is: the information matrix is singular); the rotation alone determines it poorly (beta''(X) / r^2
    only); together they do (20 s of these commands, at the estimator's conservative weights)."""
    samples = windows(run)
    weights = spatial_adaptive_weights(2e-4, 2e-3, 2.0)
    both = radius_std(samples, [R_TRUE, SIGMA_TRUE], MASS_MODEL, Bounds(), weights)
    translation = radius_std(samples, [R_TRUE, SIGMA_TRUE], MASS_MODEL, Bounds(), weights * [0, 0, 0, 1, 1, 1])
    rotation = radius_std(samples, [R_TRUE, SIGMA_TRUE], MASS_MODEL, Bounds(), weights * [1, 1, 1, 0, 0, 0])
    assert both < 0.05 * R_TRUE and translation == np.inf and rotation > 5 * both


def test_several_frequency_slots_sum_their_wrenches():
    """A sample with two frequency slots gives the residual of the two one-frequency samples' wrenches
    added (the acceleration taken once)."""
    rng = np.random.default_rng(2)
    a1, b1, a2, b2 = (rng.normal(size=(5, 6)) * 1e-3 for _ in range(4))
    acceleration = rng.normal(size=(5, 6)) * 1e-3
    zero = np.zeros((5, 6))
    two = WindowSamples(acceleration, np.column_stack([np.full(5, 9.5), np.full(5, 10.5)]),
                        (np.stack([a1, a2], 1), np.stack([b1, b2], 1)), zero)
    first = WindowSamples(acceleration, np.full(5, 9.5), (a1, b1), zero)
    second = WindowSamples(zero, np.full(5, 10.5), (a2, b2), zero)
    params = [0.02, 4e7]
    e, dr, ds = residuals(two, params, MASS_MODEL)
    e1, dr1, ds1 = residuals(first, params, MASS_MODEL)
    e2, dr2, ds2 = residuals(second, params, MASS_MODEL)
    np.testing.assert_allclose(e, e1 + e2, rtol=1e-12)
    np.testing.assert_allclose(dr, dr1 + dr2, rtol=1e-12)
    np.testing.assert_allclose(ds, ds1 + ds2, rtol=1e-12)


def test_the_rotation_vector_accumulates_beyond_a_half_turn_and_noise_does_not():
    """A steady turn at 2 rad/s for 3 s (6 rad, almost a full turn): theta = w t; with 2 mrad of noise on
    every orientation, theta's error stays that of one orientation (n_j - n_0), it does not grow."""
    rng = np.random.default_rng(4)
    axis = np.array([1.0, -2.0, 2.0]) / 3.0
    times = 0.05 * np.arange(61)
    previous, previous_noisy, thetas, errors = None, None, [], []
    for t in times:
        R = exp_rotation(2.0 * t * axis)
        noisy = exp_rotation(2e-3 * rng.normal(size=3)) @ R
        previous = spatial_record(t, True, np.zeros(3), R, previous, np.zeros(4), np.ones((4, 3)), np.zeros(4),
                                  TETRA, 4)
        previous_noisy = spatial_record(t, True, np.zeros(3), noisy, previous_noisy, np.zeros(4), np.ones((4, 3)),
                                        np.zeros(4), TETRA, 4)
        thetas.append(previous[9:12])
        errors.append(np.linalg.norm(previous_noisy[9:12] - previous[9:12]))
    np.testing.assert_allclose(np.array(thetas), np.outer(2.0 * times, axis), atol=1e-9)
    assert max(errors) < 6 * 2e-3 * np.sqrt(3)
    assert np.linalg.norm(rotation_vector(exp_rotation(thetas[-1]))) < np.pi  # a plain log would have wrapped


def test_record_layout_and_slots():
    row = spatial_record(1.0, True, [0.01, 0, 0], np.eye(3), None, [30.0, 0, 25.0, 20.0],
                         np.tile([0, 0, 1.0], (4, 1)), [10.0, 0, 10.0, 11.0], TETRA, 2)
    assert len(row) == record_size(2) == 12 + 2 * 13
    assert row[12] == 10.0 and row[25] == 11.0  # coils 0 and 2 share the 10 Hz slot
    with pytest.raises(ValueError, match="slots"):
        spatial_record(1.0, True, [0.01, 0, 0], np.eye(3), None, [30.0, 20.0, 25.0, 0], np.tile([0, 0, 1.0], (4, 1)),
                       [9.0, 10.0, 11.0, 0], TETRA, 2)


def test_the_phase_ends_the_windows_earlier(run):
    """Windows ending ``phase`` rows before the newest record are the windows of the records without their
    last ``phase`` rows."""
    times, positions, rotations, strengths, axes, freqs = run
    records = spatial_records(times, positions, rotations, np.ones(len(times), bool), strengths, axes, freqs, TETRA, 4)
    for phase in (1, 7):
        shifted, cut = spatial_window_samples(records, 4, 12, 40, 10, phase=phase), \
            spatial_window_samples(records[:-phase], 4, 12, 40, 10)
        np.testing.assert_array_equal(shifted.acceleration, cut.acceleration)
        np.testing.assert_array_equal(shifted.basis[0], cut.basis[0])
        assert not np.array_equal(shifted.acceleration, spatial_window_samples(records, 4, 12, 40, 10).acceleration)


def test_a_window_with_an_invalid_record_or_too_little_drive_is_not_used(run):
    times, positions, rotations, strengths, axes, freqs = run
    valid = np.ones(len(times), bool)
    valid[-5] = False
    records = spatial_records(times, positions, rotations, valid, strengths, axes, freqs, TETRA, 4)
    samples = spatial_window_samples(records, 4, 1, 40, 10)
    assert samples is None  # the newest window holds the invalid record
    off = spatial_records(times, positions, rotations, np.ones(len(times), bool), 0 * strengths, axes, freqs, TETRA, 4)
    assert spatial_window_samples(off, 4, 5, 40, 10) is None
