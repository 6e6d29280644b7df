"""The operator's page wired into runs: Stop coils holds every coil off, Resume continues from where the
object is, presses are logged, the page draws the rig; the hooks change nothing until pressed.

Presses come from ScriptedButtons (the button counts set by the test); a real browser
presses the real buttons in tests/test_operator_browser.py."""

import html
from types import SimpleNamespace

import numpy as np
import pytest
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_eddy import cli, operator_page
from drake_eddy.control.trajectories import make_trajectory
from drake_eddy.control_stack import MakeControlStack
from drake_eddy.experiment import BuildExperiment
from drake_eddy.meshcat_view import LEGEND_ID, RIG_VIEW_LEGEND, DrawRig, with_legend
from drake_eddy.operator_page import AddEmulatorPage
from drake_eddy.scenario import load_scenario
from drake_eddy.signals import OPERATOR_PRESS, OperatorState, coil_rows
from drake_eddy.stations import contract
from drake_eddy.stations.emulator import MakeEmulator
from drake_eddy.stations.hardware_station import MakeHardwareStation
from drake_eddy.systems.operator_panel import PAUSE_BUTTON, RESUME_BUTTON, STOP_BUTTON, OperatorPanel
from drake_eddy.systems.run_logger import read_run_log

SQUARE = "diagrams/square.yaml"


class ScriptedButtons:
    """What an OperatorPanel reads of Meshcat, with the counts set by the test (``press``); the buttons
    are added to the real Meshcat too (the rest of the page draws on it)."""

    def __init__(self, meshcat):
        self._meshcat, self.clicks = meshcat, {}

    def AddButton(self, name, keycode=""):
        self._meshcat.AddButton(name, keycode)
        self.clicks[name] = 0

    def GetButtonClicks(self, name):
        return self.clicks[name]

    def press(self, name):
        self.clicks[name] += 1


@pytest.fixture
def page(meshcat, monkeypatch):
    """The shared ``meshcat``, cleared, whose OperatorPanels read ScriptedButtons (``buttons``)."""
    meshcat.Delete()
    meshcat.Delete("/drake_eddy")
    meshcat.DeleteAddedControls()
    buttons = ScriptedButtons(meshcat)
    monkeypatch.setattr(operator_page, "OperatorPanel",
                        lambda _, *args, **kwargs: OperatorPanel(buttons, *args, **kwargs))
    yield SimpleNamespace(meshcat=meshcat, buttons=buttons)
    meshcat.DeleteAddedControls()


def strengths(log):
    """(T,) largest M [A m^2] over the coils of each row of a (T, 5N) command or dipole log."""
    return np.array([coil_rows(row)[:, 0].max() for row in log])


def test_the_page_changes_nothing_until_pressed(page):
    """SquareCopper's first 12 s with and without the page: the same commands, bit for bit."""
    scenario = load_scenario(SQUARE, "SquareCopper", "duration: 12.0")
    runs = []
    for operator in (False, True):
        experiment = BuildExperiment(scenario, page.meshcat if operator else None, operator=operator)
        simulator = Simulator(experiment.diagram)
        simulator.AdvanceTo(scenario.duration)
        runs.append(experiment.loggers["commands"].FindLog(simulator.get_context()).data())
    assert strengths(runs[0].T).max() > 1.0
    np.testing.assert_array_equal(runs[0], runs[1])


def test_stop_holds_the_coils_off_and_resume_continues_from_the_object(page):
    """SquareCopper: Stop at 30 s, the raft coasts on along the first edge with the coils off; Resume at
    50 s re-times the reference to the object's projection on the edge (not the held reference, now
    behind it, nor the 50 s one), and the square goes on from there, tracked as well as an uninterrupted
    run over the same stretch of trajectory once the controller's transient has passed."""
    scenario = load_scenario(SQUARE, "SquareCopper", "duration: 170.0")
    experiment = BuildExperiment(scenario, page.meshcat, operator=True)
    simulator = Simulator(experiment.diagram)
    context = simulator.get_mutable_context()
    trajectory = make_trajectory(scenario.trajectory)
    stack = experiment.stack

    def now(port):
        return stack.GetOutputPort(port).Eval(stack.GetMyContextFromRoot(context))

    simulator.AdvanceTo(30.01)
    page.buttons.press(STOP_BUTTON)
    simulator.AdvanceTo(30.06)  # the press is taken at the poll at 30.05 s
    held = experiment.operator_page.operator.Eval(experiment.operator_page.panel.GetMyContextFromRoot(context))
    held = OperatorState(held)
    assert held.stopped == 1.0 and held.reference_time == pytest.approx(30.05)
    assert held.last_press == OPERATOR_PRESS["stop"] and held.last_press_time == pytest.approx(30.05)
    x_stop = now("estimated_state")[0]
    simulator.AdvanceTo(50.01)
    coasted = now("estimated_state")[0] - x_stop
    assert coasted > 2e-3  # with the coils off the raft coasts on under water drag
    page.buttons.press(RESUME_BUTTON)
    simulator.AdvanceTo(50.06)
    x_object = now("estimated_state")[0]
    tau = OperatorState(experiment.operator_page.operator.Eval(
        experiment.operator_page.panel.GetMyContextFromRoot(context))).reference_time
    # On the edge's cruise x = -0.05 + v (tau - T_r / 2) (trajectories' docstring): tau at the object's x.
    speed, blend = scenario.trajectory.speed, 2 * scenario.trajectory.speed / scenario.trajectory.max_acceleration
    assert tau == pytest.approx((x_object + 0.05) / speed + blend / 2, abs=0.2)
    assert trajectory.sample(tau).position[0] - trajectory.sample(30.05).position[0] > 0.8 * coasted
    gaps = {name: np.linalg.norm(trajectory.sample(at).position - now("estimated_state")[:2])
            for name, at in (("held", 30.05), ("run on", 50.05), ("re-timed", tau))}
    # Re-timing moves along the edge (y = -0.05) only: what remains is the object's cross-track offset,
    # up to the search grid's 0.05 s of path (25 um).
    cross_track = abs(now("estimated_state")[1] + 0.05)
    assert gaps["re-timed"] <= np.hypot(cross_track, speed * 0.05) + 1e-9
    assert gaps["re-timed"] < 0.1 * coasted and 2e-3 < min(gaps["held"], gaps["run on"])
    simulator.AdvanceTo(scenario.duration)

    logs = {name: experiment.loggers[name].FindLog(context) for name in ("commands", "dipoles", "operator",
                                                                         "estimated_state", "reference")}
    t = logs["commands"].sample_times()
    commands, dipoles = strengths(logs["commands"].data().T), strengths(logs["dipoles"].data().T)
    stopped = (t > 30.05 + 1e-9) & (t < 50.05 - 1e-9)
    assert np.all(commands[stopped] == 0.0) and commands[(t > 20) & (t < 30)].min() > 1.0
    assert np.all(dipoles[stopped & (t > 30.05 + scenario.rig.coil_period + 1e-9)] == 0.0)
    after = t > 52.0
    assert commands[after].min() > 1.0
    estimate, reference = logs["estimated_state"].data().T, logs["reference"].data().T
    error = np.hypot(*(estimate[:, :2] - reference[:, :2]).T)
    assert estimate[t == 100.0][0, 0] - x_object == pytest.approx(speed * 50.0, rel=0.15)  # on along the edge
    # An uninterrupted run over the same trajectory times (tau from 100 s on, at t = 110-170 s here): from
    # 60 s after the Resume, six time constants of the controller's slowest pole (its integral's, at
    # -controller.integral_bandwidth = -0.1 rad/s), which the raft's velocity jump at the Resume excites
    # (its integral_rate_band keeps the catching-up out of the integral, but the PD transient is in it).
    baseline = BuildExperiment(scenario)
    base_simulator = Simulator(baseline.diagram)
    base_simulator.AdvanceTo(tau + 120.0)
    base_context = base_simulator.get_context()
    base_t = baseline.loggers["reference"].FindLog(base_context).sample_times()
    base_error = np.hypot(*(baseline.loggers["estimated_state"].FindLog(base_context).data()[:2]
                            - baseline.loggers["reference"].FindLog(base_context).data()[:2]))
    same = base_t > tau + 60.0 - 1e-9
    late = t > 110.0 - 1e-9
    print(f"\nstop at 30.05 s, resume at 50.05 s: coasted {coasted * 1e3:.2f} mm; object to reference at the resume: "
          + ", ".join(f"{name} {gap * 1e3:.2f} mm" for name, gap in gaps.items())
          + f"; tracking error 110-170 s mean {error[late].mean() * 1e3:.3f} max {error[late].max() * 1e3:.3f} mm, "
          f"uninterrupted over the same trajectory mean {base_error[same].mean() * 1e3:.3f} "
          f"max {base_error[same].max() * 1e3:.3f} mm")
    assert error[late].mean() < 1.1 * base_error[same].mean() and error[late].max() < 1.1 * base_error[same].max()
    operator = logs["operator"].data().T
    assert operator[-1, OperatorState.index("stop_presses")] == 1
    assert operator[-1, OperatorState.index("resume_presses")] == 1
    assert operator[-1, OperatorState.index("last_press_time")] == pytest.approx(50.05)


def test_pause_holds_the_object_at_the_reference(page):
    scenario = load_scenario(SQUARE, "SquareCopper", "duration: 40.0")
    experiment = BuildExperiment(scenario, page.meshcat, operator=True)
    simulator = Simulator(experiment.diagram)
    simulator.AdvanceTo(20.01)
    page.buttons.press(PAUSE_BUTTON)
    simulator.AdvanceTo(scenario.duration)
    context = simulator.get_context()
    t = experiment.loggers["reference"].FindLog(context).sample_times()
    reference = experiment.loggers["reference"].FindLog(context).data().T
    estimate = experiment.loggers["estimated_state"].FindLog(context).data().T
    commands = strengths(experiment.loggers["commands"].FindLog(context).data().T)
    paused = t > 20.3
    np.testing.assert_array_equal(reference[paused], np.tile(reference[paused][0], (paused.sum(), 1)))
    assert commands[paused].max() > 0.0  # still controlled
    assert np.hypot(*(estimate[t > 35, :2] - reference[t > 35, :2]).T).max() < 1e-3


def test_emulated_rig_page_inhibits_the_simulated_coils(page):
    """``emulate --meshcat``: Stop coils holds the emulated rig's coils off while the rig process goes on
    commanding them (as an amplifier's inhibit would); Resume lets them follow again."""
    scenario = load_scenario(SQUARE, "SquareCopper", "duration: 10.0")
    lcm = DrakeLcm("memq://")
    builder = DiagramBuilder()
    station = builder.AddSystem(MakeHardwareStation(scenario, lcm))
    stack = builder.AddSystem(MakeControlStack(scenario))
    contract.ConnectControlStack(builder, station, stack)
    emulator = builder.AddSystem(MakeEmulator(scenario, lcm))
    added = AddEmulatorPage(builder, page.meshcat, scenario, emulator)
    diagram = builder.Build()
    assert PAUSE_BUTTON not in added.panel.buttons()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()

    def strongest(system, port):
        return coil_rows(system.GetOutputPort(port).Eval(system.GetMyContextFromRoot(context)))[:, 0].max()

    simulator.AdvanceTo(4.01)
    assert strongest(emulator, "truth.dipoles") > 1.0
    page.buttons.press(STOP_BUTTON)
    simulator.AdvanceTo(6.01)
    assert strongest(emulator, "truth.dipoles") == 0.0 and strongest(stack, contract.DIPOLE_COMMANDS) > 1.0
    page.buttons.press(RESUME_BUTTON)
    simulator.AdvanceTo(8.01)
    assert strongest(emulator, "truth.dipoles") > 1.0


def test_rig_and_emulate_commands_open_the_page(page, monkeypatch, tmp_path):
    """``drake-eddy rig --meshcat`` (alone on memq: no status, so every coil stays off) logs the operator
    channel in its run log and draws the tank and coils; ``emulate --meshcat`` has Stop and Resume."""
    monkeypatch.setattr(cli, "make_meshcat", lambda: page.meshcat)
    out = tmp_path / "rig"
    assert cli.main(["rig", "--lcm_url", "memq://", "--duration", "0.4", "--meshcat", "--out", str(out)]) == 0
    _, channels, _ = read_run_log(out / "run_log.jsonl")
    assert channels["operator"].shape[1] == OperatorState.size and np.all(channels["operator"][:, 0] == 0.0)
    assert {STOP_BUTTON, RESUME_BUTTON, PAUSE_BUTTON} <= set(page.meshcat.GetButtonNames())
    assert "rejected" in page.meshcat.GetSliderNames()  # the driver's report is on the rig's page
    assert page.meshcat.HasPath("/drake/rig/tank") and page.meshcat.HasPath("/drake_eddy/estimated_raft")
    page.meshcat.DeleteAddedControls()
    assert cli.main(["emulate", "--lcm_url", "memq://", "--duration", "0.3", "--meshcat"]) == 0
    assert set(page.meshcat.GetButtonNames()) == {STOP_BUTTON, RESUME_BUTTON}


def test_draw_rig_and_the_replay_legend(page):
    scenario = load_scenario(SQUARE, "SquareCopper")
    DrawRig(page.meshcat, scenario, prefix="drawn_rig")
    assert page.meshcat.HasPath("/drake/drawn_rig/tank")
    assert sum(page.meshcat.HasPath(f"/drake/drawn_rig/omnimagnet{s}") for s in ("", "_1", "_2", "_3")) == 4
    replay = with_legend(page.meshcat.StaticHtml())
    assert replay.count(f'id="{LEGEND_ID}"') == 1 and replay.rstrip().endswith("</html>")
    assert all(html.escape(line) in replay for line in RIG_VIEW_LEGEND)
    with pytest.raises(ValueError, match="body"):
        with_legend("<html></html>")


def test_replay_of_an_emulated_run_with_the_page(page, tmp_path):
    """The operator's presses are fed back: a run with a Stop and a Resume (re-timed to the object)
    replays to a difference of 0, at every command change and every sample."""
    from drake_eddy.replay import replay_run

    scenario = load_scenario(SQUARE, "SquareCopper", "duration: 5.0")
    log = tmp_path / "run_log.jsonl"
    experiment = BuildExperiment(scenario, page.meshcat, emulate=True, run_log=log, operator=True)
    simulator = Simulator(experiment.diagram)
    simulator.AdvanceTo(2.01)
    page.buttons.press(STOP_BUTTON)
    simulator.AdvanceTo(3.01)
    page.buttons.press(RESUME_BUTTON)
    simulator.AdvanceTo(scenario.duration)
    experiment.run_logger.close()
    replay = replay_run(log)
    assert not any("operator pressed" in sentence for sentence in replay.unreproduced)
    assert any("Stop coils at t = 2.050 s, Resume at t = 3.050 s" in line for line in replay.fed), replay.fed
    stopped = (replay.change_times > 2.05) & (replay.change_times < 3.05)
    assert np.all(replay.logged_changes[stopped][:, 0::5] == 0) and stopped.any()  # coils off while stopped
    assert np.any(replay.logged_changes[replay.change_times > 3.1][:, 0::5] > 0)  # and back after Resume
    assert replay.difference == 0.0 and replay.first_difference() is None


def test_replay_without_the_operator_records_names_the_presses(page, tmp_path):
    """A log whose operator clock was not recorded (written before it) replays up to the first press and
    says so."""
    import json

    from drake_eddy.replay import OPERATOR, replay_run

    scenario = load_scenario(SQUARE, "SquareCopper", "duration: 4.0")
    log = tmp_path / "run_log.jsonl"
    experiment = BuildExperiment(scenario, page.meshcat, emulate=True, run_log=log, operator=True)
    simulator = Simulator(experiment.diagram)
    simulator.AdvanceTo(2.01)
    page.buttons.press(STOP_BUTTON)
    simulator.AdvanceTo(scenario.duration)
    experiment.run_logger.close()
    lines = [json.loads(line) for line in log.read_text().splitlines()]
    lines[0]["header"]["changes"].pop(OPERATOR)
    log.write_text("".join(json.dumps(line) + "\n" for line in lines if line.get("changed") != OPERATOR))
    replay = replay_run(log)
    first = replay.first_difference()
    assert first is not None and first[0] >= 2.05 - 1e-9  # identical until the press was taken
    assert any("Stop coils at t = 2.050 s" in sentence for sentence in replay.unreproduced)
