"""Station benchmark (`make bench`): simulated seconds per wall second with a fixed command.

Reports the realtime factor of the sim station with the ideal marker sensor and with the rendered
camera at 30 fps, and their ratio measured in the same run. Results also go to out/bench/station.json.
"""

import json
import time
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator

from drake_eddy.scenario import load_scenario
from drake_eddy.stations import contract
from drake_eddy.stations.sim_station import MakeSimStation

COMMAND = np.zeros(20)
COMMAND[:5] = [40.0, 0.0, 1.0, 0.0, 10.0]


def realtime_factor(scenario, duration):
    station = MakeSimStation(scenario)
    simulator = Simulator(station)
    station.GetInputPort(contract.DIPOLE_COMMANDS).FixValue(simulator.get_mutable_context(), COMMAND)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    return duration / (time.perf_counter() - start)


def test_station_realtime_factor():
    ideal = realtime_factor(load_scenario("diagrams/rig.yaml", "OpenLoopCopper"), 120.0)
    rendered = realtime_factor(load_scenario("diagrams/rig.yaml", "OpenLoopCopperCamera",
                                             "sensor: {camera: {fps: 30.0}}"), 10.0)
    result = {"ideal_sensor_realtime_factor": ideal, "rendered_camera_30fps_realtime_factor": rendered,
              "rendered_over_ideal": rendered / ideal}
    print("\nstation benchmark (simulated s per wall s, fixed command):")
    for key, value in result.items():
        print(f"  {key:<40s} {value:8.2f}")
    out = Path("out/bench")
    out.mkdir(parents=True, exist_ok=True)
    (out / "station.json").write_text(json.dumps(result, indent=2))
    assert ideal > 0 and rendered > 0


def test_closed_loop_camera_against_ideal_sensor(tmp_path):
    """SquareCopper's first 120 s seen by the rendered camera + ArucoEstimator, and by the ideal sensor:
    the realtime factor with rendering (target >= 1x) and the tracking errors side by side."""
    from drake_eddy.experiment import run_experiment

    result = {}
    for name in ("SquareCopper", "SquareCopperCamera"):
        scenario = load_scenario("diagrams/square.yaml", name, "duration: 120.0")
        summary = run_experiment(scenario, tmp_path / name, progress=False)
        result[name] = {"realtime_factor": summary["realtime_factor"], **summary["tracking"]}
    print("\nclosed loop, SquareCopper first 120 s: camera vs ideal sensor")
    for name, values in result.items():
        print(f"  {name:<20s} realtime {values['realtime_factor']:5.2f}x, position error mean "
              f"{values['position_error_mean_m'] * 1e3:.3f} mm max {values['position_error_max_m'] * 1e3:.3f} mm, "
              f"heading error mean {np.degrees(values['heading_error_mean_rad']):.3f} deg")
    out = Path("out/bench")
    out.mkdir(parents=True, exist_ok=True)
    (out / "camera_vs_ideal.json").write_text(json.dumps(result, indent=2))
