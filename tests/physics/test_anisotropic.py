"""The anisotropic (equivalent-ellipsoid) induced-dipole model for nonspherical objects."""

import numpy as np
import pytest

from drake_eddy.physics.anisotropic import EquivalentEllipsoid, anisotropic_wrench_multi, demagnetizing_factors
from drake_eddy.physics.wrench_model import induced_dipole_wrench_multi, polarizability_of_x

P = np.array([[0.05, 0.03, 0.12], [-0.14, 0.02, 0.13]])
AXES = np.array([[0.2, 1.0, 0.3], [0.0, 0.6, 0.8]])
M, F = np.array([40.0, 25.0]), np.array([10.0, 10.0])


def random_rotation(seed):
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    q = q @ np.diag(np.sign(np.diag(r)))
    return q if np.linalg.det(q) > 0 else -q


def test_demagnetizing_factors():
    np.testing.assert_allclose(demagnetizing_factors([0.02] * 3), 1 / 3)
    for axes in ([1, 2, 3], [0.1, 1, 5], [4, 4, 1]):
        assert demagnetizing_factors(axes).sum() == pytest.approx(1.0, abs=1e-10)
    # Prolate spheroid of aspect ratio 2 (tabulated: N_axial = 0.1736).
    assert demagnetizing_factors([1, 1, 2])[2] == pytest.approx(0.1736, abs=1e-4)
    with pytest.raises(ValueError, match="semi_axes"):
        demagnetizing_factors([1, 0, 1])


@pytest.mark.parametrize("seed", range(3))
def test_reduces_exactly_to_the_sphere_model(seed):
    sphere = EquivalentEllipsoid.of_semi_axes([0.02, 0.02, 0.02])
    wrench = anisotropic_wrench_multi(P, AXES, M, F, random_rotation(seed), sphere, 5.8e7)
    np.testing.assert_allclose(wrench, induced_dipole_wrench_multi(P, AXES, M, F, 0.02, 5.8e7), rtol=1e-12)


def test_rotating_the_whole_configuration_rotates_the_wrench():
    cuboid = EquivalentEllipsoid.of_box(0.05, 0.0254, 0.0254)
    R_body, R = random_rotation(4), random_rotation(5)
    p, axis = P[:1], AXES[:1]
    base = anisotropic_wrench_multi(p, axis, M[:1], F[:1], R_body, cuboid, 5.8e7)
    turned = anisotropic_wrench_multi(p @ R.T, axis @ R.T, M[:1], F[:1], R @ R_body, cuboid, 5.8e7)
    np.testing.assert_allclose(turned[:3], R @ base[:3], atol=1e-12 * np.abs(base).max())
    np.testing.assert_allclose(turned[3:], R @ base[3:], atol=1e-12 * np.abs(base).max())


def test_body_symmetries_leave_the_wrench_unchanged_and_yaw_matters():
    cylinder = EquivalentEllipsoid.of_cylinder(0.0252, 0.0231)
    flip = np.diag([1.0, -1.0, -1.0])  # 180 deg about the body x axis: a symmetry of the ellipsoid
    R = random_rotation(7)
    np.testing.assert_allclose(anisotropic_wrench_multi(P, AXES, M, F, R @ flip, cylinder, 3.5e7),
                               anisotropic_wrench_multi(P, AXES, M, F, R, cylinder, 3.5e7), rtol=1e-10)
    cuboid = EquivalentEllipsoid.of_box(0.05, 0.0254, 0.0254)
    yawed = np.array([[0.0, -1.0, 0], [1.0, 0, 0], [0, 0, 1.0]])
    a = anisotropic_wrench_multi(P[:1], AXES[:1], M[:1], F[:1], np.eye(3), cuboid, 5.8e7)
    b = anisotropic_wrench_multi(P[:1], AXES[:1], M[:1], F[:1], yawed, cuboid, 5.8e7)
    assert np.max(np.abs(a - b)) > 0.01 * np.abs(a).max()  # the long axis's direction matters


def test_alignment_torque_a_sphere_cannot_have():
    """In a field rotating in the body's x-y plane, a sphere's torque is along the rotation axis only;
    an elongated body also feels a torque that turns its long axis (in-plane components differ)."""
    cuboid = EquivalentEllipsoid.of_box(0.05, 0.0254, 0.0254)
    p, axis = np.array([[0.0, 0.0, 0.15]]), np.array([[0.0, 0.0, 1.0]])
    R = np.array([[np.cos(0.4), -np.sin(0.4), 0], [np.sin(0.4), np.cos(0.4), 0], [0, 0, 1.0]])
    sphere = induced_dipole_wrench_multi(p, axis, [40.0], [10.0], cuboid.equivalent_radius, 5.8e7)
    body = anisotropic_wrench_multi(p, axis, [40.0], [10.0], R, cuboid, 5.8e7)
    assert abs(sphere[0]) < 1e-20 and abs(sphere[1]) < 1e-20
    assert abs(body[2] - sphere[2]) > 0.01 * abs(sphere[2])  # on the axis the torque changes with shape


def test_high_frequency_limit_is_the_ellipsoids_diamagnetic_polarizability():
    ellipsoid = EquivalentEllipsoid.of_semi_axes([0.03, 0.015, 0.01])
    beta = ellipsoid.polarizabilities(1e9, 5.8e7)  # X huge: perfect diamagnet
    n = demagnetizing_factors(ellipsoid.semi_axes)
    # m = (4 pi r^3/mu0) beta B  ->  -V H / (1 - N_i) with V = 4/3 pi r^3: beta_i -> -1/(3 (1 - N_i)).
    np.testing.assert_allclose(beta.real, -1.0 / (3.0 * (1.0 - n)), rtol=2e-3)
    assert polarizability_of_x(1e12).real == pytest.approx(-0.5, abs=1e-5)
