"""DipoleErrors against the currents: a driver with the believed gain, a coil with the true one."""

import numpy as np
import pytest

from drake_eddy.physics.coils import Omnimagnet
from drake_eddy.physics.geometry import exp_rotation
from drake_eddy.systems.dipole_errors import DipoleErrors


def test_true_dipoles_are_what_the_true_coils_make_of_the_drivers_currents():
    """Believed coil: gain matrix A, frame R_WC; true coil: gain g A, frame R_err R_WC. The driver sets
    i(t) = A^-1 R_WC^T m(t) for the commanded rotating m(t); sampled over a rotation, the true coils'
    R_err R_WC g A i(t) is a circular rotating dipole of strength g M about R_err w: the system's row."""
    rng = np.random.default_rng(0)
    gains, rotations, rows, believed = [1.02, 0.97], [exp_rotation([0.01, -0.02, 0.015]), np.eye(3)], [], []
    for k in range(2):
        A = np.diag(rng.uniform(4, 6, 3)) + 0.2 * rng.normal(size=(3, 3))
        R_WC = exp_rotation(rng.normal(size=3))
        believed.append(Omnimagnet(p_WC=[0, 0, -0.15], gain=A, R_WC=R_WC))
        rows.append([30.0 - 5 * k, *(v := rng.normal(size=3)) / np.linalg.norm(v), 10.0])
    system = DipoleErrors(gains, rotations)
    context = system.CreateDefaultContext()
    system.get_input_port().FixValue(context, np.ravel(rows))
    out = system.get_output_port().Eval(context).reshape(2, 5)
    t = np.linspace(0, 0.1, 400)
    for k, (coil, row) in enumerate(zip(believed, rows)):
        currents = coil.rotating_currents(t, row[0], row[1:4], row[4])
        true_coil = Omnimagnet(p_WC=coil.p_WC, gain=gains[k] * coil.gain, R_WC=rotations[k] @ coil.R_WC)
        m = true_coil.dipole_for_currents(currents)  # (T, 3)
        strength = np.linalg.norm(m, axis=1)
        np.testing.assert_allclose(strength, out[k, 0], rtol=1e-12)  # circular, of strength g M
        normal = np.cross(m[:-1], m[1:])
        normal /= np.linalg.norm(normal, axis=1, keepdims=True)
        np.testing.assert_allclose(normal, np.tile(out[k, 1:4], (len(normal), 1)), atol=1e-9)  # turning about it
        assert out[k, 4] == row[4]
    assert system.HasDirectFeedthrough(0, 0)  # feedthrough: the coil stage in front of it holds the state


def test_off_coils_stay_off_and_bad_input():
    system = DipoleErrors([1.1], [np.eye(3)])
    context = system.CreateDefaultContext()
    system.get_input_port().FixValue(context, np.zeros(5))
    np.testing.assert_array_equal(system.get_output_port().Eval(context), 0.0)
    with pytest.raises(ValueError, match="gain_factors"):
        DipoleErrors([0.0], [np.eye(3)])
    with pytest.raises(ValueError, match="rotation"):
        DipoleErrors([1.0], [2 * np.eye(3)])
