"""6-DOF reference poses: endpoints, derivatives against finite differences, bounds, leg durations."""

import numpy as np
import pytest

from drake_eddy.control.spatial_trajectories import (
    Detumble,
    PoseTrajectory,
    make_spatial_trajectory,
    pose_path,
    rpy_deg_matrix,
)
from drake_eddy.physics.geometry import rotation_vector
from drake_eddy.scenario import TrajectoryConfig

WAYPOINTS = [[0.0, 0.0, 0.0, 0, 0, 0], [0.02, 0.0, 0.01, 0, 0, 90], [0.02, 0.015, -0.01, 30, -20, 90],
             [0.0, 0.0, 0.0, 0, 0, 0]]
SPEED, ANGULAR_SPEED, ACCEL = 1e-3, 0.05, 2e-4


def path():
    return pose_path(WAYPOINTS, SPEED, ANGULAR_SPEED, ACCEL)


def test_ends_at_rest_on_the_waypoints():
    trajectory = path()
    rows = np.asarray(WAYPOINTS)
    for i, t in enumerate(trajectory.knot_times):
        sample = trajectory.sample(t)
        np.testing.assert_allclose(sample.position, rows[i, :3], atol=1e-12)
        np.testing.assert_allclose(sample.rotation, rpy_deg_matrix(rows[i, 3:]), atol=1e-12)
        for rate in (sample.velocity, sample.angular_velocity):
            np.testing.assert_allclose(rate, 0.0, atol=1e-15)
    before, after = trajectory.sample(-5.0), trajectory.sample(trajectory.duration + 5.0)
    np.testing.assert_allclose(before.position, rows[0, :3])
    np.testing.assert_allclose(after.rotation, rpy_deg_matrix(rows[-1, 3:]), atol=1e-12)


def test_rates_are_the_derivatives_of_the_pose():
    """Central differences: dp/dt = v, dv/dt = a, log(R(t + h) R(t - h)^T) / 2h = w (world frame), and
    dw/dt = alpha."""
    trajectory = path()
    t = np.linspace(0.5, trajectory.duration - 0.5, 400)
    h = 1e-3
    now, ahead, behind = trajectory.sample_many(t), trajectory.sample_many(t + h), trajectory.sample_many(t - h)
    scale = np.abs(now.velocity).max()
    np.testing.assert_allclose((ahead.position - behind.position) / (2 * h), now.velocity, atol=1e-6 * scale)
    np.testing.assert_allclose((ahead.velocity - behind.velocity) / (2 * h), now.acceleration,
                               atol=1e-4 * np.abs(now.acceleration).max())
    w = np.array([rotation_vector(a @ b.T) for a, b in zip(ahead.rotation, behind.rotation)]) / (2 * h)
    np.testing.assert_allclose(w, now.angular_velocity, atol=1e-6 * np.abs(now.angular_velocity).max())
    np.testing.assert_allclose((ahead.angular_velocity - behind.angular_velocity) / (2 * h),
                               now.angular_acceleration, atol=1e-4 * np.abs(now.angular_acceleration).max())


def test_speeds_and_accelerations_stay_within_their_bounds():
    trajectory = path()
    s = trajectory.sample_many(np.linspace(0, trajectory.duration, 5000))
    assert np.linalg.norm(s.velocity, axis=1).max() <= SPEED * (1 + 1e-9)
    assert np.linalg.norm(s.angular_velocity, axis=1).max() <= ANGULAR_SPEED * (1 + 1e-9)
    assert np.linalg.norm(s.acceleration, axis=1).max() <= ACCEL * (1 + 1e-9)
    angular_accel = ANGULAR_SPEED * ACCEL / SPEED  # the default
    assert np.linalg.norm(s.angular_acceleration, axis=1).max() <= angular_accel * (1 + 1e-9)
    # Each leg reaches one of its two limits: the slower motion sets the pace.
    for t0, t1 in zip(trajectory.knot_times[:-1], trajectory.knot_times[1:]):
        leg = trajectory.sample_many(np.linspace(t0, t1, 2001))
        v = np.linalg.norm(leg.velocity, axis=1).max() / SPEED
        w = np.linalg.norm(leg.angular_velocity, axis=1).max() / ANGULAR_SPEED
        assert max(v, w) == pytest.approx(1.0, rel=1e-6)


def test_a_long_leg_lasts_its_distance_over_its_speed_plus_one_blend():
    """20 mm at 1 mm/s (20 s) against 90 deg at 0.05 rad/s (31 s): rotation-limited, duration =
    angle / angular_speed + 2 angular_speed / angular_accel; 50 mm against 10 deg: translation-limited."""
    angle = np.pi / 2
    trajectory = pose_path([[0, 0, 0, 0, 0, 0], [0.02, 0, 0, 0, 0, 90]], SPEED, ANGULAR_SPEED, ACCEL)
    angular_accel = ANGULAR_SPEED * ACCEL / SPEED
    assert trajectory.duration == pytest.approx(angle / ANGULAR_SPEED + 2 * ANGULAR_SPEED / angular_accel)
    slow = pose_path([[0, 0, 0, 0, 0, 0], [0.05, 0, 0, 0, 0, 10]], SPEED, ANGULAR_SPEED, ACCEL)
    assert slow.duration == pytest.approx(0.05 / SPEED + 2 * SPEED / ACCEL)  # translation-limited


def test_each_leg_turns_about_one_fixed_axis_the_shortest_way():
    trajectory = pose_path([[0, 0, 0, 10, 20, 30], [0.01, 0, 0, -40, 10, 170]], SPEED, ANGULAR_SPEED, ACCEL)
    R0, R1 = rpy_deg_matrix([10, 20, 30]), rpy_deg_matrix([-40, 10, 170])
    phi = rotation_vector(R1 @ R0.T)
    assert np.linalg.norm(phi) <= np.pi
    s = trajectory.sample_many(np.linspace(0.1, trajectory.duration - 0.1, 50))
    for R, w in zip(s.rotation, s.angular_velocity):
        turned = rotation_vector(R @ R0.T)
        np.testing.assert_allclose(np.cross(turned, phi), 0.0, atol=1e-12)
        assert turned @ phi >= 0
        np.testing.assert_allclose(np.cross(w, phi), 0.0, atol=1e-15)


def test_quaternions_are_the_rotations():
    from drake_eddy.physics.geometry import matrix_of_quaternion

    samples = path().sample_many(np.linspace(0.0, path().duration, 7))
    for q, R in zip(samples.quaternion, samples.rotation):
        np.testing.assert_allclose(matrix_of_quaternion(q), R, atol=1e-12)
    one = path().sample(3.0)
    np.testing.assert_allclose(matrix_of_quaternion(one.quaternion), one.rotation, atol=1e-12)


def test_hold_and_the_scenario_kinds():
    hold = make_spatial_trajectory(TrajectoryConfig(kind="pose_hold", position=[0.01, 0.0, -0.02],
                                                    rpy_deg=[0.0, 20.0, 0.0], duration=30.0))
    s = hold.sample_many(np.array([0.0, 10.0, 50.0]))
    np.testing.assert_allclose(s.position, [[0.01, 0.0, -0.02]] * 3)
    np.testing.assert_allclose(s.rotation[1], rpy_deg_matrix([0, 20, 0]))
    np.testing.assert_array_equal(s.velocity, 0)
    assert hold.duration == 30.0
    level = make_spatial_trajectory(TrajectoryConfig(kind="pose_hold", position=[0, 0, 0]))
    np.testing.assert_array_equal(level.sample(1.0).rotation, np.eye(3))
    spun = make_spatial_trajectory(TrajectoryConfig(kind="detumble"))
    assert isinstance(spun, Detumble) and spun.position is None
    at = make_spatial_trajectory(TrajectoryConfig(kind="detumble", position=[0.0, 0.01, 0.0]))
    np.testing.assert_array_equal(at.position, [0.0, 0.01, 0.0])
    path_config = TrajectoryConfig(kind="pose_path", waypoints=WAYPOINTS, speed=SPEED, angular_speed=ANGULAR_SPEED,
                                   max_acceleration=ACCEL)
    assert make_spatial_trajectory(path_config).duration == pytest.approx(path().duration)


@pytest.mark.parametrize("call, name", [
    (lambda: pose_path([[0, 0, 0, 0, 0]], SPEED, ANGULAR_SPEED, ACCEL), "waypoints"),
    (lambda: pose_path([[0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0]], SPEED, ANGULAR_SPEED, ACCEL), "distinct"),
    (lambda: pose_path(WAYPOINTS, -1.0, ANGULAR_SPEED, ACCEL), "speed"),
    (lambda: pose_path(WAYPOINTS, SPEED, 0.0, ACCEL), "angular_speed"),
    (lambda: pose_path([[0, 0, np.nan, 0, 0, 0], [1, 0, 0, 0, 0, 0]], SPEED, ANGULAR_SPEED, ACCEL), "waypoints"),
    (lambda: PoseTrajectory.hold([0, 0], np.eye(3), 1.0), "position"),
    (lambda: PoseTrajectory.hold([0, 0, 0], 2 * np.eye(3), 1.0), "rotation"),
    (lambda: PoseTrajectory.hold([0, 0, 0], np.eye(3), -1.0), "duration"),
    (lambda: make_spatial_trajectory(TrajectoryConfig(kind="pose_hold")), "position"),
    (lambda: make_spatial_trajectory(TrajectoryConfig(kind="square")), "kind"),
])
def test_bad_input_names_the_argument(call, name):
    with pytest.raises(ValueError, match=name):
        call()
