"""WaterDisturbance: a slow random force and torque of the moving water on the raft."""

import numpy as np
from pydrake.common.cpp_param import List
from pydrake.common.value import Value
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce_
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import LeafSystem

from drake_eddy.physics.checks import check_positive, check_positives
from drake_eddy.physics.ou import ou_decay, ou_start, ou_step

WATER_STREAM = 0x3A7E
"""The first entry of the disturbance's generator seed (keeps its draws apart from the other ones)."""


class WaterDisturbance(LeafSystem):
    """A horizontal force (f_x, f_y) and a torque tau_z on body ``body_index`` (the raft), at its origin:
    three independent Ornstein-Uhlenbeck processes (physics.ou) of stationary standard deviations
    ``force_std_n`` [N] (each axis) and ``torque_std_nm`` [N m] and correlation time ``time_constant_s``
    [s], sampled exactly every ``period_s`` s and held between samples (the water's currents and eddies,
    slow against the period). Stationary from t = 0: the initial value is a draw of the stationary
    distribution. Step k's draws come from numpy's generator seeded with (WATER_STREAM, ``seed``, k):
    reproducible and independent of the other seeded draws.

    State: discrete [f_x, f_y, tau_z]; output port ``spatial_forces``:
    ``List[ExternallyAppliedSpatialForce]`` with one entry (for the plant's applied_spatial_force, through
    the station's multiplexer), computed from the state alone (no direct feedthrough; no input).
    """

    def __init__(self, body_index, force_std_n, torque_std_nm, time_constant_s=30.0, period_s=0.1, seed=0):
        super().__init__()
        force, torque = check_positives(allow_zero=True, force_std_n=force_std_n, torque_std_nm=torque_std_nm)
        self._period = check_positive("period_s", period_s)
        self._decay = ou_decay(self._period, time_constant_s)
        self._std = np.array([force, force, torque])
        self._seed = int(seed)
        self._body_index = BodyIndex(int(body_index))
        self._state = self.DeclareDiscreteState(ou_start(self._std, self._draws(0)))
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self.DeclareAbstractOutputPort("spatial_forces", lambda: Value[List[ExternallyAppliedSpatialForce_[float]]](),
                                       self._calc, prerequisites_of_calc={self.xd_ticket()})

    def _draws(self, k):
        return np.random.default_rng([WATER_STREAM, self._seed, int(k)]).standard_normal(3)

    def disturbance(self, context):
        """[f_x, f_y, tau_z] [N, N, N m] now."""
        return context.get_discrete_state(self._state).get_value().copy()

    def _update(self, context, discrete_state):
        k = int(round(context.get_time() / self._period)) + 1
        x = ou_step(self.disturbance(context), self._std, self._decay, self._draws(k))
        discrete_state.get_mutable_vector(self._state).set_value(x)

    def _calc(self, context, output):
        fx, fy, tau_z = self.disturbance(context)
        force = ExternallyAppliedSpatialForce_[float]()
        force.body_index = self._body_index
        force.p_BoBq_B = np.zeros(3)
        force.F_Bq_W = SpatialForce(tau=[0.0, 0.0, tau_z], f=[fx, fy, 0.0])
        output.set_value([force])
