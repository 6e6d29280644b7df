"""``drake-eddy replay LOG``: the control stack run on a run log's measurements.

The stack of the log's own scenario sees the logged marker measurements and realised dipoles, with the
timing the run saw them (systems.log_replay_source), and its commands are compared with the logged
ones: a deterministic stack reproduces them.
"""

import tempfile
from pathlib import Path

from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_eddy.control_stack import MakeControlStack
from drake_eddy.scenario import load_scenario
from drake_eddy.stations import contract
from drake_eddy.systems.log_replay_source import LogReplaySource
from drake_eddy.systems.run_logger import RunLogger, read_run_log


def replay_log(path):
    """(times (T,), logged commands (T, 5N), replayed commands (T, 5N)) for the RunLogger file ``path``."""
    header, channels, times = read_run_log(path)
    scenario = load_scenario(scenario_text=header["scenario"])
    if scenario.sensor.kind != "ideal":  # a camera run logged the estimator's measurements: feed those
        scenario.sensor.rate_hz = scenario.sensor.camera.fps
        scenario.sensor.kind = "ideal"
    period = 1.0 / scenario.sensor.rate_hz
    builder = DiagramBuilder()
    stack = builder.AddSystem(MakeControlStack(scenario))
    measurement = builder.AddNamedSystem("measurement", LogReplaySource(times, channels["measurement"], period))
    builder.Connect(measurement.get_output_port(), stack.GetInputPort(contract.MARKER_MEASUREMENT))
    if stack.HasInputPort(contract.DIPOLES):
        dipoles = builder.AddNamedSystem("dipoles", LogReplaySource(times, channels["dipoles"], period))
        builder.Connect(dipoles.get_output_port(), stack.GetInputPort(contract.DIPOLES))
    n = channels["commands"].shape[1]
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "replay.jsonl"
        logger = builder.AddNamedSystem("replay_logger", RunLogger(out, {"commands": n}, period))
        builder.Connect(stack.GetOutputPort(contract.DIPOLE_COMMANDS), logger.get_input_port())
        simulator = Simulator(builder.Build())
        simulator.AdvanceTo(times[-1])
        logger.close()
        _, replayed, replay_times = read_run_log(out)
    count = min(len(replay_times), len(times))
    return times[:count], channels["commands"][:count], replayed["commands"][:count]
