"""CameraBlackout and VideoCaptureSource (Drake's pattern): ports, the frames they pass, the blackout
windows, a source that stalls (blank frames, never a blocked simulation), and bad input."""

import time

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.sensors import ImageRgba8U

from drake_eddy.perception.frame_grabber import FrameGrabber
from drake_eddy.systems.camera_blackout import CameraBlackout
from drake_eddy.systems.video_capture_source import VideoCaptureSource


def image(value, size=(8, 6)):
    out = ImageRgba8U(*size)
    out.mutable_data[:] = value
    return out


def test_camera_blackout_passes_frames_except_in_its_windows():
    system = CameraBlackout(8, 6, [(1.0, 0.5), (3.0, 1.0)])
    context = system.CreateDefaultContext()
    system.get_input_port().FixValue(context, image(200))
    assert system.HasDirectFeedthrough(0, 0)  # it holds nothing: the camera's hold in front of it does
    for t, black in ((0.5, False), (1.0, True), (1.49, True), (1.5, False), (3.5, True), (4.0, False)):
        context.SetTime(t)
        data = np.asarray(system.get_output_port().Eval(context).data)
        assert (data.max() == 0) == black, t
    with pytest.raises(ValueError, match="duration"):
        CameraBlackout(8, 6, [(0.0, -1.0)])


class FakeCapture:
    """Delivers ``frames`` grey frames of value 90, then stalls (read fails)."""

    def __init__(self, source, frames=3):
        self.left = frames

    def isOpened(self):  # noqa: N802 (OpenCV's name)
        return True

    def read(self):
        time.sleep(0.005)
        if self.left <= 0:
            return False, None
        self.left -= 1
        return True, np.full((6, 8, 3), 90, np.uint8)

    def get(self, _):
        return 0.0

    def release(self):
        pass


def test_video_capture_source_gives_frames_then_blank_when_the_camera_stalls():
    grabber = FrameGrabber(0, size=(8, 6), stall_s=5.0, open_capture=FakeCapture)
    source = VideoCaptureSource(0, 0.05, width=8, height=6, stall_s=0.1, grabber=grabber)
    try:
        assert source.num_input_ports() == 0 and source.get_output_port().get_name() == "rgb_image"
        assert grabber.wait_for_frame(2.0) is not None
        simulator = Simulator(source)
        context = simulator.get_mutable_context()
        simulator.AdvanceTo(0.01)  # the first update, at t = 0
        data = np.asarray(source.get_output_port().Eval(context).data)
        assert np.all(data[:, :, :3] == 90) and np.all(data[:, :, 3] == 255)
        time.sleep(0.3)  # the camera delivers nothing more: its newest frame grows old
        started = time.monotonic()
        simulator.AdvanceTo(0.06)
        assert time.monotonic() - started < 0.1  # never blocked by the camera
        assert np.asarray(source.get_output_port().Eval(context).data).max() == 0  # a blank frame
    finally:
        source.release()


def test_video_capture_source_refuses_a_bad_period():
    with pytest.raises(ValueError, match="period"):
        VideoCaptureSource(0, 0.0, grabber=object())


def test_camera_blackout_drops_frames_at_the_stated_rate():
    """drop_probability 0.2 at 30 fps: over 3000 frame periods about 600 black frames (binomial: 22 std),
    each frame period dropped as a whole, the same frames for the same seed."""
    period = 1.0 / 30.0
    system = CameraBlackout(8, 6, [], drop_probability=0.2, period=period, seed=5)
    context = system.CreateDefaultContext()
    system.get_input_port().FixValue(context, image(200))

    def dropped(t):
        context.SetTime(t)
        return np.asarray(system.get_output_port().Eval(context).data).max() == 0

    frames = np.array([dropped((k + 0.5) * period) for k in range(3000)])
    assert abs(frames.sum() - 600) < 4 * np.sqrt(3000 * 0.2 * 0.8)
    assert all(dropped(k * period + 0.1 * period) == frames[k] for k in range(50))  # whole periods
    assert [system.dropped((k + 0.5) * period) for k in range(50)] == list(frames[:50])
    assert not CameraBlackout(8, 6, []).dropped(1.0)
    with pytest.raises(ValueError, match="drop_probability"):
        CameraBlackout(8, 6, [], drop_probability=1.0)
