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


# --- the windings' voltage limit (issue 13) ---------------------------------------------------------

def test_winding_impedance_and_voltage_limited_current_closed_form():
    from drake_eddy.physics.coils import voltage_limited_current, winding_impedance

    R, L, V = 1.5, 0.05, 24.0
    for f in (0.0, 1.0, 5.0, 10.0, 30.0, 100.0):
        z = np.sqrt(R**2 + (2 * np.pi * f * L) ** 2)
        assert winding_impedance(f, R, L) == pytest.approx(z, rel=1e-12)
        assert voltage_limited_current(f, R, L, V, 15.0) == pytest.approx(min(15.0, V / z), rel=1e-12)
    # hand numbers: at 10 Hz |Z| = sqrt(2.25 + 3.1416^2) = 3.4814 Ohm, so 24 V carry 6.894 A
    assert voltage_limited_current(10.0, R, L, V) == pytest.approx(6.894, abs=1e-3)
    assert voltage_limited_current(10.0, 0.0, 0.0, V, 15.0) == 15.0  # no impedance: the current limit
    with pytest.raises(ValueError, match="voltage_limit"):
        voltage_limited_current(10.0, R, L, 0.0)
    with pytest.raises(ValueError, match="inductance_h"):
        winding_impedance(10.0, R, -1e-3)


@pytest.mark.parametrize("freq", [1.0, 5.0, 10.0, 20.0, 30.0])
def test_voltage_limited_rotating_dipole_against_the_closed_form_and_the_voltages(freq):
    """The realisable M at f: a = 4.94 A m^2/A, axis z (two windings in quadrature, each M / a): M_max =
    a min(i_max, V / |Z(f)|); and the winding voltages L di/dt + R i of those currents peak at V_max
    (or the current limit binds), sampled over one rotation."""
    R, L, V = 1.5, 0.05, 24.0
    coil = Omnimagnet(p_WC=[0, 0, 0], resistance_ohm=R, inductance_h=L, voltage_limit=V)
    m_max = coil.max_rotating_dipole_strength([0, 0, 1.0], freq)
    expected = ESTIMATED_GAIN * min(15.0, V / np.hypot(R, 2 * np.pi * freq * L))
    assert m_max == pytest.approx(expected, rel=1e-12)
    t = np.linspace(0.0, 1.0 / freq, 20001)
    i = coil.rotating_currents(t, m_max, [0, 0, 1.0], freq)
    voltage = L * np.gradient(i, t, axis=0) + R * i
    peak_v, peak_i = np.abs(voltage).max(), np.abs(i).max()
    assert max(peak_v / V, peak_i / 15.0) == pytest.approx(1.0, rel=1e-4)
    # an arbitrary gain matrix and axis: the limit at f scales the current-limited strength
    rng = np.random.default_rng(int(freq))
    other = random_coil(rng)
    electrical = Omnimagnet(p_WC=other.p_WC, gain=other.gain, current_limit=15.0, R_WC=other.R_WC,
                            resistance_ohm=R, inductance_h=L, voltage_limit=V)
    axis = rng.normal(size=3)
    scale = min(1.0, V / np.hypot(R, 2 * np.pi * freq * L) / 15.0)
    assert electrical.max_rotating_dipole_strength(axis, freq) == pytest.approx(
        scale * other.max_rotating_dipole_strength(axis), rel=1e-12)
    # without a voltage limit the frequency does not matter
    assert other.max_rotating_dipole_strength(axis, freq) == pytest.approx(other.max_rotating_dipole_strength(axis))


def test_any_axis_bound_is_the_minimum_over_axes():
    rng = np.random.default_rng(3)
    coil = random_coil(rng)
    axes = rng.normal(size=(20000, 3))
    sampled = coil.max_rotating_dipole_strength(axes).min()
    bound = coil.max_rotating_dipole_strength_any_axis()
    assert bound <= sampled * (1 + 1e-12) and bound == pytest.approx(sampled, rel=2e-3)
    assert Omnimagnet(p_WC=[0, 0, 0]).max_rotating_dipole_strength_any_axis() == pytest.approx(15.0 * ESTIMATED_GAIN)
