"""Device files: what runs on one device, loaded strictly.

A device file (YAML; see ``deploy/README.md``)::

    workspace: lab                 # the workspace id (keys sarw/<workspace>/...)
    device: robot1                 # this device's id
    zenoh:                         # the device's own session (optional)
      mode: router                 # router | peer | client
      listen: [tcp/127.0.0.1:7447] # its nodes connect to the first one
      connect: []                  # other devices' endpoints
      multicast_scouting: false
      config: null                 # a zenoh JSON5 file, relative to this file
      cfg: []                      # ["KEY:VALUE", ...] applied last
      node_mode: peer              # how node processes join: peer (default) | client
    role: robot                    # coordinator | robot | gateway (for certificates and access rules)
    settings:                      # optional: the device's own settings, read by its nodes
      robot_id: robot1             #   every node whose parameters have a field of that name
      camera_mount: [0.1, 0, 0.45, 0, 0, 0]   #   takes it, unless the node sets it itself
    security:                      # optional: the secure profile (TLS between devices, access rules)
      certs: ../certs              # the directory `sarw-edge certs` wrote, relative to this file
      hosts: [192.0.2.2]           # names other devices reach this one by (in its certificate)
      acl: true                    # default-deny access rules from the workspace policy
    supervisor:                    # optional
      backoff_initial_s: 0.5       # first restart delay, doubled per quick exit
      backoff_max_s: 10.0
      stable_s: 10.0               # a node that ran this long has its backoff reset
      crash_loop_after: 3          # quick exits in a row shown as crash-looping
      grace_s: 3.0                 # SIGTERM -> SIGKILL
    nodes:
      - id: e1
        kind: echo
        params: {rate_hz: 10}      # checked against the kind's Params
        replicas: 1                # n > 1 runs e1-0 .. e1-<n-1>
        restart: always            # always | on-failure | never
        stop_device_on_exit: false # exit 0 of this node stops the device
        optional: false            # true: a configuration error (exit 2) stops this node, not the device
        env: {}
        health_hz: 1.0
        seed: 0
      - id: robot                  # an external process, supervised like a node:
        command: ["{python}", "-m", "sarw_edge.sim.ros2_turtlebot"]   # no kind, no params
        restart: always            # ({python}: this interpreter; {device_dir}: this file's folder)
        optional: false            # (also allowed here)

Every mistake -- an unknown key, a wrong type, a missing field, an unknown
node kind, a duplicate id, a bad parameter -- raises
:class:`~sarw_edge.errors.ConfigError` whose message starts ``FILE:LINE:
FIELD:`` (lines come from the composed YAML nodes' marks).

``settings`` are written once per device and read by every node that has a
parameter of that name (a robot's id, its camera's mount on the base, the
headsets' kind): a setting no node reads is an error, so a typo is not
silently ignored, and a node's own ``params`` win over it.
"""

from __future__ import annotations

import dataclasses
import os
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from sarw_edge.errors import ConfigError, SarwError
from sarw_edge.params import file_params, parse_params
from sarw_edge.protocol import keys

RESTART = ("always", "on-failure", "never")
_ENDPOINT = re.compile(r"^(tcp|udp|tls|quic|ws|unixsock-stream)/(.+)$")


@dataclass(frozen=True)
class ZenohSection:
    """The device's own session and how its nodes join it."""

    mode: str = "router"
    listen: tuple[str, ...] = ("tcp/127.0.0.1:7447",)
    connect: tuple[str, ...] = ()
    multicast_scouting: bool = False
    config: str | None = None
    cfg: tuple[str, ...] = ()
    #: node processes join as peers (they reach each other directly once the
    #: router has introduced them: one hop less than through the router, about
    #: 20% lower latency measured here) or as clients of the router
    node_mode: str = "peer"


@dataclass(frozen=True)
class SecuritySection:
    """The secure profile: links to other devices are TLS with mutual
    authentication by the workspace CA, and the router enforces the
    workspace's access rules (``sarw_edge.security``)."""

    #: the directory written by ``sarw-edge certs`` (absolute once loaded)
    certs: str
    #: names and addresses other devices reach this one by (the certificate's)
    hosts: tuple[str, ...] = ()
    acl: bool = True


@dataclass(frozen=True)
class SupervisorSection:
    backoff_initial_s: float = 0.5
    backoff_max_s: float = 10.0
    grace_s: float = 3.0
    #: a node that runs this long is stable: its next exit restarts it after
    #: ``backoff_initial_s`` again (an exit sooner doubles the delay)
    stable_s: float = 10.0
    #: this many quick exits in a row and ``status`` calls the node crash-looping
    crash_loop_after: int = 3


@dataclass(frozen=True)
class NodeSpec:
    """One node process of a device (replicas already expanded)."""

    id: str
    kind: str
    params: dict[str, Any] = field(default_factory=dict)
    restart: str = "always"
    stop_device_on_exit: bool = False
    #: a configuration error of this node (exit code 2) leaves it stopped
    #: while the device goes on, instead of stopping the device
    optional: bool = False
    env: dict[str, str] = field(default_factory=dict)
    health_hz: float = 1.0
    seed: int = 0
    #: where in the file it was declared, for messages
    line: int = 0
    #: an external process (its argv) instead of a node kind: ``kind`` is "external"
    command: tuple[str, ...] = ()
    #: the id the file gives (``vpt`` for replicas ``vpt-0`` ...; the id itself otherwise)
    group: str = ""
    #: its replica count follows the cores of the machine that runs it (no ``replicas`` given)
    replicas_follow_cores: bool = False


@dataclass(frozen=True)
class DeviceFile:
    path: str
    workspace: str
    device: str
    zenoh: ZenohSection
    supervisor: SupervisorSection
    nodes: tuple[NodeSpec, ...]
    role: str | None = None
    security: SecuritySection | None = None
    #: the device's settings (``settings:``), as the file gives them
    settings: dict[str, Any] = field(default_factory=dict)
    #: the line of each dotted field path (``zenoh.listen[0]``), for messages
    lines: dict[str, int] = field(default_factory=dict, compare=False, repr=False)

    def at(self, where: str) -> str:
        """``FILE:LINE: FIELD`` of a field of the file, for messages."""
        loc = _Located(self.path)
        loc.lines = self.lines
        return f"{self.path}:{loc.line_of(where)}: {where}"

    @property
    def node_endpoint(self) -> str:
        """The endpoint node processes connect to: the first plain ``listen``
        one (TLS endpoints are for other devices), with an any-address replaced
        by loopback."""
        return node_endpoint(self.zenoh.listen)

    def exposed(self) -> list[str]:
        """The listen endpoints reachable from beyond this host."""
        return [ep for ep in self.zenoh.listen if beyond_loopback(ep)]

    def summary(self) -> str:
        z = self.zenoh
        lines = [
            f"{self.path}: ok",
            f"  workspace {self.workspace}, device {self.device}",
            f"  zenoh {z.mode} listening on {', '.join(z.listen)}"
            + (f", connecting to {', '.join(z.connect)}" if z.connect else "")
            + f"; nodes join as {z.node_mode} via {self.node_endpoint}",
            f"  role {self.role or '-'}; "
            + (
                f"secure profile: TLS with the workspace CA in {self.security.certs}"
                + (", access rules on" if self.security.acl else ", access rules OFF")
                if self.security
                else "insecure profile (no TLS, no access rules: one machine only)"
            ),
            f"  {len(self.nodes)} node process(es):",
        ]
        if self.settings:
            lines.insert(-1, "  settings: " + ", ".join(f"{k} {v}" for k, v in self.settings.items()))
        for n in self.nodes:
            extra = (" stop_device_on_exit" if n.stop_device_on_exit else "") + (" optional" if n.optional else "")
            what = f"command {' '.join(n.command)}" if n.command else f"params {n.params}"
            lines.append(f"    {n.id:<20} {n.kind:<16} restart {n.restart}{extra} {what}")
        return "\n".join(lines)


# --------------------------------------------------------------------------- endpoints

_LOOPBACK_HOSTS = ("localhost", "::1", "[::1]")
_ANY_HOSTS = ("0.0.0.0", "[::]", "::", "")


def endpoint_host(ep: str) -> tuple[str, str, str]:
    """(protocol, host, port) of ``proto/host:port`` (config ``#...`` suffix dropped)."""
    proto, _, rest = ep.split("#", 1)[0].partition("/")
    host, _, port = rest.rpartition(":")
    return proto, host, port


def beyond_loopback(ep: str) -> bool:
    """Whether an endpoint can be reached (listen) or reaches (connect) beyond this host."""
    proto, host, _ = endpoint_host(ep)
    if proto.startswith("unixsock"):
        return False
    return not (host in _LOOPBACK_HOSTS or host.startswith("127."))


def node_endpoint(listen: tuple[str, ...]) -> str:
    """The endpoint a device's nodes join: its first plain listen endpoint
    (any-address replaced by loopback); the first one when all are TLS."""
    plain = [ep for ep in listen if not ep.startswith(("tls/", "quic/"))]
    proto, host, port = endpoint_host((plain or list(listen))[0])
    if host in _ANY_HOSTS:
        host = "127.0.0.1"
    return f"{proto}/{host}:{port}"


# --------------------------------------------------------------------------- YAML with lines


class _Located:
    """The file's values, and the line of every dotted path (``nodes[0].params``)."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.lines: dict[str, int] = {}

    def line_of(self, where: str) -> int:
        w = where
        while w:
            if w in self.lines:
                return self.lines[w]
            cut = max(w.rfind("."), w.rfind("["))
            w = w[:cut] if cut > 0 else ""
        return self.lines.get("", 1)

    def error(self, where: str, msg: str) -> ConfigError:
        return ConfigError(f"{self.path}:{self.line_of(where)}: {where or '<file>'}: {msg}", field=where or None)


def _compose(text: str, loc: _Located) -> Any:
    try:
        loader = yaml.SafeLoader(text)  # it already refuses unprintable characters
    except yaml.YAMLError as err:
        raise ConfigError(f"{loc.path}: not valid YAML: {err}") from None
    try:
        root = loader.get_single_node()
        if root is None:
            raise loc.error("", "the file is empty: expected a mapping with workspace, device and nodes")
        return _plain(loader, root, "", loc)
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        line = mark.line + 1 if mark is not None else 1
        raise ConfigError(f"{loc.path}:{line}: not valid YAML: {err.problem or err}", field=None) from None
    except yaml.YAMLError as err:
        raise ConfigError(f"{loc.path}: not valid YAML: {err}") from None
    finally:
        loader.dispose()


def _plain(loader: yaml.SafeLoader, node: yaml.Node, where: str, loc: _Located) -> Any:
    loc.lines.setdefault(where, node.start_mark.line + 1)
    if isinstance(node, yaml.MappingNode):
        out: dict[Any, Any] = {}
        for knode, vnode in node.value:
            k = loader.construct_object(knode, deep=True)
            if not isinstance(k, str):
                loc.lines[where + ".<key>"] = knode.start_mark.line + 1
                raise loc.error(where + ".<key>", f"keys must be strings, got {k!r}")
            sub = f"{where}.{k}" if where else k
            if k in out:
                loc.lines[sub] = knode.start_mark.line + 1
                raise loc.error(sub, "duplicate key")
            loc.lines[sub] = knode.start_mark.line + 1
            out[k] = _plain(loader, vnode, sub, loc)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_plain(loader, v, f"{where}[{i}]", loc) for i, v in enumerate(node.value)]
    return loader.construct_object(node, deep=True)


# --------------------------------------------------------------------------- checking


class _Section:
    """Strict reads from one mapping of the file."""

    def __init__(self, loc: _Located, data: Any, where: str, known: tuple[str, ...]) -> None:
        self.loc = loc
        self.where = where
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise loc.error(where, f"expected a mapping, got {_tname(data)}")
        unknown = [k for k in data if k not in known]
        if unknown:
            raise loc.error(self._at(unknown[0]), f"unknown key {unknown[0]!r} (known: {', '.join(known)})")
        self.data = data

    def _at(self, key: str) -> str:
        return f"{self.where}.{key}" if self.where else key

    def get(self, key: str, check: Callable[[Any, str], Any], default: Any = ..., *, required: bool = False) -> Any:
        if key not in self.data or (self.data[key] is None and not required and default is not ...):
            if required or default is ...:
                raise self.loc.error(self._at(key), "required field missing")
            return default
        return check(self.data[key], self._at(key))


def _tname(v: Any) -> str:
    return "null" if v is None else type(v).__name__


def _checker(loc: _Located) -> dict[str, Callable[[Any, str], Any]]:
    def string(v: Any, w: str) -> str:
        if type(v) is not str:
            raise loc.error(w, f"expected a string, got {_tname(v)} {v!r}")
        return v

    def ident(v: Any, w: str) -> str:
        s = string(v, w)
        try:
            keys.check_id(s, w)
        except SarwError as err:
            raise loc.error(w, err.message) from None
        return s

    def boolean(v: Any, w: str) -> bool:
        if type(v) is not bool:
            raise loc.error(w, f"expected true or false, got {_tname(v)} {v!r}")
        return v

    def number(v: Any, w: str) -> float:
        if type(v) not in (int, float) or v != v or v < 0:
            raise loc.error(w, f"expected a number >= 0, got {_tname(v)} {v!r}")
        return float(v)

    def positive_int(v: Any, w: str) -> int:
        if type(v) is not int or v < 1:
            raise loc.error(w, f"expected an integer >= 1, got {_tname(v)} {v!r}")
        return v

    def integer(v: Any, w: str) -> int:
        if type(v) is not int:
            raise loc.error(w, f"expected an integer, got {_tname(v)} {v!r}")
        return v

    def strings(v: Any, w: str) -> tuple[str, ...]:
        if not isinstance(v, list):
            raise loc.error(w, f"expected a list of strings, got {_tname(v)}")
        return tuple(string(x, f"{w}[{i}]") for i, x in enumerate(v))

    def endpoints(v: Any, w: str) -> tuple[str, ...]:
        out = strings(v, w)
        for i, ep in enumerate(out):
            m = _ENDPOINT.match(ep)
            if not m or ":" not in m.group(2):
                raise loc.error(f"{w}[{i}]", f"expected an endpoint like tcp/127.0.0.1:7447, got {ep!r}")
        return out

    def env(v: Any, w: str) -> dict[str, str]:
        if not isinstance(v, dict):
            raise loc.error(w, f"expected a mapping of strings, got {_tname(v)}")
        return {k: string(x, f"{w}.{k}") for k, x in v.items()}

    def mapping(v: Any, w: str) -> dict[str, Any]:
        if not isinstance(v, dict):
            raise loc.error(w, f"expected a mapping, got {_tname(v)}")
        return v

    def cfg(v: Any, w: str) -> tuple[str, ...]:
        out = strings(v, w)
        for i, c in enumerate(out):
            if ":" not in c:
                raise loc.error(f"{w}[{i}]", f"expected KEY:VALUE, got {c!r}")
        return out

    return {
        "string": string,
        "ident": ident,
        "bool": boolean,
        "number": number,
        "positive_int": positive_int,
        "int": integer,
        "endpoints": endpoints,
        "env": env,
        "mapping": mapping,
        "cfg": cfg,
        "strings": strings,
    }


def _one_of(loc: _Located, choices: tuple[str, ...]) -> Callable[[Any, str], str]:
    def check(v: Any, w: str) -> str:
        if v not in choices:
            raise loc.error(w, f"expected one of {', '.join(choices)}, got {v!r}")
        return str(v)

    return check


def _default_replicas(kind: str) -> int:
    return (os.cpu_count() or 1) if kind == "vpt-worker" else 1


def parse_device(
    text: str, path: str = "<string>", base_dir: str | None = None, *, check_files: bool = True
) -> DeviceFile:
    """Check a device file's text; ``path`` names it in errors. ``check_files``:
    the files its nodes' parameters name are checked too (see :func:`_check_files`)."""
    loc = _Located(path)
    data = _compose(text, loc)
    c = _checker(loc)
    top = _Section(
        loc, data, "", ("workspace", "device", "role", "settings", "zenoh", "security", "supervisor", "nodes")
    )
    workspace = top.get("workspace", c["ident"], required=True)
    device = top.get("device", c["ident"], required=True)
    role = top.get("role", _roles(loc), None)
    settings: dict[str, Any] = top.get("settings", c["mapping"], {})

    z = _Section(
        loc,
        top.data.get("zenoh"),
        "zenoh",
        ("mode", "listen", "connect", "multicast_scouting", "config", "cfg", "node_mode"),
    )
    d = ZenohSection()
    config = z.get("config", c["string"], None)
    if config is not None and base_dir is not None and not os.path.isabs(config):
        config = os.path.join(base_dir, config)
    zenoh = ZenohSection(
        mode=z.get("mode", _one_of(loc, ("router", "peer", "client")), d.mode),
        listen=z.get("listen", c["endpoints"], d.listen),
        connect=z.get("connect", c["endpoints"], d.connect),
        multicast_scouting=z.get("multicast_scouting", c["bool"], d.multicast_scouting),
        config=config,
        cfg=z.get("cfg", c["cfg"], d.cfg),
        node_mode=z.get("node_mode", _one_of(loc, ("client", "peer")), d.node_mode),
    )
    if not zenoh.listen:
        raise loc.error("zenoh.listen", "expected at least one endpoint: the device's nodes connect to the first")
    if endpoint_host(node_endpoint(zenoh.listen))[2] == "0":
        raise loc.error("zenoh.listen[0]", "port 0 is not allowed: the nodes must know which port to connect to")
    security = _security(loc, c, top.data.get("security"), base_dir, zenoh, role)

    s = _Section(
        loc,
        top.data.get("supervisor"),
        "supervisor",
        ("backoff_initial_s", "backoff_max_s", "grace_s", "stable_s", "crash_loop_after"),
    )
    ds = SupervisorSection()
    sup = SupervisorSection(
        backoff_initial_s=s.get("backoff_initial_s", c["number"], ds.backoff_initial_s),
        backoff_max_s=s.get("backoff_max_s", c["number"], ds.backoff_max_s),
        grace_s=s.get("grace_s", c["number"], ds.grace_s),
        stable_s=s.get("stable_s", c["number"], ds.stable_s),
        crash_loop_after=s.get("crash_loop_after", c["positive_int"], ds.crash_loop_after),
    )

    raw_nodes = top.get("nodes", lambda v, w: v, required=True)
    if not isinstance(raw_nodes, list):
        raise loc.error("nodes", f"expected a list of nodes, got {_tname(raw_nodes)}")
    nodes: list[NodeSpec] = []
    seen: dict[str, str] = {}
    read: set[str] = set()
    for i, raw in enumerate(raw_nodes):
        for spec in _node(loc, c, raw, f"nodes[{i}]", base_dir, settings, read, check_files):
            if spec.id in seen:
                raise loc.error(f"nodes[{i}].id", f"duplicate node id {spec.id!r} (also at {seen[spec.id]})")
            seen[spec.id] = f"line {spec.line}"
            nodes.append(spec)
    for name in settings:
        if name not in read:
            raise loc.error(
                f"settings.{name}",
                "no node of this device reads it (a setting goes to each node whose parameters have a field of "
                "that name and do not set it)",
            )
    dev = DeviceFile(path, workspace, device, zenoh, sup, tuple(nodes), role, security, dict(settings), loc.lines)
    if security is not None and security.acl:
        from sarw_edge.security.policy import device_rules

        device_rules(dev)  # a node whose keys the role does not allow: refused here
    return dev


def _roles(loc: _Located) -> Callable[[Any, str], str]:
    from sarw_edge.security.policy import role_names

    return _one_of(loc, tuple(role_names()))


def _security(
    loc: _Located,
    c: dict[str, Callable[[Any, str], Any]],
    raw: Any,
    base_dir: str | None,
    z: ZenohSection,
    role: str | None,
) -> SecuritySection | None:
    if raw is None:
        return None
    s = _Section(loc, raw, "security", ("certs", "hosts", "acl"))
    certs = s.get("certs", c["string"], required=True)
    if base_dir is not None and not os.path.isabs(certs):
        certs = os.path.join(base_dir, certs)
    sec = SecuritySection(
        certs=os.path.normpath(certs),
        hosts=s.get("hosts", c["strings"], ()),
        acl=s.get("acl", c["bool"], True),
    )
    if role is None:
        raise loc.error("role", "required with security: the role bounds the device's access rules")
    for field_, eps in (("listen", z.listen), ("connect", z.connect)):
        for i, ep in enumerate(eps):
            if beyond_loopback(ep) and not ep.startswith(("tls/", "quic/")):
                raise loc.error(
                    f"zenoh.{field_}[{i}]",
                    f"{ep!r} reaches beyond this host without TLS; with security, other devices are "
                    "reached over tls/HOST:PORT (plain endpoints on loopback only)",
                )
    plain_local = [ep for ep in z.listen if not beyond_loopback(ep) and not ep.startswith(("tls/", "quic/"))]
    if not plain_local:
        raise loc.error(
            "zenoh.listen",
            "with security, the device's nodes join over loopback: expected an endpoint like tcp/127.0.0.1:7447",
        )
    return sec


def _node(
    loc: _Located,
    c: dict[str, Callable[[Any, str], Any]],
    raw: Any,
    where: str,
    base_dir: str | None,
    settings: dict[str, Any],
    read: set[str],
    check_files: bool = True,
) -> list[NodeSpec]:
    from sarw_edge.kinds import node_class

    n = _Section(
        loc,
        raw,
        where,
        (
            "id",
            "kind",
            "params",
            "replicas",
            "restart",
            "stop_device_on_exit",
            "optional",
            "env",
            "health_hz",
            "seed",
            "command",
        ),
    )
    node_id = n.get("id", c["ident"], required=True)
    if "command" in n.data:
        return [_external(loc, c, n, node_id, where)]
    kind = n.get("kind", c["string"], required=True)
    try:
        cls = node_class(kind)
    except ConfigError as err:
        raise loc.error(f"{where}.kind", err.message) from None
    except Exception as err:  # a node module that fails to import
        raise loc.error(f"{where}.kind", f"node kind {kind!r} failed to load: {type(err).__name__}: {err}") from None
    own = n.get("params", c["mapping"], {})
    fields = {f.name for f in dataclasses.fields(cls.Params)} if dataclasses.is_dataclass(cls.Params) else set()
    inherited = {k: v for k, v in settings.items() if k in fields and k not in own}
    read.update(inherited)
    params = {**inherited, **own}
    try:
        parsed = parse_params(cls.Params, params, f"{where}.params")
    except ConfigError as err:
        at = err.field or f"{where}.params"
        name = at.removeprefix(f"{where}.params.").split(".")[0].split("[")[0]
        if name in inherited:
            at = f"settings.{name}" + at.removeprefix(f"{where}.params.{name}")
        raise loc.error(at, err.message.partition(": ")[2] or err.message) from None
    origin = {name: f"settings.{name}" for name in inherited}
    params = _check_files(loc, cls.Params, parsed, params, f"{where}.params", base_dir, origin, check_files)
    follow_cores = kind == "vpt-worker" and "replicas" not in n.data
    replicas = n.get("replicas", c["positive_int"], _default_replicas(kind))
    health_hz = n.get("health_hz", c["number"], 1.0)
    if health_hz <= 0:
        raise loc.error(f"{where}.health_hz", f"expected a number > 0, got {health_hz}")
    common: dict[str, Any] = dict(
        kind=kind,
        params=params,
        restart=n.get("restart", _one_of(loc, RESTART), "always"),
        stop_device_on_exit=n.get("stop_device_on_exit", c["bool"], False),
        optional=n.get("optional", c["bool"], False),
        env=n.get("env", c["env"], {}),
        health_hz=health_hz,
        line=loc.line_of(where),
    )
    seed = n.get("seed", c["int"], 0)
    common["group"] = node_id
    common["replicas_follow_cores"] = follow_cores
    if replicas == 1 and not follow_cores:
        return [NodeSpec(id=node_id, seed=seed, **common)]
    return [NodeSpec(id=f"{node_id}-{r}", seed=seed + r, **common) for r in range(replicas)]


def _check_files(
    loc: _Located,
    cls: type[Any],
    parsed: Any,
    params: dict[str, Any],
    where: str,
    base_dir: str | None,
    at: dict[str, str] | None = None,
    check: bool = True,
) -> dict[str, Any]:
    """Resolve and check the parameters that name files (:func:`file_param`):
    the params with relative file names made absolute against ``base_dir``.
    ``at``: where in the file a parameter came from, when not ``where.NAME``
    (a device setting). ``check=False`` resolves without checking (files
    that are yet to be written, as ``sarw-edge certs`` reads its devices)."""
    out = dict(params)
    for name, fp in file_params(cls):
        value = fp.resolved(getattr(parsed, name), base_dir)
        if value != getattr(parsed, name):
            out[name] = value
            parsed = dataclasses.replace(parsed, **{name: value})
        if not check:
            continue
        try:
            fp.check(value, parsed)
        except SarwError as err:
            msg = err.message
            field_ = (at or {}).get(name, f"{where}.{name}")
            raise loc.error(field_, msg[len(name) + 2 :] if msg.startswith(f"{name}: ") else msg) from None
    return out


EXTERNAL = "external"


def _external(
    loc: _Located, c: dict[str, Callable[[Any, str], Any]], n: _Section, node_id: str, where: str
) -> NodeSpec:
    """An external process entry: a command line run and restarted as a node
    is, with no kind, parameters or replicas (it is not a sarw node)."""
    for k in ("kind", "params", "replicas", "health_hz", "seed"):
        if k in n.data:
            raise loc.error(f"{where}.{k}", "not allowed with 'command' (an external process is not a node kind)")
    command = n.get("command", c["strings"])
    if not command or not command[0]:
        raise loc.error(f"{where}.command", "expected a non-empty list: the program and its arguments")
    return NodeSpec(
        id=node_id,
        kind=EXTERNAL,
        restart=n.get("restart", _one_of(loc, RESTART), "always"),
        stop_device_on_exit=n.get("stop_device_on_exit", c["bool"], False),
        optional=n.get("optional", c["bool"], False),
        env=n.get("env", c["env"], {}),
        line=loc.line_of(where),
        command=command,
    )


def load_device(path: str | os.PathLike[str], *, check_files: bool = True) -> DeviceFile:
    """Read and check the device file at ``path`` (``check_files``: :func:`parse_device`)."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as err:
        raise ConfigError(f"{p}: cannot read: {err.strerror}", field=None) from None
    return parse_device(text, str(p), str(p.parent), check_files=check_files)
