"""Area-weighted surface sampling with colours (after PCL's mesh sampling, as
in the paper): faces drawn with probability proportional to their area, points
uniform on each face (the square-root barycentric trick), colours from the
face or interpolated from the vertices. Vectorised; done once per model."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True, eq=False)
class SampleCloud:
    """Samples of a model's surface, in the model frame.

    ``points`` (k, 3) float32, ``colors`` (k, 3) uint8, ``normals`` (k, 3)
    float32 (unit, from the face winding), ``spacing`` the mean distance
    between neighbouring samples (m), ``sqrt(area / k)``.
    """

    points: NDArray[np.float32]
    colors: NDArray[np.uint8]
    normals: NDArray[np.float32]
    spacing: float

    def __len__(self) -> int:
        return int(self.points.shape[0])


def sample_surface(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    vertex_colors: NDArray[np.uint8],
    face_colors: NDArray[np.uint8] | None,
    count: int,
    rng: np.random.Generator,
) -> SampleCloud:
    """``count`` samples of the mesh ``vertices`` (n, 3), ``faces`` (m, 3)."""
    tri = vertices[faces]  # (m, 3, 3)
    e1 = tri[:, 1] - tri[:, 0]
    e2 = tri[:, 2] - tri[:, 0]
    cross = np.cross(e1, e2)
    dbl = np.linalg.norm(cross, axis=1)
    area = float(0.5 * dbl.sum())
    cdf = np.cumsum(dbl)
    cdf /= cdf[-1]
    idx = np.searchsorted(cdf, rng.random(count), side="right")
    idx = np.minimum(idx, len(faces) - 1)
    r1 = np.sqrt(rng.random(count))
    r2 = rng.random(count)
    b0 = 1.0 - r1
    b1 = r1 * (1.0 - r2)
    b2 = r1 * r2
    t = tri[idx]
    pts = b0[:, None] * t[:, 0] + b1[:, None] * t[:, 1] + b2[:, None] * t[:, 2]
    if face_colors is not None:
        cols = face_colors[idx]
    else:
        vc = vertex_colors[faces[idx]].astype(np.float64)  # (k, 3, 3)
        cols = np.clip(np.rint(b0[:, None] * vc[:, 0] + b1[:, None] * vc[:, 1] + b2[:, None] * vc[:, 2]), 0, 255)
    with np.errstate(invalid="ignore", divide="ignore"):
        nrm = cross[idx] / dbl[idx, None]
    nrm = np.nan_to_num(nrm)
    return SampleCloud(
        points=np.ascontiguousarray(pts, dtype=np.float32),
        colors=np.ascontiguousarray(cols, dtype=np.uint8),
        normals=np.ascontiguousarray(nrm, dtype=np.float32),
        spacing=float(np.sqrt(area / max(count, 1))),
    )
