"""SpatialAllocator: the 6-DOF desired wrench to the coils' rotating-dipole commands, every control step
(the free object of the microgravity variant; all six wrench rows, coils anywhere around it)."""

import time

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_eddy.control.allocation import MIN_SEPARATION_HZ, allocate, allocate_multi, may_allocate
from drake_eddy.physics.checks import check_positive, check_positives
from drake_eddy.signals import (
    COMMAND_SIZE,
    FREE_POSITION,
    FREE_STATE_SIZE,
    HEALTH_SIZE,
    PARAMETERS_SIZE,
    WRENCH_SIZE,
    AllocationInfo,
    allocation_off_info,
    coil_rows,
    healthy_coils,
)

METHODS = ("multi_coil", "continuous")


class SpatialAllocator(LeafSystem):
    """Solves the allocation problem (drake_eddy.control.allocation) for the free object every ``period`` s.

    Input ports: ``desired_wrench`` (6) [tau; f] (world, about the object centre), ``estimated_state``
    (13, signals.FreeState: the object centre p_W is its position), ``object_parameters`` (2) [radius [m],
    conductivity [S/m]], ``staleness`` (1) [s] since the last valid pose, and ``coil_health`` (3N,
    signals.CoilHealth per coil; optional: unconnected, every coil is healthy): an unhealthy coil is
    never used.
    Output ports (state, no direct feedthrough): ``dipole_commands`` (5N) [M, w_x, w_y, w_z, f_hz] per
    coil, ``allocation_info`` (4, signals.AllocationInfo; ``coil`` the strongest coil on, -1: all off).

    ``method``: "multi_coil" (several coils at once, each at its own frequency within ``freq_bounds_hz``
    [Hz] and at least ``min_separation_hz`` [Hz] apart: ``allocate_multi``; with coils around the object
    any wrench within reach is met exactly) or "continuous" (the paper's one coil at a time at
    ``freq_hz``: ``allocate``). ``weights`` (6): the diagonal of Q over [tau; f] (every row may count).
    ``canonical``: the canonical model (physics.wrench_model.CanonicalModel; None: the sphere's).
    Safety rule (as the planar Allocator's): a non-finite input, a non-positive radius, a pose older
    than ``max_staleness`` s or every coil unhealthy switches all coils off. ``offset`` [s] delays the
    update within the period (half a period lets the controller's update come first).
    """

    def __init__(self, coil_positions, m_max, weights, period, method="multi_coil", freq_hz=10.0,
                 freq_bounds_hz=(8.5, 11.5), min_separation_hz=MIN_SEPARATION_HZ, max_staleness=0.5, offset=0.0,
                 canonical=None):
        super().__init__()
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        check_positives(m_max=m_max, period=period, freq_hz=freq_hz, min_separation_hz=min_separation_hz,
                        max_staleness=max_staleness)
        check_positive("offset", offset, allow_zero=True)
        band = np.asarray(freq_bounds_hz, dtype=float).reshape(-1)
        if band.shape != (2,) or not (np.all(np.isfinite(band)) and 0 <= band[0] <= band[1]):
            raise ValueError(f"freq_bounds_hz must be (lo, hi) with 0 <= lo <= hi, got {freq_bounds_hz!r}")
        weights = np.asarray(weights, dtype=float).reshape(-1)
        if weights.shape != (WRENCH_SIZE,) or not np.all(np.isfinite(weights)) or np.any(weights < 0):
            raise ValueError(f"weights must be 6 finite numbers >= 0, got {weights!r}")
        self._coils = np.asarray(coil_positions, dtype=float).reshape(-1, 3)
        self._method, self._canonical = method, canonical
        self._m_max, self._freq_hz, self._band = float(m_max), float(freq_hz), (float(band[0]), float(band[1]))
        self._separation = float(min_separation_hz)
        self._weights = weights
        self._max_staleness = float(max_staleness)
        n = len(self._coils)
        self._wrench = self.DeclareVectorInputPort("desired_wrench", WRENCH_SIZE)
        self._state = self.DeclareVectorInputPort("estimated_state", FREE_STATE_SIZE)
        self._parameters = self.DeclareVectorInputPort("object_parameters", PARAMETERS_SIZE)
        self._staleness = self.DeclareVectorInputPort("staleness", 1)
        self._health = self.DeclareVectorInputPort("coil_health", HEALTH_SIZE * n)
        self._commands_index = self.DeclareDiscreteState(COMMAND_SIZE * n)
        self._info_index = self.DeclareDiscreteState(allocation_off_info())
        self.DeclareStateOutputPort("dipole_commands", self._commands_index)
        self.DeclareStateOutputPort("allocation_info", self._info_index)
        self.DeclarePeriodicDiscreteUpdateEvent(period, offset, self._update)

    def solve(self, p_W, w_des, radius, conductivity, coils):
        """The allocation (Allocation or MultiAllocation) of ``w_des`` for the object at ``p_W`` [m] over the
        coil positions ``coils`` (K, 3)."""
        if self._method == "multi_coil":
            return allocate_multi(p_W, w_des, coils, radius, conductivity, self._band, self._m_max, self._weights,
                                  canonical=self._canonical, min_separation_hz=self._separation)
        return allocate(p_W, w_des, coils, radius, conductivity, self._freq_hz, self._m_max, self._weights,
                        canonical=self._canonical)

    def _update(self, context, discrete_state):
        w_des = self._wrench.Eval(context)
        state = self._state.Eval(context)
        radius, conductivity = self._parameters.Eval(context)
        staleness = self._staleness.Eval(context)[0]
        usable = (healthy_coils(self._health.Eval(context)) if self._health.HasValue(context)
                  else np.ones(len(self._coils), dtype=bool))
        commands = np.zeros((len(self._coils), COMMAND_SIZE))
        info = AllocationInfo(allocation_off_info())
        if may_allocate(w_des, state, radius, conductivity, staleness, self._max_staleness, usable):
            start = time.perf_counter()
            coils = np.flatnonzero(usable)  # solve over the healthy coils, then map back
            result = self.solve(state[FREE_POSITION], w_des, radius, conductivity, self._coils[coils])
            info.solve_time = time.perf_counter() - start
            commands[coils] = coil_rows(result.command(len(coils)))  # each row carries its frequency
            info.coil = coils[result.coil] if result.dipole_strength > 0 else -1
            info.residual, info.iterations = result.residual, result.iterations
        discrete_state.get_mutable_vector(self._commands_index).set_value(commands.reshape(-1))
        discrete_state.get_mutable_vector(self._info_index).set_value(info[:])
