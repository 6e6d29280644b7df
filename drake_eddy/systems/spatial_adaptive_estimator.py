"""SpatialAdaptiveEstimator: online estimation of the free object's radius and conductivity from its
6-DOF motion (the paper's Eq. 21 in six degrees of freedom; rotation separates r from sigma)."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_eddy.control.adaptive import METHODS
from drake_eddy.control.spatial_adaptive import RECORD_TIME, record_size, spatial_record, spatial_window_samples
from drake_eddy.physics.checks import check_positives
from drake_eddy.signals import (
    AXIS,
    COMMAND_SIZE,
    FREQ,
    MEASUREMENT_POSITION,
    MEASUREMENT_SIZE,
    STRENGTH,
    MarkerMeasurement,
    active_rows,
    coil_rows,
    measurement_rotation,
    measurement_valid,
)
from drake_eddy.systems.adaptive_estimator import OnlineStep


class SpatialAdaptiveEstimator(OnlineStep, LeafSystem):
    """Estimates lambda = (radius, conductivity) of the free object online, one projected optimisation
    step per update (the planar AdaptiveEstimator's method, with 6-DOF windows: control.spatial_adaptive).

    Input ports: ``measurement`` (9, signals.MarkerMeasurement: the pose sensor's frames, the object
    centre at ``p_MBo`` [m] in the measured frame M, whose axes are the object's), ``dipoles`` (5N) the
    realised dipoles (the station's ``coils.dipoles``), ``staleness`` (1) [s] since the last fused frame.
    Output port ``object_parameters`` (2) [radius [m], conductivity [S/m]]: a discrete state (no direct
    feedthrough), starting at ``initial`` and always within ``bounds`` (control.adaptive.Bounds).

    Every ``record_period`` s (the coil period): a record of the latest frame's pose at its capture time,
    the accumulated rotation vector and the held dipoles' wrench basis per frequency
    (control.spatial_adaptive.spatial_record; at most ``slots`` distinct frequencies, by default one per
    coil), kept in the Context over ``window stride + 2 baseline`` s. The frames, not the pose
    smoother's estimate: a Kalman smoother tuned for the controller lags the motion it smooths (a
    white-acceleration model of density q against frame noise sigma at period T has a natural frequency
    of about (q T / sigma^2)^(1/4), 2-3 rad/s here), and the second differences of its poses would
    carry that lag into accelerations that change over a few seconds. The
    frames' noise is white and enters the window accelerations unbiased, sqrt(6) sigma / h^2 per window
    (the loss weights).

    Every ``period`` s, with at least ``min_samples`` (at most ``window``) usable windows (``window`` of
    them, ``stride`` s apart, each 2 ``baseline`` s long: spatial_window_samples), one step of ``method``
    ("gauss_newton", "newton", "gradient": projected gradient with backtracking, the paper's; "momentum":
    control.adaptive.online_step) on ``loss`` ("acceleration" or "force") with ``mass_model``
    (physics.mass_model.MassModel.sphere(density): the believed sphere's [I, I, I, m, m, m]). ``weights``
    (6): inverse noise variances of the window accelerations [alpha; a]
    (spatial_adaptive.spatial_adaptive_weights); a step is taken only when the windows leave the radius less
    uncertain than ``max_radius_std`` [m], and a (Gauss-)Newton step moves each parameter by at most
    ``max_relative_step`` of its value. A record is valid when its frame is valid and the pose smoother
    fused a frame at most ``max_staleness`` s ago. ``estimate_conductivity`` False holds sigma at its
    initial value.
    """

    def __init__(self, coil_positions, mass_model, bounds, initial, period, record_period=0.05, window=25,
                 baseline=2.0, stride=1.0, method="gauss_newton", loss="acceleration", weights=None, min_samples=5,
                 max_staleness=0.5, estimate_conductivity=True, max_radius_std=None, max_relative_step=0.1,
                 slots=None, p_MBo=(0.0, 0.0, 0.0)):
        super().__init__()
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        if loss not in ("acceleration", "force"):
            raise ValueError(f"loss must be 'acceleration' or 'force', got {loss!r}")
        if not (isinstance(window, int) and window >= 1):
            raise ValueError(f"window must be an integer >= 1, got {window!r}")
        check_positives(period=period, record_period=record_period, baseline=baseline, stride=stride,
                        max_staleness=max_staleness)
        if mass_model.kind != "sphere":
            raise ValueError(f"mass_model must be MassModel.sphere (the free object, six components), got "
                             f"{mass_model.kind!r}")
        self._coils = np.asarray(coil_positions, dtype=float).reshape(-1, 3)
        self._slots = len(self._coils) if slots is None else int(slots)
        self._mass_model, self._bounds = mass_model, bounds
        self._method, self._loss = method, loss
        self._weights = None if weights is None else np.asarray(weights, dtype=float).reshape(6)
        self._window, self._min_samples = window, min(int(min_samples), window)  # a window of 1 steps on 1
        self._baseline_rows = max(1, int(round(baseline / record_period)))
        self._stride_rows = max(1, int(round(stride / record_period)))
        # The windows' span, and up to a stride more: the newest window ends on the grid (see samples).
        self._rows = window * self._stride_rows + 2 * self._baseline_rows
        self._size = record_size(self._slots)
        self._max_staleness = float(max_staleness)
        self._estimate_conductivity = bool(estimate_conductivity)
        self._max_radius_std, self._max_relative_step = max_radius_std, max_relative_step
        self._p_MBo = np.asarray(p_MBo, dtype=float).reshape(3)
        self._measurement = self.DeclareVectorInputPort("measurement", MEASUREMENT_SIZE)
        self._dipoles = self.DeclareVectorInputPort("dipoles", COMMAND_SIZE * len(self._coils))
        self._staleness = self.DeclareVectorInputPort("staleness", 1)
        self._params = self.DeclareDiscreteState(bounds.project(np.asarray(initial, dtype=float)))
        self._records = self.DeclareDiscreteState(np.zeros(self._rows * self._size))
        self._momentum = self.DeclareDiscreteState(np.zeros(2))
        self._count = self.DeclareDiscreteState(np.zeros(1))  # records taken
        self.DeclareStateOutputPort("object_parameters", self._params)
        self.DeclarePeriodicDiscreteUpdateEvent(record_period, 0.0, self._record)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._step)

    def records(self, context):
        """The records (rows, record_size) in ``context``, oldest first (unfilled rows: zeros)."""
        return context.get_discrete_state(self._records).get_value().reshape(self._rows, self._size).copy()

    def samples(self, context):
        """The WindowSamples of the records in ``context`` (None: no usable window): windows ending on
        every ``stride``-th record since the first (a fixed grid), so that consecutive steps fit the same
        windows until the next one completes."""
        records = self.records(context)
        newest = int(context.get_discrete_state(self._count).get_value()[0]) - 1  # the newest record's number
        return spatial_window_samples(records[records[:, RECORD_TIME] > 0], self._slots, self._window,
                                      self._baseline_rows, self._stride_rows, phase=max(newest, 0) % self._stride_rows)

    def _record(self, context, discrete_state):
        records = self.records(context)
        measurement = self._measurement.Eval(context)
        staleness = self._staleness.Eval(context)[0]
        dipoles = coil_rows(self._dipoles.Eval(context))
        valid = measurement_valid(measurement) and bool(np.isfinite(staleness) and staleness <= self._max_staleness)
        previous = records[-1] if records[-1, RECORD_TIME] > 0 else None
        if valid:
            R = measurement_rotation(measurement)
            p, t = measurement[MEASUREMENT_POSITION] + R @ self._p_MBo, MarkerMeasurement(measurement).t_capture
        else:
            R, p, t = np.eye(3), np.zeros(3), context.get_time()
        active = active_rows(dipoles)
        strengths = np.where(active, dipoles[:, STRENGTH], 0.0)
        row = spatial_record(t, valid, p, R, previous, strengths, np.where(active[:, None], dipoles[:, AXIS], 1.0),
                             np.where(active, dipoles[:, FREQ], 0.0), self._coils, self._slots)
        discrete_state.get_mutable_vector(self._records).set_value(np.vstack([records[1:], row]).reshape(-1))
        count = discrete_state.get_mutable_vector(self._count)
        count.set_value(count.get_value() + 1.0)

    def _step(self, context, discrete_state):
        self._take_step(context, discrete_state, self.samples(context))

