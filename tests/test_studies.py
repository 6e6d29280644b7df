"""The 6-DOF design studies (drake_eddy.studies): the grid's trials and their scenarios, the metrics and the
ranking on rows of known values, the Fig. 7 landscape on a synthetic sphere's windows (the continuous
model integrated independently in tests/control/test_spatial_adaptive.py), and a short trial end to end."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from drake_eddy import studies
from drake_eddy.control.spatial_adaptive import spatial_adaptive_weights, spatial_records, spatial_window_samples
from drake_eddy.physics.geometry import exp_rotation
from drake_eddy.scenario import load_scenario


def _synthetic():
    path = Path(__file__).resolve().parent / "control" / "test_spatial_adaptive.py"
    spec = importlib.util.spec_from_file_location("spatial_adaptive_cases_studies", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


CASES = _synthetic()


def test_the_full_batch_covers_the_run():
    """MicrogravityAdaptive: 200 s, windows of 2 x 2 s every 1 s: the last of 197 windows ends at 200 s."""
    scenario = load_scenario(studies.MICROGRAVITY, "MicrogravityAdaptive")
    a = scenario.controller.adaptive
    n = studies.full_window(scenario)
    assert (a.baseline, a.stride, scenario.duration) == (2.0, 1.0, 200.0) and n == 197
    assert 2 * a.baseline + (n - 1) * a.stride <= scenario.duration < 2 * a.baseline + n * a.stride


def test_the_grid_sets_solver_batch_and_noise():
    trials = studies.study_trials("MicrogravityAdaptive", noises=tuple(studies.NOISE_LEVELS), seeds=(0, 1),
                                  scenario_text="duration: 30.0")
    assert len(trials) == 4 * 5 * 3 * 2 and len({t.id for t in trials}) == len(trials)
    for trial, condition in list(trials.items())[::7]:
        scenario = load_scenario(trial.scenario_file, trial.scenario_name, trial.scenario_text)
        window = studies.full_window(scenario) if condition.batch == "full" else condition.batch
        assert scenario.duration == 30.0 and studies.full_window(scenario) == 27
        assert (scenario.controller.adaptive.method, scenario.controller.adaptive.window) == (condition.method, window)
        assert (scenario.sensor.position_noise_m, scenario.sensor.rotation_noise_rad) == \
            studies.NOISE_LEVELS[condition.noise]
        assert scenario.controller.radius == 0.03 and scenario.object.shape == "aluminium_sphere"  # the rest kept


def row(radius_error, sigma_error, radius_time, sigma_time, position=1e-3, orientation=0.01):
    return {"radius_error_final": radius_error, "conductivity_error_final": sigma_error,
            "time_to_2pct_s": radius_time, "conductivity_time_to_2pct_s": sigma_time,
            "position_error_mean_m": position, "orientation_error_mean_rad": orientation}


def test_metrics_ranking_and_table_of_known_rows():
    fast = studies.Condition("newton", 25, studies.NOMINAL_NOISE)
    slow = studies.Condition("gradient", 25, studies.NOMINAL_NOISE)
    never = studies.Condition("momentum", 1, studies.NOMINAL_NOISE)
    results = {slow: [row("-0.01", "0.03", "40", "90"), row("0.03", "-0.01", "60", "110")],
               fast: [row("0.002", "-0.004", "15", "30")],
               never: [row("0.2", "0.1", "", "50")]}
    metrics = studies.condition_metrics(results[slow])
    assert metrics["radius_error"] == pytest.approx(0.02) and metrics["conductivity_error"] == pytest.approx(0.02)
    assert metrics["radius_time_s"] == 50 and metrics["conductivity_time_s"] == 100 and metrics["settled_s"] == 100
    order, _ = studies.ranking(results)
    assert order == [fast, slow, never]
    table = studies.study_table(results).splitlines()
    assert len(table) == 5 and table[2].startswith("| gradient | 25 |") and "| never s |" in table[3]
    assert "ranks 2 of 3" in studies.verdict(results) and "best newton x 25" in studies.verdict(results)
    assert studies.verdict({never: results[never]}).endswith("no condition keeps both within 2% to the end")


def test_fig7_landscape_of_a_synthetic_sphere():
    """Windows of the continuous model at r = 20 mm, sigma = 3.5e7 S/m, poses with 0.1 mm / 1 mrad of
    noise: the acceleration loss over radius has one minimum, at 20 mm (at the true sigma and profiled
    over sigma); the force loss is smallest at the smallest radius (the noise's share M(r) n vanishes
    with the mass, as the paper found); the batch identification with the acceleration loss finds both
    parameters from 30 mm and copper's sigma, with the force loss it runs to the smallest radius."""
    times, positions, rotations, strengths, axes, freqs = CASES.synthetic_run(duration=20.0)
    rng = np.random.default_rng(1)
    positions = positions + rng.normal(scale=1e-4, size=positions.shape)
    rotations = np.array([exp_rotation(rng.normal(scale=1e-3, size=3)) @ R for R in rotations])
    records = spatial_records(times, positions, rotations, np.ones(len(times), bool), strengths, axes, freqs,
                              CASES.TETRA, 4)
    samples = spatial_window_samples(records, 4, 100, 40, 10)
    weights = spatial_adaptive_weights(1e-4, 1e-3, 2.0)
    radii = np.linspace(0.005, 0.06, 56)
    result = studies.loss_landscape(samples, CASES.DENSITY, CASES.SIGMA_TRUE, weights, (0.03, 5.8e7), radii=radii)
    acceleration, force = result["acceleration"], result["force"]
    (minimum,) = studies.local_minima(acceleration["at_truth"])
    assert radii[minimum] == pytest.approx(0.02, abs=0.5e-3)
    assert radii[np.argmin(acceleration["profiled"])] == pytest.approx(0.02, abs=0.5e-3)
    assert np.all(acceleration["profiled"] <= acceleration["at_truth"] * (1 + 1e-9))  # a minimum over sigma
    assert np.argmin(force["at_truth"]) == 0 and np.argmin(force["profiled"]) == 0
    np.testing.assert_allclose(acceleration["batch"], [CASES.R_TRUE, CASES.SIGMA_TRUE], rtol=5e-3)
    assert force["batch"][0] < 0.006
    table = studies.landscape_table(result, CASES.R_TRUE, CASES.SIGMA_TRUE)
    assert "| acceleration | 20.00 mm (smallest at 20.00 mm) | 20.00 mm |" in table  # 20 mm is on the grid


def test_a_short_trial_reports_its_estimate_and_the_study_collects_it(tmp_path, monkeypatch):
    """One trial of the grid (11 s) through the sweep's worker function: its row carries the estimate's
    columns; run_study maps the sweep's rows back to their conditions and drops failed trials."""
    from drake_eddy import sweep

    trials = studies.study_trials("MicrogravityAdaptive", methods=("newton", "gradient"), batches=(5,),
                                  scenario_text="duration: 11.0")
    newton, gradient = trials
    row = sweep.run_trial(newton, tmp_path)
    assert row["status"] == "ok", row["error"]
    assert float(row["radius_error_final"]) < 0.5 and float(row["conductivity_final"]) != 5.8e7  # it moved
    assert float(row["position_error_mean_m"]) > 0 and float(row["orientation_error_mean_rad"]) > 0
    failed = {**row, "id": gradient.id, "status": "error"}
    monkeypatch.setattr(studies, "run_sweep", lambda todo, *args: [row, failed] if set(todo) == set(trials) else [])
    results = studies.run_study(trials, tmp_path)
    assert results == {trials[newton]: [row]}
