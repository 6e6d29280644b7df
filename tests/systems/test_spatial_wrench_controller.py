"""SpatialWrenchController: contract, the update against the pure law, staleness, the detumble latch."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_eddy.control.spatial_tracking import MODE_DESPIN, MODE_HOLD, MODE_TRACK, spatial_tracking_wrench
from drake_eddy.control.spatial_trajectories import Detumble, PoseTrajectory, pose_path
from drake_eddy.physics.geometry import matrix_of_quaternion, quaternion_of_matrix, rpy_matrix
from drake_eddy.physics.mass_model import believed_rigid_body
from drake_eddy.signals import free_state_parts, make_free_state
from drake_eddy.systems.spatial_wrench_controller import SpatialWrenchController

DENSITY = 8960.0
PATH = pose_path([[0, 0, 0, 0, 0, 0], [0.01, 0.0, 0.005, 0, 20, 40]], 1e-3, 0.05, 2e-4)


def state(p, R, w=(0, 0, 0), v=(0, 0, 0)):
    return np.concatenate([p, quaternion_of_matrix(R), w, v])


def updated(system, x, parameters=(0.02, 5.8e7), t=0.0, staleness=None):
    context = system.CreateDefaultContext()
    context.SetTime(t)
    system.GetInputPort("estimated_state").FixValue(context, x)
    system.GetInputPort("object_parameters").FixValue(context, list(parameters))
    if staleness is not None:
        system.GetInputPort("staleness").FixValue(context, [staleness])
    context.get_mutable_discrete_state().SetFrom(system.EvalUniquePeriodicDiscreteUpdate(context))
    return context


def test_contract_and_no_feedthrough():
    system = SpatialWrenchController(PATH, 0.2, DENSITY)
    assert system.GetInputPort("estimated_state").size() == 13
    assert system.GetInputPort("object_parameters").size() == 2
    assert system.GetInputPort("staleness").size() == 1
    sizes = {name: system.GetOutputPort(name).size() for name in ("desired_wrench", "reference", "controller_mode")}
    assert sizes == {"desired_wrench": 6, "reference": 13, "controller_mode": 1}
    assert not any(system.HasDirectFeedthrough(i, o) for i in range(system.num_input_ports())
                   for o in range(system.num_output_ports()))


def test_update_is_the_pure_law_on_the_sampled_reference():
    system = SpatialWrenchController(PATH, 0.2, DENSITY, position_bandwidth=0.2, attitude_bandwidth=0.4)
    R = rpy_matrix([0.1, -0.2, 0.3])
    x = state([0.004, 0.001, 0.0], R, [0.01, 0.0, -0.02], [1e-4, 0, 0])
    t = 12.3
    context = updated(system, x, (0.025, 5.8e7), t)
    mass, inertia = believed_rigid_body(0.025, DENSITY)
    expected = spatial_tracking_wrench(PATH.sample(t), *free_state_parts(x), mass, inertia, system.gains)
    np.testing.assert_allclose(system.GetOutputPort("desired_wrench").Eval(context), expected, rtol=1e-12)
    sample = PATH.sample(t)
    np.testing.assert_allclose(system.GetOutputPort("reference").Eval(context), make_free_state(
        sample.position, sample.quaternion, sample.angular_velocity, sample.velocity))
    assert system.GetOutputPort("controller_mode").Eval(context)[0] == MODE_TRACK


@pytest.mark.parametrize("bad", ["stale", "nan", "radius"])
def test_unusable_input_gives_no_wrench(bad):
    system = SpatialWrenchController(PATH, 0.2, DENSITY)
    x = state([0.004, 0.0, 0.0], np.eye(3))
    if bad == "nan":
        x[0] = np.nan
    context = updated(system, x, (0.0 if bad == "radius" else 0.02, 5.8e7), 5.0,
                      staleness=2.0 if bad == "stale" else 0.0)
    np.testing.assert_array_equal(system.GetOutputPort("desired_wrench").Eval(context), 0.0)


def test_detumble_despins_then_holds_the_attitude_reached():
    """Through the periodic events: spinning at first (rate feedback, the attitude its own), then slow
    for longer than the dwell: the attitude then estimated is held."""
    system = SpatialWrenchController(Detumble(), 0.2, DENSITY, detumble_rate=np.radians(0.2), detumble_dwell=1.0)
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    system.GetInputPort("object_parameters").FixValue(context, [0.02, 5.8e7])
    system.GetInputPort("staleness").FixValue(context, [0.0])
    R_spin = rpy_matrix([0.2, 0.1, 0.0])
    port = system.GetInputPort("estimated_state")
    port.FixValue(context, state([0.01, 0.02, -0.01], R_spin, [0.0, 0.0, 0.3]))
    simulator.AdvanceTo(1.0)
    assert system.GetOutputPort("controller_mode").Eval(context)[0] == MODE_DESPIN
    wrench = system.GetOutputPort("desired_wrench").Eval(context)
    assert wrench[2] < 0 and abs(wrench[0]) < 1e-15  # against the spin, about its axis
    R_slow = rpy_matrix([0.25, 0.1, 0.5])
    port.FixValue(context, state([0.012, 0.02, -0.01], R_slow, [0.0, 0.0, 1e-3]))
    simulator.AdvanceTo(1.9)
    assert system.GetOutputPort("controller_mode").Eval(context)[0] == MODE_DESPIN  # not slow for 1 s yet
    simulator.AdvanceTo(2.5)
    assert system.GetOutputPort("controller_mode").Eval(context)[0] == MODE_HOLD
    reference = system.GetOutputPort("reference").Eval(context)
    np.testing.assert_allclose(reference[:3], [0.01, 0.02, -0.01])  # the position first seen
    np.testing.assert_allclose(matrix_of_quaternion(reference[3:7]), R_slow, atol=1e-12)
    np.testing.assert_array_equal(reference[7:], 0.0)


def test_detumble_waits_for_a_fresh_estimate():
    system = SpatialWrenchController(Detumble(), 0.2, DENSITY)
    context = updated(system, state([0.0, 0.0, 0.0], np.eye(3)), t=0.0, staleness=1e9)
    assert system.GetOutputPort("controller_mode").Eval(context)[0] == MODE_TRACK
    np.testing.assert_array_equal(system.GetOutputPort("desired_wrench").Eval(context), 0.0)


@pytest.mark.parametrize("kwargs, name", [
    (dict(period=0.0), "period"), (dict(density=-1.0), "density"), (dict(attitude_bandwidth=np.nan), "attitude"),
    (dict(unit_inertia=-np.eye(3)), "unit_inertia"), (dict(detumble_dwell=-1.0), "detumble_dwell"),
])
def test_bad_arguments(kwargs, name):
    args = dict(trajectory=PoseTrajectory.hold([0, 0, 0], np.eye(3), 1.0), period=0.2, density=DENSITY)
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        SpatialWrenchController(**args)
