"""SpatialOverlay: Meshcat's ghost of the free object's reference pose and its angular-velocity arrow."""

import numpy as np
from pydrake.geometry import Cylinder, MeshcatCone, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import EventStatus, LeafSystem

from drake_eddy.physics.checks import check_positives
from drake_eddy.signals import FREE_QUATERNION, FREE_STATE_SIZE, free_state_parts

GHOST_RGBA = Rgba(0.2, 0.8, 0.3, 0.35)
"""The reference pose's ghost (translucent green)."""
AXIS_RGBAS = (Rgba(0.9, 0.1, 0.1, 0.8), Rgba(0.1, 0.8, 0.1, 0.8), Rgba(0.1, 0.3, 0.9, 0.8))
"""The ghost's x, y, z axes (red, green, blue)."""
RATE_RGBA = Rgba(0.85, 0.1, 0.85, 1.0)
"""The angular-velocity arrow (magenta)."""
_MIN_SCALE = 1e-6  # an arrow's length scale while hidden (a zero scale is a singular matrix)


class SpatialOverlay(LeafSystem):
    """Draws, in Meshcat, the reference pose of the free object as a ghost and its angular velocity as an
    arrow; no outputs.

    Input ports: ``reference`` (13, signals.FreeState: the 6-DOF control stack's reference [p, q, w, v])
    and ``estimated_state`` (13, signals.FreeState: the stack's estimate of the object).
    Drawing (publish events on initialization and every ``publish_period`` [s], with
    ``time_in_recording`` = the context time, so that ``Meshcat.StartRecording()`` animates them in the
    replay), with P = ``path_prefix``:
    - ``P/reference``: frame at the reference pose X_WR, holding a translucent green sphere of radius
      ``ghost_radius`` [m] (the object's size) and its x, y, z axes (red, green, blue), each
      1.6 ``ghost_radius`` long;
    - ``P/angular_velocity``: frame at the estimated centre with +z along the estimated w, holding a
      magenta arrow of length ``rate_scale`` |w| [m per rad/s] (set through the "scale" property
      [1, 1, length / unit length], the unit arrow 0.1 m long), hidden while |w| < ``min_rate``
      [rad/s].
    A non-finite input hides the drawing it feeds. On initialization the overlay deletes and redraws P.
    """

    def __init__(self, meshcat, ghost_radius=0.02, path_prefix="/drake_eddy/free", publish_period=0.1,
                 rate_scale=0.2, min_rate=1e-3):
        super().__init__()
        if meshcat is None:
            raise ValueError("meshcat must be a pydrake.geometry.Meshcat, got None")
        check_positives(ghost_radius=ghost_radius, publish_period=publish_period, rate_scale=rate_scale,
                        min_rate=min_rate)
        self._meshcat = meshcat
        self._ghost_radius, self._rate_scale, self._min_rate = float(ghost_radius), float(rate_scale), float(min_rate)
        prefix = str(path_prefix).rstrip("/")
        self._prefix, self._reference_path = prefix, f"{prefix}/reference"
        self._rate_path = f"{prefix}/angular_velocity"
        self._reference = self.DeclareVectorInputPort("reference", FREE_STATE_SIZE)
        self._estimate = self.DeclareVectorInputPort("estimated_state", FREE_STATE_SIZE)
        self.DeclareInitializationPublishEvent(self._initialize_drawing)
        self.DeclarePeriodicPublishEvent(publish_period, 0.0, self._draw)
        self.DeclareForcedPublishEvent(self._draw)

    ARROW_LENGTH = 0.1
    """The unit arrow's length [m] (scaled along its axis to ``rate_scale`` |w|)."""

    def reference_path(self):
        """Meshcat path of the reference ghost's frame."""
        return self._reference_path

    def rate_path(self):
        """Meshcat path of the angular-velocity arrow's frame (the arrow: its child ``arrow``)."""
        return self._rate_path

    def _set_objects(self):
        meshcat, r, L = self._meshcat, self._ghost_radius, self.ARROW_LENGTH
        meshcat.SetObject(f"{self._reference_path}/ghost", Sphere(r), GHOST_RGBA)
        length = 1.6 * r
        for k, rgba in enumerate(AXIS_RGBAS):
            axis = f"{self._reference_path}/axis_{'xyz'[k]}"
            meshcat.SetObject(axis, Cylinder(0.05 * r, length), rgba)
            direction = np.eye(3)[k]
            R = RotationMatrix.MakeFromOneVector(direction, 2)
            meshcat.SetTransform(axis, RigidTransform(R, 0.5 * length * direction))
        arrow, tip = f"{self._rate_path}/arrow", 0.25 * L
        meshcat.SetObject(f"{arrow}/shaft", Cylinder(0.04 * L, L - tip), RATE_RGBA)
        meshcat.SetTransform(f"{arrow}/shaft", RigidTransform([0.0, 0.0, 0.5 * (L - tip)]))
        meshcat.SetObject(f"{arrow}/tip", MeshcatCone(tip, 0.1 * L, 0.1 * L), RATE_RGBA)
        meshcat.SetTransform(f"{arrow}/tip", RigidTransform(RotationMatrix.MakeXRotation(np.pi), [0.0, 0.0, L]))

    def _initialize_drawing(self, context):
        self._meshcat.Delete(self._prefix)
        self._set_objects()
        return self._draw(context)

    def _draw(self, context):
        meshcat, t = self._meshcat, context.get_time()
        if not meshcat.HasPath(f"{self._reference_path}/ghost"):
            self._set_objects()
        reference = self._reference.Eval(context)
        shown = bool(np.all(np.isfinite(reference)) and np.linalg.norm(reference[FREE_QUATERNION]) > 0)
        if shown:
            p, R, _, _ = free_state_parts(reference)
            meshcat.SetTransform(self._reference_path, RigidTransform(RotationMatrix(R), p), t)
        meshcat.SetProperty(self._reference_path, "visible", shown, t)
        estimate = self._estimate.Eval(context)
        finite = bool(np.all(np.isfinite(estimate)) and np.linalg.norm(estimate[FREE_QUATERNION]) > 0)
        p, _, w, _ = free_state_parts(estimate) if finite else (np.zeros(3), None, np.zeros(3), None)
        rate = float(np.linalg.norm(w))
        active = finite and rate >= self._min_rate
        R_WA = RotationMatrix.MakeFromOneVector(w / rate, 2) if active else RotationMatrix()
        meshcat.SetTransform(self._rate_path, RigidTransform(R_WA, p), t)
        scale = max(self._rate_scale * rate / self.ARROW_LENGTH, _MIN_SCALE) if active else _MIN_SCALE
        meshcat.SetProperty(f"{self._rate_path}/arrow", "scale", [1.0, 1.0, scale], t)
        meshcat.SetProperty(f"{self._rate_path}/arrow", "visible", active, t)
        return EventStatus.Succeeded()
