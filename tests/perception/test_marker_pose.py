"""Marker pose from images: accuracy on rendered frames, rejections, calibration files and the helper."""

import cv2
import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw

from drake_eddy import cli
from drake_eddy.models_gen import MARKER_DICTIONARY, MARKER_ID, MARKER_SIDE_M, marker_image
from drake_eddy.perception.marker_pose import (
    calibrate_from_chessboards,
    camera_matrix_from_info,
    estimate_marker_pose,
    load_calibration,
    make_detector,
    save_calibration,
)
from drake_eddy.rig import marker_height

RIG = "diagrams/rig.yaml"


def yaw(X):
    R = X.rotation().matrix()
    return np.arctan2(R[1, 0], R[0, 0])


def test_pose_error_on_rendered_frames_across_the_tank(render_raft):
    detector = make_detector(MARKER_DICTIONARY)
    errors, pnp_errors = [], []
    for x, y, yaw_deg in [(-0.22, -0.13, 0), (0, 0, 37), (0.22, 0.13, -100), (-0.22, 0.13, 170), (0.22, -0.13, 60),
                          (0.1, 0.0, -30)]:
        frame = render_raft(x, y, yaw_deg)
        image, X_WM, info, X_WC = frame.rgb, frame.X_WM, frame.info, frame.X_WC
        K = camera_matrix_from_info(info)
        result, reason = estimate_marker_pose(image, detector, MARKER_ID, MARKER_SIDE_M, K, np.zeros(5), X_WC,
                                              plane_z=marker_height())
        assert result is not None, reason
        d = result.X_WM.translation() - X_WM.translation()
        yaw_error = (yaw(result.X_WM) - yaw(X_WM) + np.pi) % (2 * np.pi) - np.pi
        errors.append([np.linalg.norm(d[:2]), abs(np.degrees(yaw_error))])
        pnp, _ = estimate_marker_pose(image, detector, MARKER_ID, MARKER_SIDE_M, K, np.zeros(5), X_WC)  # for the record
        if pnp is not None:
            d = pnp.X_WM.translation() - X_WM.translation()
            pnp_errors.append([np.linalg.norm(d[:2]), abs(d[2])])
    errors, pnp_errors = np.array(errors), np.array(pnp_errors)
    print(f"\nrendered 640x480: in-plane position error mean {errors[:, 0].mean() * 1e3:.3f} mm, "
          f"max {errors[:, 0].max() * 1e3:.3f} mm; yaw error mean {errors[:, 1].mean():.3f} deg, "
          f"max {errors[:, 1].max():.3f} deg"
          f"\nPnP alone (no plane constraint), {len(pnp_errors)} of 6 poses: "
          f"in-plane mean {pnp_errors[:, 0].mean() * 1e3:.2f} mm, "
          f"max {pnp_errors[:, 0].max() * 1e3:.2f} mm; depth mean {pnp_errors[:, 1].mean() * 1e3:.2f} mm, "
          f"max {pnp_errors[:, 1].max() * 1e3:.2f} mm")
    # Sub-millimetre in-plane (0.74 mm without the renderer's half-pixel compensation).
    assert errors[:, 0].max() < 0.25e-3
    assert errors[:, 1].max() < 1.0  # sub-degree yaw


def synthetic_view(marker_ids, size=(640, 480)):
    """A white image with the given markers pasted flat (top view): returns (image, K, X_WC)."""
    image = np.full((size[1], size[0]), 255, np.uint8)
    for k, marker_id in enumerate(marker_ids):
        tile = cv2.resize(marker_image(marker_id=marker_id), (90, 90), interpolation=cv2.INTER_AREA)
        x0 = 100 + 200 * k
        image[150:240, x0:x0 + 90] = tile
    K = np.array([[600.0, 0, 319.5], [0, 600.0, 239.5], [0, 0, 1]])
    X_WC = RigidTransform(RollPitchYaw(np.pi, 0, 0), [0, 0, 0.56])
    return image, K, X_WC


@pytest.mark.parametrize("ids, reason", [([], "no marker"), ([3], "marker id mismatch"),
                                         ([0, 0], "marker id seen twice")])
def test_rejections_say_why(ids, reason):
    image, K, X_WC = synthetic_view(ids)
    result, why = estimate_marker_pose(image, make_detector(MARKER_DICTIONARY), 0, MARKER_SIDE_M, K, np.zeros(5), X_WC)
    assert result is None and why == reason


def test_flip_solution_is_never_chosen_and_upside_down_is_rejected():
    image, K, X_WC = synthetic_view([0])
    detector = make_detector(MARKER_DICTIONARY)
    result, _ = estimate_marker_pose(image, detector, 0, MARKER_SIDE_M, K, np.zeros(5), X_WC)
    assert result is not None and np.degrees(result.tilt) < 20
    assert result.X_WM.rotation().matrix()[2, 2] > 0.9  # marker z up, not the mirror solution
    # A camera looking up from below sees the marker the other way round: implausible on the water.
    flipped = RigidTransform(RollPitchYaw(0, 0, 0), [0, 0, -0.56])
    result, why = estimate_marker_pose(image, detector, 0, MARKER_SIDE_M, K, np.zeros(5), flipped)
    assert result is None and why == "implausible tilt"


def chessboard_images(K, count=8, pattern=(9, 6), square=0.025, size=(640, 480)):
    """Renders a chessboard with known intrinsics K from several poses (projected polygons)."""
    rng = np.random.default_rng(0)
    columns, rows = pattern
    images = []
    for _ in range(count):
        rvec = rng.normal(scale=0.3, size=3)
        tvec = np.array([rng.uniform(-0.05, 0.05) - 0.1, rng.uniform(-0.05, 0.05) - 0.07, rng.uniform(0.45, 0.6)])
        image = np.full((size[1], size[0]), 255, np.uint8)
        for i in range(-1, columns):  # columns + 1 squares: inner corners at 0 .. columns - 1
            for j in range(-1, rows):
                if (i + j) % 2:
                    continue
                quad = np.array([[i, j, 0], [i + 1, j, 0], [i + 1, j + 1, 0], [i, j + 1, 0]], float) * square
                points, _ = cv2.projectPoints(quad, rvec, tvec, K, np.zeros(5))
                cv2.fillConvexPoly(image, np.round(points.reshape(-1, 2) * 16).astype(np.int32), 0,
                                   lineType=cv2.LINE_AA, shift=4)
        images.append(image)
    return images


def test_calibration_recovers_the_intrinsics_and_round_trips(tmp_path):
    K = np.array([[610.0, 0, 322.0], [0, 605.0, 236.0], [0, 0, 1]])
    images = chessboard_images(K)
    rms, K_est, dist, size, used = calibrate_from_chessboards(images, (9, 6), 0.025)
    assert used >= 6 and rms < 0.5 and size == (640, 480)
    np.testing.assert_allclose(K_est[[0, 1], [0, 1]], [610.0, 605.0], rtol=0.01)
    np.testing.assert_allclose(K_est[[0, 1], [2, 2]], [322.0, 236.0], atol=3.0)
    path = tmp_path / "camera.yaml"
    save_calibration(path, K_est, dist, size, rms)
    K_back, dist_back, size_back = load_calibration(path)
    np.testing.assert_allclose(K_back, K_est)
    np.testing.assert_allclose(dist_back, dist)
    assert size_back == size


def test_calibrate_camera_command(tmp_path, capsys):
    K = np.array([[600.0, 0, 319.5], [0, 600.0, 239.5], [0, 0, 1]])
    paths = []
    for k, image in enumerate(chessboard_images(K, count=6)):
        paths.append(str(tmp_path / f"board{k}.png"))
        cv2.imwrite(paths[-1], image)
    out = tmp_path / "calib.yaml"
    assert cli.main(["calibrate-camera", *paths, "--pattern", "9x6", "--square", "0.025", "--out", str(out)]) == 0
    assert load_calibration(out)[0][0, 0] == pytest.approx(600.0, rel=0.01)
    assert "reprojection RMS" in capsys.readouterr().out
    assert cli.main(["calibrate-camera", paths[0], "--square", "0.025", "--out", str(out)]) == 2  # one image
    with pytest.raises(ValueError, match="cannot be opened"):
        load_calibration(tmp_path / "missing.yaml")


def test_to_gray_weighs_rgb_as_opencv_and_ignores_alpha():
    """to_gray of RGBA (the camera's ImageRgba8U) equals OpenCV's RGB2GRAY of its RGB channels, and of
    RGB and grey arrays what they are; alpha does not matter."""
    from drake_eddy.perception.marker_pose import to_gray

    rng = np.random.default_rng(0)
    rgba = rng.integers(0, 256, size=(48, 64, 4), dtype=np.uint8)
    rgb = np.ascontiguousarray(rgba[:, :, :3])
    expected = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    np.testing.assert_array_equal(to_gray(rgba), expected)
    np.testing.assert_array_equal(to_gray(rgb), expected)
    other_alpha = rgba.copy()
    other_alpha[:, :, 3] = 255 - other_alpha[:, :, 3]
    np.testing.assert_array_equal(to_gray(other_alpha), expected)
    np.testing.assert_array_equal(to_gray(expected), expected)
    weights = np.array([0.299, 0.587, 0.114])  # ITU-R BT.601, which OpenCV rounds to fixed point
    assert np.max(np.abs(to_gray(rgba).astype(float) - rgb @ weights)) <= 1.0
