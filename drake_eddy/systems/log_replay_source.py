"""LogReplaySource: plays back a RunLogger's vectors with the timing the run saw them."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_eddy.systems.run_logger import SAMPLE_LEAD


class LogReplaySource(LeafSystem):
    """Output port ``value`` (size of ``values``' rows): a discrete state that takes ``values[k]`` just
    before ``times[k]`` (RunLogger rows: the values the run's consumers read at ``times[k]``, logged every
    ``period`` s), so the consumers read at ``times[k]`` what they read in the run. Zeros before the
    first row; after the last it holds."""

    def __init__(self, times, values, period):
        super().__init__()
        self._times = np.asarray(times, dtype=float)
        self._values = np.asarray(values, dtype=float)
        state = self.DeclareDiscreteState(self._values.shape[1])
        self.DeclareStateOutputPort("value", state)
        self.DeclarePeriodicDiscreteUpdateEvent(period, period - SAMPLE_LEAD, self._update)

    def _update(self, context, discrete_state):
        t = context.get_time() + SAMPLE_LEAD
        k = int(np.argmin(np.abs(self._times - t)))
        discrete_state.set_value(self._values[k])
