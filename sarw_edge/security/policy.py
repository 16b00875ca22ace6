"""Access rules computed from the device files: who may publish, subscribe,
query and answer which keys.

A device's *rules* are the union of its nodes' declarations
(:mod:`sarw_edge.node.uses`), resolved with their parameters. Its *role*
bounds them (:data:`ROLES`): a stream a role may not use at all, or may use
only for its own ids (a robot publishes ``robot/<its id>/...``, never
``robot/*``), makes :func:`device_rules` refuse the device. The workspace
*policy* holds every device's rules and role; each router turns it into
zenoh's access control (:func:`access_control`), default deny:

* a link from another device is matched by its certificate's common name
  (the device id) and may send exactly what that device's nodes declare
  (puts on what they publish, queries on what they query, replies on what
  they answer, liveliness tokens of its own nodes) and receive what they
  subscribe, query, answer and watch;
* a *relay* (a device that listens beyond loopback, which other devices
  connect to: the coordinator in the lab profile) forwards every device's
  traffic, so its link is allowed what any device may do: zenoh checks the
  last hop only, so the checks that matter happen at the relay, where every
  other device's own link comes in;
* links over loopback are the device's own nodes: they may send what the
  device's rules allow and receive everything (the host is trusted as a
  whole; its processes can read the device's key anyway);
* declarations (subscribers, queryables, liveliness subscribers and
  queries) pass both ways on the workspace's keys: they carry no data, and
  zenoh's routing breaks without them, while the data they would attract
  is still filtered. This also sidesteps the trap of zenoh's ACL that any
  matching allow wins over a deny: there are no denies, only allow lists.

Devices link in a star: every robot and gateway connects to the relay,
never through another edge device (whose link would be checked as its own).
"""

from __future__ import annotations

import fnmatch
import json
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from sarw_edge.errors import ConfigError, SecurityError
from sarw_edge.node.uses import Action, Uses, entry_keys, parse_entry
from sarw_edge.protocol import keys

ANY = "any"
OWN = "own"
#: only with the acting agent bound to the device's own (claims, releases,
#: hand-overs, moves, spawns and removals): a parameter's ids, or ids a node
#: names after itself (``<node_id>.<...>$*``: a gateway's connections)
AGENT = "own agent_id"
INSPECT = "inspect"

Ceiling = dict[Action, dict[str, str]]

_ALL_SUBSCRIBE: dict[str, str] = {"*": ANY}

#: a robot's or a gateway's ownership queries, each as its own agents only
_ACTING: dict[str, str] = {
    "coord.claim": AGENT,
    "coord.release": AGENT,
    "coord.offer": AGENT,
    "coord.accept": AGENT,
}

#: what each role may do at most (stream name patterns -> ANY or OWN ids);
#: every node's health, presence and liveliness token are always allowed
ROLES: dict[str, Ceiling] = {
    "coordinator": {
        Action.PUBLISH: {
            "holograms.state": ANY,
            "hologram.state": ANY,
            "hologram.model": ANY,
            "coord.ownership": ANY,
            "game.events": ANY,
        },
        Action.SUBSCRIBE: _ALL_SUBSCRIBE,
        # coord.reset: the referee between two games, on the coordinator's device only
        Action.QUERY: {"coord.snapshot": ANY, "coord.reset": ANY, "model": ANY, "game.state": ANY},
        Action.ANSWER: {"coord.*": ANY, "model": ANY, "game.state": ANY},
        Action.TOKEN: {"coord.epoch": ANY},
        Action.WATCH: {"live": ANY, "coord.epoch": ANY},
    },
    "robot": {
        Action.PUBLISH: {
            "robot.*": OWN,
            "sim.robot": OWN,
            "tf": OWN,
            "human.head_map": ANY,
            "human.alignment": ANY,
            "human.vpt.*": ANY,
            "hologram.move": AGENT,
            "holograms.move": AGENT,
        },
        Action.SUBSCRIBE: _ALL_SUBSCRIBE,
        Action.QUERY: {
            "coord.snapshot": ANY,
            **_ACTING,
            "model": ANY,
            "game.state": ANY,
        },
        Action.WATCH: {"live": ANY, "coord.epoch": ANY},
    },
    "gateway": {
        Action.PUBLISH: {
            "human.head": OWN,
            "human.head_map": OWN,
            "human.mesh": OWN,
            "human.camera": OWN,
            "sim.human": OWN,
            "hologram.move": AGENT,
            "holograms.move": AGENT,
            "ros": ANY,
        },
        Action.SUBSCRIBE: _ALL_SUBSCRIBE,
        Action.QUERY: {
            "coord.snapshot": ANY,
            **_ACTING,
            "model": ANY,
            "ros.service": ANY,
            "game.state": ANY,
            # /sarw/spawn_hologram, /sarw/remove_hologram (any hologram id), as
            # the gateway's humans or its connections
            "coord.spawn": AGENT,
            "coord.remove": AGENT,
            "coord.upload": ANY,
        },
        Action.ANSWER: {"ros.service": ANY},
        Action.WATCH: {"live": ANY, "coord.epoch": ANY},
    },
    INSPECT: {
        Action.SUBSCRIBE: _ALL_SUBSCRIBE,
        Action.QUERY: {"coord.snapshot": ANY, "presence": ANY, "device.report": ANY, "game.state": ANY},
        Action.WATCH: {"live": ANY, "coord.epoch": ANY},
    },
}

#: the messages of zenoh's ACL, by what they carry
_DECLARATIONS = ["declare_subscriber", "declare_queryable", "declare_liveliness_subscriber", "liveliness_query"]

#: (action, messages, flow seen from the router that enforces it)
_FLOWS: list[tuple[Action, list[str], str]] = [
    (Action.PUBLISH, ["put", "delete"], "ingress"),
    (Action.SUBSCRIBE, ["put", "delete"], "egress"),
    (Action.QUERY, ["query"], "ingress"),
    (Action.QUERY, ["reply"], "egress"),
    (Action.ANSWER, ["query"], "egress"),
    (Action.ANSWER, ["reply"], "ingress"),
    (Action.TOKEN, ["liveliness_token"], "ingress"),
    (Action.WATCH, ["liveliness_token", "reply"], "egress"),
]


def role_names() -> list[str]:
    return sorted(ROLES)


def check_role(role: str, where: str = "role") -> str:
    if role not in ROLES:
        raise ConfigError(f"{where}: unknown role {role!r} (known: {', '.join(role_names())})", field=where)
    return role


@dataclass
class DeviceRules:
    """What one device's nodes may do: action -> key expressions."""

    device: str
    role: str
    rules: dict[Action, list[str]] = field(default_factory=dict)
    #: other devices connect to it: it forwards their traffic
    relay: bool = False

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"role": self.role, "rules": {a.value: v for a, v in self.rules.items() if v}}
        if self.relay:
            out["relay"] = True
        return out

    @staticmethod
    def from_dict(device: str, data: Any) -> DeviceRules:
        if not isinstance(data, dict) or not isinstance(data.get("role"), str):
            raise SecurityError(f"policy: devices.{device}: expected {{role, rules}}, got {data!r}", field=device)
        raw = data.get("rules", {})
        if not isinstance(raw, dict):
            raise SecurityError(f"policy: devices.{device}.rules: expected a mapping", field=device)
        rules: dict[Action, list[str]] = {a: [] for a in Action}
        for k, v in raw.items():
            try:
                action = Action(k)
            except ValueError:
                raise SecurityError(f"policy: devices.{device}.rules: unknown action {k!r}", field=device) from None
            if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
                raise SecurityError(f"policy: devices.{device}.rules.{k}: expected a list of keys", field=device)
            rules[action] = sorted(v)
        return DeviceRules(device, data["role"], rules, data.get("relay") is True)


def _stream_ids(stream: str) -> list[str]:
    return re.findall(r"{(\w+)}", keys.STREAMS[stream][0])


def _allowed(ceiling: dict[str, str], stream: str) -> str | None:
    """The loosest grant of the patterns matching ``stream``."""
    hits = [v for pat, v in ceiling.items() if fnmatch.fnmatchcase(stream, pat)]
    for level in (ANY, AGENT, OWN):
        if level in hits:
            return level
    return None


def named_after(chunk: str, node_id: str) -> bool:
    """Whether ``chunk`` is a pattern of ids the node ``node_id`` names after
    itself (``<node_id>.<literal>$*``: ``gw.c$*``, a gateway's connections)."""
    return (
        "*" not in node_id
        and chunk.startswith(f"{node_id}.")
        and chunk.endswith("$*")
        and "*" not in chunk[: -len("$*")]
    )


def _wild_ids(stream: str, key: str, names: list[str], node_id: str = "") -> list[str]:
    """Which of the ids ``names`` are wildcards in ``key`` (a key expression of
    ``stream``); with ``node_id``, a pattern of ids named after that node
    (:func:`named_after`) is its own, no wildcard."""
    chunks = key.split("/")[2:]  # after sarw/<ws>
    out = []
    for i, tchunk in enumerate(keys.STREAMS[stream][0].split("/")):
        name = tchunk.strip("{}") if tchunk.startswith("{") else ""
        if name in names and (i >= len(chunks) or ("*" in chunks[i] and not named_after(chunks[i], node_id))):
            out.append(name)
    return out


def node_rules(
    uses: Uses, workspace: str, params: Any, device: str, node_id: str, role: str | None, where: str = "node"
) -> dict[Action, list[str]]:
    """One node's key expressions, checked against ``role`` (None: unchecked)."""
    out: dict[Action, set[str]] = {a: set() for a in Action}
    ceiling = ROLES[role] if role is not None else None
    for action, text in uses.entries():
        entry = parse_entry(text, where)
        got = entry_keys(entry, workspace, params, device, node_id)
        if ceiling is not None:
            allowed = _allowed(ceiling.get(action, {}), entry.stream)
            if allowed is None:
                raise ConfigError(
                    f"{where}: {action.value} {entry.stream} ({', '.join(got)}), which role {role!r} does not "
                    f"allow (it {action.value}: {', '.join(sorted(ceiling.get(action, {}))) or 'nothing'})",
                    field=where,
                )
            if allowed in (OWN, AGENT):
                names = _stream_ids(entry.stream) if allowed == OWN else ["agent_id"]
                for k in got:
                    wild = _wild_ids(entry.stream, k, names, node_id if allowed == AGENT else "")
                    if wild:
                        raise ConfigError(
                            f"{where}: {action.value} {k}: role {role!r} {action.value} {entry.stream} only for its "
                            f"own {', '.join(names)} (set the node's parameter)",
                            field=where,
                        )
        out[action].update(got)
    return {a: sorted(v) for a, v in out.items()}


def _common(workspace: str, device: str, node_ids: Iterable[str]) -> dict[Action, set[str]]:
    from sarw_edge.node.uses import COMMON

    out: dict[Action, set[str]] = {a: set() for a in Action}
    # the supervisor's router answers for the device (``status``)
    out[Action.ANSWER].add(keys.key(workspace, "device.report", device_id=device))
    for nid in node_ids:
        for action, text in COMMON.entries():
            out[action].update(entry_keys(parse_entry(text), workspace, None, device, nid))
    return out


def replica_pattern(group: str) -> str:
    """The node id chunk of every replica of ``group`` (``vpt-0``, ``vpt-1``, ...)."""
    return f"{group}-$*"


def device_rules(dev: Any, role: str | None = None) -> DeviceRules:
    """The rules of a loaded device file (``dev``: a :class:`~sarw_edge.runtime.device.DeviceFile`),
    checked against its role. Raises :class:`ConfigError` naming the node
    whose keys the role does not allow."""
    from sarw_edge.kinds import node_class
    from sarw_edge.node.params import parse_params

    role = role if role is not None else dev.role
    if role is None:
        raise ConfigError(f"{dev.path}: role: needed for access rules (one of {', '.join(role_names())})", field="role")
    check_role(role)
    # an external process (``command:``) is no node of the bus: on loopback it
    # gets what the device's nodes may do, nothing of its own
    nodes = [n for n in dev.nodes if not getattr(n, "command", ())]
    # replicas whose count follows the cores of the machine that runs them are
    # one rule for every id of the group, so a policy does not depend on the
    # machine that computed it
    ids = {n.id: replica_pattern(n.group) if n.replicas_follow_cores else n.id for n in nodes}
    nodes = list({ids[n.id]: n for n in nodes}.values())
    merged: dict[Action, set[str]] = _common(dev.workspace, dev.device, [ids[n.id] for n in nodes])
    for n in nodes:
        cls = node_class(n.kind)
        params = parse_params(cls.Params, n.params, f"{n.id}.params")
        where = f"{dev.path}:{n.line}: nodes[{n.group or n.id}]"
        node_id = ids[n.id]
        for action, got in node_rules(cls.USES, dev.workspace, params, dev.device, node_id, role, where).items():
            merged[action].update(got)
    return DeviceRules(dev.device, role, {a: minimal(v) for a, v in merged.items()}, bool(dev.exposed()))


def inspect_rules(workspace: str, name: str = INSPECT) -> DeviceRules:
    """The inspection role: reads everything, asks for the table and presence."""
    ws = f"{keys.ROOT}/{workspace}"
    return DeviceRules(
        name,
        INSPECT,
        {
            Action.SUBSCRIBE: [f"{ws}/**"],
            Action.QUERY: [
                keys.pattern(workspace, "coord.snapshot"),
                keys.pattern(workspace, "presence"),
                keys.pattern(workspace, "device.report"),
                keys.pattern(workspace, "game.state"),
            ],
            Action.WATCH: [keys.pattern(workspace, "live"), keys.pattern(workspace, "coord.epoch")],
        },
    )


# --------------------------------------------------------------------------- the workspace policy


@dataclass
class Policy:
    """Every certified identity of a workspace and its rules."""

    workspace: str
    devices: dict[str, DeviceRules] = field(default_factory=dict)

    def to_json(self) -> str:
        return json.dumps(
            {"workspace": self.workspace, "devices": {k: v.as_dict() for k, v in sorted(self.devices.items())}},
            indent=1,
            sort_keys=True,
        )

    def check_agents(self) -> None:
        """Raise :class:`ConfigError` where a device's pattern of agents named
        after a node (``gw.c$*``, :func:`named_after`) takes in an agent a
        device names outright (a robot or a human called ``gw.c1``): that
        device could act as that agent."""
        named: dict[str, str] = {}
        patterns: dict[str, str] = {}
        for device, dr in sorted(self.devices.items()):
            for action in (Action.PUBLISH, Action.QUERY):
                for k in dr.rules.get(action, []):
                    agent = _agent_chunk(k)
                    if agent is None or agent == "*":
                        continue
                    (patterns if "*" in agent else named).setdefault(agent, device)
        for pat, device in sorted(patterns.items()):
            for agent, other in sorted(named.items()):
                if keys.includes(pat, agent):
                    raise ConfigError(
                        f"policy: device {device!r} acts as the agents {pat}, which take in {other!r}'s agent "
                        f"{agent!r}: rename that agent (ids named after a node are that node's)",
                        field="agent_id",
                    )

    @staticmethod
    def from_json(text: str, where: str = "policy.json") -> Policy:
        try:
            data = json.loads(text)
        except ValueError as err:
            raise SecurityError(f"{where}: not JSON: {err}") from None
        if not isinstance(data, dict) or not isinstance(data.get("workspace"), str):
            raise SecurityError(f"{where}: expected {{workspace, devices}}")
        devices = data.get("devices", {})
        if not isinstance(devices, dict):
            raise SecurityError(f"{where}: devices: expected a mapping")
        return Policy(data["workspace"], {k: DeviceRules.from_dict(k, v) for k, v in devices.items()})


#: the streams that name their acting agent, as their templates' chunks
_AGENT_STREAMS = [t.split("/") for t, _ in keys.STREAMS.values() if "{agent_id}" in t]


def _agent_chunk(key: str) -> str | None:
    """The agent chunk of a rule's key expression on a stream that names its
    acting agent (``coord/remove/*/alice``: ``alice``), else None."""
    chunks = key.split("/")[2:]  # after sarw/<ws>
    for tmpl in _AGENT_STREAMS:
        if len(tmpl) == len(chunks) and all(t.startswith("{") or t == c for t, c in zip(tmpl, chunks, strict=True)):
            return chunks[tmpl.index("{agent_id}")]
    return None


def _rule(rid: str, messages: list[str], flows: list[str], key_exprs: list[str]) -> dict[str, Any]:
    return {"id": rid, "messages": messages, "flows": flows, "permission": "allow", "key_exprs": key_exprs}


def access_control(policy: Policy, local: str, local_interfaces: tuple[str, ...] = ("lo",)) -> dict[str, Any]:
    """Zenoh's ``access_control`` section for the router of device ``local``.

    Besides what the device's rules allow, a process on its loopback (the
    device's nodes, ``status``, ``inspect``) may ask the device itself: its
    supervisor's report (``device/<local>/report``) and its own nodes'
    presence, which only the device answers, on its host; and the router's
    own entry of the admin space (``@/<zid>/router``, where
    :mod:`sarw_edge.security.profile` puts what the device may see), which
    no rule of a link lets in or out. Across hosts nothing changes: a link
    of another device matches its own subject only, and another device's
    router drops such a query from this one (its rules do not allow it)."""
    if local not in policy.devices:
        raise SecurityError(
            f"device {local!r} is not in the workspace policy (devices: {', '.join(sorted(policy.devices))}): "
            "run sarw-edge certs with its device file",
            field="device",
        )
    ws = f"{keys.ROOT}/{policy.workspace}/**"
    rules: list[dict[str, Any]] = [_rule("declarations", _DECLARATIONS, ["ingress", "egress"], [ws])]
    subjects: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    union = {a: minimal(k for dr in policy.devices.values() for k in dr.rules.get(a, [])) for a in Action}
    for i, (name, dr) in enumerate(sorted(policy.devices.items())):
        ids = ["declarations"]
        for action, messages, flow in _FLOWS:
            ks = union[action] if dr.relay else dr.rules.get(action, [])
            if ks:
                rid = f"d{i}.{action.value}.{flow}"
                rules.append(_rule(rid, messages, [flow], ks))
                ids.append(rid)
        subjects.append({"id": f"cert:{name}", "cert_common_names": [name]})
        policies.append({"id": f"device:{name}", "rules": ids, "subjects": [f"cert:{name}"]})
    # the device's own nodes, on loopback: send what the device may, receive everything
    own = policy.devices[local]
    local_ids = ["declarations", "local.egress"]
    rules.append(
        _rule("local.egress", [*_DECLARATIONS, "put", "delete", "query", "reply", "liveliness_token"], ["egress"], [ws])
    )
    # what the device answers for itself on this host (``sarw-edge status``)
    itself = [
        keys.key(policy.workspace, "device.report", device_id=local),
        keys.pattern(policy.workspace, "presence", device_id=local),
    ]
    for action, messages, flow in _FLOWS:
        ks = own.rules.get(action, [])
        if action == Action.QUERY and flow == "ingress":
            ks = minimal([*ks, *itself])
        if ks and flow == "ingress":
            rid = f"local.{action.value}"
            rules.append(_rule(rid, messages, ["ingress"], ks))
            local_ids.append(rid)
    # the router's own admin space entry (``profile.ADMIN_ROUTER``), asked and answered on loopback only
    admin = "@/*/router"
    rules.append(_rule("local.admin.ask", ["query"], ["ingress"], [admin]))
    rules.append(_rule("local.admin.answer", ["reply"], ["egress"], [admin]))
    local_ids += ["local.admin.ask", "local.admin.answer"]
    subjects.append({"id": "local", "interfaces": list(local_interfaces)})
    policies.append({"id": "local", "rules": local_ids, "subjects": ["local"]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}


def _includes(a: list[str], b: list[str]) -> bool:
    """Whether key expression ``a`` (chunks) includes every key of ``b``
    (whole-chunk ``*`` and ``**`` only, as the rules have)."""
    if not a:
        return not b
    if a[0] == "**":
        return any(_includes(a[1:], b[i:]) for i in range(len(b) + 1))
    if not b or b[0] == "**":
        return False
    if a[0] == "*" or a[0] == b[0]:
        return (a[0] == "*" or b[0] != "*") and _includes(a[1:], b[1:])
    return False


def minimal(key_exprs: Iterable[str]) -> list[str]:
    """Sorted, without the key expressions another one includes."""
    ks = sorted(set(key_exprs))
    split = {k: k.split("/") for k in ks}
    return [k for k in ks if not any(o != k and _includes(split[o], split[k]) for o in ks)]


def describe(dr: DeviceRules) -> str:
    """The rules of one device, for ``sarw-edge check``."""
    relay = "; a relay: other devices connect to it" if dr.relay else ""
    lines = [f"  access rules (role {dr.role}{relay}; everything else denied):"]
    for action in Action:
        ks = dr.rules.get(action, [])
        if ks:
            lines.append(f"    {action.value}:")
            lines += [f"      {k}" for k in ks]
    return "\n".join(lines)
