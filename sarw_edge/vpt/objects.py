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
from numpy.typing import ArrayLike, NDArray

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


def _visible(
    scene: StaticScene | None,
    e: FloatArray,
    holograms: Sequence[VptHologram],
    rows: NDArray[np.int64],
    params: ObjectParams,
) -> FloatArray:
    """The visible fraction of the holograms ``rows`` (indices into
    ``holograms``), every hologram a possible occluder -> (len(rows),)."""
    per = [holograms[int(i)].samples(params.samples) for i in rows]
    counts = np.array([len(x) for x in per])
    targets = np.concatenate(per)
    owner = np.repeat(rows, counts)
    blocked = np.zeros(len(targets), dtype=bool)
    if scene is not None and not scene.is_empty:
        blocked = scene.caster.occluded(e, targets, params.margin)
    free = ~blocked
    if free.any():
        idx = np.flatnonzero(free)
        blocked[idx] = holograms_block(e, targets[idx], holograms, params.margin, owner[idx])
    local = np.repeat(np.arange(len(rows)), counts)
    out: FloatArray = np.bincount(local, weights=(~blocked).astype(np.float64), minlength=len(rows)) / counts
    return out


def _objects(
    e: FloatArray,
    R: FloatArray,
    holograms: Sequence[VptHologram],
    visible: FloatArray,
    fov: Fov,
    params: ObjectParams,
) -> list[VptObject]:
    """The rows, from the visible fractions and the head's pose."""
    facing = R[:, 0]
    centers = np.stack([h.center for h in holograms])
    radii = np.array([h.radius for h in holograms])
    a_center, a_sphere = angles(e, facing, centers, radii)
    dist = np.linalg.norm(centers - e, axis=1)
    per = [h.samples(params.samples) for h in holograms]
    counts = np.array([len(x) for x in per])
    owner = np.repeat(np.arange(len(holograms)), counts)
    dirs_head = np.concatenate([centers, *per]) - e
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
    visible = _visible(scene, e, holograms, np.arange(len(holograms)), params)
    return _objects(e, R, holograms, visible, fov, params)


def _cones(e: FloatArray, holograms: Sequence[VptHologram]) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Per hologram as the eye sees it: unit direction (H, 3), angular radius
    (H,), nearest and farthest distance of its sphere (H,)."""
    c = np.stack([h.center for h in holograms]) - e
    r = np.array([h.radius for h in holograms])
    d = np.linalg.norm(c, axis=1)
    unit = c / np.where(d > 0.0, d, 1.0)[:, None]
    half = np.where(d > r, np.arcsin(np.clip(r / np.where(d > 0.0, d, 1.0), 0.0, 1.0)), math.pi)
    return unit, half, d - r, d + r


class IncrementalObjects:
    """:func:`object_vpt` for one human, recomputing what changed only.

    The costly part of a row is its visibility (rays from the eye to the
    hologram's samples against the real surfaces and the other holograms);
    it depends on the eye's position and the holograms' poses, not on where
    the head looks. So a head that turns recomputes angles and FoV only; a
    hologram that moves (a different :class:`VptHologram` object: callers
    keep the same object while a hologram's pose and model stay) recomputes
    its own visibility and that of the holograms it may hide or have hidden:
    those whose cone from the eye overlaps its cone, old or new, and that
    are not wholly in front of it. Anything else (the eye moved, another
    scene, ``params``) recomputes everything. The result equals
    :func:`object_vpt`'s.
    """

    def __init__(self) -> None:
        self._eye: bytes | None = None
        self._scene: StaticScene | None = None
        self._holos: dict[str, VptHologram] = {}
        self._visible: dict[str, float] = {}
        self.full = 0
        self.partial = 0
        self.rows_computed = 0

    def update(
        self,
        scene: StaticScene | None,
        eye: ArrayLike,
        R_map_head: ArrayLike,
        holograms: Sequence[VptHologram],
        fov: Fov = HOLOLENS1,
        params: ObjectParams = ObjectParams(),
    ) -> list[VptObject]:
        e, R = check_eye(eye, R_map_head)
        if not holograms:
            self._eye, self._scene, self._holos, self._visible = e.tobytes(), scene, {}, {}
            return []
        ids = [h.hologram_id for h in holograms]
        same = self._eye == e.tobytes() and self._scene is scene and len(set(ids)) == len(ids)
        if same:
            rows = self._affected(e, holograms)
        else:
            rows = np.arange(len(holograms))
        if len(rows):
            vis = _visible(scene, e, holograms, rows, params)
            for i, v in zip(rows, vis, strict=True):
                self._visible[ids[int(i)]] = float(v)
        if same:
            self.partial += 1
        else:
            self.full += 1
        self.rows_computed += len(rows)
        self._eye, self._scene = e.tobytes(), scene
        self._holos = dict(zip(ids, holograms, strict=True))
        self._visible = {h: self._visible[h] for h in ids}
        visible = np.array([self._visible[h] for h in ids])
        return _objects(e, R, holograms, visible, fov, params)

    def _affected(self, e: FloatArray, holograms: Sequence[VptHologram]) -> NDArray[np.int64]:
        """Rows whose visibility may differ from last time (the eye unchanged)."""
        changed = [i for i, h in enumerate(holograms) if self._holos.get(h.hologram_id) is not h]
        present = {h.hologram_id for h in holograms}
        gone = [h for hid, h in self._holos.items() if hid not in present]
        was = [self._holos[hid] for hid in (holograms[i].hologram_id for i in changed) if hid in self._holos]
        movers = [holograms[i] for i in changed] + was + gone
        if not movers:
            return np.zeros(0, dtype=np.int64)
        unit, half, _, far = _cones(e, holograms)
        m_unit, m_half, m_near, _ = _cones(e, movers)
        cos = np.clip(unit @ m_unit.T, -1.0, 1.0)  # (H, M)
        overlap = np.arccos(cos) <= half[:, None] + m_half[None, :] + 1e-6
        behind = m_near[None, :] <= far[:, None]  # a mover not wholly beyond the row's sphere
        hit: NDArray[np.bool_] = np.asarray((overlap & behind).any(axis=1))
        hit[changed] = True
        return np.flatnonzero(hit)
