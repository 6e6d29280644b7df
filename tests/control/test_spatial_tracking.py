"""The 6-DOF tracking law against independent math: a known rotation error, the small-error
linearisation, Drake's inverse dynamics of a free body (feed-forward and gyroscopic term), rotation
equivariance, and the detumble latch."""

import numpy as np
import pytest

from drake_eddy.control.spatial_tracking import (
    MODE_DESPIN,
    MODE_HOLD,
    MODE_TRACK,
    SpatialGains,
    detumble_latch_start,
    detumble_reference,
    detumble_step,
    latch_mode,
    pose_error,
    spatial_tracking_wrench,
)
from drake_eddy.control.spatial_trajectories import PoseReference
from drake_eddy.physics.geometry import exp_rotation, rpy_matrix
from drake_eddy.physics.mass_model import believed_rigid_body

GAINS = SpatialGains.of_bandwidths(0.2, 0.3, 0.9)
MASS = 0.3
INERTIA = np.array([[5e-5, 1e-6, 0.0], [1e-6, 7e-5, -2e-6], [0.0, -2e-6, 9e-5]])  # not isotropic


def free_state(p, R, w, v):
    """The state tuple (p, R, w, v) of the law (R as given, its quaternion not used)."""
    return (np.asarray(p, float), np.asarray(R, float), np.asarray(w, float), np.asarray(v, float))


def reference(p, R, v=(0, 0, 0), a=(0, 0, 0), w=(0, 0, 0), alpha=(0, 0, 0)):
    f = lambda x: np.asarray(x, dtype=float)  # noqa: E731
    return PoseReference(position=f(p), velocity=f(v), acceleration=f(a), rotation=f(R), angular_velocity=f(w),
                         angular_acceleration=f(alpha))


def test_gains_from_bandwidths():
    assert (GAINS.kp, GAINS.kd, GAINS.kp_rot, GAINS.kd_rot) == pytest.approx((0.04, 0.36, 0.09, 0.54))


def test_a_known_rotation_error():
    """The reference is the body turned 30 deg about the world axis u: e_R = 30 deg u, whatever the
    body's attitude; at rest the torque is I_W kp_R e_R and the force zero."""
    R = rpy_matrix([0.3, -0.5, 1.2])
    u = np.array([1.0, 2.0, -2.0]) / 3.0
    R_ref = exp_rotation(np.radians(30) * u) @ R
    e_p, e_R = pose_error([0.01, 0, 0], R_ref, [0, 0, 0], R)
    np.testing.assert_allclose(e_R, np.radians(30) * u, atol=1e-12)
    np.testing.assert_allclose(e_p, [0.01, 0, 0])
    wrench = spatial_tracking_wrench(reference([0, 0, 0], R_ref), *free_state(np.zeros(3), R, np.zeros(3), np.zeros(3)),
                                     MASS, INERTIA, GAINS)
    I_W = R @ INERTIA @ R.T
    np.testing.assert_allclose(wrench[:3], I_W @ (GAINS.kp_rot * np.radians(30) * u), rtol=1e-12)
    np.testing.assert_allclose(wrench[3:], 0.0, atol=1e-18)
    # A half turn less a little is still the short way: the error angle is the geodesic one, <= pi.
    e_far = pose_error(np.zeros(3), exp_rotation(np.radians(179) * u) @ R, np.zeros(3), R)[1]
    assert np.linalg.norm(e_far) == pytest.approx(np.radians(179))


def test_small_errors_linearise_to_the_pd_law():
    """R = exp([d]x) R_ref with |d| = 1e-6: e_R = -d to second order; the wrench is then linear in the
    errors, -I_W (kp_R d + kd_R dw) and -m (kp dp + kd dv), up to second-order terms (the gyroscopic
    w x I w of the 1e-6 rad/s rate error)."""
    rng = np.random.default_rng(3)
    R_ref = rpy_matrix(rng.normal(size=3))
    d, dw, dp, dv = (1e-6 * rng.normal(size=3) for _ in range(4))
    R = exp_rotation(d) @ R_ref
    state = free_state(np.array([0.1, 0, 0]) + dp, R, dw, dv)
    wrench = spatial_tracking_wrench(reference([0.1, 0, 0], R_ref), *state, MASS, INERTIA, GAINS)
    I_W = R @ INERTIA @ R.T
    linear_tau = -I_W @ (GAINS.kp_rot * d + GAINS.kd_rot * dw)
    np.testing.assert_allclose(wrench[:3], linear_tau, rtol=0, atol=1e-5 * np.abs(linear_tau).max())
    np.testing.assert_allclose(wrench[3:], -MASS * (GAINS.kp * dp + GAINS.kd * dv), rtol=1e-9)


def test_on_the_reference_the_wrench_is_the_inverse_dynamics_of_the_free_body():
    """No error, a spinning body: the wrench is what Drake's inverse dynamics needs for the reference's
    accelerations (a free body's generalized forces are [tau; f] at its centre in the world):
    I_W alpha + w x I_W w and m a; the gyroscopic part is not zero for this inertia."""
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.multibody.math import SpatialVelocity
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import MultibodyForces, RotationalInertia, SpatialInertia

    plant = MultibodyPlant(time_step=0.0)
    plant.mutable_gravity_field().set_gravity_vector([0, 0, 0])
    body = plant.AddRigidBody("object", SpatialInertia.MakeFromCentralInertia(
        MASS, np.zeros(3), RotationalInertia(INERTIA[0, 0], INERTIA[1, 1], INERTIA[2, 2], INERTIA[0, 1],
                                             INERTIA[0, 2], INERTIA[1, 2])))
    plant.Finalize()
    context = plant.CreateDefaultContext()
    R, p = rpy_matrix([0.4, 0.2, -0.7]), np.array([0.01, -0.02, 0.03])
    w, v = np.array([0.3, -0.2, 0.5]), np.array([1e-3, 0.0, -2e-3])
    alpha, a = np.array([0.05, 0.1, -0.02]), np.array([1e-4, -2e-4, 3e-4])
    plant.SetFreeBodyPose(context, body, RigidTransform(RotationMatrix(R), p))
    plant.SetFreeBodySpatialVelocity(context, body, SpatialVelocity(w=w, v=v))
    tau_id = plant.CalcInverseDynamics(context, np.concatenate([alpha, a]), MultibodyForces(plant))
    wrench = spatial_tracking_wrench(reference(p, R, v, a, w, alpha), *free_state(p, R, w, v), MASS, INERTIA, GAINS)
    np.testing.assert_allclose(wrench, tau_id, rtol=1e-10, atol=1e-18)
    I_W = R @ INERTIA @ R.T
    assert np.linalg.norm(np.cross(w, I_W @ w)) > 0.05 * np.linalg.norm(I_W @ alpha)


def test_rotating_the_world_rotates_the_wrench():
    rng = np.random.default_rng(5)
    R, R_ref = rpy_matrix(rng.normal(size=3)), rpy_matrix(rng.normal(size=3))
    p, p_ref, w, v = (rng.normal(size=3) * s for s in (0.01, 0.01, 0.3, 1e-3))
    base = spatial_tracking_wrench(reference(p_ref, R_ref, w=0.1 * w), *free_state(p, R, w, v), MASS, INERTIA, GAINS)
    Q = rpy_matrix([0.7, -0.1, 2.0])
    turned = spatial_tracking_wrench(reference(Q @ p_ref, Q @ R_ref, w=0.1 * Q @ w),
                                     *free_state(Q @ p, Q @ R, Q @ w, Q @ v), MASS, INERTIA, GAINS)
    np.testing.assert_allclose(turned[:3], Q @ base[:3], rtol=1e-9, atol=1e-20)
    np.testing.assert_allclose(turned[3:], Q @ base[3:], rtol=1e-9, atol=1e-20)


def test_believed_rigid_body_of_a_sphere():
    mass, inertia = believed_rigid_body(0.02, 8960.0)
    assert mass == pytest.approx(4 / 3 * np.pi * 0.02**3 * 8960.0)
    np.testing.assert_allclose(inertia, 0.4 * mass * 0.02**2 * np.eye(3))


def test_detumble_latch():
    """Despin with the rate fed back and the attitude free; latch the attitude after |w| stayed below
    the threshold for the dwell; keep it for good."""
    R0 = rpy_matrix([0.1, 0.2, 0.3])
    latch = detumble_latch_start()
    assert latch_mode(latch) == MODE_TRACK
    spinning = free_state([0.01, 0, 0], R0, [0, 0.3, 0], np.zeros(3))
    latch = detumble_step(latch, *spinning[:3], 0.0, None, np.radians(0.2), 2.0)
    assert latch_mode(latch) == MODE_DESPIN
    ref = detumble_reference(latch, spinning[1])
    np.testing.assert_allclose(ref.position, [0.01, 0, 0])
    np.testing.assert_allclose(ref.rotation, R0)  # no attitude error while despinning
    wrench = spatial_tracking_wrench(ref, *spinning, MASS, INERTIA, GAINS)
    I_W = R0 @ INERTIA @ R0.T
    w = np.array([0, 0.3, 0])
    np.testing.assert_allclose(wrench[:3], -GAINS.kd_rot * I_W @ w + np.cross(w, I_W @ w), rtol=1e-10)
    slow_R = rpy_matrix([0.5, 0.2, 0.3])
    slow = free_state([0.012, 0, 0], slow_R, [0, 1e-3, 0], np.zeros(3))
    latch = detumble_step(latch, *slow[:3], 10.0, None, np.radians(0.2), 2.0)
    latch = detumble_step(latch, *slow[:3], 11.9, None, np.radians(0.2), 2.0)
    assert latch_mode(latch) == MODE_DESPIN
    blip = detumble_step(latch, *spinning[:3], 11.95, None, np.radians(0.2), 2.0)  # a fast sample resets the dwell
    assert latch_mode(detumble_step(blip, *slow[:3], 12.1, None, np.radians(0.2), 2.0)) == MODE_DESPIN
    latch = detumble_step(latch, *slow[:3], 12.0, None, np.radians(0.2), 2.0)
    assert latch_mode(latch) == MODE_HOLD
    later = detumble_step(latch, *spinning[:3], 20.0, None, np.radians(0.2), 2.0)
    assert latch_mode(later) == MODE_HOLD
    held = detumble_reference(later, spinning[1])
    np.testing.assert_allclose(held.rotation, slow_R, atol=1e-12)
    np.testing.assert_allclose(held.position, [0.01, 0, 0])  # where it started, not where it drifted
    given = detumble_step(detumble_latch_start(), *spinning[:3], 0.0, [0.0, 0.0, -0.05], np.radians(0.2), 2.0)
    np.testing.assert_allclose(detumble_reference(given, spinning[1]).position, [0.0, 0.0, -0.05])
