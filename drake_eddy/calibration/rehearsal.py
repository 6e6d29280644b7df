"""Synthetic calibration data of a known rig, to rehearse the README's calibration walkthrough.

    python -m drake_eddy.calibration.rehearsal OUT_DIR [--seed N]

writes into OUT_DIR what a lab collects on its rig, made from a rig whose true values it prints
(``truth.yaml``), so every calibration command can be run and its result checked against the truth:

- ``chessboards/board*.png``: 12 views of a 9x6 chessboard (25 mm squares) through the overhead
  camera's lens (the default camera's intrinsics and the Realistic scenarios' distortion, realism.py);
- ``charuco/board*.png``: 3 frames of the 10x7 ChArUco board (50 mm squares, 35 mm markers,
  DICT_5X5_100) lying face up on the water centred at the world origin, seen by the camera at its true
  pose (a few millimetres and about a degree off the default one), through the same lens;
- ``coil_samples.csv``: 60 magnetometer rows per coil (calibrate-coils' columns), the true gain
  matrices unequal and cross-coupled, the Earth's field as background, 5 uT and 0.1 mm noise;
- ``wrenches.csv``: 400 force-torque samples of the copper sphere (fit-canonical's columns), the truth
  model with 1% noise.

The coast-down is a simulated run (``drake-eddy run --scenario_name DragCoastDown``, README). The
images are rendered like tests/perception's (projected polygons or the board's print warped by its
plane homography, anti-aliased), then distorted (systems.lens_distortion.distortion_maps), blurred
0.7 px and given 2 grey levels of noise.
"""

import argparse
from pathlib import Path

import cv2
import numpy as np

from drake_eddy.calibration.canonical import WRENCH_COLUMNS
from drake_eddy.calibration.coils import SAMPLE_COLUMNS
from drake_eddy.calibration.io import write_csv_columns

LENS = (-0.12, 0.05, 0.0005, -0.0003, 0.0)
"""The rehearsal camera's lens (OpenCV [k1, k2, p1, p2, k3]): the Realistic scenarios' distortion."""
CHESSBOARD = (9, 6)
CHESSBOARD_SQUARE_M = 0.025
CHARUCO = dict(squares=(10, 7), square_m=0.05, marker_m=0.035, dictionary="DICT_5X5_100")
BACKGROUND_T = (20e-6, -3e-6, -45e-6)


def default_camera():
    """(K (3x3), X_WC, (width, height)) of the default scenario's overhead camera."""
    from drake_eddy.perception.marker_pose import camera_matrix_from_info
    from drake_eddy.rig import camera_intrinsics_and_pose
    from drake_eddy.scenario import Scenario

    camera = Scenario().sensor.camera
    info, X_WC = camera_intrinsics_and_pose(camera)
    return camera_matrix_from_info(info), X_WC, (camera.width, camera.height)


def _finish(pinhole, K, dist, rng, blur=0.7, noise=2.0):
    """Distorts a pinhole grey image with the lens, blurs and adds noise (uint8)."""
    from drake_eddy.systems.lens_distortion import distortion_maps

    height, width = pinhole.shape
    map_x, map_y = distortion_maps(K, dist, width, height)
    image = cv2.remap(pinhole, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=110)
    image = cv2.GaussianBlur(image.astype(float), (0, 0), blur) + noise * rng.standard_normal(image.shape)
    return np.clip(image, 0, 255).astype(np.uint8)


def chessboard_images(K, dist, count=12, seed=0, size=(640, 480)):
    """``count`` distorted views of the CHESSBOARD (inner corners), held 0.42-0.52 m from the camera and
    tilted up to about 30 degrees, over a 4 x 3 grid of places in the image, always wholly in view."""
    rng = np.random.default_rng(seed)
    columns, rows = CHESSBOARD
    square = CHESSBOARD_SQUARE_M
    centre = np.array([(columns - 1) / 2, (rows - 1) / 2, 0.0]) * square
    images = []
    for k in range(count):
        rvec = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-0.3, 0.3)])
        depth = rng.uniform(0.42, 0.52)
        target = np.array([(k % 4 - 1.5) * 0.14, (k // 4 % 3 - 1) * 0.15, 1.0])  # where in the image
        R, _ = cv2.Rodrigues(rvec)
        tvec = depth * target - R @ centre
        fine, factor = np.full((size[1] * 4, size[0] * 4), 255, np.uint8), 4
        K_fine = K * [[factor], [factor], [1]]
        K_fine[:2, 2] = factor * (K[:2, 2] + 0.5) - 0.5
        for i in range(-1, columns):
            for j in range(-1, rows):
                if (i + j) % 2:
                    continue
                quad = np.array([[i, j, 0], [i + 1, j, 0], [i + 1, j + 1, 0], [i, j + 1, 0]], float) * square
                points, _ = cv2.projectPoints(quad, rvec, tvec, K_fine, np.zeros(5))
                cv2.fillConvexPoly(fine, np.round(points.reshape(-1, 2) * 16).astype(np.int32), 0, shift=4)
        pinhole = cv2.resize(fine, size, interpolation=cv2.INTER_AREA)
        images.append(_finish(pinhole, K, dist, rng))
    return images


def true_camera_pose(X_WC_nominal):
    """The rehearsal camera's true pose: the nominal one moved by (4, -3, 6) mm and turned by (1.0,
    -0.5, 2.0) deg about world x, y, z."""
    from pydrake.math import RigidTransform, RollPitchYaw

    turn = RollPitchYaw(np.radians([1.0, -0.5, 2.0])).ToRotationMatrix()
    return RigidTransform(turn.multiply(X_WC_nominal.rotation()), X_WC_nominal.translation() + [0.004, -0.003, 0.006])


def charuco_images(K, dist, X_WC, count=3, seed=0, size=(640, 480), px_per_m=10000.0, factor=4):
    """``count`` distorted frames of the CHARUCO board face up on the water (centre at the world origin,
    yaw 0, printed face at z = 0) from the camera at ``X_WC``."""
    from drake_eddy.perception.charuco import board_pose_in_world, make_board

    board = make_board(CHARUCO["squares"], CHARUCO["square_m"], CHARUCO["marker_m"], CHARUCO["dictionary"])
    X_WO = board_pose_in_world(board)
    columns, rows = board.getChessboardSize()
    square = board.getSquareLength()
    printed = board.generateImage((int(round(columns * square * px_per_m)), int(round(rows * square * px_per_m))),
                                  marginSize=0, borderBits=1)
    X_CO = X_WC.inverse().multiply(X_WO)
    R, t = X_CO.rotation().matrix(), X_CO.translation()
    K_fine = K * [[factor], [factor], [1]]
    K_fine[:2, 2] = factor * (K[:2, 2] + 0.5) - 0.5
    print_to_board = np.array([[1 / px_per_m, 0, 0.5 / px_per_m], [0, 1 / px_per_m, 0.5 / px_per_m], [0, 0, 1]])
    H = K_fine @ np.column_stack([R[:, 0], R[:, 1], t]) @ print_to_board
    fine = cv2.warpPerspective(printed, H, (size[0] * factor, size[1] * factor), flags=cv2.INTER_LINEAR,
                               borderValue=110)
    pinhole = cv2.resize(fine, size, interpolation=cv2.INTER_AREA)
    rng = np.random.default_rng(seed)
    return [_finish(pinhole, K, dist, rng) for _ in range(count)]


def true_gain_matrices(num_coils=4, seed=0):
    """Unequal diagonals (4.80, 4.94, 5.10 A m^2/A) and 0.1 A m^2/A cross-coupling, per coil."""
    rng = np.random.default_rng(seed)
    return np.array([np.diag([4.80, 4.94, 5.10]) + 0.1 * rng.standard_normal((3, 3)) for _ in range(num_coils)])


def coil_samples(centres, rotations, gains, per_coil=60, seed=1, field_noise=5e-6, position_noise=1e-4):
    """Magnetometer rows as calibrate-coils reads them (tests/calibration/test_coils.py's plan): the
    sensor 0.10-0.20 m from the energised coil above it, random winding currents within +-10 A."""
    from drake_eddy.physics.dipole import dipole_field

    rng = np.random.default_rng(seed)
    coil = np.repeat(np.arange(len(centres)), per_coil)
    currents = rng.uniform(-10.0, 10.0, (len(coil), 3))
    direction = rng.standard_normal((len(coil), 3))
    direction[:, 2] = np.abs(direction[:, 2])
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    reported = centres[coil] + direction * rng.uniform(0.10, 0.20, (len(coil), 1))
    actual = reported + position_noise * rng.standard_normal(reported.shape)
    m_W = np.einsum("nij,nj->ni", rotations[coil] @ gains[coil], currents)
    fields = dipole_field(actual - centres[coil], m_W) + BACKGROUND_T + field_noise * rng.standard_normal(actual.shape)
    return {"coil": coil, **{f"i_{a}": currents[:, k] for k, a in enumerate("xyz")},
            **{f"p_{a}": reported[:, k] for k, a in enumerate("xyz")},
            **{f"b_{a}": fields[:, k] for k, a in enumerate("xyz")}}


def wrench_samples(radius, conductivity, n=400, seed=0, noise=0.01):
    """Force-torque rows as fit-canonical reads them: the truth model of a sphere 0.10-0.25 m above a
    dipole, random axes, M 5-40 A m^2, f 2-30 Hz, with 1% noise (tests/calibration/test_canonical.py)."""
    from drake_eddy.physics.wrench_model import induced_dipole_wrench

    rng = np.random.default_rng(seed)
    rho = rng.uniform(0.10, 0.25, n)
    direction = rng.standard_normal((n, 3))
    direction[:, 2] = np.abs(direction[:, 2]) + 1.0
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    p = direction * rho[:, None]
    axis = rng.standard_normal((n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    strength = rng.uniform(5.0, 40.0, n)
    freq = np.exp(rng.uniform(np.log(2.0), np.log(30.0), n))
    wrench = induced_dipole_wrench(p, axis, strength, freq, radius, conductivity)
    torque_norm = np.linalg.norm(wrench[:, :3], axis=1, keepdims=True)
    force_norm = np.linalg.norm(wrench[:, 3:], axis=1, keepdims=True)
    wrench = wrench + noise * np.hstack([np.repeat(torque_norm, 3, 1), np.repeat(force_norm, 3, 1)]) * \
        rng.standard_normal(wrench.shape)
    return dict(zip(WRENCH_COLUMNS, [*p.T, *axis.T, strength, freq, *wrench.T]))


def write_rehearsal(out, seed=0):
    """Writes the rehearsal data into ``out`` (see the module docstring); returns the truth (a dict)."""
    from drake_eddy.perception.charuco import rpy_deg
    from drake_eddy.rig import coil_positions, coil_rotation, object_parameters
    from drake_eddy.scenario import load_scenario

    out = Path(out)
    (out / "chessboards").mkdir(parents=True, exist_ok=True)
    (out / "charuco").mkdir(parents=True, exist_ok=True)
    K, X_WC_nominal, size = default_camera()
    dist = np.array(LENS)
    for k, image in enumerate(chessboard_images(K, dist, seed=seed, size=size)):
        cv2.imwrite(str(out / "chessboards" / f"board{k:02d}.png"), image)
    X_WC = true_camera_pose(X_WC_nominal)
    for k, image in enumerate(charuco_images(K, dist, X_WC, seed=seed, size=size)):
        cv2.imwrite(str(out / "charuco" / f"board{k}.png"), image)
    scenario = load_scenario("diagrams/rig.yaml", "Rig")
    centres = coil_positions(scenario.rig)
    rotations = np.array([coil_rotation(c) for c in scenario.rig.coils])
    gains = true_gain_matrices(len(centres), seed)
    write_csv_columns(out / "coil_samples.csv", SAMPLE_COLUMNS, coil_samples(centres, rotations, gains, seed=seed + 1))
    radius, conductivity = object_parameters(scenario)
    samples = wrench_samples(radius, conductivity, seed=seed)
    write_csv_columns(out / "wrenches.csv", WRENCH_COLUMNS, samples)
    truth = {"camera_matrix": K.tolist(), "distortion": dist.tolist(),
             "camera_position_m": X_WC.translation().tolist(), "camera_rpy_deg": rpy_deg(X_WC).tolist(),
             "gain_matrices": gains.round(6).tolist(), "background_t": list(BACKGROUND_T),
             "canonical_object": {"radius_m": radius, "conductivity_s_per_m": conductivity}}
    import yaml

    (out / "truth.yaml").write_text(yaml.safe_dump(truth, sort_keys=False))
    return truth


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m drake_eddy.calibration.rehearsal", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out", help="folder to write the rehearsal data into")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    truth = write_rehearsal(args.out, args.seed)
    print(f"wrote the rehearsal data into {args.out}/ (chessboards/, charuco/, coil_samples.csv, wrenches.csv) and "
          f"the truth to compare with, {args.out}/truth.yaml:")
    print(f"  camera: fx {truth['camera_matrix'][0][0]:.2f}, cx {truth['camera_matrix'][0][2]:.2f}, "
          f"cy {truth['camera_matrix'][1][2]:.2f} px, distortion {truth['distortion']}")
    print(f"  camera position {np.round(truth['camera_position_m'], 5).tolist()} m, "
          f"rpy {np.round(truth['camera_rpy_deg'], 3).tolist()} deg")
    print(f"  coil 0 gain matrix {np.round(truth['gain_matrices'][0], 4).tolist()} A m^2/A")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
