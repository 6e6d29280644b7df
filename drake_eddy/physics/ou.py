"""The Ornstein-Uhlenbeck process sampled exactly on a grid (pure numpy): the slow random motion of the
water (systems.water_disturbance, systems.raft_tilt).

dx = -x / tau dt + sigma sqrt(2 / tau) dW has the stationary standard deviation sigma and the
autocorrelation exp(-|lag| / tau). Sampled every h s it is exactly the autoregression
x[k+1] = a x[k] + sigma sqrt(1 - a^2) xi[k+1], a = exp(-h / tau), xi standard normal; started from
x[0] = sigma xi[0] it is stationary from the first sample.
"""

import numpy as np

from drake_eddy.physics.checks import check_positives


def ou_decay(period, time_constant):
    """a = exp(-``period`` / ``time_constant``) (both [s], > 0): the OU process's one-step factor."""
    period, time_constant = check_positives(period=period, time_constant=time_constant)
    return float(np.exp(-period / time_constant))


def ou_step(x, std, decay, draws):
    """x[k+1] = a x[k] + std sqrt(1 - a^2) xi (same shape as ``x``) for the ``decay`` a and standard
    normal ``draws`` xi; ``std`` (broadcasts with x) is the stationary standard deviation."""
    a = float(decay)
    if not 0.0 <= a < 1.0:
        raise ValueError(f"decay must be in [0, 1), got {decay!r}")
    return a * np.asarray(x, dtype=float) + np.asarray(std, dtype=float) * np.sqrt(1.0 - a * a) * np.asarray(draws)


def ou_start(std, draws):
    """x[0] = std xi: a draw from the stationary distribution (``std`` broadcasts with ``draws``)."""
    return np.asarray(std, dtype=float) * np.asarray(draws, dtype=float)
