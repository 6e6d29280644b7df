"""Scenario loading: every scenario in diagrams/ loads, builds and runs; bad keys and values are named."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from drake_eddy.experiment import build_experiment, run_experiment
from drake_eddy.scenario import (
    Scenario,
    ScenarioError,
    dump_scenario,
    integral_bandwidth,
    load_scenario,
    scenario_names,
)
from drake_eddy.stations.contract import check_station
from drake_eddy.stations.sim_station import MakeSimStation

DIAGRAMS = sorted(Path(__file__).resolve().parent.parent.joinpath("diagrams").glob("*.yaml"))
ALL = [(f, name) for f in DIAGRAMS for name in scenario_names(f)]


def test_there_are_scenarios():
    assert len(ALL) >= 4


@pytest.mark.parametrize("filename, name", ALL, ids=[f"{f.stem}:{n}" for f, n in ALL])
def test_every_scenario_loads_and_builds(filename, name):
    scenario = load_scenario(filename, name)
    station = MakeSimStation(scenario)
    check_station(station, scenario)
    if scenario.open_loop is not None:
        diagram, loggers = build_experiment(scenario)
        assert diagram.CreateDefaultContext() is not None and loggers


def short_run(scenario):
    """``scenario`` cut to a few simulated seconds (one with the rendered camera, which costs a render per
    frame), a radius step moved inside it."""
    duration = 1.0 if scenario.sensor.kind == "rendered" else 3.0
    short = dataclasses.replace(scenario, duration=min(scenario.duration, duration))
    if short.object.radius_step_time is not None:
        short.object = dataclasses.replace(short.object, radius_step_time=0.5 * short.duration)
    return short


@pytest.mark.parametrize("filename, name", ALL, ids=[f"{f.stem}:{n}" for f, n in ALL])
def test_every_scenario_runs(filename, name, tmp_path):
    """Each shipped scenario runs (as Drake's hardware_sim tests run each of theirs): a run folder with
    finite logs and a summary; a closed loop has commanded the coils by its end."""
    scenario = short_run(load_scenario(filename, name))
    summary = run_experiment(scenario, tmp_path, progress=False)
    assert json.loads((tmp_path / "summary.json").read_text()) == json.loads(json.dumps(summary))
    log = np.load(tmp_path / "log.npz")
    assert log["marker_pose_t"][-1] == pytest.approx(scenario.duration, abs=0.1)
    for key in log.files:
        assert np.all(np.isfinite(log[key])), key
    if scenario.controller is not None:
        assert np.abs(log["commands"]).max() > 0, "the controller never commanded a coil"


def test_default_rig_matches_the_issue():
    scenario = load_scenario(DIAGRAMS[0].parent / "rig.yaml", "Rig")
    positions = sorted(tuple(c.position) for c in scenario.rig.coils)
    assert positions == sorted((sx * 0.1, sy * 0.1, -0.15) for sx in (1, -1) for sy in (1, -1))
    assert scenario.rig.m_max == 40.0 and scenario.rig.freq_hz == 10.0
    assert Scenario().rig.coils == scenario.rig.coils  # the code's default rig is the file's


@pytest.mark.parametrize("text, names", [
    ("raft: {varient: free}", ["raft.varient", "unknown key"]),
    ("rig: {coils: [{position: [0, 0, -0.15], gian: 3.0}]}", ["rig.coils[0].gian"]),
    ("rig: {m_max: big}", ["rig.m_max", "number"]),
    ("sensor: {camera: {widht: 10}}", ["sensor.camera.widht"]),
    ("object: {shape: tungsten_cube}", ["object.shape"]),
    ("raft: {variant: floating}", ["raft.variant"]),
    ("time_step: -0.01", ["time_step"]),
    ("open_loop: {commands: [[40, 0, 1, 0]]}", ["open_loop.commands[0]"]),
    ("sensor: {dropout_probability: 1.5}", ["sensor.dropout_probability"]),
    ("raft: {initial_xy: [.nan, 0.0]}", ["raft.initial_xy", "finite"]),
    ("raft: {initial_xy: [0.0]}", ["raft.initial_xy", "2 finite numbers"]),
    ("raft: {initial_yaw_deg: .inf}", ["raft.initial_yaw_deg", "finite"]),
    ("raft: {initial_velocity: [0.0, .nan, 0.0]}", ["raft.initial_velocity", "finite"]),
])
def test_bad_scenario_text_names_the_key_and_the_file(text, names):
    with pytest.raises(ScenarioError) as error:
        load_scenario(DIAGRAMS[0].parent / "rig.yaml", "OpenLoopCopper", text)
    message = str(error.value)
    assert "rig.yaml" in message and "OpenLoopCopper" in message
    for name in names:
        assert name in message


def test_bad_key_in_a_file(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("Broken:\n  duration: 10.0\n  rig: {m_mx: 40}\n")
    with pytest.raises(ScenarioError, match=r"bad\.yaml.*Broken.*\n.*rig\.m_mx"):
        load_scenario(path, "Broken")
    with pytest.raises(ScenarioError, match="no scenario named 'Missing'.*Broken"):
        load_scenario(path, "Missing")


def test_effective_scenario_round_trips():
    scenario = load_scenario(DIAGRAMS[0].parent / "rig.yaml", "OpenLoopCopperFree", "duration: 12.5\nseed: 3")
    again = load_scenario(scenario_text=dump_scenario(scenario))
    assert again.duration == 12.5 and again.seed == 3 and again.raft.variant == "free"
    assert again.open_loop.commands == scenario.open_loop.commands
    assert dump_scenario(again) == dump_scenario(scenario)


def test_a_planar_trajectory_on_the_free_variant_is_refused():
    """The free variant runs closed loop with its own trajectory kinds (tests/test_microgravity.py)."""
    with pytest.raises(ScenarioError, match="trajectory.kind: 'square' is planar; the free variant takes pose_hold"):
        load_scenario(DIAGRAMS[0].parent / "square.yaml", "SquareCopper", "raft: {variant: free}")


def test_the_default_scenario_files_are_found_from_any_folder(tmp_path, monkeypatch):
    """The commands default to diagrams/square.yaml; run from another folder, the project's own file is
    read (a file of that name in the working directory still wins), and a missing one is a clear error."""
    from drake_eddy.rig_config import load_rig_config
    from drake_eddy.scenario import scenario_names

    monkeypatch.chdir(tmp_path)
    assert load_scenario("diagrams/square.yaml", "SquareCopper").duration > 0
    assert "SquareCopper" in scenario_names("diagrams/square.yaml")
    assert len(load_rig_config("diagrams/square.yaml", "SquareCopper").coils) == 4
    (tmp_path / "diagrams").mkdir()
    (tmp_path / "diagrams" / "square.yaml").write_text("SquareCopper: {duration: 7.0}\n")
    assert load_scenario("diagrams/square.yaml", "SquareCopper").duration == 7.0
    with pytest.raises(ScenarioError, match="nowhere.yaml: cannot read"):
        load_scenario("diagrams/nowhere.yaml", "SquareCopper")


def test_controller_keys_defaults_and_checks():
    """The new controller keys' stated defaults, the paper's controller as a named scenario, and their
    checks."""
    square = DIAGRAMS[0].parent / "square.yaml"
    c = load_scenario(square, "SquareCopper").controller
    assert (c.feed_forward_drag, c.integral_bandwidth, c.switch_margin, c.scale_infeasible, c.choose_frequency) == (
        True, None, 0.05, True, False)
    assert integral_bandwidth(load_scenario(square, "SquareCopper")) == 0.1  # the ideal sensor's 0.2 mm
    assert integral_bandwidth(load_scenario(square, "SquareCopperCamera")) == 0.05  # the camera's 0.5 mm
    assert integral_bandwidth(load_scenario(square, "SquareCopperCamera", "controller: {integral_bandwidth: 0.08}")) \
        == 0.08
    assert integral_bandwidth(load_scenario(square, "SquareCopper", "controller: {position_bandwidth: 0.07}")) == 0.07
    assert integral_bandwidth(load_scenario(square, "SquareCopperPaperController")) == 0.0
    assert (c.wrench_gain.filter_time, c.wrench_gain.forgetting_time, c.wrench_gain.max_std) == (5.0, 300.0, 0.05)
    assert c.wrench_gain.bounds == [1.0 / 3.0, 3.0]
    assert (c.position_bandwidth, c.yaw_bandwidth, c.drag) == (0.15, 0.3, None)
    assert c.integral_max_acceleration == [1e-4, 5e-3] and c.integral_band == [2e-3, 0.035]
    assert c.integral_rate_band == [1e-4, 0.01]
    paper = load_scenario(square, "SquareCopperPaperController").controller
    assert (paper.feed_forward_drag, paper.integral_bandwidth, paper.switch_margin, paper.scale_infeasible) == (
        False, 0.0, None, False)
    assert paper.wrench_gain is None
    assert (paper.position_bandwidth, paper.yaw_bandwidth) == (0.15, 0.3)
    assert load_scenario(square, "SquareCopperMultiCoil").controller.allocator == "multi_coil"
    assert load_scenario(square, "SquareCopperBand").controller.choose_frequency
    assert load_scenario(square, "SquareCopper").rig.freq_bounds_hz == [8.5, 11.5]
    for text, key in [("controller: {allocator: multi}", "controller.allocator"),
                      ("controller: {allocator: canonical, choose_frequency: true}", "controller.choose_frequency"),
                      ("controller: {integral_bandwidth: 0.2}", "controller.integral_bandwidth"),
                      ("controller: {integral_band: [1.0e-3]}", "controller.integral_band"),
                      ("controller: {integral_max_acceleration: [-1.0, 0.0]}", "controller.integral_max_acceleration"),
                      ("controller: {switch_margin: -0.5}", "controller.switch_margin"),
                      ("controller: {drag: {quadratic: -0.5}}", "controller.drag.quadratic"),
                      ("controller: {wrench_gain: {filter_time: 0.0}}", "controller.wrench_gain"),
                      ("controller: {wrench_gain: {bounds: [1.5, 4.0]}}", "controller.wrench_gain"),
                      ("controller: {wrench_gain: {bounds: [0.5]}}", "controller.wrench_gain"),
                      ("controller: {wrench_gain: {max_std: .nan}}", "controller.wrench_gain")]:
        with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
            load_scenario(square, "SquareCopper", text)


def test_the_wrench_gain_estimate_is_the_planar_stacks():
    """The free variant's 6-DOF stack has no wrench-gain estimate: its default is accepted (and unused),
    other settings are refused; null turns it off on the planar stack."""
    microgravity = DIAGRAMS[0].parent / "microgravity.yaml"
    assert load_scenario(microgravity, "MicrogravityHold").raft.variant == "free"
    with pytest.raises(ScenarioError, match=r"controller\.wrench_gain: only the planar controller"):
        load_scenario(microgravity, "MicrogravityHold", "controller: {wrench_gain: {filter_time: 3.0}}")
    square = DIAGRAMS[0].parent / "square.yaml"
    assert load_scenario(square, "SquareCopper", "controller: {wrench_gain: null}").controller.wrench_gain is None
