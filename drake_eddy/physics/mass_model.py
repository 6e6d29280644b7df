"""The believed mass matrix of the object and what carries it (pure numpy; physics.md sections 7-8)."""

from dataclasses import dataclass

import numpy as np

from drake_eddy.physics.bodies import RAFT


@dataclass(frozen=True)
class MassModel:
    """The believed mass matrix, diagonal in the selected generalized coordinates.

    ``kind`` "planar": the raft (mass ``raft_mass`` [kg], yaw inertia ``raft_yaw_inertia`` [kg m^2])
    carrying a solid sphere of radius r and ``density`` [kg/m^3] on its axis; generalized velocity
    [yaw rate, vx, vy] and wrench components [tau_z, f_x, f_y] (indices 2, 3, 4 of [tau; f]).
    ``kind`` "sphere": the free sphere alone (the microgravity study), velocity [w; v] and the full
    wrench; mass and inertia both vanish with r.
    """
    kind: str
    density: float
    raft_mass: float = 0.0
    raft_yaw_inertia: float = 0.0

    @staticmethod
    def planar(density, raft=RAFT):
        properties = raft.properties()
        return MassModel("planar", float(density), properties.mass, float(properties.inertia[2, 2]))

    @staticmethod
    def sphere(density):
        return MassModel("sphere", float(density))

    @property
    def components(self):
        """Indices into [tau; f] of the modelled wrench components."""
        return np.array([2, 3, 4]) if self.kind == "planar" else np.arange(6)

    def diagonal(self, radius):
        """(diag M (nc,), d diag M / d r (nc,))."""
        m = 4.0 / 3.0 * np.pi * radius**3 * self.density
        dm = 4.0 * np.pi * radius**2 * self.density
        inertia = 0.4 * m * radius**2
        d_inertia = 0.4 * (dm * radius**2 + 2.0 * m * radius)
        if self.kind == "planar":
            return (np.array([self.raft_yaw_inertia + inertia, self.raft_mass + m, self.raft_mass + m]),
                    np.array([d_inertia, dm, dm]))
        return np.array([inertia] * 3 + [m] * 3), np.array([d_inertia] * 3 + [dm] * 3)


SOLID_SPHERE_UNIT_INERTIA = 0.4 * np.eye(3)
"""I / (m r^2) of a solid sphere (dimensionless, 3x3)."""


def believed_rigid_body(radius, density, unit_inertia=None):
    """(mass [kg], I_B (3, 3) [kg m^2]) of the free object the 6-DOF controller believes in: of volume
    (4/3) pi r^3 (``radius`` r [m], the sphere's or, for another shape, the sphere of equal volume's) and
    ``density`` [kg/m^3], with inertia about its centre, in its body frame B, m r^2 G; ``unit_inertia`` G
    (3, 3) is the shape's I / (m r^2) (default: a solid sphere's, 2/5 I3; ``unit_inertia_of`` gives a
    body's)."""
    mass = 4.0 / 3.0 * np.pi * radius**3 * density
    G = SOLID_SPHERE_UNIT_INERTIA if unit_inertia is None else np.asarray(unit_inertia, dtype=float).reshape(3, 3)
    return mass, mass * radius**2 * G


def unit_inertia_of(properties, radius):
    """G = I_B / (m r^2) (3, 3) of a body's RigidBodyProperties ``properties`` for the radius ``radius``
    [m] that stands in for it (the radius of the sphere of equal volume)."""
    return np.asarray(properties.inertia, dtype=float) / (properties.mass * radius**2)
