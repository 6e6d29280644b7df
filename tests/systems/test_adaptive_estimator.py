"""Tests of the AdaptiveEstimator LeafSystem and of adaptive closed-loop runs."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_eddy.control.adaptive import Bounds, MassModel
from drake_eddy.experiment import run_experiment
from drake_eddy.scenario import load_scenario
from drake_eddy.systems.adaptive_estimator import AdaptiveEstimator, window_kernel

COILS = np.array([[0.1, 0.1, -0.15], [-0.1, 0.1, -0.15], [-0.1, -0.1, -0.15], [0.1, -0.1, -0.15]])
SQUARE = "diagrams/square.yaml"


def make(**kwargs):
    args = dict(coil_positions=COILS, mass_model=MassModel.planar(8960.0), bounds=Bounds(), initial=(0.03, 5.8e7),
                period=0.2, object_z=-0.03, window=3, baseline=1.0, stride=0.5)
    args.update(kwargs)
    return AdaptiveEstimator(**args)


def test_kernel_is_the_second_difference_of_piecewise_constant_accelerations():
    rng = np.random.default_rng(0)
    times = np.linspace(0.0, 4.0, 81)
    a = rng.normal(size=80)  # acceleration on each interval
    v = np.concatenate([[0.3], 0.3 + np.cumsum(a * np.diff(times))])
    p = np.concatenate([[0.0], np.cumsum(0.5 * (v[:-1] + v[1:]) * np.diff(times))])
    weights = window_kernel(times, times[0], times[40], times[80])
    assert weights @ a == pytest.approx(p[80] - 2 * p[40] + p[0], rel=1e-12)
    assert weights.sum() == pytest.approx(2.0**2)  # h^2


def test_contract_and_initial_estimate_projected_into_the_bounds():
    estimator = make(initial=(0.5, 1e9))
    context = estimator.CreateDefaultContext()
    assert [estimator.get_input_port(i).get_name() for i in range(3)] == ["estimated_state", "dipoles", "staleness"]
    np.testing.assert_allclose(estimator.get_output_port().Eval(context), Bounds().high)
    for j in range(3):
        assert not estimator.HasDirectFeedthrough(j, 0)


@pytest.mark.parametrize("state, dipoles, staleness", [
    (np.zeros(6), np.zeros(20), 0.0),  # no excitation: all coils off
    (np.full(6, np.nan), np.tile([30.0, 0, 0, 1, 10.0], 4), 0.0),  # no pose
    (np.zeros(6), np.tile([30.0, 0, 0, 1, 10.0], 4), 5.0),  # stale pose
])
def test_no_update_without_excitation_or_a_fresh_pose(state, dipoles, staleness):
    estimator = make()
    context = estimator.CreateDefaultContext()
    estimator.GetInputPort("estimated_state").FixValue(context, state)
    estimator.GetInputPort("dipoles").FixValue(context, dipoles)
    estimator.GetInputPort("staleness").FixValue(context, [staleness])
    Simulator(estimator, context).AdvanceTo(5.0)
    np.testing.assert_array_equal(estimator.get_output_port().Eval(context), [0.03, 5.8e7])


def feed(estimator, poses, dipoles, record_period=0.05):
    """Runs ``estimator`` on the planar ``poses`` (T, 3) [x, y, yaw], one per record period, with the
    coils holding ``dipoles`` (20,); returns the radius estimate after every record."""
    context = estimator.CreateDefaultContext()
    simulator = Simulator(estimator, context)
    estimator.GetInputPort("dipoles").FixValue(context, dipoles)
    estimator.GetInputPort("staleness").FixValue(context, [0.0])
    radii = []
    for k, pose in enumerate(poses):
        estimator.GetInputPort("estimated_state").FixValue(context, [*pose, 0.0, 0.0, 0.0])
        simulator.AdvanceTo((k + 0.5) * record_period)
        radii.append(estimator.get_output_port().Eval(context)[0])
    return np.array(radii)


def push(radius, dipoles, duration, noise, record_period=0.05, seed=0):
    """Planar poses (T, 3) of the raft under the held ``dipoles``, integrated here exactly per record
    interval (piecewise-constant acceleration) with the controller's model: the continuous wrench on a
    copper sphere of ``radius`` at the object's depth, over MassModel.planar's mass matrix; plus white
    pose noise of ``noise`` [m] (yaw: 10 noise rad per metre)."""
    from drake_eddy.physics.wrench_model import continuous_wrench

    rows = dipoles.reshape(-1, 5)
    mass, _ = MassModel.planar(8960.0).diagonal(radius)  # [yaw, x, y]
    q, v = np.zeros(3), np.zeros(3)  # [yaw, x, y]
    poses = []
    for _ in range(int(round(duration / record_period))):
        poses.append(q.copy())
        wrench = sum(continuous_wrench(np.array([q[1], q[2], -0.03]) - COILS[i], row[1:4], row[0], row[4],
                                       radius, 5.8e7) for i, row in enumerate(rows) if row[0] > 0)
        a = wrench[[2, 3, 4]] / mass
        q, v = q + v * record_period + 0.5 * a * record_period**2, v + a * record_period
    poses = np.array(poses)[:, [1, 2, 0]]  # [x, y, yaw]
    rng = np.random.default_rng(seed)
    return poses + rng.normal(scale=noise, size=poses.shape) * [1.0, 1.0, 10.0]


def noise_weights(noise, baseline):
    """Inverse variances of the window accelerations [yaw, x, y]: a second difference of three poses
    with independent noise s over a half-window h has variance (1 + 4 + 1) s^2 / h^4."""
    return 1.0 / (6.0 * (np.array([10.0, 1.0, 1.0]) * noise) ** 2 / baseline**4)


GUARDED = dict(window=10, baseline=1.0, stride=0.5, min_samples=5, max_radius_std=1e-3, period=0.2,
               estimate_conductivity=False)


@pytest.mark.parametrize("method", ["gauss_newton", "newton", "gradient", "momentum"])
def test_held_still_the_estimate_does_not_follow_the_noise(method):
    """Issue 20: with the raft still and the coils barely on (1 A m^2: accelerations of 1e-7 m/s^2 under
    pose noise of 0.2 mm), the windows do not determine the radius, and no method moves the estimate
    from its 30 mm belief (truth 20 mm). Unguarded, the gradient methods followed the noise."""
    noise = 2e-4
    dipoles = np.tile([1.0, 0.0, 1.0, 0.0, 10.0], 4)
    poses = np.array([-0.05, -0.05, 0.0]) + np.random.default_rng(1).normal(scale=noise, size=(400, 3))
    estimator = make(method=method, weights=noise_weights(noise, 1.0), **GUARDED)
    radii = feed(estimator, poses, dipoles)
    np.testing.assert_array_equal(radii, 0.03)
    if method in ("gradient", "momentum"):  # the guard is what holds it: without it the same data move the estimate
        unguarded = feed(make(method=method, weights=noise_weights(noise, 1.0), **{**GUARDED, "max_radius_std": None}),
                         poses, dipoles)
        assert np.ptp(unguarded) > 1e-3


@pytest.mark.parametrize("method", ["gauss_newton", "newton", "gradient", "momentum"])
def test_with_excitation_every_guarded_method_converges(method):
    """One coil at full strength pushes the raft (the controller's own model, integrated in the test):
    every guarded method goes from 30 mm to the true 20 mm."""
    noise = 2e-5
    dipoles = np.zeros(20)
    dipoles[:5] = [40.0, 0.0, 1.0, 0.0, 10.0]
    poses = push(0.02, dipoles, 30.0, noise)
    assert np.linalg.norm(poses[-1, :2] - poses[0, :2]) > 5e-3  # it really moved
    radii = feed(make(method=method, weights=noise_weights(noise, 1.0), **GUARDED), poses, dipoles)
    print(f"\n{method}: radius after 10, 20, 30 s: {radii[199] * 1e3:.2f}, {radii[399] * 1e3:.2f}, "
          f"{radii[-1] * 1e3:.2f} mm")
    assert radii[-1] == pytest.approx(0.02, rel=0.02)


def test_bad_construction():
    with pytest.raises(ValueError, match="method"):
        make(method="newtn")
    with pytest.raises(ValueError, match="planar"):
        make(mass_model=MassModel.sphere(8960.0))


@pytest.fixture(scope="module")
def adaptive_run(tmp_path_factory):
    scenario = load_scenario(SQUARE, "SquareCopperAdaptive", "duration: 200.0")
    return run_experiment(scenario, tmp_path_factory.mktemp("adaptive"), progress=False)


def test_square_copper_adaptive_finds_the_radius(adaptive_run):
    estimate, tracking = adaptive_run["estimate"], adaptive_run["tracking"]
    print(f"\nSquareCopperAdaptive 200 s (start 30 mm, true 20 mm): {estimate}; tracking {tracking}")
    assert estimate["time_to_2pct_first_s"] is not None and estimate["time_to_2pct_first_s"] < 60.0
    assert estimate["radius_final_m"] == pytest.approx(0.02, rel=0.03)
    assert tracking["position_error_max_m"] < 5e-3


@pytest.mark.parametrize("name", ["SquareCuboidAdaptive", "SquareCylinderAdaptive"])
def test_nonspherical_objects_complete_the_first_edge_with_bounded_error(name, tmp_path):
    scenario = load_scenario(SQUARE, name, "duration: 150.0")
    summary = run_experiment(scenario, tmp_path, progress=False)
    tracking, estimate = summary["tracking"], summary["estimate"]
    print(f"\n{name} 150 s: tracking {tracking}; estimate {estimate}")
    assert tracking["position_error_max_m"] < 5e-3
    assert tracking["heading_error_max_rad"] < np.radians(5)
    # The sphere the estimator settles on is close to the body's equal-volume sphere.
    assert estimate["radius_final_m"] == pytest.approx(estimate["radius_true_m"], rel=0.1)


def test_radius_step_is_followed(tmp_path):
    scenario = load_scenario(SQUARE, "RadiusStep", "duration: 420.0")
    estimate = run_experiment(scenario, tmp_path, progress=False)["estimate"]
    print(f"\nRadiusStep (20 -> 15 mm at 300 s), 420 s: {estimate}")
    assert estimate["radius_true_m"] == 0.015
    assert estimate["time_to_2pct_first_s"] is not None and estimate["time_to_2pct_first_s"] < 90.0
    assert estimate["radius_final_m"] == pytest.approx(0.015, rel=0.03)
