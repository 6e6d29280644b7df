"""RaftTilt: the tilted poses against geometry by hand, and the tilt's OU statistics."""

import numpy as np
import pytest
from pydrake.common.cpp_param import List
from pydrake.common.value import Value
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from drake_eddy.rig import marker_height, object_height
from drake_eddy.systems.raft_tilt import RaftTilt


def trajectory(system, steps, period):
    """The tilt (steps, 2) over ``steps`` periodic updates, stepped by hand."""
    context = system.CreateDefaultContext()
    values = [context.get_discrete_state(0).get_value().copy()]
    for k in range(steps - 1):
        context.SetTime(k * period)
        context.SetDiscreteState(0, system.EvalUniquePeriodicDiscreteUpdate(context).get_vector(0).value().copy())
        values.append(context.get_discrete_state(0).get_value().copy())
    return np.array(values)


def correlation_time(x, period, lags):
    """tau [s]: the least-squares slope of the log sample autocorrelation at ``lags`` (steps)."""
    x = x - x.mean()
    rho = np.array([np.mean(x[:-lag] * x[lag:]) for lag in lags]) / np.mean(x * x)
    return -1.0 / np.polyfit(np.asarray(lags) * period, np.log(rho), 1)[0]

RAFT_XY, YAW = np.array([0.03, -0.02]), 0.7


def poses():
    """World, raft (at RAFT_XY, yawed) and the copper sphere hanging under it."""
    X_WR = RigidTransform(RotationMatrix.MakeZRotation(YAW), [*RAFT_XY, 0.0])
    X_WB = X_WR.multiply(RigidTransform([0.0, 0.0, object_height("copper_sphere")]))
    return [RigidTransform(), X_WR, X_WB]


def test_contract_and_the_tilted_poses_by_hand():
    system = RaftTilt([1, 2], tilt_std_rad=0.002, seed=0)
    port = system.get_input_port()
    assert port.get_name() == "body_poses" and isinstance(port.Allocate(), Value[List[RigidTransform]])
    assert system.get_output_port().get_name() == "body_poses"
    context = system.CreateDefaultContext()
    theta = 0.003
    context.SetDiscreteState(0, [theta, 0.0])  # about world x
    port.FixValue(context, poses())
    world, raft, body = system.get_output_port().Eval(context)
    assert world.IsExactlyIdentity()
    np.testing.assert_allclose(raft.translation(), [*RAFT_XY, 0.0], atol=1e-15)  # the pivot stays
    # The marker on top moves by -h sin(theta) along y (a rotation about +x tilts +z towards -y), the
    # object below by +d sin(theta), and both rise/drop by (1 - cos theta) of their height.
    h, d = marker_height(), -object_height("copper_sphere")
    marker = raft.multiply(RigidTransform([0.0, 0.0, h])).translation()
    np.testing.assert_allclose(marker, [RAFT_XY[0], RAFT_XY[1] - h * np.sin(theta), h * np.cos(theta)], atol=1e-15)
    np.testing.assert_allclose(body.translation(), [RAFT_XY[0], RAFT_XY[1] + d * np.sin(theta), -d * np.cos(theta)],
                               atol=1e-15)
    expected = RollPitchYaw(theta, 0.0, 0.0).ToRotationMatrix().multiply(RotationMatrix.MakeZRotation(YAW))
    np.testing.assert_allclose(body.rotation().matrix(), expected.matrix(), atol=1e-15)
    assert system.HasDirectFeedthrough(0, 0)


def test_tilt_statistics_from_a_long_run():
    period, tau = 0.1, 1.0
    system = RaftTilt([1, 2], tilt_std_rad=0.002, time_constant_s=tau, period_s=period, seed=2)
    x = trajectory(system, 30000, period)
    np.testing.assert_allclose(x.std(axis=0), 0.002, rtol=0.06)
    for column in range(2):
        assert correlation_time(x[:, column], period, range(1, 11)) == pytest.approx(tau, rel=0.08)


def test_bad_parameters():
    with pytest.raises(ValueError, match="tilt_std_rad"):
        RaftTilt([1], -0.1)
    with pytest.raises(ValueError, match="body_indices"):
        RaftTilt([], 0.1)
