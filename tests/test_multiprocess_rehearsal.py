"""The README's multi-process rehearsal, as separate processes over a host-local LCM URL (ttl=0): opt in
with DRAKE_EDDY_MULTIPROCESS=1 (the tests and CI keep to memq://). Started in both orders, 3 s apart; the
rig process's summary (its estimate against the reference) compared with the in-process emulated run's."""

import json
import os
import subprocess
import sys
import time

import pytest

URL = "udpm://239.255.76.67:7667?ttl=0"
pytestmark = pytest.mark.skipif(os.environ.get("DRAKE_EDDY_MULTIPROCESS") != "1",
                                reason="multi-process rehearsal over udpm: set DRAKE_EDDY_MULTIPROCESS=1 to run it")


def command(*args):
    return [sys.executable, "-m", "drake_eddy.cli", *args]


@pytest.mark.parametrize("first", ["emulate", "rig"])
def test_separate_processes_track_the_square(first, tmp_path):
    out = tmp_path / "rig"
    emulate = command("emulate", "--lcm_url", URL, "--duration", "45")
    rig = command("rig", "--lcm_url", URL, "--duration", "40", "--out", str(out))
    order = [emulate, rig] if first == "emulate" else [rig, emulate]
    processes = [subprocess.Popen(order[0], stdout=subprocess.PIPE, stderr=subprocess.STDOUT)]
    time.sleep(3.0)
    processes.append(subprocess.Popen(order[1], stdout=subprocess.PIPE, stderr=subprocess.STDOUT))
    for process in processes:
        process.wait(timeout=180)
    summary = json.loads((out / "summary.json").read_text())
    mean = summary["estimate_tracking"]["position_error_mean_m"]
    print(f"\n{first} first: estimated position error mean {mean * 1e3:.3f} mm over {summary['duration_s']:.0f} s")
    assert mean < 1.0e-3 and summary["coils_on_fraction"] > 0.8
    # The rig logs the controller's wrench gains; 40 s is too short for an estimate (it needs 10 effectively
    # independent 10 s samples), so the controller still uses the model as it is.
    assert summary["wrench_gain"] == {"torque_final": 1.0, "torque_first_estimate_s": None, "force_final": 1.0,
                                      "force_first_estimate_s": None}
