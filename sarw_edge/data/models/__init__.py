"""Model files: the checked-in game models (``<name>.glb`` here, written by
``tools/make_models.py``) and a loader for any model file.

This is the file I/O of hologram models, kept outside the pure core
(:mod:`sarw_edge.holograms` takes bytes): read the bytes, hand them to the
pure loader.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from sarw_edge.errors import ConfigError, ModelError
from sarw_edge.holograms.game import GAME_MESHES
from sarw_edge.holograms.model import DEFAULT_MODEL_LIMITS, HologramModel, ModelLimits, load_model

#: where the checked-in model files live (package data)
MODELS_DIR = "data/models"
_MODELS_PATH = Path(__file__).resolve().parent


def read_model_file(path: str | Path, limits: ModelLimits = DEFAULT_MODEL_LIMITS) -> HologramModel:
    """Load a model file; the format comes from the suffix (``.glb``, ``.obj``, ``.ply``, ``.stl``)."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as err:
        raise ModelError(f"model file {str(p)!r}: cannot read: {err.strerror}", field="path") from err
    return load_model(data, p.suffix.lstrip("."), name=p.stem, limits=limits)


def game_model_bytes(name: str) -> bytes:
    """The checked-in GLB bytes of the game model ``name`` (see :data:`GAME_MESHES`)."""
    if name not in GAME_MESHES:
        raise ModelError(f"game model {name!r}: unknown (known: {', '.join(GAME_MESHES)})", field="name")
    try:
        return resources.files("sarw_edge").joinpath(f"{MODELS_DIR}/{name}.glb").read_bytes()
    except (OSError, ModuleNotFoundError) as err:
        raise ModelError(f"game model {name!r}: file missing (run tools/make_models.py)", field="name") from err


def load_game_models() -> dict[str, HologramModel]:
    """Every game model, from the checked-in files, by name."""
    return {name: load_model(game_model_bytes(name), "glb", name=name) for name in GAME_MESHES}


#: the game's models once loaded, by name: a scenario of a hundred holograms
#: shows six models, and loading one (its minimal sphere) takes milliseconds
_GAME_LOADED: dict[str, HologramModel] = {}


def load_named_model(name: str, who: str = "model") -> HologramModel:
    """A model by the name a scenario or game file gives it: one of the game's
    models (:data:`GAME_MESHES`, loaded once per process and shared) or a file
    under ``sarw_edge/data/models``."""
    if name in GAME_MESHES:
        model = _GAME_LOADED.get(name)
        if model is None:
            model = _GAME_LOADED[name] = load_model(game_model_bytes(name), "glb", name=name)
        return model
    path = _MODELS_PATH / name
    if not path.is_file():
        raise ConfigError(
            f"{who}: model {name!r} is neither a game model ({', '.join(GAME_MESHES)}) nor a file in {_MODELS_PATH}",
            field="model",
        )
    return read_model_file(path)
