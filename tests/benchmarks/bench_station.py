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
