"""FrameDelay: the measured lag of the frames, against the sensor's own frames."""

import numpy as np
import pytest
from pydrake.common.cpp_param import List
from pydrake.common.value import Value
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource, LogVectorOutput

from drake_eddy.systems.frame_delay import FrameDelay, delay_layout
from drake_eddy.systems.marker_sensor import MarkerSensor

RATE = 30.0


def run(latency, duration=1.0, log_period=1e-3):
    """(t, undelayed measurements, delayed measurements) logged every ``log_period`` s."""
    builder = DiagramBuilder()
    poses = builder.AddSystem(ConstantValueSource(Value[List[RigidTransform]]([RigidTransform([0.1, 0.0, 0.0])])))
    sensor = builder.AddSystem(MarkerSensor(0, rate_hz=RATE, position_noise_m=1e-3, seed=3))
    builder.Connect(poses.get_output_port(), sensor.get_input_port())
    delay = builder.AddSystem(FrameDelay(1.0 / RATE, latency))
    builder.Connect(sensor.get_output_port(), delay.get_input_port())
    raw = LogVectorOutput(sensor.get_output_port(), builder, publish_period=log_period)
    late = LogVectorOutput(delay.get_output_port(), builder, publish_period=log_period)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(duration)
    context = simulator.get_context()
    return raw.FindLog(context).sample_times(), raw.FindLog(context).data().T, late.FindLog(context).data().T


@pytest.mark.parametrize("latency", [0.01, 0.05, 0.1, 2.0 / RATE, 0.25])
def test_frames_arrive_latency_later_with_their_capture_stamp(latency):
    """Every delayed frame is a frame the sensor published (same stamp, same noisy pose), seen from its
    stamp + latency on: the age t - t_capture of what the output holds is never below the latency
    and reaches it at every frame (within the 1 ms log step); nothing is valid before the latency."""
    t, raw, late = run(latency)
    valid = late[:, 0] > 0
    assert not valid[t < latency - 1e-9].any() and valid[t > latency + 1e-3].all()
    age = t[valid] - late[valid, 1]
    assert age.min() >= latency - 1e-9
    assert age.max() <= latency + 1.0 / RATE + 1e-9
    stamps = np.unique(late[valid, 1])
    assert len(stamps) >= int((1.0 - latency) * RATE) - 1
    for stamp in stamps[:5]:
        arrival = t[valid][late[valid, 1] == stamp][0]
        assert arrival - stamp == pytest.approx(latency, abs=1.01e-3)
        original = raw[(raw[:, 0] > 0) & (raw[:, 1] == stamp)][0]
        np.testing.assert_array_equal(late[valid][late[valid, 1] == stamp][0], original)


def test_layout_and_bad_input():
    assert delay_layout(0.1, 0.3) == (0.0, 3)  # on the sensor's update: it sees the previous frame
    offset, depth = delay_layout(0.1, 0.25)
    assert offset == pytest.approx(0.05) and depth == 3
    system = FrameDelay(0.1, 0.25)
    assert not system.HasDirectFeedthrough(0, 0)
    with pytest.raises(ValueError, match="latency"):
        FrameDelay(0.1, 0.0)
