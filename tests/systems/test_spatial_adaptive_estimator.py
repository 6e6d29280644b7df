"""SpatialAdaptiveEstimator: contract, its records against control.spatial_adaptive, and online
convergence on a synthetic free sphere's frames and dipoles played back (tests/control's integration)."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_eddy.control.adaptive import Bounds
from drake_eddy.control.spatial_adaptive import spatial_adaptive_weights
from drake_eddy.physics.geometry import quaternion_of_matrix
from drake_eddy.physics.mass_model import MassModel
from drake_eddy.signals import make_measurement
from drake_eddy.systems.log_replay_source import LogReplaySource
from drake_eddy.systems.spatial_adaptive_estimator import SpatialAdaptiveEstimator


def _synthetic():
    path = Path(__file__).resolve().parent.parent / "control" / "test_spatial_adaptive.py"
    spec = importlib.util.spec_from_file_location("spatial_adaptive_cases", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


CASES = _synthetic()
TETRA, DENSITY = CASES.TETRA, CASES.DENSITY


def make(**kwargs):
    args = dict(coil_positions=TETRA, mass_model=MassModel.sphere(DENSITY), bounds=Bounds(), initial=(0.03, 5.8e7),
                period=0.2, window=30, baseline=2.0, stride=0.5,
                weights=spatial_adaptive_weights(2e-4, 2e-3, 2.0), max_radius_std=1e-3)
    args.update(kwargs)
    return SpatialAdaptiveEstimator(**args)


def test_contract_and_no_feedthrough():
    system = make()
    sizes = {system.get_input_port(i).get_name(): system.get_input_port(i).size() for i in range(3)}
    assert sizes == {"measurement": 9, "dipoles": 20, "staleness": 1}
    assert system.GetOutputPort("object_parameters").size() == 2
    assert not any(system.HasDirectFeedthrough(i, 0) for i in range(3))
    np.testing.assert_allclose(system.GetOutputPort("object_parameters").Eval(system.CreateDefaultContext()),
                               [0.03, 5.8e7])


@pytest.mark.parametrize("kwargs, name", [(dict(mass_model=MassModel.planar(8960.0)), "mass_model"),
                                          (dict(method="newtn"), "method"), (dict(window=0), "window"),
                                          (dict(baseline=0.0), "baseline")])
def test_bad_arguments(kwargs, name):
    with pytest.raises(ValueError, match=name):
        make(**kwargs)


@pytest.mark.parametrize("method", ["gauss_newton", "newton"])
def test_learns_radius_and_conductivity_from_played_back_frames(method):
    """The synthetic run's frames (noise-free) and dipoles through LogReplaySources: from 30 mm and
    copper's conductivity the estimate reaches the aluminium sphere's 20 mm and 3.5e7 S/m within 0.5%
    (Gauss-Newton and Newton), and its records match control.spatial_adaptive's of the same data."""
    times, positions, rotations, strengths, axes, freqs = CASES.synthetic_run()
    measurements = np.array([make_measurement(True, t, p, quaternion_of_matrix(R))
                             for t, p, R in zip(times, positions, rotations)])
    dipoles = np.concatenate([strengths[..., None], axes, freqs[..., None]], axis=2).reshape(len(times), -1)
    builder = DiagramBuilder()
    estimator = builder.AddSystem(make(method=method))
    frames = builder.AddSystem(LogReplaySource(times, measurements, 0.05))
    held = builder.AddSystem(LogReplaySource(times, dipoles, 0.05))
    fresh = builder.AddSystem(ConstantVectorSource([0.0]))
    builder.Connect(frames.get_output_port(), estimator.GetInputPort("measurement"))
    builder.Connect(held.get_output_port(), estimator.GetInputPort("dipoles"))
    builder.Connect(fresh.get_output_port(), estimator.GetInputPort("staleness"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = estimator.GetMyContextFromRoot(simulator.get_mutable_context())
    simulator.AdvanceTo(times[-1])
    estimate = estimator.GetOutputPort("object_parameters").Eval(context)
    np.testing.assert_allclose(estimate, [CASES.R_TRUE, CASES.SIGMA_TRUE], rtol=5e-3)
    records = estimator.records(context)[-10:]
    expected = CASES.spatial_records(times, positions, rotations, np.ones(len(times), bool), strengths, axes, freqs,
                                     TETRA, 4)
    same_time = expected[np.searchsorted(times, records[:, 1] - 1e-9)]
    theta = slice(9, 12)  # the accumulated rotation: equal up to a constant (its start differs: the estimator's
    records[:, theta] -= records[0, theta]  # first record, at t = 0, had no frame yet)
    same_time[:, theta] -= same_time[0, theta]
    np.testing.assert_allclose(records, same_time, rtol=1e-9, atol=1e-12)


def test_steps_between_completed_windows_fit_the_same_windows():
    """The windows end on every stride-th record (0.5 s = 10 records here): the samples seen by steps
    0.2 s apart within one stride are the same, and one stride later they are the windows shifted by one
    (the newest added, the oldest dropped)."""
    times, positions, rotations, strengths, axes, freqs = CASES.synthetic_run()
    measurements = np.array([make_measurement(True, t, p, quaternion_of_matrix(R))
                             for t, p, R in zip(times, positions, rotations)])
    dipoles = np.concatenate([strengths[..., None], axes, freqs[..., None]], axis=2).reshape(len(times), -1)
    builder = DiagramBuilder()
    estimator = builder.AddSystem(make(window=5))
    frames = builder.AddSystem(LogReplaySource(times, measurements, 0.05))
    held = builder.AddSystem(LogReplaySource(times, dipoles, 0.05))
    fresh = builder.AddSystem(ConstantVectorSource([0.0]))
    builder.Connect(frames.get_output_port(), estimator.GetInputPort("measurement"))
    builder.Connect(held.get_output_port(), estimator.GetInputPort("dipoles"))
    builder.Connect(fresh.get_output_port(), estimator.GetInputPort("staleness"))
    simulator = Simulator(builder.Build())
    context = estimator.GetMyContextFromRoot(simulator.get_mutable_context())
    seen = {}
    for t in (10.02, 10.22, 10.42, 10.52, 11.02):
        simulator.AdvanceTo(t)
        seen[t] = estimator.samples(context).acceleration
    assert len(seen[10.02]) == 5
    np.testing.assert_array_equal(seen[10.02], seen[10.22])
    np.testing.assert_array_equal(seen[10.02], seen[10.42])  # records 10.05 ... 10.40 s: no window completed
    np.testing.assert_array_equal(seen[10.52][1:], seen[10.02][:-1])  # the 10.5 s window completed
    np.testing.assert_array_equal(seen[11.02][2:], seen[10.02][:-2])


def test_stale_frames_are_not_recorded_as_valid():
    system = make()
    context = system.CreateDefaultContext()
    system.GetInputPort("measurement").FixValue(context, make_measurement(True, 0.0, [0, 0, 0], [1, 0, 0, 0]))
    system.GetInputPort("dipoles").FixValue(context, np.zeros(20))
    system.GetInputPort("staleness").FixValue(context, [2.0])
    simulator = Simulator(system, context)
    simulator.AdvanceTo(0.5)
    assert np.all(system.records(context)[:, 0] == 0)
    assert system.samples(context) is None
