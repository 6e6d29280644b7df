"""Run logs survive a crash, and a replay of a recorded run reproduces its commands: a run emulated in one
process, and a rig process and an emulator as two Diagrams with their own clocks whose messages a relay
delivers after random delays, out of order (issue 19)."""

import json

import numpy as np
import pytest
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_eddy import cli
from drake_eddy.control_stack import MakeControlStack
from drake_eddy.experiment import AddRunLogger, run_experiment
from drake_eddy.provenance import code_version
from drake_eddy.replay import COMMANDS, DETECTION, STATUS, replay_log, replay_run
from drake_eddy.scenario import load_scenario
from drake_eddy.signals import DetectionStamps, MarkerMeasurement, StatusStamps
from drake_eddy.stations import contract
from drake_eddy.stations.emulator import MakeEmulator
from drake_eddy.stations.hardware_station import COMMAND_CHANNEL, DETECTION_CHANNEL, STATUS_CHANNEL, MakeHardwareStation
from drake_eddy.systems.run_logger import SAMPLE_LEAD, load_run_log, read_run_log

SAMPLE_CHANNELS = {"measurement", "dipoles", "health", "commands", "estimated_state", "object_parameters",
                   "wrench_gains", "driver_report"}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("rig")
    scenario = load_scenario("diagrams/square.yaml", "SquareCopperAdaptive", "duration: 30.0")
    run_experiment(scenario, out, progress=False, emulate=True)
    return out / "run_log.jsonl"


def test_log_has_header_and_every_channel(recorded):
    header, channels, times = read_run_log(recorded)
    assert "controller:" in header["scenario"] and "adaptive:" in header["scenario"]  # the effective scenario
    assert set(channels) == SAMPLE_CHANNELS
    np.testing.assert_allclose(np.diff(times), 1 / 30, rtol=1e-6)
    assert times[-1] == pytest.approx(30.0, abs=1 / 30)
    assert np.any(channels["commands"] != 0) and np.all(channels["measurement"][60:, 0] == 1)
    log = load_run_log(recorded)
    assert header["changes"] == {DETECTION: ["measurement", "detection_stamps"],
                                 STATUS: ["dipoles", "health", "status_stamps"], COMMANDS: ["commands"]}
    assert 800 < len(log.changes[DETECTION].times) < 1000  # a detection every camera frame (30 s at 30 fps)


def test_a_crash_mid_write_loses_only_the_last_line(recorded, tmp_path):
    lines = recorded.read_text().splitlines()
    cut = tmp_path / "crashed.jsonl"
    cut.write_text("\n".join(lines[:400]) + "\n" + lines[400][: len(lines[400]) // 2])
    _, channels, times = read_run_log(cut)
    samples = [json.loads(line) for line in lines[1:400] if '"changed"' not in line]
    assert len(times) == len(samples) > 100  # every complete sample survives; the half line is dropped
    assert samples[-1]["t"] == times[-1]
    np.testing.assert_array_equal(channels["commands"], [s["commands"] for s in samples])


def test_replay_reproduces_the_commands(recorded, capsys):
    times, logged, replayed = replay_log(recorded)
    assert len(times) > 800 and np.count_nonzero(logged) > 0
    np.testing.assert_array_equal(replayed, logged)
    replay = replay_run(recorded)
    assert len(replay.change_times) > 100 and replay.difference == 0 and replay.unreproduced == []
    assert read_run_log(recorded)[0]["code"] == code_version()  # the log says which code wrote it
    assert cli.main(["replay", str(recorded)]) == 0
    assert "largest command difference 0 (0: the stack reproduces the run)" in capsys.readouterr().out


class Relay:
    """The network between two LCM buses: each message of ``channels`` (bus -> channels) is delivered on
    the other bus after a random delay (uniform 0-40 ms, one in twenty 50-150 ms), so messages arrive
    between the rig's polls and out of order."""

    def __init__(self, rng, rig_bus, emulator_bus):
        self.rng, self.queue, self.now, self.sent = rng, [], 0.0, 0
        self.delivered = {DETECTION_CHANNEL: [], STATUS_CHANNEL: [], COMMAND_CHANNEL: []}
        self.buses = (rig_bus, emulator_bus)
        for channel in (STATUS_CHANNEL, DETECTION_CHANNEL):
            emulator_bus.Subscribe(channel, lambda data, channel=channel: self._send(rig_bus, channel, data))
        rig_bus.Subscribe(COMMAND_CHANNEL, lambda data: self._send(emulator_bus, COMMAND_CHANNEL, data))

    def _send(self, bus, channel, data):
        delay = self.rng.uniform(0.0, 0.04) if self.rng.random() > 0.05 else self.rng.uniform(0.05, 0.15)
        self.queue.append((self.now + delay, self.sent, bus, channel, data))
        self.sent += 1

    def deliver(self, wall):
        self.now = wall
        for bus in self.buses:
            bus.HandleSubscriptions(0)
        due = sorted(q for q in self.queue if q[0] <= wall)
        self.queue = [q for q in self.queue if q[0] > wall]
        for _, k, bus, channel, data in due:
            bus.Publish(channel, data)
            self.delivered[channel].append(k)


EMULATOR_T0, EMULATOR_RATE = 1000.0, 0.97  # the emulator's clock: 1000 s ahead, 3% slow
DELAYED_S = 25.0  # long enough for the adaptive estimator to have stepped (its window fills at about 20 s)


@pytest.fixture(scope="module")
def delayed(tmp_path_factory):
    """DELAYED_S of SquareCopperAdaptive: the rig process (hardware station, control stack, run log) and the
    emulator as two Diagrams with two Simulators on their own clocks, advanced alternately in steps of
    1-17 ms (random), their messages delivered by a Relay. Returns (run log path, relay)."""
    scenario = load_scenario("diagrams/square.yaml", "SquareCopperAdaptive")
    rng = np.random.default_rng(19)
    rig_bus, emulator_bus = DrakeLcm("memq://"), DrakeLcm("memq://")
    relay = Relay(rng, rig_bus, emulator_bus)
    builder = DiagramBuilder()
    station = builder.AddSystem(MakeHardwareStation(scenario, rig_bus))
    stack = builder.AddSystem(MakeControlStack(scenario))
    contract.ConnectControlStack(builder, station, stack)
    path = tmp_path_factory.mktemp("delayed") / "run_log.jsonl"
    logger = AddRunLogger(builder, scenario, path, station, stack)
    rig = Simulator(builder.Build())
    emulator = Simulator(MakeEmulator(scenario, emulator_bus))
    emulator.get_mutable_context().SetTime(EMULATOR_T0)
    wall = 0.0
    while wall < DELAYED_S:
        wall = min(wall + rng.uniform(0.001, 0.017), DELAYED_S)
        emulator.AdvanceTo(EMULATOR_T0 + EMULATOR_RATE * wall)
        relay.deliver(wall)
        rig.AdvanceTo(wall)  # the rig's clock is the wall clock
    logger.close()
    return path, relay


def test_messages_delayed_and_reordered_replay_exactly(delayed, tmp_path):
    path, relay = delayed
    detections = np.array(relay.delivered[DETECTION_CHANNEL])
    assert np.count_nonzero(np.diff(detections) < 0) > 10  # delivered out of order
    replay = replay_run(path)
    # 30 fps samples and 5 Hz commands
    assert len(replay.times) == round(30 * DELAYED_S) and len(replay.change_times) == round(5 * DELAYED_S)
    assert np.count_nonzero(replay.logged_changes) > 0 and replay.horizon > DELAYED_S - 0.01
    assert replay.difference == 0 and replay.first_difference() is None and replay.unreproduced == []
    np.testing.assert_array_equal(replay.replayed_changes, replay.logged_changes)
    # The same log without its change records: the samples at the camera rate miss what the adaptive
    # estimator read between them (the dipoles, every coil period), and the replay drifts (issue 19).
    samples = tmp_path / "samples_only.jsonl"
    samples.write_text("".join(line for line in path.open() if '"changed"' not in line))
    before = replay_run(samples)
    print(f"\ndelayed and reordered: {len(replay.times)} samples and {len(replay.change_times)} command changes, "
          f"largest difference {replay.difference:g}; from the samples alone {before.difference:.3g} "
          f"(first at t = {before.first_difference()[0]:.3f} s)")
    assert before.difference > 0 and "no change records" in before.unreproduced[0]


def test_the_log_holds_each_input_with_its_stamps_from_the_poll_that_took_it(delayed):
    log = load_run_log(delayed[0])
    detection, status = log.changes[DETECTION], log.changes[STATUS]
    stamps = DetectionStamps.get_fields()
    new = np.flatnonzero(np.isfinite(detection.values["detection_stamps"][:, stamps.index("received_s")]))
    received = detection.values["detection_stamps"][new, stamps.index("received_s")]
    np.testing.assert_array_equal(received, detection.times[new])  # recorded at the poll that took it
    publication = detection.values["detection_stamps"][new, stamps.index("utime_s")]
    np.testing.assert_allclose(publication, EMULATOR_T0 + EMULATOR_RATE * received, atol=0.2)  # camera clock
    measurement = detection.values["measurement"][new]
    valid = measurement[:, MarkerMeasurement.get_fields().index("valid")] == 1
    latency = received - measurement[:, MarkerMeasurement.get_fields().index("t_capture")]
    # In the rig clock, never after its receipt, and at most the longest delay (0.15 s), a frame between
    # capture and publication, the emulator's 3% drift over the stamp tracker's 1 s window, a
    # co-simulation step and a poll period later.
    bound = 0.15 + 1 / 30 + 0.03 + 0.017 + 0.005
    assert valid.mean() > 0.9 and np.all(latency[valid] >= 0) and np.all(latency[valid] < bound)
    fields = StatusStamps.get_fields()
    status_stamps = status.values["status_stamps"]
    fresh = np.flatnonzero(np.diff(status_stamps[:, fields.index("received_s")]) > 0) + 1
    assert len(fresh) > 15 * DELAYED_S  # a status every 50 ms, less the start-up
    np.testing.assert_array_equal(status_stamps[fresh, fields.index("received_s")], status.times[fresh])
    assert np.all(status_stamps[fresh, fields.index("utime_s")] > EMULATOR_T0)  # the driver's (emulator's) clock


def test_a_log_cut_mid_line_replays_up_to_its_last_complete_line(delayed, tmp_path, capsys):
    lines = delayed[0].read_text().splitlines()
    k = int(0.6 * len(lines))
    cut = tmp_path / "crashed.jsonl"
    cut.write_text("\n".join(lines[:k]) + "\n" + lines[k][: len(lines[k]) // 2])
    records = [json.loads(line) for line in lines[1:k]]
    horizon = max(r["t"] if "changed" in r else r["t"] - SAMPLE_LEAD for r in records)
    replay = replay_run(cut)
    assert 0.5 * DELAYED_S < replay.horizon == horizon < 0.65 * DELAYED_S
    assert len(replay.change_times) == sum(r.get("changed") == COMMANDS and r["t"] < horizon for r in records)
    assert len(replay.times) == sum("changed" not in r for r in records)
    assert replay.difference == 0 and np.count_nonzero(replay.logged_changes) > 0
    assert len(replay.unreproduced) == 1 and f"line {k + 1} of the log is cut off" in replay.unreproduced[0]
    assert cli.main(["replay", str(cut)]) == 0
    out = capsys.readouterr().out
    assert "largest command difference 0 (0: the stack reproduces the run)" in out
    assert f"not reproduced: line {k + 1} of the log is cut off" in out and f"up to t = {horizon:.3f} s" in out


def test_an_input_changed_in_the_log_is_reported_where_it_first_changes_the_commands(delayed, tmp_path, capsys):
    """One detection moved by 0.1 mm (half the sensor's noise, so the smoother fuses it) at about 12 s."""
    lines = delayed[0].read_text().splitlines()
    k = next(i for i, line in enumerate(lines) if '"changed": "detection"' in line and json.loads(line)["t"] > 12.0)
    record = json.loads(lines[k])
    record["measurement"][MarkerMeasurement.get_fields().index("x")] += 1e-4
    lines[k] = json.dumps(record)
    changed = tmp_path / "changed.jsonl"
    changed.write_text("\n".join(lines) + "\n")
    replay = replay_run(changed)
    t, index, logged, replayed = replay.first_difference()
    # Read by the next smoother update (within a frame, 1/30 s), used by the next allocator update
    # (within a control period, 0.2 s), seen at the next step or sample.
    assert record["t"] < t < record["t"] + 1 / 30 + 0.2 + 1 / 30 and logged != replayed
    assert cli.main(["replay", str(changed)]) == 1
    out = capsys.readouterr().out
    assert f"first difference at t = {t:.6f} s: coil {index // 5} " in out


def test_the_rig_summary_reports_the_logged_wrench_gains(recorded):
    """The rig's summary (cli's summary.json of a rig run) reads the controller's wrench gains from the run
    log: 30 s is too short for an estimate, so they are the model's 1, 1 throughout."""
    from drake_eddy.analysis import rig_run_summary
    header, channels, times = read_run_log(recorded)
    np.testing.assert_array_equal(channels["wrench_gains"], 1.0)
    scenario = load_scenario("diagrams/square.yaml", "SquareCopperAdaptive", "duration: 30.0")
    summary = rig_run_summary(scenario, channels, times)
    assert summary["wrench_gain"] == {"torque_final": 1.0, "torque_first_estimate_s": None, "force_final": 1.0,
                                      "force_first_estimate_s": None}
    del channels["wrench_gains"]  # a log from before the estimate
    assert "wrench_gain" not in rig_run_summary(scenario, channels, times)
