"""The layer contract (docs/architecture.md, "Layers"), checked on the source.

1. Layers, top to bottom; a module imports only its own layer and those below:

       cli          sarw_edge/cli.py, __main__.py
       apps         composition roots (the study)
       runtime      device files, supervisor, status/inspect; security (certificates, access rules)
       kinds        one module per node kind
       adapters     node kit, bus, store, gateway, sim, ros2, recording, viewer
       core         protocol, geometry, holograms, perception, vpt, manipulation,
                    coordinator, planning, workspace, people, sceneview, robot (and
                    data: shipped files)
       foundation   errors, params

   So nothing below ``apps`` imports ``apps``, nothing below ``runtime``
   imports ``kinds``, and the core imports no adapter.
2. The core imports no transport, no event loop, no database, no threads, no
   subprocess, reads no clock and does no file I/O (the workspace's and the
   shipped data's file readers excepted).
3. The gateway's protocol core (hub, session, ops, holds, rosmsg) and its
   routing (routing, effects, world, fanout, workspace_services) reach no
   asyncio, zenoh, websockets, socket or threading through anything they import.
4. A node kind for real devices never reaches :mod:`sarw_edge.sim`; only
   kinds named ``sim_*`` may.
5. Only ``bus/zenoh_bus.py`` imports zenoh.
6. Every node kind ``foo-bar`` is ``kinds/foo_bar.py``, whose ``NODE.KIND`` is
   ``"foo-bar"`` and whose docstring starts with ````foo-bar````.
7. A helper module ``kinds/_foo_bar_*.py`` belongs to the kind ``foo-bar``:
   only ``kinds/foo_bar.py`` and its other helpers import it.

Imports are read with :mod:`ast` (``sarw_testkit/imports.py``), wherever
they are written, transitively where a rule says "reaches".
"""

from __future__ import annotations

import ast
import importlib
from functools import cache
from pathlib import Path

import pytest

from sarw_testkit.imports import Graph, build

ROOT = Path(__file__).resolve().parents[1] / "sarw_edge"

LAYERS: list[tuple[str, set[str]]] = [
    ("cli", {"cli", "__main__"}),
    ("apps", {"apps"}),
    ("runtime", {"runtime", "security"}),
    ("kinds", {"kinds"}),
    ("adapters", {"node", "bus", "store", "gateway", "sim", "ros2", "recording", "viewer"}),
    (
        "core",
        {
            "protocol",
            "geometry",
            "holograms",
            "perception",
            "vpt",
            "manipulation",
            "coordinator",
            "planning",
            "workspace",
            "sceneview",
            "people",
            "robot",
            "data",
        },
    ),
    ("foundation", {"", "errors", "params"}),
]
CORE = sorted(LAYERS[5][1] - {"data"})
ADAPTERS = {"sarw_edge." + p for layer, pkgs in LAYERS[:5] for p in pkgs}
FORBIDDEN_IMPORTS = {"zenoh", "websockets", "asyncio", "sqlite3", "socket", "threading", "subprocess"}
FORBIDDEN_CALLS = {("time", "time"), ("time", "monotonic"), ("time", "perf_counter"), ("datetime", "now")}
#: core modules that may read files: the zenoh CLI codec (an entry point the CLI
#: loads; it converts), the workspace's file readers, the shipped data (the
#: hologram models, the BlazePose models for their runtime)
FILE_IO_ALLOWED = {"protocol/zenoh_cli.py", "workspace/files.py", "data/models/__init__.py", "people/blazepose.py"}
GATEWAY_CORE = [
    "hub",
    "session",
    "ops",
    "holds",
    "rosmsg",
    "routing",
    "effects",
    "world",
    "fanout",
    "workspace_services",
]
GATEWAY_FORBIDDEN = {"asyncio", "zenoh", "websockets", "socket", "threading"}


def layer_of(module: str) -> int:
    """The index in :data:`LAYERS` of a ``sarw_edge...`` module."""
    top = module.split(".")[1] if "." in module else ""
    for i, (_, pkgs) in enumerate(LAYERS):
        if top in pkgs:
            return i
    raise AssertionError(f"{module}: in no layer; add its package to LAYERS in tests/test_layers.py")


def layer_violations(g: Graph) -> list[str]:
    out = []
    for mod, deps in sorted(g.internal.items()):
        mine = layer_of(mod)
        for d in sorted(deps):
            theirs = layer_of(d)
            if theirs < mine:
                out.append(f"{mod} ({LAYERS[mine][0]}) imports {d} ({LAYERS[theirs][0]}), a layer above it")
    return out


def sim_violations(g: Graph) -> list[str]:
    out = []
    for mod in sorted(g.internal):
        parts = mod.split(".")
        if len(parts) == 3 and parts[1] == "kinds" and not parts[2].startswith(("sim_", "_")):
            chain = g.chain(mod, {"sarw_edge.sim"})
            if chain:
                out.append(f"{mod} is for real devices but reaches sim: {' -> '.join(chain)}")
    return out


@cache
def graph() -> Graph:
    return build(ROOT)


# --------------------------------------------------------------------------- the contract on this tree


def test_every_module_imports_only_its_layer_and_below() -> None:
    assert layer_violations(graph()) == []


def test_the_core_reaches_no_adapter() -> None:
    g = graph()
    bad = []
    for mod in sorted(g.internal):
        if layer_of(mod) >= 5:
            chain = g.chain(mod, ADAPTERS)
            if chain:
                bad.append(" -> ".join(chain))
    assert bad == []


def test_no_node_for_real_devices_reaches_sim() -> None:
    assert sim_violations(graph()) == []
    # and the rule has something to hold: the simulated kinds do use sim
    assert graph().chain("sarw_edge.kinds.sim_robot", {"sarw_edge.sim"})


@pytest.mark.parametrize("name", GATEWAY_CORE)
def test_the_gateway_protocol_core_reaches_no_event_loop_and_no_transport(name: str) -> None:
    mod = f"sarw_edge.gateway.{name}"
    g = graph()
    assert mod in g.internal, f"{mod} is gone: update GATEWAY_CORE"
    chain = g.external_chain(mod, GATEWAY_FORBIDDEN)
    assert chain is None, " -> ".join(chain or [])


def _core_files() -> list[Path]:
    return [p for pkg in CORE for p in sorted((ROOT / pkg).rglob("*.py"))]


@pytest.mark.parametrize("path", _core_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_core_module_is_pure(path: Path) -> None:
    rel = str(path.relative_to(ROOT))
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                assert alias.name.split(".")[0] not in FORBIDDEN_IMPORTS, f"{rel} imports {alias.name}"
        elif isinstance(node, ast.ImportFrom) and node.module:
            assert node.module.split(".")[0] not in FORBIDDEN_IMPORTS, f"{rel} imports from {node.module}"
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            base = node.func.value
            if isinstance(base, ast.Name):
                assert (base.id, node.func.attr) not in FORBIDDEN_CALLS, (
                    f"{rel} reads the clock: {base.id}.{node.func.attr}()"
                )
            if (
                node.func.attr in {"read_text", "read_bytes", "write_text", "write_bytes"}
                and rel not in FILE_IO_ALLOWED
            ):
                pytest.fail(f"{rel} does file I/O: .{node.func.attr}()")
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "open":
            assert rel in FILE_IO_ALLOWED, f"{rel} opens a file"


def test_only_the_zenoh_bus_imports_zenoh() -> None:
    g = graph()
    assert sorted(m for m, ext in g.external.items() if "zenoh" in ext) == ["sarw_edge.bus.zenoh_bus"]


# --------------------------------------------------------------------------- node kinds


def _kind_modules() -> list[str]:
    return sorted(p.stem for p in (ROOT / "kinds").glob("*.py") if not p.stem.startswith("_"))


@pytest.mark.parametrize("module", _kind_modules())
def test_a_kinds_name_is_its_module_name(module: str) -> None:
    from sarw_edge.kinds import kinds, node_class

    kind = module.replace("_", "-")
    mod = importlib.import_module(f"sarw_edge.kinds.{module}")
    assert kind == mod.NODE.KIND, f"kinds/{module}.py: NODE.KIND is {mod.NODE.KIND!r}, expected {kind!r}"
    assert node_class(kind) is mod.NODE
    assert kind in kinds()
    doc = mod.__doc__ or ""
    assert doc.startswith(f"``{kind}``"), f"kinds/{module}.py: the docstring should start with ``{kind}``"


def test_the_node_kit_states_the_naming_rule() -> None:
    import sarw_edge.kinds
    import sarw_edge.node.base

    for doc in (sarw_edge.kinds.__doc__, sarw_edge.node.base.__doc__):
        assert doc and "kinds/foo_bar.py" in doc and "NODE" in doc


def _kind_helper_violations(g: Graph) -> list[str]:
    """Imports of a ``kinds/_*`` helper by a module that is neither its kind
    (``kinds/foo.py`` for ``kinds/_foo_*.py``) nor another helper of that kind."""
    kinds_pkg = f"{g.package}.kinds"
    kind_names = {m.rpartition(".")[2] for m in g.internal if m.rpartition(".")[0] == kinds_pkg}
    kind_names = {k for k in kind_names if not k.startswith("_")}
    out = []
    for mod, deps in sorted(g.internal.items()):
        mine = mod.split(".")[2] if mod.startswith(kinds_pkg + ".") else None
        for d in sorted(deps):
            if not d.startswith(kinds_pkg + "._"):
                continue
            helper = d.split(".")[2]
            owners = {k for k in kind_names if helper.startswith(f"_{k}_")}
            if mine is not None and any(mine == k or mine.startswith(f"_{k}_") for k in owners):
                continue
            whose = f"the helper of {', '.join(sorted(owners))}" if owners else "a helper of no kind"
            out.append(f"{mod} imports {d} ({whose})")
    return out


def test_a_kinds_helpers_are_imported_by_that_kind_only(tmp_path: Path) -> None:
    planted = _plant(
        tmp_path,
        {
            "kinds/robot_agent.py": "from sarw_edge.kinds._robot_agent_params import P\n",
            "kinds/_robot_agent_params.py": "from sarw_edge.kinds._robot_agent_plan import Q\n",
            "kinds/_robot_agent_plan.py": "Q = 1\n",
            "kinds/sim_robot.py": "from sarw_edge.kinds import _robot_agent_params\n",
            "kinds/sim_human.py": "from ._game import GameWatch\n",
            "kinds/_game.py": "GameWatch = 1\n",
            "apps/study/models.py": "from sarw_edge.kinds._robot_agent_params import P\n",
        },
    )
    assert _kind_helper_violations(planted) == [
        "sarw_edge.apps.study.models imports sarw_edge.kinds._robot_agent_params (the helper of robot_agent)",
        "sarw_edge.kinds.sim_human imports sarw_edge.kinds._game (a helper of no kind)",
        "sarw_edge.kinds.sim_robot imports sarw_edge.kinds._robot_agent_params (the helper of robot_agent)",
    ]
    assert _kind_helper_violations(graph()) == []


# --------------------------------------------------------------------------- the contract can fail


def _plant(tmp: Path, files: dict[str, str]) -> Graph:
    root = tmp / "sarw_edge"
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    for d in [root, *[p for p in root.rglob("*") if p.is_dir()]]:
        (d / "__init__.py").touch()
    return build(root)


def test_the_checks_catch_planted_violations(tmp_path: Path) -> None:
    g = _plant(
        tmp_path,
        {
            "sim/base.py": "X = 1\n",
            "workspace/room.py": "def f():\n    from sarw_edge.node.params import parse_params\n",
            "planning/grid.py": "from ..workspace import room\n",
            "kinds/robot_agent.py": "from sarw_edge.planning import grid\n",
            "kinds/sim_robot.py": "from sarw_edge.sim.base import X\n",
            "kinds/helper.py": "import importlib\nM = importlib.import_module(f'sarw_edge.sim.{1}')\n",
            "runtime/device.py": "from sarw_edge.kinds import robot_agent\n",
            "gateway/hub.py": "from sarw_edge.gateway import server\n",
            "gateway/server.py": "import asyncio\n",
            "errors.py": "",
            "node/params.py": "import sarw_edge.apps.study\n",
            "apps/study/cli.py": "",
        },
    )
    layers = layer_violations(g)
    assert "sarw_edge.workspace.room (core) imports sarw_edge.node.params (adapters), a layer above it" in layers
    assert any(v.startswith("sarw_edge.node.params (adapters) imports sarw_edge.apps ") for v in layers)
    assert not any("runtime.device" in v for v in layers)  # runtime may use kinds
    # the core's chain to the adapter goes through the relative import
    assert g.chain("sarw_edge.kinds.robot_agent", {"sarw_edge.node"}) == [
        "sarw_edge.kinds.robot_agent",
        "sarw_edge.planning.grid",
        "sarw_edge.workspace.room",
        "sarw_edge.node",
    ]
    sims = sim_violations(g)
    assert [v.split()[0] for v in sims] == ["sarw_edge.kinds.helper"]  # dynamic import; sim_robot may
    assert g.external_chain("sarw_edge.gateway.hub", GATEWAY_FORBIDDEN) == [
        "sarw_edge.gateway.hub",
        "sarw_edge.gateway.server",
        "asyncio",
    ]
