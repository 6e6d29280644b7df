"""The raft's ArUco marker pose from a camera image (pure OpenCV and numpy).

Frames: the camera frame C is OpenCV's and Drake's (x right, y down, z along the optical axis); the
marker frame M has its origin at the marker's centre, x to the marker image's right, y to its top, z
out of the marker (up on the raft). ``X_WC`` is the calibrated camera pose in the world.
"""

from dataclasses import dataclass

import cv2
import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from drake_eddy.physics.geometry import wrap_angle, yaw_of


@dataclass(frozen=True)
class MarkerPose:
    """An accepted detection: X_WM (RigidTransform), the reprojection error [px] of the chosen solution,
    the marker's ``tilt`` [rad] (angle between its z axis and world up) and ``ambiguity`` (the two IPPE
    solutions' reprojection-error ratio, <= 1; near 1 means the flip cannot be told apart by the image)."""
    X_WM: RigidTransform
    reprojection_error: float
    tilt: float
    ambiguity: float


def marker_object_points(marker_length):
    """The marker's corners (4, 3) [m] in M, in ArUco's order (top-left, top-right, bottom-right,
    bottom-left), as SOLVEPNP_IPPE_SQUARE requires."""
    h = 0.5 * marker_length
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


def make_detector(dictionary_id):
    """An ArucoDetector for ``dictionary_id`` (a cv2.aruco.DICT_* constant or its name, e.g.
    "DICT_4X4_50") with sub-pixel corner refinement."""
    if isinstance(dictionary_id, str):
        dictionary_id = getattr(cv2.aruco, dictionary_id)
    parameters = cv2.aruco.DetectorParameters()
    parameters.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    return cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(dictionary_id), parameters)


def to_gray(image):
    """A uint8 grey image from an (H, W), (H, W, 3) RGB or (H, W, 4) RGBA array."""
    array = np.ascontiguousarray(np.asarray(image))
    if array.ndim == 2:
        return array
    if array.ndim == 3 and array.shape[2] in (3, 4):  # (RGBA2GRAY: the RGB weights, alpha ignored, no copy)
        return cv2.cvtColor(array, cv2.COLOR_RGB2GRAY if array.shape[2] == 3 else cv2.COLOR_RGBA2GRAY)
    raise ValueError(f"image must be (H, W), (H, W, 3) or (H, W, 4), got shape {array.shape}")


def corners_on_plane(image_points, camera_matrix, dist_coeffs, X_WC, plane_z):
    """World points (N, 3) where the camera rays through ``image_points`` (N, 2) [px] meet the plane
    z = ``plane_z`` [m] (world)."""
    normalized = cv2.undistortPoints(np.asarray(image_points, np.float64).reshape(-1, 1, 2), camera_matrix,
                                     dist_coeffs).reshape(-1, 2)
    rays_C = np.hstack([normalized, np.ones((len(normalized), 1))])
    rays_W = rays_C @ X_WC.rotation().matrix().T
    origin = X_WC.translation()
    scale = (plane_z - origin[2]) / rays_W[:, 2]
    return origin + scale[:, None] * rays_W


def planar_marker_pose(image_points, camera_matrix, dist_coeffs, X_WC, plane_z):
    """X_WM of a marker lying flat (z up) in the plane z = ``plane_z``, from its 4 corners [px] in ArUco
    order: the corners' rays meet the plane; the centre is their mean and the yaw that of the marker's
    x edges. Unlike a free PnP pose, it does not turn a small error in the marker's apparent size into
    a depth error (and, away from the image centre, an in-plane one)."""
    points = corners_on_plane(image_points, camera_matrix, dist_coeffs, X_WC, plane_z)
    # All four edges vote for the x direction: the top and bottom edges run along +x, the left and
    # right edges (bottom to top) along +y, which turned by -90 deg is +x.
    x_edges = (points[1] - points[0]) + (points[2] - points[3])
    y_edges = (points[0] - points[3]) + (points[1] - points[2])
    x_direction = x_edges[:2] + np.array([y_edges[1], -y_edges[0]])
    yaw = np.arctan2(x_direction[1], x_direction[0])
    return RigidTransform(RotationMatrix.MakeZRotation(yaw), points.mean(axis=0))


@dataclass(frozen=True)
class JumpLimits:
    """How far the raft can move between two accepted detections: ``max_speed`` [m/s] and
    ``max_yaw_rate`` [rad/s] times the time between them, plus ``margin_m`` [m] and ``margin_rad``
    [rad]; after ``reacquire_after`` [s] without an accepted detection anything goes (the raft may have
    moved while the marker was lost). The defaults are the pose smoothers' largest physical rates (0.05 m/s,
    10 rad/s), so the camera path locks onto a raft turning at several rad/s; a detection 90 deg off (a
    misread corner order) or 5 cm away one frame later is still rejected."""
    max_speed: float = 0.05
    max_yaw_rate: float = 10.0
    margin_m: float = 0.005
    margin_rad: float = 0.05
    reacquire_after: float = 2.0


def plausible_jump(X_WM, X_previous, elapsed, limits):
    """False if the detection ``X_WM`` lies further from the last accepted ``X_previous`` (None: none)
    ``elapsed`` s earlier than the raft can move (JumpLimits): a misdetection, rejected."""
    if X_previous is None or not np.isfinite(elapsed) or elapsed > limits.reacquire_after:
        return True
    jump = np.linalg.norm(X_WM.translation() - X_previous.translation())
    turn = abs(wrap_angle(yaw_of(X_WM.rotation()) - yaw_of(X_previous.rotation())))
    return (jump <= limits.max_speed * elapsed + limits.margin_m
            and turn <= limits.max_yaw_rate * elapsed + limits.margin_rad)


def estimate_marker_pose(image, detector, marker_id, marker_length, camera_matrix, dist_coeffs, X_WC,
                         max_tilt_rad=np.radians(20.0), plane_z=None):
    """(MarkerPose or None, reason): the pose of marker ``marker_id`` seen in ``image``.

    Detection with ``detector`` (``make_detector``), pose by solvePnPGeneric with SOLVEPNP_IPPE_SQUARE,
    which returns both planar solutions; the one whose marker normal is closer to world up is kept (the
    other is the mirror flip). Rejected, with the reason: no marker, another id only, the id seen
    twice, or a kept solution tilted more than ``max_tilt_rad`` from up (implausible on the water).
    With ``plane_z`` [m] (the planar rig: the marker floats flat at a known height), the accepted pose is
    ``planar_marker_pose`` of the corners instead of the PnP pose, which then only screens the flip
    and the tilt.
    """
    gray = to_gray(image)
    corners, ids, _ = detector.detectMarkers(gray)
    if ids is None or len(ids) == 0:
        return None, "no marker"
    matches = [c for c, i in zip(corners, ids.ravel()) if i == marker_id]
    if not matches:
        return None, "marker id mismatch"
    if len(matches) > 1:
        return None, "marker id seen twice"
    image_points = matches[0].reshape(4, 2).astype(np.float64)
    count, rvecs, tvecs, errors = cv2.solvePnPGeneric(
        marker_object_points(marker_length), image_points, camera_matrix, dist_coeffs,
        flags=cv2.SOLVEPNP_IPPE_SQUARE)
    if count == 0:
        return None, "no pose"
    candidates = []
    for rvec, tvec, error in zip(rvecs, tvecs, np.ravel(errors)):
        R_CM, _ = cv2.Rodrigues(rvec)
        X_WM = X_WC.multiply(RigidTransform(RotationMatrix(R_CM), np.ravel(tvec)))
        z_W = X_WM.rotation().matrix()[:, 2]
        candidates.append((float(np.arccos(np.clip(z_W[2], -1.0, 1.0))), float(error), X_WM))
    candidates.sort(key=lambda c: c[0])
    tilt, error, X_WM = candidates[0]
    errors = sorted(c[1] for c in candidates)
    ambiguity = errors[0] / errors[-1] if len(errors) > 1 and errors[-1] > 0 else 0.0
    if tilt > max_tilt_rad:
        return None, "implausible tilt"
    if plane_z is not None:
        X_WM = planar_marker_pose(image_points, camera_matrix, dist_coeffs, X_WC, plane_z)
    return MarkerPose(X_WM=X_WM, reprojection_error=error, tilt=tilt, ambiguity=ambiguity), "ok"


def camera_matrix_from_info(info):
    """The OpenCV camera matrix K (3x3) of a Drake CameraInfo."""
    return np.array([[info.focal_x(), 0.0, info.center_x()], [0.0, info.focal_y(), info.center_y()],
                     [0.0, 0.0, 1.0]])


def load_calibration(path):
    """(camera_matrix (3x3), dist_coeffs (N,), (width, height)) from an OpenCV calibration file
    (cv2.FileStorage YAML/XML with camera_matrix, distortion_coefficients, image_width, image_height)."""
    storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    if not storage.isOpened():
        raise ValueError(f"calibration file {path!s} cannot be opened")
    try:
        K = storage.getNode("camera_matrix").mat()
        dist = storage.getNode("distortion_coefficients").mat()
        width = int(storage.getNode("image_width").real())
        height = int(storage.getNode("image_height").real())
    finally:
        storage.release()
    if K is None or K.shape != (3, 3) or dist is None:
        raise ValueError(f"calibration file {path!s} lacks camera_matrix (3x3) or distortion_coefficients")
    return K, dist.ravel(), (width, height)


def save_calibration(path, camera_matrix, dist_coeffs, image_size, rms=None):
    """Writes an OpenCV calibration file readable by ``load_calibration``."""
    storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    storage.write("image_width", int(image_size[0]))
    storage.write("image_height", int(image_size[1]))
    storage.write("camera_matrix", np.asarray(camera_matrix, dtype=float))
    storage.write("distortion_coefficients", np.asarray(dist_coeffs, dtype=float).reshape(1, -1))
    if rms is not None:
        storage.write("reprojection_rms_px", float(rms))
    storage.release()


def calibrate_from_chessboards(images, pattern_size, square_m):
    """Calibrates a camera from chessboard images (each an array); ``pattern_size`` = inner corners
    (columns, rows), ``square_m`` the square side [m]. Returns (rms [px], K, dist, (width, height),
    number of images used); raises ValueError with fewer than 3 usable images."""
    columns, rows = pattern_size
    grid = np.zeros((rows * columns, 3), np.float32)
    grid[:, :2] = np.mgrid[0:columns, 0:rows].T.reshape(-1, 2) * square_m
    object_points, image_points, size = [], [], None
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)
    for image in images:
        gray = to_gray(image)
        size = (gray.shape[1], gray.shape[0])
        found, corners = cv2.findChessboardCorners(gray, (columns, rows))
        if not found:
            continue
        corners = cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1), criteria)
        object_points.append(grid)
        image_points.append(corners)
    if len(object_points) < 3:
        raise ValueError(f"found the {columns}x{rows} chessboard in {len(object_points)} images; need >= 3")
    rms, K, dist, _, _ = cv2.calibrateCamera(object_points, image_points, size, None, None)
    return rms, K, dist.ravel(), size, len(object_points)


@dataclass(frozen=True)
class CameraModel:
    """What a marker-pose estimator needs to know about a camera: ``camera_matrix`` (3x3) and
    ``dist_coeffs`` (OpenCV's), its pose ``X_WC`` (RigidTransform, OpenCV's camera frame in the world),
    ``image_size`` (width, height) [px], ``fps`` and ``plane_z`` [m] (the planar rig: the height the
    marker floats at; None: a free marker, PnP pose)."""
    camera_matrix: np.ndarray
    dist_coeffs: np.ndarray
    X_WC: RigidTransform
    image_size: tuple
    fps: float
    plane_z: float = None


def camera_model(camera_config, calibration_file=None, planar=True):
    """The CameraModel of a scenario's camera (a Drake CameraConfig): intrinsics from its CameraInfo with
    no distortion, or from the OpenCV ``calibration_file``; the pose from its X_PB; ``planar``: the
    marker floats flat at the raft's top face (rig.marker_height)."""
    from drake_eddy.rig import camera_intrinsics_and_pose, marker_height

    info, X_WC = camera_intrinsics_and_pose(camera_config)
    K, dist = camera_matrix_from_info(info), np.zeros(5)
    if calibration_file is not None:
        K, dist, _ = load_calibration(calibration_file)
    return CameraModel(K, np.asarray(dist, dtype=float).ravel(), X_WC, (camera_config.width, camera_config.height),
                       float(camera_config.fps), marker_height() if planar else None)
