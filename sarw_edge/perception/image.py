"""Augmented images (paper III-B, 2D): holograms projected into a robot's
colour image, ``P_s = M_p P_c`` with OpenCV's distortion, drawn solid by
splatting their dense cached samples with a z-buffer, and hidden where the
robot's registered depth image sees a real surface in front.

Each sample covers a square of ``2 r + 1`` pixels, ``r`` from its footprint
``fx * spacing / z`` (so a near hologram has no holes and a far one costs
little); all samples of all holograms and all their splat offsets are
candidates; the nearest candidate of each pixel wins (``np.minimum.at`` on a
z-buffer of 32-bit keys, quantised depth above the sample's index, so the
winner is read from the buffer itself), and is then hidden when the real depth there is known and
nearer than ``z - depth_tolerance`` (testing the nearest candidate is testing
them all). Loops run over splat offsets (at most ``(2 max_radius + 1)^2``),
never over points.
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
    #: drop samples whose face looks away from the camera (closed meshes: the
    #: front surface hides them anyway; the headset renders back faces culled too)
    cull_back_faces: bool = True


@dataclass(frozen=True, eq=False)
class AugmentedImage:
    """``image`` (h, w, 3) uint8 in the input's channel order; ``labels`` (h, w)
    uint16 (0 none, ``i`` for ``label_ids[i - 1]``); ``drawn`` pixels per label."""

    image: NDArray[np.uint8]
    labels: NDArray[np.uint16]
    label_ids: list[str]
    drawn: NDArray[np.int64]


def _stack(
    placed: Sequence[PlacedHologram], cull: bool
) -> tuple[NDArray[np.float32], NDArray[np.uint8], NDArray[np.uint16], NDArray[np.float32], NDArray[np.bool_]]:
    """All samples in the camera frame, colours, labels, per-sample spacing,
    and which face the camera (all, without ``cull``)."""
    if not placed:
        return (
            np.zeros((0, 3), np.float32),
            np.zeros((0, 3), np.uint8),
            np.zeros(0, np.uint16),
            np.zeros(0, np.float32),
            np.zeros(0, np.bool_),
        )
    pts = np.concatenate([p.points_in_camera() for p in placed])
    if cull:
        nrm = np.concatenate([p.normals_in_camera() for p in placed])
        # facing the camera (at the origin): n . p < 0; a margin (0.1 z) keeps the silhouette
        facing = np.einsum("ij,ij->i", nrm, pts) < np.float32(0.1) * pts[:, 2]
    else:
        facing = np.ones(len(pts), np.bool_)
    cols = np.concatenate([p.samples.colors for p in placed])
    sizes = [len(p.samples) for p in placed]
    labels = np.repeat(np.arange(1, len(placed) + 1, dtype=np.uint16), sizes)
    spacing = np.repeat(np.array([p.samples.spacing for p in placed], np.float32), sizes)
    return pts, cols, labels, spacing, facing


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
    pts, cols, labs, spacing, facing = _stack(placed, params.cull_back_faces)
    z32 = pts[:, 2]
    front = (z32 > params.near) & facing
    if not front.any():
        return AugmentedImage(out, labels, [p.hologram_id for p in placed], drawn[1:])
    uv, _ = camera.project(pts)
    uv = np.nan_to_num(uv, nan=-1e6, posinf=-1e6, neginf=-1e6)
    ui = np.floor(np.clip(uv[:, 0], -1e6, 1e6) + 0.5).astype(np.int64)
    vi = np.floor(np.clip(uv[:, 1], -1e6, 1e6) + 0.5).astype(np.int64)
    with np.errstate(divide="ignore", invalid="ignore"):
        foot = np.where(front, camera.fx * spacing / z32, 0.0)
    radius = np.clip(np.ceil((params.coverage * foot - 1.0) / 2.0), 0, params.max_radius).astype(np.int64)
    # keep samples in front whose splat touches the image, largest splats
    # first (so "radius >= r" is a prefix)
    on = front & (ui + radius >= 0) & (ui - radius < w) & (vi + radius >= 0) & (vi - radius < h)
    sel = np.flatnonzero(on)
    if sel.size == 0:
        return AugmentedImage(out, labels, [p.hologram_id for p in placed], drawn[1:])
    order = sel[np.argsort(-radius[sel], kind="stable")]
    radius = radius[order]
    zo = z32[order]
    # the z-buffer covers only the samples' bounding box, padded by their
    # largest splat (so every candidate lands in it without bounds checks)
    pad = int(radius[0])
    us, vs = ui[order], vi[order]
    u0, v0 = int(us.min()) - pad, int(vs.min()) - pad
    wp = int(us.max()) + pad - u0 + 1
    hp = int(vs.max()) + pad - v0 + 1
    base = ((vs - v0) * wp + (us - u0)).astype(np.int32)
    n_at_least = np.searchsorted(-radius, -np.arange(params.max_radius + 1), side="right")
    rmax = int(radius[0])
    # z-buffer of 32-bit keys: the depth quantised over the samples' range in
    # the high bits, the sample's position in the order in the low bits; the
    # minimum key is the nearest sample, and names it (depth steps of
    # (z_max - z_min) / 2^(32 - bits), under 2 mm for a 5 m range and a
    # million samples)
    bits = max(1, int(radius.size - 1).bit_length())
    levels = (1 << (32 - bits)) - 1
    z_lo, z_hi = float(zo.min()), float(zo.max())
    scale = levels / (z_hi - z_lo) if z_hi > z_lo else 0.0
    zq = np.minimum((zo.astype(np.float64) - z_lo) * scale, levels).astype(np.uint32)
    key = (zq << np.uint32(bits)) | np.arange(radius.size, dtype=np.uint32)
    pieces_pix: list[NDArray[np.int32]] = []
    pieces_key: list[NDArray[np.uint32]] = []
    for dy in range(-rmax, rmax + 1):  # a loop over splat offsets, vectorised over samples
        for dx in range(-rmax, rmax + 1):
            k = int(n_at_least[max(abs(dx), abs(dy))])
            pieces_pix.append(base[:k] + np.int32(dy * wp + dx))
            pieces_key.append(key[:k])
    empty = np.iinfo(np.uint32).max
    zbuf = np.full(hp * wp, empty, np.uint32)
    np.minimum.at(zbuf, np.concatenate(pieces_pix), np.concatenate(pieces_key))
    pix = np.flatnonzero(zbuf != empty)
    idx = order[(zbuf[pix] & np.uint32((1 << bits) - 1)).astype(np.int64)]  # indices into pts, cols, labs
    # back to image pixels; off-image candidates go
    pv, pu = np.divmod(pix, wp)
    pv += v0
    pu += u0
    inside = (pu >= 0) & (pu < w) & (pv >= 0) & (pv < h)
    flat = (pv[inside] * w + pu[inside]).astype(np.int64)
    idx = idx[inside]
    if depth_m is not None:
        # the depth test on the nearest candidate of each pixel is the test on
        # all: a real surface in front of it is in front of the farther ones too
        real = np.asarray(depth_m, dtype=np.float32).reshape(-1)[flat]
        hidden = (real > 0.0) & (real < z32[idx] - np.float32(params.depth_tolerance))
        flat, idx = flat[~hidden], idx[~hidden]
    c = cols[idx]
    out.reshape(-1, 3)[flat] = c[:, ::-1] if bgr else c
    won = labs[idx]
    labels.reshape(-1)[flat] = won
    drawn = np.bincount(won, minlength=len(placed) + 1).astype(np.int64)
    return AugmentedImage(out, labels, [p.hologram_id for p in placed], drawn[1:])
