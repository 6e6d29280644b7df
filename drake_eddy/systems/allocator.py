"""Allocator: the desired wrench to the coils' rotating-dipole commands (one coil, or several at distinct
frequencies), every control step."""

import time

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_eddy.control.allocation import (
    MET_TOLERANCE,
    MIN_SEPARATION_HZ,
    allocate,
    allocate_canonical,
    allocate_multi,
    may_allocate,
    scaled_to_authority,
)
from drake_eddy.physics.checks import check_positive
from drake_eddy.signals import (
    COMMAND_SIZE,
    HEALTH_SIZE,
    PARAMETERS_SIZE,
    STATE_SIZE,
    WRENCH_SIZE,
    AllocationInfo,
    PlanarState,
    allocation_off_info,
    coil_rows,
    healthy_coils,
)

METHODS = {"continuous": allocate, "canonical": allocate_canonical, "multi_coil": allocate_multi}


class Allocator(LeafSystem):
    """Solves the allocation problem (drake_eddy.control.allocation) every ``period`` s.

    Input ports: ``desired_wrench`` (6) [tau; f] (world, about the object centre), ``estimated_state``
    (6) [x, y, yaw, vx, vy, yaw_rate] (the object is at (x, y, ``object_z``)), ``object_parameters`` (2)
    [radius [m], conductivity [S/m]], ``staleness`` (1) [s] since the last valid pose, and ``coil_health``
    (3N, signals.CoilHealth per coil; optional: unconnected, every coil is healthy): an unhealthy coil
    is never used, and the problem is solved over the others.
    Output ports (state, no direct feedthrough): ``dipole_commands`` (5N) [M, w_x, w_y, w_z, f_hz] per
    coil, ``allocation_info`` (4, signals.AllocationInfo; with several coils on, ``coil`` is the
    strongest one).

    ``method``: "continuous" (the paper's allocator: one coil, control.allocation.allocate),
    "canonical" (the three-mode baseline, allocate_canonical) or "multi_coil" (several coils at once at
    frequencies within ``freq_bounds_hz`` (lo, hi) [Hz], at least ``min_separation_hz`` apart:
    allocate_multi); ``canonical``: the canonical model they use (physics.wrench_model.CanonicalModel;
    None: the sphere's). ``choose_frequency``: the one-coil allocator ("continuous") chooses the
    frequency within ``freq_bounds_hz`` too (otherwise it rotates at ``freq_hz``). ``switch_margin``
    (None: off): hysteresis in the coil choice of "continuous" and "multi_coil": the coil of the last
    step is kept while no other is better by more than this relative residual (allocate's
    ``preferred_coil``); the canonical baseline has none. ``scale_infeasible``: a request beyond the
    coils' authority is scaled down along its direction until it is met (allocation.scaled_to_authority),
    instead of the weighted least-squares compromise (continuous and multi_coil; the info's residual is
    still against the full request). With either, "multi_coil" drives one coil whenever one meets the
    request (within allocation.MET_TOLERANCE) and several only beyond. ``m_max_at``: the strength bound
    as a function of frequency (rig.allocator_m_max_at: the coils' voltage limit) for the allocators
    that choose the frequency (None: ``m_max`` at every frequency); the fixed-frequency ones use
    ``m_max``.
    Safety rule: a non-finite input, a non-positive radius or a pose older than ``max_staleness`` s
    switches all coils off (info coil = -1), as does every coil being unhealthy. ``offset`` [s] delays
    the update within the period (set it to half a period to let the controller's update come first).
    """

    def __init__(self, coil_positions, freq_hz, m_max, weights, object_z, period, method="continuous",
                 max_staleness=0.5, offset=0.0, canonical=None, *, freq_bounds_hz=None, choose_frequency=False,
                 min_separation_hz=MIN_SEPARATION_HZ, switch_margin=None, scale_infeasible=False, m_max_at=None):
        super().__init__()
        if method not in METHODS:
            raise ValueError(f"method must be one of {sorted(METHODS)}, got {method!r}")
        check_positive("max_staleness", max_staleness)
        check_positive("min_separation_hz", min_separation_hz)
        if freq_bounds_hz is not None:
            freq_bounds_hz = tuple(float(f) for f in np.asarray(freq_bounds_hz, dtype=float).reshape(-1))
            if len(freq_bounds_hz) != 2 or not (np.all(np.isfinite(freq_bounds_hz))
                                                and 0 < freq_bounds_hz[0] <= freq_bounds_hz[1]):
                raise ValueError(f"freq_bounds_hz must be (lo, hi) with 0 < lo <= hi, got {freq_bounds_hz!r}")
        if (method == "multi_coil" or choose_frequency) and freq_bounds_hz is None:
            raise ValueError("freq_bounds_hz: the multi_coil method and choose_frequency need a frequency band")
        if choose_frequency and method != "continuous":
            raise ValueError(f"choose_frequency: only the continuous (one-coil) method chooses its frequency "
                             f"(multi_coil always does), got method {method!r}")
        if switch_margin is not None:
            check_positive("switch_margin", switch_margin, allow_zero=True)
        self._method = method
        self._canonical = canonical
        self._freq_bounds_hz = freq_bounds_hz
        self._choose_frequency = bool(choose_frequency)
        self._min_separation_hz = float(min_separation_hz)
        self._switch_margin = None if switch_margin is None or method == "canonical" else float(switch_margin)
        self._scale_infeasible = bool(scale_infeasible) and method != "canonical"
        self._coils = np.asarray(coil_positions, dtype=float).reshape(-1, 3)
        self._freq_hz, self._m_max = float(freq_hz), float(m_max)
        self._m_max_at = m_max_at
        # The allocators that choose the frequency take the bound at f from m_max_at alone (it already holds
        # the rig's cap); their scalar m_max is its largest value over the band.
        self._band_m_max = self._m_max
        if m_max_at is not None and freq_bounds_hz is not None:
            self._band_m_max = float(np.max(m_max_at(np.linspace(*freq_bounds_hz, 31))))
            check_positive("m_max_at over freq_bounds_hz", self._band_m_max)
        self._weights = np.asarray(weights, dtype=float).reshape(6)
        self._object_z = float(object_z)
        self._max_staleness = float(max_staleness)
        n = len(self._coils)
        self._wrench = self.DeclareVectorInputPort("desired_wrench", WRENCH_SIZE)
        self._state = self.DeclareVectorInputPort("estimated_state", STATE_SIZE)
        self._parameters = self.DeclareVectorInputPort("object_parameters", PARAMETERS_SIZE)
        self._staleness = self.DeclareVectorInputPort("staleness", 1)
        self._health = self.DeclareVectorInputPort("coil_health", HEALTH_SIZE * n)
        self._commands_index = self.DeclareDiscreteState(COMMAND_SIZE * n)
        self._info_index = self.DeclareDiscreteState(allocation_off_info())
        self.DeclareStateOutputPort("dipole_commands", self._commands_index)
        self.DeclareStateOutputPort("allocation_info", self._info_index)
        self.DeclarePeriodicDiscreteUpdateEvent(period, offset, self._update)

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
            pose = PlanarState(state)
            coils = np.flatnonzero(usable)  # solve over the healthy coils, then map back
            result = self._allocate([pose.x, pose.y, self._object_z], w_des, coils, radius, conductivity,
                                    self._preferred(context, coils))
            info.solve_time = time.perf_counter() - start
            commands[coils] = coil_rows(result.command(len(coils)))  # each result carries its frequency
            info.coil = coils[result.coil] if result.dipole_strength > 0 else -1
            info.residual = float(np.sum(self._weights * (w_des - result.wrench) ** 2))  # against the full request
            info.iterations = result.iterations
        commands = commands.reshape(-1)
        discrete_state.get_mutable_vector(self._commands_index).set_value(commands)
        discrete_state.get_mutable_vector(self._info_index).set_value(info[:])

    def _preferred(self, context, coils):
        """The last step's coil as an index into the healthy ``coils`` (None: no hysteresis, or it was off
        or is unhealthy now)."""
        if self._switch_margin is None:
            return None
        last = AllocationInfo(context.get_discrete_state(self._info_index).value()).coil
        where = np.flatnonzero(coils == last)
        return int(where[0]) if len(where) else None

    def _allocate(self, p_W, w_des, coils, radius, conductivity, preferred):
        """The allocation for the healthy ``coils`` (indices), by ``method`` (scaled to the coils' authority
        when asked)."""
        def solve(w):
            return self._solve(p_W, w, coils, radius, conductivity, preferred)
        return scaled_to_authority(solve, w_des, self._weights)[0] if self._scale_infeasible else solve(w_des)

    def _solve(self, p_W, w_des, coils, radius, conductivity, preferred):
        positions = self._coils[coils]
        hysteresis = {} if self._switch_margin is None else dict(preferred_coil=preferred,
                                                                  switch_margin=self._switch_margin)
        if self._method == "multi_coil":
            # One coil whenever it meets the request as scaled_to_authority counts it, several otherwise.
            single = dict(single_tolerance=MET_TOLERANCE) if self._scale_infeasible or hysteresis else {}
            return allocate_multi(p_W, w_des, positions, radius, conductivity, self._freq_bounds_hz,
                                  self._band_m_max, self._weights, canonical=self._canonical,
                                  min_separation_hz=self._min_separation_hz, m_max_at=self._m_max_at,
                                  **hysteresis, **single)
        if self._method == "continuous":
            if self._choose_frequency:
                return allocate(p_W, w_des, positions, radius, conductivity, self._freq_hz, self._band_m_max,
                                self._weights, canonical=self._canonical, freq_bounds_hz=self._freq_bounds_hz,
                                m_max_at=self._m_max_at, **hysteresis)
            return allocate(p_W, w_des, positions, radius, conductivity, self._freq_hz, self._m_max, self._weights,
                            canonical=self._canonical, **hysteresis)
        return allocate_canonical(p_W, w_des, positions, radius, conductivity, self._freq_hz, self._m_max,
                                  self._weights, canonical=self._canonical)
