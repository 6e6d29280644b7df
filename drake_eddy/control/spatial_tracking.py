"""The 6-DOF tracking law for the free object: pose errors on SE(3), PD plus feed-forward through the
believed mass and full inertia, and the detumble latch (pure numpy; physics.md section 9, issue 14).

Frames: world W; the object's body frame B at its centre (its centre of mass), orientation R_WB. The
state is (p, R, w, v): position p [m], R = R_WB, w = w_WB [rad/s] and the centre's velocity v [m/s]
(world); a reference is a spatial_trajectories.PoseReference. Wrenches are Drake SpatialForce
[tau; f], world frame, torque about the object centre.

Errors on SE(3): the pose error X_ref X^-1 taken about the object centre, split into its rotation and
its translation there: e_R = log(R_ref R^T) (the world-frame rotation vector that turns the object onto
the reference, R_ref = exp([e_R]x) R, |e_R| <= pi the geodesic angle) and e_p = p_ref - p. (The
translation part of the SE(3) logarithm would mix e_R into e_p through a lever arm about the world
origin; about the centre of mass the rigid body's dynamics split into m a = f and the Euler equation,
so the errors are taken where they separate.) With d/dt e_R = w_ref - w to first order in e_R,

    f   = m (a_ref + kp e_p + kd (v_ref - v))
    tau = I_W alpha + w x (I_W w),   alpha = alpha_ref + kp_R e_R + kd_R (w_ref - w),   I_W = R I_B R^T

the Euler equation I_W dw/dt + w x (I_W w) = tau inverted for the wanted alpha: the feed-forward of the
reference's accelerations and the gyroscopic term (zero for a sphere, whose I is isotropic). Gains from
natural frequencies [rad/s] and a damping ratio: kp = omega^2, kd = 2 zeta omega, per loop.
"""

from dataclasses import dataclass

import numpy as np

from drake_eddy.control.spatial_trajectories import PoseReference
from drake_eddy.physics.geometry import matrix_of_quaternion, quaternion_of_matrix, rotation_vector


@dataclass(frozen=True)
class SpatialGains:
    """PD gains: ``kp`` [s^-2], ``kd`` [s^-1] of the position loop, ``kp_rot`` [s^-2], ``kd_rot`` [s^-1] of
    the attitude loop."""
    kp: float
    kd: float
    kp_rot: float
    kd_rot: float

    @staticmethod
    def of_bandwidths(position_bandwidth, attitude_bandwidth, damping_ratio=1.0):
        """kp = omega^2, kd = 2 zeta omega per loop (natural frequencies [rad/s], damping ratio zeta)."""
        return SpatialGains(position_bandwidth**2, 2.0 * damping_ratio * position_bandwidth,
                            attitude_bandwidth**2, 2.0 * damping_ratio * attitude_bandwidth)


def pose_error(p_ref, R_ref, p, R):
    """(e_p (3,) [m], e_R (3,) [rad]): e_p = p_ref - p and e_R = log(R_ref R^T), world frame (module
    docstring): the translation and the rotation that take the object's pose (p, R) onto (p_ref, R_ref)."""
    return np.asarray(p_ref, dtype=float) - np.asarray(p, dtype=float), rotation_vector(
        np.asarray(R_ref, dtype=float) @ np.asarray(R, dtype=float).T)


def spatial_tracking_wrench(reference, p, R, w, v, mass, inertia_B, gains):
    """The desired wrench [tau; f] (6,) (module docstring) for the PoseReference ``reference`` at one time,
    the object's state (p, R, w, v), the believed ``mass`` [kg] and inertia ``inertia_B`` (3, 3)
    [kg m^2] about the centre in the body frame, and SpatialGains ``gains``."""
    w, v = np.asarray(w, dtype=float), np.asarray(v, dtype=float)
    e_p, e_R = pose_error(reference.position, reference.rotation, p, R)
    accel = reference.acceleration + gains.kp * e_p + gains.kd * (reference.velocity - v)
    alpha = reference.angular_acceleration + gains.kp_rot * e_R + gains.kd_rot * (reference.angular_velocity - w)
    I_W = R @ np.asarray(inertia_B, dtype=float) @ R.T
    return np.concatenate([I_W @ alpha + np.cross(w, I_W @ w), mass * accel])  # [tau; f]


MODE_TRACK, MODE_DESPIN, MODE_HOLD = 0, 1, 2
"""Controller modes: tracking a PoseTrajectory; detumble despinning; detumble holding the latched attitude."""

LATCH_SIZE = 10
"""The detumble latch (10): [mode, slow_since [s] (-1: not slow), p (3) [m], q (4)]."""
_MODE, _SLOW, _P, _Q = 0, 1, slice(2, 5), slice(5, 9)


def detumble_latch_start():
    """The latch before the object is first seen: mode MODE_TRACK (not started)."""
    latch = np.zeros(LATCH_SIZE)
    latch[_SLOW], latch[_Q.start] = -1.0, 1.0
    return latch


def detumble_step(latch, p, R, w, t, position, rate_threshold, dwell):
    """The next latch (LATCH_SIZE,) after a fresh estimate (position ``p`` [m], orientation ``R``, angular
    velocity ``w`` [rad/s]) at time ``t`` [s].

    Not started: start despinning, holding ``position`` (3,) [m] (None: the estimate's). Despinning: the
    attitude is latched (mode MODE_HOLD, the estimate's orientation) once |w| stayed below
    ``rate_threshold`` [rad/s] for ``dwell`` [s]; the latch is then kept for good."""
    latch = np.array(latch, dtype=float)
    if latch[_MODE] == MODE_TRACK:
        latch[_MODE], latch[_SLOW] = MODE_DESPIN, -1.0
        latch[_P] = p if position is None else np.asarray(position, dtype=float)
    if latch[_MODE] == MODE_DESPIN:
        if np.linalg.norm(w) < rate_threshold:
            latch[_SLOW] = t if latch[_SLOW] < 0 else latch[_SLOW]
            if t - latch[_SLOW] >= dwell:
                latch[_MODE], latch[_Q] = MODE_HOLD, quaternion_of_matrix(R)
        else:
            latch[_SLOW] = -1.0
    return latch


def detumble_reference(latch, R):
    """The PoseReference of the latch (at rest at the latched position): while despinning the attitude
    is the estimate's own ``R`` (no attitude error: only the rate is fed back), once held the latched
    one."""
    rotation = matrix_of_quaternion(latch[_Q]) if latch[_MODE] == MODE_HOLD else R
    zero = np.zeros(3)
    return PoseReference(position=np.array(latch[_P]), velocity=zero, acceleration=zero, rotation=rotation,
                         angular_velocity=zero, angular_acceleration=zero)


def latch_mode(latch):
    """The mode (MODE_TRACK, MODE_DESPIN or MODE_HOLD) of a detumble latch."""
    return int(latch[_MODE])



def latch_pose(latch):
    """(p (3,) [m], R (3, 3)): the latch's position and latched orientation."""
    return np.array(latch[_P]), matrix_of_quaternion(latch[_Q])
