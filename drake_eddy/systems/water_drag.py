"""WaterDrag: linear-plus-quadratic drag of the water on the floating raft."""

import numpy as np
from pydrake.common.cpp_param import List
from pydrake.common.value import Value
from pydrake.multibody.math import SpatialForce, SpatialVelocity
from pydrake.multibody.plant import ExternallyAppliedSpatialForce_
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import LeafSystem

from drake_eddy.physics.checks import check_positive
from drake_eddy.physics.drag import drag_wrench
from drake_eddy.signals import FORCE, TORQUE


class WaterDrag(LeafSystem):
    """Water drag on body ``body_index`` (the raft), applied at the body origin Bo.

    Input port ``body_spatial_velocities``: the MultibodyPlant's output (``List[SpatialVelocity]``,
    V_WB of each body origin, world frame). Output port ``spatial_forces``:
    ``List[ExternallyAppliedSpatialForce]`` with one entry, physics.drag.drag_wrench of the body's velocity
    (for the plant's ``applied_spatial_force`` port, through a multiplexer with the other forces).
    Coefficients [N s/m, N s^2/m^2, N m s, N m s^2] are non-negative.
    """

    def __init__(self, body_index, linear, quadratic, angular_linear, angular_quadratic):
        super().__init__()
        coefficients = dict(linear=linear, quadratic=quadratic, angular_linear=angular_linear,
                            angular_quadratic=angular_quadratic)
        for name, value in coefficients.items():
            check_positive(f"drag coefficient {name}", value, allow_zero=True)
        self._coefficients = coefficients
        self._body_index = BodyIndex(int(body_index))
        self._index = int(body_index)
        self._velocities = self.DeclareAbstractInputPort(
            "body_spatial_velocities", Value[List[SpatialVelocity]]())
        self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: Value[List[ExternallyAppliedSpatialForce_[float]]](), self._calc)

    def _calc(self, context, output):
        V_WB = self._velocities.Eval(context)[self._index].get_coeffs()
        wrench = drag_wrench(V_WB, **self._coefficients)
        force = ExternallyAppliedSpatialForce_[float]()
        force.body_index = self._body_index
        force.p_BoBq_B = np.zeros(3)
        force.F_Bq_W = SpatialForce(tau=wrench[TORQUE], f=wrench[FORCE])
        output.set_value([force])
