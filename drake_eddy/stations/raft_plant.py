"""The raft plant: a MultibodyPlant with the floating raft, the object under it, the tank and the coils.

Frames: world W has its origin at the centre of the water surface, z up. The raft's body frame R has
its origin at the centre of the foam disc; the object's body frame B (its centre) hangs below R
(welded to ``raft::object_mount``); the marker frame M (``raft::marker``) sits on the raft's top face.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import PlanarJoint

from drake_eddy.models_path import PACKAGE_NAME, add_package
from drake_eddy.realism import truth_errors
from drake_eddy.rig import coil_rotation


@dataclass
class RaftPlant:
    """What ``AddRaftPlant`` added: the plant, its scene graph, the raft and object bodies (the object's
    body origin is its centre), the marker frame's pose on the raft X_RM and the variant."""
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

    ``planar`` variant: a PlanarJoint (x, y, yaw in the world's x-y plane) carries the raft; gravity acts
    normal to the plane (buoyancy balances it). ``free`` variant: a free 6-DOF raft with zero gravity.
    The object is welded under the raft's centre, or off it by ``realism.truth_errors(scenario).object_offset``
    (realism.calibration_errors.object_offset_std_m; the controller believes it centred).
    The plant is discrete with period ``time_step`` [s] (default ``scenario.time_step``). Its output
    ports are computed from the current state, not sampled: a sampled port reports over a step the
    state at the step's end, so a sensor sampling it at t sees the pose of t + time_step.
    """
    config = MultibodyPlantConfig(time_step=scenario.time_step if time_step is None else time_step,
                                  use_sampled_output_ports=False)
    plant, scene_graph = AddMultibodyPlant(config, builder)
    parser = Parser(plant)
    parser.SetAutoRenaming(True)
    add_package(parser)
    url = f"package://{PACKAGE_NAME}"
    (raft_instance,) = parser.AddModels(url=f"{url}/raft.sdf")
    shape = scenario.object.shape
    (object_instance,) = parser.AddModels(url=f"{url}/{shape}.sdf")
    (tank,) = parser.AddModels(url=f"{url}/tank.sdf")
    world = plant.world_frame()
    plant.WeldFrames(world, plant.GetFrameByName("tank", tank), RigidTransform())
    for coil in scenario.rig.coils:
        (magnet,) = parser.AddModels(url=f"{url}/omnimagnet.sdf")
        plant.WeldFrames(world, plant.GetFrameByName("omnimagnet", magnet), coil_pose(coil))
    raft = plant.GetBodyByName("raft", raft_instance)
    body = plant.GetBodyByName(shape, object_instance)
    # The object hangs on the raft's axis, or off it by the drawn calibration error (realism).
    offset = truth_errors(scenario).object_offset
    plant.WeldFrames(plant.GetFrameByName("object_mount", raft_instance),
                     plant.GetFrameByName("mount", object_instance), RigidTransform(offset))
    X_RM = plant.GetFrameByName("marker", raft_instance).GetFixedPoseInBodyFrame()

    xy = np.asarray(scenario.raft.initial_xy, dtype=float)
    yaw = np.radians(scenario.raft.initial_yaw_deg)
    if scenario.raft.variant == "planar":
        joint = plant.AddJoint(PlanarJoint("raft_planar", world, raft.body_frame(), damping=np.zeros(3)))
        joint.set_default_pose(xy, yaw)
    else:
        plant.mutable_gravity_field().set_gravity_vector(np.zeros(3))
        plant.SetDefaultFloatingBaseBodyPose(raft, RigidTransform(RotationMatrix.MakeZRotation(yaw), [*xy, 0.0]))
    plant.Finalize()
    return RaftPlant(plant=plant, scene_graph=scene_graph, raft=raft, object=body, X_RM=X_RM,
                     variant=scenario.raft.variant)

