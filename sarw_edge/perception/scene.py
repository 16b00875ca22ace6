"""Holograms placed in a sensor frame: which samples, under which transform.

``T_cam_model = T_cam_map @ T_map_model`` for every live hologram state whose
model is loaded; the label table is the order of the placed list (sorted by
hologram id, so it is stable from frame to frame): label ``i`` (1-based) is
``placed[i - 1]``.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from sarw_edge.geometry.transforms import matrix_from_pose_msg
from sarw_edge.holograms.model import HologramModel
from sarw_edge.holograms.sampling import SampleCloud
from sarw_edge.protocol.frames import HologramState

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class PlacedHologram:
    """One hologram's cached samples and where they are: ``T_cam_model`` (4, 4)."""

    hologram_id: str
    T_cam_model: Array
    samples: SampleCloud

    def points_in_camera(self) -> NDArray[np.float32]:
        """The samples in the camera frame, (k, 3) float32."""
        R = self.T_cam_model[:3, :3].astype(np.float32)
        t = self.T_cam_model[:3, 3].astype(np.float32)
        out: NDArray[np.float32] = self.samples.points @ R.T
        out += t
        return out

    def normals_in_camera(self) -> NDArray[np.float32]:
        """The samples' unit normals in the camera frame, (k, 3) float32."""
        out: NDArray[np.float32] = self.samples.normals @ self.T_cam_model[:3, :3].astype(np.float32).T
        return out


class ModelSource(Protocol):
    """Models by hash: a ``dict`` or a :class:`~sarw_edge.holograms.cache.ModelCache`."""

    def get(self, key: str, /) -> HologramModel | None: ...


@dataclass(frozen=True)
class SampleSpec:
    """How to sample models: a fixed ``count`` per model, else ``density`` per m^2."""

    density: float = 100_000.0
    count: int = 0

    def of(self, model: HologramModel) -> SampleCloud:
        return model.samples(count=self.count) if self.count > 0 else model.samples(density=self.density)


def place_holograms(
    states: Iterable[HologramState],
    models: ModelSource,
    T_cam_map: Array,
    spec: SampleSpec = SampleSpec(),
) -> tuple[list[PlacedHologram], list[str]]:
    """``(placed, missing_model_hashes)``: every state not removed whose model
    is in ``models`` (by hash), sorted by hologram id; the hashes not loaded."""
    placed: list[PlacedHologram] = []
    missing: list[str] = []
    for s in sorted(states, key=lambda s: s.hologram_id):
        if s.removed:
            continue
        model = models.get(s.model_hash)
        if model is None:
            missing.append(s.model_hash)
            continue
        placed.append(PlacedHologram(s.hologram_id, T_cam_map @ matrix_from_pose_msg(s.pose), spec.of(model)))
    return placed, missing
