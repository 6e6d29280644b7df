"""What a run's logs say: tracking errors, the estimate's convergence and the run summary (pure numpy).

``data`` is a run's log as ``run_experiment`` writes it to ``log.npz``: for every logged signal NAME an
array ``NAME`` (T, size) and its sample times ``NAME_t`` (T,). Signal layouts are drake_eddy.signals';
``marker_pose`` is the noise-free marker pose (MarkerMeasurement layout, valid from its first frame).
"""

import numpy as np

from drake_eddy.control.spatial_tracking import MODE_HOLD, MODE_TRACK
from drake_eddy.control.spatial_trajectories import Detumble, make_spatial_trajectory
from drake_eddy.control.trajectories import make_trajectory
from drake_eddy.physics.geometry import matrix_of_quaternion, wrap_angle, yaw_of_quaternions
from drake_eddy.realism import true_object_offset_in_marker
from drake_eddy.rig import initial_spatial_velocity, marker_object_offset, object_parameters
from drake_eddy.signals import (
    FORCE,
    FREE_POSITION,
    FREE_QUATERNION,
    MEASUREMENT_POSITION,
    MEASUREMENT_QUATERNION,
    TORQUE,
    AllocationInfo,
    MarkerMeasurement,
    ObjectParameters,
)

_VALID = MarkerMeasurement.index("valid")


def object_track(scenario, data):
    """(t, xy (T,2), yaw (T,)) of the true object centre from the logged true marker pose, from its
    first frame on (the object where it truly hangs: off the raft's axis with realism's calibration
    errors, realism.true_object_offset_in_marker)."""
    p_MBo = (true_object_offset_in_marker(scenario) if scenario.raft.variant == "planar"
             else marker_object_offset(scenario))  # the free object: its own frame
    rows = data["marker_pose"][data["marker_pose"][:, _VALID] > 0]
    xy = np.array([(row[MEASUREMENT_POSITION] + matrix_of_quaternion(row[MEASUREMENT_QUATERNION]) @ p_MBo)[:2]
                   for row in rows]).reshape(-1, 2)
    t = data["marker_pose_t"][data["marker_pose"][:, _VALID] > 0]
    return t, xy, yaw_of_quaternions(rows[:, MEASUREMENT_QUATERNION])


def tracking_errors(scenario, data):
    """(t, position error [m] (T,), heading error [rad] (T,), reference xy (T,2)) of the true object
    against the trajectory."""
    t, xy, yaw = object_track(scenario, data)
    reference = make_trajectory(scenario.trajectory).sample_many(t)
    position = np.linalg.norm(xy - reference.position, axis=1)
    heading = np.abs(wrap_angle(yaw - reference.yaw))
    return t, position, heading, reference.position


def true_radius(scenario, t):
    """The simulated object's wrench-model radius [m] at times ``t``."""
    radius, _ = object_parameters(scenario)
    t = np.asarray(t, dtype=float)
    if scenario.object.radius_step_time is None:
        return np.full(t.shape, radius)
    return np.where(t >= scenario.object.radius_step_time, scenario.object.radius_step_to, radius)


def _settled_time(t, inside, start):
    """The time [s] after ``start`` from which ``inside`` (T,) holds to the end (None: not at the end)."""
    after = t >= start
    if not (inside[-1] and np.any(after)):
        return None
    outside = np.flatnonzero(after & ~inside)
    return float(t[outside[-1] + 1] - start) if len(outside) else float(t[after][0] - start)


def estimate_summary(scenario, data):
    """Final estimate, truth, the time the radius estimate first comes within 2% of the truth and the
    time after which it stays there (both from the last radius step, if any; None: never); from that
    first time on, the fraction of the time it is within 2% and its largest relative error; the final
    relative errors of radius and conductivity (estimate / truth - 1) and the time after which the
    conductivity stays within 2%."""
    radius_index, conductivity_index = ObjectParameters.index("radius"), ObjectParameters.index("conductivity")
    t, estimate = data["object_parameters_t"], data["object_parameters"]
    truth = true_radius(scenario, t)
    conductivity = float(object_parameters(scenario)[1])
    start = scenario.object.radius_step_time or 0.0
    relative = estimate[:, radius_index] / truth - 1.0
    inside = np.abs(relative) <= 0.02
    after = t >= start
    first = np.flatnonzero(after & inside)
    since = slice(first[0], None) if len(first) else slice(0, 0)
    sigma_relative = estimate[:, conductivity_index] / conductivity - 1.0
    return {"radius_final_m": float(estimate[-1, radius_index]), "radius_true_m": float(truth[-1]),
            "time_to_2pct_s": _settled_time(t, inside, start),
            "time_to_2pct_first_s": float(t[first[0]] - start) if len(first) else None,
            "fraction_within_2pct_after_first": float(np.mean(inside[since])) if len(first) else None,
            "radius_error_max_after_first": float(np.max(np.abs(relative[since]))) if len(first) else None,
            "radius_error_final": float(relative[-1]),
            "conductivity_final": float(estimate[-1, conductivity_index]),
            "conductivity_true": conductivity,
            "conductivity_error_final": float(sigma_relative[-1]),
            "conductivity_time_to_2pct_s": _settled_time(t, np.abs(sigma_relative) <= 0.02, start)}


def coil_switches(coil):
    """The number of coil switches in a sequence of active coils (allocation info's ``coil`` per control
    step, -1 when all are off): changes of the active coil between consecutive steps with a coil on (a
    coil switching off and the same one on again is no switch)."""
    on = np.asarray(coil, dtype=float)
    on = on[on >= 0]
    return int(np.count_nonzero(on[1:] != on[:-1]))


def wrench_gain_summary(data):
    """The controller's wrench-gain estimate (control.wrench_gain) from the log's ``wrench_gains``:
    per gain (``torque``: g_tau, ``force``: g_f) the final value and the time [s] it first left 1 (None:
    never, the model was kept)."""
    t, gains = data["wrench_gains_t"], data["wrench_gains"]
    summary = {}
    for i, name in enumerate(("torque", "force")):
        moved = np.flatnonzero(gains[:, i] != 1.0)
        summary[f"{name}_final"] = float(gains[-1, i])
        summary[f"{name}_first_estimate_s"] = float(t[moved[0]]) if len(moved) else None
    return summary


def summarize(scenario, data, wall_time_s):
    """The run's summary (summary.json): the scenario's kind, times, the raft's motion, the largest
    eddy-current wrench and, in closed loop, the tracking errors, the allocator, the estimate and the
    controller's wrench gains."""
    valid = data["marker_pose"][:, _VALID] > 0  # the noise-free marker pose, valid from its first frame
    pose = data["marker_pose"][valid]
    xy = pose[:, MEASUREMENT_POSITION][:, :2]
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
                 "final_yaw_rad": float(yaw_of_quaternions(pose[-1, MEASUREMENT_QUATERNION])),
                 "max_speed_m_s": float(np.max(speeds))},
        "wrench": {"max_force_N": float(np.max(np.linalg.norm(wrench[:, FORCE], axis=1))),
                   "max_torque_N_m": float(np.max(np.linalg.norm(wrench[:, TORQUE], axis=1)))},
    }
    if scenario.controller is not None:
        if scenario.raft.variant != "free":
            _, position, heading, _ = tracking_errors(scenario, data)
        info = data["allocation_info"]
        solved = info[:, AllocationInfo.index("coil")] >= 0
        solve_times = info[solved, AllocationInfo.index("solve_time")]
        if scenario.raft.variant == "free":
            _, position, orientation, heading, _ = spatial_tracking_errors(scenario, data)
        else:
            orientation = heading  # a yaw-only error's 3-D angle is its yaw
        summary["tracking"] = {
            "position_error_mean_m": float(np.mean(position)),
            "position_error_rms_m": float(np.sqrt(np.mean(position**2))),
            "position_error_max_m": float(np.max(position)),
            "position_error_final_m": float(position[-1]),
            "heading_error_mean_rad": _finite_stat(np.mean, heading),
            "heading_error_max_rad": _finite_stat(np.max, heading),
            **orientation_summary(orientation),
            # counted on the log samples (log_period <= 0.1 s: every step at the default 0.2 s control period)
            "coil_switches_per_minute": coil_switches(info[:, AllocationInfo.index("coil")])
            / (float(data["allocation_info_t"][-1] - data["allocation_info_t"][0]) / 60.0)
            if len(info) > 1 else 0.0,
        }
        if has_detumble(scenario):
            summary["detumble"] = detumble_summary(scenario, data)
        if scenario.controller.adaptive is not None:
            summary["estimate"] = estimate_summary(scenario, data)
        if scenario.controller.wrench_gain is not None and "wrench_gains" in data:
            summary["wrench_gain"] = wrench_gain_summary(data)
        spatial = scenario.controller.spatial
        summary["allocator"] = {
            "method": scenario.controller.allocator if scenario.raft.variant != "free" else (
                spatial.allocator if spatial is not None else "multi_coil"),
            "solve_time_median_s": float(np.median(solve_times)) if np.any(solved) else None,
            "active_fraction": float(np.mean(solved)),
        }
    return summary


# --- Six degrees of freedom (the free variant) and detumbling --------------------------------------------

DETUMBLE_RATE = np.radians(0.5)
"""The rate [rad/s] (0.5 deg/s) below which an object counts as despun (summary ``detumble``)."""


def object_pose_track(scenario, data):
    """(t (T,), p_WBo (T, 3) [m], R_WB (T, 3, 3), t_capture (T,)) of the true object from the logged true
    marker pose, from its first frame on (the object's frame is the marker's rotated: on the free
    variant they are the same frame)."""
    valid = data["marker_pose"][:, _VALID] > 0
    rows = data["marker_pose"][valid]
    p_MBo = marker_object_offset(scenario)
    R = np.array([matrix_of_quaternion(q) for q in rows[:, MEASUREMENT_QUATERNION]]).reshape(-1, 3, 3)
    p = rows[:, MEASUREMENT_POSITION] + R @ p_MBo
    return data["marker_pose_t"][valid], p, R, rows[:, MarkerMeasurement.index("t_capture")]


def held_reference(times, log_times, log_values):
    """The logged values (K, n) at ``times`` (T,) as the zero-order hold that logged them (the last sample
    at or before each time; the first one before it)."""
    index = np.clip(np.searchsorted(log_times, times, side="right") - 1, 0, len(log_times) - 1)
    return log_values[index]


def spatial_tracking_errors(scenario, data):
    """(t, position error [m] (T,), orientation error [rad] (T,), heading error [rad] (T,), reference
    positions (T, 3)) of the true free object against its reference: the 3-D distance, the angle of
    R_ref R^T and the yaw difference. A PoseTrajectory is sampled at t; a detumble's reference is the
    controller's logged one (the start position, also before the controller's first update, and once
    latched the attitude reached; while it despins the attitude has no reference: orientation and
    heading errors are then NaN)."""
    t, p, R, _ = object_pose_track(scenario, data)
    trajectory = make_spatial_trajectory(scenario.trajectory)
    if isinstance(trajectory, Detumble):
        logged = held_reference(t, data["reference_t"], data["reference"])
        mode = held_reference(t, data["controller_mode_t"], data["controller_mode"])[:, 0]
        started = np.flatnonzero(mode != MODE_TRACK)  # before its first update the reference is not set yet:
        if len(started):  # the start position is the reference from the start
            logged[:started[0]] = logged[started[0]]
        p_ref = logged[:, FREE_POSITION]
        R_ref = np.array([matrix_of_quaternion(q) for q in logged[:, FREE_QUATERNION]]).reshape(-1, 3, 3)
        held = mode == MODE_HOLD
    else:
        reference = trajectory.sample_many(t)
        p_ref, R_ref, held = reference.position, reference.rotation, np.ones(len(t), dtype=bool)
    position = np.linalg.norm(p - p_ref, axis=1)
    relative = R_ref @ np.transpose(R, (0, 2, 1))
    orientation = np.arccos(np.clip(0.5 * (np.trace(relative, axis1=1, axis2=2) - 1.0), -1.0, 1.0))
    heading = np.abs(wrap_angle(np.arctan2(R[:, 1, 0], R[:, 0, 0]) - np.arctan2(R_ref[:, 1, 0], R_ref[:, 0, 0])))
    return t, position, np.where(held, orientation, np.nan), np.where(held, heading, np.nan), p_ref


def _finite_stat(statistic, values):
    """``statistic`` over the finite ``values`` as a float (None if there are none)."""
    finite = values[np.isfinite(values)]
    return float(statistic(finite)) if len(finite) else None


def orientation_summary(orientation):
    """``orientation_error_mean_rad`` and ``orientation_error_final_rad`` of orientation errors [rad] (T,)
    (the 3-D angle; NaN where there is no reference attitude: mean over the rest, None if none)."""
    return {"orientation_error_mean_rad": _finite_stat(np.mean, orientation),
            "orientation_error_final_rad": float(orientation[-1]) if np.isfinite(orientation[-1]) else None}


def angular_rates(scenario, data):
    """(t (T-1,), |w| [rad/s] (T-1,)) of the true object: the rotation between consecutive logged true
    poses over the time between their captures, |log(R_k R_(k-1)^T)| / (t_k - t_(k-1)), at the later
    log time (a mean over about 0.1 s)."""
    t, _, R, t_capture = object_pose_track(scenario, data)
    step = np.diff(t_capture)
    moved = step > 0
    relative = R[1:] @ np.transpose(R[:-1], (0, 2, 1))
    angle = np.arccos(np.clip(0.5 * (np.trace(relative, axis1=1, axis2=2) - 1.0), -1.0, 1.0))
    return t[1:][moved], angle[moved] / step[moved]


def has_detumble(scenario):
    """True if the run is a detumble: trajectory kind "detumble", or the object starts turning."""
    return (scenario.trajectory is not None and scenario.trajectory.kind == "detumble") or bool(
        np.any(initial_spatial_velocity(scenario)[TORQUE]))


def detumble_summary(scenario, data, rate_threshold=DETUMBLE_RATE):
    """The ``detumble`` section: ``initial_rate_rad_s`` and ``final_rate_rad_s`` (|w| of the true object
    at the start and the end, ``angular_rates``), ``time_to_rate_s`` (the time after which |w| stays
    below ``rate_threshold``, 0.5 deg/s; None if it ends above), ``max_displacement_m`` and
    ``final_displacement_m`` of the object centre from where it started."""
    t, rate = angular_rates(scenario, data)
    _, p, _, _ = object_pose_track(scenario, data)
    above = np.flatnonzero(rate >= rate_threshold)
    if len(rate) == 0 or rate[-1] >= rate_threshold:
        settled = None
    else:
        settled = float(t[above[-1] + 1]) if len(above) else float(t[0])
    displacement = np.linalg.norm(p - p[0], axis=1)
    return {"initial_rate_rad_s": float(rate[0]) if len(rate) else None,
            "final_rate_rad_s": float(rate[-1]) if len(rate) else None,
            "time_to_rate_s": settled, "rate_threshold_rad_s": float(rate_threshold),
            "max_displacement_m": float(np.max(displacement)), "final_displacement_m": float(displacement[-1])}


def rig_run_summary(scenario, channels, times):
    """What a rig run's log (RunLogger channels and times) says of the tracking: the control stack's
    estimate of the object against the reference, in the rig process's clock (on the rig there is no
    truth; with the ideal sensor's 0.2 mm noise the smoothed estimate is within about 0.05 mm of it),
    and how long the coils were on; with the planar stack's logged ``wrench_gains``, the controller's
    wrench gains (``wrench_gain_summary``)."""
    from drake_eddy.signals import PLANAR_POSITION, YAW

    state = channels["estimated_state"]
    reference = make_trajectory(scenario.trajectory).sample_many(times)
    detected = np.maximum.accumulate(channels["measurement"][:, _VALID] > 0)  # from the first detection on,
    seen = np.concatenate([[False], detected[:-1]])  # after the sample that carried it (fused at the next update)
    tracked = np.all(np.isfinite(state), axis=1) & seen
    position = np.linalg.norm(state[:, PLANAR_POSITION] - reference.position, axis=1)[tracked]
    heading = np.abs(wrap_angle(state[:, YAW] - reference.yaw))[tracked]
    commands = channels["commands"].reshape(len(times), -1, 5)
    summary = {"duration_s": float(times[-1]) if len(times) else 0.0,
               "estimate_tracking": {"position_error_mean_m": float(np.mean(position)) if len(position) else None,
                                     "position_error_max_m": float(np.max(position)) if len(position) else None,
                                     "heading_error_mean_rad": float(np.mean(heading)) if len(heading) else None},
               "coils_on_fraction": float(np.mean(np.any(commands[:, :, 0] > 0, axis=1))) if len(times) else 0.0}
    if "wrench_gains" in channels and len(times):
        summary["wrench_gain"] = wrench_gain_summary({"wrench_gains_t": times,
                                                      "wrench_gains": channels["wrench_gains"]})
    return summary
