"""RaftTilt: the raft's slight roll and pitch on the moving water, applied to the bodies' poses."""

import numpy as np
from pydrake.common.cpp_param import List
from pydrake.common.value import Value
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem

from drake_eddy.physics.checks import check_positive
from drake_eddy.physics.geometry import exp_rotation
from drake_eddy.physics.ou import ou_decay, ou_start, ou_step

TILT_STREAM = 0x7117
"""The first entry of the tilt's generator seed."""


class RaftTilt(LeafSystem):
    """The planar raft's tilt: rotations about world x and y through the raft's origin Ro (the centre of
    its disc), two independent Ornstein-Uhlenbeck processes (physics.ou) of stationary standard
    deviation ``tilt_std_rad`` [rad] and correlation time ``time_constant_s`` [s], updated every
    ``period_s`` s (stationary from t = 0; step k's draws from the generator seeded with (TILT_STREAM,
    ``seed``, k)).

    The plant stays planar; what the tilt changes is where the raft's parts are. Input port
    ``body_poses`` (the plant's ``List[RigidTransform]``); output port ``body_poses``: the same list with
    the bodies ``body_indices`` (the raft and what is welded to it) turned by R_t = exp([tilt_x, tilt_y,
    0]) about Ro: R_WB' = R_t R_WB, p_WB' = p_WRo + R_t (p_WB - p_WRo). The ideal marker sensor reading
    these sees the marker tilted and displaced (by its height above Ro times the tilt: 21 um at 2 mrad);
    the eddy-current wrench sees the object where it is (the copper sphere's centre 30 mm below Ro:
    60 um at 2 mrad; its drop, 30 mm x tilt^2 / 2, is 0.06 um). ``body_indices[0]`` is the raft.
    Direct feedthrough (the poses), state [tilt_x, tilt_y] [rad].
    """

    def __init__(self, body_indices, tilt_std_rad, time_constant_s=5.0, period_s=0.1, seed=0):
        super().__init__()
        self._bodies = [int(i) for i in body_indices]
        if not self._bodies:
            raise ValueError("body_indices must name the raft (first) and the bodies welded to it")
        self._std = check_positive("tilt_std_rad", tilt_std_rad, allow_zero=True)
        self._period = check_positive("period_s", period_s)
        self._decay = ou_decay(self._period, time_constant_s)
        self._seed = int(seed)
        self._state = self.DeclareDiscreteState(ou_start(self._std, self._draws(0)))
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self._poses = self.DeclareAbstractInputPort("body_poses", Value[List[RigidTransform]]())
        self.DeclareAbstractOutputPort("body_poses", lambda: Value[List[RigidTransform]](), self._calc)

    def _draws(self, k):
        return np.random.default_rng([TILT_STREAM, self._seed, int(k)]).standard_normal(2)

    def tilt(self, context):
        """[tilt_x, tilt_y] [rad]: the rotation vector's world x and y components now."""
        return context.get_discrete_state(self._state).get_value().copy()

    def _update(self, context, discrete_state):
        k = int(round(context.get_time() / self._period)) + 1
        discrete_state.get_mutable_vector(self._state).set_value(
            ou_step(self.tilt(context), self._std, self._decay, self._draws(k)))

    def _calc(self, context, output):
        poses = list(self._poses.Eval(context))
        R_t = exp_rotation([*self.tilt(context), 0.0])
        p_WRo = poses[self._bodies[0]].translation()
        for i in self._bodies:
            X = poses[i]
            poses[i] = RigidTransform(RotationMatrix(R_t @ X.rotation().matrix()),
                                      p_WRo + R_t @ (X.translation() - p_WRo))
        output.set_value(poses)
