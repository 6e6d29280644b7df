"""Tests of the WaterDrag LeafSystem."""

import numpy as np
import pytest
from pydrake.multibody.math import SpatialVelocity

from drake_eddy.systems.water_drag import WaterDrag, drag_wrench

COEFFS = dict(linear=0.02, quadratic=0.5, angular_linear=2e-4, angular_quadratic=1e-3)


def test_drag_law():
    V = np.array([0.3, -0.2, 0.05, 0.003, -0.004, 0.01])  # [w; v]
    wrench = drag_wrench(V, **COEFFS)
    speed = 0.005
    np.testing.assert_allclose(wrench[3:5], -(0.02 + 0.5 * speed) * V[3:5])
    assert wrench[2] == pytest.approx(-(2e-4 + 1e-3 * 0.05) * 0.05)
    np.testing.assert_array_equal(wrench[[0, 1, 5]], 0)  # off-plane motion is the joint's business
    # Drag opposes motion: the power it extracts is never positive.
    rng = np.random.default_rng(0)
    for _ in range(20):
        V = rng.normal(size=6)
        assert drag_wrench(V, **COEFFS) @ V <= 0


def test_system_contract_and_output():
    system = WaterDrag(body_index=2, **COEFFS)
    context = system.CreateDefaultContext()
    assert system.get_input_port().get_name() == "body_spatial_velocities"
    assert system.get_output_port().get_name() == "spatial_forces"
    V = SpatialVelocity(w=[0, 0, 0.1], v=[0.01, 0.0, 0.0])
    system.get_input_port().FixValue(context, [SpatialVelocity.Zero(), SpatialVelocity.Zero(), V])
    (force,) = system.get_output_port().Eval(context)
    assert int(force.body_index) == 2
    np.testing.assert_allclose(force.F_Bq_W.get_coeffs(), drag_wrench(V.get_coeffs(), **COEFFS))


@pytest.mark.parametrize("name", list(COEFFS))
def test_negative_coefficient_is_an_error(name):
    bad = dict(COEFFS)
    bad[name] = -1.0
    with pytest.raises(ValueError, match=name):
        WaterDrag(body_index=1, **bad)
