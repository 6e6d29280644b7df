"""Tests of the CoilOverlay LeafSystem: contract, what is drawn where, the path state, recording, bad input.

One Meshcat for the session (tests/conftest.py) (it opens a localhost port; no other network). Each test
draws under its own path prefix. What Meshcat holds is read back through its packed (msgpack) messages,
decoded by a small msgpack reader below, so the assertions compare numbers rather than look for substrings.
"""

import base64
import re
import struct

import numpy as np
import pytest
from pydrake.common.cpp_param import List
from pydrake.common.value import Value
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_eddy.systems.coil_overlay import PATH_MIN_STEP, CoilOverlay

COILS = np.array([[0.1, 0.0, -0.15], [-0.1, 0.0, -0.15], [0.0, 0.1, -0.15]])
M_MAX = 40.0
# Coil 0 active (M = 10, unnormalised axis along +x), coil 1 off (M = 0), coil 2 active (M = 30, axis -z).
DIPOLES = np.array([[10.0, 3.0, 0.0, 0.0, 12.0], [0.0, 0.0, 0.0, 1.0, 12.0], [30.0, 0.0, 0.0, -1.0, 5.0]])
P0 = np.array([0.01, -0.02, 0.0])


# --- a minimal msgpack reader (the subset Drake's Meshcat packs) -----------------------------------

def unpack(data):
    value, end = _unpack(memoryview(bytes(data)), 0)
    assert end == len(data)
    return value


def _unpack(b, i):
    t = b[i]
    if t <= 0x7f:
        return t, i + 1
    if t >= 0xe0:
        return t - 0x100, i + 1
    if 0x80 <= t <= 0x8f:
        return _map(b, i + 1, t & 0x0f)
    if 0x90 <= t <= 0x9f:
        return _array(b, i + 1, t & 0x0f)
    if 0xa0 <= t <= 0xbf:
        n = t & 0x1f
        return bytes(b[i + 1:i + 1 + n]).decode(), i + 1 + n
    fixed = {0xc0: None, 0xc2: False, 0xc3: True}
    if t in fixed:
        return fixed[t], i + 1
    numbers = {0xca: ">f", 0xcb: ">d", 0xcc: ">B", 0xcd: ">H", 0xce: ">I", 0xcf: ">Q",
               0xd0: ">b", 0xd1: ">h", 0xd2: ">i", 0xd3: ">q"}
    if t in numbers:
        size = struct.calcsize(numbers[t])
        return struct.unpack(numbers[t], b[i + 1:i + 1 + size])[0], i + 1 + size
    lengths = {0xc4: 1, 0xc5: 2, 0xc6: 4, 0xd9: 1, 0xda: 2, 0xdb: 4}  # bin / str
    if t in lengths:
        k = lengths[t]
        n = int.from_bytes(b[i + 1:i + 1 + k], "big")
        raw = bytes(b[i + 1 + k:i + 1 + k + n])
        return (raw.decode() if t >= 0xd9 else raw), i + 1 + k + n
    if t in (0xc7, 0xc8, 0xc9):  # ext: Drake packs typed arrays (type 0x17 = Float32Array, little-endian)
        k = {0xc7: 1, 0xc8: 2, 0xc9: 4}[t]
        n = int.from_bytes(b[i + 1:i + 1 + k], "big")
        ext_type = b[i + 1 + k]
        raw = bytes(b[i + 2 + k:i + 2 + k + n])
        return (np.frombuffer(raw, "<f4") if ext_type == 0x17 else (ext_type, raw)), i + 2 + k + n
    if t in (0xdc, 0xdd):
        k = 2 if t == 0xdc else 4
        return _array(b, i + 1 + k, int.from_bytes(b[i + 1:i + 1 + k], "big"))
    if t in (0xde, 0xdf):
        k = 2 if t == 0xde else 4
        return _map(b, i + 1 + k, int.from_bytes(b[i + 1:i + 1 + k], "big"))
    raise NotImplementedError(f"msgpack type byte 0x{t:02x}")


def _array(b, i, n):
    out = []
    for _ in range(n):
        value, i = _unpack(b, i)
        out.append(value)
    return out, i


def _map(b, i, n):
    out = {}
    for _ in range(n):
        key, i = _unpack(b, i)
        out[key], i = _unpack(b, i)
    return out, i


def prop(meshcat, path, name):
    return unpack(meshcat._GetPackedProperty(path, name))["value"]


def transform(meshcat, path):
    return np.array(unpack(meshcat._GetPackedTransform(path))["matrix"]).reshape(4, 4).T  # column-major


def line_vertices(meshcat, path):
    message = unpack(meshcat._GetPackedObject(path))
    (geometry,) = message["object"]["geometries"]
    return np.asarray(geometry["data"]["attributes"]["position"]["array"], dtype=float).reshape(-1, 3)


def html_commands(html):
    """The Meshcat commands embedded in a StaticHtml page, decoded."""
    return [unpack(base64.b64decode(s)) for s in re.findall(r"data:application/octet-binary;base64,([^\"]+)", html)]


# --- fixtures of the system ------------------------------------------------------------------------

def make(meshcat, prefix, **kwargs):
    return CoilOverlay(meshcat, COILS, M_MAX, body_index=1, path_prefix=prefix, **kwargs)


def fixed(overlay, dipoles=DIPOLES, p_WBo=P0):
    context = overlay.CreateDefaultContext()
    overlay.GetInputPort("dipoles").FixValue(context, np.asarray(dipoles, dtype=float).reshape(-1))
    set_body(overlay, context, p_WBo)
    return context


def set_body(overlay, context, p_WBo):
    poses = [RigidTransform(), RigidTransform(np.asarray(p_WBo, dtype=float))]  # body 0 is the world
    overlay.GetInputPort("body_poses").FixValue(context, Value[List[RigidTransform]](poses))


# --- tests -----------------------------------------------------------------------------------------

def test_contract(meshcat):
    overlay = make(meshcat, "/test_contract")
    assert overlay.num_input_ports() == 2 and overlay.num_output_ports() == 0
    dipoles, body_poses = overlay.get_input_port(0), overlay.get_input_port(1)
    assert dipoles.get_name() == "dipoles" and dipoles.size() == 5 * len(COILS)
    assert body_poses.get_name() == "body_poses"
    assert isinstance(body_poses.Allocate(), Value[List[RigidTransform]])
    context = overlay.CreateDefaultContext()
    assert context.num_abstract_states() == 1 and context.num_discrete_state_groups() == 0
    assert overlay.path_points(context).shape == (0, 3)


def test_draws_arrows_markers_and_path(meshcat):
    overlay = make(meshcat, "/test_draw")
    context = fixed(overlay)
    Simulator(overlay, context).AdvanceTo(0.25)

    for k in range(len(COILS)):
        for part in ("arrow/shaft", "arrow/tip", "off"):
            assert meshcat.HasPath(f"/test_draw/coils/coil_{k}/{part}")
        X = transform(meshcat, overlay.coil_path(k))
        np.testing.assert_allclose(X[:3, 3], COILS[k])
    assert overlay.arrow_path(0) == "/test_draw/coils/coil_0/arrow"
    # Active coils: arrow shown, marker hidden, +z of the coil frame along the normalised axis,
    # length scale M / m_max. Off coil: arrow hidden, grey marker shown.
    assert prop(meshcat, overlay.arrow_path(0), "visible") is True
    assert prop(meshcat, overlay.off_marker_path(0), "visible") is False
    assert prop(meshcat, overlay.arrow_path(1), "visible") is False
    assert prop(meshcat, overlay.off_marker_path(1), "visible") is True
    assert prop(meshcat, overlay.arrow_path(2), "visible") is True
    np.testing.assert_allclose(prop(meshcat, overlay.arrow_path(0), "scale"), [1, 1, 10 / M_MAX])
    np.testing.assert_allclose(prop(meshcat, overlay.arrow_path(2), "scale"), [1, 1, 30 / M_MAX])
    np.testing.assert_allclose(transform(meshcat, overlay.coil_path(0))[:3, 2], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(transform(meshcat, overlay.coil_path(2))[:3, 2], [0, 0, -1], atol=1e-12)
    # The unscaled arrow reaches arrow_length along +z: shaft below the cone tip's apex.
    np.testing.assert_allclose(transform(meshcat, f"{overlay.arrow_path(0)}/tip")[:3, 3], [0, 0, 0.08])

    assert meshcat.HasPath("/test_draw/object_path")
    np.testing.assert_allclose(line_vertices(meshcat, overlay.path_line_path()), [P0], atol=1e-7)

    # Switch coil 0 off and coil 1 on: the next publish follows.
    dipoles = DIPOLES.copy()
    dipoles[0, 0], dipoles[1, 0] = 0.0, 80.0  # above m_max: the arrow is capped at arrow_length
    overlay.GetInputPort("dipoles").FixValue(context, dipoles.reshape(-1))
    Simulator(overlay, context).AdvanceTo(0.45)
    assert prop(meshcat, overlay.arrow_path(0), "visible") is False
    assert prop(meshcat, overlay.off_marker_path(0), "visible") is True
    assert prop(meshcat, overlay.arrow_path(1), "visible") is True
    np.testing.assert_allclose(prop(meshcat, overlay.arrow_path(1), "scale"), [1, 1, 1])


def test_arrows_and_off_markers_start_outside_the_omnimagnet_cube(meshcat):
    """The Omnimagnet is a 70 mm cube at the coil's centre (models/omnimagnet.sdf): an arrow from the
    centre would be hidden inside it up to 35-61 mm (below M / m_max = 0.76 along a diagonal), and an off
    marker at the centre always. Whatever the axis, the arrow's base and the marker lie outside it, and
    the whole scaled arrow shows."""
    half_edge = 0.035
    overlay = make(meshcat, "/test_clearance")
    axes = np.array([[1.0, 1.0, 1.0], [0.0, 0.0, -1.0], [-1.0, 2.0, 0.5]])
    dipoles = np.column_stack([np.full(3, 4.0), axes, np.full(3, 10.0)])  # M / m_max = 0.1: a short arrow
    context = fixed(overlay, dipoles)
    Simulator(overlay, context).AdvanceTo(0.05)

    def world(path_chain):
        X = np.eye(4)
        for path in path_chain:
            X = X @ transform(meshcat, path)
        return X

    for k in range(len(COILS)):
        X_WArrow = world([overlay.coil_path(k), overlay.arrow_path(k)])
        base = X_WArrow[:3, 3] - COILS[k]
        assert np.max(np.abs(base)) > half_edge and np.linalg.norm(base) > np.sqrt(3) * half_edge
        np.testing.assert_allclose(X_WArrow[:3, 2], axes[k] / np.linalg.norm(axes[k]), atol=1e-12)
        np.testing.assert_allclose(prop(meshcat, overlay.arrow_path(k), "scale"), [1, 1, 0.1])
    off = DIPOLES.copy()
    off[:, 0] = 0.0
    overlay.GetInputPort("dipoles").FixValue(context, off.reshape(-1))
    Simulator(overlay, context).AdvanceTo(0.15)
    for k in range(len(COILS)):
        p = world([overlay.coil_path(k), overlay.off_marker_path(k)])[:3, 3] - COILS[k]
        assert prop(meshcat, overlay.off_marker_path(k), "visible") is True
        assert p[2] - 0.1 * 0.08 > half_edge and np.allclose(p[:2], 0)  # the whole sphere above the cube


def test_invalid_dipole_rows_are_drawn_off(meshcat):
    overlay = make(meshcat, "/test_invalid")
    dipoles = DIPOLES.copy()
    dipoles[0, 1] = np.nan  # non-finite axis
    dipoles[2, 1:4] = 0.0   # zero axis
    context = fixed(overlay, dipoles)
    Simulator(overlay, context).AdvanceTo(0.05)
    for k in range(len(COILS)):
        assert prop(meshcat, overlay.arrow_path(k), "visible") is False
        assert prop(meshcat, overlay.off_marker_path(k), "visible") is True


def test_path_grows_only_when_the_body_moves(meshcat):
    overlay = make(meshcat, "/test_grow")
    context = fixed(overlay)
    simulator = Simulator(overlay, context)
    simulator.AdvanceTo(0.35)
    np.testing.assert_allclose(overlay.path_points(context), [P0])
    simulator.AdvanceTo(0.75)  # still: no new point
    np.testing.assert_allclose(overlay.path_points(context), [P0])

    set_body(overlay, context, P0 + [0.4 * PATH_MIN_STEP, 0, 0])  # below the 0.5 mm step
    simulator.AdvanceTo(1.05)
    assert len(overlay.path_points(context)) == 1

    p1 = P0 + [0.0, 0.01, 0.0]
    set_body(overlay, context, p1)
    simulator.AdvanceTo(1.35)
    np.testing.assert_allclose(overlay.path_points(context), [P0, p1])
    simulator.AdvanceTo(1.55)
    np.testing.assert_allclose(overlay.path_points(context), [P0, p1])
    # The publish draws the state: the line's vertices are the path points.
    np.testing.assert_allclose(line_vertices(meshcat, overlay.path_line_path()), [P0, p1], atol=1e-7)


def test_path_is_capped_dropping_the_oldest(meshcat):
    overlay = make(meshcat, "/test_cap", max_path_points=3)
    context = fixed(overlay)
    simulator = Simulator(overlay, context)
    points = [P0 + [0.01 * i, 0.0, 0.0] for i in range(6)]
    for i, p in enumerate(points):
        set_body(overlay, context, p)
        simulator.AdvanceTo(0.15 + 0.2 * i)
        assert len(overlay.path_points(context)) == min(i + 1, 3)
    np.testing.assert_allclose(overlay.path_points(context), points[-3:])
    np.testing.assert_allclose(line_vertices(meshcat, overlay.path_line_path()), points[-3:], atol=1e-7)


def test_path_lives_in_the_context(meshcat):
    overlay = make(meshcat, "/test_context")
    moved = fixed(overlay)
    simulator = Simulator(overlay, moved)
    simulator.AdvanceTo(0.15)
    set_body(overlay, moved, P0 + [0.02, 0, 0])
    simulator.AdvanceTo(0.35)
    assert len(overlay.path_points(moved)) == 2
    assert len(overlay.path_points(overlay.CreateDefaultContext())) == 0
    clone = moved.Clone()
    np.testing.assert_allclose(overlay.path_points(clone), overlay.path_points(moved))


def test_recording_and_static_html(meshcat):
    overlay = make(meshcat, "/test_rec")
    context = fixed(overlay)
    simulator = Simulator(overlay, context)
    meshcat.StartRecording()
    try:
        simulator.AdvanceTo(0.25)
        dipoles = DIPOLES.copy()
        dipoles[0, 0] = 0.0  # coil 0 switches off at t = 0.3
        overlay.GetInputPort("dipoles").FixValue(context, dipoles.reshape(-1))
        set_body(overlay, context, P0 + [0, 0, 0.03])
        simulator.AdvanceTo(0.55)
    finally:
        meshcat.StopRecording()
    meshcat.PublishRecording()
    html = meshcat.StaticHtml()
    meshcat.DeleteRecording()
    assert isinstance(html, str) and len(html) > 1000 and "<html" in html.lower()

    commands = html_commands(html)
    objects = {c["path"] for c in commands if c["type"] == "set_object"}
    assert {f"{overlay.arrow_path(0)}/shaft", f"{overlay.arrow_path(0)}/tip", overlay.off_marker_path(1),
            overlay.path_line_path()} <= objects
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    tracks = {(a["path"], track["name"]): track for a in animation["animations"] for track in a["clip"]["tracks"]}
    visible = tracks[(overlay.arrow_path(0), ".visible")]
    # One keyframe per publish (t = 0, 0.1, ..., 0.5; key times are frames at the recording's fps):
    # on until t = 0.2, off from t = 0.3.
    fps = meshcat.get_mutable_recording().frames_per_second()
    keys = sorted((key["time"], key["value"]) for key in visible["keys"])
    assert [value for _, value in keys] == [True] * 3 + [False] * 3
    np.testing.assert_allclose([frame / fps for frame, _ in keys], np.arange(6) * 0.1, atol=1.01 / fps)
    assert (overlay.arrow_path(2), ".scale") in tracks
    assert (overlay.coil_path(0), ".position") in tracks and (overlay.coil_path(0), ".quaternion") in tracks
    # The path is geometry (not animatable): the page holds the whole trace.
    (line,) = [c for c in commands if c["type"] == "set_object" and c["path"] == overlay.path_line_path()]
    (geometry,) = line["object"]["geometries"]
    np.testing.assert_allclose(np.reshape(geometry["data"]["attributes"]["position"]["array"], (-1, 3)),
                               [P0, P0 + [0, 0, 0.03]], atol=1e-7)


def test_wires_to_a_multibody_plant(meshcat):
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=1e-3)
    body = plant.AddRigidBody("object", SpatialInertia.SolidSphereWithMass(0.01, 0.02))
    plant.mutable_gravity_field().set_gravity_vector([0, 0, 0])
    plant.Finalize()
    overlay = builder.AddSystem(CoilOverlay(meshcat, COILS, M_MAX, body.index(), path_prefix="/test_wire"))
    source = builder.AddSystem(ConstantVectorSource(DIPOLES.reshape(-1)))
    builder.Connect(source.get_output_port(), overlay.GetInputPort("dipoles"))
    builder.Connect(plant.get_body_poses_output_port(), overlay.GetInputPort("body_poses"))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetFreeBodyPose(plant_context, body, RigidTransform(P0))
    plant.SetFreeBodySpatialVelocity(plant_context, body, SpatialVelocity(w=np.zeros(3), v=[0.1, 0.0, 0.0]))
    Simulator(diagram, context).AdvanceTo(0.3)
    points = overlay.path_points(overlay.GetMyContextFromRoot(context))
    assert len(points) == 3  # t = 0, 0.1, 0.2 (1 cm apart)
    np.testing.assert_allclose(points[:, 0], P0[0] + [0.0, 0.01, 0.02], atol=1e-9)


@pytest.mark.parametrize("m_max", [0.0, -5.0, np.nan, np.inf])
def test_bad_m_max_raises(meshcat, m_max):
    with pytest.raises(ValueError, match="m_max"):
        CoilOverlay(meshcat, COILS, m_max, body_index=1)


@pytest.mark.parametrize("kwargs, name", [
    (dict(publish_period=0.0), "publish_period"), (dict(arrow_length=-0.1), "arrow_length"),
    (dict(max_path_points=0), "max_path_points"),
    (dict(clearance=-0.01), "clearance"), (dict(coil_positions=np.zeros((3, 2))), "coil_positions"),
    (dict(meshcat=None), "meshcat")])
def test_bad_parameters_raise(meshcat, kwargs, name):
    args = dict(meshcat=meshcat, coil_positions=COILS, m_max=M_MAX, body_index=1) | kwargs
    with pytest.raises(ValueError, match=name):
        CoilOverlay(**args)
