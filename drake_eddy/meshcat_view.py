"""How Meshcat shows the rig: the camera framing the tank and the coils, and what each drawn thing is.

``SetRigView(meshcat)`` puts Meshcat's camera above the tank at an angle, looking at the raft's plane
(the live page and, set before recording, the replay.html written from it open on the rig rather than
at Meshcat's default view, where the 0.62 m tank is a small box on the grid), and hides Meshcat's grid
and axes (the floor grid at z = 0 cuts through the water). ``DrawRig(meshcat, scenario)`` draws the tank
and the Omnimagnets where no simulated plant does (rig runs). ``RIG_VIEW_LEGEND`` names what is drawn
(the README quotes it), ``OPERATOR_LEGEND`` what the operator's page adds, and ``with_legend(html)``
puts a legend on a replay.html. On the free variant (microgravity) ``SetSceneView`` frames the coils
around the workspace instead and ``MICROGRAVITY_VIEW_LEGEND`` names what is drawn (``scene_legend``).
"""

import html as html_escape

import numpy as np

CAMERA_IN_WORLD = np.array([0.16, -0.40, 0.36])
"""Meshcat's camera [m], world frame (z up): in front of the tank's -y side, above the water."""
TARGET_IN_WORLD = np.array([0.0, -0.01, -0.07])
"""Where it looks [m]: the tank centre, between the raft's plane and the coils."""
CAMERA_FOV_DEG = 75.0
"""Meshcat's default camera: a perspective camera of this vertical field of view [deg] (meshcat.js)."""

RIG_VIEW_LEGEND = (
    "tank (blue, translucent): the water tank, 0.62 x 0.38 m, water surface at z = 0",
    "four dark grey cubes under the tank: the Omnimagnets, numbered 0-3 in port order from (+x, +y) anticlockwise",
    "white disc with the ArUco marker: the raft; the copper or aluminium object hangs under it",
    "orange arrow at a coil: its rotation axis, length proportional to its dipole strength M / m_max; "
    "a grey ball: the coil is off",
    "blue line: the path the object has traced",
    "translucent green disc (rig runs): the control stack's estimate of the raft",
)
OPERATOR_LEGEND = (
    "ball above each coil (operator's page): green healthy, amber derated (hot), red off for a fault or no status",
    "magenta ball and stick: the controller's reference pose; magenta line: the planned path; "
    "red line: the tracking error from the estimated object to the reference",
    "red ring around the raft: its pose is stale (older than the controller's max_staleness)",
    "red outline of the tank: coils stopped by the operator; amber outline: the reference paused",
)


def SetRigView(meshcat):
    """Points ``meshcat``'s camera at the rig (CAMERA_IN_WORLD looking at TARGET_IN_WORLD) and hides
    Meshcat's grid and axes."""
    meshcat.SetCameraPose(CAMERA_IN_WORLD, TARGET_IN_WORLD)
    meshcat.SetProperty("/Grid", "visible", False)
    meshcat.SetProperty("/Axes", "visible", False)


def DrawRig(meshcat, scenario, prefix="rig"):
    """Draws the tank and ``scenario``'s Omnimagnets (models/tank.sdf, omnimagnet.sdf at the rig's coil
    poses) in ``meshcat`` under ``prefix``, once: for the rig process, which has no plant to draw them."""
    from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams
    from pydrake.math import RigidTransform
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    from drake_eddy.models_path import PACKAGE_NAME, add_package
    from drake_eddy.stations.raft_plant import coil_pose

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    parser = Parser(plant)
    parser.SetAutoRenaming(True)
    add_package(parser)
    (tank,) = parser.AddModels(url=f"package://{PACKAGE_NAME}/tank.sdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("tank", tank), RigidTransform())
    for coil in scenario.rig.coils:
        (magnet,) = parser.AddModels(url=f"package://{PACKAGE_NAME}/omnimagnet.sdf")
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("omnimagnet", magnet), coil_pose(coil))
    plant.Finalize()
    MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, MeshcatVisualizerParams(prefix=prefix))
    diagram = builder.Build()
    diagram.ForcedPublish(diagram.CreateDefaultContext())


LEGEND_ID = "drake-eddy-legend"


def with_legend(page, lines=RIG_VIEW_LEGEND, title="What is drawn"):
    """The Meshcat page ``page`` (StaticHtml's text) with a legend box of ``lines`` at its bottom left
    (an HTML element with id LEGEND_ID, inserted before the closing body tag)."""
    items = "".join(f"<li>{html_escape.escape(line)}</li>" for line in lines)
    box = (f'<div id="{LEGEND_ID}" style="position: fixed; left: 8px; bottom: 8px; max-width: 46em; '
           'padding: 6px 10px; background: rgba(255, 255, 255, 0.85); font: 12px sans-serif; '
           f'border-radius: 4px; z-index: 10;"><b>{html_escape.escape(title)}</b><ul style="margin: 4px 0 0 0; '
           f'padding-left: 1.2em;">{items}</ul></div>\n')
    end = page.rfind("</body>")
    if end < 0:
        raise ValueError("page has no </body>: not a Meshcat page")
    return page[:end] + box + page[end:]


MICROGRAVITY_CAMERA_IN_WORLD = np.array([0.32, -0.42, 0.22])
"""Meshcat's camera [m] for the free variant: outside the coils' tetrahedron, a little above it."""
MICROGRAVITY_TARGET_IN_WORLD = np.array([0.0, 0.0, 0.0])
"""Where it looks on the free variant [m]: the workspace centre."""

MICROGRAVITY_VIEW_LEGEND = (
    "four dark grey cubes around the centre: the Omnimagnets (a tetrahedron, 0.15 m from the centre)",
    "the copper or aluminium object, alone: no raft, no tank, no gravity",
    "orange arrow at a coil: its rotation axis, length proportional to M / m_max; a grey ball: the coil is off",
    "translucent green ghost with axes: the reference pose (red, green, blue: its x, y, z axes)",
    "magenta arrow at the object: its (estimated) angular velocity, 0.2 m per rad/s",
    "blue line: the path the object has traced",
)


def SetSceneView(meshcat, scenario):
    """``SetRigView`` on the water rig; on the free variant, a view of the coils around the workspace
    (MICROGRAVITY_CAMERA_IN_WORLD looking at the centre), Meshcat's grid and axes hidden as well."""
    if scenario.raft.variant == "free":
        meshcat.SetCameraPose(MICROGRAVITY_CAMERA_IN_WORLD, MICROGRAVITY_TARGET_IN_WORLD)
        meshcat.SetProperty("/Grid", "visible", False)
        meshcat.SetProperty("/Axes", "visible", False)
    else:
        SetRigView(meshcat)


def scene_legend(scenario):
    """What is drawn for ``scenario``: RIG_VIEW_LEGEND on the water rig, MICROGRAVITY_VIEW_LEGEND on the
    free variant."""
    return MICROGRAVITY_VIEW_LEGEND if scenario.raft.variant == "free" else RIG_VIEW_LEGEND
