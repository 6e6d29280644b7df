"""What a run's logs say (drake_eddy.analysis): coil switches."""

import numpy as np
import pytest

from drake_eddy.analysis import coil_switches


def test_coil_switches_count_changes_of_the_active_coil():
    assert coil_switches([]) == 0 and coil_switches([-1, -1]) == 0
    assert coil_switches([2, 2, 2, 2]) == 0
    assert coil_switches([0, 1, 0, 1]) == 3
    # Off steps are skipped: the same coil back on is no switch, another one is.
    assert coil_switches([-1, 0, 0, 1, -1, 1, 2, -1, -1, 2]) == 2
    assert coil_switches([3.0, -1.0, 0.0]) == 1


def test_wrench_gain_summary_reports_the_final_gains_and_when_each_first_moved():
    from drake_eddy.analysis import wrench_gain_summary
    t = np.arange(6) * 0.1
    gains = np.ones((6, 2))
    gains[3:, 0] = [0.6, 0.58, 0.59]  # the torque gain accepted at 0.3 s; the force gain never
    summary = wrench_gain_summary({"wrench_gains_t": t, "wrench_gains": gains})
    assert summary == {"torque_final": 0.59, "torque_first_estimate_s": pytest.approx(0.3),
                       "force_final": 1.0, "force_first_estimate_s": None}
