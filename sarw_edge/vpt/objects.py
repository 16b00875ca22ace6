"""Object-level VPT: what one human sees of each hologram, and at what cost.

For an eye at ``eye`` (3,) in ``map`` with head rotation ``R_map_head`` (3, 3)
(facing direction ``f = R[:, 0]``, the head frame's x axis), each hologram
gets (angles in radians):

* ``angle_center``: the angle between ``f`` and the direction to the centre of
  its circumscribed sphere;
* ``angle_sphere``: the angle between ``f`` and the nearest direction into that
  sphere, ``max(0, angle_center - asin(r / d))``; 0 when the eye is inside the
  sphere (``d <= r``) or looks into it;
* ``cost = angle_sphere / pi`` in [0, 1]: 0 straight ahead, 1 right behind the
  head. The paper's cost is proportional to the angle; occlusion is *not*
  folded into it but reported apart (``occluded``), so a planner can rank
  "occluded first, then highest cost" as the paper's robot does;
* ``visible_fraction``: the share of its surface samples (at most
  ``ObjectParams.samples``) whose segment from the eye is clear of the real
  surfaces (the static scene) and of every *other* hologram. Its own mesh does
  not count: samples on its far side are not "occluded";
* ``occluded = visible_fraction < ObjectParams.occluded_below`` (default 0.5:
  more than half hidden). ``occluded_below=1.0`` is the paper's strict rule,
  occluded as soon as any ray is blocked;
* ``in_fov``: its centre or any sample lies inside the headset FoV
  (geometric: occlusion does not clear it);
* ``distance``: eye to sphere centre, metres.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from sarw_edge.errors import GeometryError
from sarw_edge.protocol.frames import VptObject
from sarw_edge.vpt.fov import HOLOLENS1, Fov
from sarw_edge.vpt.raycast import FloatArray
from sarw_edge.vpt.scene import StaticScene, VptHologram, holograms_block


@dataclass(frozen=True)
class ObjectParams:
    """``samples``: rays per hologram (an even subset of its surface samples).
    ``occluded_below``: visible fraction under which a hologram is occluded.
    ``margin``: metres before a sample that a surface may lie without blocking
    its ray (a hologram resting on a table is not hidden by the table)."""

    samples: int = 64
    occluded_below: float = 0.5
    margin: float = 0.02


def check_eye(eye: ArrayLike, R_map_head: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """-> eye (3,), R (3, 3) float64, or :class:`GeometryError`."""
    e = np.asarray(eye, dtype=np.float64).reshape(-1)
    R = np.asarray(R_map_head, dtype=np.float64)
    if e.shape != (3,) or not np.all(np.isfinite(e)):
        raise GeometryError(f"eye: expected 3 finite values, got {e!r}", field="eye")
    if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-5):
        raise GeometryError("R_map_head: expected a (3, 3) rotation matrix", field="R_map_head")
    return e, R


def angles(
    eye: FloatArray, facing: FloatArray, centers: FloatArray, radii: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Angles to sphere centres and to the spheres -> (angle_center (H,),
    angle_sphere (H,)). ``facing`` (3,) unit, ``centers`` (H, 3), ``radii`` (H,)."""
    w = centers - eye
    dist = np.sqrt(np.einsum("ij,ij->i", w, w))
    cos = (w @ facing) / np.where(dist > 0.0, dist, 1.0)
    a_center = np.arccos(np.clip(cos, -1.0, 1.0))
    inside = dist <= radii
    half = np.arcsin(np.clip(radii / np.where(inside, 1.0, dist), 0.0, 1.0))
    a_sphere = np.where(inside, 0.0, np.maximum(a_center - half, 0.0))
    return a_center, a_sphere


def object_vpt(
    scene: StaticScene | None,
    eye: ArrayLike,
    R_map_head: ArrayLike,
    holograms: Sequence[VptHologram],
    fov: Fov = HOLOLENS1,
    params: ObjectParams = ObjectParams(),
) -> list[VptObject]:
    """Object-level VPT of one human for every hologram, in ``holograms`` order."""
    e, R = check_eye(eye, R_map_head)
    if not holograms:
        return []
    facing = R[:, 0]
    centers = np.stack([h.center for h in holograms])
    radii = np.array([h.radius for h in holograms])
    a_center, a_sphere = angles(e, facing, centers, radii)
    dist = np.linalg.norm(centers - e, axis=1)

    per = [h.samples(params.samples) for h in holograms]
    counts = np.array([len(s) for s in per])
    targets = np.concatenate(per)
    owner = np.repeat(np.arange(len(holograms)), counts)
    blocked = np.zeros(len(targets), dtype=bool)
    if scene is not None and not scene.is_empty:
        blocked = scene.caster.occluded(e, targets, params.margin)
    free = ~blocked
    if free.any():
        idx = np.flatnonzero(free)
        blocked[idx] = holograms_block(e, targets[idx], holograms, params.margin, owner[idx])
    visible = np.bincount(owner, weights=(~blocked).astype(np.float64), minlength=len(holograms)) / counts

    dirs_head = np.concatenate([centers, targets]) - e
    inside = fov.contains(dirs_head, R)
    in_fov = inside[: len(holograms)] | (
        np.bincount(owner, weights=inside[len(holograms) :], minlength=len(holograms)) > 0
    )

    return [
        VptObject(
            hologram_id=h.hologram_id,
            angle_center=float(a_center[i]),
            angle_sphere=float(a_sphere[i]),
            cost=float(a_sphere[i] / math.pi),
            visible_fraction=float(visible[i]),
            occluded=bool(visible[i] < params.occluded_below),
            in_fov=bool(in_fov[i]),
            distance=float(dist[i]),
        )
        for i, h in enumerate(holograms)
    ]
