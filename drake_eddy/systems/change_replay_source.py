"""ChangeReplaySource: plays back a RunLogger change stream, each value from the time it was recorded."""

import numpy as np
from pydrake.systems.framework import LeafSystem


def value_at(times, values, t):
    """``values[k]`` for the last ``times[k]`` <= ``t`` (``values[0]`` before ``times[0]``): what a change
    stream (``times`` (K,) non-decreasing, ``values`` (K, size)) held at ``t``."""
    return values[max(int(np.searchsorted(times, t, side="right")) - 1, 0)]


class ChangeReplaySource(LeafSystem):
    """Output port ``value`` (the size of ``values``' rows): ``values[k]`` for ``times[k]`` <= t <
    ``times[k + 1]`` (``values[0]`` before ``times[0]``, the last after ``times[-1]``), a function of the
    time only (no state, no events).

    For a RunLogger change stream (``times`` [s], non-decreasing, the steps at which the stream
    changed; ``values`` (K, size)): a consumer whose discrete update falls at a time ``t`` of the run reads
    here what it read in the run, because the recorded times are the run's event times bit for bit
    (Drake computes a periodic event's times as offset + k period, the same in the run and the replay).
    """

    def __init__(self, times, values):
        super().__init__()
        self._times = np.asarray(times, dtype=float).reshape(-1)
        self._values = np.asarray(values, dtype=float)
        if self._values.ndim != 2 or len(self._values) != len(self._times) or not len(self._times):
            raise ValueError(f"values must be (K, size) with K = len(times) >= 1, got {self._values.shape} for "
                             f"{len(self._times)} times")
        if not np.all(np.diff(self._times) >= 0):
            raise ValueError("times must be non-decreasing (a RunLogger stream's record times)")
        self.DeclareVectorOutputPort("value", self._values.shape[1], self._calc,
                                     prerequisites_of_calc={self.time_ticket()})

    def _calc(self, context, output):
        output.SetFromVector(value_at(self._times, self._values, context.get_time()))
