"""SpatialWrenchController: 6-DOF tracking of the free object as a desired wrench (PD on SE(3) errors
plus feed-forward through the believed mass and full inertia), and detumbling."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_eddy.control.spatial_tracking import (
    MODE_TRACK,
    SpatialGains,
    detumble_latch_start,
    detumble_reference,
    detumble_step,
    latch_mode,
    latch_pose,
    spatial_tracking_wrench,
)
from drake_eddy.control.spatial_trajectories import Detumble
from drake_eddy.physics.checks import check_positive, check_positives
from drake_eddy.physics.mass_model import believed_rigid_body
from drake_eddy.signals import (
    CONTROLLER_MODE_SIZE,
    FREE_QUATERNION,
    FREE_STATE_SIZE,
    PARAMETERS_SIZE,
    WRENCH_SIZE,
    FreeState,
    free_state_parts,
    make_free_state,
)


class SpatialWrenchController(LeafSystem):
    """Tracks ``trajectory`` (a control.spatial_trajectories.PoseTrajectory, sampled at the context time)
    or detumbles (a spatial_trajectories.Detumble) the free object.

    Input ports: ``estimated_state`` (13, signals.FreeState; FreePoseSmoother), ``object_parameters``
    (2) [radius [m], conductivity [S/m]], the current belief (the radius sets the believed mass and
    inertia: physics.mass_model.believed_rigid_body with ``density`` [kg/m^3] and ``unit_inertia``), and
    ``staleness`` (1) [s] since the last fused frame (optional; unconnected: always fresh).
    Output ports (state, updated every ``period`` s; no direct feedthrough): ``desired_wrench`` (6)
    [tau; f] (control.spatial_tracking.spatial_tracking_wrench), ``reference`` (13, FreeState layout
    [p, q, w, v]) at the update, for logging, and ``controller_mode`` (1): MODE_TRACK (0), MODE_DESPIN
    (1) or MODE_HOLD (2) (control.spatial_tracking).

    Detumble: on the first fresh estimate (staleness <= ``max_staleness`` [s]) the controller starts
    despinning (rate feedback only, the position held at ``trajectory.position`` or the estimate's);
    once the estimated |w| stayed below ``detumble_rate`` [rad/s] for ``detumble_dwell`` [s] it holds the
    attitude then estimated, for good (control.spatial_tracking.detumble_step). A stale or non-finite
    estimate, or a non-positive radius, gives a zero wrench and leaves the latch as it was.

    Gains from natural frequencies [rad/s] (``position_bandwidth``, ``attitude_bandwidth``) and
    ``damping_ratio``: SpatialGains.of_bandwidths.
    """

    def __init__(self, trajectory, period, density, position_bandwidth=0.15, attitude_bandwidth=0.3,
                 damping_ratio=1.0, unit_inertia=None, detumble_rate=np.radians(0.2), detumble_dwell=2.0,
                 max_staleness=0.5):
        super().__init__()
        check_positives(period=period, density=density, position_bandwidth=position_bandwidth,
                        attitude_bandwidth=attitude_bandwidth, damping_ratio=damping_ratio,
                        detumble_rate=detumble_rate, max_staleness=max_staleness)
        check_positive("detumble_dwell", detumble_dwell, allow_zero=True)
        if unit_inertia is not None:
            G = np.asarray(unit_inertia, dtype=float)
            if G.shape != (3, 3) or not np.all(np.isfinite(G)) or not np.allclose(G, G.T) or \
                    np.linalg.eigvalsh(G)[0] <= 0:
                raise ValueError(f"unit_inertia must be a symmetric positive definite 3x3, got {unit_inertia!r}")
        self._trajectory = trajectory
        self._detumble = isinstance(trajectory, Detumble)
        self._density, self._unit_inertia = float(density), unit_inertia
        self._gains = SpatialGains.of_bandwidths(position_bandwidth, attitude_bandwidth, damping_ratio)
        self._detumble_rate, self._detumble_dwell = float(detumble_rate), float(detumble_dwell)
        self._max_staleness = float(max_staleness)
        self._state = self.DeclareVectorInputPort("estimated_state", FREE_STATE_SIZE)
        self._parameters = self.DeclareVectorInputPort("object_parameters", PARAMETERS_SIZE)
        self._staleness = self.DeclareVectorInputPort("staleness", 1)
        initial_reference = FreeState.Zero()
        initial_reference.qw = 1.0
        self._wrench_index = self.DeclareDiscreteState(WRENCH_SIZE)
        self._reference_index = self.DeclareDiscreteState(initial_reference[:])
        self._mode_index = self.DeclareDiscreteState(np.full(CONTROLLER_MODE_SIZE, float(MODE_TRACK)))
        self._latch_index = self.DeclareDiscreteState(detumble_latch_start())
        self.DeclareStateOutputPort("desired_wrench", self._wrench_index)
        self.DeclareStateOutputPort("reference", self._reference_index)
        self.DeclareStateOutputPort("controller_mode", self._mode_index)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)

    @property
    def gains(self):
        """The SpatialGains in use."""
        return self._gains

    def latch(self, context):
        """The detumble latch (control.spatial_tracking.LATCH_SIZE,) in ``context`` (a copy)."""
        return context.get_discrete_state(self._latch_index).get_value().copy()

    def _update(self, context, discrete_state):
        t = context.get_time()
        state = self._state.Eval(context)
        radius, _ = self._parameters.Eval(context)
        staleness = self._staleness.Eval(context)[0] if self._staleness.HasValue(context) else 0.0
        fresh = (np.all(np.isfinite(state)) and np.linalg.norm(state[FREE_QUATERNION]) > 0 and np.isfinite(radius)
                 and radius > 0 and staleness <= self._max_staleness)
        latch = self.latch(context)
        wrench = np.zeros(WRENCH_SIZE)
        reference = None
        p, R, w, v = free_state_parts(state) if fresh else (None, None, None, None)
        if self._detumble:
            if fresh:
                latch = detumble_step(latch, p, R, w, t, self._trajectory.position, self._detumble_rate,
                                      self._detumble_dwell)
            if latch_mode(latch) != MODE_TRACK:
                reference = detumble_reference(latch, R if fresh else latch_pose(latch)[1])
        else:
            reference = self._trajectory.sample(t)
        if fresh and reference is not None:
            mass, inertia = believed_rigid_body(radius, self._density, self._unit_inertia)
            wrench = spatial_tracking_wrench(reference, p, R, w, v, mass, inertia, self._gains)
        discrete_state.get_mutable_vector(self._wrench_index).set_value(wrench)
        if reference is not None:
            discrete_state.get_mutable_vector(self._reference_index).set_value(make_free_state(
                reference.position, reference.quaternion, reference.angular_velocity, reference.velocity))
        discrete_state.get_mutable_vector(self._mode_index).set_value([float(latch_mode(latch))])
        discrete_state.get_mutable_vector(self._latch_index).set_value(latch)

