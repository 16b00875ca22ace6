"""What a node kind does on the bus, declared once at the top of its class.

::

    class SimRobot(Node[SimRobotParams]):
        KIND = "sim-robot"
        Params = SimRobotParams
        USES = Uses(
            publishes=("robot.pose(robot_id)", "tf(source_id={robot_id})"),
            subscribes=("robot.cmd(robot_id)", "sim.human"),
        )

Each entry names a stream of :data:`sarw_edge.protocol.keys.STREAMS` and
binds some of its ids: ``robot.pose(robot_id)`` is ``robot_id={robot_id}``,
the node's ``params.robot_id``; a template mixes text and placeholders
(``ros(topic=echo/{@node})``); ``{@device}`` and ``{@node}`` are the node's
own ids; ``{headsets.human_id}`` takes ``human_id`` of every item of the list
``params.headsets`` (one key each); ``**`` alone is every key of the
workspace (a recorder). An id left out, or a parameter that is
empty, is a wildcard (``*``; a ``ros`` topic ``**``).

:func:`resolve` turns a declaration into key expressions for one node of a
device file; :mod:`sarw_edge.security.policy` builds the access rules from
them, and a test runs every kind and compares the keys it touched with its
declaration, so the rules cannot drift from the code.
"""

from __future__ import annotations

import dataclasses
import itertools
import re
from dataclasses import dataclass
from enum import Enum, StrEnum
from typing import Any

from sarw_edge.errors import ConfigError, KeyExprError
from sarw_edge.protocol import keys


class Action(StrEnum):
    """What a node does with a key expression."""

    PUBLISH = "publishes"
    SUBSCRIBE = "subscribes"
    QUERY = "queries"
    ANSWER = "answers"
    TOKEN = "tokens"  # liveliness tokens declared
    WATCH = "watches"  # liveliness tokens watched (and queried)


@dataclass(frozen=True)
class Uses:
    """A node kind's declaration (entries as described in the module doc)."""

    publishes: tuple[str, ...] = ()
    subscribes: tuple[str, ...] = ()
    queries: tuple[str, ...] = ()
    answers: tuple[str, ...] = ()
    tokens: tuple[str, ...] = ()
    watches: tuple[str, ...] = ()

    def entries(self) -> list[tuple[Action, str]]:
        return [(a, e) for a in Action for e in getattr(self, a.value)]

    def __add__(self, other: Uses) -> Uses:
        return Uses(**{a.value: getattr(self, a.value) + getattr(other, a.value) for a in Action})


#: what every node does (:class:`~sarw_edge.node.base.Node` itself): its
#: liveliness token, health and presence
COMMON = Uses(
    publishes=("health(device_id={@device}, node_id={@node})", "presence(device_id={@device}, node_id={@node})"),
    answers=("presence(device_id={@device}, node_id={@node})",),
    tokens=("live(device_id={@device})",),
)

_ENTRY = re.compile(r"^\s*([a-z_.]+)\s*(?:\((.*)\))?\s*$")
_PLACEHOLDER = re.compile(r"{([^{}]*)}")


@dataclass(frozen=True)
class Entry:
    """One parsed entry: the stream and its id templates."""

    stream: str
    ids: tuple[tuple[str, str], ...]


def parse_entry(text: str, where: str = "USES") -> Entry:
    if text.strip() == "**":
        return Entry("**", ())
    m = _ENTRY.match(text)
    if not m or m.group(1) not in keys.STREAMS:
        raise ConfigError(f"{where}: {text!r}: expected STREAM or STREAM(id=template, ...) of a known stream")
    stream, inner = m.group(1), m.group(2)
    names = set(re.findall(r"{(\w+)}", keys.STREAMS[stream][0]))
    ids: list[tuple[str, str]] = []
    for part in (inner or "").split(","):
        part = part.strip()
        if not part:
            continue
        name, eq, tmpl = part.partition("=")
        name = name.strip()
        tmpl = tmpl.strip() if eq else "{" + name + "}"
        if name not in names:
            raise ConfigError(f"{where}: {text!r}: stream {stream!r} has no id {name!r} (ids: {sorted(names)})")
        ids.append((name, tmpl))
    return Entry(stream, tuple(ids))


def _lookup(params: Any, path: str) -> list[str]:
    """The values of a dotted parameter path (lists fan out)."""
    values: list[Any] = [params]
    for part in path.split("."):
        nxt: list[Any] = []
        for v in values:
            if isinstance(v, (list, tuple)):
                nxt += [_attr(x, part, path) for x in v]
            else:
                nxt.append(_attr(v, part, path))
        values = nxt
    out: list[str] = []
    for v in values:
        if isinstance(v, (list, tuple)):
            out += [str(x) for x in v]
        elif v is not None:
            out.append(str(v.value if isinstance(v, Enum) else v))
    return out


def _attr(obj: Any, name: str, path: str) -> Any:
    if isinstance(obj, dict):
        return obj.get(name)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        if name not in {f.name for f in dataclasses.fields(obj)}:
            raise ConfigError(f"USES: parameter {path!r}: {type(obj).__name__} has no field {name!r}")
        return getattr(obj, name)
    raise ConfigError(f"USES: parameter {path!r}: cannot read {name!r} of {type(obj).__name__}")


def _fill(tmpl: str, params: Any, device_id: str, node_id: str) -> list[str]:
    """Every value of one id template (a placeholder's empty value is ``*``)."""
    parts = _PLACEHOLDER.split(tmpl)
    choices: list[list[str]] = []
    for i, p in enumerate(parts):
        if i % 2 == 0:
            choices.append([p])
        elif p == "@device":
            choices.append([device_id])
        elif p == "@node":
            choices.append([node_id])
        else:
            got = [v for v in _lookup(params, p) if v != ""]
            choices.append(got or ["*"])
    return ["".join(c) for c in itertools.product(*choices)]


def entry_keys(entry: Entry, workspace: str, params: Any, device_id: str, node_id: str) -> list[str]:
    """The key expressions of one entry for one node."""
    if entry.stream == "**":  # every key of the workspace (a recorder)
        return [keys.workspace_pattern(workspace)]
    template = keys.STREAMS[entry.stream][0]
    names = re.findall(r"{(\w+)}", template)
    bound = dict(entry.ids)
    per_id: list[list[str]] = []
    for n in names:
        if n in bound:
            vals = _fill(bound[n], params, device_id, node_id)
        else:
            vals = ["**" if n == "topic" else "*"]
        per_id.append(vals)
    out = []
    for combo in itertools.product(*per_id):
        ids = dict(zip(names, combo, strict=True))
        for n, v in ids.items():
            for chunk in v.split("/") if n == "topic" else [v]:
                if "*" in chunk:
                    continue
                try:
                    keys.check_id(chunk, n)
                except KeyExprError as err:
                    raise ConfigError(f"{entry.stream}: id {n}={v!r}: {err.message}", field=n) from None
        out.append(f"{keys.ROOT}/{workspace}/" + template.format(**ids))
    return out


def resolve(uses: Uses, workspace: str, params: Any, device_id: str, node_id: str) -> dict[Action, list[str]]:
    """``uses`` (plus :data:`COMMON`) as key expressions for one node: action ->
    sorted, de-duplicated key expressions."""
    out: dict[Action, set[str]] = {a: set() for a in Action}
    for action, text in (uses + COMMON).entries():
        entry = parse_entry(text)
        out[action].update(entry_keys(entry, workspace, params, device_id, node_id))
    return {a: sorted(v) for a, v in out.items()}


def bound(entry: Entry) -> frozenset[str]:
    """The ids an entry binds to the node's own identity or parameters."""
    return frozenset(n for n, t in entry.ids if "{" in t or "*" not in t)


#: a mirror of the coordinator's table (:class:`~sarw_edge.node.hologram_table.HologramTable`)
TABLE = Uses(subscribes=("holograms.state", "hologram.state"), queries=("coord.snapshot",), watches=("coord.epoch",))

#: following the game (:class:`~sarw_edge.node.game_watch.GameWatch`): its events, the referee's state
GAME = Uses(subscribes=("game.events",), queries=("game.state",))


def claims(agent: str) -> Uses:
    """Claims and releases through :class:`~sarw_edge.manipulation.ClaimLink`
    as the agent ``agent`` (an id template such as ``{robot_id}``)."""
    return Uses(
        subscribes=("coord.ownership", "holograms.state"),
        queries=(f"coord.claim(agent_id={agent})", f"coord.release(agent_id={agent})"),
        watches=("coord.epoch",),
    )


def offers(agent: str) -> Uses:
    """Hand-overs given (:meth:`~sarw_edge.manipulation.ClaimLink.offer`,
    ``withdraw``) by the holder ``agent``."""
    return Uses(queries=(f"coord.offer(agent_id={agent})",))


def accepts(agent: str) -> Uses:
    """Hand-overs taken (:meth:`~sarw_edge.manipulation.ClaimLink.accept`) as the agent ``agent``."""
    return Uses(queries=(f"coord.accept(agent_id={agent})",))
