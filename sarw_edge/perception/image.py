"""Augmented images (paper III-B, 2D): holograms projected into a robot's
colour image, ``P_s = M_p P_c`` with OpenCV's distortion, drawn solid by
splatting their dense cached samples with a z-buffer, and hidden where the
robot's registered depth image sees a real surface in front.

Each sample covers a square of ``2 r + 1`` pixels, ``r`` from its footprint
``fx * spacing / z`` (so a near hologram has no holes and a far one costs
little); all samples of all holograms and all their splat offsets are
candidates; a candidate survives the depth test when the real depth there is
missing or not nearer than ``z - depth_tolerance``; the nearest surviving
candidate of each pixel wins (``np.minimum.at`` on the z-buffer). Loops run
over splat offsets (at most ``(2 max_radius + 1)^2``), never over points.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sarw_edge.errors import ValidationError
from sarw_edge.geometry.camera import PinholeCamera
from sarw_edge.perception.scene import PlacedHologram


@dataclass(frozen=True)
class SplatParams:
    near: float = 0.05  # metres: samples nearer than this are dropped
    max_radius: int = 4  # pixels
    # splat side over the sample footprint: a pixel stays empty with chance
    # about exp(-coverage^2) (random samples), 0.8% at 2.2
    coverage: float = 2.2
    depth_tolerance: float = 0.03  # metres: a real surface this close behind does not hide


@dataclass(frozen=True, eq=False)
class AugmentedImage:
    """``image`` (h, w, 3) uint8 in the input's channel order; ``labels`` (h, w)
    uint16 (0 none, ``i`` for ``label_ids[i - 1]``); ``drawn`` pixels per label."""

    image: NDArray[np.uint8]
    labels: NDArray[np.uint16]
    label_ids: list[str]
    drawn: NDArray[np.int64]


def _stack(
    placed: Sequence[PlacedHologram],
) -> tuple[NDArray[np.float32], NDArray[np.uint8], NDArray[np.uint16], NDArray[np.float32]]:
    """All samples in the camera frame, colours, labels and per-sample spacing."""
    if not placed:
        return (
            np.zeros((0, 3), np.float32),
            np.zeros((0, 3), np.uint8),
            np.zeros(0, np.uint16),
            np.zeros(0, np.float32),
        )
    pts = np.concatenate([p.points_in_camera() for p in placed])
    cols = np.concatenate([p.samples.colors for p in placed])
    labels = np.concatenate([np.full(len(p.samples), i, np.uint16) for i, p in enumerate(placed, start=1)])
    spacing = np.concatenate([np.full(len(p.samples), p.samples.spacing, np.float32) for p in placed])
    return pts, cols, labels, spacing


def project_holograms(
    placed: Sequence[PlacedHologram],
    camera: PinholeCamera,
    image: NDArray[np.uint8] | None = None,
    depth_m: NDArray[np.floating] | None = None,
    params: SplatParams = SplatParams(),
    bgr: bool = False,
) -> AugmentedImage:
    """Draw ``placed`` (poses in the camera's optical frame) into ``image``
    ((h, w, 3) uint8, a copy is drawn on; ``None``: black) with the depth test
    against ``depth_m`` ((h, w) metres, 0 or NaN where unknown; ``None``: no
    test). ``bgr``: the image's channels are BGR (hologram colours are RGB)."""
    h, w = camera.height, camera.width
    if image is not None and image.shape != (h, w, 3):
        raise ValidationError("image", f"shape ({h}, {w}, 3) to match the camera", image.shape)
    if depth_m is not None and depth_m.shape != (h, w):
        raise ValidationError("depth", f"shape ({h}, {w}) registered to the colour camera", depth_m.shape)
    out = np.zeros((h, w, 3), np.uint8) if image is None else image.copy()
    labels = np.zeros((h, w), np.uint16)
    drawn = np.zeros(len(placed) + 1, np.int64)
    pts, cols, labs, spacing = _stack(placed)
    front = pts[:, 2] > params.near
    if not front.any():
        return AugmentedImage(out, labels, [p.hologram_id for p in placed], drawn[1:])
    pts, cols, labs, spacing = pts[front], cols[front], labs[front], spacing[front]
    uv, z = camera.project(pts)
    ui = np.floor(uv[:, 0] + 0.5).astype(np.int64)
    vi = np.floor(uv[:, 1] + 0.5).astype(np.int64)
    z32 = z.astype(np.float32)
    foot = camera.fx * spacing / z32
    radius = np.clip(np.ceil((params.coverage * foot - 1.0) / 2.0), 0, params.max_radius).astype(np.int64)
    # drop samples whose whole splat is off the image
    on = (ui + radius >= 0) & (ui - radius < w) & (vi + radius >= 0) & (vi - radius < h)
    ui, vi, z32, cols, labs, radius = ui[on], vi[on], z32[on], cols[on], labs[on], radius[on]
    cand_pix: list[NDArray[np.int64]] = []
    cand_idx: list[NDArray[np.int64]] = []
    rmax = int(radius.max()) if radius.size else 0
    for dy in range(-rmax, rmax + 1):  # a loop over splat offsets, vectorised over samples
        for dx in range(-rmax, rmax + 1):
            r_need = max(abs(dx), abs(dy))
            sel = np.flatnonzero(radius >= r_need) if r_need else np.arange(radius.size)
            u = ui[sel] + dx
            v = vi[sel] + dy
            ok = (u >= 0) & (u < w) & (v >= 0) & (v < h)
            cand_pix.append(v[ok] * w + u[ok])
            cand_idx.append(sel[ok])
    pix = np.concatenate(cand_pix) if cand_pix else np.zeros(0, np.int64)
    idx = np.concatenate(cand_idx) if cand_idx else np.zeros(0, np.int64)
    zc = z32[idx]
    if depth_m is not None:
        real = depth_m.reshape(-1)[pix]
        visible = ~(np.isfinite(real) & (real > 0.0) & (real < zc - params.depth_tolerance))
        pix, idx, zc = pix[visible], idx[visible], zc[visible]
    zbuf = np.full(h * w, np.inf, np.float32)
    np.minimum.at(zbuf, pix, zc)
    win = zbuf[pix] == zc
    pix, idx = pix[win], idx[win]
    c = cols[idx]
    out.reshape(-1, 3)[pix] = c[:, ::-1] if bgr else c
    flat_labels = labels.reshape(-1)
    flat_labels[pix] = labs[idx]
    drawn = np.bincount(flat_labels, minlength=len(placed) + 1).astype(np.int64)
    return AugmentedImage(out, labels, [p.hologram_id for p in placed], drawn[1:])
