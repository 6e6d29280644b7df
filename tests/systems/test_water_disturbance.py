"""WaterDisturbance: the Ornstein-Uhlenbeck force and torque against the process's own statistics."""

import numpy as np
import pytest
from pydrake.common.cpp_param import List
from pydrake.common.value import Value
from pydrake.multibody.plant import ExternallyAppliedSpatialForce_

from drake_eddy.systems.water_disturbance import WaterDisturbance


def trajectory(system, steps, period):
    """The state (steps, 3) of ``system`` over ``steps`` periodic updates, stepped by hand."""
    context = system.CreateDefaultContext()
    values = [context.get_discrete_state(0).get_value().copy()]
    for k in range(steps - 1):
        context.SetTime(k * period)
        state = system.EvalUniquePeriodicDiscreteUpdate(context)
        context.SetDiscreteState(0, state.get_vector(0).value().copy())
        values.append(context.get_discrete_state(0).get_value().copy())
    return np.array(values)


def correlation_time(x, period, lags):
    """tau [s] from the sample autocorrelation at ``lags`` (steps): the least-squares slope of
    log(rho(lag)) = -lag period / tau (an OU process's exponential autocorrelation)."""
    x = x - x.mean()
    rho = np.array([np.mean(x[:-lag] * x[lag:]) for lag in lags]) / np.mean(x * x)
    slope = np.polyfit(np.asarray(lags) * period, np.log(rho), 1)[0]
    return -1.0 / slope


def test_contract_and_output():
    system = WaterDisturbance(body_index=3, force_std_n=2e-6, torque_std_nm=2e-8, time_constant_s=30.0, seed=1)
    assert system.num_input_ports() == 0 and system.num_output_ports() == 1
    port = system.get_output_port()
    assert port.get_name() == "spatial_forces"
    assert isinstance(port.Allocate(), Value[List[ExternallyAppliedSpatialForce_[float]]])
    context = system.CreateDefaultContext()
    fx, fy, tau_z = system.disturbance(context)
    (force,) = port.Eval(context)
    assert int(force.body_index) == 3
    np.testing.assert_array_equal(force.p_BoBq_B, 0.0)
    np.testing.assert_allclose(force.F_Bq_W.rotational(), [0, 0, tau_z])
    np.testing.assert_allclose(force.F_Bq_W.translational(), [fx, fy, 0])
    assert 0 < abs(fx) < 1e-5 and 0 < abs(tau_z) < 1e-7


def test_stationary_variance_and_correlation_time_from_a_long_run():
    """40000 updates of 0.1 s with tau = 2 s (2000 correlation times): the sample standard deviations
    are the stated ones (within 6%: about 3 standard errors of a variance over 2000 correlation times),
    the correlation time is tau (within 8%) and the three components are uncorrelated."""
    period, tau = 0.1, 2.0
    system = WaterDisturbance(0, force_std_n=2e-6, torque_std_nm=3e-8, time_constant_s=tau, period_s=period, seed=4)
    x = trajectory(system, 40000, period)
    np.testing.assert_allclose(x.std(axis=0), [2e-6, 2e-6, 3e-8], rtol=0.06)
    assert np.all(np.abs(x.mean(axis=0)) < 4 * x.std(axis=0) * np.sqrt(2 * tau / (len(x) * period)))
    for column in range(3):
        assert correlation_time(x[:, column], period, range(1, 21)) == pytest.approx(tau, rel=0.08)
    correlation = np.corrcoef(x.T)
    assert np.all(np.abs(correlation[np.triu_indices(3, 1)]) < 0.1)


def test_stationary_from_the_start_and_seeded():
    """Over many seeds the value at t = 0 already has the stationary spread; a seed repeats its path."""
    starts = np.array([WaterDisturbance(0, 1.0, 1.0, seed=s).disturbance(
        WaterDisturbance(0, 1.0, 1.0, seed=s).CreateDefaultContext()) for s in range(2000)])
    np.testing.assert_allclose(starts.std(axis=0), 1.0, rtol=0.06)
    a = trajectory(WaterDisturbance(0, 1e-6, 1e-8, 5.0, seed=7), 50, 0.1)
    np.testing.assert_array_equal(a, trajectory(WaterDisturbance(0, 1e-6, 1e-8, 5.0, seed=7), 50, 0.1))
    assert not np.array_equal(a, trajectory(WaterDisturbance(0, 1e-6, 1e-8, 5.0, seed=8), 50, 0.1))


@pytest.mark.parametrize("kwargs, name", [
    (dict(force_std_n=-1.0), "force_std_n"), (dict(time_constant_s=0.0), "time_constant"),
    (dict(period_s=float("nan")), "period_s"), (dict(torque_std_nm=float("inf")), "torque_std_nm"),
])
def test_bad_parameters(kwargs, name):
    arguments = dict(body_index=0, force_std_n=1e-6, torque_std_nm=1e-8) | kwargs
    with pytest.raises(ValueError, match=name):
        WaterDisturbance(**arguments)
