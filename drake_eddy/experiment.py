"""Builds and runs a scenario end to end and writes its run folder.

``BuildExperiment(scenario)`` builds the station and what drives its coils (the control stack in
closed loop, or the scenario's open-loop commands) and returns what it built (an ``Experiment``);
``run_experiment(scenario, out_dir)`` simulates ``scenario.duration`` seconds with a progress bar on
stderr and writes into ``out_dir``: ``scenario.yaml`` (the effective scenario), ``summary.json``
(drake_eddy.analysis), ``path.png``, ``timeseries.png`` (drake_eddy.plots), ``log.npz`` (the logged
signals), ``diagram.dot`` (the Diagram's Graphviz) and, when a Meshcat is given, ``replay.html`` (a
standalone Meshcat recording).
"""

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput
from tqdm import tqdm

from drake_eddy.analysis import (  # noqa: F401 (re-exported: the run folder's analysis, as before)
    estimate_summary,
    object_track,
    summarize,
    tracking_errors,
    true_radius,
    yaw_of_quaternions,
)
from drake_eddy.control_stack import MakeControlStack
from drake_eddy.meshcat_view import OPERATOR_LEGEND, SetSceneView, scene_legend, with_legend
from drake_eddy.operator_page import AddOperatorPage
from drake_eddy.physics.bodies import PAPER_OBJECTS, solid_sphere
from drake_eddy.plots import plot_run
from drake_eddy.provenance import code_version
from drake_eddy.replay import COMMANDS, DETECTION, OPERATOR, STATUS
from drake_eddy.rig import coil_positions, object_height
from drake_eddy.scenario import ScenarioError, dump_scenario
from drake_eddy.signals import (
    COMMAND_SIZE,
    HEALTH_SIZE,
    MEASUREMENT_SIZE,
    PARAMETERS_SIZE,
    DetectionStamps,
    DriverReport,
    OperatorClock,
    OperatorState,
    StatusStamps,
)
from drake_eddy.stations import contract
from drake_eddy.stations.sim_station import MakeSimStation, set_initial_velocity
from drake_eddy.systems.run_logger import RunLogger


def open_loop_commands(scenario, rows=None):
    """The (5N,) command vector of ``scenario.open_loop`` (or of the given ``rows``); coils without a row
    are off."""
    commands = np.zeros((len(scenario.rig.coils), COMMAND_SIZE))
    for i, row in enumerate(scenario.open_loop.commands if rows is None else rows):
        commands[i] = row
    return commands.reshape(-1)


def AddOpenLoopSource(builder, scenario):
    """The open-loop commands' source, named "open_loop": a ConstantVectorSource of ``open_loop.commands``,
    or with a ``schedule`` a TrajectorySource of the commands held piecewise constant (each step's
    commands from its start on; before the first, ``commands``). Its output port is "y0"."""
    from pydrake.systems.primitives import TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    schedule = scenario.open_loop.schedule
    if not schedule:
        return builder.AddNamedSystem("open_loop", ConstantVectorSource(open_loop_commands(scenario)))
    times = [0.0] + [step.start for step in schedule if step.start > 0]
    values = [open_loop_commands(scenario)] if schedule[0].start > 0 else []
    values += [open_loop_commands(scenario, step.commands) for step in schedule]
    end = max(times[-1], scenario.duration) + 1.0
    trajectory = PiecewisePolynomial.ZeroOrderHold(times + [end], np.column_stack(values + [values[-1]]))
    return builder.AddNamedSystem("open_loop", TrajectorySource(trajectory))


def log_period(scenario):
    return min(0.1, scenario.duration / 200.0)


STACK_LOGS = ("estimated_state", "staleness", "reference", "desired_wrench", "allocation_info",
              "object_parameters")


def AddRunLogger(builder, scenario, path, station, stack, operator=None):
    """Adds a RunLogger of the rig's channels at the sensor rate: marker measurement (the station's, or
    with a camera the stack's ArucoEstimator's), realised dipoles, coil health, commands, estimated
    state, object parameters, the controller's wrench gains (the planar stack) and, on the rig, the
    driver's report (signals.DriverReport); and, on
    change (the records replay.replay_run feeds back), what the control stack reads from the station
    and what it sends: replay.DETECTION, the marker measurement the pose smoother reads (with a camera,
    the stack's ArucoEstimator's) and on the rig its detection's stamps (``detection_stamps``,
    signals.DetectionStamps); replay.STATUS, the realised ``dipoles`` and the coils' ``health`` the
    adaptive estimator and the allocator read, and on the rig the status's stamps (``status_stamps``,
    signals.StatusStamps); replay.COMMANDS, the stack's dipole ``commands``. With ``operator`` (an
    OperatorPage's port, an OperatorPanel's ``operator`` output), the operator's presses and clock are
    sampled too (``operator``, signals.OperatorState) and the panel's ``clock`` (signals.OperatorClock)
    recorded on change as replay.OPERATOR (``operator_clock``), which a replay feeds back. Returns it."""
    n = COMMAND_SIZE * len(scenario.rig.coils)
    camera = scenario.sensor.kind != "ideal"
    rate = scenario.sensor.camera.fps if camera else scenario.sensor.rate_hz
    state_size = stack.GetOutputPort("estimated_state").size()
    health_size = HEALTH_SIZE * len(scenario.rig.coils)
    channels = {"measurement": MEASUREMENT_SIZE, "dipoles": n, "health": health_size,
                "commands": n, "estimated_state": state_size, "object_parameters": PARAMETERS_SIZE}
    if stack.HasOutputPort("wrench_gains"):  # the planar stack's wrench-gain estimate
        channels["wrench_gains"] = stack.GetOutputPort("wrench_gains").size()
    report = "rig.driver_report" if station.HasOutputPort("rig.driver_report") else None
    if report:
        channels["driver_report"] = DriverReport.size
    if operator is not None:
        channels["operator"] = OperatorState.size
    changes = {DETECTION: {"measurement": MEASUREMENT_SIZE}, STATUS: {"dipoles": n, "health": health_size},
               COMMANDS: {"commands": n}}
    stamps = {DETECTION: ("rig.detection_stamps", "detection_stamps", DetectionStamps.size),
              STATUS: ("rig.status_stamps", "status_stamps", StatusStamps.size)}
    stamps = {stream: spec for stream, spec in stamps.items() if station.HasOutputPort(spec[0])}
    if operator is not None:
        changes[OPERATOR] = {"operator_clock": OperatorClock.size}
    for stream, (_, name, size) in stamps.items():
        changes[stream][name] = size
    logger = builder.AddNamedSystem("run_logger", RunLogger(path, channels, 1.0 / rate, changes=changes,
                                                            header={"scenario": dump_scenario(scenario),
                                                                    "code": code_version()}))
    builder.Connect(station.GetOutputPort(contract.COIL_HEALTH), logger.GetInputPort("health"))
    if report:
        builder.Connect(station.GetOutputPort(report), logger.GetInputPort("driver_report"))
    for port, name, _ in stamps.values():
        builder.Connect(station.GetOutputPort(port), logger.GetInputPort(name))
    source = stack.GetOutputPort("measurement") if camera else station.GetOutputPort(contract.MARKER_MEASUREMENT)
    builder.Connect(source, logger.GetInputPort("measurement"))
    builder.Connect(station.GetOutputPort(contract.DIPOLES), logger.GetInputPort("dipoles"))
    builder.Connect(stack.GetOutputPort(contract.DIPOLE_COMMANDS), logger.GetInputPort("commands"))
    builder.Connect(stack.GetOutputPort("estimated_state"), logger.GetInputPort("estimated_state"))
    builder.Connect(stack.GetOutputPort("object_parameters"), logger.GetInputPort("object_parameters"))
    if "wrench_gains" in channels:
        builder.Connect(stack.GetOutputPort("wrench_gains"), logger.GetInputPort("wrench_gains"))
    if operator is not None:
        builder.Connect(operator, logger.GetInputPort("operator"))
        builder.Connect(operator.get_system().GetOutputPort("clock"), logger.GetInputPort("operator_clock"))
    return logger


def AddEstimateOverlay(builder, meshcat, scenario, station, stack):
    """Meshcat for a rig run: the estimated raft (EstimatedRaftOverlay) and, from the realised dipoles,
    the coil arrows and the estimated path (CoilOverlay)."""
    from drake_eddy.systems.coil_overlay import CoilOverlay
    from drake_eddy.systems.estimated_raft_overlay import EstimatedRaftOverlay

    raft = builder.AddNamedSystem("estimated_raft", EstimatedRaftOverlay(meshcat, object_height(scenario.object.shape)))
    builder.Connect(stack.GetOutputPort("estimated_state"), raft.get_input_port())
    overlay = builder.AddNamedSystem("coil_overlay", CoilOverlay(meshcat, coil_positions(scenario.rig),
                                                                 scenario.rig.m_max, body_index=1))
    builder.Connect(station.GetOutputPort(contract.DIPOLES), overlay.GetInputPort("dipoles"))
    builder.Connect(raft.get_output_port(), overlay.GetInputPort("body_poses"))
    return raft


def AddSpatialOverlay(builder, meshcat, scenario, stack):
    """Meshcat for the 6-DOF stack (free variant): the reference pose's ghost and the angular-velocity
    arrow (systems.spatial_overlay.SpatialOverlay), from the stack's reference and estimate."""
    from drake_eddy.stations.sim_station import meshcat_period
    from drake_eddy.systems.spatial_overlay import SpatialOverlay

    size = 0.5 * float(np.max(PAPER_OBJECTS[scenario.object.shape].bounding_box()))
    overlay = builder.AddNamedSystem("spatial_overlay", SpatialOverlay(
        meshcat, ghost_radius=size, publish_period=meshcat_period(scenario)))
    builder.Connect(stack.GetOutputPort("reference"), overlay.GetInputPort("reference"))
    builder.Connect(stack.GetOutputPort("estimated_state"), overlay.GetInputPort("estimated_state"))
    return overlay


@dataclass
class Experiment:
    """What ``BuildExperiment`` built: the ``diagram`` (named "experiment"), the contract ``station`` (sim
    or hardware), the ``sim_station`` (stations.sim_station.SimStation: the simulated rig, inside the
    emulator when emulating), the control ``stack`` (None in open loop), the VectorLogSinks by name
    (``loggers``), the rig's ``run_logger`` (None unless asked for) and the ``operator_page``
    (operator_page.OperatorPage, None unless asked for)."""
    diagram: object
    station: object
    sim_station: object
    stack: object = None
    loggers: dict = field(default_factory=dict)
    run_logger: object = None
    operator_page: object = None


def BuildExperiment(scenario, meshcat=None, emulate=False, run_log=None, operator=False):
    """The Experiment for ``scenario``: the station driven by the scenario's control stack (closed loop,
    wired by contract.ConnectControlStack) or by its open-loop commands, with VectorLogSinks named
    ``marker_pose`` (truth), ``dipoles`` (realised), ``commands`` (commanded), ``health`` (the coils'),
    ``wrench`` (truth), ``measurement`` and, in closed loop, the stack's STACK_LOGS.

    ``emulate``: instead of the sim station, the hardware station talking over in-process LCM
    (memq://) to the emulated rig (stations.emulator), the truth logs coming from the emulator.
    ``run_log``: a path for the run's RunLogger (closed loop with the ideal sensor layout).
    ``operator``: with ``meshcat``, in closed loop, the operator's page (operator_page.AddOperatorPage:
    Stop coils, Resume, Pause reference and the live status), its presses logged as ``operator``."""
    builder = DiagramBuilder()
    if emulate:
        from pydrake.lcm import DrakeLcm

        from drake_eddy.stations.emulator import MakeEmulator
        from drake_eddy.stations.hardware_station import MakeHardwareStation

        lcm = DrakeLcm("memq://")  # in-process: the stations' receivers poll it
        station = builder.AddSystem(MakeHardwareStation(scenario, lcm))
        truth = builder.AddSystem(MakeEmulator(scenario, lcm, meshcat))
        sim_station = truth.sim_station
    else:
        station = truth = sim_station = builder.AddSystem(MakeSimStation(scenario, meshcat))
    stack = run_logger = page = None
    if scenario.controller is not None:
        stack = builder.AddSystem(MakeControlStack(scenario))
        contract.ConnectControlStack(builder, station, stack)
        commands = (stack, contract.DIPOLE_COMMANDS)
        if operator and meshcat is not None:
            page = AddOperatorPage(builder, meshcat, scenario, station, stack)
        if run_log is not None and scenario.sensor.kind == "ideal":
            run_logger = AddRunLogger(builder, scenario, run_log, station, stack,
                                      operator=page.operator if page else None)
    elif scenario.open_loop is not None:
        source = AddOpenLoopSource(builder, scenario)
        builder.Connect(source.get_output_port(), station.GetInputPort(contract.DIPOLE_COMMANDS))
        commands = (source, "y0")
    else:
        raise ScenarioError("the scenario has no driver: give it a controller and trajectory, or open_loop")
    if meshcat is not None and stack is not None and stack.HasOutputPort("controller_mode"):
        AddSpatialOverlay(builder, meshcat, scenario, stack)
    ports = {"marker_pose": (truth, "truth.marker_pose"), "dipoles": (station, contract.DIPOLES),
             "commands": commands, "health": (station, contract.COIL_HEALTH), "wrench": (truth, "truth.wrench")}
    if scenario.sensor.kind == "ideal":
        ports["measurement"] = (station, contract.MARKER_MEASUREMENT)
    if stack is not None:
        ports.update({name: (stack, name) for name in STACK_LOGS})
        if stack.HasOutputPort("controller_mode"):  # the 6-DOF stack (free variant)
            ports["controller_mode"] = (stack, "controller_mode")
        if stack.HasOutputPort("wrench_gains"):  # the planar stack's wrench-gain estimate
            ports["wrench_gains"] = (stack, "wrench_gains")
        if scenario.sensor.kind != "ideal":
            ports["measurement"] = (stack, "measurement")
            ports["estimator_counts"] = (stack, "estimator_counts")
    if page is not None:
        ports["operator"] = (page.panel, "operator")
    loggers = {}
    for name, (system, port) in ports.items():
        loggers[name] = LogVectorOutput(system.GetOutputPort(port), builder, publish_period=log_period(scenario))
        loggers[name].set_name(f"log_{name}")
    diagram = builder.Build()
    diagram.set_name("experiment")
    return Experiment(diagram=diagram, station=station, sim_station=sim_station, stack=stack, loggers=loggers,
                      run_logger=run_logger, operator_page=page)


def build_experiment(scenario, meshcat=None, emulate=False, run_log=None):
    """(diagram, loggers) of ``BuildExperiment`` (kept for callers of the earlier interface)."""
    experiment = BuildExperiment(scenario, meshcat, emulate, run_log)
    return experiment.diagram, experiment.loggers


class _SimTimeBar(tqdm):
    """A tqdm bar over simulated seconds whose rate reads as a realtime factor."""

    @property
    def format_dict(self):
        values = super().format_dict
        rate = values["rate"] or (values["n"] / values["elapsed"] if values["elapsed"] else 0.0)
        values["realtime"] = f"{rate:6.1f}x realtime"
        return values


class Progress:
    """A simulator monitor showing sim time, realtime factor and ETA on stderr (a tqdm bar; on a
    stream that is not a terminal, a line every 2% of the run)."""

    def __init__(self, duration, stream=None, enabled=True):
        stream = stream or sys.stderr
        self.duration = duration
        self._bar = _SimTimeBar(total=duration, file=stream, disable=not enabled, mininterval=0.5,
                                miniters=None if stream.isatty() else 0.02 * duration,
                                bar_format="[{bar:30}] {n:8.1f}/{total:g} s sim, {realtime}, ETA {remaining}")
        self._last = 0.0

    def __call__(self, context):
        t = context.get_time()
        if t > self._last:
            self._bar.update(t - self._last)
            self._last = t
        return None

    def close(self):
        self._bar.close()


def set_true_radius(sim_station, root_context, scenario, radius):
    """Changes the simulated object to a sphere of ``radius`` [m] of its material: the wrench model's
    radius and the object body's mass and inertia (the visual geometry stays)."""
    from pydrake.multibody.tree import RotationalInertia, SpatialInertia

    wrench = sim_station.eddy_current_wrench
    _, conductivity = wrench.get_object_parameters(wrench.GetMyContextFromRoot(root_context))
    wrench.set_object_parameters(wrench.GetMyMutableContextFromRoot(root_context), radius, conductivity)
    plant = sim_station.plant
    sphere = solid_sphere(radius, PAPER_OBJECTS[scenario.object.shape].material.density)
    inertia = RotationalInertia(*np.diag(sphere.inertia))
    sim_station.raft_plant.object.SetSpatialInertiaInBodyFrame(
        plant.GetMyMutableContextFromRoot(root_context),
        SpatialInertia.MakeFromCentralInertia(sphere.mass, np.zeros(3), inertia))


def set_initial_conditions(sim_station, root_context, scenario):
    """The object's initial velocity (stations.sim_station.set_initial_velocity) and, for a sphere given
    ``object.radius``, the body's mass and inertia of a sphere of that radius (``set_true_radius``; the
    models are drawn at their nominal size)."""
    set_initial_velocity(sim_station, root_context, scenario)
    if scenario.object.radius is not None and PAPER_OBJECTS[scenario.object.shape].shape == "sphere":
        set_true_radius(sim_station, root_context, scenario, scenario.object.radius)


def run_experiment(scenario, out_dir, meshcat=None, progress=True, emulate=False, operator=False):
    """Simulates ``scenario`` and writes its run folder ``out_dir``; returns the summary dict.
    ``emulate``: through the hardware station and the emulated rig (see ``BuildExperiment``), which
    also writes the rig's run log ``run_log.jsonl``. ``operator``: the operator's page on ``meshcat``
    (see ``BuildExperiment``), drawn live while the run records its replay."""
    import time

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "scenario.yaml").write_text(dump_scenario(scenario))
    experiment = BuildExperiment(scenario, meshcat, emulate, out / "run_log.jsonl" if emulate else None,
                                 operator=operator)
    (out / "diagram.dot").write_text(experiment.diagram.GetGraphvizString(max_depth=2))
    simulator = Simulator(experiment.diagram)
    ApplySimulatorConfig(scenario.simulator, simulator)
    set_initial_conditions(experiment.sim_station, simulator.get_mutable_context(), scenario)
    monitor = Progress(scenario.duration, enabled=progress)
    simulator.set_monitor(monitor)
    if meshcat is not None:
        SetSceneView(meshcat, scenario)  # before recording: the replay opens on the rig too
        meshcat.StartRecording(set_visualizations_while_recording=experiment.operator_page is not None)
    simulator.Initialize()
    wall_start = time.perf_counter()
    step_time = scenario.object.radius_step_time
    if step_time is not None and step_time < scenario.duration:
        simulator.AdvanceTo(step_time)
        set_true_radius(experiment.sim_station, simulator.get_mutable_context(), scenario,
                        scenario.object.radius_step_to)
    simulator.AdvanceTo(scenario.duration)
    wall = time.perf_counter() - wall_start
    monitor.close()
    if experiment.run_logger is not None:
        experiment.run_logger.close()
    context = simulator.get_context()
    logs = {name: logger.FindLog(context) for name, logger in experiment.loggers.items()}
    data = {f"{name}_t": log.sample_times() for name, log in logs.items()}
    data.update({name: log.data().T for name, log in logs.items()})
    np.savez_compressed(out / "log.npz", **data)
    summary = summarize(scenario, data, wall)
    summary["code"] = code_version()  # which code wrote the run (provenance.code_version)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    plot_run(scenario, data, out)
    if meshcat is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
        legend = scene_legend(scenario) + (OPERATOR_LEGEND if experiment.operator_page is not None else ())
        (out / "replay.html").write_text(with_legend(meshcat.StaticHtml(), legend))
    return summary
