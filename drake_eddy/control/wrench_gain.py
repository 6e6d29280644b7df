"""Online estimate of the gains between the wrench the coils realise and the one the controller's model
predicts (pure numpy).

The allocator realises a wrench through the controller's belief, the sphere model. For a body it does not
hold exactly (a cylinder, a cuboid, a sphere of another size) the realised planar wrench is, to first
order, the model's times a gain per group: g_tau for the yaw torque tau_z and g_f for the planar force
(f_x, f_y). The planar dynamics of the raft with the believed mass matrix diag(I_zz, m, m) and the
believed water drag D(V) then read, per component c of [tau_z, f_x, f_y],

    M_c dV_c/dt = g u_c + D_c(V) + d_c,

with u the model wrench the allocator was asked for and d_c an unknown constant (an unbelieved drag, a
current: what the integral action takes up). Both sides pass through the same first-order low-pass
filter of time constant ``filter_time`` (the acceleration as a difference of the smoothed velocity, so
nothing is differentiated twice), and g is the slope of the filtered y_c = M_c a_c - D_c against the
filtered u_c, with exponential forgetting over ``forgetting_time``, the constant d_c taken out per
component (covariances, not ratios: a disturbance does not bias them). The two force components share
their gain.

In a closed loop the request u feeds back the measured velocity, whose noise is also in y; least squares
of y on u is then biased (and a biased gain changes the loop that produces the next samples: on a Block U
it ran away to the bound). The slope is therefore the instrumental-variable estimate
g = cov(z, y) / cov(z, u), with the instrument z the request's feed-forward part (the believed mass times
the reference's acceleration plus the drag feed-forward: it moves u and owes nothing to the measurement
noise). Without an instrument it is least squares (z = u).

A gain is accepted only while the samples determine it: its standard error, from the fit's residual
and the effective number of independent samples (the forgetting window over twice the filter time),
must be at most ``max_std``; otherwise the last accepted value is kept (1 at the start: the model). On
the edges of a square the yaw torque asked is nearly zero and its gain is held from the last turn. The
gains stay within ``bounds``.
"""

import math
from dataclasses import dataclass

import numpy as np

GAIN_SIZE = 2
"""The gains [g_tau, g_f]: yaw torque and planar force."""

COMPONENTS = 3
"""The planar components [tau_z, f_x, f_y] (velocities [yaw_rate, v_x, v_y])."""

MIN_INDEPENDENT = 10.0
"""The fewest effectively independent samples (weight x period / (2 filter_time)) behind a standard error:
with fewer, a fit can look exact by chance."""

# The estimator's state: [steps since a reset, V_prev (3), a_f (3), u_f (3), D_f (3), z_f (3), sums (3 x 10),
# gains (2)]
_STEPS, _V, _A, _U, _D, _Z = 0, slice(1, 4), slice(4, 7), slice(7, 10), slice(10, 13), slice(13, 16)
_FILTERS = slice(4, 16)  # a_f, u_f, D_f, z_f
_SUMS_PER_COMPONENT = 10  # [1, z, u, y, z z, z u, z y, u u, u y, y y], weighted
_SUMS = slice(16, 16 + _SUMS_PER_COMPONENT * COMPONENTS)
_GAINS = slice(_SUMS.stop, _SUMS.stop + GAIN_SIZE)
STATE_SIZE = _GAINS.stop


@dataclass(frozen=True)
class GainSettings:
    """``filter_time`` [s] of the low-pass filter on both sides, ``forgetting_time`` [s] of the least
    squares, ``max_std`` the largest standard error of an accepted gain, ``bounds`` (lo, hi) on the gains
    (see the module docstring)."""
    filter_time: float = 5.0
    forgetting_time: float = 300.0
    max_std: float = 0.05
    bounds: tuple = (1.0 / 3.0, 3.0)

    def __post_init__(self):
        for name in ("filter_time", "forgetting_time", "max_std"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        bounds = np.asarray(self.bounds, dtype=float).reshape(-1)
        if bounds.shape != (2,):
            raise ValueError(f"bounds must be (lo, hi), got {self.bounds!r}")
        lo, hi = float(bounds[0]), float(bounds[1])
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo <= 1 <= hi):
            raise ValueError(f"bounds must be (lo, hi) with 0 < lo <= 1 <= hi, got {self.bounds!r}")
        object.__setattr__(self, "bounds", (lo, hi))


def initial_gain_state():
    """The estimator's state at the start: no samples, both gains 1 (the model as it is)."""
    state = np.zeros(STATE_SIZE)
    state[_GAINS] = 1.0
    return state


def gains_of(state):
    """The accepted gains [g_tau, g_f] (2) of an estimator ``state``."""
    return np.array(state[_GAINS])


_GROUP_MATRIX = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]])  # components -> the groups of g_tau and g_f
_FIRST, _SECOND = [1, 1, 1, 2, 2, 3], [1, 2, 3, 2, 3, 3]  # the sums' (z z, z u, z y, u u, u y, y y) factors
_LEFT = np.array([0, 1, 2, 3, 1, 1, 1, 2, 2, 3])  # a sample's row: products of [1, z, u, y] ...
_RIGHT = np.array([0, 0, 0, 0, 1, 2, 3, 2, 3, 3])  # ... [1, z, u, y, z z, z u, z y, u u, u y, y y]


def gain_fit(sums, filter_time, period):
    """(gain (2), standard error (2)) of the fit held in ``sums`` (3, 10) (see ``update_gains``): per
    group, the instrumental-variable slope cov(z, y) / cov(z, u) with a constant per component, and its
    standard error sqrt(var(r) var(z) / (n cov(z, u)^2)) (r = y - g u, n the effectively independent
    samples); NaN where the instrument did not move the request, and a NaN error with fewer than
    MIN_INDEPENDENT samples."""
    n = sums[:, 0]
    safe = np.where(n > 0, n, 1.0)[:, None]
    # n times the weighted (co)variances per component: zz, zu, zy, uu, uy, yy
    moments = np.where(n[:, None] > 0, sums[:, 4:] - sums[:, _FIRST] * sums[:, _SECOND] / safe, 0.0)
    var_z, cov_zu, cov_zy, var_u, cov_uy, var_y = (_GROUP_MATRIX @ moments).T
    weight = _GROUP_MATRIX @ n
    with np.errstate(invalid="ignore", divide="ignore"):
        ok = (weight > 0) & (var_z > 0) & (cov_zu != 0)
        gain = np.where(ok, cov_zy / np.where(ok, cov_zu, 1.0), np.nan)
        independent = weight * period / (2.0 * filter_time)  # filtered samples are correlated
        residual = np.maximum(var_y - 2 * gain * cov_uy + gain * gain * var_u, 0.0)
        std = np.sqrt(residual * var_z / np.where(ok, cov_zu, 1.0) ** 2 / np.maximum(independent - 2.0, 1.0))
    return gain, np.where(ok & (independent >= MIN_INDEPENDENT), std, np.nan)


def update_gains(state, velocity, model_wrench, drag, inertia, period, settings, valid=True, *, instrument=None):
    """One step of the estimator: the new state (STATE_SIZE,).

    ``velocity`` [yaw_rate, v_x, v_y] (3) [rad/s, m/s] measured now; ``model_wrench`` [tau_z, f_x, f_y]
    (3) [N m, N] the model wrench asked over the ``period`` [s] just ended; ``drag`` (3) the believed
    drag wrench at ``velocity`` (zero: none believed); ``inertia`` [I_zz, m, m] the believed mass matrix
    [kg m^2, kg]; ``settings`` a GainSettings; ``instrument`` (3) the feed-forward part of
    ``model_wrench`` (None: the request itself, least squares). ``valid`` false (a stale pose, the coils
    off, a request the allocator did not meet): the filters restart, and the sums and gains are kept."""
    s = np.array(state, dtype=float)
    u = np.asarray(model_wrench, dtype=float).reshape(COMPONENTS)
    z = u if instrument is None else instrument
    inputs = np.concatenate([np.asarray(velocity, dtype=float).reshape(COMPONENTS), u,
                             np.asarray(drag, dtype=float).reshape(COMPONENTS),
                             np.asarray(z, dtype=float).reshape(COMPONENTS)])  # [v, u, D, z]
    if not (valid and np.all(np.isfinite(inputs))):
        s[_STEPS] = 0.0
        return s
    steps = s[_STEPS]
    s[_STEPS] = steps + 1
    v = inputs[:COMPONENTS].copy()
    if steps == 0:  # the first velocity after a restart: nothing to difference yet
        s[_V] = v
        return s
    inputs[:COMPONENTS] = (v - s[_V]) / period  # [accel, u, D, z], laid out as the filters [a_f, u_f, D_f, z_f]
    s[_V] = v
    if steps == 1:  # the filters start at the first sample
        s[_FILTERS] = inputs
    else:
        s[_FILTERS] += (1.0 - math.exp(-period / settings.filter_time)) * (inputs - s[_FILTERS])
    if steps * period < 3.0 * settings.filter_time:  # the filters' start has not decayed yet
        return s
    basis = np.empty((4, COMPONENTS))  # [1, z, u, y] per component
    basis[0] = 1.0
    basis[1], basis[2] = s[_Z], s[_U]
    basis[3] = np.asarray(inertia, dtype=float) * s[_A] - s[_D]
    sums = math.exp(-period / settings.forgetting_time) * s[_SUMS].reshape(COMPONENTS, _SUMS_PER_COMPONENT)
    sums += (basis[_LEFT] * basis[_RIGHT]).T
    s[_SUMS] = sums.reshape(-1)
    gain, std = gain_fit(sums, settings.filter_time, period)
    accept = np.isfinite(gain) & (std <= settings.max_std)
    s[_GAINS] = np.where(accept, np.clip(gain, *settings.bounds), s[_GAINS])
    return s
