"""A run folder's figures: the path over the tank (path.png), the time series (timeseries.png) and the
estimate (estimate.png), drawn with matplotlib's object-oriented Figure API (no pyplot state, safe in
worker processes and notebooks)."""

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from drake_eddy.analysis import (
    DETUMBLE_RATE,
    angular_rates,
    object_pose_track,
    object_track,
    spatial_tracking_errors,
    tracking_errors,
    true_radius,
)
from drake_eddy.control.trajectories import make_trajectory
from drake_eddy.rig import coil_positions, object_parameters
from drake_eddy.signals import COMMAND_SIZE, FORCE, MEASUREMENT_POSITION, STRENGTH, ObjectParameters

TANK_SIZE = (0.62, 0.38)  # m, for the path plot


def plot_run(scenario, data, out):
    """Writes path.png and timeseries.png (and estimate.png with adaptive estimation) into ``out``."""
    if scenario.raft.variant == "free":
        plot_free_path(scenario, data).savefig(out / "path.png", dpi=120)
        plot_free_timeseries(scenario, data).savefig(out / "timeseries.png", dpi=120)
        if scenario.controller is not None and scenario.controller.adaptive is not None:
            plot_estimate(scenario, data).savefig(out / "estimate.png", dpi=120)
        return
    plot_path(scenario, data).savefig(out / "path.png", dpi=120)
    plot_timeseries(scenario, data).savefig(out / "timeseries.png", dpi=120)
    if scenario.controller is not None and scenario.controller.adaptive is not None:
        plot_estimate(scenario, data).savefig(out / "estimate.png", dpi=120)


def plot_path(scenario, data):
    """Top view: the tank, the Omnimagnets (numbered in port order), the reference and the object's path."""
    coils = coil_positions(scenario.rig)
    fig = Figure(figsize=(7, 5), constrained_layout=True)
    ax = fig.add_subplot()
    w, h = TANK_SIZE
    ax.add_patch(Rectangle((-w / 2, -h / 2), w, h, fill=False, color="tab:blue", lw=1, label="tank"))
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
    return fig


def plot_timeseries(scenario, data):
    """Tracking error (or displacement in open loop), eddy force, coil strengths and the active coil."""
    pose, t = data["marker_pose"], data["marker_pose_t"]
    fig = Figure(figsize=(8, 10), constrained_layout=True)
    axes = fig.subplots(4, 1, sharex=True)
    if scenario.controller is not None:
        te, position, heading, _ = tracking_errors(scenario, data)
        axes[0].plot(te, position * 1e3, label="position error [mm]")
        axes[0].plot(te, np.degrees(heading), label="heading error [deg]")
        axes[0].set_ylabel("tracking error")
        axes[0].legend()
    else:
        xy = pose[:, MEASUREMENT_POSITION][:, :2]
        axes[0].plot(t, (xy - xy[0]) * 1e3)
        axes[0].set_ylabel("displacement [mm]")
        axes[0].legend(["x", "y"])
    axes[1].plot(data["wrench_t"], data["wrench"][:, FORCE][:, :2] * 1e6)
    axes[1].set_ylabel("eddy force [uN]")
    axes[1].legend(["f_x", "f_y"])
    strengths = data["dipoles"].reshape(len(data["dipoles_t"]), -1, COMMAND_SIZE)[:, :, STRENGTH]
    axes[2].plot(data["dipoles_t"], strengths)
    axes[2].set_ylabel("M [A m^2]")
    axes[2].legend([f"coil {i}" for i in range(strengths.shape[1])], fontsize=8)
    active = np.where(strengths.max(axis=1) > 0, strengths.argmax(axis=1), -1)
    axes[3].step(data["dipoles_t"], active, where="post")
    axes[3].set_yticks(range(-1, strengths.shape[1]), ["off"] + [str(i) for i in range(strengths.shape[1])])
    axes[3].set_ylabel("active coil")
    axes[3].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return fig


def plot_estimate(scenario, data):
    """The radius and conductivity estimates against the truth."""
    t_e, estimate = data["object_parameters_t"], data["object_parameters"]
    fig = Figure(figsize=(8, 6), constrained_layout=True)
    ax_r, ax_s = fig.subplots(2, 1, sharex=True)
    ax_r.plot(t_e, estimate[:, ObjectParameters.index("radius")] * 1e3, label="estimate")
    ax_r.plot(t_e, true_radius(scenario, t_e) * 1e3, "--", color="0.3", label="truth")
    ax_r.set_ylabel("radius [mm]")
    ax_r.legend()
    ax_s.plot(t_e, estimate[:, ObjectParameters.index("conductivity")] / 1e7, label="estimate")
    ax_s.axhline(object_parameters(scenario)[1] / 1e7, ls="--", color="0.3", label="truth")
    ax_s.set_ylabel("conductivity [1e7 S/m]")
    ax_s.set_xlabel("time [s]")
    ax_s.legend()
    for ax in (ax_r, ax_s):
        ax.grid(True, alpha=0.3)
    return fig


def plot_free_path(scenario, data):
    """The free object's path against its reference, seen from above (x, y) and from the side (x, z),
    with the Omnimagnets."""
    coils = coil_positions(scenario.rig)
    _, p, _, _ = object_pose_track(scenario, data)
    fig = Figure(figsize=(10, 5), constrained_layout=True)
    for ax, (i, j) in zip(fig.subplots(1, 2), ((0, 1), (0, 2))):
        ax.scatter(coils[:, i], coils[:, j], marker="s", s=80, color="0.5", label="Omnimagnets")
        for k, c in enumerate(coils):
            ax.annotate(str(k), (c[i], c[j]), textcoords="offset points", xytext=(6, 6))
        if scenario.controller is not None:
            _, _, _, _, reference = spatial_tracking_errors(scenario, data)
            ax.plot(reference[:, i], reference[:, j], "--", color="0.3", label="reference")
        ax.plot(p[:, i], p[:, j], color="tab:red", label="object path")
        ax.plot(p[:1, i], p[:1, j], "o", color="tab:red")
        ax.set_aspect("equal")
        ax.set_xlabel("xyz"[i] + " [m]")
        ax.set_ylabel("xyz"[j] + " [m]")
        ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    fig.suptitle(f"{scenario.object.shape}, free (microgravity), {scenario.duration:g} s")
    return fig


def plot_free_timeseries(scenario, data):
    """Position and orientation errors (or displacement in open loop), the angular rate, the eddy
    force and the coil strengths of a free-variant run."""
    fig = Figure(figsize=(8, 10), constrained_layout=True)
    axes = fig.subplots(4, 1, sharex=True)
    if scenario.controller is not None:
        t, position, orientation, _, _ = spatial_tracking_errors(scenario, data)
        axes[0].plot(t, position * 1e3, label="position error [mm]")
        axes[0].plot(t, np.degrees(orientation), label="orientation error [deg]")
        axes[0].set_yscale("log")
        axes[0].set_ylabel("tracking error")
    else:
        t, p, _, _ = object_pose_track(scenario, data)
        axes[0].plot(t, (p - p[0]) * 1e3, label=["x [mm]", "y [mm]", "z [mm]"])
        axes[0].set_ylabel("displacement")
    axes[0].legend()
    t_rate, rate = angular_rates(scenario, data)
    axes[1].plot(t_rate, np.degrees(rate))
    axes[1].axhline(np.degrees(DETUMBLE_RATE), ls="--", color="0.3")
    axes[1].set_ylabel("|w| [deg/s]")
    axes[2].plot(data["wrench_t"], data["wrench"][:, FORCE] * 1e6)
    axes[2].set_ylabel("eddy force [uN]")
    axes[2].legend(["f_x", "f_y", "f_z"])
    strengths = data["dipoles"].reshape(len(data["dipoles_t"]), -1, COMMAND_SIZE)[:, :, STRENGTH]
    axes[3].plot(data["dipoles_t"], strengths)
    axes[3].set_ylabel("M [A m^2]")
    axes[3].legend([f"coil {i}" for i in range(strengths.shape[1])], fontsize=8)
    axes[3].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return fig
