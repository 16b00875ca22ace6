"""When may a robot take a hologram? The paper's interaction rule (section III-D).

Ground robot: the circumscribed spheres of the robot and of the hologram's
mesh, each enlarged by ``enlarge`` (20%), projected onto the floor (the xy
plane of ``map``) as circles; the robot may claim when the circles
intersect::

    |c_robot_xy - c_holo_xy| <= (1 + enlarge) * (r_robot + r_holo)

Manipulator: a 3D check with python-fcl between the end effector's geometry
(a sphere, box or capsule in the end-effector frame) and the hologram's mesh
(a BVH, built once per model hash); optionally within ``margin`` metres.

Poses are ``T_map_<thing>`` (4, 4) or protocol :class:`Pose`; sphere centres
are in the frame of their mesh (the model's frame for a hologram).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import fcl
import numpy as np
from numpy.typing import ArrayLike, NDArray

from sarw_edge.errors import GeometryError
from sarw_edge.geometry.transforms import transform_points
from sarw_edge.manipulation.carry import as_matrix
from sarw_edge.protocol.frames import Pose

DEFAULT_ENLARGE = 0.2


def _check_enlarge(enlarge: float) -> None:
    if not enlarge >= 0.0:
        raise GeometryError(f"enlarge: expected >= 0, got {enlarge}", field="enlarge")


def floor_circles_touch(
    robot_center: ArrayLike,
    robot_radius: float,
    centers: ArrayLike,
    radii: ArrayLike,
    enlarge: float = DEFAULT_ENLARGE,
) -> NDArray[np.bool_]:
    """Whether the robot's floor circle meets each hologram's.

    ``robot_center`` (3,) in map, ``centers`` (n, 3) sphere centres in map,
    ``radii`` (n,) their radii (not enlarged). Returns (n,) bool.
    """
    _check_enlarge(enlarge)
    rc = np.asarray(robot_center, dtype=np.float64).reshape(3)
    c = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
    r = np.asarray(radii, dtype=np.float64).reshape(-1)
    if r.shape[0] != c.shape[0]:
        raise GeometryError(f"radii: expected {c.shape[0]} values (one per centre), got {r.shape[0]}", field="radii")
    d = np.hypot(c[:, 0] - rc[0], c[:, 1] - rc[1])
    out: NDArray[np.bool_] = d <= (1.0 + enlarge) * (float(robot_radius) + r)
    return out


def sphere_centers_in_map(T_map_holos: ArrayLike, centers_model: ArrayLike) -> NDArray[np.float64]:
    """Sphere centres in map: ``T_map_holo[i] @ c_model[i]``; ``(n, 4, 4)``, ``(n, 3)`` -> ``(n, 3)``."""
    T = np.asarray(T_map_holos, dtype=np.float64).reshape(-1, 4, 4)
    c = np.asarray(centers_model, dtype=np.float64).reshape(-1, 3)
    out: NDArray[np.float64] = np.einsum("nij,nj->ni", T[:, :3, :3], c) + T[:, :3, 3]
    return out


@dataclass(frozen=True)
class GroundRule:
    """The floor-circle rule of one ground robot: its circumscribed sphere
    (``center`` in ``base_link``, ``radius``) and the enlargement."""

    radius: float
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    enlarge: float = DEFAULT_ENLARGE

    def reachable(
        self,
        T_map_base: ArrayLike | Pose,
        T_map_holos: ArrayLike,
        centers_model: ArrayLike,
        radii: ArrayLike,
    ) -> NDArray[np.bool_]:
        """(n,) bool: which holograms (poses (n, 4, 4), model-frame sphere
        centres (n, 3), radii (n,)) the robot may claim from ``T_map_base``."""
        T = as_matrix(T_map_base, "T_map_base")
        rc = transform_points(T, np.asarray(self.center, dtype=np.float64)).reshape(-1, 3)[0]
        return floor_circles_touch(
            rc, self.radius, sphere_centers_in_map(T_map_holos, centers_model), radii, self.enlarge
        )


def _fcl_transform(T: NDArray[np.float64]) -> fcl.Transform:
    return fcl.Transform(T[:3, :3].copy(), T[:3, 3].copy())


@dataclass(frozen=True)
class EndEffector:
    """The end effector's collision geometry in its own frame: ``kind`` one of
    ``sphere`` (``size`` = (radius,)), ``box`` (full extents x, y, z) or
    ``capsule`` (radius, length along z); ``offset`` its pose in the
    end-effector frame."""

    kind: str = "sphere"
    size: tuple[float, ...] = (0.05,)
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def geometry(self) -> fcl.CollisionGeometry:
        s = self.size
        if any(not v > 0 for v in s):
            raise GeometryError(f"end effector size: expected positive values, got {s}", field="size")
        if self.kind == "sphere" and len(s) == 1:
            return fcl.Sphere(s[0])
        if self.kind == "box" and len(s) == 3:
            return fcl.Box(*s)
        if self.kind == "capsule" and len(s) == 2:
            return fcl.Capsule(s[0], s[1])
        raise GeometryError(
            f"end effector: expected sphere (r), box (x, y, z) or capsule (r, length), got {self.kind} {s}",
            field="kind",
        )


class ManipulatorReach:
    """The 3D rule of a manipulator: does the end effector touch the hologram's mesh?"""

    def __init__(self, effector: EndEffector | None = None, margin: float = 0.0, capacity: int = 64) -> None:
        if margin < 0:
            raise GeometryError(f"margin: expected >= 0, got {margin}", field="margin")
        self.effector = effector or EndEffector()
        self.margin = margin
        self.capacity = capacity
        self._ee = self.effector.geometry()
        self._ee_offset = np.eye(4)
        self._ee_offset[:3, 3] = self.effector.offset
        self._bvh: dict[str, fcl.BVHModel] = {}

    def mesh(self, model_hash: str, vertices: ArrayLike, faces: ArrayLike) -> fcl.BVHModel:
        """The BVH of a model (built once per hash). ``vertices`` (n, 3), ``faces`` (m, 3)."""
        bvh = self._bvh.get(model_hash)
        if bvh is None:
            v = np.ascontiguousarray(np.asarray(vertices, dtype=np.float64).reshape(-1, 3))
            f = np.ascontiguousarray(np.asarray(faces, dtype=np.int64).reshape(-1, 3)).astype(np.int32)
            if len(f) == 0:
                raise GeometryError("faces: expected at least one triangle, got 0", field="faces")
            bvh = fcl.BVHModel()
            bvh.beginModel(len(v), len(f))
            bvh.addSubModel(v, f)
            bvh.endModel()
            if len(self._bvh) >= self.capacity:
                del self._bvh[next(iter(self._bvh))]
            self._bvh[model_hash] = bvh
        return bvh

    def touches(
        self,
        T_map_ee: ArrayLike | Pose,
        T_map_holo: ArrayLike | Pose,
        model_hash: str,
        vertices: ArrayLike,
        faces: ArrayLike,
    ) -> bool:
        """Whether the end effector at ``T_map_ee`` touches (or is within
        ``margin`` of) the mesh of the hologram at ``T_map_holo``."""
        Te = as_matrix(T_map_ee, "T_map_ee") @ self._ee_offset
        Th = as_matrix(T_map_holo, "T_map_holo")
        a = fcl.CollisionObject(self._ee, _fcl_transform(Te))
        b = fcl.CollisionObject(self.mesh(model_hash, vertices, faces), _fcl_transform(Th))
        if fcl.collide(a, b, fcl.CollisionRequest(), fcl.CollisionResult()) > 0:
            return True
        if self.margin <= 0:
            return False
        d = fcl.distance(a, b, fcl.DistanceRequest(), fcl.DistanceResult())
        return bool(d <= self.margin)

    def touching(
        self,
        T_map_ee: ArrayLike | Pose,
        holograms: Sequence[tuple[str, ArrayLike | Pose, str, ArrayLike, ArrayLike]],
    ) -> list[str]:
        """Ids of the holograms ``(id, T_map_holo, model_hash, vertices, faces)`` touched."""
        return [hid for hid, T, mh, v, f in holograms if self.touches(T_map_ee, T, mh, v, f)]
