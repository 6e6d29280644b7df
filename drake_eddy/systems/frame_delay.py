"""FrameDelay: marker measurements delivered a fixed latency after their capture."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_eddy.physics.checks import check_positive
from drake_eddy.signals import MEASUREMENT_SIZE, invalid_measurement


def delay_layout(period, latency):
    """(read_offset [s], depth) of a FrameDelay: it reads its input every ``period`` at ``read_offset``
    = latency mod period and outputs the measurement read ``depth`` - 1 updates earlier. A read at
    offset 0 falls on the sensor's own update and sees the frame before it (simultaneous discrete
    updates see the state before any of them), so there the depth is latency / period."""
    whole = int(np.floor(latency / period + 1e-9))
    offset = latency - whole * period
    if offset < 1e-9 * period:
        return 0.0, whole
    return offset, whole + 1


class FrameDelay(LeafSystem):
    """Delays a sensor's measurements (signals.MarkerMeasurement, 9) by ``latency`` [s] > 0: a frame the
    sensor publishes at its capture time t_k (every ``period`` s from 0) appears on the output from
    t_k + ``latency``, with its stamp t_capture unchanged (the camera's latency: the frame is as old as it
    says). Input port ``measurement`` (the sensor's held output), output port ``measurement`` (a state:
    no direct feedthrough), invalid until the first frame arrives. State: a shift register of the last
    ``delay_layout(period, latency)[1]`` frames read.
    """

    def __init__(self, period, latency, size=MEASUREMENT_SIZE):
        super().__init__()
        self._period = check_positive("period", period)
        self._latency = check_positive("latency", latency)
        offset, self._depth = delay_layout(self._period, self._latency)
        invalid = invalid_measurement() if size == MEASUREMENT_SIZE else np.zeros(size)
        self._size = int(size)
        self.DeclareVectorInputPort("measurement", self._size)
        self._register = self.DeclareDiscreteState(np.tile(invalid, self._depth))
        self._out = self.DeclareDiscreteState(invalid)
        self.DeclareStateOutputPort("measurement", self._out)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, offset, self._update)

    def _update(self, context, discrete_state):
        register = context.get_discrete_state(self._register).get_value().reshape(self._depth, self._size)
        register = np.vstack([self.get_input_port().Eval(context)[None, :], register[:-1]])
        discrete_state.get_mutable_vector(self._register).set_value(register.reshape(-1))
        discrete_state.get_mutable_vector(self._out).set_value(register[-1])
