"""OperatorReplaySource: the operator's stop and reference clock of a run, from the panel's clock records.

The second method is the OperatorPanel itself: a panel driven through presses (Stop, Resume with an
estimate off the reference, Pause, Resume) is sampled at every poll; its ``clock`` output's changes
feed the replay source, whose outputs must equal the panel's at every time, to the bit."""

import numpy as np
import pytest

from drake_eddy.signals import OperatorClock, PlanarState, ReferenceClock
from drake_eddy.systems.operator_panel import PAUSE_BUTTON, RESUME_BUTTON, STOP_BUTTON
from drake_eddy.systems.operator_replay_source import OperatorReplaySource
from tests.systems.test_operator_panel import PERIOD, line, make


def test_ports_and_no_feedthrough():
    source = OperatorReplaySource([0.0], [[0.0, 0.0, 0.0, 0.0]])
    assert source.num_input_ports() == 0
    assert source.GetOutputPort("stop").size() == 1
    assert source.GetOutputPort("reference_clock").size() == ReferenceClock.size
    context = source.CreateDefaultContext()
    context.SetTime(3.25)
    assert source.GetOutputPort("stop").Eval(context)[0] == 0.0
    np.testing.assert_array_equal(source.GetOutputPort("reference_clock").Eval(context), [3.25, 1.0])


def test_the_replayed_stop_and_clock_are_the_panels_bit_for_bit():
    estimate = PlanarState.Zero()
    estimate.x = 0.02  # the object 2 mm ahead of where the reference was held: Resume re-times
    buttons, panel, simulator = make(line(), estimate=estimate[:])
    presses = {1.0: STOP_BUTTON, 3.0: RESUME_BUTTON, 4.5: PAUSE_BUTTON, 6.0: RESUME_BUTTON, 7.0: STOP_BUTTON}
    times, clocks, samples = [], [], []
    for k in range(1, int(8.0 / PERIOD) + 1):
        t = k * PERIOD + 0.5 * PERIOD  # between polls: the outputs then hold what the last poll set
        for when, button in presses.items():
            if abs(t - PERIOD / 2 - when) < 1e-9:
                buttons.press(button)
        simulator.AdvanceTo(t)
        context = simulator.get_context()
        clock = panel.GetOutputPort("clock").Eval(context).copy()
        if not clocks or clock.tobytes() != clocks[-1].tobytes():
            times.append(t)
            clocks.append(clock)
        samples.append((t, panel.GetOutputPort("stop").Eval(context)[0],
                        panel.GetOutputPort("reference_clock").Eval(context).copy()))
    assert len(clocks) == 1 + len(presses)  # every press changed the clock
    assert OperatorClock(clocks[2]).clock_offset != OperatorClock(clocks[0]).clock_offset  # re-timed
    source = OperatorReplaySource(times, clocks)
    context = source.CreateDefaultContext()
    for t, stop, reference in samples:
        context.SetTime(t)
        assert source.GetOutputPort("stop").Eval(context)[0] == stop
        assert source.GetOutputPort("reference_clock").Eval(context).tobytes() == reference.tobytes(), t
    assert {stop for _, stop, _ in samples} == {0.0, 1.0}


def test_bad_records_are_clear_errors():
    with pytest.raises(ValueError, match="clocks must be"):
        OperatorReplaySource([0.0, 1.0], [[0.0] * 4])
    with pytest.raises(ValueError, match="clocks must be"):
        OperatorReplaySource([], np.zeros((0, 4)))
    with pytest.raises(ValueError, match="non-decreasing"):
        OperatorReplaySource([1.0, 0.0], np.zeros((2, 4)))
