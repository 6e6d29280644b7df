"""WrenchController: trajectory tracking as a desired wrench on the object (PID plus feed-forward)."""

from dataclasses import replace

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_eddy.control.allocation import MET_TOLERANCE
from drake_eddy.control.wrench_gain import GAIN_SIZE, gains_of, initial_gain_state, update_gains
from drake_eddy.physics.checks import check_positive, check_positives
from drake_eddy.physics.drag import drag_wrench
from drake_eddy.physics.geometry import wrap_angle
from drake_eddy.physics.mass_model import MassModel
from drake_eddy.signals import (
    FORCE,
    INFO_SIZE,
    PARAMETERS_SIZE,
    PLANAR_LINEAR_VELOCITY,
    PLANAR_POSITION,
    STATE_SIZE,
    WRENCH_SIZE,
    YAW,
    YAW_RATE,
    AllocationInfo,
    ReferenceClock,
)

BELIEF_CHANGE = 0.02
"""The relative change of the believed radius or conductivity that restarts the wrench-gain estimate (its
samples measured the coils against another model)."""

INTEGRAL_SIZE = 3
"""The integral state: [x, y, yaw] of the integrated pose error [m s, m s, rad s]."""
INTEGRAL_POSITION, INTEGRAL_YAW = slice(0, 2), 2


def reference_spatial_velocity(reference):
    """The reference's spatial velocity [w; v] (6, world) of the planar raft: [0, 0, yaw_rate, vx, vy, 0]."""
    V = np.zeros(WRENCH_SIZE)
    V[2] = reference.yaw_rate
    V[FORCE][:2] = reference.velocity
    return V


def drag_feed_forward(reference, drag):
    """The wrench [tau; f] (6, world) that cancels the believed water drag at the reference velocity:
    -physics.drag.drag_wrench(V_ref, *drag), ``drag`` = (linear [N s/m], quadratic [N s^2/m^2],
    angular_linear [N m s], angular_quadratic [N m s^2]) (scenario.DragConfig's order)."""
    return -drag_wrench(reference_spatial_velocity(reference), *drag)


def feed_forward_wrench(reference, mass, yaw_inertia, drag=None):
    """The feed-forward part of ``tracking_wrench`` (6, world): the believed mass matrix times the
    reference's acceleration, plus the believed drag's feed-forward (``drag_feed_forward``; None: none)."""
    wrench = np.zeros(WRENCH_SIZE)
    wrench[2] = yaw_inertia * reference.yaw_acceleration
    wrench[FORCE][:2] = mass * reference.acceleration
    if drag is not None:
        wrench += drag_feed_forward(reference, drag)
    return wrench


def tracking_wrench(reference, state, mass, yaw_inertia, kp, kd, kp_yaw, kd_yaw, *, integral=None, ki=0.0,
                    ki_yaw=0.0, drag=None):
    """Desired planar wrench [tau; f] (6, world, about the object centre): the PID law on the pose error
    plus the reference's feed-forward acceleration, scaled by the believed mass matrix
    diag(mass, mass, yaw_inertia), plus the feed-forward of the believed drag:

        f_xy = m (a_ref + kp (p_ref - p) + kd (v_ref - v) + ki z_xy) - drag_f(v_ref),
        tau_z = I_zz (alpha_ref + kp_yaw wrap(yaw_ref - yaw) + kd_yaw (yaw_rate_ref - yaw_rate)
                      + ki_yaw z_yaw) - drag_tau(yaw_rate_ref).

    ``reference``: a trajectories.ReferenceSample; ``state`` [x, y, yaw, vx, vy, yaw_rate]. Gains in
    s^-2 (kp), s^-1 (kd) and s^-3 (ki). ``integral`` z (3) [m s, m s, rad s]: the integrated pose error
    (None: zero); ``drag`` the four coefficients of ``drag_feed_forward`` (None: no feed-forward)."""
    x = np.asarray(state, dtype=float)
    z = np.zeros(INTEGRAL_SIZE) if integral is None else np.asarray(integral, dtype=float)
    accel = (kp * (reference.position - x[PLANAR_POSITION]) + kd * (reference.velocity - x[PLANAR_LINEAR_VELOCITY])
             + ki * z[INTEGRAL_POSITION])
    alpha = (kp_yaw * wrap_angle(reference.yaw - x[YAW]) + kd_yaw * (reference.yaw_rate - x[YAW_RATE])
             + ki_yaw * z[INTEGRAL_YAW])
    wrench = feed_forward_wrench(reference, mass, yaw_inertia, drag)
    wrench[2] += yaw_inertia * alpha  # tau_z
    wrench[FORCE][:2] += mass * accel
    return wrench


def pid_gains(bandwidth, damping_ratio, integral_bandwidth=0.0):
    """(kp [s^-2], kd [s^-1], ki [s^-3]) of one axis by pole placement: the error e of a double
    integrator under e''' + kd e'' + kp e' + ki e = 0 (the PID on a unit mass, differentiated) has the
    characteristic polynomial (s^2 + 2 zeta omega s + omega^2)(s + omega_i), so

        kd = 2 zeta omega + omega_i,   kp = omega^2 + 2 zeta omega omega_i,   ki = omega^2 omega_i

    with ``bandwidth`` omega [rad/s], ``damping_ratio`` zeta and ``integral_bandwidth`` omega_i [rad/s]
    (0: the PD law kp = omega^2, kd = 2 zeta omega, ki = 0). Placing the integral's pole, instead of
    adding ki = omega_i kp to the PD gains, keeps the PD pair's damping: with omega_i = omega / 2 the
    latter has a slow pair of damping ratio 0.4, whose overshoot after a transient lasts tens of
    seconds."""
    w, zeta, wi = float(bandwidth), float(damping_ratio), float(integral_bandwidth)
    return w * w + 2 * zeta * w * wi, 2 * zeta * w + wi, w * w * wi


def integrate_error(integral, error, period, limits, bands, enabled=True, *, rate_error=None,
                    rate_bands=(np.inf, np.inf)):
    """One step of the bounded (anti-windup) integral of the pose error: z + period * error, where

    - nothing changes unless ``enabled`` (the pose is fresh and the coils were on: a stall without
      feedback or authority does not wind up);
    - the position part integrates only while |error_xy| <= bands[0] [m] and the yaw part only while
      |error_yaw| <= bands[1] [rad] (conditional integration: a large transient, e.g. after a blackout,
      is left to the PD terms), and, with ``rate_error`` (3) [m/s, m/s, rad/s] (reference minus
      estimate), only while |rate_error_xy| <= rate_bands[0] [m/s] and |rate_error_yaw| <=
      rate_bands[1] [rad/s] (the raft catching up with its reference, e.g. after a Resume, is a
      transient too: integrating its lag winds up an overshoot that decays only at the integral's pole);
    - the result is clipped to |z_xy| <= limits[0] [m s] (the Euclidean norm, so the bound does not
      depend on the axes) and |z_yaw| <= limits[1] [rad s].

    ``integral`` z (3) [x, y, yaw], ``error`` (3) [m, m, rad] (yaw wrapped), ``period`` [s]. Returns the
    new z (3)."""
    z = np.array(integral, dtype=float)
    e = np.asarray(error, dtype=float)
    if not enabled:
        return z
    r = np.zeros(INTEGRAL_SIZE) if rate_error is None else np.asarray(rate_error, dtype=float)
    if np.linalg.norm(e[INTEGRAL_POSITION]) <= bands[0] and np.linalg.norm(r[INTEGRAL_POSITION]) <= rate_bands[0]:
        z[INTEGRAL_POSITION] += period * e[INTEGRAL_POSITION]
        norm = np.linalg.norm(z[INTEGRAL_POSITION])
        if norm > limits[0]:
            z[INTEGRAL_POSITION] *= limits[0] / norm
    if abs(e[INTEGRAL_YAW]) <= bands[1] and abs(r[INTEGRAL_YAW]) <= rate_bands[1]:
        z[INTEGRAL_YAW] = np.clip(z[INTEGRAL_YAW] + period * e[INTEGRAL_YAW], -limits[1], limits[1])
    return z


def held_sample(sample, rate):
    """``sample`` (a trajectories.ReferenceSample) on a clock running at ``rate`` dtau/dt: the same pose,
    velocities times ``rate``, accelerations times ``rate`` squared (rate 0: at rest)."""
    if rate == 1.0:
        return sample
    return replace(sample, velocity=rate * sample.velocity, acceleration=rate**2 * sample.acceleration,
                   yaw_rate=rate * sample.yaw_rate, yaw_acceleration=rate**2 * sample.yaw_acceleration)


class WrenchController(LeafSystem):
    """Tracks ``trajectory`` (a trajectories.PlanarTrajectory, sampled at the context time).

    Input ports: ``estimated_state`` (6) [x, y, yaw, vx, vy, yaw_rate] (PoseSmoother), and
    ``object_parameters`` (2) [radius [m], conductivity [S/m]], the current belief (the radius sets the
    mass matrix of the raft carrying a sphere of ``density`` [kg/m^3]: physics.mass_model.MassModel, so
    every gain follows the believed mass); optional (unconnected: the pose is fresh and the coils on):
    ``staleness`` (1) [s] since the last valid pose, and ``allocation_info`` (4, signals.AllocationInfo)
    of the allocator's last step (coil -1: all coils off).
    Output ports (state, updated every ``period`` s; no direct feedthrough): ``desired_wrench`` (6)
    [tau; f] (``tracking_wrench``; divided by the wrench gains, below), ``reference`` (6)
    [x, y, yaw, vx, vy, yaw_rate] of the trajectory at
    the update, for logging, and ``integral`` (3) [m s, m s, rad s], the integrated pose error. A
    non-finite estimate or parameter gives a zero wrench.
    Optional input port ``reference_clock`` (signals.ReferenceClock [tau [s], rate]): the trajectory is
    sampled at tau, its velocity scaled by the rate and its acceleration by the rate squared (the
    operator's clock, systems.operator_panel: a held reference is at rest, so is its drag feed-forward);
    unconnected, tau is the context time and the rate 1. Optional input port ``stop`` (1; the operator's
    stop, systems.command_gate's convention: stopped when > 0.5 or not finite): the coils are held off
    downstream of the allocator, so the integral holds too.

    Gains per axis (``pid_gains``) from a natural frequency omega [rad/s], the damping ratio zeta and
    ``integral_bandwidth`` omega_i [rad/s] (0: no integral action, kp = omega^2, kd = 2 zeta omega), by
    pole placement: the error's closed loop has the PD pair (zeta, omega) and a real pole at -omega_i,
    0 <= omega_i <= min(position_bandwidth, yaw_bandwidth). The integral
    (``integrate_error``) integrates while the pose is no older than ``max_staleness`` s, the last
    allocation had a coil on, the error is within ``integral_band`` ([m], [rad]) and the rate error within
    ``integral_rate_band`` ([m/s], [rad/s]; default: no band); its contribution
    is bounded by ``integral_max_acceleration`` ([m/s^2], [rad/s^2]): |ki z| never exceeds them.
    ``drag`` (the four coefficients of scenario.DragConfig, or None): the believed water drag, fed
    forward at the reference velocity (``drag_feed_forward``).

    ``wrench_gain`` (control.wrench_gain.GainSettings, or None: off): the realised-to-model gains
    [g_tau, g_f] of the yaw torque and the planar force are estimated online (control.wrench_gain:
    from the estimated velocity, the believed mass matrix and drag, and the model wrench asked over each
    period, the mean of the last two: the allocator acts half a period after the controller; their
    feed-forward parts are the instrument that keeps the closed loop's noise out of the fit), and the
    controller asks the allocator's model for the tracking wrench divided by them, so that the coils
    realise the tracking wrench itself. A step feeds the estimate only while the pose is fresh, the coils
    on and, with ``allocation_weights`` (6, the allocator's), the last request met within
    allocation.MET_TOLERANCE. The gains measure the realised wrench against the model of the current
    belief: when the belief (``object_parameters``, e.g. the adaptive estimator's) moves by more than
    BELIEF_CHANGE (relative) from the one the estimate began with, the estimate starts over at 1, 1.
    Output port ``wrench_gains`` (2) [g_tau, g_f] (1, 1 when off).
    """

    def __init__(self, trajectory, period, density, position_bandwidth=0.15, yaw_bandwidth=0.3,
                 damping_ratio=1.0, *, drag=None, integral_bandwidth=0.0, integral_max_acceleration=(1e-4, 5e-3),
                 integral_band=(2e-3, 0.035), max_staleness=0.5, integral_rate_band=(np.inf, np.inf),
                 wrench_gain=None, allocation_weights=None):
        super().__init__()
        check_positives(period=period, density=density, position_bandwidth=position_bandwidth,
                        yaw_bandwidth=yaw_bandwidth, damping_ratio=damping_ratio, max_staleness=max_staleness)
        check_positive("integral_bandwidth", integral_bandwidth, allow_zero=True)
        if integral_bandwidth > min(position_bandwidth, yaw_bandwidth):
            raise ValueError(f"integral_bandwidth must be at most min(position_bandwidth, yaw_bandwidth) = "
                             f"{min(position_bandwidth, yaw_bandwidth):g} rad/s (the integral is the slow pole), "
                             f"got {integral_bandwidth!r}")
        limits = np.asarray(integral_max_acceleration, dtype=float)
        bands = np.asarray(integral_band, dtype=float)
        rate_bands = np.asarray(integral_rate_band, dtype=float)
        for name, value in (("integral_max_acceleration", limits), ("integral_band", bands)):
            if value.shape != (2,) or not np.all(np.isfinite(value)) or np.any(value < 0):
                raise ValueError(f"{name} must be 2 finite numbers >= 0 (position, yaw), got {value!r}")
        if drag is not None:
            drag = tuple(float(c) for c in drag)
            if len(drag) != 4 or not all(np.isfinite(c) and c >= 0 for c in drag):
                raise ValueError(f"drag must be 4 finite coefficients >= 0, got {drag!r}")
        self._trajectory = trajectory
        self._period = float(period)
        self._mass_model = MassModel.planar(density)
        self._drag = drag
        self._max_staleness = float(max_staleness)
        kp, kd, ki = pid_gains(position_bandwidth, damping_ratio, integral_bandwidth)
        kp_yaw, kd_yaw, ki_yaw = pid_gains(yaw_bandwidth, damping_ratio, integral_bandwidth)
        self._gains = dict(kp=kp, kd=kd, kp_yaw=kp_yaw, kd_yaw=kd_yaw, ki=ki, ki_yaw=ki_yaw)
        ki = np.array([self._gains["ki"], self._gains["ki_yaw"]])
        self._integral_limits = np.where(ki > 0, limits / np.where(ki > 0, ki, 1.0), 0.0)  # on z: |z| <= a / ki
        if rate_bands.shape != (2,) or np.any(np.isnan(rate_bands)) or np.any(rate_bands < 0):
            raise ValueError(f"integral_rate_band must be 2 numbers >= 0 (inf: no band) (velocity, yaw rate), "
                             f"got {rate_bands!r}")
        self._bands, self._rate_bands = bands, rate_bands
        self._gain_settings = wrench_gain
        self._allocation_weights = None if allocation_weights is None else np.asarray(allocation_weights, float)
        self._state = self.DeclareVectorInputPort("estimated_state", STATE_SIZE)
        self._parameters = self.DeclareVectorInputPort("object_parameters", PARAMETERS_SIZE)
        self._staleness = self.DeclareVectorInputPort("staleness", 1)
        self._info = self.DeclareVectorInputPort("allocation_info", INFO_SIZE)
        self._clock = self.DeclareVectorInputPort("reference_clock", ReferenceClock.size)  # optional
        self._stop = self.DeclareVectorInputPort("stop", 1)  # optional
        wrench = self.DeclareDiscreteState(WRENCH_SIZE)
        reference = self.DeclareDiscreteState(STATE_SIZE)
        integral = self.DeclareDiscreteState(INTEGRAL_SIZE)
        self.DeclareStateOutputPort("desired_wrench", wrench)
        self.DeclareStateOutputPort("reference", reference)
        self.DeclareStateOutputPort("integral", integral)
        self._wrench_index, self._reference_index, self._integral_index = wrench, reference, integral
        self._previous_index = self.DeclareDiscreteState(WRENCH_SIZE)  # the wrench asked before the last
        self._gain_index = self.DeclareDiscreteState(initial_gain_state())
        # The feed-forward parts of the last two requests (the gain estimate's instrument)
        self._feed_forward_index = self.DeclareDiscreteState(2 * WRENCH_SIZE)
        # The belief the gain estimate began with (NaN: none yet)
        self._belief_index = self.DeclareDiscreteState(np.full(PARAMETERS_SIZE, np.nan))
        self.DeclareVectorOutputPort("wrench_gains", GAIN_SIZE, self._calc_gains,
                                     {self.discrete_state_ticket(self._gain_index)})
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)

    @property
    def gains(self):
        return dict(self._gains)

    @property
    def integral_limits(self):
        """The bounds on the integral state (2): |z_xy| [m s] and |z_yaw| [rad s]."""
        return self._integral_limits.copy()

    def _fresh_and_on(self, context):
        """The pose is fresh, the allocator's last step drove a coil and the operator has not stopped the
        coils (unconnected ports: yes)."""
        if self._stop.HasValue(context):
            stop = self._stop.Eval(context)[0]
            if not np.isfinite(stop) or stop > 0.5:
                return False
        if self._staleness.HasValue(context):
            staleness = self._staleness.Eval(context)[0]
            if not (np.isfinite(staleness) and staleness <= self._max_staleness):
                return False
        if self._info.HasValue(context):
            coil = AllocationInfo(self._info.Eval(context)).coil
            if not (np.isfinite(coil) and coil >= 0):
                return False
        return True

    def _calc_gains(self, context, output):
        output.SetFromVector(gains_of(context.get_discrete_state(self._gain_index).value()))

    def _met(self, context, asked):
        """The allocator met the last request ``asked`` (6) within MET_TOLERANCE (no weights or no
        info: yes)."""
        if self._allocation_weights is None or not self._info.HasValue(context):
            return True
        size = float(np.sum(self._allocation_weights * asked**2))
        return size > 0 and AllocationInfo(self._info.Eval(context)).residual <= MET_TOLERANCE * size

    def _estimate_gains(self, context, state, mass, yaw_inertia, fresh_and_on, gain_state):
        """The wrench-gain estimator's new state after this update's measurement."""
        last = context.get_discrete_state(self._wrench_index).value()
        previous = context.get_discrete_state(self._previous_index).value()
        feed_forward = context.get_discrete_state(self._feed_forward_index).value().reshape(2, WRENCH_SIZE)
        V = np.zeros(WRENCH_SIZE)
        V[2], V[3:5] = state[YAW_RATE], state[PLANAR_LINEAR_VELOCITY]
        drag = np.zeros(WRENCH_SIZE) if self._drag is None else drag_wrench(V, *self._drag)
        planar = [2, 3, 4]  # tau_z, f_x, f_y
        return update_gains(gain_state, V[planar], 0.5 * (last + previous)[planar], drag[planar],
                            [yaw_inertia, mass, mass], self._period, self._gain_settings,
                            valid=fresh_and_on and self._met(context, last),
                            instrument=feed_forward.mean(axis=0)[planar])

    def _update(self, context, discrete_state):
        if self._clock.HasValue(context):
            clock = ReferenceClock(self._clock.Eval(context))
            sample = held_sample(self._trajectory.sample(clock.time), clock.rate)
        else:
            sample = self._trajectory.sample(context.get_time())
        state = self._state.Eval(context)
        parameters = self._parameters.Eval(context)
        radius = parameters[0]
        reference = np.array([*sample.position, sample.yaw, *sample.velocity, sample.yaw_rate])
        integral = context.get_discrete_state(self._integral_index).value()
        gain_state = context.get_discrete_state(self._gain_index).value()
        wrench, feed_forward = np.zeros(WRENCH_SIZE), np.zeros(WRENCH_SIZE)
        if np.all(np.isfinite(state)) and np.isfinite(radius) and radius > 0:
            error = np.array([*(sample.position - state[PLANAR_POSITION]), wrap_angle(sample.yaw - state[YAW])])
            rate_error = np.array([*(sample.velocity - state[PLANAR_LINEAR_VELOCITY]),
                                   sample.yaw_rate - state[YAW_RATE]])
            fresh_and_on = self._fresh_and_on(context)
            integral = integrate_error(integral, error, self._period, self._integral_limits, self._bands,
                                       enabled=self._gains["ki"] > 0 and fresh_and_on,
                                       rate_error=rate_error, rate_bands=self._rate_bands)
            (yaw_inertia, mass, _), _ = self._mass_model.diagonal(radius)
            wrench = tracking_wrench(sample, state, mass, yaw_inertia, **self._gains, integral=integral,
                                     drag=self._drag)
            if self._gain_settings is not None:
                belief = context.get_discrete_state(self._belief_index).value()
                if not np.all(np.abs(parameters - belief) <= BELIEF_CHANGE * np.abs(belief)):  # NaN: the first
                    gain_state, belief = initial_gain_state(), parameters.copy()
                discrete_state.get_mutable_vector(self._belief_index).set_value(belief)
                gain_state = self._estimate_gains(context, state, mass, yaw_inertia, fresh_and_on, gain_state)
                feed_forward = feed_forward_wrench(sample, mass, yaw_inertia, self._drag)
                scale = np.repeat(1.0 / gains_of(gain_state), 3)  # [g_tau] * 3 + [g_f] * 3
                wrench *= scale  # ask the model for what makes the coils realise the tracking wrench
                feed_forward *= scale
        discrete_state.get_mutable_vector(self._previous_index).set_value(
            context.get_discrete_state(self._wrench_index).value())
        last_feed_forward = context.get_discrete_state(self._feed_forward_index).value()[:WRENCH_SIZE]
        discrete_state.get_mutable_vector(self._feed_forward_index).set_value(
            np.concatenate([feed_forward, last_feed_forward]))
        discrete_state.get_mutable_vector(self._gain_index).set_value(gain_state)
        discrete_state.get_mutable_vector(self._wrench_index).set_value(wrench)
        discrete_state.get_mutable_vector(self._reference_index).set_value(reference)
        discrete_state.get_mutable_vector(self._integral_index).set_value(integral)
