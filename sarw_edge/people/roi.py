"""Rotated square regions of interest and the crops a pose model sees.

Pixel coordinates here are OpenCV's (and :class:`~sarw_edge.geometry.camera.PinholeCamera`'s):
pixel ``(i, j)``'s centre is at ``(i, j)``. A model's normalised crop
coordinate ``n`` in 0..1 maps to the image as ``centre + R(angle) (n - 0.5) size``,
with ``R`` MediaPipe's rotation (``x' = cos x - sin y``, ``y' = sin x + cos y``,
y pointing down), so the crop's up is the person's up.

The sampling is MediaPipe's to the half pixel (``ImageToTensorCalculator``:
the region's corners, ``cv::boxPoints``, go to the tensor's corners ``0`` and
``out_size`` by ``cv::getPerspectiveTransform``, both in OpenCV's coordinates):
the crop's pixel ``j`` samples ``n = j / out_size``, and the whole image is the
square centred on ``(w / 2, h / 2)``, so normalised 0..1 across it is pixels
0..w, as MediaPipe's rectangles, detections and landmarks are. The models were
trained through that sampling and their scores follow it: BlazePose's person
detector scores a man in profile (scikit-image's ``camera.png``) 0.62 sampled
so and 0.46 sampled half a pixel of the tensor (0.64 image pixels) right and
down, under the 0.5 it needs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]


def wrap_angle(a: float) -> float:
    """Into [-pi, pi)."""
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


@dataclass(frozen=True)
class Roi:
    """A square of side ``size`` px centred at ``(cx, cy)``, turned by ``angle`` (radians)."""

    cx: float
    cy: float
    size: float
    angle: float = 0.0

    def box(self) -> tuple[float, float, float, float]:
        """The axis-aligned square of the same centre and side (x0, y0, x1, y1):
        what overlaps between regions are measured on."""
        h = 0.5 * self.size
        return (self.cx - h, self.cy - h, self.cx + h, self.cy + h)

    def shifted(self, dx: float, dy: float) -> Roi:
        return Roi(self.cx + dx, self.cy + dy, self.size, self.angle)

    def to_image(self, n: NDArray[np.floating]) -> F64:
        """Normalised crop coordinates ``(k, 2)`` -> image pixels ``(k, 2)``."""
        c, s = math.cos(self.angle), math.sin(self.angle)
        d = (np.asarray(n, dtype=np.float64).reshape(-1, 2) - 0.5) * self.size
        out: F64 = np.empty_like(d)
        out[:, 0] = c * d[:, 0] - s * d[:, 1] + self.cx
        out[:, 1] = s * d[:, 0] + c * d[:, 1] + self.cy
        return out

    def crop_matrix(self, out_size: int) -> F64:
        """The 2 x 3 affine taking crop pixel indices to image pixels (for
        ``cv2.warpAffine`` with ``WARP_INVERSE_MAP``): crop pixel ``j`` is at
        ``n = j / out_size`` (MediaPipe's sampling)."""
        k = self.size / out_size
        c, s = math.cos(self.angle), math.sin(self.angle)
        A = np.array([[c * k, -s * k], [s * k, c * k]])
        t = self.to_image(np.zeros((1, 2)))[0]
        return np.concatenate([A, t[:, None]], axis=1)


def crop(image: NDArray[np.uint8], roi: Roi, out_size: int, replicate: bool) -> NDArray[np.uint8]:
    """``roi`` of ``image`` (h, w, 3) resampled (bilinear) to ``out_size`` square;
    outside the image: the nearest edge pixel (``replicate``) or black."""
    border = cv2.BORDER_REPLICATE if replicate else cv2.BORDER_CONSTANT
    out = cv2.warpAffine(
        image,
        roi.crop_matrix(out_size),
        (out_size, out_size),
        flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
        borderMode=border,
        borderValue=(0, 0, 0),
    )
    return np.asarray(out, dtype=np.uint8)


def whole_image(width: int, height: int) -> Roi:
    """The square around the whole image: its crop is MediaPipe's letterbox
    (aspect kept, black bands, centred), its normalised 0..1 pixels 0..``width``."""
    return Roi(width / 2.0, height / 2.0, float(max(width, height)), 0.0)


def roi_from_alignment(centre: F64, scale_point: F64, scale: float, target_angle: float = math.pi / 2) -> Roi:
    """MediaPipe's ``AlignmentPointsRectsCalculator`` then ``RectTransformationCalculator``
    (square, scaled): centred on ``centre``, side twice its distance to
    ``scale_point`` times ``scale``, turned so that the direction from centre to
    scale point is the crop's up (``target_angle`` 90 degrees, y flipped)."""
    dx = float(scale_point[0] - centre[0])
    dy = float(scale_point[1] - centre[1])
    size = 2.0 * math.hypot(dx, dy) * scale
    angle = wrap_angle(target_angle - math.atan2(-dy, dx))
    return Roi(float(centre[0]), float(centre[1]), size, angle)


def iou(a: Roi, b: Roi) -> float:
    """Overlap of the two regions' axis-aligned squares (intersection over union)."""
    ax0, ay0, ax1, ay1 = a.box()
    bx0, by0, bx1, by1 = b.box()
    w = max(0.0, min(ax1, bx1) - max(ax0, bx0))
    h = max(0.0, min(ay1, by1) - max(ay0, by0))
    inter = w * h
    union = a.size**2 + b.size**2 - inter
    return inter / union if union > 0 else 0.0
