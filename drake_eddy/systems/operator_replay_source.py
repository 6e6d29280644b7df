"""OperatorReplaySource: the operator's stop and reference clock of a run, played back from its log."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_eddy.control.retiming import reference_clock
from drake_eddy.signals import OperatorClock, ReferenceClock
from drake_eddy.systems.change_replay_source import value_at


class OperatorReplaySource(LeafSystem):
    """What an OperatorPanel gave the control stack in a run, from the run log's record of its ``clock``
    output (signals.OperatorClock) on change: ``clocks[k]`` held from ``times[k]`` [s] (the steps at which
    it was seen to change) until ``times[k + 1]``.

    Output ports (functions of the time only; no state, no events), as the panel's:
    - ``stop`` (1): 1 while the coils were stopped, else 0;
    - ``reference_clock`` (signals.ReferenceClock [tau [s], rate]): control.retiming.reference_clock of
      the clock held at t, the panel's own formula, so tau is the run's to the bit.

    A consumer's update at a time t of the run reads here what it read from the panel (the record at or
    before t; see systems.change_replay_source.ChangeReplaySource for why).
    """

    def __init__(self, times, clocks):
        super().__init__()
        self._times = np.asarray(times, dtype=float).reshape(-1)
        self._clocks = np.asarray(clocks, dtype=float)
        if self._clocks.shape != (len(self._times), OperatorClock.size) or not len(self._times):
            raise ValueError(f"clocks must be (K, {OperatorClock.size}) (signals.OperatorClock rows) with K = "
                             f"len(times) >= 1, got {self._clocks.shape} for {len(self._times)} times")
        if not np.all(np.diff(self._times) >= 0):
            raise ValueError("times must be non-decreasing (a RunLogger stream's record times)")
        ticket = {self.time_ticket()}
        self.DeclareVectorOutputPort("stop", 1, self._calc_stop, prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("reference_clock", ReferenceClock.size, self._calc_reference_clock,
                                     prerequisites_of_calc=ticket)

    def _clock(self, context):
        return value_at(self._times, self._clocks, context.get_time())

    def _calc_stop(self, context, output):
        output.SetAtIndex(0, float(OperatorClock(self._clock(context)).stopped > 0.5))

    def _calc_reference_clock(self, context, output):
        output.SetFromVector(reference_clock(self._clock(context), context.get_time())[:])
