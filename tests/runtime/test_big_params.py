"""Parameters too long for a command line travel in a file (``--params @FILE``):
a coordinator preloading a thousand holograms has more than Linux's 128 KiB
per argument."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sarw_edge.errors import ConfigError
from sarw_edge.kinds.coordinator import CoordinatorNode
from sarw_edge.runtime.device import parse_device
from sarw_edge.runtime.node_proc import load_params
from sarw_edge.runtime.supervisor import PARAMS_INLINE_MAX, Supervisor


def _holos(n: int) -> list[dict[str, object]]:
    return [{"id": f"holo{i:04d}", "model": "tomato", "position": [0.001 * i, 0.0, 0.8]} for i in range(n)]


def test_the_node_reads_its_params_from_a_file(tmp_path: Path) -> None:
    f = tmp_path / "p.json"
    f.write_text(json.dumps({"holograms": _holos(3), "tick_hz": 20.0}))
    p = load_params(CoordinatorNode, f"@{f}", "coord.params")
    assert len(p.holograms) == 3 and p.tick_hz == 20.0
    with pytest.raises(ConfigError, match="cannot read"):
        load_params(CoordinatorNode, f"@{tmp_path / 'missing.json'}", "coord.params")
    # a path with a NUL, a file that is not text: refused as configuration, nothing else raised
    with pytest.raises(ConfigError, match="cannot read"):
        load_params(CoordinatorNode, f"@{tmp_path}/a\x00b", "coord.params")
    (tmp_path / "binary").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ConfigError, match="cannot read"):
        load_params(CoordinatorNode, f"@{tmp_path / 'binary'}", "coord.params")


def test_the_supervisor_passes_long_params_as_a_file(tmp_path: Path) -> None:
    text = (
        "workspace: w\ndevice: d\nnodes:\n"
        f"  - {{id: big, kind: coordinator, params: {json.dumps({'holograms': _holos(2000)})}}}\n"
        "  - {id: small, kind: echo}\n"
    )
    sup = Supervisor(parse_device(text, str(tmp_path / "dev.yaml")))
    big, small = (sup.command(c.spec) for c in sup.children)
    arg = big[big.index("--params") + 1]
    assert arg.startswith("@") and len(arg) < 200
    data = json.loads(Path(arg[1:]).read_text())
    assert len(json.dumps(data)) > PARAMS_INLINE_MAX and len(data["holograms"]) == 2000
    assert json.loads(small[small.index("--params") + 1]) == {}
    if sup._params_dir is not None:  # run() removes it when the device stops
        import shutil

        shutil.rmtree(sup._params_dir)
