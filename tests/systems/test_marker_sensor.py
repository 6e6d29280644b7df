"""Tests of the ideal MarkerSensor: sampling, noise statistics, dropouts, determinism."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.analysis import Simulator

from drake_eddy.physics.geometry import rotation_vector
from drake_eddy.signals import MEASUREMENT_SIZE, measurement_pose, pose_measurement
from drake_eddy.systems.marker_sensor import MarkerSensor

X_WB = RigidTransform(RollPitchYaw(0, 0, 0.4), [0.05, -0.02, 0.0])
X_BM = RigidTransform([0, 0, 0.0105])


def sample(sensor, frames, rate_hz):
    context = sensor.CreateDefaultContext()
    sensor.get_input_port().FixValue(context, [RigidTransform(), X_WB])
    simulator = Simulator(sensor, context)
    out = []
    for k in range(frames):
        simulator.AdvanceTo((k + 0.5) / rate_hz)
        out.append(sensor.get_output_port().Eval(context).copy())
    return np.array(out)


def test_contract():
    sensor = MarkerSensor(body_index=1, X_BM=X_BM)
    assert sensor.get_output_port().size() == MEASUREMENT_SIZE
    assert sensor.get_input_port().get_name() == "body_poses"
    context = sensor.CreateDefaultContext()
    assert sensor.get_output_port().Eval(context)[0] == 0  # invalid before the first frame
    assert not sensor.HasDirectFeedthrough(0, 0)


def test_noise_free_measurement_is_the_marker_pose_at_the_frame_time():
    data = sample(MarkerSensor(1, X_BM, rate_hz=30.0), 5, 30.0)
    X_WM = X_WB.multiply(X_BM)
    for k, row in enumerate(data):
        assert row[0] == 1 and row[1] == pytest.approx(k / 30.0)
        assert measurement_pose(row).IsNearlyEqualTo(X_WM, 1e-12)


def test_noise_statistics_match_sigma():
    sigma_p, sigma_r = 1e-3, 5e-3
    data = sample(MarkerSensor(1, X_BM, rate_hz=100.0, position_noise_m=sigma_p, rotation_noise_rad=sigma_r,
                               seed=4), 3000, 100.0)
    X_WM = X_WB.multiply(X_BM)
    error = data[:, 2:5] - X_WM.translation()
    np.testing.assert_allclose(error.std(axis=0), sigma_p, rtol=0.08)
    np.testing.assert_allclose(error.mean(axis=0), 0, atol=4 * sigma_p / np.sqrt(3000))
    rotation_errors = np.array([
        RotationMatrix(measurement_pose(row).rotation().matrix() @ X_WM.rotation().matrix().T).ToAngleAxis().angle()
        for row in data])
    # The angle of a rotation vector r ~ N(0, sigma^2 I3) is Maxwell distributed: E|r|^2 = 3 sigma^2.
    assert np.sqrt(np.mean(rotation_errors**2)) == pytest.approx(np.sqrt(3) * sigma_r, rel=0.05)


def test_planar_sensor_has_yaw_noise_only():
    """planar: the rotation noise is about the world z axis alone, with the same standard deviation and
    the same draws (the positions equal the 3-D variant's)."""
    sigma_p, sigma_r = 1e-3, 5e-3
    args = dict(rate_hz=100.0, position_noise_m=sigma_p, rotation_noise_rad=sigma_r, seed=4)
    planar = sample(MarkerSensor(1, X_BM, planar=True, **args), 3000, 100.0)
    full = sample(MarkerSensor(1, X_BM, **args), 3000, 100.0)
    np.testing.assert_array_equal(planar[:, 2:5], full[:, 2:5])
    R_true = X_WB.multiply(X_BM).rotation().matrix()
    errors = np.array([rotation_vector(measurement_pose(row).rotation().matrix() @ R_true.T) for row in planar])
    np.testing.assert_allclose(errors[:, :2], 0, atol=1e-15)
    assert errors[:, 2].std() == pytest.approx(sigma_r, rel=0.05)


def test_dropouts_repeat_the_last_pose_and_are_seeded():
    sensor = MarkerSensor(1, X_BM, rate_hz=50.0, position_noise_m=1e-3, dropout_probability=0.3, seed=9)
    data = sample(sensor, 2000, 50.0)
    lost = data[:, 0] == 0
    assert lost.mean() == pytest.approx(0.3, abs=0.04)
    for k in np.flatnonzero(lost[1:]) + 1:
        np.testing.assert_array_equal(data[k, 2:], data[k - 1, 2:])
    again = sample(MarkerSensor(1, X_BM, rate_hz=50.0, position_noise_m=1e-3, dropout_probability=0.3, seed=9),
                   50, 50.0)
    np.testing.assert_array_equal(again, data[:50])
    other = sample(MarkerSensor(1, X_BM, rate_hz=50.0, position_noise_m=1e-3, dropout_probability=0.3, seed=10),
                   50, 50.0)
    assert not np.array_equal(other, data[:50])


def test_round_trip_of_the_layout():
    X = RigidTransform(RollPitchYaw(0.1, 0.2, 0.3), [1, 2, 3])
    assert measurement_pose(pose_measurement(True, 0.5, X)).IsNearlyEqualTo(X, 1e-14)


@pytest.mark.parametrize("kwargs, name", [
    (dict(rate_hz=0), "rate_hz"), (dict(position_noise_m=-1), "position_noise_m"),
    (dict(rotation_noise_rad=np.nan), "rotation_noise_rad"), (dict(dropout_probability=1.0), "dropout_probability"),
    (dict(plant_time_step=0.0), "plant_time_step")])
def test_bad_construction(kwargs, name):
    with pytest.raises(ValueError, match=name):
        MarkerSensor(1, **kwargs)


def test_truth_output_is_a_noise_free_sensor_on_the_same_samples():
    """truth_output: the noise-free frames of the same sampled (and interpolated) poses, whatever the
    noise, dropouts, blackouts and stamp jitter of the measurement: equal to a second, noise-free
    MarkerSensor reading the same moving body."""
    from pydrake.common.cpp_param import List
    from pydrake.common.value import Value
    from pydrake.systems.framework import DiagramBuilder, LeafSystem
    from pydrake.systems.primitives import LogVectorOutput

    class Moving(LeafSystem):
        def __init__(self):
            super().__init__()
            self.DeclareAbstractOutputPort("poses", lambda: Value[List[RigidTransform]](), self._calc)

        def _calc(self, context, output):
            t = context.get_time()
            output.set_value([RigidTransform(), RigidTransform(RollPitchYaw(0.1 * t, 0.0, 0.3 + 0.5 * t),
                                                               [0.01 * t, -0.02 * t**2, 0.0])])

    builder = DiagramBuilder()
    source = builder.AddSystem(Moving())
    noisy = builder.AddSystem(MarkerSensor(1, X_BM, rate_hz=30.0, position_noise_m=1e-3, rotation_noise_rad=5e-3,
                                           dropout_probability=0.3, seed=3, plant_time_step=0.05,
                                           blackouts=[(0.5, 0.4)], stamp_jitter_s=0.005, truth_output=True))
    clean = builder.AddSystem(MarkerSensor(1, X_BM, rate_hz=30.0, plant_time_step=0.05))
    for sensor in (noisy, clean):
        builder.Connect(source.get_output_port(), sensor.get_input_port())
    logs = [LogVectorOutput(sensor.GetOutputPort(port), builder, 1.0 / 30.0)
            for sensor, port in ((noisy, "truth_measurement"), (clean, "measurement"), (noisy, "measurement"))]
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(3.0)
    truth, expected, measured = (log.FindLog(simulator.get_context()).data().T for log in logs)
    np.testing.assert_array_equal(truth, expected)
    assert np.all(truth[1:, 0] == 1) and np.any(measured[1:, 0] == 0)  # the measurement lost frames
    assert np.max(np.abs(measured[measured[:, 0] > 0, 2:5] - truth[measured[:, 0] > 0, 2:5])) > 1e-4  # and is noisy
