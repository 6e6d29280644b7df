"""CameraBlackout: camera frames that go black during given windows (fault injection), or are dropped."""

import math

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from drake_eddy.physics.checks import check_positive

DROP_STREAM = 0xD209
"""The first entry of the dropped frames' generator seed."""


class CameraBlackout(LeafSystem):
    """Input port ``rgb_image`` (ImageRgba8U, ``width`` x ``height``); output port ``rgb_image``: the input,
    or an all-black frame while the time is within one of ``blackouts`` ((start [s], duration [s])
    pairs): a camera covered or unplugged. Direct feedthrough (it holds no state; the camera's
    zero-order hold in front of it does).

    ``drop_probability`` in [0, 1): each frame period of ``period`` [s] (k = floor(t / period)) is
    dropped with that probability, independently (numpy's generator seeded with (DROP_STREAM, ``seed``,
    k)): the frame read then is black, so the estimator finds no marker and reports an invalid
    measurement, as when a camera drops a frame."""

    def __init__(self, width, height, blackouts, drop_probability=0.0, period=1.0 / 30.0, seed=0):
        super().__init__()
        self._windows = []
        for start, duration in blackouts:
            check_positive("blackout duration", duration)
            self._windows.append((float(start), float(start) + float(duration)))
        if not (0.0 <= drop_probability < 1.0):
            raise ValueError(f"drop_probability must be in [0, 1), got {drop_probability!r}")
        self._drop = float(drop_probability)
        self._period = check_positive("period", period)
        self._seed = int(seed)
        self._black = ImageRgba8U(int(width), int(height))  # zeros: black, alpha 0
        self._image = self.DeclareAbstractInputPort("rgb_image", Value[ImageRgba8U](ImageRgba8U(width, height)))
        self.DeclareAbstractOutputPort("rgb_image", lambda: Value[ImageRgba8U](ImageRgba8U(width, height)),
                                       self._calc)

    def blacked_out(self, t):
        return any(start <= t < end for start, end in self._windows)

    def dropped(self, t):
        """True if the frame period containing ``t`` is dropped."""
        if self._drop == 0.0:
            return False
        k = int(math.floor(t / self._period + 1e-9))
        return bool(np.random.default_rng([DROP_STREAM, self._seed, k]).uniform() < self._drop)

    def _calc(self, context, output):
        t = context.get_time()
        output.set_value(self._black if self.blacked_out(t) or self.dropped(t) else self._image.Eval(context))
