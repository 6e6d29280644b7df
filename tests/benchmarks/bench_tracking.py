"""Tracking precision benchmark (`make bench`, issue 15): the closed loop on the simulated rig with the
ideal sensor, on the shipped SquareCopper (the whole 1200 s square) and BlockUCopper (72 min), and on a
test set of squares and Block U outlines the repository does not ship: other objects (aluminium
sphere, copper cuboid, aluminium cylinder: the nonspheres believed to be the sphere of equal volume, a
known object, no adaptation), centres within the coils' square, sizes 0.06-0.12 m, headings, speeds
0.3-0.8 mm/s and accelerations, each started at rest on its first corner and run to its end; Block U
blends beyond one coil, with several coils at once; and, reported without a target, rafts whose water
drag is not the one the controller believes (twice or half of it).

Targets (issue 15): mean position error <= 0.25 mm and mean heading error <= 0.1 deg on every case with a
target. Reports each case's errors and coil switches per minute; results go to out/bench/tracking.json.
About 40 minutes on one core (the cases run in sequence).
"""

import json
import time
from pathlib import Path

import numpy as np
import pytest

from drake_eddy.control.trajectories import make_trajectory
from drake_eddy.experiment import run_experiment
from drake_eddy.scenario import load_scenario

SQUARE = "diagrams/square.yaml"
TARGET_POSITION_M, TARGET_HEADING_DEG = 2.5e-4, 0.1
BELIEVED_DRAG = "{linear: 0.02, quadratic: 0.5, angular_linear: 2.0e-5, angular_quadratic: 0.0}"  # the default

# name: dict(scenario (default SquareCopper), shape, trajectory (a YAML flow mapping; None: the
# scenario's own, from its own start), extra (more YAML), target (default True))
CASES = {
    "SquareCopper": dict(),
    "BlockUCopper": dict(scenario="BlockUCopper"),
    "BlockUCopperMultiCoil": dict(scenario="BlockUCopper", extra="controller: {allocator: multi_coil}"),
    "square_al_off_centre": dict(shape="aluminium_sphere", trajectory="{kind: square, center: [0.02, -0.01], "
                                 "size: 0.08, speed: 6.0e-4, heading_deg: 30.0}"),
    "square_cuboid_small_slow": dict(shape="copper_cuboid", trajectory="{kind: square, center: [-0.02, 0.015], "
                                     "size: 0.06, speed: 3.0e-4, heading_deg: -45.0}"),
    "square_cylinder_large_fast": dict(shape="aluminium_cylinder", trajectory="{kind: square, center: [0.01, 0.01], "
                                       "size: 0.12, speed: 8.0e-4, heading_deg: 90.0}"),
    "square_cu_fast_hard_accel": dict(shape="copper_sphere", trajectory="{kind: square, center: [0.0, 0.02], "
                                      "size: 0.1, speed: 8.0e-4, max_acceleration: 2.0e-4, heading_deg: 180.0}"),
    "square_cu_corner": dict(shape="copper_sphere", trajectory="{kind: square, center: [0.03, 0.03], size: 0.06, "
                             "speed: 5.0e-4, yaw_rate: 0.03, heading_deg: 60.0}"),
    "block_u_cu": dict(shape="copper_sphere", trajectory="{kind: block_u, center: [0.01, -0.01], size: 0.1, "
                       "speed: 5.0e-4, max_acceleration: 1.0e-4, heading_deg: 15.0}"),
    "block_u_al": dict(shape="aluminium_sphere", trajectory="{kind: block_u, center: [-0.02, 0.0], size: 0.08, "
                       "speed: 4.0e-4, max_acceleration: 1.0e-4, heading_deg: -30.0}"),
    # Blends of 1e-3 m/s^2 over 0.5 s ask about 300 uN, beyond one coil (about 60-100 uN here).
    "block_u_cu_beyond_one_coil": dict(shape="copper_sphere", trajectory="{kind: block_u, center: [0.01, -0.01], "
                                       "size: 0.1, speed: 5.0e-4, max_acceleration: 1.0e-3, heading_deg: 15.0}",
                                       extra="controller: {allocator: multi_coil}"),
    # Beyond the set (no target, reported): the raft's drag twice (and half) what the controller
    # believes. The feed-forward is off by the difference, which the integral action takes up on the
    # edges; in the 78 s turns at the corners its slow pole (10 s) leaves a heading lag. Without it the
    # position lag comes back too.
    "square_cu_drag_2x_unbelieved": dict(extra=f"drag: {{linear: 0.04, quadratic: 1.0, angular_linear: 4.0e-5}}\n"
                                               f"controller: {{drag: {BELIEVED_DRAG}}}", target=False),
    "square_cu_drag_2x_unbelieved_no_integral": dict(
        extra=f"drag: {{linear: 0.04, quadratic: 1.0, angular_linear: 4.0e-5}}\n"
              f"controller: {{drag: {BELIEVED_DRAG}, integral_bandwidth: 0.0}}", target=False),
    "square_al_drag_half_unbelieved": dict(shape="aluminium_sphere", trajectory="{kind: square, center: [-0.01, 0.0], "
                                           "size: 0.1, speed: 5.0e-4, heading_deg: -60.0}",
                                           extra=f"drag: {{linear: 0.01, quadratic: 0.25, angular_linear: 1.0e-5}}\n"
                                                 f"controller: {{drag: {BELIEVED_DRAG}}}", target=False),
}


def case_text(case):
    """The --scenario_text of a case: the object, the trajectory, the raft at rest on the trajectory's
    start and the duration to its end (plus 10 s), and the case's extra YAML."""
    lines = [f"object: {{shape: {case['shape']}}}"] if "shape" in case else []
    if case.get("trajectory") is not None:
        lines.append(f"trajectory: {case['trajectory']}")
        scenario = load_scenario(SQUARE, case.get("scenario", "SquareCopper"), "\n".join(lines))
        reference = make_trajectory(scenario.trajectory)
        start = reference.sample(0.0)
        lines += [f"raft: {{variant: planar, initial_xy: [{float(start.position[0])!r}, "
                  f"{float(start.position[1])!r}], initial_yaw_deg: {float(np.degrees(start.yaw))!r}}}",
                  f"duration: {float(reference.duration) + 10.0!r}"]
    if case.get("extra"):
        lines.append(case["extra"])
    return "\n".join(lines)


def run_case(name, out):
    case = CASES[name]
    scenario = load_scenario(SQUARE, case.get("scenario", "SquareCopper"), case_text(case))
    start = time.perf_counter()
    summary = run_experiment(scenario, Path(out) / name, progress=False)
    tracking = summary["tracking"]
    return dict(name=name, duration_s=scenario.duration, wall_s=time.perf_counter() - start,
                position_error_mean_m=tracking["position_error_mean_m"],
                position_error_max_m=tracking["position_error_max_m"],
                heading_error_mean_deg=float(np.degrees(tracking["heading_error_mean_rad"])),
                heading_error_max_deg=float(np.degrees(tracking["heading_error_max_rad"])),
                coil_switches_per_minute=tracking["coil_switches_per_minute"], target=case.get("target", True))


@pytest.mark.parametrize("name", list(CASES))
def test_tracking_precision(name, tmp_path):
    row = run_case(name, tmp_path)
    print(f"\n{name}: {row['duration_s']:.0f} s sim in {row['wall_s']:.0f} s wall; position error mean "
          f"{row['position_error_mean_m'] * 1e3:.3f} mm (max {row['position_error_max_m'] * 1e3:.3f}), heading error "
          f"mean {row['heading_error_mean_deg']:.3f} deg (max {row['heading_error_max_deg']:.3f}), coil switches "
          f"{row['coil_switches_per_minute']:.2f}/min{'' if row['target'] else ' (no target)'}")
    out = Path("out/bench")
    out.mkdir(parents=True, exist_ok=True)
    path = out / "tracking.json"
    results = json.loads(path.read_text()) if path.exists() else {}
    results[name] = row
    path.write_text(json.dumps(results, indent=2))
    if row["target"]:
        assert row["position_error_mean_m"] <= TARGET_POSITION_M
        assert row["heading_error_mean_deg"] <= TARGET_HEADING_DEG
