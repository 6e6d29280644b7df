"""What a run's logs say (drake_eddy.analysis): coil switches."""

from drake_eddy.analysis import coil_switches


def test_coil_switches_count_changes_of_the_active_coil():
    assert coil_switches([]) == 0 and coil_switches([-1, -1]) == 0
    assert coil_switches([2, 2, 2, 2]) == 0
    assert coil_switches([0, 1, 0, 1]) == 3
    # Off steps are skipped: the same coil back on is no switch, another one is.
    assert coil_switches([-1, 0, 0, 1, -1, 1, 2, -1, -1, 2]) == 2
    assert coil_switches([3.0, -1.0, 0.0]) == 1
