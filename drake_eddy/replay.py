"""``drake-eddy replay LOG``: the control stack run on what it read in a run, its commands compared.

The stack of the log's own scenario is connected (stations.contract.ConnectControlStack) to a replay
station: a Diagram with the station contract's ports whose outputs play back what the run's stack read
from its station, and whose command input is logged.

A run log of experiment.AddRunLogger holds, besides its samples at the camera rate, a change record of
each input of the stack at every step at which it changed (systems.run_logger.RunLogger): the
``DETECTION`` stream (the marker measurement the pose smoother reads), the ``STATUS`` stream (the
realised dipoles and the coils' health the adaptive estimator and the allocator read) and the
``COMMANDS`` stream (the stack's commands) and, with the operator's page, the ``OPERATOR`` stream (the
panel's clock, signals.OperatorClock, from which its stop and reference clock follow;
systems.operator_replay_source). Played back from the time each was recorded
(systems.change_replay_source), every consumer's discrete update reads what it read in the run, at the
time it read it, however the network delivered the messages between the updates; a deterministic stack
then reproduces the commands bit for bit. The comparison covers every command change of the run and
every sample, up to the log's horizon (the last complete record: a log cut off by a crash replays up to
its last complete line). Logs written before the change records replay their samples
(systems.log_replay_source), which reproduce a run emulated in one process only.
"""

import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_eddy.control_stack import OPERATOR_REFERENCE_CLOCK, OPERATOR_STOP, MakeControlStack
from drake_eddy.provenance import describe_code_change
from drake_eddy.scenario import load_scenario
from drake_eddy.signals import COMMAND_SIZE, OPERATOR_PRESS, CoilRow, OperatorState, make_health
from drake_eddy.stations import contract
from drake_eddy.systems.change_replay_source import ChangeReplaySource
from drake_eddy.systems.log_replay_source import LogReplaySource
from drake_eddy.systems.operator_replay_source import OperatorReplaySource
from drake_eddy.systems.run_logger import RunLogger, load_run_log, read_run_log

DETECTION, STATUS, COMMANDS, OPERATOR = "detection", "status", "commands", "operator"
"""The run log's change streams that a replay reads (experiment.AddRunLogger writes them)."""


def _healthy(num_coils, count):
    return np.tile(make_health(np.ones(num_coils), np.ones(num_coils), np.full(num_coils, 25.0)), (count, 1))


def MakeReplayStation(times, channels, period, commands_path):
    """A Diagram exporting the contract's ``marker.measurement`` and ``coils.dipoles`` outputs (the
    logged ``channels`` replayed at ``times``, every ``period`` s) and its ``coils.dipole_commands``
    input, which a RunLogger writes to ``commands_path``. Returns (diagram, logger). (Logs without
    change records; see MakeChangeReplayStation.)"""
    builder = DiagramBuilder()
    measurement = builder.AddNamedSystem("measurement", LogReplaySource(times, channels["measurement"], period))
    builder.ExportOutput(measurement.get_output_port(), contract.MARKER_MEASUREMENT)
    dipoles = builder.AddNamedSystem("dipoles", LogReplaySource(times, channels["dipoles"], period))
    builder.ExportOutput(dipoles.get_output_port(), contract.DIPOLES)
    num_coils = channels["commands"].shape[1] // COMMAND_SIZE
    health = channels.get("health")  # logs written before coil health: every coil healthy
    if health is None:
        health = _healthy(num_coils, len(times))
    health = builder.AddNamedSystem("health", LogReplaySource(times, health, period))
    builder.ExportOutput(health.get_output_port(), contract.COIL_HEALTH)
    logger = builder.AddNamedSystem("replay_logger", RunLogger(
        commands_path, {"commands": channels["commands"].shape[1]}, period))
    builder.ExportInput(logger.get_input_port(), contract.DIPOLE_COMMANDS)
    station = builder.Build()
    station.set_name("replay_station")
    return station, logger


def MakeChangeReplayStation(changes, num_coils, period, commands_path):
    """A Diagram exporting the contract's ``marker.measurement``, ``coils.dipoles`` and ``coils.health``
    outputs, played back from the run log's change streams ``changes`` ({stream: run_logger.ChangeStream}:
    DETECTION's ``measurement``, STATUS's ``dipoles`` and ``health``; a missing stream plays invalid
    measurements, coils off, or every coil healthy), and its ``coils.dipole_commands`` input, sampled
    every ``period`` s by a RunLogger writing to ``commands_path``. Returns (diagram, logger)."""
    builder = DiagramBuilder()
    n = COMMAND_SIZE * num_coils
    defaults = {"measurement": np.zeros((1, 9)), "dipoles": np.zeros((1, n)), "health": _healthy(num_coils, 1)}
    for stream, name, port in ((DETECTION, "measurement", contract.MARKER_MEASUREMENT),
                               (STATUS, "dipoles", contract.DIPOLES), (STATUS, "health", contract.COIL_HEALTH)):
        records = changes.get(stream)
        if records is not None and name in records.values:
            source = ChangeReplaySource(records.times, records.values[name])
        else:
            source = ChangeReplaySource([0.0], defaults[name])
        builder.ExportOutput(builder.AddNamedSystem(name, source).get_output_port(), port)
    logger = builder.AddNamedSystem("replay_logger", RunLogger(commands_path, {"commands": n}, period))
    builder.ExportInput(logger.get_input_port(), contract.DIPOLE_COMMANDS)
    station = builder.Build()
    station.set_name("replay_station")
    return station, logger


@dataclass
class Replay:
    """What ``replay_run`` compared. The run log's samples: ``times`` (T,) [s], the ``logged`` and the
    ``replayed`` commands (T, 5N). The run's command changes: ``change_times`` (K,) [s] (the steps at
    which the run's commands were seen to change), ``logged_changes`` and ``replayed_changes`` (K, 5N),
    the replayed stack's commands at the same times. ``horizon`` [s]: the replay ran up to it (the
    log's last complete record). ``fed``: what the stack was fed, and ``unreproduced``: what the replay
    could not reproduce (sentences)."""
    times: np.ndarray
    logged: np.ndarray
    replayed: np.ndarray
    change_times: np.ndarray
    logged_changes: np.ndarray
    replayed_changes: np.ndarray
    horizon: float
    fed: list = field(default_factory=list)
    unreproduced: list = field(default_factory=list)

    @property
    def difference(self):
        """The largest absolute command difference over the samples and the changes (0: identical)."""
        return max([float(np.abs(a - b).max()) for a, b in ((self.logged, self.replayed),
                                                            (self.logged_changes, self.replayed_changes)) if a.size]
                   or [0.0])

    def first_difference(self):
        """(t [s], index into the 5N commands, logged value, replayed value) of the earliest command that
        differs, over the samples and the changes; None if none does."""
        first = None
        for t, a, b in ((self.times, self.logged, self.replayed),
                        (self.change_times, self.logged_changes, self.replayed_changes)):
            rows = np.flatnonzero(np.any(a != b, axis=1))
            if len(rows) and (first is None or t[rows[0]] < first[0]):
                k = rows[0]
                j = int(np.flatnonzero(a[k] != b[k])[0])
                first = (float(t[k]), j, float(a[k, j]), float(b[k, j]))
        return first


def describe_command(index):
    """'coil c <field>' for an index into a (5N,) command vector (signals.CoilRow)."""
    return f"coil {index // COMMAND_SIZE} {CoilRow.get_fields()[index % COMMAND_SIZE]}"


def _replay_scenario(header):
    scenario = load_scenario(scenario_text=header["scenario"])
    camera = scenario.sensor.kind != "ideal"
    if camera:  # a camera run logged the estimator's measurements: feed those
        scenario.sensor.rate_hz = scenario.sensor.camera.fps
        scenario.sensor.kind = "ideal"
    return scenario, camera


def operator_presses(channels):
    """'Stop coils at t = ... s, ...' for the first sample after each press in a run log's ``operator``
    channel (signals.OperatorState; the operator's page), or "" (no channel, or no press)."""
    operator = channels.get("operator")
    if operator is None or not len(operator):
        return ""
    names = {OPERATOR_PRESS[kind]: label for kind, label in (("stop", "Stop coils"), ("resume", "Resume"),
                                                             ("pause", "Pause reference"))}
    times = operator[:, OperatorState.index("last_press_time")]
    changed = np.flatnonzero(np.isfinite(times) & (np.r_[np.nan, times[:-1]] != times))
    return ", ".join(f"{names.get(operator[k, OperatorState.index('last_press')], 'a button')} at t = {times[k]:.3f} s"
                     for k in changed)


def replay_run(path, graphviz=None):
    """The Replay of the RunLogger file ``path`` (experiment.AddRunLogger's layout). ``graphviz``: a
    path to write the replay diagram's Graphviz to. Raises ValueError for a log without samples."""
    log = load_run_log(path)
    if not len(log.times):
        raise ValueError("the log has no samples")
    scenario, camera = _replay_scenario(log.header)
    period = 1.0 / scenario.sensor.rate_hz
    num_coils = len(scenario.rig.coils)
    unreproduced = []
    code_change = describe_code_change(log.header.get("code"))
    if code_change:
        unreproduced.append(code_change)
    if log.cut:
        after = f", and the {log.dropped} lines after it were not read" if log.dropped else ""
        unreproduced.append(f"line {log.lines + 1} of the log is cut off (a crash mid-write?){after}: replayed "
                            f"up to t = {log.horizon:.3f} s, its last complete record")
    if camera:
        unreproduced.append("the camera images are not in the log: the ArucoEstimator is not rerun, the pose "
                            "smoother is fed the detections it read")
    presses = operator_presses(log.channels)
    operator = log.changes.get(OPERATOR)
    if presses and operator is None:
        unreproduced.append(f"the operator pressed {presses}: the replay does not feed the operator's buttons "
                            "(the operator channel) back, so it reproduces the run only up to the first press")
    with_changes = COMMANDS in log.changes and DETECTION in log.changes
    if not with_changes:
        unreproduced.append("the log has no change records (written before them): the inputs are replayed from the "
                            "samples at the camera rate, so what the stack read between samples (e.g. the dipoles "
                            "the adaptive estimator reads every coil period) is not known")
    elif STATUS not in log.changes:
        unreproduced.append("the log has no coil status records: coils replayed off and healthy")
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "replay.jsonl"
        builder = DiagramBuilder()
        if with_changes:
            station, logger = MakeChangeReplayStation(log.changes, num_coils, period, out)
        else:
            if "health" not in log.channels:
                unreproduced.append("the log has no coil health: every coil replayed healthy")
            station, logger = MakeReplayStation(log.times, log.channels, period, out)
        station = builder.AddSystem(station)
        stack = builder.AddSystem(MakeControlStack(scenario))
        contract.ConnectControlStack(builder, station, stack)
        if operator is not None and with_changes:
            panel = builder.AddNamedSystem("operator_replay", OperatorReplaySource(operator.times,
                                                                                    operator.values["operator_clock"]))
            builder.Connect(panel.GetOutputPort("stop"), stack.GetInputPort(OPERATOR_STOP))
            builder.Connect(panel.GetOutputPort("reference_clock"), stack.GetInputPort(OPERATOR_REFERENCE_CLOCK))
        diagram = builder.Build()
        if graphviz:
            Path(graphviz).write_text(diagram.GetGraphvizString(max_depth=2))
        simulator = Simulator(diagram)
        context = simulator.get_mutable_context()
        n = COMMAND_SIZE * num_coils
        change_times, logged_changes, replayed_changes = np.zeros(0), np.zeros((0, n)), np.zeros((0, n))
        fed = []
        if with_changes:
            horizon = log.horizon
            starts = [s.times[0] for s in log.changes.values() if len(s.times)]
            context.SetTime(min(starts))  # the run's first step (a rig process's clock starts at 0)
            simulator.Initialize()
            commands = log.changes[COMMANDS]
            keep = commands.times < horizon  # the records of the horizon's own step may be incomplete
            change_times, logged_changes = commands.times[keep], commands.values["commands"][keep]
            port = stack.GetOutputPort(contract.DIPOLE_COMMANDS)
            stack_context = stack.GetMyContextFromRoot(context)
            replayed_changes = np.zeros_like(logged_changes)
            for k, t in enumerate(change_times):
                if t > context.get_time():  # AdvanceTo(now) would take the updates of now
                    simulator.AdvanceTo(t)
                replayed_changes[k] = port.Eval(stack_context)  # before the updates at t: what the run saw
            fed = [f"{len(log.changes[DETECTION].times)} marker detection records"]
            if STATUS in log.changes:
                fed.append(f"{len(log.changes[STATUS].times)} coil status records")
            if operator is not None:
                fed.append(f"{len(operator.times)} operator records ({presses or 'no press'})")
        else:
            horizon = log.times[-1]
        if horizon > context.get_time():
            simulator.AdvanceTo(horizon)
        logger.close()
        _, replayed, replay_times = read_run_log(out)
    count = min(len(replay_times), len(log.times))  # every sample of the log is within its horizon
    return Replay(log.times[:count], log.channels["commands"][:count], replayed["commands"][:count],
                  change_times, logged_changes, replayed_changes, float(horizon), fed, unreproduced)


def replay_log(path, graphviz=None):
    """(times (T,), logged commands (T, 5N), replayed commands (T, 5N)) of the samples of the RunLogger
    file ``path`` (``replay_run`` has the comparison at every command change too)."""
    replay = replay_run(path, graphviz)
    return replay.times, replay.logged, replay.replayed
