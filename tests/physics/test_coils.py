"""Tests of the Omnimagnet current map and saturation."""

import numpy as np
import pytest

from drake_eddy.physics.coils import ESTIMATED_GAIN, Omnimagnet, saturate_currents
from drake_eddy.physics.dipole import rotating_dipole


def random_coil(rng, current_limit=15.0):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q @ np.diag(np.sign(np.diag(r)))
    R = q if np.linalg.det(q) > 0 else -q
    gain = np.diag(rng.uniform(4, 9, size=3)) + 0.3 * rng.normal(size=(3, 3))
    return Omnimagnet(p_WC=[0.1, -0.1, -0.15], gain=gain, current_limit=current_limit, R_WC=R)


def test_current_map_round_trip():
    coil = random_coil(np.random.default_rng(0))
    m = np.array([[10.0, -20.0, 5.0], [0.0, 0.0, 40.0]])
    np.testing.assert_allclose(coil.dipole_for_currents(coil.currents_for_dipole(m)), m, atol=1e-12)


def test_scalar_gain_axis_aligned():
    coil = Omnimagnet(p_WC=[0, 0, 0])
    np.testing.assert_allclose(coil.currents_for_dipole([ESTIMATED_GAIN, 0, 0]), [1, 0, 0])
    # Rotation about z uses the x and y coils in quadrature, each peaking at M / a.
    assert coil.max_rotating_dipole_strength([0, 0, 1.0]) == pytest.approx(15.0 * ESTIMATED_GAIN)
    # Rotation about the diagonal spreads the load: peaks sqrt(2/3) M / a per coil.
    assert coil.max_rotating_dipole_strength([1, 1, 1.0]) == pytest.approx(15.0 * ESTIMATED_GAIN / np.sqrt(2 / 3))


@pytest.mark.parametrize("seed", range(4))
def test_max_rotating_strength_is_where_a_coil_reaches_its_limit(seed):
    rng = np.random.default_rng(seed)
    coil = random_coil(rng, current_limit=5.0)
    axis = rng.normal(size=3)
    m_max = coil.max_rotating_dipole_strength(axis)
    t = np.linspace(0, 0.1, 4001)  # one period at 10 Hz, sampled finely
    peak = np.abs(coil.rotating_currents(t, m_max, axis, 10.0)).max()
    assert peak == pytest.approx(5.0, rel=1e-5)
    assert np.abs(coil.rotating_currents(t, 1.01 * m_max, axis, 10.0)).max() > 5.0


def test_rotating_currents_realise_the_rotating_dipole():
    coil = random_coil(np.random.default_rng(5))
    t = np.linspace(0, 0.2, 50)
    axis = np.array([0.3, 0.4, -0.5])
    currents = coil.rotating_currents(t, 30.0, axis, 7.0)
    np.testing.assert_allclose(coil.dipole_for_currents(currents), rotating_dipole(t, 30.0, axis, 7.0), atol=1e-10)
    # The realised dipole rotates in the plane perpendicular to the axis at constant strength.
    m = coil.dipole_for_currents(currents)
    np.testing.assert_allclose(m @ axis, 0, atol=1e-10)
    np.testing.assert_allclose(np.linalg.norm(m, axis=1), 30.0)


def test_saturation_scales_the_whole_vector():
    currents = np.array([[30.0, -10.0, 5.0], [1.0, 2.0, -3.0]])
    saturated, scale = saturate_currents(currents, 15.0)
    np.testing.assert_allclose(np.abs(saturated).max(axis=1), [15.0, 3.0])
    np.testing.assert_allclose(scale, [0.5, 1.0])
    # Direction kept (clipping each coil separately would give [15, -10, 5], a turned vector).
    np.testing.assert_allclose(np.cross(saturated, currents), 0, atol=1e-12)
    zero, scale = saturate_currents(np.zeros(3), 15.0)
    np.testing.assert_array_equal(zero, 0)
    assert scale == 1.0


@pytest.mark.parametrize("kwargs, name", [
    (dict(p_WC=[0, 0]), "p_WC"),
    (dict(p_WC=[0, 0, 0], current_limit=0.0), "current_limit"),
    (dict(p_WC=[0, 0, 0], gain=np.zeros((3, 3))), "gain"),
    (dict(p_WC=[0, 0, 0], R_WC=2 * np.eye(3)), "R_WC"),
    (dict(p_WC=[np.nan, 0, 0]), "p_WC"),
])
def test_bad_configuration(kwargs, name):
    with pytest.raises(ValueError, match=name):
        Omnimagnet(**kwargs)


def test_saturation_rejects_nan():
    with pytest.raises(ValueError, match="currents"):
        saturate_currents([np.nan, 0, 0], 15.0)
