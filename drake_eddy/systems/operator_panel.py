"""OperatorPanel: the operator's Stop coils, Resume and Pause buttons on the Meshcat page."""

import logging

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

from drake_eddy.control.retiming import RESUME_WINDOW_S, YAW_LENGTH_M, nearest_reference_time, reference_clock
from drake_eddy.physics.checks import check_positive
from drake_eddy.signals import (
    OPERATOR_PRESS,
    PLANAR_POSE,
    STATE_SIZE,
    OperatorClock,
    OperatorState,
    ReferenceClock,
    namedview,
)

STOP_BUTTON, RESUME_BUTTON, PAUSE_BUTTON = "Stop coils", "Resume", "Pause reference"
"""The buttons' labels on the page (Meshcat's controls panel)."""
KEYS = {STOP_BUTTON: "KeyS", RESUME_BUTTON: "KeyR", PAUSE_BUTTON: "KeyP"}
"""Keyboard shortcuts (JavaScript key codes) that press them while the page has the focus."""

_Panel = namedview("_Panel", ["stopped", "paused", "tau_hold", "offset", "stop_seen", "resume_seen", "pause_seen",
                              "last_press_time", "last_press"])
"""The panel's discrete state: the flags, the held reference time tau_hold [s] (while stopped or paused),
the clock offset t - tau [s] (while running), the click counts taken so far and the last press."""

log = logging.getLogger("drake_eddy.operator")


class OperatorPanel(LeafSystem):
    """The operator's buttons, read from ``meshcat`` (a pydrake Meshcat) every ``period`` s.

    Buttons (added at construction; a button that exists already has its count reset): ``Stop coils``
    (key S), ``Resume`` (key R) and, with ``pause``, ``Pause reference`` (key P).

    - Stop coils: output ``stop`` becomes 1 (a CommandGate then holds every coil command at zero) and
      the reference clock is held where it was.
    - Pause reference: the reference clock is held (the coils stay under control, holding the object
      at the held reference).
    - Resume: ``stop`` 0, the clock runs again from the *reference time nearest the object*: with a
      ``trajectory`` (control.trajectories.PlanarTrajectory) and a finite ``estimated_state``, the time
      within ``resume_window`` [s] of the held one whose pose is nearest the estimate
      (control.retiming.nearest_reference_time, yaw weighed by ``yaw_length`` [m]); otherwise the held
      time (the clock shifted by the time stopped). Not the clock that ran on meanwhile: the
      reference would have left without the object.

    Presses taken in one poll are applied Resume, then Pause, then Stop (so Stop wins). Each press is
    logged (logger "drake_eddy.operator") and counted in the outputs.

    Input port: ``estimated_state`` (6) [x, y, yaw, vx, vy, yaw_rate] (optional; read at a Resume).
    Output ports (from the state and the time; no direct feedthrough):
    - ``stop`` (1): 1 while the coils are stopped, else 0;
    - ``reference_clock`` (signals.ReferenceClock): the trajectory's clock [tau [s], rate]: tau =
      t - offset at rate 1 while running, the held time at rate 0 while stopped or paused (a held
      reference is at rest); tau = t exactly until the first press;
    - ``operator`` (signals.OperatorState): flags, tau, the presses so far and the last one;
    - ``clock`` (signals.OperatorClock): flags, held time and clock offset, from which ``stop`` and
      ``reference_clock`` follow at any time (control.retiming.reference_clock); it changes only at a
      press, so a run log records it on change and a replay feeds it back
      (systems.operator_replay_source.OperatorReplaySource).

    State: a discrete vector (the flags, the held time, the offset, the click counts taken and the
    last press); Meshcat is the system's external resource.
    """

    def __init__(self, meshcat, period=0.05, trajectory=None, pause=True, resume_window=RESUME_WINDOW_S,
                 yaw_length=YAW_LENGTH_M):
        super().__init__()
        if meshcat is None:
            raise ValueError("meshcat must be a pydrake.geometry.Meshcat, got None")
        check_positive("period", period)
        self._window = check_positive("resume_window", resume_window, allow_zero=True)
        self._yaw_length = check_positive("yaw_length", yaw_length, allow_zero=True)
        self._meshcat, self._trajectory = meshcat, trajectory
        self._buttons = {"resume": RESUME_BUTTON, "stop": STOP_BUTTON}
        if pause:
            self._buttons["pause"] = PAUSE_BUTTON
        for name in (STOP_BUTTON, RESUME_BUTTON, PAUSE_BUTTON):
            if name in self._buttons.values():
                meshcat.AddButton(name, KEYS[name])
        initial = _Panel.Zero()
        initial.last_press_time = np.nan
        self._state_index = self.DeclareDiscreteState(initial[:])
        self._estimate = self.DeclareVectorInputPort("estimated_state", STATE_SIZE)
        ticket = {self.xd_ticket()}
        self.DeclareVectorOutputPort("stop", 1, self._calc_stop, prerequisites_of_calc=ticket)
        ticket = {self.time_ticket(), self.xd_ticket()}
        self.DeclareVectorOutputPort("reference_clock", ReferenceClock.size, self._calc_reference_clock,
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("operator", OperatorState.size, self._calc_operator, prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("clock", OperatorClock.size, self._calc_clock,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._poll)

    def buttons(self):
        """The labels of this panel's buttons."""
        return list(self._buttons.values())

    # --- the clock -------------------------------------------------------------------------------

    @staticmethod
    def _clock(panel):
        clock = OperatorClock.Zero()
        clock.stopped, clock.paused, clock.held_time, clock.clock_offset = (panel.stopped, panel.paused,
                                                                            panel.tau_hold, panel.offset)
        return clock

    @staticmethod
    def _tau(panel, t):
        return reference_clock(OperatorPanel._clock(panel)[:], t).time

    def _panel(self, context):
        return _Panel(context.get_discrete_state(self._state_index).get_value())

    # --- events ----------------------------------------------------------------------------------

    def _poll(self, context, discrete_state):
        t = context.get_time()
        panel = _Panel(np.array(context.get_discrete_state(self._state_index).get_value()))
        seen = {"stop": panel.stop_seen, "resume": panel.resume_seen, "pause": panel.pause_seen}
        clicks = {kind: float(self._meshcat.GetButtonClicks(name)) for kind, name in self._buttons.items()}
        # A count below the one taken: the button was added again elsewhere (its count reset).
        new = {kind: clicks[kind] > seen[kind] for kind in clicks}
        for kind in ("resume", "pause", "stop"):  # Stop last: it wins over a Resume in the same poll
            if new.get(kind):
                self._press(kind, panel, t, context)
        panel.stop_seen, panel.resume_seen = clicks["stop"], clicks["resume"]
        panel.pause_seen = clicks.get("pause", 0.0)
        discrete_state.get_mutable_vector(self._state_index).set_value(panel[:])
        return EventStatus.Succeeded()

    def _press(self, kind, panel, t, context):
        tau = self._tau(panel, t)
        frozen = bool(panel.stopped or panel.paused)
        if kind == "stop":
            panel.tau_hold, panel.stopped = tau, 1.0
            log.warning("operator: Stop coils at t = %.3f s: every coil commanded off, reference held at %.3f s",
                        t, tau)
        elif kind == "pause":
            panel.tau_hold, panel.paused = tau, 1.0
            log.warning("operator: Pause reference at t = %.3f s: reference held at %.3f s", t, tau)
        elif frozen:
            resumed = self._resume_time(panel.tau_hold, context)
            panel.offset, panel.stopped, panel.paused = t - resumed, 0.0, 0.0
            log.warning("operator: Resume at t = %.3f s: the reference continues from %.3f s (held at %.3f s)",
                        t, resumed, panel.tau_hold)
        else:
            log.warning("operator: Resume at t = %.3f s: already running", t)
        panel.last_press_time, panel.last_press = t, OPERATOR_PRESS[kind]

    def _resume_time(self, tau_hold, context):
        if self._trajectory is None or not self._estimate.HasValue(context):
            return tau_hold
        pose = self._estimate.Eval(context)[PLANAR_POSE]
        return nearest_reference_time(self._trajectory, pose, tau_hold, self._window, self._yaw_length)

    # --- outputs ---------------------------------------------------------------------------------

    def _calc_stop(self, context, output):
        output.SetAtIndex(0, float(self._panel(context).stopped > 0.5))

    def _calc_reference_clock(self, context, output):
        output.SetFromVector(reference_clock(self._clock(self._panel(context))[:], context.get_time())[:])

    def _calc_clock(self, context, output):
        output.SetFromVector(self._clock(self._panel(context))[:])

    def _calc_operator(self, context, output):
        panel = self._panel(context)
        state = OperatorState.Zero()
        state.stopped, state.paused = panel.stopped, panel.paused
        state.reference_time = self._tau(panel, context.get_time())
        state.clock_offset = panel.offset
        state.stop_presses, state.resume_presses, state.pause_presses = (panel.stop_seen, panel.resume_seen,
                                                                        panel.pause_seen)
        state.last_press_time, state.last_press = panel.last_press_time, panel.last_press
        output.SetFromVector(state[:])
