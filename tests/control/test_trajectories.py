"""Tests of the planar reference trajectories: calculus, limits, continuity and the paper's shapes."""

import numpy as np
import pytest

from drake_eddy.control.trajectories import (
    BLOCK_U_SPEED,
    BLOCK_U_VERTICES,
    PlanarTrajectory,
    ReferenceSample,
    block_u,
    block_u_duration,
    hold,
    square,
    wrap_angle,
)

FAST = dict(speed=0.02, yaw_rate=0.3, max_acceleration=0.05)  # quick moves, so tests stay cheap


def random_path(seed, n=7):
    """Random waypoints with some edges shorter than the two blends (2 v^2 / a = 0.016 m)."""
    rng = np.random.default_rng(seed)
    steps = rng.normal(size=(n - 1, 2)) * rng.choice([0.004, 0.05], size=(n - 1, 1))
    return np.vstack([[0.0, 0.0], np.cumsum(steps, axis=0)])


def trajectories():
    return {
        "square": square((0.1, -0.2), 0.1, **FAST, start_heading=0.7),
        "square_cw": square((0.0, 0.0), 0.05, **FAST, start_heading=-2.0, clockwise=True),
        "block_u": block_u((0.0, 0.0), 0.2, heading=1.0, **FAST),
        "facing": PlanarTrajectory.from_waypoints(random_path(1), **FAST, initial_yaw=3.0, final_yaw=-3.0),
        "constant": PlanarTrajectory.from_waypoints(random_path(2), **FAST, heading=-0.4),
    }


TRAJECTORIES = trajectories()
CASES = sorted(TRAJECTORIES)


def times_away_from_knots(trajectory, count, margin, seed=0):
    rng = np.random.default_rng(seed)
    t = rng.uniform(0.0, trajectory.duration, size=4 * count)
    distance = np.min(np.abs(t[:, None] - trajectory.knot_times[None, :]), axis=1)
    return t[distance > margin][:count]


def central_difference(trajectory, t, h):
    plus, minus = trajectory.sample_many(t + h), trajectory.sample_many(t - h)
    return plus, minus


@pytest.mark.parametrize("name", CASES)
class TestCalculus:
    H = 1e-4  # [s]

    def test_velocity_is_derivative_of_position(self, name):
        trajectory = TRAJECTORIES[name]
        t = times_away_from_knots(trajectory, 400, 10 * self.H)
        ref = trajectory.sample_many(t)
        plus, minus = central_difference(trajectory, t, self.H)
        np.testing.assert_allclose((plus.position - minus.position) / (2 * self.H), ref.velocity,
                                   rtol=0, atol=1e-8)
        np.testing.assert_allclose((plus.yaw - minus.yaw) / (2 * self.H), ref.yaw_rate, rtol=0, atol=1e-8)

    def test_acceleration_is_derivative_of_velocity(self, name):
        trajectory = TRAJECTORIES[name]
        t = times_away_from_knots(trajectory, 400, 10 * self.H, seed=1)
        ref = trajectory.sample_many(t)
        plus, minus = central_difference(trajectory, t, self.H)
        # The jerk jumps where a blend meets the cruise (acceleration itself is continuous there), so a
        # difference straddling that point errs by up to h * max|jerk| (max|jerk| = pi A / T_r).
        np.testing.assert_allclose((plus.velocity - minus.velocity) / (2 * self.H), ref.acceleration,
                                   rtol=0, atol=1e-4 * 0.2)
        np.testing.assert_allclose((plus.yaw_rate - minus.yaw_rate) / (2 * self.H), ref.yaw_acceleration,
                                   rtol=0, atol=1e-4 * 3.0)

    def test_integrated_acceleration_gives_velocity_and_position(self, name):
        """Independent of the closed forms: trapezoid-integrate a and v from rest at the start."""
        trajectory = TRAJECTORIES[name]
        t = np.linspace(0.0, trajectory.duration, 200001)
        ref = trajectory.sample_many(t)
        dt = t[1] - t[0]

        def integrate(rate, start):
            steps = 0.5 * (rate[1:] + rate[:-1]) * dt
            return start + np.concatenate([np.zeros((1,) + rate.shape[1:]), np.cumsum(steps, axis=0)])

        velocity = integrate(ref.acceleration, ref.velocity[0])
        np.testing.assert_allclose(velocity, ref.velocity, rtol=0, atol=1e-7)
        np.testing.assert_allclose(integrate(ref.velocity, ref.position[0]), ref.position, rtol=0, atol=1e-7)
        np.testing.assert_allclose(integrate(ref.yaw_rate, ref.yaw[0]), ref.yaw, rtol=0, atol=1e-6)

    def test_continuous_across_knots(self, name):
        trajectory = TRAJECTORIES[name]
        knots = trajectory.knot_times
        eps = 1e-7
        before, at, after = (trajectory.sample_many(knots + d) for d in (-eps, 0.0, eps))
        for field, tol in (("position", 1e-9), ("velocity", 1e-7), ("acceleration", 1e-6),
                           ("yaw", 1e-9), ("yaw_rate", 1e-7), ("yaw_acceleration", 1e-6)):
            for other in (before, after):
                np.testing.assert_allclose(getattr(other, field), getattr(at, field), rtol=0, atol=tol,
                                           err_msg=field)
        # At rest at every knot, so the feed-forward is zero there.
        np.testing.assert_allclose(at.velocity, 0.0, atol=1e-15)
        np.testing.assert_allclose(at.yaw_rate, 0.0, atol=1e-15)
        np.testing.assert_allclose(at.acceleration, 0.0, atol=1e-15)

    def test_no_yaw_jumps_anywhere(self, name):
        trajectory = TRAJECTORIES[name]
        ref = trajectory.sample_many(np.linspace(0.0, trajectory.duration, 20001))
        max_step = FAST["yaw_rate"] * trajectory.duration / 20000
        assert np.max(np.abs(np.diff(ref.yaw))) <= max_step + 1e-12

    def test_limits(self, name):
        trajectory = TRAJECTORIES[name]
        ref = trajectory.sample_many(np.linspace(-1.0, trajectory.duration + 1.0, 50001))
        tol = 1e-12
        assert np.max(np.linalg.norm(ref.velocity, axis=1)) <= FAST["speed"] + tol
        assert np.max(np.linalg.norm(ref.acceleration, axis=1)) <= FAST["max_acceleration"] + tol
        assert np.max(np.abs(ref.yaw_rate)) <= FAST["yaw_rate"] + tol
        default_yaw_acceleration = FAST["yaw_rate"] * FAST["max_acceleration"] / FAST["speed"]
        assert np.max(np.abs(ref.yaw_acceleration)) <= default_yaw_acceleration + tol

    def test_moves_are_straight_and_turns_in_place(self, name):
        trajectory = TRAJECTORIES[name]
        knots = trajectory.knot_times
        for kind, t0, t1 in zip(trajectory.segment_kinds, knots[:-1], knots[1:]):
            ref = trajectory.sample_many(np.linspace(t0, t1, 101))
            if kind == "move":
                np.testing.assert_allclose(ref.yaw, ref.yaw[0], atol=1e-15)
                chord = ref.position[-1] - ref.position[0]
                normal = np.array([-chord[1], chord[0]]) / np.linalg.norm(chord)
                np.testing.assert_allclose((ref.position - ref.position[0]) @ normal, 0.0, atol=1e-15)
                assert np.all(ref.velocity @ chord >= 0.0)  # never backs up
            else:
                np.testing.assert_array_equal(ref.position - ref.position[0], 0.0)
                assert abs(ref.yaw[-1] - ref.yaw[0]) <= np.pi + 1e-12  # the shortest way round


class TestProfile:
    def test_long_segment_duration_and_cruise(self):
        v, a, d = 0.01, 0.02, 0.3
        trajectory = PlanarTrajectory.from_waypoints([[0, 0], [d, 0]], v, 1.0, a)
        assert trajectory.duration == pytest.approx(d / v + 2 * v / a, rel=1e-12)
        mid = trajectory.sample(trajectory.duration / 2)
        np.testing.assert_allclose(mid.velocity, [v, 0.0], atol=1e-15)
        np.testing.assert_allclose(mid.position, [d / 2, 0.0], atol=1e-15)
        # Peak acceleration A is reached mid-blend, at t = T_r / 2 = v / a.
        assert trajectory.sample(v / a).acceleration[0] == pytest.approx(a, rel=1e-12)

    def test_short_segment_peaks_below_cruise(self):
        v, a, d = 0.1, 0.01, 0.05  # 2 v^2 / a = 2 m >> d: no cruise phase
        trajectory = PlanarTrajectory.from_waypoints([[0, 0], [0, d]], v, 1.0, a)
        assert trajectory.duration == pytest.approx(2 * np.sqrt(2 * d / a), rel=1e-12)
        mid = trajectory.sample(trajectory.duration / 2)
        assert mid.velocity[1] == pytest.approx(np.sqrt(a * d / 2), rel=1e-12)
        np.testing.assert_allclose(trajectory.sample(trajectory.duration).position, [0, d], atol=1e-15)

    def test_explicit_yaw_acceleration(self):
        trajectory = PlanarTrajectory.from_waypoints([[0, 0], [1, 0], [1, 1]], 0.1, 0.5, 0.1,
                                                     max_yaw_acceleration=0.05)
        (t0, t1), = [(t0, t1) for kind, t0, t1 in zip(trajectory.segment_kinds, trajectory.knot_times[:-1],
                                                       trajectory.knot_times[1:]) if kind == "turn"]
        # 90 deg at 0.5 rad/s peak, 0.05 rad/s^2: 2 v^2 / a = 10 rad > pi/2, so a short profile.
        assert t1 - t0 == pytest.approx(2 * np.sqrt(2 * (np.pi / 2) / 0.05), rel=1e-12)
        ref = trajectory.sample_many(np.linspace(t0, t1, 10001))
        assert np.max(np.abs(ref.yaw_acceleration)) == pytest.approx(0.05, rel=1e-6)

    def test_shortest_direction_and_unwrapping(self):
        # Heading 170 deg, then -170 deg: the turn is +20 deg, not -340 deg; yaw goes past pi.
        h = np.deg2rad(170.0)
        points = np.array([[0, 0], [np.cos(h), np.sin(h)]])
        points = np.vstack([points, points[-1] + [np.cos(-h), np.sin(-h)]])
        trajectory = PlanarTrajectory.from_waypoints(points, 0.5, 0.5, 1.0)
        end = trajectory.sample(trajectory.duration)
        assert end.yaw == pytest.approx(np.deg2rad(190.0), abs=1e-12)

    @pytest.mark.parametrize("start", [0.0, np.pi, -np.pi / 2])
    def test_half_turn_goes_counterclockwise(self, start):
        there = np.array([np.cos(start), np.sin(start)])
        trajectory = PlanarTrajectory.from_waypoints([[0, 0], there, [0, 0]], 0.5, 0.5, 1.0)
        assert trajectory.segment_kinds == ("move", "turn", "move")
        end = trajectory.sample(trajectory.duration)
        assert end.yaw - trajectory.sample(0.0).yaw == pytest.approx(np.pi, abs=1e-12)


class TestSquare:
    CENTER = np.array([0.1, -0.2])
    SIDE = 0.1

    def corners(self, heading, sign=1.0):
        e1 = np.array([np.cos(heading), np.sin(heading)])
        e2 = sign * np.array([-np.sin(heading), np.cos(heading)])
        half = self.SIDE / 2
        return [self.CENTER + half * (sx * e1 + sy * e2) for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]

    @pytest.mark.parametrize("clockwise", [False, True])
    def test_visits_corners_and_returns(self, clockwise):
        heading = 0.7
        trajectory = square(self.CENTER, self.SIDE, **FAST, start_heading=heading, clockwise=clockwise)
        corners = self.corners(heading, -1.0 if clockwise else 1.0)
        np.testing.assert_allclose(trajectory.waypoints, corners + corners[:1], atol=1e-15)
        stops = trajectory.sample_many(trajectory.knot_times).position
        for corner in corners:  # every corner is a rest point
            assert np.min(np.linalg.norm(stops - corner, axis=1)) < 1e-15
        start, end = trajectory.sample(0.0), trajectory.sample(trajectory.duration)
        np.testing.assert_allclose(start.position, corners[0], atol=1e-15)
        np.testing.assert_allclose(end.position, corners[0], atol=1e-15)
        assert start.yaw == pytest.approx(heading, abs=1e-15)
        assert end.yaw == pytest.approx(heading + (-1 if clockwise else 1) * 2 * np.pi, abs=1e-12)
        # Side lengths and right angles of the visited corners.
        edges = np.diff(np.array(corners + corners[:1]), axis=0)
        np.testing.assert_allclose(np.linalg.norm(edges, axis=1), self.SIDE, rtol=1e-12)

    @pytest.mark.parametrize("clockwise", [False, True])
    def test_faces_motion_and_turns_90_at_corners(self, clockwise):
        trajectory = square(self.CENTER, self.SIDE, **FAST, start_heading=0.7, clockwise=clockwise)
        kinds, knots = trajectory.segment_kinds, trajectory.knot_times
        assert kinds == ("move", "turn") * 4
        turns = []
        for kind, t0, t1 in zip(kinds, knots[:-1], knots[1:]):
            ref = trajectory.sample_many(np.linspace(t0, t1, 51)[1:-1])
            if kind == "move":
                motion = np.arctan2(ref.velocity[:, 1], ref.velocity[:, 0])
                np.testing.assert_allclose(wrap_angle(ref.yaw - motion), 0.0, atol=1e-9)
            else:
                before, after = trajectory.sample(t0), trajectory.sample(t1)
                np.testing.assert_allclose(after.position, before.position, atol=0)
                turns.append(after.yaw - before.yaw)
        np.testing.assert_allclose(turns, (-1 if clockwise else 1) * np.full(4, np.pi / 2), atol=1e-12)

    def test_without_final_turn(self):
        trajectory = square((0, 0), 1.0, 0.1, 0.2, 0.1, final_turn=False)
        assert trajectory.segment_kinds.count("turn") == 3
        end = trajectory.sample(trajectory.duration)
        assert end.yaw == pytest.approx(3 * np.pi / 2, abs=1e-12)
        np.testing.assert_allclose(end.position, [-0.5, -0.5], atol=1e-15)


def segments_cross(p1, p2, q1, q2):
    def orient(a, b, c):
        return np.sign((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))
    return (orient(p1, p2, q1) * orient(p1, p2, q2) < 0) and (orient(q1, q2, p1) * orient(q1, q2, p2) < 0)


class TestBlockU:
    def test_outline_shape(self):
        vertices = np.asarray(BLOCK_U_VERTICES)
        assert 12 <= len(vertices) <= 16
        np.testing.assert_allclose(vertices.min(axis=0), [-0.4, -0.5])
        np.testing.assert_allclose(vertices.max(axis=0), [0.4, 0.5])
        closed = np.vstack([vertices, vertices[:1]])
        edges = np.diff(closed, axis=0)
        assert np.all(np.sum(edges == 0, axis=1) == 1)  # block letter: axis-aligned edges only
        area = 0.5 * np.sum(closed[:-1, 0] * closed[1:, 1] - closed[1:, 0] * closed[:-1, 1])
        assert area > 0  # counterclockwise
        assert np.sum(np.linalg.norm(edges, axis=1)) == pytest.approx(5.44)
        n = len(vertices)
        for i in range(n):  # simple polygon: no two non-adjacent edges cross
            for j in range(i + 2, n):
                if (i, j) != (0, n - 1):
                    assert not segments_cross(closed[i], closed[i + 1], closed[j], closed[j + 1])
        # The U's gap is open at the top: the top-centre point is outside, the bottom-centre inside.
        assert not point_in_polygon([0.0, 0.45], vertices)
        assert point_in_polygon([0.0, -0.45], vertices)

    def test_closed_outline_inside_bounding_box(self):
        center, height = np.array([0.3, -0.1]), 0.2
        trajectory = block_u(center, height, **FAST, heading=0.5)
        start, end = trajectory.sample(0.0), trajectory.sample(trajectory.duration)
        np.testing.assert_allclose(end.position, start.position, atol=1e-15)
        np.testing.assert_allclose(trajectory.waypoints[0], trajectory.waypoints[-1])
        np.testing.assert_allclose(trajectory.waypoints[:-1], center + height * BLOCK_U_VERTICES, atol=1e-15)
        ref = trajectory.sample_many(np.linspace(0.0, trajectory.duration, 20001))
        half = np.array([0.4, 0.5]) * height
        assert np.all(np.abs(ref.position - center) <= half + 1e-15)
        np.testing.assert_allclose(ref.position.max(axis=0) - ref.position.min(axis=0), 2 * half, atol=1e-12)
        np.testing.assert_allclose(ref.yaw, 0.5, atol=0)  # constant heading, no turns
        assert set(trajectory.segment_kinds) == {"move"}

    def test_default_pace_is_about_72_minutes(self):
        trajectory = block_u()
        assert trajectory.duration == pytest.approx(72 * 60, rel=0.10)
        assert trajectory.duration == pytest.approx(block_u_duration())
        # The stated arithmetic: perimeter 5.44 * 0.2 m at 0.25 mm/s, plus 16 stop-and-go blends of 0.5 s.
        assert BLOCK_U_SPEED == 2.5e-4
        assert trajectory.duration == pytest.approx(1.088 / 2.5e-4 + 16 * 0.5, rel=1e-12)
        assert block_u_duration(height=0.4) == pytest.approx(2 * 1.088 / 2.5e-4 + 16 * 0.5, rel=1e-12)


def point_in_polygon(point, vertices):
    x, y = point
    inside = False
    for (x1, y1), (x2, y2) in zip(vertices, np.roll(vertices, -1, axis=0)):
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


class TestSampling:
    def test_clamped_before_start_and_after_end(self):
        trajectory = TRAJECTORIES["facing"]
        start, end = trajectory.sample(0.0), trajectory.sample(trajectory.duration)
        for t, expected in ((-5.0, start), (-1e-9, start), (trajectory.duration + 1e-9, end),
                            (trajectory.duration + 1e6, end)):
            ref = trajectory.sample(t)
            np.testing.assert_array_equal(ref.position, expected.position)
            assert ref.yaw == expected.yaw
            np.testing.assert_array_equal(ref.velocity, [0.0, 0.0])
            np.testing.assert_array_equal(ref.acceleration, [0.0, 0.0])
            assert ref.yaw_rate == 0.0 and ref.yaw_acceleration == 0.0
        np.testing.assert_allclose(start.position, random_path(1)[0])
        np.testing.assert_allclose(start.yaw, 3.0)
        np.testing.assert_allclose(end.position, random_path(1)[-1], atol=1e-15)
        assert wrap_angle(end.yaw - (-3.0)) == pytest.approx(0.0, abs=1e-12)

    @pytest.mark.parametrize("name", CASES)
    def test_sample_many_equals_loop_of_sample(self, name):
        trajectory = TRAJECTORIES[name]
        rng = np.random.default_rng(3)
        t = np.concatenate([rng.uniform(-1.0, trajectory.duration + 1.0, 60), trajectory.knot_times])
        batch = trajectory.sample_many(t)
        assert batch.position.shape == (len(t), 2) and batch.yaw.shape == (len(t),)
        for i, ti in enumerate(t):
            one = trajectory.sample(ti)
            assert one.position.shape == (2,) and isinstance(one.yaw, float)
            np.testing.assert_array_equal(one.position, batch.position[i])
            np.testing.assert_array_equal(one.velocity, batch.velocity[i])
            np.testing.assert_array_equal(one.acceleration, batch.acceleration[i])
            assert (one.yaw, one.yaw_rate, one.yaw_acceleration) == (
                batch.yaw[i], batch.yaw_rate[i], batch.yaw_acceleration[i])

    def test_pose_vectors(self):
        ref = TRAJECTORIES["square"].sample(3.0)
        assert isinstance(ref, ReferenceSample)
        np.testing.assert_array_equal(ref.pose, [*ref.position, ref.yaw])
        np.testing.assert_array_equal(ref.pose_velocity, [*ref.velocity, ref.yaw_rate])
        np.testing.assert_array_equal(ref.pose_acceleration, [*ref.acceleration, ref.yaw_acceleration])
        batch = TRAJECTORIES["square"].sample_many([1.0, 2.0, 3.0])
        assert batch.pose.shape == (3, 3)
        np.testing.assert_array_equal(batch.pose[2], ref.pose)

    def test_immutable(self):
        trajectory = TRAJECTORIES["square"]
        with pytest.raises(ValueError):
            trajectory.waypoints[0, 0] = 1.0
        with pytest.raises(AttributeError):
            trajectory.sample(1.0).yaw = 2.0

    def test_hold(self):
        trajectory = hold((0.2, -0.1), 4.0, 10.0)
        assert trajectory.duration == 10.0
        ref = trajectory.sample_many(np.linspace(-1.0, 11.0, 13))
        np.testing.assert_array_equal(ref.position, np.tile([0.2, -0.1], (13, 1)))
        np.testing.assert_array_equal(ref.yaw, 4.0)
        for field in (ref.velocity, ref.acceleration, ref.yaw_rate, ref.yaw_acceleration):
            np.testing.assert_array_equal(field, 0.0)
        assert hold((0, 0), 0.0, 0.0).sample(1.0).yaw == 0.0  # zero duration: holds forever
        np.testing.assert_array_equal(trajectory.waypoints, [[0.2, -0.1]])


BAD = [
    (lambda: square((0, 0), 0.0, 0.1, 0.1, 0.1), "side"),
    (lambda: square((0, 0), -1.0, 0.1, 0.1, 0.1), "side"),
    (lambda: square((0, 0), np.nan, 0.1, 0.1, 0.1), "side"),
    (lambda: square((0, 0), 1.0, 0.0, 0.1, 0.1), "speed"),
    (lambda: square((0, 0), 1.0, np.inf, 0.1, 0.1), "speed"),
    (lambda: square((0, 0), 1.0, 0.1, -0.1, 0.1), "yaw_rate"),
    (lambda: square((0, 0), 1.0, 0.1, 0.1, 0.0), "max_acceleration"),
    (lambda: square((0, 0), 1.0, 0.1, 0.1, 0.1, start_heading=np.nan), "start_heading"),
    (lambda: square((0, 0, 0), 1.0, 0.1, 0.1, 0.1), "center"),
    (lambda: square((0, np.nan), 1.0, 0.1, 0.1, 0.1), "center"),
    (lambda: square((0, 0), 1.0, 0.1, 0.1, 0.1, max_yaw_acceleration=0.0), "max_yaw_acceleration"),
    (lambda: block_u(height=0.0), "height"),
    (lambda: block_u(height=np.nan), "height"),
    (lambda: block_u(speed=-1.0), "speed"),
    (lambda: block_u(yaw_rate=0.0), "yaw_rate"),
    (lambda: block_u(max_acceleration=np.inf), "max_acceleration"),
    (lambda: block_u(heading=np.inf), "heading"),
    (lambda: block_u(center=[1.0]), "center"),
    (lambda: hold((0, 0), 0.0, -1.0), "duration"),
    (lambda: hold((0, 0), np.nan, 1.0), "yaw"),
    (lambda: hold((0, 0, 1), 0.0, 1.0), "position"),
    (lambda: PlanarTrajectory.from_waypoints([[0, 0]], 0.1, 0.1, 0.1), "waypoints"),
    (lambda: PlanarTrajectory.from_waypoints([[1, 2], [1, 2], [1, 2]], 0.1, 0.1, 0.1), "waypoints"),
    (lambda: PlanarTrajectory.from_waypoints(np.zeros((0, 2)), 0.1, 0.1, 0.1), "waypoints"),
    (lambda: PlanarTrajectory.from_waypoints([0, 1, 2], 0.1, 0.1, 0.1), "waypoints"),
    (lambda: PlanarTrajectory.from_waypoints([[0, 0], [np.nan, 1]], 0.1, 0.1, 0.1), "waypoints"),
    (lambda: PlanarTrajectory.from_waypoints([[0, 0], [1, 1]], 0.1, 0.1, 0.1, initial_yaw=np.nan),
     "initial_yaw"),
    (lambda: PlanarTrajectory.from_waypoints([[0, 0], [1, 1]], 0.1, 0.1, 0.1, final_yaw=np.inf), "final_yaw"),
    (lambda: TRAJECTORIES["square"].sample(np.nan), "t"),
    (lambda: TRAJECTORIES["square"].sample([1.0, 2.0]), "t"),
    (lambda: TRAJECTORIES["square"].sample_many([1.0, np.inf]), "times"),
    (lambda: TRAJECTORIES["square"].sample_many(np.zeros((2, 2))), "times"),
]


@pytest.mark.parametrize("make, name", BAD)
def test_bad_input_raises_naming_the_argument(make, name):
    with pytest.raises(ValueError, match=rf"^{name} "):
        make()


def test_duplicate_waypoints_are_merged():
    trajectory = PlanarTrajectory.from_waypoints([[0, 0], [0, 0], [1, 0], [1, 0]], 0.1, 0.1, 0.1)
    np.testing.assert_array_equal(trajectory.waypoints, [[0, 0], [1, 0]])
    assert trajectory.segment_kinds == ("move",)
