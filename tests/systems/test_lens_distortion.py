"""LensDistortion: the distortion round trip. Rendered pinhole frames distorted with OpenCV coefficients,
the marker's pose estimated undistorting with them (back to the pinhole frames' error) and without
(millimetres off at the tank's edges)."""

import cv2
import numpy as np
import pytest
from pydrake.systems.sensors import ImageRgba8U

from drake_eddy.models_gen import MARKER_DICTIONARY, MARKER_ID, MARKER_SIDE_M
from drake_eddy.perception.marker_pose import camera_matrix_from_info, estimate_marker_pose, make_detector
from drake_eddy.rig import marker_height
from drake_eddy.systems.lens_distortion import LensDistortion, distortion_maps

DIST = np.array([-0.12, 0.05, 0.0005, -0.0003, 0.0])  # the Realistic scenarios' lens
POSES = [(-0.22, -0.13, 0), (0.22, 0.13, -100), (-0.22, 0.13, 170), (0.22, -0.13, 60), (0.0, 0.0, 37)]


def test_maps_invert_opencvs_projection():
    """A ray projected by cv2.projectPoints with the lens lands at a pixel whose map entry is where the
    same ray lands without it (the pinhole projection)."""
    K = np.array([[579.4, 0, 319.5], [0, 579.4, 239.5], [0, 0, 1]])
    map_x, map_y = distortion_maps(K, DIST, 640, 480)
    rays = np.array([[0.3, 0.2, 1.0], [-0.25, 0.18, 1.0], [0.1, -0.3, 1.0], [0.0, 0.0, 1.0]])
    distorted, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), K, DIST)
    pinhole, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), K, np.zeros(5))
    for (u, v), expected in zip(distorted.reshape(-1, 2), pinhole.reshape(-1, 2)):
        # bilinear read of the maps at the (sub-pixel) distorted location
        sample = [cv2.getRectSubPix(m, (1, 1), (float(u), float(v)))[0, 0] for m in (map_x, map_y)]
        np.testing.assert_allclose(sample, expected, atol=2e-3)


def in_plane_errors(frames, dist_model, distort):
    detector = make_detector(MARKER_DICTIONARY)
    errors = []
    for frame in frames:
        K = camera_matrix_from_info(frame.info)
        image = distort(frame.rgb) if distort else frame.rgb
        result, reason = estimate_marker_pose(image, detector, MARKER_ID, MARKER_SIDE_M, K, dist_model, frame.X_WC,
                                              plane_z=marker_height())
        assert result is not None, reason
        errors.append(np.linalg.norm(result.X_WM.translation()[:2] - frame.X_WM.translation()[:2]))
    return np.array(errors)


def test_round_trip_back_to_the_pinhole_error(render_raft):
    frames = [render_raft(*pose) for pose in POSES]
    info = frames[0].info
    lens = LensDistortion(camera_matrix_from_info(info), DIST, info.width(), info.height())
    pinhole = in_plane_errors(frames, np.zeros(5), None)
    undistorted = in_plane_errors(frames, DIST, lens.distort)
    ignored = in_plane_errors(frames, np.zeros(5), lens.distort)
    print(f"\nmarker position error [mm], pinhole frames: max {pinhole.max() * 1e3:.3f}; distorted, undistorted "
          f"with the coefficients: max {undistorted.max() * 1e3:.3f}; distorted, no coefficients: "
          f"{np.round(ignored * 1e3, 2)}")
    assert undistorted.max() < max(0.25e-3, 1.5 * pinhole.max())  # the pinhole level (test_marker_pose: 0.25 mm)
    # Ignoring the lens: the radial shift k1 r^2 + k2 r^4 of the corners, 2.5% of 0.26 m at the corners
    assert ignored[:4].min() > 3e-3 and ignored[4] < 0.5e-3


def test_system_contract_and_bad_input(render_raft):
    frame = render_raft(0.1, 0.0, 0.0)
    info = frame.info
    lens = LensDistortion(camera_matrix_from_info(info), DIST, info.width(), info.height())
    context = lens.CreateDefaultContext()
    lens.get_input_port().FixValue(context, frame.image)
    out = lens.get_output_port().Eval(context)
    assert isinstance(out, ImageRgba8U) and (out.width(), out.height()) == (info.width(), info.height())
    np.testing.assert_array_equal(np.asarray(out.data), lens.distort(frame.rgb))
    assert lens.HasDirectFeedthrough(0, 0)
    # zero coefficients: the identity (up to the bilinear read at exact pixel centres)
    identity = LensDistortion(camera_matrix_from_info(info), np.zeros(5), info.width(), info.height())
    assert np.abs(identity.distort(frame.rgb).astype(int) - frame.rgb.astype(int)).max() <= 1
    with pytest.raises(ValueError, match="dist_coeffs"):
        LensDistortion(camera_matrix_from_info(info), [0.1, 0.2, 0.3], 640, 480)
