"""The signal layouts of drake_eddy, named once: sizes, field names, slices and conversions.

Every vector that crosses a port or a message has its layout here, and no module indexes one by a
literal. Each layout is a ``namedview`` (the idea and interface of pydrake's
``pydrake.common.containers.namedview``: a class whose instances view a numpy array by field name),
written here in numpy alone so that the rig's safety process (``drake_eddy.hardware``) can use the same
layouts without loading pydrake.

Layouts (SI units; frames as in the architecture notes):

- ``MarkerMeasurement`` (9): [valid, t_capture, x, y, z, qw, qx, qy, qz]: the marker frame M's pose
  X_WM in the world (position [m], unit quaternion [w, x, y, z]) from a frame captured at t_capture
  [s]. valid = 0: no detection this frame; the pose fields then repeat the last valid pose.
- ``CoilRow`` (5 per coil): [strength, axis_x, axis_y, axis_z, freq_hz]: a rotating dipole of strength
  M [A m^2] about a unit axis (world), at f [Hz]; M = 0 is off. A command or realised-dipole vector is
  N such rows, flattened (5N).
- ``CoilHealth`` (3 per coil): [healthy (1: may be driven, 0: off for a fault), derating (the current
  scale the thermal model applies, 1: none), temperature_c (the hottest winding, deg C)]; N rows
  flattened (3N).
- ``PlanarState`` (6): [x, y, yaw, vx, vy, yaw_rate] of the object centre on the water (world; m, rad,
  m/s, rad/s), yaw unwrapped.
- ``FreeState`` (13): [x, y, z, qw, qx, qy, qz, wx, wy, wz, vx, vy, vz]: the object centre's position
  [m], orientation R_WB (unit quaternion) and spatial velocity [w; v] (world; rad/s, m/s). Also the 6-DOF
  stack's ``reference`` (the reference pose and its rates).
- ``ControllerMode`` (1): [mode]: the 6-DOF controller's mode (control.spatial_tracking: 0 tracking,
  1 despinning, 2 holding the attitude a detumble reached).
- ``AllocationInfo`` (4): [coil (-1: all off), residual (weighted squared error), iterations,
  solve_time [s]].
- ``ObjectParameters`` (2): [radius [m], conductivity [S/m]]: the object's (believed) parameters.
- ``SpatialForce`` (6): [tau; f] (Drake's order): torque [N m] about the object centre, force [N], world.
"""

import numpy as np

from drake_eddy.physics.geometry import matrix_of_quaternion, quaternion_of_matrix


def namedview(name, fields):
    """A class viewing a 1-D numpy array (or a list) by the names ``fields``, one entry per name.

    ``View(array)`` wraps ``array`` without copying (writes through); ``View.Zero()`` makes a zero one;
    ``View.get_fields()`` lists the names; ``View.size`` is their number; ``view[:]`` and
    ``np.asarray(view)`` give the array. Attribute access ``view.x`` reads and writes the entry.
    """
    fields = tuple(fields)
    if len(set(fields)) != len(fields):
        raise ValueError(f"namedview {name}: field names must be unique, got {fields}")

    def __init__(self, value):
        array = np.asarray(value)
        if array.shape != (len(fields),):
            raise ValueError(f"{name} needs {len(fields)} values {fields}, got shape {array.shape}")
        object.__setattr__(self, "_value", value if isinstance(value, np.ndarray) else array)

    def __getitem__(self, index):
        return self._value[index]

    def __setitem__(self, index, item):
        self._value[index] = item

    def __setattr__(self, key, item):
        if key not in fields:
            raise AttributeError(f"{name} has no field {key!r} (fields: {', '.join(fields)})")
        self._value[fields.index(key)] = item

    def __repr__(self):
        return f"{name}(" + ", ".join(f"{f}={v!r}" for f, v in zip(fields, self._value)) + ")"

    def make_property(i):
        return property(lambda self: self._value[i])

    namespace = {f: make_property(i) for i, f in enumerate(fields)}
    namespace.update(
        __init__=__init__, __getitem__=__getitem__, __setitem__=__setitem__, __setattr__=__setattr__,
        __repr__=__repr__, __len__=lambda self: len(fields),
        __array__=lambda self, *a, **k: np.asarray(self._value, *a),
        __slots__=("_value",), size=len(fields),
        get_fields=classmethod(lambda cls: fields),
        Zero=classmethod(lambda cls: cls(np.zeros(len(fields)))),
        index=classmethod(lambda cls, field: fields.index(field)))
    return type(name, (), namespace)


# --- marker measurement --------------------------------------------------------------------------

MarkerMeasurement = namedview("MarkerMeasurement", ["valid", "t_capture", "x", "y", "z", "qw", "qx", "qy", "qz"])
MEASUREMENT_SIZE = MarkerMeasurement.size
MEASUREMENT_POSITION = slice(2, 5)
MEASUREMENT_QUATERNION = slice(5, 9)


def invalid_measurement():
    """A measurement that says "no detection yet": valid = 0, t_capture = 0, identity quaternion."""
    m = MarkerMeasurement.Zero()
    m.qw = 1.0
    return m[:]


def measurement_valid(measurement):
    """True if the (9,) ``measurement`` holds a valid, finite detection with a non-zero quaternion."""
    m = np.asarray(measurement, dtype=float)
    return bool(m[0] > 0.5 and np.all(np.isfinite(m)) and np.linalg.norm(m[MEASUREMENT_QUATERNION]) > 0)


def make_measurement(valid, t_capture, position, quaternion_wxyz):
    """The (9,) measurement vector of a pose: ``position`` (3) [m] and unit quaternion [w, x, y, z]."""
    return np.array([float(valid), float(t_capture), *np.asarray(position, float), *np.asarray(quaternion_wxyz, float)])


def measurement_rotation(measurement):
    """R_WM (3x3) of a measurement (its quaternion normalised)."""
    return matrix_of_quaternion(np.asarray(measurement, dtype=float)[MEASUREMENT_QUATERNION])


def measurement_pose(measurement):
    """X_WM (pydrake RigidTransform) of a measurement vector (its quaternion is normalised)."""
    from pydrake.math import RigidTransform, RotationMatrix  # here, so that the module needs no pydrake

    m = np.asarray(measurement, dtype=float)
    return RigidTransform(RotationMatrix(measurement_rotation(m)), m[MEASUREMENT_POSITION])


def pose_measurement(valid, t_capture, X_WM):
    """The measurement vector for the pose ``X_WM`` (a pydrake RigidTransform) captured at ``t_capture``."""
    return make_measurement(valid, t_capture, X_WM.translation(), quaternion_of_matrix(X_WM.rotation().matrix()))


# --- coil rows -----------------------------------------------------------------------------------

CoilRow = namedview("CoilRow", ["strength", "axis_x", "axis_y", "axis_z", "freq_hz"])
COMMAND_SIZE = CoilRow.size
"""Numbers per coil in a dipole command or a realised dipole: [M, w_x, w_y, w_z, f_hz]."""
STRENGTH, AXIS, FREQ = 0, slice(1, 4), 4


def coil_rows(vector, num_coils=None):
    """The (N, 5) coil rows of a flat (5N,) command or dipole vector (a view when possible)."""
    rows = np.asarray(vector, dtype=float).reshape(-1, COMMAND_SIZE)
    if num_coils is not None and len(rows) != num_coils:
        raise ValueError(f"expected {num_coils} coil rows, got {len(rows)}")
    return rows


def active_rows(rows):
    """Boolean (N,): rows that drive a field: finite, M > 0, a non-zero axis and f >= 0."""
    rows = np.asarray(rows, dtype=float)
    finite = np.all(np.isfinite(rows), axis=1)
    axis_norm = np.linalg.norm(np.where(finite[:, None], rows[:, AXIS], 0.0), axis=1)
    return finite & (np.nan_to_num(rows[:, STRENGTH]) > 0) & (axis_norm > 0) & (np.nan_to_num(rows[:, FREQ]) >= 0)


CoilHealth = namedview("CoilHealth", ["healthy", "derating", "temperature_c"])
HEALTH_SIZE = CoilHealth.size
"""Numbers per coil in a coil-health vector: [healthy, derating, temperature_c]."""


def make_health(healthy, derating, temperature_c):
    """The (3N,) coil-health vector of per-coil ``healthy`` flags, ``derating`` scales and hottest winding
    temperatures [deg C]."""
    return np.column_stack([np.asarray(healthy, dtype=float), np.asarray(derating, dtype=float),
                            np.asarray(temperature_c, dtype=float)]).reshape(-1)


def healthy_coils(health):
    """Boolean (N,): the coils a (3N,) health vector lets the allocator use (finite and healthy)."""
    rows = np.asarray(health, dtype=float).reshape(-1, HEALTH_SIZE)
    return np.isfinite(rows[:, 0]) & (rows[:, 0] > 0.5)


# --- object states -------------------------------------------------------------------------------

PlanarState = namedview("PlanarState", ["x", "y", "yaw", "vx", "vy", "yaw_rate"])
STATE_SIZE = PlanarState.size
PLANAR_POSE = slice(0, 3)  # [x, y, yaw]
PLANAR_POSITION = slice(0, 2)
PLANAR_VELOCITY = slice(3, 6)  # [vx, vy, yaw_rate]
PLANAR_LINEAR_VELOCITY = slice(3, 5)
YAW, YAW_RATE = 2, 5

FreeState = namedview("FreeState", ["x", "y", "z", "qw", "qx", "qy", "qz", "wx", "wy", "wz", "vx", "vy", "vz"])
FREE_STATE_SIZE = FreeState.size
FREE_POSITION = slice(0, 3)
FREE_QUATERNION = slice(3, 7)
FREE_ANGULAR_VELOCITY = slice(7, 10)
FREE_LINEAR_VELOCITY = slice(10, 13)


def make_free_state(position, quaternion, angular_velocity, velocity):
    """FreeState vectors (..., 13) [p, q, w, v] of positions (..., 3) [m], unit quaternions [w, x, y, z]
    (..., 4), angular velocities (..., 3) [rad/s] and velocities (..., 3) [m/s] (world frame)."""
    return np.concatenate([np.asarray(position, float), np.asarray(quaternion, float),
                           np.asarray(angular_velocity, float), np.asarray(velocity, float)], axis=-1)


def free_state_parts(state):
    """(p (3,) [m], R_WB (3, 3), w (3,) [rad/s], v (3,) [m/s]) of a FreeState vector (13,), its quaternion
    normalised."""
    x = np.asarray(state, dtype=float)
    return x[FREE_POSITION], matrix_of_quaternion(x[FREE_QUATERNION]), x[FREE_ANGULAR_VELOCITY], x[FREE_LINEAR_VELOCITY]

ControllerMode = namedview("ControllerMode", ["mode"])
CONTROLLER_MODE_SIZE = ControllerMode.size

# --- allocation, parameters, wrenches ------------------------------------------------------------

AllocationInfo = namedview("AllocationInfo", ["coil", "residual", "iterations", "solve_time"])
INFO_SIZE = AllocationInfo.size


def allocation_off_info():
    """The allocation info of "all coils off": coil -1, nothing solved."""
    info = AllocationInfo.Zero()
    info.coil = -1.0
    return info[:]


DriverReport = namedview("DriverReport", ["fresh", "age_s", "enabled", "watchdog_tripped", "rejected_count",
                                          "last_sequence", "decode_errors", "driver_decode_errors", "loop_overruns"])
"""The rig process's view of the coil driver: [fresh (a status within its timeout), age_s (since the
last status arrived, s), enabled, watchdog_tripped, rejected_count (commands the driver rejected),
last_sequence (its last accepted), decode_errors (undecodable status packets received here),
driver_decode_errors (undecodable command packets at the driver), loop_overruns (the driver's)]."""

DetectionStamps = namedview("DetectionStamps", ["utime_s", "capture_s", "received_s", "session"])
"""The stamps of the marker detection behind the rig process's current measurement: [utime_s (its
publication, camera clock, s), capture_s (its capture, camera clock, s), received_s (the poll that took
it, rig clock, s), session (the low 32 bits of the camera's source_id)]; NaN before the first. The
capture time mapped into the rig clock is the measurement's t_capture."""

StatusStamps = namedview("StatusStamps", ["utime_s", "received_s", "session", "last_sequence"])
"""The stamps of the coil status the rig process holds: [utime_s (its publication, driver clock, s),
received_s (the poll that took it, rig clock, s), session (the low 32 bits of the driver's source_id),
last_sequence (the last command sequence the driver accepted)]; NaN before the first."""

SESSION_MASK = 0xFFFFFFFF  # a session id's low 32 bits: exact in a float signal


def session_tag(source_id):
    """The float tag of a 62-bit session id in a stamps signal (its low 32 bits)."""
    return float(int(source_id) & SESSION_MASK)

ObjectParameters = namedview("ObjectParameters", ["radius", "conductivity"])
PARAMETERS_SIZE = ObjectParameters.size

WRENCH_SIZE = 6
TORQUE, FORCE = slice(0, 3), slice(3, 6)
PLANAR_WRENCH_ROWS = (2, 3, 4)
"""The rows of [tau; f] that act on the planar raft: tau_z, f_x, f_y."""

# --- the operator's page -------------------------------------------------------------------------

OperatorState = namedview("OperatorState", ["stopped", "paused", "reference_time", "clock_offset", "stop_presses",
                                            "resume_presses", "pause_presses", "last_press_time", "last_press"])
"""What the operator's buttons did (systems.operator_panel.OperatorPanel): [stopped (1: the coils are held
off), paused (1: the reference is held), reference_time (the trajectory's clock tau [s] at this time),
clock_offset (t - tau while the clock runs [s]), stop_presses, resume_presses, pause_presses (presses
seen so far), last_press_time (when the last press was taken [s], NaN: none yet), last_press (its
OPERATOR_PRESS code, 0: none)]."""

OPERATOR_PRESS = {"stop": 1.0, "resume": 2.0, "pause": 3.0}
"""The codes of OperatorState.last_press."""

OperatorClock = namedview("OperatorClock", ["stopped", "paused", "held_time", "clock_offset"])
"""What the operator's buttons set, from which the stop and the reference clock follow at any time t
(control.retiming.reference_clock): [stopped (1: the coils are held off), paused (1: the reference is
held), held_time (the reference time tau [s] held while stopped or paused), clock_offset (t - tau [s]
while the clock runs)]. It changes only when a press is taken (a run log records it on change)."""

ReferenceClock = namedview("ReferenceClock", ["time", "rate"])
"""The clock a controller samples its trajectory by: [time tau [s], rate dtau/dt (1 running, 0 held)]. The
reference's pose is the trajectory's at tau, its velocity the trajectory's times the rate and its
acceleration times the rate squared (a held reference is at rest)."""
