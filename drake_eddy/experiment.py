"""Runs a scenario end to end and writes its run folder.

``run_experiment(scenario, out_dir)`` builds the station and what drives its coils, simulates
``scenario.duration`` seconds with a progress line on stderr, and writes into ``out_dir``:
``scenario.yaml`` (the effective scenario), ``summary.json``, ``path.png`` (top view of the raft's
path over the tank and coils), ``timeseries.png`` (position, wrench and coil strengths over time),
``log.npz`` (the logged signals) and, when a Meshcat is given, ``replay.html`` (a standalone Meshcat
recording).
"""

import json
import sys
import time
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from drake_eddy.control.trajectories import wrap_angle
from drake_eddy.control_stack import MakeControlStack, make_trajectory
from drake_eddy.scenario import ScenarioError, dump_scenario
from drake_eddy.stations import contract
from drake_eddy.physics.bodies import PAPER_OBJECTS, solid_sphere
from drake_eddy.stations.sim_station import MakeSimStation, get_plant, object_parameters, set_initial_velocity
from drake_eddy.stations.raft_plant import object_offset_in_marker
from drake_eddy.systems.coil_array import COMMAND_SIZE
from drake_eddy.systems.marker_sensor import measurement_pose
from drake_eddy.systems.run_logger import RunLogger

TANK_SIZE = (0.62, 0.38)  # m, for the path plot


def open_loop_commands(scenario):
    """The (5N,) command vector of ``scenario.open_loop``; coils without a row are off."""
    n = len(scenario.rig.coils)
    commands = np.zeros((n, COMMAND_SIZE))
    for i, row in enumerate(scenario.open_loop.commands):
        commands[i] = row
    return commands.reshape(-1)


def log_period(scenario):
    return min(0.1, scenario.duration / 200.0)


STACK_LOGS = ("estimated_state", "staleness", "reference", "desired_wrench", "allocation_info",
              "object_parameters")


def add_run_logger(builder, scenario, path, station, stack):
    """A RunLogger of the rig's channels at the sensor rate: marker measurement (the station's, or with
    a camera the stack's ArucoEstimator's), realised dipoles, commands, estimated state, object
    parameters (the layout replay_log reads)."""
    n = COMMAND_SIZE * len(scenario.rig.coils)
    camera = scenario.sensor.kind != "ideal"
    rate = scenario.sensor.camera.fps if camera else scenario.sensor.rate_hz
    logger = builder.AddNamedSystem("run_logger", RunLogger(
        path, {"measurement": 9, "dipoles": n, "commands": n, "estimated_state": 6, "object_parameters": 2},
        1.0 / rate, header={"scenario": dump_scenario(scenario)}))
    source = stack.GetOutputPort("measurement") if camera else station.GetOutputPort(contract.MARKER_MEASUREMENT)
    builder.Connect(source, logger.GetInputPort("measurement"))
    builder.Connect(station.GetOutputPort(contract.DIPOLES), logger.GetInputPort("dipoles"))
    builder.Connect(stack.GetOutputPort(contract.DIPOLE_COMMANDS), logger.GetInputPort("commands"))
    builder.Connect(stack.GetOutputPort("estimated_state"), logger.GetInputPort("estimated_state"))
    builder.Connect(stack.GetOutputPort("object_parameters"), logger.GetInputPort("object_parameters"))
    return logger


def add_estimate_overlay(builder, meshcat, scenario, station, stack):
    """Meshcat for a rig run: the estimated raft (EstimatedRaftOverlay) and, from the realised dipoles,
    the coil arrows and the estimated path (CoilOverlay)."""
    from drake_eddy.stations.raft_plant import object_height
    from drake_eddy.systems.estimated_raft_overlay import EstimatedRaftOverlay
    from drake_eddy.systems.meshcat_overlays import CoilOverlay

    raft = builder.AddNamedSystem("estimated_raft", EstimatedRaftOverlay(meshcat, object_height(scenario.object.shape)))
    builder.Connect(stack.GetOutputPort("estimated_state"), raft.get_input_port())
    coils = np.array([c.position for c in scenario.rig.coils], dtype=float)
    overlay = builder.AddNamedSystem("coil_overlay", CoilOverlay(meshcat, coils, scenario.rig.m_max, body_index=1))
    builder.Connect(station.GetOutputPort(contract.DIPOLES), overlay.GetInputPort("dipoles"))
    builder.Connect(raft.get_output_port(), overlay.GetInputPort("body_poses"))


def build_experiment(scenario, meshcat=None, emulate=False, run_log=None):
    """(diagram, loggers): the station driven by the scenario's control stack (closed loop) or by its
    open-loop commands, with VectorLogSinks named ``marker_pose`` (truth), ``dipoles``, ``wrench``
    (truth), ``measurement`` (ideal sensor) and, in closed loop, the stack's STACK_LOGS.

    ``emulate``: instead of the sim station, the hardware station talking over in-process LCM
    (memq://) to the emulated rig (stations.emulator), the truth logs coming from the emulator.
    ``run_log``: a path for the run's RunLogger (closed loop with the ideal sensor layout)."""
    builder = DiagramBuilder()
    truth = None
    if emulate:
        from pydrake.lcm import DrakeLcm
        from pydrake.systems.lcm import LcmInterfaceSystem

        from drake_eddy.stations.emulator import MakeEmulator
        from drake_eddy.stations.hardware_station import MakeHardwareStation

        lcm = builder.AddNamedSystem("lcm", LcmInterfaceSystem(DrakeLcm("memq://")))
        station = builder.AddSystem(MakeHardwareStation(scenario, lcm))
        truth = builder.AddSystem(MakeEmulator(scenario, lcm, meshcat))
    else:
        station = builder.AddSystem(MakeSimStation(scenario, meshcat))
    truth = truth or station
    commands = station.GetInputPort(contract.DIPOLE_COMMANDS)
    stack = None
    if scenario.controller is not None:
        stack = builder.AddSystem(MakeControlStack(scenario))
        sensed = contract.MARKER_MEASUREMENT if scenario.sensor.kind == "ideal" else contract.CAMERA_IMAGE
        builder.Connect(station.GetOutputPort(sensed), stack.GetInputPort(sensed))
        if stack.HasInputPort(contract.DIPOLES):  # the adaptive estimator reads the realised dipoles
            builder.Connect(station.GetOutputPort(contract.DIPOLES), stack.GetInputPort(contract.DIPOLES))
        builder.Connect(stack.GetOutputPort(contract.DIPOLE_COMMANDS), commands)
        if run_log is not None and scenario.sensor.kind == "ideal":
            add_run_logger(builder, scenario, run_log, station, stack)
    elif scenario.open_loop is not None:
        source = builder.AddNamedSystem("open_loop", ConstantVectorSource(open_loop_commands(scenario)))
        builder.Connect(source.get_output_port(), commands)
    else:
        raise ScenarioError("the scenario has no driver: give it a controller and trajectory, or open_loop")
    period = log_period(scenario)
    ports = {"marker_pose": (truth, "truth.marker_pose"), "dipoles": (station, contract.DIPOLES),
             "wrench": (truth, "truth.wrench")}
    if scenario.sensor.kind == "ideal":
        ports["measurement"] = (station, contract.MARKER_MEASUREMENT)
    if stack is not None:
        ports.update({name: (stack, name) for name in STACK_LOGS})
        if scenario.sensor.kind != "ideal":
            ports["measurement"] = (stack, "measurement")
            ports["estimator_counts"] = (stack, "estimator_counts")
    loggers = {}
    for name, (system, port) in ports.items():
        loggers[name] = LogVectorOutput(system.GetOutputPort(port), builder, publish_period=period)
        loggers[name].set_name(f"log_{name}")
    diagram = builder.Build()
    diagram.set_name("experiment")
    return diagram, loggers


class Progress:
    """A simulator monitor printing sim time, realtime factor and ETA on stderr, about every 2%."""

    def __init__(self, duration, stream=None, enabled=True):
        self.duration = duration
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.start = time.perf_counter()
        self.next_fraction = 0.0

    def __call__(self, context):
        fraction = context.get_time() / self.duration
        if self.enabled and fraction >= self.next_fraction:
            self.next_fraction = fraction + 0.02
            wall = time.perf_counter() - self.start
            rate = context.get_time() / wall if wall > 0 else float("nan")
            eta = (self.duration - context.get_time()) / rate if rate > 0 else float("nan")
            bar = "#" * int(30 * fraction)
            end = "\r" if self.stream.isatty() else "\n"
            self.stream.write(f"[{bar:<30s}] {context.get_time():8.1f}/{self.duration:g} s sim, "
                              f"{rate:6.1f}x realtime, ETA {eta:6.1f} s{end}")
            self.stream.flush()
        return None


def yaw_of_quaternions(q):
    """Yaw [rad] (rotation about world z) of unit quaternions q = [w, x, y, z] (..., 4)."""
    w, x, y, z = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def run_experiment(scenario, out_dir, meshcat=None, progress=True, emulate=False):
    """Simulates ``scenario`` and writes its run folder ``out_dir``; returns the summary dict.
    ``emulate``: through the hardware station and the emulated rig (see ``build_experiment``), which
    also writes the rig's run log ``run_log.jsonl``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "scenario.yaml").write_text(dump_scenario(scenario))
    diagram, loggers = build_experiment(scenario, meshcat, emulate, out / "run_log.jsonl" if emulate else None)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(scenario.simulator, simulator)
    station = diagram.GetSubsystemByName("emulator").GetSubsystemByName("sim_station") if emulate else \
        diagram.GetSubsystemByName("station")
    set_initial_velocity(station, simulator.get_mutable_context(), scenario)
    monitor = Progress(scenario.duration, enabled=progress)
    simulator.set_monitor(monitor)
    if meshcat is not None:
        meshcat.StartRecording(set_visualizations_while_recording=False)
    simulator.Initialize()
    wall_start = time.perf_counter()
    step_time = scenario.object.radius_step_time
    if step_time is not None and step_time < scenario.duration:
        simulator.AdvanceTo(step_time)
        set_true_radius(station, simulator.get_mutable_context(), scenario, scenario.object.radius_step_to)
    simulator.AdvanceTo(scenario.duration)
    wall = time.perf_counter() - wall_start
    if progress:
        sys.stderr.write("\n")
    context = simulator.get_context()
    logs = {name: logger.FindLog(context) for name, logger in loggers.items()}
    data = {f"{name}_t": log.sample_times() for name, log in logs.items()}
    data.update({name: log.data().T for name, log in logs.items()})
    np.savez_compressed(out / "log.npz", **data)
    summary = summarize(scenario, data, wall)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    plot_run(scenario, data, out)
    if meshcat is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
        (out / "replay.html").write_text(meshcat.StaticHtml())
    return summary


def object_track(scenario, data):
    """(t, xy (T,2), yaw (T,)) of the true object centre from the logged true marker pose, from its
    first frame on."""
    p_MBo = object_offset_in_marker(scenario.object.shape)
    valid = data["marker_pose"][:, 0] > 0
    rows = data["marker_pose"][valid]
    xy = np.array([measurement_pose(row).multiply(p_MBo)[:2] for row in rows])
    return data["marker_pose_t"][valid], xy, yaw_of_quaternions(rows[:, 5:9])


def tracking_errors(scenario, data):
    """(t, position error [m] (T,), heading error [rad] (T,), reference xy (T,2)) of the true object
    against the trajectory."""
    t, xy, yaw = object_track(scenario, data)
    reference = make_trajectory(scenario.trajectory).sample_many(t)
    position = np.linalg.norm(xy - reference.position, axis=1)
    heading = np.abs(wrap_angle(yaw - reference.yaw))
    return t, position, heading, reference.position


def set_true_radius(station, root_context, scenario, radius):
    """Changes the simulated object to a sphere of ``radius`` [m] of its material: the wrench model's
    radius and the object body's mass and inertia (the visual geometry stays)."""
    from pydrake.multibody.tree import RotationalInertia, SpatialInertia

    wrench = station.GetSubsystemByName("eddy_current_wrench")
    _, conductivity = wrench.get_object_parameters(wrench.GetMyContextFromRoot(root_context))
    wrench.set_object_parameters(wrench.GetMyMutableContextFromRoot(root_context), radius, conductivity)
    plant = get_plant(station)
    body = plant.GetBodyByName(scenario.object.shape)
    sphere = solid_sphere(radius, PAPER_OBJECTS[scenario.object.shape].material.density)
    inertia = RotationalInertia(*np.diag(sphere.inertia))
    body.SetSpatialInertiaInBodyFrame(plant.GetMyMutableContextFromRoot(root_context),
                                      SpatialInertia.MakeFromCentralInertia(sphere.mass, np.zeros(3), inertia))


def true_radius(scenario, t):
    """The simulated object's wrench-model radius [m] at times ``t``."""
    radius, _ = object_parameters(scenario)
    t = np.asarray(t, dtype=float)
    if scenario.object.radius_step_time is None:
        return np.full(t.shape, radius)
    return np.where(t >= scenario.object.radius_step_time, scenario.object.radius_step_to, radius)


def estimate_summary(scenario, data):
    """Final estimate, truth, the time the radius estimate first comes within 2% of the truth and the
    time after which it stays there (both from the last radius step, if any; None: never); from that
    first time on, the fraction of the time it is within 2% and its largest relative error."""
    t, estimate = data["object_parameters_t"], data["object_parameters"]
    truth = true_radius(scenario, t)
    start = scenario.object.radius_step_time or 0.0
    relative = estimate[:, 0] / truth - 1.0
    inside = np.abs(relative) <= 0.02
    after = t >= start
    settled = None
    if inside[-1] and np.any(after):
        outside = np.flatnonzero(after & ~inside)
        settled = float(t[outside[-1] + 1] - start) if len(outside) else float(t[after][0] - start)
    first = np.flatnonzero(after & inside)
    since = slice(first[0], None) if len(first) else slice(0, 0)
    return {"radius_final_m": float(estimate[-1, 0]), "radius_true_m": float(truth[-1]),
            "time_to_2pct_s": settled, "time_to_2pct_first_s": float(t[first[0]] - start) if len(first) else None,
            "fraction_within_2pct_after_first": float(np.mean(inside[since])) if len(first) else None,
            "radius_error_max_after_first": float(np.max(np.abs(relative[since]))) if len(first) else None,
            "conductivity_final": float(estimate[-1, 1]),
            "conductivity_true": float(object_parameters(scenario)[1])}


def summarize(scenario, data, wall_time_s):
    valid = data["marker_pose"][:, 0] > 0  # the noise-free marker pose, valid from its first frame
    pose = data["marker_pose"][valid]
    xy = pose[:, 2:4]
    t = data["marker_pose_t"][valid]
    speeds = np.linalg.norm(np.diff(xy, axis=0), axis=1) / np.diff(t) if len(t) > 1 else np.zeros(1)
    wrench = data["wrench"]
    summary = {
        "scenario": {"object": scenario.object.shape, "variant": scenario.raft.variant,
                     "sensor": scenario.sensor.kind,
                     "driver": "closed_loop" if scenario.controller is not None else "open_loop"},
        "sim_time_s": float(scenario.duration),
        "wall_time_s": wall_time_s,
        "realtime_factor": float(scenario.duration / wall_time_s) if wall_time_s > 0 else None,
        "raft": {"initial_xy_m": xy[0].tolist(), "final_xy_m": xy[-1].tolist(),
                 "displacement_m": float(np.linalg.norm(xy[-1] - xy[0])),
                 "final_yaw_rad": float(yaw_of_quaternions(pose[-1, 5:9])),
                 "max_speed_m_s": float(np.max(speeds))},
        "wrench": {"max_force_N": float(np.max(np.linalg.norm(wrench[:, 3:], axis=1))),
                   "max_torque_N_m": float(np.max(np.linalg.norm(wrench[:, :3], axis=1)))},
    }
    if scenario.controller is not None:
        _, position, heading, _ = tracking_errors(scenario, data)
        info = data["allocation_info"]
        solved = info[:, 0] >= 0
        summary["tracking"] = {
            "position_error_mean_m": float(np.mean(position)),
            "position_error_rms_m": float(np.sqrt(np.mean(position**2))),
            "position_error_max_m": float(np.max(position)),
            "position_error_final_m": float(position[-1]),
            "heading_error_mean_rad": float(np.mean(heading)),
            "heading_error_max_rad": float(np.max(heading)),
        }
        if scenario.controller.adaptive is not None:
            summary["estimate"] = estimate_summary(scenario, data)
        summary["allocator"] = {
            "method": scenario.controller.allocator,
            "solve_time_median_s": float(np.median(info[solved, 3])) if np.any(solved) else None,
            "active_fraction": float(np.mean(solved)),
        }
    return summary


def plot_run(scenario, data, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pose, t = data["marker_pose"], data["marker_pose_t"]
    coils = np.array([c.position for c in scenario.rig.coils])
    fig, ax = plt.subplots(figsize=(7, 5), constrained_layout=True)
    w, h = TANK_SIZE
    ax.add_patch(plt.Rectangle((-w / 2, -h / 2), w, h, fill=False, color="tab:blue", lw=1, label="tank"))
    ax.scatter(coils[:, 0], coils[:, 1], marker="s", s=80, color="0.5", label="Omnimagnets")
    for i, (x, y) in enumerate(coils[:, :2]):
        ax.annotate(str(i), (x, y), textcoords="offset points", xytext=(6, 6))
    _, xy, _ = object_track(scenario, data)
    if scenario.controller is not None:
        reference = make_trajectory(scenario.trajectory)
        ref = reference.sample_many(np.linspace(0, min(reference.duration, scenario.duration), 2000)).position
        ax.plot(ref[:, 0], ref[:, 1], "--", color="0.3", label="reference")
    ax.plot(xy[:, 0], xy[:, 1], color="tab:red", label="object path")
    ax.plot(xy[:1, 0], xy[:1, 1], "o", color="tab:red")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(f"{scenario.object.shape}, {scenario.raft.variant} raft, {scenario.duration:g} s")
    fig.savefig(out / "path.png", dpi=120)
    plt.close(fig)

    fig, axes = plt.subplots(4, 1, figsize=(8, 10), sharex=True, constrained_layout=True)
    if scenario.controller is not None:
        te, position, heading, _ = tracking_errors(scenario, data)
        axes[0].plot(te, position * 1e3, label="position error [mm]")
        axes[0].plot(te, np.degrees(heading), label="heading error [deg]")
        axes[0].set_ylabel("tracking error")
        axes[0].legend()
    else:
        axes[0].plot(t, (pose[:, 2:4] - pose[0, 2:4]) * 1e3)
        axes[0].set_ylabel("displacement [mm]")
        axes[0].legend(["x", "y"])
    wrench = data["wrench"]
    axes[1].plot(data["wrench_t"], wrench[:, 3:5] * 1e6)
    axes[1].set_ylabel("eddy force [uN]")
    axes[1].legend(["f_x", "f_y"])
    dipoles = data["dipoles"].reshape(len(data["dipoles_t"]), -1, COMMAND_SIZE)
    axes[2].plot(data["dipoles_t"], dipoles[:, :, 0])
    axes[2].set_ylabel("M [A m^2]")
    axes[2].legend([f"coil {i}" for i in range(dipoles.shape[1])], fontsize=8)
    active = np.where(dipoles[:, :, 0].max(axis=1) > 0, dipoles[:, :, 0].argmax(axis=1), -1)
    axes[3].step(data["dipoles_t"], active, where="post")
    axes[3].set_yticks(range(-1, dipoles.shape[1]), ["off"] + [str(i) for i in range(dipoles.shape[1])])
    axes[3].set_ylabel("active coil")
    axes[3].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.savefig(out / "timeseries.png", dpi=120)
    plt.close(fig)
    if scenario.controller is not None and scenario.controller.adaptive is not None:
        t_e, estimate = data["object_parameters_t"], data["object_parameters"]
        fig, (ax_r, ax_s) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, constrained_layout=True)
        ax_r.plot(t_e, estimate[:, 0] * 1e3, label="estimate")
        ax_r.plot(t_e, true_radius(scenario, t_e) * 1e3, "--", color="0.3", label="truth")
        ax_r.set_ylabel("radius [mm]")
        ax_r.legend()
        ax_s.plot(t_e, estimate[:, 1] / 1e7, label="estimate")
        ax_s.axhline(object_parameters(scenario)[1] / 1e7, ls="--", color="0.3", label="truth")
        ax_s.set_ylabel("conductivity [1e7 S/m]")
        ax_s.set_xlabel("time [s]")
        ax_s.legend()
        for ax in (ax_r, ax_s):
            ax.grid(True, alpha=0.3)
        fig.savefig(out / "estimate.png", dpi=120)
        plt.close(fig)
