"""Single-shot detector arithmetic for BlazePose's person detector: anchors,
box and keypoint decoding, weighted non-maximum suppression.

Written against MediaPipe's graph options for ``pose_detection.tflite``
(``pose_detection_cpu.pbtxt``: ``SsdAnchorsCalculator``,
``TensorsToDetectionsCalculator``, ``NonMaxSuppressionCalculator``), vectorised
with numpy instead of MediaPipe's per-box loops. Everything is in the
detector's normalised input coordinates (0..1 across the 224 x 224 tensor).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

F32 = NDArray[np.float32]


@dataclass(frozen=True)
class SsdOptions:
    """``SsdAnchorsCalculatorOptions`` and ``TensorsToDetectionsCalculatorOptions``
    of the pose detector (MediaPipe's values)."""

    input_size: int = 224
    strides: tuple[int, ...] = (8, 16, 32, 32, 32)
    #: anchors per grid cell per layer: one aspect ratio (1.0) plus the
    #: interpolated scale MediaPipe adds to every layer
    anchors_per_layer: int = 2
    anchor_offset: float = 0.5
    num_keypoints: int = 4
    #: raw box and keypoint offsets are in input pixels (x/y/w/h_scale 224)
    coord_scale: float = 224.0
    score_clip: float = 100.0


POSE_SSD = SsdOptions()


def ssd_anchors(opts: SsdOptions = POSE_SSD) -> F32:
    """Anchor centres ``(n, 2)`` (x, y), in the model's output order.

    With ``fixed_anchor_size`` every anchor is 1 x 1, so only centres matter.
    Consecutive layers of one stride share a grid (MediaPipe merges them),
    and a grid cell's anchors are consecutive: 28 x 28 x 2 + 14 x 14 x 2 +
    7 x 7 x 6 = 2254 for the pose detector."""
    out: list[F32] = []
    i = 0
    strides = opts.strides
    while i < len(strides):
        j = i
        while j < len(strides) and strides[j] == strides[i]:
            j += 1
        per_cell = (j - i) * opts.anchors_per_layer
        side = int(np.ceil(opts.input_size / strides[i]))
        c = (np.arange(side, dtype=np.float32) + np.float32(opts.anchor_offset)) / np.float32(side)
        ys, xs = np.meshgrid(c, c, indexing="ij")
        grid = np.stack([xs.ravel(), ys.ravel()], axis=1)
        out.append(np.repeat(grid, per_cell, axis=0))
        i = j
    return np.concatenate(out).astype(np.float32)


@dataclass(frozen=True)
class Candidates:
    """Decoded detections: ``boxes (n, 4)`` as x0, y0, x1, y1, ``keypoints
    (n, k, 2)``, ``scores (n,)``; normalised to the detector's input."""

    boxes: F32
    keypoints: F32
    scores: F32

    def __len__(self) -> int:
        return int(self.scores.shape[0])


def decode(raw_boxes: F32, raw_scores: F32, anchors: F32, min_score: float, opts: SsdOptions = POSE_SSD) -> Candidates:
    """The detector's two outputs (``(1, n, 4 + 2k)`` regressors, ``(1, n, 1)``
    logits) into candidates scoring at least ``min_score`` (after the
    sigmoid; logits are clipped to ``score_clip`` first, as MediaPipe does)."""
    reg = raw_boxes.reshape(anchors.shape[0], -1)
    logits = np.clip(raw_scores.reshape(-1).astype(np.float64), -opts.score_clip, opts.score_clip)
    scores = (1.0 / (1.0 + np.exp(-logits))).astype(np.float32)
    keep = np.nonzero(scores >= min_score)[0]
    reg = reg[keep] / np.float32(opts.coord_scale)
    a = anchors[keep]
    centre = reg[:, 0:2] + a
    half = reg[:, 2:4] * 0.5
    boxes = np.concatenate([centre - half, centre + half], axis=1)
    k = opts.num_keypoints
    kps = reg[:, 4 : 4 + 2 * k].reshape(-1, k, 2) + a[:, None, :]
    return Candidates(boxes.astype(np.float32), kps.astype(np.float32), scores[keep])


def box_iou(a: F32, b: F32) -> F32:
    """IoU of every box in ``a (n, 4)`` with every box in ``b (m, 4)``: ``(n, m)``."""
    lo = np.maximum(a[:, None, :2], b[None, :, :2])
    hi = np.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = np.prod(np.clip(hi - lo, 0.0, None), axis=2)
    area_a = np.prod(np.clip(a[:, 2:] - a[:, :2], 0.0, None), axis=1)
    area_b = np.prod(np.clip(b[:, 2:] - b[:, :2], 0.0, None), axis=1)
    union = area_a[:, None] + area_b[None, :] - inter
    out: F32 = np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0).astype(np.float32)
    return out


def weighted_nms(c: Candidates, min_iou: float = 0.3, max_out: int = 16) -> Candidates:
    """MediaPipe's ``WEIGHTED`` suppression: the best remaining candidate and
    all others overlapping it by more than ``min_iou`` become one detection
    whose box and keypoints are their score-weighted mean and whose score is
    the best one's."""
    order = np.argsort(-c.scores, kind="stable")
    left = order
    boxes: list[F32] = []
    kps: list[F32] = []
    scores: list[float] = []
    while left.size and len(scores) < max_out:
        best = left[0]
        iou = box_iou(c.boxes[best : best + 1], c.boxes[left])[0]
        group = left[iou > min_iou]
        if group.size == 0:  # a degenerate box (zero area) still stands for itself
            group = left[:1]
        w = c.scores[group][:, None]
        boxes.append((c.boxes[group] * w).sum(axis=0) / w.sum())
        kps.append((c.keypoints[group] * w[:, :, None]).sum(axis=0) / w.sum())
        scores.append(float(c.scores[best]))
        left = left[~np.isin(left, group)]
    if not scores:
        k = c.keypoints.shape[1] if c.keypoints.ndim == 3 else 0
        return Candidates(np.zeros((0, 4), np.float32), np.zeros((0, k, 2), np.float32), np.zeros(0, np.float32))
    return Candidates(
        np.stack(boxes).astype(np.float32), np.stack(kps).astype(np.float32), np.asarray(scores, np.float32)
    )
