"""What a run's logs say: tracking errors, the estimate's convergence and the run summary (pure numpy).

``data`` is a run's log as ``run_experiment`` writes it to ``log.npz``: for every logged signal NAME an
array ``NAME`` (T, size) and its sample times ``NAME_t`` (T,). Signal layouts are drake_eddy.signals';
``marker_pose`` is the noise-free marker pose (MarkerMeasurement layout, valid from its first frame).
"""

import numpy as np

from drake_eddy.control.trajectories import make_trajectory
from drake_eddy.physics.geometry import matrix_of_quaternion, wrap_angle, yaw_of_quaternions
from drake_eddy.realism import true_object_offset_in_marker
from drake_eddy.rig import object_parameters
from drake_eddy.signals import (
    FORCE,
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
    p_MBo = true_object_offset_in_marker(scenario)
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


def estimate_summary(scenario, data):
    """Final estimate, truth, the time the radius estimate first comes within 2% of the truth and the
    time after which it stays there (both from the last radius step, if any; None: never); from that
    first time on, the fraction of the time it is within 2% and its largest relative error."""
    radius_index, conductivity_index = ObjectParameters.index("radius"), ObjectParameters.index("conductivity")
    t, estimate = data["object_parameters_t"], data["object_parameters"]
    truth = true_radius(scenario, t)
    start = scenario.object.radius_step_time or 0.0
    relative = estimate[:, radius_index] / truth - 1.0
    inside = np.abs(relative) <= 0.02
    after = t >= start
    settled = None
    if inside[-1] and np.any(after):
        outside = np.flatnonzero(after & ~inside)
        settled = float(t[outside[-1] + 1] - start) if len(outside) else float(t[after][0] - start)
    first = np.flatnonzero(after & inside)
    since = slice(first[0], None) if len(first) else slice(0, 0)
    return {"radius_final_m": float(estimate[-1, radius_index]), "radius_true_m": float(truth[-1]),
            "time_to_2pct_s": settled, "time_to_2pct_first_s": float(t[first[0]] - start) if len(first) else None,
            "fraction_within_2pct_after_first": float(np.mean(inside[since])) if len(first) else None,
            "radius_error_max_after_first": float(np.max(np.abs(relative[since]))) if len(first) else None,
            "conductivity_final": float(estimate[-1, conductivity_index]),
            "conductivity_true": float(object_parameters(scenario)[1])}


def coil_switches(coil):
    """The number of coil switches in a sequence of active coils (allocation info's ``coil`` per control
    step, -1 when all are off): changes of the active coil between consecutive steps with a coil on (a
    coil switching off and the same one on again is no switch)."""
    on = np.asarray(coil, dtype=float)
    on = on[on >= 0]
    return int(np.count_nonzero(on[1:] != on[:-1]))


def summarize(scenario, data, wall_time_s):
    """The run's summary (summary.json): the scenario's kind, times, the raft's motion, the largest
    eddy-current wrench and, in closed loop, the tracking errors, the allocator and the estimate."""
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
        _, position, heading, _ = tracking_errors(scenario, data)
        info = data["allocation_info"]
        solved = info[:, AllocationInfo.index("coil")] >= 0
        solve_times = info[solved, AllocationInfo.index("solve_time")]
        summary["tracking"] = {
            "position_error_mean_m": float(np.mean(position)),
            "position_error_rms_m": float(np.sqrt(np.mean(position**2))),
            "position_error_max_m": float(np.max(position)),
            "position_error_final_m": float(position[-1]),
            "heading_error_mean_rad": float(np.mean(heading)),
            "heading_error_max_rad": float(np.max(heading)),
            # counted on the log samples (log_period <= 0.1 s: every step at the default 0.2 s control period)
            "coil_switches_per_minute": coil_switches(info[:, AllocationInfo.index("coil")])
            / (float(data["allocation_info_t"][-1] - data["allocation_info_t"][0]) / 60.0)
            if len(info) > 1 else 0.0,
        }
        if scenario.controller.adaptive is not None:
            summary["estimate"] = estimate_summary(scenario, data)
        summary["allocator"] = {
            "method": scenario.controller.allocator,
            "solve_time_median_s": float(np.median(solve_times)) if np.any(solved) else None,
            "active_fraction": float(np.mean(solved)),
        }
    return summary


def rig_run_summary(scenario, channels, times):
    """What a rig run's log (RunLogger channels and times) says of the tracking: the control stack's
    estimate of the object against the reference, in the rig process's clock (on the rig there is no
    truth; with the ideal sensor's 0.2 mm noise the smoothed estimate is within about 0.05 mm of it),
    and how long the coils were on."""
    from drake_eddy.signals import PLANAR_POSITION, YAW

    state = channels["estimated_state"]
    reference = make_trajectory(scenario.trajectory).sample_many(times)
    detected = np.maximum.accumulate(channels["measurement"][:, _VALID] > 0)  # from the first detection on,
    seen = np.concatenate([[False], detected[:-1]])  # after the sample that carried it (fused at the next update)
    tracked = np.all(np.isfinite(state), axis=1) & seen
    position = np.linalg.norm(state[:, PLANAR_POSITION] - reference.position, axis=1)[tracked]
    heading = np.abs(wrap_angle(state[:, YAW] - reference.yaw))[tracked]
    commands = channels["commands"].reshape(len(times), -1, 5)
    return {"duration_s": float(times[-1]) if len(times) else 0.0,
            "estimate_tracking": {"position_error_mean_m": float(np.mean(position)) if len(position) else None,
                                  "position_error_max_m": float(np.max(position)) if len(position) else None,
                                  "heading_error_mean_rad": float(np.mean(heading)) if len(heading) else None},
            "coils_on_fraction": float(np.mean(np.any(commands[:, :, 0] > 0, axis=1))) if len(times) else 0.0}
