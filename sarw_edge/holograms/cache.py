"""A cache of loaded models keyed by content hash (least recently used out).

Nodes fetch a model's bytes once (the coordinator's ``model/<hash>``
queryable), load them here and keep them; the samples are cached on each
model. Bytes whose hash is not the name they were fetched by are refused.
"""

from __future__ import annotations

from collections import OrderedDict

from sarw_edge.errors import ModelError
from sarw_edge.holograms.model import DEFAULT_MODEL_LIMITS, HologramModel, ModelLimits, content_hash, load_model
from sarw_edge.protocol.frames import ModelBlob


class ModelCache:
    """Models by hash; at most ``capacity`` kept."""

    def __init__(self, capacity: int = 256, limits: ModelLimits = DEFAULT_MODEL_LIMITS) -> None:
        self.capacity = capacity
        self.limits = limits
        self._models: OrderedDict[str, HologramModel] = OrderedDict()
        #: hashes whose bytes failed to load: not fetched again
        self.failed: dict[str, str] = {}

    def __contains__(self, model_hash: object) -> bool:
        return model_hash in self._models

    def __len__(self) -> int:
        return len(self._models)

    def get(self, model_hash: str, /) -> HologramModel | None:
        m = self._models.get(model_hash)
        if m is not None:
            self._models.move_to_end(model_hash)
        return m

    def put(self, model: HologramModel) -> HologramModel:
        self._models[model.model_hash] = model
        self._models.move_to_end(model.model_hash)
        while len(self._models) > self.capacity:
            self._models.popitem(last=False)
        return model

    def load(self, data: bytes, fmt: str, expected_hash: str | None = None, name: str = "") -> HologramModel:
        """Load bytes (or return the cached model of their hash). With
        ``expected_hash``, bytes with another hash raise :class:`ModelError`."""
        h = content_hash(data)
        if expected_hash is not None and h != expected_hash:
            raise ModelError(
                f"model_hash: expected bytes hashing to {expected_hash[:12]}..., got {h[:12]}...",
                field="model_hash",
                cause="model:hash",
            )
        cached = self.get(h)
        if cached is not None:
            return cached
        try:
            return self.put(load_model(data, fmt, name, self.limits))
        except ModelError as err:
            self.failed[h] = str(err)
            raise

    def load_blob(self, blob: ModelBlob) -> HologramModel:
        """Load a protocol :class:`ModelBlob` (checks its hash)."""
        try:
            return self.load(blob.data, blob.format, expected_hash=blob.model_hash)
        except ModelError as err:
            self.failed[blob.model_hash] = str(err)
            raise
