"""Write the six game models to sarw_edge/data/models/<name>.glb.

Run: .venv/bin/python tools/make_models.py
Prints one line per model: name, bytes, sha256, sphere radius.
"""

from __future__ import annotations

from pathlib import Path

from sarw_edge.holograms import GAME_MESHES, export_mesh, load_model

OUT = Path(__file__).resolve().parent.parent / "sarw_edge" / "data" / "models"


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    for name, build in GAME_MESHES.items():
        data = export_mesh(build(), "glb")
        model = load_model(data, "glb", name=name)
        (OUT / f"{name}.glb").write_bytes(data)
        print(f"{name:14s} {len(data):7d} B  {model.model_hash[:16]}  r={model.sphere.radius:.4f} m")


if __name__ == "__main__":
    main()
