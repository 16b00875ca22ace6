"""Augmented point clouds (paper III-B, 3D): a sensor cloud plus every
hologram's cached samples in the sensor frame, with colours and labels.

Labels: 0 for real points, ``i`` for ``label_ids[i - 1]``. Output arrays are
allocated once and filled by slices; nothing loops over points.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sarw_edge.errors import ValidationError
from sarw_edge.perception.scene import PlacedHologram

#: colour given to real points of a cloud that came without colours
REAL_COLOR = (128, 128, 128)


@dataclass(frozen=True, eq=False)
class AugmentedCloud:
    """``points`` (n + m, 3) float32, ``colors`` (n + m, 3) uint8, ``labels`` (n + m,) uint16."""

    points: NDArray[np.float32]
    colors: NDArray[np.uint8]
    labels: NDArray[np.uint16]
    label_ids: list[str]

    @property
    def real_count(self) -> int:
        return int(np.count_nonzero(self.labels == 0))


def augment_cloud(
    points: NDArray[np.float32],
    colors: NDArray[np.uint8] | None,
    placed: Sequence[PlacedHologram],
) -> AugmentedCloud:
    """The real cloud ``points`` (n, 3) (colours (n, 3) or empty/None) with the
    placed holograms' samples appended, all in the cloud's frame."""
    pts = np.asarray(points)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValidationError("points", "shape (n, 3)", pts.shape)
    n = pts.shape[0]
    has_colors = colors is not None and len(colors) > 0
    if has_colors and colors is not None and colors.shape != (n, 3):
        raise ValidationError("colors", f"shape ({n}, 3) or empty", colors.shape)
    sizes = [len(p.samples) for p in placed]
    total = n + sum(sizes)
    out_p = np.empty((total, 3), dtype=np.float32)
    out_c = np.empty((total, 3), dtype=np.uint8)
    out_l = np.zeros(total, dtype=np.uint16)
    out_p[:n] = pts
    if has_colors and colors is not None:
        out_c[:n] = colors
    else:
        out_c[:n] = REAL_COLOR
    at = n
    for i, (p, k) in enumerate(zip(placed, sizes, strict=True), start=1):  # one slice per hologram
        R = p.T_cam_model[:3, :3].astype(np.float32)
        np.matmul(p.samples.points, R.T, out=out_p[at : at + k])
        out_p[at : at + k] += p.T_cam_model[:3, 3].astype(np.float32)
        out_c[at : at + k] = p.samples.colors
        out_l[at : at + k] = i
        at += k
    return AugmentedCloud(out_p, out_c, out_l, [p.hologram_id for p in placed])
