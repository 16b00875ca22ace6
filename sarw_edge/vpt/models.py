"""From the hologram table to what VPT needs: a state and its loaded model
become a :class:`~sarw_edge.vpt.scene.VptHologram`.

Ray casters of model meshes are built once per model hash (in the model's
own frame) and shared by every hologram that shows the model; a hologram's
pose only moves the rays.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from sarw_edge.geometry import matrix_from_pose_msg
from sarw_edge.holograms.model import HologramModel
from sarw_edge.protocol.frames import HologramState
from sarw_edge.vpt.raycast import Backend, RayCaster, make_caster
from sarw_edge.vpt.scene import VptHologram, make_hologram


class CasterCache:
    """Model hash -> ray caster of the model mesh (model frame); LRU of ``capacity``."""

    def __init__(self, backend: Backend | str = Backend.AUTO, capacity: int = 256) -> None:
        self.backend = Backend(backend)
        self.capacity = capacity
        self.built = 0
        self._casters: OrderedDict[str, RayCaster] = OrderedDict()

    def get(self, model: HologramModel) -> RayCaster:
        c = self._casters.get(model.model_hash)
        if c is None:
            c = make_caster(model.vertices, model.faces, self.backend)
            self.built += 1
            self._casters[model.model_hash] = c
            while len(self._casters) > self.capacity:
                self._casters.popitem(last=False)
        else:
            self._casters.move_to_end(model.model_hash)
        return c


def hologram_from_state(
    state: HologramState, model: HologramModel, casters: CasterCache, samples: int = 64
) -> VptHologram:
    """``state.pose`` is ``T_map_model``; samples come from the model's cache
    (``samples`` of them, at least the model's minimum)."""
    T = matrix_from_pose_msg(state.pose)
    cloud = model.samples(count=samples)
    return make_hologram(
        state.hologram_id,
        T[:3, :3],
        T[:3, 3],
        np.asarray(model.sphere.center, dtype=np.float64),
        float(model.sphere.radius),
        np.asarray(cloud.points, dtype=np.float64),
        casters.get(model),
    )
