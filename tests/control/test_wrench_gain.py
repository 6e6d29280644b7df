"""Tests of the online wrench-gain estimate (control.wrench_gain) on a simulated planar raft whose
realised wrench is known gains times the model's."""

import numpy as np
import pytest

from drake_eddy.control.wrench_gain import (
    GainSettings,
    gain_fit,
    gains_of,
    initial_gain_state,
    update_gains,
)

PERIOD = 0.2
INERTIA = np.array([2.0e-4, 0.35, 0.35])  # [kg m^2, kg, kg]: the raft's order of size
DRAG = np.array([2.0e-5, 0.02, 0.02])  # linear drag [N m s, N s/m, N s/m]


def run(gains, duration=600.0, disturbance=(0.0, 0.0, 0.0), noise=0.0, excite=(True, True, True), seed=0,
        settings=None, feedback=0.0, instrument=True):
    """Simulates the raft (exactly, per period: M dV/dt = g u - c V + d with u held over the period)
    under model wrenches u that vary like a tracking loop's (turns and edges), and runs the estimator.
    ``feedback`` [N s/m per N s/m of drag]: u also feeds back the measured velocity, -feedback c V_measured
    (the loop through which the noise reaches the request); the feed-forward part is the instrument
    (``instrument`` false: least squares). Returns the estimator's state and the history of its gains
    (K, 2)."""
    rng = np.random.default_rng(seed)
    settings = GainSettings() if settings is None else settings
    g = np.array([gains[0], gains[1], gains[1]])
    v = measured = np.zeros(3)
    state = initial_gain_state()
    history = []
    scale = np.array([2e-7, 2e-5, 2e-5])
    for k in range(int(duration / PERIOD)):
        t = k * PERIOD
        u = scale * np.array([np.sin(2 * np.pi * t / 80.0) + 0.5 * np.sign(np.sin(2 * np.pi * t / 33.0)),
                              np.cos(2 * np.pi * t / 50.0), np.sin(2 * np.pi * t / 70.0 + 1.0)])
        feed_forward = u * np.asarray(excite, dtype=float) + (1 - np.asarray(excite, dtype=float)) * scale
        u = feed_forward - feedback * DRAG * measured  # the last measurement's feedback
        # exact step of M dV/dt = F - c V with F constant over the period
        force = g * u + np.asarray(disturbance)
        rate = DRAG / INERTIA
        v = force / DRAG + (v - force / DRAG) * np.exp(-rate * PERIOD)
        applied = u
        measured = v + noise * rng.standard_normal(3) * np.abs(scale / DRAG)
        state = update_gains(state, measured, applied, -DRAG * measured, INERTIA, PERIOD, settings,
                             instrument=feed_forward if instrument else None)
        history.append(gains_of(state))
    return state, np.array(history)


@pytest.mark.parametrize("gains", [(0.59, 1.2), (1.0, 1.0), (2.0, 0.5)])
def test_the_estimate_converges_to_the_realised_gains(gains):
    _, history = run(gains)
    np.testing.assert_allclose(history[-1], gains, rtol=0.03)
    assert not np.allclose(history[10], gains, rtol=0.03) or gains == (1.0, 1.0)  # it had to learn them


def test_a_constant_disturbance_does_not_bias_the_gains():
    disturbance = (3e-7, -3e-5, 2e-5)  # as large as the requests themselves
    _, history = run((0.6, 1.3), disturbance=disturbance)
    np.testing.assert_allclose(history[-1], (0.6, 1.3), rtol=0.03)


def test_without_excitation_the_gains_stay_at_the_model():
    _, history = run((0.5, 2.0), excite=(False, False, False), noise=0.05)
    np.testing.assert_array_equal(history[-1], [1.0, 1.0])


def test_a_group_without_excitation_keeps_its_gain_while_the_other_learns():
    _, history = run((0.5, 2.0), excite=(False, True, True), noise=0.01)
    assert history[-1][0] == 1.0
    assert history[-1][1] == pytest.approx(2.0, rel=0.05)


def test_noise_is_gated_by_the_standard_error():
    """With a little velocity noise the gains are accepted and every accepted value is close to the truth;
    with a lot the standard error never gets below max_std and the model is kept."""
    truth = np.array([0.7, 1.1])
    _, history = run(truth, noise=0.05, duration=900.0)
    accepted = history != 1.0
    assert accepted[-1].all()
    assert np.all(np.abs(history - truth)[accepted] < 2 * GainSettings().max_std)
    np.testing.assert_allclose(history[-1], truth, atol=0.02)
    _, noisy = run(truth, noise=1.0, duration=900.0)
    np.testing.assert_array_equal(noisy, 1.0)


def test_the_gains_stay_within_the_bounds():
    lo, hi = GainSettings().bounds
    assert (lo, hi) == (1.0 / 3.0, 3.0)
    _, history = run((10.0, 0.05))
    np.testing.assert_allclose(history[-1], [hi, lo])
    assert np.all(history >= lo) and np.all(history <= hi)
    _, history = run((10.0, 0.05), settings=GainSettings(bounds=(0.01, 20.0)))
    np.testing.assert_allclose(history[-1], [10.0, 0.05], rtol=0.05)


def test_an_invalid_step_restarts_the_filters_and_keeps_the_gains():
    state, _ = run((0.6, 1.3), duration=300.0)
    kept = update_gains(state, [np.nan, 0, 0], [0, 0, 0], [0, 0, 0], INERTIA, PERIOD, GainSettings())
    np.testing.assert_array_equal(gains_of(kept), gains_of(state))
    assert kept[0] == 0  # steps since the restart
    off = update_gains(state, [0, 0, 0], [0, 0, 0], [0, 0, 0], INERTIA, PERIOD, GainSettings(), valid=False)
    assert off[0] == 0 and np.array_equal(off[1:], state[1:])


def test_the_fit_against_numpy_least_squares():
    """Without an instrument (z = u) the fit is least squares with an intercept per component."""
    rng = np.random.default_rng(3)
    x = rng.standard_normal((3, 200))
    y = np.array([0.7, 1.4, 1.4])[:, None] * x + np.array([[0.3], [-1.0], [2.0]]) + 0.1 * rng.standard_normal((3, 200))
    sums = np.stack([np.full(3, 200.0), x.sum(1), x.sum(1), y.sum(1), (x * x).sum(1), (x * x).sum(1),
                     (x * y).sum(1), (x * x).sum(1), (x * y).sum(1), (y * y).sum(1)], 1)
    gain, std = gain_fit(sums, filter_time=PERIOD / 2, period=PERIOD)  # independent samples
    slope0 = np.polyfit(x[0], y[0], 1)[0]
    design = np.zeros((400, 3))  # a common slope and an intercept per force component
    design[:, 0] = np.concatenate([x[1], x[2]])
    design[:200, 1], design[200:, 2] = 1, 1
    slope1 = np.linalg.lstsq(design, np.concatenate([y[1], y[2]]), rcond=None)[0][0]
    np.testing.assert_allclose(gain, [slope0, slope1])
    assert 0 < std[0] < 0.02 and 0 < std[1] < std[0]  # twice the samples for the force


def test_in_a_closed_loop_the_instrument_removes_the_noise_bias_of_least_squares():
    """The request feeds back the noisy velocity: least squares of the yaw gain is biased by 13 %, the
    instrumental-variable fit (the feed-forward as the instrument) is not."""
    from drake_eddy.control.wrench_gain import _SUMS, COMPONENTS

    def fit(instrument):
        state, _ = run((0.6, 1.3), noise=0.3, feedback=10.0, duration=1200.0, instrument=instrument)
        return gain_fit(state[_SUMS].reshape(COMPONENTS, -1), GainSettings().filter_time, PERIOD)

    (iv, _), (ls, _) = fit(True), fit(False)
    assert iv[0] == pytest.approx(0.6, abs=0.01)
    assert ls[0] > 0.6 * 1.08


@pytest.mark.parametrize("kwargs", [dict(filter_time=0.0), dict(forgetting_time=-1.0), dict(max_std=np.nan),
                                    dict(bounds=(1.5, 4.0)), dict(bounds=(0.0, 2.0)), dict(bounds=(0.5, 0.9)),
                                    dict(bounds=(0.5,)), dict(bounds=(0.5, 1.0, 2.0))])
def test_bad_settings_are_refused(kwargs):
    with pytest.raises(ValueError):
        GainSettings(**kwargs)
