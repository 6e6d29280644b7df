"""EddyCurrentWrench: the eddy-current force and torque on the object, applied to the plant."""

import warnings

import numpy as np
from pydrake.common.cpp_param import List
from pydrake.common.value import Value
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce, SpatialVelocity
from pydrake.multibody.plant import ExternallyAppliedSpatialForce_
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_eddy.physics.anisotropic import anisotropic_wrench_multi
from drake_eddy.physics.wrench_model import continuous_wrench, induced_dipole_wrench_unchecked
from drake_eddy.signals import AXIS, COMMAND_SIZE, FORCE, FREQ, STRENGTH, TORQUE, active_rows, coil_rows

MODELS = ("truth", "continuous", "anisotropic")
MIN_DISTANCE_RATIO = 3.0  # the far-field models hold for rho >= 3 r (physics.md section 2)


class ModelValidityWarning(UserWarning):
    """The object is closer to a source than the wrench model's far-field validity allows."""


class EddyCurrentWrench(LeafSystem):
    """Time-averaged eddy-current wrench on a conducting sphere from rotating source dipoles.

    Input ports:
    - ``body_poses``: the MultibodyPlant's ``body_poses`` output (``List[RigidTransform]``, X_WB per body).
    - ``dipoles`` (5N): per coil [M [A m^2], w_x, w_y, w_z (unit axis, world), f [Hz]], e.g. CoilArray's
      output. Rows with M <= 0, a zero or non-finite axis or a negative frequency are off (no wrench).
    - ``body_spatial_velocities`` (optional): the MultibodyPlant's ``body_spatial_velocities`` output
      (``List[SpatialVelocity]``, V_WB per body, world frame). The angular velocity w_WB of body
      ``body_index`` is the object's spin for the "truth" and "anisotropic" models (physics.md section 9;
      the "continuous" belief ignores it). Unconnected: no spin (the object's wrench as at rest).
    Output ports:
    - ``spatial_forces``: ``List[ExternallyAppliedSpatialForce]`` with one entry, for the plant's
      ``applied_spatial_force`` input: the wrench on body ``body_index`` at the sphere centre Bc.
    - ``wrench`` (6): the same wrench [tau; f] in the world frame, torque about Bc [N m, N], for logging.

    The sphere centre Bc sits at ``p_BoBc_B`` [m] in the body frame B; coil k's dipole sits at
    ``coil_positions[k]`` [m], world frame. ``model``: "truth" (induced point dipole, same-frequency
    sources interfering; the simulator's physics) or "continuous" (the seed's continuous model summed
    over active coils; the controller's belief) or "anisotropic" (the truth model for a nonspherical
    body: the ``ellipsoid``'s polarizability tensor (physics.anisotropic.EquivalentEllipsoid), turned
    with the body's orientation R_WB; the radius parameter then only sets the validity warning). The
    object's radius [m] and conductivity [S/m] are the numeric parameter ``[radius, conductivity]`` of
    the Context (``set_object_parameters``).
    Outside the models' validity (rho < 3 r for an active coil) the system warns once and keeps computing.
    """

    def __init__(self, body_index, coil_positions, radius, conductivity, p_BoBc_B=(0.0, 0.0, 0.0),
                 model="truth", ellipsoid=None):
        super().__init__()
        if model not in MODELS:
            raise ValueError(f"model must be one of {MODELS}, got {model!r}")
        if (model == "anisotropic") != (ellipsoid is not None):
            raise ValueError("model 'anisotropic' needs an ellipsoid, and only it takes one")
        self._ellipsoid = ellipsoid
        self._model = model
        self._body_index = BodyIndex(int(body_index))
        self._index = int(body_index)
        self._coil_positions = np.asarray(coil_positions, dtype=float).reshape(-1, 3)
        self._p_BoBc_B = np.asarray(p_BoBc_B, dtype=float).reshape(3)
        self._validate_parameters(radius, conductivity)
        self._warned = False  # diagnostics only: never affects an output
        n = len(self._coil_positions)
        self._body_poses = self.DeclareAbstractInputPort("body_poses", Value[List[RigidTransform]]())
        self._dipoles = self.DeclareVectorInputPort("dipoles", COMMAND_SIZE * n)
        self._velocities = self.DeclareAbstractInputPort("body_spatial_velocities", Value[List[SpatialVelocity]]())
        self.DeclareNumericParameter(BasicVector([float(radius), float(conductivity)]))
        self._wrench = self.DeclareVectorOutputPort("wrench", 6, self._calc_wrench)
        self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: Value[List[ExternallyAppliedSpatialForce_[float]]](),
            self._calc_spatial_forces)

    @staticmethod
    def _validate_parameters(radius, conductivity):
        if not (np.isfinite(radius) and radius > 0):
            raise ValueError(f"radius must be finite and > 0 m, got {radius!r}")
        if not (np.isfinite(conductivity) and conductivity >= 0):
            raise ValueError(f"conductivity must be finite and >= 0 S/m, got {conductivity!r}")

    def set_object_parameters(self, context, radius, conductivity):
        """Sets the object's radius [m] and conductivity [S/m] in ``context``."""
        self._validate_parameters(radius, conductivity)
        context.get_mutable_numeric_parameter(0).SetFromVector([radius, conductivity])

    def get_object_parameters(self, context):
        """(radius [m], conductivity [S/m]) in ``context``."""
        radius, conductivity = context.get_numeric_parameter(0).value()
        return radius, conductivity

    def sphere_position(self, context):
        """p_WBc [m], the sphere centre in the world."""
        X_WB = self._body_poses.Eval(context)[self._index]
        return X_WB.multiply(self._p_BoBc_B)

    def angular_velocity(self, context):
        """w_WB [rad/s] (3,) of the object's body, world frame: zero when ``body_spatial_velocities`` is
        unconnected."""
        if not self._velocities.HasValue(context):
            return np.zeros(3)
        return np.asarray(self._velocities.Eval(context)[self._index].rotational(), dtype=float)

    def _calc_wrench(self, context, output):
        radius, conductivity = self.get_object_parameters(context)
        dipoles = coil_rows(self._dipoles.Eval(context))
        active = active_rows(dipoles)
        if not active.any():
            output.SetFromVector(np.zeros(6))
            return
        dipoles = dipoles[active]
        m, axes, freqs = dipoles[:, STRENGTH], dipoles[:, AXIS], dipoles[:, FREQ]
        p = self.sphere_position(context) - self._coil_positions[active]
        rho = np.sqrt(np.einsum("ij,ij->i", p, p)).min()
        if rho == 0:  # the sphere centre at a dipole: no defined wrench; apply none
            output.SetFromVector(np.zeros(6))
            return
        if not self._warned and rho < MIN_DISTANCE_RATIO * radius:
            self._warned = True
            warnings.warn(
                f"EddyCurrentWrench: sphere centre {rho:.4g} m from a source, closer than "
                f"{MIN_DISTANCE_RATIO:g} radii ({MIN_DISTANCE_RATIO * radius:.4g} m): outside the far-field "
                f"model's validity; computing anyway (warned once)", ModelValidityWarning, stacklevel=2)
        if self._model == "anisotropic":
            X_WB = self._body_poses.Eval(context)[int(self._body_index)]
            wrench = anisotropic_wrench_multi(p, axes, m, freqs, X_WB.rotation().matrix(), self._ellipsoid,
                                              conductivity, angular_velocity=self.angular_velocity(context))
        elif self._model == "truth":
            wrench = induced_dipole_wrench_unchecked(p, axes, m, freqs, radius, conductivity, np.zeros(len(p)),
                                                     angular_velocity=self.angular_velocity(context))
        else:
            wrench = np.sum(continuous_wrench(p, axes, m, freqs, radius, conductivity), axis=0)
        output.SetFromVector(wrench)

    def _calc_spatial_forces(self, context, output):
        wrench = self._wrench.Eval(context)
        force = ExternallyAppliedSpatialForce_[float]()
        force.body_index = self._body_index
        force.p_BoBq_B = self._p_BoBc_B
        force.F_Bq_W = SpatialForce(tau=wrench[TORQUE], f=wrench[FORCE])
        output.set_value([force])
