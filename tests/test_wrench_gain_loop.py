"""The controller's wrench-gain estimate in the closed loop (control.wrench_gain, systems.wrench_controller)."""

import numpy as np
import pytest

from drake_eddy.control.trajectories import make_trajectory
from drake_eddy.experiment import run_experiment
from drake_eddy.scenario import load_scenario

SQUARE = "diagrams/square.yaml"
TRAJECTORY = "{kind: square, center: [-0.01, 0.0], size: 0.1, speed: 8.0e-4, heading_deg: 0.0}"


def first_edge_and_corner(shape, out):
    """300 s of a square the repository does not ship, started at rest on its first corner: the first
    edge and the first turn. Returns (summary, log)."""
    text = f"object: {{shape: {shape}}}\ntrajectory: {TRAJECTORY}"
    start = make_trajectory(load_scenario(SQUARE, "SquareCopper", text).trajectory).sample(0.0)
    text += (f"\nraft: {{variant: planar, initial_xy: [{float(start.position[0])!r}, {float(start.position[1])!r}], "
             f"initial_yaw_deg: 0.0}}\nduration: 300.0")
    summary = run_experiment(load_scenario(SQUARE, "SquareCopper", text), out, progress=False)
    return summary, np.load(out / "log.npz")


def realised_torque_ratio(log):
    """The least-squares ratio of the true yaw torque on the object (the plant's truth model) to the torque
    the controller asked of the allocator's sphere model, over the first turn (where the yaw torque asked
    is largest): a measurement of the gain independent of the controller's estimate."""
    t = log["desired_wrench_t"]
    asked = log["desired_wrench"][:, 2]
    true = np.interp(t, log["wrench_t"], log["wrench"][:, 2])
    turning = np.abs(log["reference"][:, 5]) > 1e-3  # the reference's yaw rate
    assert np.count_nonzero(turning) * np.mean(np.diff(t)) > 30.0  # a turn of more than 30 s
    return float(asked[turning] @ true[turning] / (asked[turning] @ asked[turning]))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("wrench_gain")
    return {shape: first_edge_and_corner(shape, out / shape) for shape in ("aluminium_cylinder", "copper_sphere")}


def test_on_a_cylinder_the_torque_gain_is_what_the_coils_realise(runs):
    """The controller believes the sphere of the cylinder's volume; the coils realise a fraction of that
    sphere's torque on the cylinder. After the first turn the torque gain is that fraction, as measured
    from the log (to 0.05), and far from the model's 1."""
    summary, log = runs["aluminium_cylinder"]
    gains = summary["wrench_gain"]
    measured = realised_torque_ratio(log)
    print(f"\ncylinder: torque gain {gains['torque_final']:.3f} (from {gains['torque_first_estimate_s']} s), "
          f"measured ratio {measured:.3f}; tracking {summary['tracking']}")
    assert measured < 0.8
    assert gains["torque_final"] == pytest.approx(measured, abs=0.05)
    np.testing.assert_array_equal(log["wrench_gains"][0], [1.0, 1.0])  # it starts at the model


def test_on_the_sphere_the_model_holds_and_the_torque_gain_stays_near_1(runs):
    summary, log = runs["copper_sphere"]
    measured = realised_torque_ratio(log)
    print(f"\nsphere: gains {summary['wrench_gain']}, measured ratio {measured:.3f}")
    assert measured == pytest.approx(1.0, abs=0.05)
    assert summary["wrench_gain"]["torque_final"] == pytest.approx(measured, abs=0.05)

