"""Where a stopped or paused trajectory resumes: the reference time nearest the object (pure numpy).

When the operator stops the coils (or pauses the reference) the reference clock is held at tau_hold; the
object drifts meanwhile (with the coils off, the raft coasts on under water drag: at 0.5 mm/s and a drag
time constant of about 10 s, some 5 mm along the edge) or is moved by hand. Resuming at tau_hold would
pull the object back to where it was; resuming at the clock that ran on would chase a reference that
left without it. ``nearest_reference_time`` instead picks the time on the trajectory, within a window
around tau_hold, whose pose is nearest the object's estimated pose, so that the trajectory continues
from where the object is.
"""

import numpy as np

from drake_eddy.physics.checks import check_positive
from drake_eddy.physics.geometry import wrap_angle
from drake_eddy.signals import OperatorClock, ReferenceClock

RESUME_WINDOW_S = 120.0
"""Default half-width [s] of the window searched around the held reference time (on the square at
0.5 mm/s, 60 mm of path either way, more than a corner's 78 s turn in place)."""
YAW_LENGTH_M = 0.085
"""Default length [m] that weighs a yaw difference against a position difference: the raft's radius (a
yaw error of 1 rad moves its rim by this much)."""
SEARCH_STEP_S = 0.05
"""Default spacing [s] of the times compared (at 0.5 mm/s, 25 um of path)."""
TIE_M = 1e-9
"""Poses within this distance [m] of the nearest are ties (equal but for rounding); of those, the time
closest to tau_hold wins (a hold is the same pose for a whole interval)."""


def nearest_reference_time(trajectory, pose, tau_hold, window=RESUME_WINDOW_S, yaw_length=YAW_LENGTH_M,
                           step=SEARCH_STEP_S):
    """The reference time [s] in [tau_hold - window, tau_hold + window] (clamped to [0, duration]) whose
    trajectory pose is nearest ``pose``.

    ``trajectory``: a control.trajectories.PlanarTrajectory. ``pose``: the object's [x, y, yaw] (m, m,
    rad; world; further entries, e.g. velocities, are ignored). Distance: sqrt(|p_ref - p|^2 +
    (``yaw_length`` wrap(yaw_ref - yaw))^2) [m], compared on a grid of ``step`` [s] (tau_hold itself is
    always a candidate); among the times within TIE_M of the nearest, the one closest to ``tau_hold``.
    A non-finite pose returns ``tau_hold`` unchanged (no estimate: resume where the reference was held).
    """
    tau_hold = float(tau_hold)
    if not np.isfinite(tau_hold):
        raise ValueError(f"tau_hold must be finite, got {tau_hold!r}")
    check_positive("window", window, allow_zero=True)
    check_positive("yaw_length", yaw_length, allow_zero=True)
    check_positive("step", step)
    pose = np.asarray(pose, dtype=float).reshape(-1)
    if pose.size < 3:
        raise ValueError(f"pose must hold [x, y, yaw], got {pose.size} values")
    if not np.all(np.isfinite(pose[:3])):
        return tau_hold
    low = max(0.0, tau_hold - window)
    high = min(trajectory.duration, tau_hold + window)
    if high < low:  # tau_hold beyond the end (the trajectory is over): nothing to search
        return tau_hold
    count = int(np.floor((high - low) / step)) + 1
    times = np.union1d(low + step * np.arange(count), [min(max(tau_hold, low), high), high])
    samples = trajectory.sample_many(times)
    distance = np.hypot(np.linalg.norm(samples.position - pose[:2], axis=1),
                        yaw_length * wrap_angle(samples.yaw - pose[2]))
    ties = distance <= distance.min() + TIE_M
    candidates = times[ties]
    return float(candidates[np.argmin(np.abs(candidates - tau_hold))])


def reference_clock(clock, t):
    """The signals.ReferenceClock [tau [s], rate] at time ``t`` [s] of a signals.OperatorClock ``clock``
    (a namedview or its 4 values): the held time at rate 0 while stopped or paused (a held reference is
    at rest), else tau = t - clock_offset at rate 1. The one formula of the operator's panel and of its
    replay, so both give the same tau to the bit."""
    clock = OperatorClock(np.asarray(clock, dtype=float))
    result = ReferenceClock.Zero()
    if clock.stopped or clock.paused:
        result.time, result.rate = clock.held_time, 0.0
    else:
        result.time, result.rate = t - clock.clock_offset, 1.0
    return result
