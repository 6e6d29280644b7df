"""LensDistortion: a rendered pinhole image as the camera's real lens would distort it."""

import cv2
import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageRgba8U


def distortion_maps(camera_matrix, dist_coeffs, width, height):
    """(map_x, map_y) (height, width) float32 for cv2.remap: for every pixel (u, v) of the distorted
    image, where the same ray falls in the pinhole image of the same ``camera_matrix`` K, i.e.
    K undistort(K^-1 (u, v)) with OpenCV's distortion model ``dist_coeffs`` (cv2.undistortPoints, the
    inverse of cv2.projectPoints' distortion)."""
    K = np.asarray(camera_matrix, dtype=np.float64).reshape(3, 3)
    dist = np.asarray(dist_coeffs, dtype=np.float64).ravel()
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    pixels = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
    ideal = cv2.undistortPoints(pixels, K, dist, P=K).reshape(height, width, 2)
    return ideal[:, :, 0].astype(np.float32), ideal[:, :, 1].astype(np.float32)


class LensDistortion(LeafSystem):
    """Distorts each rendered frame with the lens model ``dist_coeffs`` (OpenCV's [k1, k2, p1, p2(, k3,
    ...)]) of a camera with intrinsics ``camera_matrix`` (3x3): the rendered image is the ideal pinhole
    image with those intrinsics (stations.sim_station.vtk_cameras), and a real lens bends the rays, so
    each output pixel takes the rendered colour where its ray would have landed without the lens
    (``distortion_maps``, bilinear interpolation; pixels whose ray leaves the render are black).
    An estimator with the same coefficients (cv2.undistortPoints in perception.marker_pose) undoes it.

    Input port ``rgb_image`` (ImageRgba8U, ``width`` x ``height``), output port ``rgb_image``: direct
    feedthrough, recomputed only when the input changes (the camera's zero-order hold in front).
    """

    def __init__(self, camera_matrix, dist_coeffs, width, height):
        super().__init__()
        dist = np.asarray(dist_coeffs, dtype=float).ravel()
        if dist.size not in (4, 5, 8, 12, 14) or not np.all(np.isfinite(dist)):
            raise ValueError(f"dist_coeffs must be 4, 5, 8, 12 or 14 finite OpenCV coefficients, got {dist_coeffs!r}")
        self._size = (int(width), int(height))
        self._map_x, self._map_y = distortion_maps(camera_matrix, dist, *self._size)
        model = Value[ImageRgba8U](ImageRgba8U(*self._size))
        self._image = self.DeclareAbstractInputPort("rgb_image", model)
        self.DeclareAbstractOutputPort("rgb_image", lambda: Value[ImageRgba8U](ImageRgba8U(*self._size)), self._calc,
                                       prerequisites_of_calc={self._image.ticket()})

    def distort(self, rgba):
        """The distorted (H, W, 4) uint8 array of a pinhole (H, W, 4) array."""
        return cv2.remap(np.ascontiguousarray(rgba), self._map_x, self._map_y, interpolation=cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=0)

    def _calc(self, context, output):
        image = self._image.Eval(context)
        out = ImageRgba8U(*self._size)
        out.mutable_data[:] = self.distort(np.asarray(image.data))
        output.set_value(out)
