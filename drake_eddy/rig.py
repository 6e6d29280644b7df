"""What a scenario implies about the rig: the object's parameters and heights, the marker, the
Omnimagnets and the camera, in one place below the stations and the control stack.

Both stations (simulated and hardware), the control stack and the coil driver derive these numbers
from the same scenario through this module, so they cannot disagree. Nothing here imports pydrake or
OpenCV: the functions read the scenario's fields (drake_eddy.scenario.Scenario, or the rig section
alone, drake_eddy.rig_config.RigConfig) and return numbers, arrays and physics objects.

Frames (architecture notes): the world W has its origin at the centre of the water surface, z up; the
raft frame R at the centre of its foam disc, floating in the plane z = 0 on the planar rig; the
object's frame B at its centre, hanging under the raft; the marker frame M on the raft's top face.
"""

import numpy as np

from drake_eddy.physics.bodies import PAPER_OBJECTS, RAFT
from drake_eddy.physics.coils import Omnimagnet
from drake_eddy.physics.geometry import rpy_matrix

MARKER_SIDE_M = 0.050
"""Side of the raft marker's black square [m]: the marker length given to the pose estimator."""
MARKER_ID = 0
"""The raft marker's ArUco id; detections of other ids are not ours."""
MARKER_DICTIONARY = "DICT_4X4_50"
"""The raft marker's ArUco dictionary (the name of the cv2.aruco constant)."""
MARKER_LIFT_M = 0.0005
"""Height of the marker quad above the raft's top face [m] (keeps it off the face in renders)."""


def object_sphere_radius(shape):
    """The sphere radius [m] standing in for object ``shape`` in the wrench model: the sphere's own
    radius, or the radius of the sphere of equal volume for a nonsphere."""
    spec = PAPER_OBJECTS[shape]
    if spec.shape == "sphere":
        return spec.dimensions["radius"]
    volume = spec.properties().mass / spec.material.density
    return (3.0 * volume / (4.0 * np.pi)) ** (1.0 / 3.0)


def object_height(shape):
    """z [m] of the object's centre in the raft frame R: it hangs under the raft's bottom face. On the
    planar rig R floats in the world's z = 0 plane, so this is also the object's world z."""
    return -(RAFT.dimensions["length"] / 2.0 + PAPER_OBJECTS[shape].bounding_box()[2] / 2.0)


def marker_height():
    """z [m] of the marker frame M in the raft frame R: the raft's top face plus MARKER_LIFT_M. On the
    planar rig, also the marker's world z."""
    return RAFT.dimensions["length"] / 2.0 + MARKER_LIFT_M


def object_offset_in_marker(shape):
    """p_MBo [m], the object's centre in the marker frame M (axes parallel to the raft's R)."""
    return np.array([0.0, 0.0, object_height(shape) - marker_height()])


def marker_object_offset(scenario):
    """p_MBo [m] (3,), the object's centre in the frame M the pose sensor reads: on the planar rig the
    raft's marker (``object_offset_in_marker``); on the free variant the object's own frame (zero)."""
    if scenario.raft.variant != "planar":
        return np.zeros(3)
    return object_offset_in_marker(scenario.object.shape)


def free_initial_pose(scenario):
    """(p_WBo (3,) [m], R_WB (3x3)) of the free object at t = 0: ``raft.initial_position`` and
    ``raft.initial_rpy_deg`` (Drake's roll-pitch-yaw, deg), by default where the object would hang on
    the raft, [initial_xy, object_height], turned by ``initial_yaw_deg`` about z."""
    raft = scenario.raft
    if raft.initial_position is not None:
        position = np.asarray(raft.initial_position, dtype=float)
    else:
        position = np.array([*raft.initial_xy, object_height(scenario.object.shape)], dtype=float)
    rpy = raft.initial_rpy_deg if raft.initial_rpy_deg is not None else [0.0, 0.0, raft.initial_yaw_deg]
    return position, rpy_matrix(np.radians(rpy))


def initial_spatial_velocity(scenario):
    """V_WB = [w; v] (6,) [rad/s, m/s], world frame, of the object at t = 0 (free variant: its centre;
    planar: the raft, whose [vx, vy, yaw rate] are entries 3, 4 and 2): ``raft.initial_spatial_velocity``
    when given, else ``raft.initial_velocity`` [vx, vy, yaw rate]."""
    raft = scenario.raft
    if raft.initial_spatial_velocity is not None:
        return np.asarray(raft.initial_spatial_velocity, dtype=float)
    vx, vy, wz = raft.initial_velocity
    return np.array([0.0, 0.0, wz, vx, vy, 0.0], dtype=float)


def object_parameters(scenario):
    """(radius [m], conductivity [S/m]) of the simulator's wrench model for ``scenario``'s object."""
    radius = scenario.object.radius or object_sphere_radius(scenario.object.shape)
    conductivity = scenario.object.conductivity or PAPER_OBJECTS[scenario.object.shape].material.conductivity
    return radius, conductivity


def controller_belief(scenario):
    """(radius [m], conductivity [S/m], density [kg/m^3]) the controller believes in: the scenario's
    ``controller`` values, defaulting to the simulator's object (a known object)."""
    radius, conductivity = object_parameters(scenario)
    c = scenario.controller
    density = PAPER_OBJECTS[scenario.object.shape].material.density
    return (c.radius or radius, c.conductivity or conductivity, c.density or density)


def wrench_model_of(scenario):
    """(EddyCurrentWrench model name, EquivalentEllipsoid or None) for the scenario's object: "truth"
    is the sphere model for spheres and the anisotropic equivalent-ellipsoid model for the cylinder
    and the cuboid."""
    spec = PAPER_OBJECTS[scenario.object.shape]
    if scenario.object.model != "truth" or spec.shape == "sphere":
        return scenario.object.model, None
    from drake_eddy.physics.anisotropic import EquivalentEllipsoid  # scipy: only where needed

    d = spec.dimensions
    if spec.shape == "cuboid":
        return "anisotropic", EquivalentEllipsoid.of_box(d["lx"], d["ly"], d["lz"])
    return "anisotropic", EquivalentEllipsoid.of_cylinder(d["radius"], d["length"])


def coil_rotation(coil_config):
    """R_WC (3x3) of an Omnimagnet's coil frame from its CoilConfig ``rpy_deg``."""
    return rpy_matrix(np.radians(coil_config.rpy_deg))


def coil_positions(rig):
    """The Omnimagnets' dipole centres p_WC (N, 3) [m] of a RigConfig, in port order."""
    return np.array([c.position for c in rig.coils], dtype=float).reshape(-1, 3)


def make_omnimagnets(rig):
    """The Omnimagnets (drake_eddy.physics.coils) of a RigConfig, in port order (a coil's calibrated
    ``gain_matrix`` when it has one, else its scalar ``gain`` a I3), with the windings' resistance,
    inductance and voltage limit of ``rig.electrical`` (no voltage limit unless it gives one)."""
    e = rig.electrical
    resistance = rig.thermal.winding_resistance_ohm if e.resistance_ohm is None else e.resistance_ohm
    voltage = np.inf if e.voltage_limit_v is None else e.voltage_limit_v
    return [Omnimagnet(p_WC=c.position, gain=c.gain if c.gain_matrix is None else c.gain_matrix,
                       current_limit=c.current_limit, R_WC=coil_rotation(c), resistance_ohm=resistance,
                       inductance_h=e.inductance_h, voltage_limit=voltage) for c in rig.coils]


def allocator_m_max(rig):
    """The strength bound [A m^2] the allocator plans with: ``rig.m_max``, or, with a voltage limit and
    ``rig.electrical.allocator_uses_limit``, the smaller of it and the strength every coil realises at
    ``rig.freq_hz`` about any axis (Omnimagnet.max_rotating_dipole_strength_any_axis)."""
    e = rig.electrical
    if e.voltage_limit_v is None or not e.allocator_uses_limit:
        return float(rig.m_max)
    return float(min(rig.m_max, min(c.max_rotating_dipole_strength_any_axis(rig.freq_hz)
                                    for c in make_omnimagnets(rig))))


def allocator_m_max_at(rig):
    """The allocator's strength bound as a function of frequency, for allocators that choose it (an array
    of frequencies [Hz] -> [A m^2]): with a voltage limit and ``rig.electrical.allocator_uses_limit``,
    min(rig.m_max, the strength every coil realises at f about any axis); otherwise None (``rig.m_max``
    at every frequency)."""
    e = rig.electrical
    if e.voltage_limit_v is None or not e.allocator_uses_limit:
        return None
    coils = make_omnimagnets(rig)

    def m_max_at(freqs):
        freqs = np.asarray(freqs, dtype=float)
        return np.minimum(float(rig.m_max), np.min([c.max_rotating_dipole_strength_any_axis(freqs) for c in coils],
                                                   axis=0))
    return m_max_at


def camera_intrinsics_and_pose(camera_config):
    """(CameraInfo, X_WC) of the colour camera of a Drake CameraConfig (its parent frame: the world):
    the intrinsics the estimator uses and the pose of the camera's optical frame C in the world."""
    color, _ = camera_config.MakeCameras()
    X_WC = camera_config.X_PB.GetDeterministicValue().multiply(color.core().sensor_pose_in_camera_body())
    return color.core().intrinsics(), X_WC
