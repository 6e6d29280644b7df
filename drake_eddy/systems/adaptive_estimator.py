"""AdaptiveEstimator: online estimation of the object's radius and conductivity (the paper's Eq. 21)."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_eddy.control.adaptive import (  # noqa: F401 (window_kernel: re-exported, its earlier home)
    METHODS,
    WindowSamples,
    estimator_update,
    window_kernel,
)
from drake_eddy.physics.checks import check_positives
from drake_eddy.physics.drag import drag_wrench
from drake_eddy.physics.wrench_model import canonical_values_from_beta, continuous_wrench_from_canonical
from drake_eddy.signals import (
    AXIS,
    COMMAND_SIZE,
    FREQ,
    PLANAR_POSE,
    STATE_SIZE,
    STRENGTH,
    PlanarState,
    active_rows,
    coil_rows,
)

# A record: [valid, t, x, y, yaw, A (6), B (6), D (6), f_hz]
_T, _POSE, _A, _B, _D, _F = 1, slice(2, 5), slice(5, 11), slice(11, 17), slice(17, 23), 23
_ROW = 24


class OnlineStep:
    """The step both online estimators (AdaptiveEstimator, SpatialAdaptiveEstimator) take on their samples:
    with at least ``_min_samples`` of them, control.adaptive.estimator_update from the discrete states
    ``_params`` and ``_momentum``, written back unless the step was not finite (the estimate is kept)."""

    def _take_step(self, context, discrete_state, samples):
        if samples is None or len(samples) < self._min_samples:
            return
        params = context.get_discrete_state(self._params).get_value().copy()
        velocity = context.get_discrete_state(self._momentum).get_value().copy()
        update = estimator_update(self._method, samples, params, self._mass_model, self._bounds, self._weights,
                                  self._loss, velocity, estimate_conductivity=self._estimate_conductivity,
                                  max_radius_std=self._max_radius_std, max_relative_step=self._max_relative_step)
        if update is not None:
            discrete_state.get_mutable_vector(self._params).set_value(update[0])
            discrete_state.get_mutable_vector(self._momentum).set_value(update[1])


class AdaptiveEstimator(OnlineStep, LeafSystem):
    """Estimates lambda = (radius, conductivity) online, one projected optimisation step per update.

    Input ports: ``estimated_state`` (6) [x, y, yaw, vx, vy, yaw_rate] (PoseSmoother), ``dipoles`` (5N)
    the realised dipoles (the station's ``coils.dipoles``), ``staleness`` (1) [s].
    Output port ``object_parameters`` (2) [radius [m], conductivity [S/m]]: a discrete state (no direct
    feedthrough), starting at ``initial`` and always within ``bounds`` (control.adaptive.Bounds).

    Recording, every ``record_period`` s (the coil period, so that each recorded interval had one
    dipole): the time, the planar pose, and for the dipole the coils held over the interval just ended
    the continuous-model wrench basis (A, B) at that pose (wrench = r^3 (beta' A + beta'' B)), and the
    known water drag at the measured velocity (``drag``: linear, quadratic, angular_linear,
    angular_quadratic coefficients, or None). The records live in the Context, covering
    ``(window - 1) stride + 2 baseline`` s.

    Samples: ``window`` time windows, ``stride`` s apart, each of length 2 ``baseline`` s. A window's
    measured acceleration is the second difference of the pose, (p(t2) - 2 p(t1) + p(t0)) / baseline^2
    (yaw unwrapped), and its model the same kernel-weighted sum of the per-interval accelerations
    M(lambda)^-1 (w(lambda) + drag), exact for piecewise-constant wrenches. This is the paper's
    acceleration loss with a smoothing that a second difference of positions gives without the lag of
    a velocity filter. A window is used when all its records are fresh (staleness <= ``max_staleness``),
    one rotation frequency acted in it, and its dipoles were on for at least half its time.

    Every ``period`` s, with at least ``min_samples`` (at most ``window``) windows, one step of ``method``
    ("gauss_newton", "newton", "gradient": projected gradient with backtracking, the paper's; "momentum":
    control.adaptive.online_step) on ``loss``; a (Gauss-)Newton step changes each parameter by at most
    ``max_relative_step`` of its value (the gradient methods take at most 10% of the box per step).
    ``weights`` are the inverse noise variances of the window accelerations [yaw, x, y]; every method then
    skips the step when all the windows together leave the radius less certain than ``max_radius_std`` [m]
    (control.adaptive.radius_std): held still, the loss is flat up to noise, and the gradient methods
    followed the noise (from 30 mm, truth 20 mm, they wandered between 16 and 28 mm while Gauss-Newton
    held). No excitation, a failed line search or a non-finite result leave the estimate unchanged (and the
    momentum at zero). ``estimate_conductivity`` False holds sigma at its initial value.
    """

    def __init__(self, coil_positions, mass_model, bounds, initial, period, object_z, record_period=0.05,
                 window=25, baseline=2.0, stride=1.0, method="gauss_newton", loss="acceleration", weights=None,
                 drag=None, min_samples=5, max_staleness=0.5, estimate_conductivity=True, max_radius_std=None,
                 max_relative_step=0.1):
        super().__init__()
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        if loss not in ("acceleration", "force"):
            raise ValueError(f"loss must be 'acceleration' or 'force', got {loss!r}")
        if not (isinstance(window, int) and window >= 1):
            raise ValueError(f"window must be an integer >= 1, got {window!r}")
        check_positives(period=period, record_period=record_period, baseline=baseline, stride=stride)
        if mass_model.kind != "planar":
            raise ValueError("AdaptiveEstimator supports the planar mass model (the water rig)")
        self._coils = np.asarray(coil_positions, dtype=float).reshape(-1, 3)
        self._mass_model, self._bounds = mass_model, bounds
        self._method, self._loss = method, loss
        self._weights = None if weights is None else np.asarray(weights, dtype=float)
        self._object_z = float(object_z)
        self._drag = drag
        self._window, self._min_samples = window, min(int(min_samples), window)  # a window of 1 steps on 1
        self._baseline_rows = max(1, int(round(baseline / record_period)))
        self._stride_rows = max(1, int(round(stride / record_period)))
        self._rows = (window - 1) * self._stride_rows + 2 * self._baseline_rows + 1
        self._max_staleness = float(max_staleness)
        self._estimate_conductivity = bool(estimate_conductivity)
        self._max_radius_std, self._max_relative_step = max_radius_std, max_relative_step
        self._state = self.DeclareVectorInputPort("estimated_state", STATE_SIZE)
        self._dipoles = self.DeclareVectorInputPort("dipoles", COMMAND_SIZE * len(self._coils))
        self._staleness = self.DeclareVectorInputPort("staleness", 1)
        self._params = self.DeclareDiscreteState(bounds.project(np.asarray(initial, dtype=float)))
        self._records = self.DeclareDiscreteState(np.zeros(self._rows * _ROW))
        self._momentum = self.DeclareDiscreteState(np.zeros(2))
        self.DeclareStateOutputPort("object_parameters", self._params)
        self.DeclarePeriodicDiscreteUpdateEvent(record_period, 0.0, self._record)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._step)

    def record_row(self, state, dipoles, staleness, t):
        """One record (see the class docstring) for the estimate ``state``, the held ``dipoles`` (N, 5)."""
        row = np.zeros(_ROW)
        valid = np.all(np.isfinite(state)) and np.isfinite(staleness) and staleness <= self._max_staleness
        row[0], row[_T] = float(valid), t
        state = PlanarState(np.nan_to_num(state))
        row[_POSE] = state[PLANAR_POSE]
        p = np.array([state.x, state.y, self._object_z])
        frequencies = set()
        for k in np.flatnonzero(active_rows(dipoles)):
            offset = p - self._coils[k]
            rho = np.linalg.norm(offset)
            if rho == 0:
                continue
            n, axis = offset / rho, dipoles[k, AXIS] / np.linalg.norm(dipoles[k, AXIS])
            for part, beta in ((_A, 1.0), (_B, 1.0j)):
                row[part] += continuous_wrench_from_canonical(
                    n, axis, canonical_values_from_beta(rho, dipoles[k, STRENGTH], 1.0, beta))
            frequencies.add(float(dipoles[k, FREQ]))
        row[_F] = frequencies.pop() if len(frequencies) == 1 else (np.nan if frequencies else 0.0)
        if self._drag is not None:  # V_WB = [w; v] of the raft on the water
            row[_D] = drag_wrench(np.array([0, 0, state.yaw_rate, state.vx, state.vy, 0]), *self._drag)
        return row

    def _record(self, context, discrete_state):
        records = context.get_discrete_state(self._records).get_value().reshape(self._rows, _ROW)
        row = self.record_row(self._state.Eval(context), coil_rows(self._dipoles.Eval(context)),
                              self._staleness.Eval(context)[0], context.get_time())
        records = np.vstack([records[1:], row])
        discrete_state.get_mutable_vector(self._records).set_value(records.reshape(-1))

    def samples(self, records):
        """The WindowSamples of ``records`` (R, row size; oldest first), the newest window first."""
        b = self._baseline_rows
        accelerations, freqs, a_sums, b_sums, d_sums = [], [], [], [], []
        for i in range(self._window):
            end = len(records) - 1 - i * self._stride_rows
            start = end - 2 * b
            if start < 0:
                break
            rows = records[start:end + 1]
            if not np.all(rows[:, 0] > 0) or not np.all(np.diff(rows[:, _T]) > 0):
                continue
            active = np.any(rows[1:, _A] != 0, axis=1) | np.any(rows[1:, _B] != 0, axis=1)
            f = rows[1:, _F][active]
            if active.mean() < 0.5 or np.any(~np.isfinite(f)) or len(set(f)) != 1:
                continue
            t = rows[:, _T]
            kernel = window_kernel(t, t[0], t[b], t[-1])
            h2 = (0.5 * (t[-1] - t[0])) ** 2
            pose = rows[:, _POSE]
            second = pose[-1] - 2 * pose[b] + pose[0]  # [x, y, yaw]
            accelerations.append(np.array([second[2], second[0], second[1]]) / h2)  # [yaw, x, y] order
            freqs.append(f[0])
            a_sums.append(kernel @ rows[1:, _A] / h2)
            b_sums.append(kernel @ rows[1:, _B] / h2)
            d_sums.append(kernel @ rows[1:, _D] / h2)
        if not accelerations:
            return None
        return WindowSamples(acceleration=np.array(accelerations), freq_hz=np.array(freqs),
                             basis=(np.array(a_sums), np.array(b_sums)), known=np.array(d_sums))

    def _step(self, context, discrete_state):
        records = context.get_discrete_state(self._records).get_value().reshape(self._rows, _ROW)
        self._take_step(context, discrete_state, self.samples(records[records[:, _T] > 0]))
