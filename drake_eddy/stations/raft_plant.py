"""The raft plant: a MultibodyPlant with the floating raft, the object under it, the tank and the coils.

Frames: world W has its origin at the centre of the water surface, z up. The raft's body frame R has
its origin at the centre of the foam disc; the object's body frame B (its centre) hangs below R
(welded to ``raft::object_mount``); the marker frame M (``raft::marker``) sits on the raft's top face.

The microgravity variant (``raft.variant: free``) is the free object alone: no raft, no tank, no water,
no gravity. Its one free body is the object (frame B at its centre), and the pose sensor reads the
object's own frame (M = B): ``RaftPlant.raft`` and ``RaftPlant.object`` are then the same body and
``X_RM`` is the identity.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import PlanarJoint

from drake_eddy.models_path import PACKAGE_NAME, add_package
from drake_eddy.realism import truth_errors
from drake_eddy.rig import coil_rotation, free_initial_pose


@dataclass
class RaftPlant:
    """What ``AddRaftPlant`` added: the plant, its scene graph, the raft and object bodies (the object's
    body origin is its centre), the marker frame's pose on the raft X_RM and the variant. On the free
    variant the raft is the object itself and X_RM the identity (module docstring)."""
    plant: object
    scene_graph: object
    raft: object
    object: object
    X_RM: RigidTransform
    variant: str


def coil_pose(coil_config):
    """X_WC of an Omnimagnet from its CoilConfig."""
    return RigidTransform(RotationMatrix(coil_rotation(coil_config)), np.asarray(coil_config.position, float))


def AddRaftPlant(builder, scenario, time_step=None):
    """Adds the plant and scene graph for ``scenario`` to ``builder``; returns a RaftPlant.

    ``planar`` variant: a PlanarJoint (x, y, yaw in the world's x-y plane) carries the raft with the
    object under it, in the tank; gravity acts normal to the plane (buoyancy balances it). ``free``
    variant: the object alone as a free 6-DOF body with zero gravity, at ``rig.free_initial_pose``
    (module docstring). On the planar variant the object is welded under the raft's centre, or off it
    by ``realism.truth_errors(scenario).object_offset`` (realism.calibration_errors.object_offset_std_m;
    the controller believes it centred). The plant is discrete with period ``time_step`` [s] (default
    ``scenario.time_step``). Its output ports are computed from the current state, not sampled: a
    sampled port reports over a step the state at the step's end, so a sensor sampling it at t sees the
    pose of t + time_step.
    """
    config = MultibodyPlantConfig(time_step=scenario.time_step if time_step is None else time_step,
                                  use_sampled_output_ports=False)
    plant, scene_graph = AddMultibodyPlant(config, builder)
    parser = Parser(plant)
    parser.SetAutoRenaming(True)
    add_package(parser)
    url = f"package://{PACKAGE_NAME}"
    free = scenario.raft.variant != "planar"
    shape = scenario.object.shape
    raft_instance = None if free else parser.AddModels(url=f"{url}/raft.sdf")[0]
    (object_instance,) = parser.AddModels(url=f"{url}/{shape}.sdf")
    world = plant.world_frame()
    if not free:
        (tank,) = parser.AddModels(url=f"{url}/tank.sdf")
        plant.WeldFrames(world, plant.GetFrameByName("tank", tank), RigidTransform())
    for coil in scenario.rig.coils:
        (magnet,) = parser.AddModels(url=f"{url}/omnimagnet.sdf")
        plant.WeldFrames(world, plant.GetFrameByName("omnimagnet", magnet), coil_pose(coil))
    body = plant.GetBodyByName(shape, object_instance)
    if free:
        plant.mutable_gravity_field().set_gravity_vector(np.zeros(3))
        position, R_WB = free_initial_pose(scenario)
        plant.SetDefaultFloatingBaseBodyPose(body, RigidTransform(RotationMatrix(R_WB), position))
        plant.Finalize()
        return RaftPlant(plant=plant, scene_graph=scene_graph, raft=body, object=body, X_RM=RigidTransform(),
                         variant=scenario.raft.variant)
    raft = plant.GetBodyByName("raft", raft_instance)
    # The object hangs on the raft's axis, or off it by the drawn calibration error (realism).
    offset = truth_errors(scenario).object_offset
    plant.WeldFrames(plant.GetFrameByName("object_mount", raft_instance),
                     plant.GetFrameByName("mount", object_instance), RigidTransform(offset))
    X_RM = plant.GetFrameByName("marker", raft_instance).GetFixedPoseInBodyFrame()
    joint = plant.AddJoint(PlanarJoint("raft_planar", world, raft.body_frame(), damping=np.zeros(3)))
    joint.set_default_pose(np.asarray(scenario.raft.initial_xy, dtype=float), np.radians(scenario.raft.initial_yaw_deg))
    plant.Finalize()
    return RaftPlant(plant=plant, scene_graph=scene_graph, raft=raft, object=body, X_RM=X_RM,
                     variant=scenario.raft.variant)
