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


def test_bad_construction():
    with pytest.raises(ValueError, match="method"):
        make(method="newton")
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
