"""CoilOverlay: Meshcat arrows for the Omnimagnets' rotating dipoles and the object's traced path."""

import numpy as np
from pydrake.common.cpp_param import List
from pydrake.common.value import AbstractValue, Value
from pydrake.geometry import Cylinder, MeshcatCone, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import EventStatus, LeafSystem

from drake_eddy.physics.checks import check_positive, check_positives
from drake_eddy.signals import AXIS, COMMAND_SIZE, STRENGTH, coil_rows

ACTIVE_RGBA = Rgba(1.0, 0.5, 0.0, 1.0)
"""Colour of an active coil's arrow (bright orange)."""
OFF_RGBA = Rgba(0.5, 0.5, 0.5, 1.0)
"""Colour of the marker shown at a coil that is off (grey)."""
PATH_RGBA = Rgba(0.0, 0.6, 1.0, 1.0)
"""Colour of the object's traced path."""
PATH_LINE_WIDTH = 2.0
"""Width of the traced path [px] (WebGL may render 1 px regardless)."""
PATH_MIN_STEP = 5e-4
"""A new path point is kept only if it is more than this far [m] from the last kept one."""
_MIN_SCALE = 1e-6  # the arrow's z-scale when off (hidden anyway; a zero scale is a singular matrix)
OMNIMAGNET_CLEARANCE_M = 0.035 * np.sqrt(3.0) + 1e-3
"""Default distance [m] from a coil's centre at which its arrow and off marker start: just outside the
sphere around the Omnimagnet's 70 mm cube (models/omnimagnet.sdf; half-diagonal 60.6 mm), so that
neither is hidden inside the cube whatever the axis."""


class CoilOverlay(LeafSystem):
    """Draws the coils' dipole axes and the object's path in Meshcat; no outputs.

    Input ports:
    - ``dipoles`` (5N): per coil [M [A m^2], w_x, w_y, w_z (rotation axis, world), f [Hz]], e.g.
      CoilArray's output. A row is active when it is finite, M > 0 and the axis is non-zero (the axis
      is normalised here); otherwise the coil is off. The frequency is not drawn.
    - ``body_poses``: the MultibodyPlant's ``body_poses`` output (``List[RigidTransform]``, X_WB per
      body); the origin Bo of body ``body_index`` (the object) is traced.

    Drawing (all of it in publish events: on initialization and every ``publish_period`` [s]), with
    P = ``path_prefix`` (default "/drake_eddy"; coil k at p_WCk = ``coil_positions[k]`` [m], world):
    - ``P/coils/coil_{k}``: frame A_k with origin at p_WCk and +z along the coil's rotation axis
      (identity rotation while the coil is off).
    - ``P/coils/coil_{k}/arrow``: an orange arrow (Cylinder shaft + MeshcatCone tip) along +z of A_k,
      starting ``clearance`` [m] from p_WCk (outside the coil's cube: the node sits at [0, 0,
      clearance] in A_k), of length ``arrow_length`` * clip(M / ``m_max``, 0, 1) [m], set through the
      node's "scale" property [1, 1, M / m_max]; visible only while the coil is active.
    - ``P/coils/coil_{k}/off``: a grey sphere ``clearance`` above p_WCk (world +z; above the cube),
      visible only while the coil is off.
    - ``P/object_path``: the traced path of p_WBo, a polyline (Meshcat.SetLine).

    Pose, scale and visibility are set with ``time_in_recording`` = the context time, so they are
    animated by ``Meshcat.StartRecording()`` ... ``PublishRecording()`` and kept by ``StaticHtml()``.
    Meshcat animations cannot change geometry: in a replay the path shows as drawn at the last
    publish (the whole trace), while the live view grows it.

    State: the path points p_WBo [m] (K, 3), an abstract state (numpy array, oldest first) updated by
    an unrestricted update on initialization and every ``publish_period``: the current p_WBo is
    appended when it is more than ``PATH_MIN_STEP`` (0.5 mm) from the last point; at most
    ``max_path_points`` are kept (the oldest dropped). On initialization the overlay deletes and
    redraws ``P/coils`` and ``P/object_path`` (nothing else under P).
    """

    def __init__(self, meshcat, coil_positions, m_max, body_index, path_prefix="/drake_eddy",
                 publish_period=0.1, arrow_length=0.08, max_path_points=5000, clearance=OMNIMAGNET_CLEARANCE_M):
        super().__init__()
        if meshcat is None:
            raise ValueError("meshcat must be a pydrake.geometry.Meshcat, got None")
        coil_positions = np.asarray(coil_positions, dtype=float)
        if coil_positions.ndim != 2 or coil_positions.shape[1] != 3 or len(coil_positions) == 0:
            raise ValueError(f"coil_positions must be an (N, 3) array with N >= 1, got shape "
                             f"{coil_positions.shape}")
        if not np.all(np.isfinite(coil_positions)):
            raise ValueError("coil_positions must be finite")
        check_positives(m_max=m_max, publish_period=publish_period, arrow_length=arrow_length)
        self._clearance = check_positive("clearance", clearance, allow_zero=True)
        if int(max_path_points) != max_path_points or max_path_points < 1:
            raise ValueError(f"max_path_points must be an integer >= 1, got {max_path_points!r}")
        if int(body_index) < 0:
            raise ValueError(f"body_index must be >= 0, got {body_index!r}")
        self._meshcat = meshcat
        self._coil_positions = coil_positions.copy()
        self._m_max = float(m_max)
        self._body_index = BodyIndex(int(body_index))
        self._arrow_length = float(arrow_length)
        self._max_path_points = int(max_path_points)
        prefix = str(path_prefix).rstrip("/")
        self._coils_path = f"{prefix}/coils"
        self._path_line = f"{prefix}/object_path"

        n = len(self._coil_positions)
        self._dipoles = self.DeclareVectorInputPort("dipoles", COMMAND_SIZE * n)
        self._body_poses = self.DeclareAbstractInputPort("body_poses", Value[List[RigidTransform]]())
        self._path_state = self.DeclareAbstractState(AbstractValue.Make(np.zeros((0, 3))))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._update_path)
        self.DeclarePeriodicUnrestrictedUpdateEvent(publish_period, 0.0, self._update_path)
        self.DeclareInitializationPublishEvent(self._initialize_drawing)
        self.DeclarePeriodicPublishEvent(publish_period, 0.0, self._draw)
        self.DeclareForcedPublishEvent(self._draw)

    # --- accessors -------------------------------------------------------------------------------

    def num_coils(self):
        return len(self._coil_positions)

    def coil_path(self, k):
        """Meshcat path of coil k's frame A_k (origin at the coil, +z along its axis)."""
        return f"{self._coils_path}/coil_{int(k)}"

    def arrow_path(self, k):
        """Meshcat path of coil k's arrow (visible while active; "scale" = [1, 1, M/m_max])."""
        return f"{self.coil_path(k)}/arrow"

    def off_marker_path(self, k):
        """Meshcat path of coil k's grey marker (visible while off)."""
        return f"{self.coil_path(k)}/off"

    def path_line_path(self):
        """Meshcat path of the object's traced path."""
        return self._path_line

    def path_points(self, context):
        """The traced path p_WBo [m], (K, 3), oldest first (a copy)."""
        return np.array(context.get_abstract_state(self._path_state).get_value(), dtype=float).reshape(-1, 3)

    # --- state -----------------------------------------------------------------------------------

    def _update_path(self, context, state):
        X_WB = self._body_poses.Eval(context)[int(self._body_index)]
        p_WBo = np.asarray(X_WB.translation(), dtype=float)
        points = context.get_abstract_state(self._path_state).get_value()
        if np.all(np.isfinite(p_WBo)) and (len(points) == 0
                                           or np.linalg.norm(p_WBo - points[-1]) > PATH_MIN_STEP):
            # A new array every time: the stored value is never mutated in place.
            points = np.vstack([points, p_WBo])[-self._max_path_points:]
            state.get_mutable_abstract_state(self._path_state).set_value(points)
        return EventStatus.Succeeded()

    # --- drawing ---------------------------------------------------------------------------------

    def _set_objects(self):
        meshcat, L = self._meshcat, self._arrow_length
        tip_height = 0.25 * L
        for k in range(self.num_coils()):
            arrow = self.arrow_path(k)
            # Unscaled arrow along +z of A_k: shaft on [0, L - h], cone tip with its apex at z = L.
            meshcat.SetObject(f"{arrow}/shaft", Cylinder(0.05 * L, L - tip_height), ACTIVE_RGBA)
            meshcat.SetTransform(f"{arrow}/shaft", RigidTransform([0.0, 0.0, 0.5 * (L - tip_height)]))
            meshcat.SetObject(f"{arrow}/tip", MeshcatCone(tip_height, 0.1 * L, 0.1 * L), ACTIVE_RGBA)
            meshcat.SetTransform(f"{arrow}/tip", RigidTransform(RotationMatrix.MakeXRotation(np.pi),
                                                                [0.0, 0.0, L]))
            meshcat.SetTransform(arrow, RigidTransform([0.0, 0.0, self._clearance]))
            meshcat.SetObject(self.off_marker_path(k), Sphere(0.1 * L), OFF_RGBA)
            meshcat.SetTransform(self.off_marker_path(k), RigidTransform([0.0, 0.0, self._clearance]))

    def _initialize_drawing(self, context):
        self._meshcat.Delete(self._coils_path)
        self._meshcat.Delete(self._path_line)
        self._set_objects()
        return self._draw(context)

    def _draw(self, context):
        meshcat, t = self._meshcat, context.get_time()
        if not meshcat.HasPath(f"{self.arrow_path(0)}/shaft"):
            self._set_objects()  # e.g. forced publish before initialization, or the scene was deleted
        dipoles = coil_rows(self._dipoles.Eval(context))
        for k, (row, p_WC) in enumerate(zip(dipoles, self._coil_positions)):
            m, axis = row[STRENGTH], row[AXIS]
            norm = np.linalg.norm(axis) if np.all(np.isfinite(row)) else 0.0
            active = bool(norm > 0 and m > 0)
            if active:
                R_WA = RotationMatrix.MakeFromOneVector(axis / norm, 2)
                scale = max(min(m / self._m_max, 1.0), _MIN_SCALE)
            else:
                R_WA, scale = RotationMatrix(), _MIN_SCALE
            meshcat.SetTransform(self.coil_path(k), RigidTransform(R_WA, p_WC), t)
            meshcat.SetProperty(self.arrow_path(k), "scale", [1.0, 1.0, scale], t)
            meshcat.SetProperty(self.arrow_path(k), "visible", active, t)
            meshcat.SetProperty(self.off_marker_path(k), "visible", not active, t)
        points = self.path_points(context)
        if len(points) > 0:
            meshcat.SetLine(self._path_line, points.T, PATH_LINE_WIDTH, PATH_RGBA)
        return EventStatus.Succeeded()
