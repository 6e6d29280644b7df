"""SpatialAllocator: contract, the update against allocate_multi / allocate and the commanded wrench,
coil health, the safety rule."""

import numpy as np
import pytest

from drake_eddy.physics.wrench_model import continuous_wrench
from drake_eddy.signals import make_health
from drake_eddy.systems.spatial_allocator import SpatialAllocator

TETRA = 0.15 / np.sqrt(3) * np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1.0]])
WEIGHTS = [225.0] * 3 + [1.0] * 3
R, SIGMA = 0.02, 5.8e7
P = np.array([0.004, -0.002, 0.003])
W_DES = np.array([2e-6, -1e-6, 1.5e-6, 5e-5, -3e-5, 2e-5])


def state(p=P):
    return np.concatenate([p, [1, 0, 0, 0], np.zeros(6)])


def updated(system, w=W_DES, x=None, staleness=0.0, health=None, radius=R):
    context = system.CreateDefaultContext()
    system.GetInputPort("desired_wrench").FixValue(context, w)
    system.GetInputPort("estimated_state").FixValue(context, state() if x is None else x)
    system.GetInputPort("object_parameters").FixValue(context, [radius, SIGMA])
    system.GetInputPort("staleness").FixValue(context, [staleness])
    if health is not None:
        system.GetInputPort("coil_health").FixValue(context, health)
    context.get_mutable_discrete_state().SetFrom(system.EvalUniquePeriodicDiscreteUpdate(context))
    return system.GetOutputPort("dipole_commands").Eval(context).reshape(-1, 5), \
        system.GetOutputPort("allocation_info").Eval(context)


def achieved(commands):
    return sum(continuous_wrench(P - c, row[1:4], row[0], row[4], R, SIGMA) for row, c in zip(commands, TETRA)
               if row[0] > 0)


def test_contract_and_no_feedthrough():
    system = SpatialAllocator(TETRA, 40.0, WEIGHTS, 0.2)
    ports = [system.get_input_port(i) for i in range(system.num_input_ports())]
    sizes = {port.get_name(): port.size() for port in ports}
    assert sizes == {"desired_wrench": 6, "estimated_state": 13, "object_parameters": 2, "staleness": 1,
                     "coil_health": 12}
    assert system.GetOutputPort("dipole_commands").size() == 20 and system.GetOutputPort("allocation_info").size() == 4
    assert not any(system.HasDirectFeedthrough(i, o) for i in range(system.num_input_ports())
                   for o in range(system.num_output_ports()))


def test_multi_coil_meets_the_six_dof_wrench():
    commands, info = updated(SpatialAllocator(TETRA, 40.0, WEIGHTS, 0.2))
    sq = np.sqrt(WEIGHTS)
    np.testing.assert_allclose(sq * achieved(commands), sq * W_DES, atol=1e-6 * np.linalg.norm(sq * W_DES))
    assert np.sum(commands[:, 0] > 0) >= 2
    assert info[0] == np.argmax(commands[:, 0]) and info[3] > 0


def test_one_coil_method_uses_one_coil_at_the_rig_frequency():
    commands, info = updated(SpatialAllocator(TETRA, 40.0, WEIGHTS, 0.2, method="continuous", freq_hz=10.0))
    on = np.flatnonzero(commands[:, 0] > 0)
    assert len(on) == 1 and commands[on[0], 4] == 10.0 and info[0] == on[0]


def test_unhealthy_coils_are_not_used():
    health = make_health([1, 0, 1, 0], np.ones(4), np.full(4, 25.0))
    commands, _ = updated(SpatialAllocator(TETRA, 40.0, WEIGHTS, 0.2), health=health)
    assert np.all(commands[[1, 3], 0] == 0) and np.any(commands[[0, 2], 0] > 0)
    commands, info = updated(SpatialAllocator(TETRA, 40.0, WEIGHTS, 0.2), health=make_health(
        np.zeros(4), np.ones(4), np.full(4, 25.0)))
    assert np.all(commands == 0) and info[0] == -1


@pytest.mark.parametrize("case", ["stale", "nan", "radius"])
def test_safety_rule_switches_every_coil_off(case):
    x = state()
    if case == "nan":
        x[1] = np.nan
    commands, info = updated(SpatialAllocator(TETRA, 40.0, WEIGHTS, 0.2), x=x,
                             staleness=1.0 if case == "stale" else 0.0, radius=-1.0 if case == "radius" else R)
    assert np.all(commands == 0) and info[0] == -1


@pytest.mark.parametrize("kwargs, name", [
    (dict(method="best"), "method"), (dict(freq_bounds_hz=(12, 8)), "freq_bounds"),
    (dict(weights=[1.0] * 5), "weights"),
    (dict(period=0.0), "period")])
def test_bad_arguments(kwargs, name):
    args = dict(coil_positions=TETRA, m_max=40.0, weights=WEIGHTS, period=0.2)
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        SpatialAllocator(**args)
