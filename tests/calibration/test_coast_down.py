"""The DragCoastDown scenario (issue 13, point 2): its open-loop schedule, and `drake-eddy identify-drag`
on its simulated run recovering the simulated water's drag, which differs from the scenario's prior."""

import json

import numpy as np
import pytest

from drake_eddy import cli
from drake_eddy.calibration.drag import TERMS
from drake_eddy.experiment import run_experiment
from drake_eddy.realism import true_drag
from drake_eddy.scenario import load_scenario

RIG = "diagrams/rig.yaml"
# The scenario's drag is the prior (the rig's assumed values, with a yaw quadratic term so that all
# four are there to find); the simulated water's is 20% off per term (realism, seeded).
TEXT = "{drag: {angular_quadratic: 1.0e-5}, realism: {calibration_errors: {drag_std: 0.2}}, seed: 0}"
TOLERANCE = {"linear": 0.01, "quadratic": 0.05, "angular_linear": 0.03, "angular_quadratic": 0.05}
"""Relative tolerances: about 3 times the errors measured on this run (0.05%, 0.4%, 1.1%, 1.6%), and
at least 3 times the reported standard errors of the translation terms (0.3%, 5.4%): the yaw terms'
reported errors (0.3%, 0.4%) understate their measured ones."""


@pytest.fixture(scope="module")
def coast_down(tmp_path_factory):
    scenario = load_scenario(RIG, "DragCoastDown", TEXT)
    folder = tmp_path_factory.mktemp("coast") / "run"
    run_experiment(scenario, folder, progress=False)
    return scenario, folder


def test_the_schedule_spins_pushes_then_coasts(coast_down):
    scenario, folder = coast_down
    data = np.load(folder / "log.npz")
    t, commands = data["commands_t"], data["commands"].reshape(-1, 4, 5)
    spin, push = [40.0, 0.0, 0.0, 1.0, 30.0], [40.0, 0.0, 1.0, 0.0, 10.0]
    np.testing.assert_array_equal(commands[(t > 0) & (t < 20), 2], np.tile(spin, (np.sum((t > 0) & (t < 20)), 1)))
    np.testing.assert_array_equal(commands[(t >= 20) & (t < 30), 2], np.tile(push, (np.sum((t >= 20) & (t < 30)), 1)))
    assert np.all(commands[t >= 30] == 0) and np.all(commands[:, [0, 1, 3]] == 0)
    pose = data["marker_pose"][data["marker_pose"][:, 0] > 0]
    speed = np.linalg.norm(np.diff(pose[:, 2:4], axis=0), axis=1) / np.diff(pose[:, 1])
    assert 0.008 < speed.max() < 0.03  # pushed to about 13 mm/s
    assert np.all(np.abs(pose[:, 2]) < 0.28) and np.all(np.abs(pose[:, 3]) < 0.16)  # inside the tank


def test_identify_drag_recovers_the_simulated_water(coast_down, tmp_path, capsys):
    scenario, folder = coast_down
    truth = true_drag(scenario)
    prior = {term: getattr(scenario.drag, term) for term in TERMS}
    assert all(abs(truth[t] / prior[t] - 1) > 0.02 for t in TERMS)  # the prior is off: a fit is told apart
    out = tmp_path / "drag.yaml"
    assert cli.main(["identify-drag", str(folder), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    print(f"\nDragCoastDown, truth {json.dumps({t: float(f'{v:.4g}') for t, v in truth.items()})}:\n{printed}")
    assert "left at its prior" not in printed
    fitted = load_scenario(RIG, "DragCoastDown", out.read_text()).drag
    for term in TERMS:
        assert getattr(fitted, term) == pytest.approx(truth[term], rel=TOLERANCE[term]), term


def test_the_rig_runs_an_open_loop_schedule(tmp_path, capsys):
    """`drake-eddy rig` on DragCoastDown (in-process LCM, no driver listening): it commands the schedule
    and logs the channels identify-drag reads; 0.3 s in real time."""
    from drake_eddy.systems.run_logger import read_run_log

    assert cli.main(["rig", "--scenario_file", RIG, "--scenario_name", "DragCoastDown", "--lcm_url", "memq://",
                     "--duration", "0.3", "--out", str(tmp_path / "rig")]) == 0
    assert "open loop: its schedule" in capsys.readouterr().out
    header, channels, times = read_run_log(tmp_path / "rig" / "run_log.jsonl")
    assert {"measurement", "dipoles", "health", "commands"} <= set(channels) and len(times) >= 5
    np.testing.assert_array_equal(channels["commands"][-1].reshape(4, 5)[2], [40.0, 0.0, 0.0, 1.0, 30.0])
    assert load_scenario(scenario_text=header["scenario"]).open_loop.schedule[1].start == 20.0
