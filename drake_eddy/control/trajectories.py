"""Reference trajectories for the planar raft (x, y, yaw) on the water (pure numpy).

Everything is in the world frame W, SI units: position p_WR [m] of the raft origin R, its velocity
[m/s] and acceleration [m/s^2], yaw [rad] about +z_W (counterclockwise, 0 along +x_W), yaw rate
[rad/s] and yaw acceleration [rad/s^2].

A ``PlanarTrajectory`` is a chain of rest-to-rest segments:

- a *move*: a straight line between two waypoints at constant yaw;
- a *turn*: the position fixed, the yaw changing by the shortest angle to the next heading;
- a *hold*: position and yaw fixed for a given time.

The raft starts at rest, comes to rest at every waypoint and after every turn, and ends at rest.
Yaw is *unwrapped*: it changes continuously over the whole trajectory (a square traced
counterclockwise ends at ``start_heading + 2 pi``), so a tracking law must wrap its yaw error.

Speed profile (each segment, distance D along the line [m] or the turn [rad]): trapezoidal velocity
with sine-squared blends. The acceleration ramps as a(tau) = A sin^2(pi tau / T_r) over the blend
time T_r = 2 v_c / A, so velocity rises from 0 to the cruise value v_c with a(0) = a(T_r) = 0; the
raft cruises at v_c and decelerates mirror-symmetrically. Position, velocity and acceleration are
continuous everywhere (also across segment joints, where all three are at rest values), jerk is
bounded, |v| <= v_c and |a| <= A. A segment shorter than the two blends (D < 2 v_c^2 / A) drops the
cruise phase and peaks at sqrt(A D / 2) < v_c. Duration: D / v_c + T_r for long segments,
2 sqrt(2 D / A) for short ones.

For moves v_c = ``speed`` and A = ``max_acceleration``; for turns v_c = ``yaw_rate`` and
A = ``max_yaw_acceleration``, which defaults to ``yaw_rate * max_acceleration / speed`` (the turn's
blends then take as long as the move's).

Factories: ``PlanarTrajectory.from_waypoints`` (general), ``square`` (the seed paper's square, faces
the direction of motion and turns 90 degrees in place at each corner), ``block_u`` (the University of
Utah "Block U" at constant heading, default pace about the paper's 72 minutes) and ``hold``.
Invalid input raises ValueError naming the argument.
"""

import bisect
from dataclasses import dataclass

import numpy as np

from drake_eddy.physics.geometry import wrap_angle

_SAME_POINT = 1e-12  # [m] consecutive waypoints closer than this are one waypoint
_NO_TURN = 1e-12  # [rad] heading changes smaller than this are not a turn


# ----------------------------------------------------------------------------------------- validation


def _finite_scalar(name, value):
    """``value`` as a float; raises ValueError naming ``name`` if it is not a finite scalar."""
    array = np.asarray(value, dtype=float)
    if array.ndim != 0:
        raise ValueError(f"{name} must be a scalar, got shape {array.shape}")
    if not np.isfinite(array):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return float(array)


def _positive_scalar(name, value):
    """``value`` as a float; raises ValueError naming ``name`` unless it is finite and > 0."""
    x = _finite_scalar(name, value)
    if x <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return x


def _point2(name, value):
    """``value`` as a (2,) float array; raises ValueError naming ``name`` on a wrong shape or NaN/inf."""
    array = np.asarray(value, dtype=float)
    if array.shape != (2,):
        raise ValueError(f"{name} must have shape (2,), got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return array


def _shortest_turn(delta):
    """The shortest signed rotation [rad] equivalent to ``delta``; a half turn goes counterclockwise (+pi)."""
    d = float(wrap_angle(delta))
    return np.pi if np.isclose(d, -np.pi, rtol=0.0, atol=1e-12) else d


# ------------------------------------------------------------------------------------ speed profile


def _profile_parameters(distance, cruise, peak_acceleration):
    """(duration [s], blend time T_r [s], peak rate v_p) of the rest-to-rest profile over ``distance``."""
    if distance == 0.0:
        return 0.0, 0.0, 0.0
    if distance >= 2.0 * cruise**2 / peak_acceleration:
        blend = 2.0 * cruise / peak_acceleration
        return distance / cruise + blend, blend, cruise
    peak = np.sqrt(peak_acceleration * distance / 2.0)
    blend = 2.0 * peak / peak_acceleration
    return 2.0 * blend, blend, peak


def _blend(tau, blend, peak_acceleration):
    """(s, ds/dt, d2s/dt2) of the acceleration blend a = A sin^2(pi tau / T_r), from rest, tau in [0, T_r]."""
    k = 2.0 * np.pi / blend
    phase = k * tau
    s = 0.5 * peak_acceleration * (0.5 * tau**2 + (np.cos(phase) - 1.0) / k**2)
    v = 0.5 * peak_acceleration * (tau - np.sin(phase) / k)
    a = 0.5 * peak_acceleration * (1.0 - np.cos(phase))
    return s, v, a


def _profile(tau, duration, distance, blend, peak, peak_acceleration):
    """(s, ds/dt, d2s/dt2) at segment time ``tau`` in [0, duration] (arrays, one entry per sample)."""
    safe_blend = np.where(blend > 0.0, blend, 1.0)  # holds: A = 0 makes every branch zero
    accel = np.where(blend > 0.0, peak_acceleration, 0.0)
    up = _blend(np.minimum(tau, safe_blend), safe_blend, accel)
    down = _blend(np.clip(duration - tau, 0.0, safe_blend), safe_blend, accel)
    cruise_s = 0.5 * peak * safe_blend + peak * (tau - safe_blend)
    rising = tau < blend
    falling = tau > duration - blend
    s = np.where(rising, up[0], np.where(falling, distance - down[0], cruise_s))
    v = np.where(rising, up[1], np.where(falling, down[1], peak))
    a = np.where(rising, up[2], np.where(falling, -down[2], 0.0))
    hold = blend <= 0.0
    return np.where(hold, 0.0, s), np.where(hold, 0.0, v), np.where(hold, 0.0, a)


def _profile_at(tau, duration, distance, blend, peak, peak_acceleration):
    """``_profile`` at one time (Python floats, the same branches): (s, ds/dt, d2s/dt2)."""
    if blend <= 0.0:
        return 0.0, 0.0, 0.0
    if tau < blend:
        return _blend(tau, blend, peak_acceleration)
    if tau > duration - blend:
        s, v, a = _blend(min(max(duration - tau, 0.0), blend), blend, peak_acceleration)
        return distance - s, v, -a
    return 0.5 * peak * blend + peak * (tau - blend), peak, 0.0


# ------------------------------------------------------------------------------------------ samples


@dataclass(frozen=True, eq=False)
class ReferenceSample:
    """The reference at one time (scalar fields, (2,) vectors) or at T times ((T,) and (T, 2) arrays).

    position p_WR [m], velocity [m/s], acceleration [m/s^2] (world frame); yaw [rad] (unwrapped),
    yaw_rate [rad/s], yaw_acceleration [rad/s^2].
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    yaw: float | np.ndarray
    yaw_rate: float | np.ndarray
    yaw_acceleration: float | np.ndarray

    @property
    def pose(self):
        """[x, y, yaw] (3,) or (T, 3)."""
        return np.concatenate([self.position, np.asarray(self.yaw)[..., None]], axis=-1)

    @property
    def pose_velocity(self):
        """[vx, vy, yaw_rate] (3,) or (T, 3)."""
        return np.concatenate([self.velocity, np.asarray(self.yaw_rate)[..., None]], axis=-1)

    @property
    def pose_acceleration(self):
        """[ax, ay, yaw_acceleration] (3,) or (T, 3)."""
        return np.concatenate([self.acceleration, np.asarray(self.yaw_acceleration)[..., None]], axis=-1)


# ------------------------------------------------------------------------------------- trajectory


class PlanarTrajectory:
    """A chain of rest-to-rest move / turn / hold segments (see the module docstring).

    Build it with the factories (``from_waypoints``, ``square``, ``block_u``, ``hold``), not directly.
    Times are clamped to [0, duration]: before 0 the start pose, after the end the final pose, both at
    zero velocity and acceleration. Immutable.
    """

    def __init__(self, segments, waypoints):
        """``segments``: list of dicts (p0 (2,), direction (2,) unit or zero, yaw0, yaw_sign, distance,
        cruise, peak_acceleration, duration); ``waypoints`` (N, 2) for plotting. Internal."""
        if not segments:
            raise ValueError("segments must not be empty")
        params = [_profile_parameters(s["distance"], s["cruise"], s["peak_acceleration"])
                  if s["distance"] > 0.0 else (s["duration"], 0.0, 0.0) for s in segments]
        durations = np.array([p[0] for p in params])
        self._t0 = np.concatenate([[0.0], np.cumsum(durations)])
        self._duration_each = durations
        self._blend = np.array([p[1] for p in params])
        self._peak = np.array([p[2] for p in params])
        self._distance = np.array([s["distance"] for s in segments], dtype=float)
        self._accel = np.array([s["peak_acceleration"] for s in segments], dtype=float)
        self._p0 = np.array([s["p0"] for s in segments], dtype=float).reshape(-1, 2)
        self._dir = np.array([s["direction"] for s in segments], dtype=float).reshape(-1, 2)
        self._yaw0 = np.array([s["yaw0"] for s in segments], dtype=float)
        self._yaw_sign = np.array([s["yaw_sign"] for s in segments], dtype=float)
        self._kinds = tuple(s["kind"] for s in segments)
        self._waypoints = np.array(waypoints, dtype=float).reshape(-1, 2)
        self._t0_list = self._t0.tolist()
        self._segments = list(zip(self._t0_list, *(a.tolist() for a in (  # per segment, for ``sample``
            self._duration_each, self._distance, self._blend, self._peak, self._accel, self._yaw_sign))))
        for array in (self._t0, self._duration_each, self._blend, self._peak, self._distance,
                      self._accel, self._p0, self._dir, self._yaw0, self._yaw_sign, self._waypoints):
            array.flags.writeable = False

    # ---------------------------------------------------------------------------------- factories

    @classmethod
    def from_waypoints(cls, waypoints, speed, yaw_rate, max_acceleration, *, heading=None,
                       initial_yaw=None, final_yaw=None, max_yaw_acceleration=None):
        """Straight moves through ``waypoints`` (N, 2) [m], at rest at each one.

        ``heading`` [rad]: None to face the direction of motion (an in-place turn, shortest way, at
        every waypoint where the direction changes), or a constant yaw held on every move.
        ``initial_yaw`` [rad]: the yaw at t = 0 (default: the first move's heading); if it differs, the
        trajectory starts with a turn. ``final_yaw`` [rad]: if given, a last turn (shortest way) to it.
        ``speed`` [m/s] and ``max_acceleration`` [m/s^2]: cruise speed and peak acceleration of the
        moves; ``yaw_rate`` [rad/s] and ``max_yaw_acceleration`` [rad/s^2] (default
        ``yaw_rate * max_acceleration / speed``): the same for the turns. Consecutive duplicate
        waypoints are merged; fewer than 2 distinct waypoints raise ValueError.
        """
        speed = _positive_scalar("speed", speed)
        yaw_rate = _positive_scalar("yaw_rate", yaw_rate)
        max_acceleration = _positive_scalar("max_acceleration", max_acceleration)
        if max_yaw_acceleration is None:
            max_yaw_acceleration = yaw_rate * max_acceleration / speed
        max_yaw_acceleration = _positive_scalar("max_yaw_acceleration", max_yaw_acceleration)
        points = np.asarray(waypoints, dtype=float)
        if points.ndim != 2 or points.shape[1] != 2:
            raise ValueError(f"waypoints must have shape (N, 2), got shape {points.shape}")
        if not np.all(np.isfinite(points)):
            raise ValueError("waypoints must be finite")
        keep = [0] + [i for i in range(1, len(points))
                      if np.linalg.norm(points[i] - points[i - 1]) > _SAME_POINT]
        points = points[keep] if len(points) else points
        if len(points) < 2:
            raise ValueError(f"waypoints must hold at least 2 distinct points, got {len(points)}")
        if heading is not None:
            heading = _finite_scalar("heading", heading)

        edges = np.diff(points, axis=0)
        lengths = np.linalg.norm(edges, axis=1)
        directions = edges / lengths[:, None]
        segments = []
        yaw = None

        def turn_to(position, target):
            nonlocal yaw
            delta = _shortest_turn(target - yaw)
            if abs(delta) > _NO_TURN:
                segments.append(dict(kind="turn", p0=position, direction=(0.0, 0.0), yaw0=yaw,
                                     yaw_sign=np.sign(delta), distance=abs(delta), cruise=yaw_rate,
                                     peak_acceleration=max_yaw_acceleration, duration=0.0))
                yaw = yaw + delta

        for i, (start, direction, length) in enumerate(zip(points[:-1], directions, lengths)):
            target = np.arctan2(direction[1], direction[0]) if heading is None else heading
            if i == 0:
                yaw = target if initial_yaw is None else _finite_scalar("initial_yaw", initial_yaw)
            turn_to(start, target)
            segments.append(dict(kind="move", p0=start, direction=direction, yaw0=yaw, yaw_sign=0.0,
                                 distance=length, cruise=speed, peak_acceleration=max_acceleration,
                                 duration=0.0))
        if final_yaw is not None:
            turn_to(points[-1], _finite_scalar("final_yaw", final_yaw))
        return cls(segments, points)

    # ------------------------------------------------------------------------------------ queries

    @property
    def duration(self):
        """Total time [s]."""
        return float(self._t0[-1])

    @property
    def waypoints(self):
        """The distinct positions visited, in order (N, 2) [m], for plotting (a closed path repeats its start)."""
        return self._waypoints

    @property
    def knot_times(self):
        """Segment boundary times (S + 1,) [s], from 0 to ``duration``; the raft is at rest at each."""
        return self._t0

    @property
    def segment_kinds(self):
        """Kind of each segment: "move", "turn" or "hold" (tuple of S strings)."""
        return self._kinds

    def sample(self, t):
        """The reference at time ``t`` [s] (scalar; clamped to [0, duration]) as a ReferenceSample."""
        t = _finite_scalar("t", t)
        # ``_evaluate`` at one time, in Python floats (a controller samples once per step)
        t = min(max(t, 0.0), self.duration)
        k = min(max(bisect.bisect_right(self._t0_list, t) - 1, 0), len(self._segments) - 1)
        t0, duration, distance, blend, peak, accel, sign = self._segments[k]
        tau = min(max(t - t0, 0.0), duration)
        s, v, a = (float(x) for x in _profile_at(tau, duration, distance, blend, peak, accel))
        direction = self._dir[k]
        return ReferenceSample(position=self._p0[k] + direction * s, velocity=direction * v,
                               acceleration=direction * a, yaw=float(self._yaw0[k] + sign * s),
                               yaw_rate=sign * v, yaw_acceleration=sign * a)

    def sample_many(self, times):
        """The reference at ``times`` (T,) [s] (each clamped to [0, duration]): (T, 2) and (T,) arrays."""
        times = np.asarray(times, dtype=float)
        if times.ndim != 1:
            raise ValueError(f"times must have shape (T,), got shape {times.shape}")
        if not np.all(np.isfinite(times)):
            raise ValueError("times must be finite")
        return self._evaluate(times)

    def _evaluate(self, times):
        t = np.clip(times, 0.0, self.duration)
        k = np.clip(np.searchsorted(self._t0, t, side="right") - 1, 0, len(self._duration_each) - 1)
        tau = np.clip(t - self._t0[k], 0.0, self._duration_each[k])
        s, v, a = _profile(tau, self._duration_each[k], self._distance[k], self._blend[k],
                           self._peak[k], self._accel[k])
        direction = self._dir[k]
        sign = self._yaw_sign[k]
        return ReferenceSample(
            position=self._p0[k] + direction * s[:, None],
            velocity=direction * v[:, None],
            acceleration=direction * a[:, None],
            yaw=self._yaw0[k] + sign * s,
            yaw_rate=sign * v,
            yaw_acceleration=sign * a)

    def __repr__(self):
        counts = {kind: self._kinds.count(kind) for kind in ("move", "turn", "hold") if kind in self._kinds}
        return f"PlanarTrajectory(duration={self.duration:.6g} s, segments={counts})"


# -------------------------------------------------------------------------------------- factories


def _rotation(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def square(center, side, speed, yaw_rate, max_acceleration, start_heading=0.0, *, clockwise=False,
           final_turn=True, max_yaw_acceleration=None):
    """The seed paper's square: follow the four edges facing the direction of motion, turning in place.

    ``center`` (2,) [m] world-frame centre, ``side`` [m] edge length. The raft starts at rest at the
    corner ``center + R(start_heading) [-side/2, -side/2]`` with yaw ``start_heading`` [rad], moves
    along the first edge in direction ``start_heading``, stops at each corner and turns in place by
    90 degrees (+90 counterclockwise, -90 if ``clockwise``) to face the next edge, and ends back at the
    start corner. With ``final_turn`` it then turns once more to face the first edge again, so the
    unwrapped yaw ends at ``start_heading +- 2 pi`` (4 turns); without it, it ends facing the last edge
    (3 turns). Speeds as in ``PlanarTrajectory.from_waypoints``.
    """
    center = _point2("center", center)
    side = _positive_scalar("side", side)
    start_heading = _finite_scalar("start_heading", start_heading)
    turn = -1.0 if clockwise else 1.0
    local = 0.5 * side * np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0]])
    local[:, 1] *= turn
    corners = center + local @ _rotation(start_heading).T
    return PlanarTrajectory.from_waypoints(
        corners, speed, yaw_rate, max_acceleration, heading=None, initial_yaw=start_heading,
        final_yaw=start_heading + turn * 2.0 * np.pi if final_turn else None,
        max_yaw_acceleration=max_yaw_acceleration)


BLOCK_U_VERTICES = np.array([
    [-0.40, 0.50],   # 0  top-left corner of the left serif (start and end)
    [-0.40, 0.38],   # 1  under the left serif, outer side
    [-0.34, 0.38],   # 2  left arm, outer edge
    [-0.34, -0.50],  # 3  bottom-left outer corner
    [0.34, -0.50],   # 4  bottom-right outer corner
    [0.34, 0.38],    # 5  right arm, outer edge
    [0.40, 0.38],    # 6  under the right serif, outer side
    [0.40, 0.50],    # 7  top-right corner of the right serif
    [0.10, 0.50],    # 8  top-left corner of the right serif
    [0.10, 0.38],    # 9  under the right serif, inner side
    [0.16, 0.38],    # 10 right arm, inner edge
    [0.16, -0.30],   # 11 bowl, bottom-right
    [-0.16, -0.30],  # 12 bowl, bottom-left
    [-0.16, 0.38],   # 13 left arm, inner edge
    [-0.10, 0.38],   # 14 under the left serif, inner side
    [-0.10, 0.50],   # 15 top-right corner of the left serif
])
"""The Block U outline for unit height, centred on its bounding box [-0.4, 0.4] x [-0.5, 0.5]
(width 0.8, counterclockwise, 16 vertices; ``block_u`` closes it back to vertex 0). Arms 0.18 wide,
serifs 0.30 wide and 0.12 tall overhanging each arm by 0.06, the bowl floor 0.20 above the bottom.
Perimeter 5.44 (times the height)."""
BLOCK_U_VERTICES.flags.writeable = False

BLOCK_U_SPEED = 2.5e-4
"""Default Block U cruise speed [m/s] (0.25 mm/s): with height 0.2 m (perimeter 1.088 m) and the
default max_acceleration 1e-3 m/s^2 the trace takes 1.088 / 2.5e-4 + 16 * 0.5 s = 4360 s = 72.7 min,
the paper's Fig. 1 pace (72 minutes)."""

BLOCK_U_MAX_ACCELERATION = 1e-3
"""Default Block U peak acceleration [m/s^2] (each stop-and-go blend lasts 2 v / a = 0.5 s)."""


def block_u(center=(0.0, 0.0), height=0.2, speed=BLOCK_U_SPEED, yaw_rate=0.1,
            max_acceleration=BLOCK_U_MAX_ACCELERATION, heading=0.0):
    """The University of Utah "Block U" outline, traced at constant yaw ``heading`` [rad] (no turns).

    ``BLOCK_U_VERTICES`` (unit height, 16 vertices, counterclockwise from the top-left corner of the
    left serif) scaled by ``height`` [m] (width 0.8 * height) and centred (bounding-box centre) at
    ``center`` (2,) [m]; the path is closed (ends at its start) and stops at every vertex. Defaults
    reproduce the paper's Fig. 1: height 0.2 m, 0.25 mm/s, about 72.7 minutes (``block_u_duration``).
    ``yaw_rate`` [rad/s] is unused at constant heading and only validated, for a signature shared with
    ``square``.
    """
    center = _point2("center", center)
    height = _positive_scalar("height", height)
    heading = _finite_scalar("heading", heading)
    points = center + height * np.vstack([BLOCK_U_VERTICES, BLOCK_U_VERTICES[:1]])
    return PlanarTrajectory.from_waypoints(points, speed, yaw_rate, max_acceleration, heading=heading)


def block_u_duration(height=0.2, speed=BLOCK_U_SPEED, max_acceleration=BLOCK_U_MAX_ACCELERATION):
    """Duration [s] of ``block_u`` with these parameters (4360 s, about 72.7 min, at the defaults)."""
    return block_u(height=height, speed=speed, max_acceleration=max_acceleration).duration


def hold(position, yaw, duration):
    """Hold still at ``position`` (2,) [m] with yaw ``yaw`` [rad] for ``duration`` [s] >= 0."""
    position = _point2("position", position)
    yaw = _finite_scalar("yaw", yaw)
    duration = _finite_scalar("duration", duration)
    if duration < 0.0:
        raise ValueError(f"duration must be >= 0, got {duration!r}")
    segment = dict(kind="hold", p0=position, direction=(0.0, 0.0), yaw0=yaw, yaw_sign=0.0,
                   distance=0.0, cruise=0.0, peak_acceleration=0.0, duration=duration)
    return PlanarTrajectory([segment], position[None, :])


def make_trajectory(config):
    """The PlanarTrajectory of a scenario's TrajectoryConfig (``kind`` "square", "block_u" or "hold"; see
    drake_eddy.scenario.TrajectoryConfig for the fields)."""
    heading = np.radians(config.heading_deg)
    if config.kind == "square":
        return square(config.center, config.size, config.speed, config.yaw_rate, config.max_acceleration,
                      start_heading=heading)
    if config.kind == "block_u":
        return block_u(config.center, config.size, config.speed, config.yaw_rate, config.max_acceleration,
                       heading=heading)
    if config.kind == "hold":
        return hold(config.center, heading, config.duration)
    raise ValueError(f"trajectory kind must be 'square', 'block_u' or 'hold', got {config.kind!r}")
