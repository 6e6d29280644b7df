"""ArucoEstimator: the raft marker's pose from camera images, as marker measurements."""

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from drake_eddy.perception.marker_pose import JumpLimits, estimate_marker_pose, make_detector, plausible_jump
from drake_eddy.physics.checks import check_positive, check_positives
from drake_eddy.signals import MarkerMeasurement, invalid_measurement, measurement_pose, pose_measurement
from drake_eddy.systems.marker_sensor import JITTER_STREAM

COUNTS = ("frames", "accepted", "rejected")


class ArucoEstimator(LeafSystem):
    """Detects marker ``marker_id`` (ArUco ``dictionary_id``, black square ``marker_length`` [m]) in
    each camera frame and estimates its pose with solvePnP (SOLVEPNP_IPPE_SQUARE).

    Input port ``rgb_image``: ``ImageRgba8U`` (the sim station's rendered camera, or a camera source).
    Output ports (state, updated every ``period`` s at ``offset``; no direct feedthrough):
    - ``measurement`` (9): [valid, t_capture, x, y, z, qw, qx, qy, qz], X_WM in the world through the
      calibrated camera pose ``X_WC``; t_capture = update time - ``capture_delay`` (the frame's age:
      half a period when the camera's zero-order hold updates half a period earlier). Invalid frames
      keep the last accepted pose with valid = 0.
    - ``counts`` (3): frames seen, accepted, rejected (see COUNTS).

    Rejected: no detection, a different id, the id twice, the mirror-flip solution or a tilt over
    ``max_tilt_rad`` (``perception.marker_pose.estimate_marker_pose``), and a jump from the last
    accepted pose larger than physically possible: more than ``max_speed`` [m/s] x elapsed time +
    ``jump_margin_m`` [m], or a yaw change over ``max_yaw_rate`` [rad/s] x elapsed + 0.05 rad. After
    ``reacquire_after`` s without an accepted frame, the jump test is skipped (the raft may have moved).
    Intrinsics ``camera_matrix`` (3x3) and ``dist_coeffs`` come from CameraInfo in simulation and from an
    OpenCV calibration file on the rig (``perception.marker_pose.load_calibration``). ``plane_z`` [m]:
    on the planar rig the marker floats flat at this height, and the pose comes from the corners' rays
    meeting that plane (``perception.marker_pose.planar_marker_pose``); None: the PnP pose.
    ``stamp_jitter_s`` [s]: the host's stamping error (exposure jitter: the stamp comes from the frame's
    arrival, which jitters against its exposure), N(0, ``stamp_jitter_s``^2) clipped to +-half a
    period, added to t_capture from a generator seeded with (marker_sensor.JITTER_STREAM, ``seed``,
    frame index); 0: none.
    """

    def __init__(self, camera_matrix, dist_coeffs, X_WC, marker_length, dictionary_id, marker_id, period,
                 offset=0.0, capture_delay=0.0, max_speed=JumpLimits.max_speed, max_yaw_rate=JumpLimits.max_yaw_rate,
                 jump_margin_m=JumpLimits.margin_m,
                 max_tilt_rad=np.radians(20.0), reacquire_after=2.0, image_size=(640, 480), plane_z=None,
                 stamp_jitter_s=0.0, seed=0):
        super().__init__()
        check_positives(period=period, marker_length=marker_length)
        self._K = np.asarray(camera_matrix, dtype=float).reshape(3, 3)
        self._dist = np.asarray(dist_coeffs, dtype=float).ravel()
        self._X_WC = X_WC
        self._marker_length = float(marker_length)
        self._marker_id = int(marker_id)
        self._detector = make_detector(dictionary_id)
        self._capture_delay = float(capture_delay)
        self._period = float(period)
        self._jitter = check_positive("stamp_jitter_s", stamp_jitter_s, allow_zero=True)
        self._seed = int(seed)
        self._limits = JumpLimits(float(max_speed), float(max_yaw_rate), float(jump_margin_m), 0.05,
                                  float(reacquire_after))
        self._max_tilt = float(max_tilt_rad)
        self._plane_z = plane_z
        self._image = self.DeclareAbstractInputPort("rgb_image", Value[ImageRgba8U](ImageRgba8U(*image_size)))
        self._measurement = self.DeclareDiscreteState(invalid_measurement())
        self._counts = self.DeclareDiscreteState(np.zeros(len(COUNTS)))
        self._accepted_time = self.DeclareDiscreteState(np.array([-np.inf]))
        self.DeclareStateOutputPort("measurement", self._measurement)
        self.DeclareStateOutputPort("counts", self._counts)
        self.DeclarePeriodicDiscreteUpdateEvent(period, offset, self._update)

    def _plausible(self, X_WM, previous, t_capture, t_accepted):
        X_previous = measurement_pose(previous) if np.isfinite(t_accepted) else None
        return plausible_jump(X_WM, X_previous, t_capture - t_accepted, self._limits)

    def _update(self, context, discrete_state):
        image = self._image.Eval(context)
        previous = context.get_discrete_state(self._measurement).get_value()
        counts = context.get_discrete_state(self._counts).get_value().copy()
        t_accepted = context.get_discrete_state(self._accepted_time).get_value()[0]
        t_capture = context.get_time() - self._capture_delay
        if self._jitter > 0:
            frame = int(round(t_capture / self._period)) & 0xFFFFFFFF  # a non-negative seed entry
            draw = np.random.default_rng([JITTER_STREAM, self._seed, frame]).standard_normal()
            t_capture += float(np.clip(self._jitter * draw, -0.5 * self._period, 0.5 * self._period))
        counts[0] += 1
        result = None
        if image.width() > 0 and image.height() > 0 and np.asarray(image.data).any():
            result, _ = estimate_marker_pose(image.data, self._detector, self._marker_id, self._marker_length,
                                             self._K, self._dist, self._X_WC, self._max_tilt, self._plane_z)
        if result is not None and self._plausible(result.X_WM, previous, t_capture, t_accepted):
            counts[1] += 1
            discrete_state.get_mutable_vector(self._measurement).set_value(
                pose_measurement(True, t_capture, result.X_WM))
            discrete_state.get_mutable_vector(self._accepted_time).set_value([t_capture])
        else:
            counts[2] += 1
            lost = MarkerMeasurement(previous.copy())
            lost.valid = 0.0
            discrete_state.get_mutable_vector(self._measurement).set_value(lost[:])
        discrete_state.get_mutable_vector(self._counts).set_value(counts)
