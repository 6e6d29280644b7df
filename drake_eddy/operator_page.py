"""The operator's page: the buttons and the live status of a run, on its Meshcat page.

``AddOperatorPage(builder, meshcat, scenario, station, stack)`` (closed loop: ``run``, ``rig``, the
in-process emulated run) adds an OperatorPanel (Stop coils, Resume, Pause reference) wired to the
control stack's operator inputs and an OperatorStatus (gauges and scene cues) fed by the station and
the stack. ``AddEmulatorPage(builder, meshcat, scenario, emulator)`` (``emulate``, which runs no control
stack) adds Stop coils and Resume acting on the emulated rig's coils, as an amplifier's inhibit would,
and the simulated coils' status. Both return an OperatorPage; its ``operator`` port is what the run logs
record of the presses.
"""

from dataclasses import dataclass

import numpy as np

from drake_eddy.control.trajectories import make_trajectory
from drake_eddy.control_stack import OPERATOR_REFERENCE_CLOCK, OPERATOR_STOP
from drake_eddy.rig import coil_positions
from drake_eddy.stations import contract
from drake_eddy.systems.operator_panel import OperatorPanel
from drake_eddy.systems.operator_status import OperatorStatus

PANEL_PERIOD_S = 0.05
"""How often the buttons are read [s] (a Stop reaches the commands within this, and the hardware
station publishes them within one coil period more)."""
STATUS_PERIOD_S = 0.25
"""How often the status is drawn [s] (4 Hz)."""
PLANNED_PATH_POINTS = 2000
"""Points of the planned path drawn on the page."""


@dataclass
class OperatorPage:
    """What AddOperatorPage or AddEmulatorPage added: the ``panel`` (OperatorPanel) and the ``status``
    (OperatorStatus); ``operator`` is the panel's OperatorState output port."""
    panel: object
    status: object

    @property
    def operator(self):
        return self.panel.GetOutputPort("operator")


def planned_path(trajectory, z=0.0, points=PLANNED_PATH_POINTS):
    """(K, 3) [m]: ``trajectory``'s positions at ``points`` times over its duration, at height ``z``."""
    samples = trajectory.sample_many(np.linspace(0.0, trajectory.duration, points))
    return np.column_stack([samples.position, np.full(points, z)])


def AddOperatorPage(builder, meshcat, scenario, station, stack):
    """Adds the operator's page of a closed-loop run to ``builder`` (see the module docstring): the
    panel's ``stop`` and ``reference_clock`` to the stack's operator inputs; the status reads the
    station's realised dipoles, coil health and (rig) driver report, and the stack's estimate,
    staleness, reference and object parameters. Returns an OperatorPage.

    On the free variant (the 6-DOF stack, whose controller keeps its own clock) the page has Stop coils
    and Resume (the stack's ``operator.stop``) and the coils' status, without Pause and the planar
    tracking cues (SpatialOverlay draws the reference pose there)."""
    if scenario.raft.variant == "free":
        panel = builder.AddNamedSystem("operator_panel", OperatorPanel(meshcat, PANEL_PERIOD_S, pause=False))
        builder.Connect(panel.GetOutputPort("stop"), stack.GetInputPort(OPERATOR_STOP))
        status = builder.AddNamedSystem("operator_status", OperatorStatus(
            meshcat, coil_positions(scenario.rig), scenario.rig.m_max, tracking=False, operator=True,
            publish_period=STATUS_PERIOD_S))
        builder.Connect(station.GetOutputPort(contract.DIPOLES), status.GetInputPort("dipoles"))
        builder.Connect(station.GetOutputPort(contract.COIL_HEALTH), status.GetInputPort("health"))
        builder.Connect(panel.GetOutputPort("operator"), status.GetInputPort("operator"))
        return OperatorPage(panel, status)
    trajectory = make_trajectory(scenario.trajectory)
    panel = builder.AddNamedSystem("operator_panel", OperatorPanel(meshcat, PANEL_PERIOD_S, trajectory))
    builder.Connect(stack.GetOutputPort("estimated_state"), panel.GetInputPort("estimated_state"))
    builder.Connect(panel.GetOutputPort("stop"), stack.GetInputPort(OPERATOR_STOP))
    builder.Connect(panel.GetOutputPort("reference_clock"), stack.GetInputPort(OPERATOR_REFERENCE_CLOCK))
    driver = station.HasOutputPort("rig.driver_report")
    status = builder.AddNamedSystem("operator_status", OperatorStatus(
        meshcat, coil_positions(scenario.rig), scenario.rig.m_max, tracking=True, operator=True, driver=driver,
        reference_path=planned_path(trajectory), max_staleness=scenario.controller.max_staleness,
        publish_period=STATUS_PERIOD_S))
    builder.Connect(station.GetOutputPort(contract.DIPOLES), status.GetInputPort("dipoles"))
    builder.Connect(station.GetOutputPort(contract.COIL_HEALTH), status.GetInputPort("health"))
    if driver:
        builder.Connect(station.GetOutputPort("rig.driver_report"), status.GetInputPort("driver_report"))
    for name in ("estimated_state", "staleness", "reference", "object_parameters"):
        builder.Connect(stack.GetOutputPort(name), status.GetInputPort(name))
    builder.Connect(panel.GetOutputPort("operator"), status.GetInputPort("operator"))
    return OperatorPage(panel, status)


def AddEmulatorPage(builder, meshcat, scenario, emulator):
    """Adds the emulated rig's page to ``builder``: Stop coils and Resume (no Pause: the reference is in
    the rig process) gating the emulated coils (``emulator``'s ``operator.stop`` input), and the
    simulated coils' strength, health and temperature. Returns an OperatorPage."""
    panel = builder.AddNamedSystem("operator_panel", OperatorPanel(meshcat, PANEL_PERIOD_S, pause=False))
    builder.Connect(panel.GetOutputPort("stop"), emulator.GetInputPort(OPERATOR_STOP))
    status = builder.AddNamedSystem("operator_status", OperatorStatus(
        meshcat, coil_positions(scenario.rig), scenario.rig.m_max, tracking=False, operator=True,
        publish_period=STATUS_PERIOD_S))
    builder.Connect(emulator.GetOutputPort("truth.dipoles"), status.GetInputPort("dipoles"))
    builder.Connect(emulator.GetOutputPort("truth.health"), status.GetInputPort("health"))
    builder.Connect(panel.GetOutputPort("operator"), status.GetInputPort("operator"))
    return OperatorPage(panel, status)
