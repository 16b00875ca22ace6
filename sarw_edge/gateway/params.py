"""The gateway node's parameters (the ``params:`` of a ``kind: gateway`` node
in a device file), checked when the file is loaded.

Its files -- ``tls_cert``, ``tls_key``, ``tokens_file`` -- are relative to
the device file. ``sarw-edge check`` refuses one that is there but does not
read (not a file, no PEM certificate, a key that is not the certificate's, a
tokens file that is no JSON object of strings) and lets one be missing, since
``sarw-edge certs`` loads the same device files to write them; the gateway's
start refuses a missing one (:func:`check_files`)."""

from __future__ import annotations

import json
import re
import ssl
from dataclasses import dataclass, field
from pathlib import Path

from sarw_edge.errors import ConfigError, KeyExprError
from sarw_edge.gateway.mapping import HeadsetParams, Mapping, RouteParams
from sarw_edge.gateway.payload import MAX_DEPTH
from sarw_edge.params import check_file, check_folder, file_param
from sarw_edge.protocol.codec import DEFAULT_LIMITS
from sarw_edge.protocol.keys import check_id
from sarw_edge.workspace.files import load_game, load_map


def read_tokens_file(path: str) -> dict[str, str]:
    """A tokens file's ``{human_id: token}``; a missing or unreadable file,
    or one that is no JSON object of strings, is a :class:`ConfigError`."""
    check_file(path, "tokens_file")
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as err:
        raise ConfigError(f"tokens_file: {path!r}: cannot read: {err}", field="tokens_file") from None
    if not isinstance(data, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in data.items()):
        raise ConfigError(f"tokens_file: {path!r}: expected a JSON object {{human_id: token}}", field="tokens_file")
    return data


def check_certificate(path: str) -> None:
    """``path`` is a readable file with a PEM certificate."""
    check_file(path, "tls_cert")
    try:
        ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT).load_verify_locations(cafile=path)
    except (OSError, ssl.SSLError, ValueError) as err:
        raise ConfigError(f"tls_cert: {path!r}: no PEM certificate in it ({err})", field="tls_cert") from None


def check_key(path: str, cert: str) -> None:
    """``path`` is a readable file with the private key of the certificate ``cert``."""
    check_file(path, "tls_key")
    try:
        # a key that asks for a password is refused here, not asked for on the terminal
        ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER).load_cert_chain(cert, path, password=lambda: b"")
    except (OSError, ssl.SSLError, ValueError) as err:
        raise ConfigError(
            f"tls_key: {path!r}: not an unencrypted PEM key of the certificate {cert!r} ({err})", field="tls_key"
        ) from None


def check_files(p: GatewayParams) -> None:
    """The gateway's files as its start needs them: each one named is there
    and reads (the TLS pair loads, the tokens file is a JSON object)."""
    if p.tokens_file:
        read_tokens_file(p.tokens_file)
    if p.tls_cert:
        check_certificate(p.tls_cert)
        check_key(p.tls_key, p.tls_cert)


def _check_tokens_file(value: str, p: GatewayParams) -> None:
    if value:
        read_tokens_file(value)


def _check_tls_cert(value: str, p: GatewayParams) -> None:
    if value:
        check_certificate(value)


def _check_app_dir(value: str, p: GatewayParams) -> None:
    if value:
        check_folder(value, "app_dir")


def _check_map(value: str, p: GatewayParams) -> None:
    if value:
        load_map(value)


def _check_game(value: str, p: GatewayParams) -> None:
    if value:
        load_game(value)


_COLOUR = re.compile(r"^#[0-9a-fA-F]{6}$")


def _check_tls_key(value: str, p: GatewayParams) -> None:
    if value:
        if p.tls_cert:
            check_key(value, p.tls_cert)
        else:
            check_file(value, "tls_key")


@dataclass(frozen=True)
class GatewayParams:
    host: str = "127.0.0.1"
    port: int = 9090
    #: open the WebSocket server (off: the hub runs inline, as under lockstep)
    serve: bool = True
    headsets: list[HeadsetParams] = field(default_factory=list)
    #: route templates for every headset (none given: the defaults)
    routes: list[RouteParams] | None = None
    #: a held hologram the app stopped moving is released after this long
    release_after_s: float = 1.0
    #: after a refusal, that client's moves of that hologram are ignored this long
    retry_after_s: float = 0.5
    claim_timeout_s: float = 3.0
    #: messages kept per client before the oldest are dropped
    queue_limit: int = 1000
    #: the one size limit of a rosbridge message, from the WebSocket to zenoh
    #: and back (a frame, a reassembled fragment, a RosMessage, a service call
    #: or answer between gateways); the reference server's is 10 MB too
    max_message_bytes: int = 10_000_000
    #: bytes waiting for one client; past them it has fallen behind and is
    #: closed (code 1008, the reason says so)
    client_queue_bytes: int = 16 * 1024 * 1024
    #: bytes waiting for all clients together; past them the client with the
    #: most waiting is closed
    total_queue_bytes: int = 128 * 1024 * 1024
    #: a connection whose send buffer has not drained for this long is dropped
    write_timeout_s: float = 10.0
    #: JSON (or CBOR) nested deeper than this is refused (the op object is level 1)
    max_depth: int = MAX_DEPTH
    ping_interval_s: float = 5.0
    ping_timeout_s: float = 5.0
    #: accepted tokens (``?token=`` or ``Authorization: Bearer``), speaking for
    #: any human; with headsets' own ``token`` they all are required; none: open
    tokens: list[str] = field(default_factory=list)
    #: a JSON file {human_id: token} (``sarw-edge certs`` writes one per
    #: gateway, readable by its owner only): each headset's own token, for
    #: headsets whose ``token`` is empty; keeps the secrets out of device files
    tokens_file: str = file_param("", _check_tokens_file)
    #: a PEM certificate and its key (both or neither) turn on wss://
    tls_cert: str = file_param("", _check_tls_cert)
    tls_key: str = file_param("", _check_tls_key)
    compression: bool = False
    #: carry unmapped topics over zenoh (``sarw/<ws>/ros/<topic>``)
    pass_through: bool = True
    services_prefix: str = "/sarw"
    #: relay rosbridge services between gateways (``sarw/<ws>/ros_srv/<service>``)
    relay_services: bool = True
    #: how long a call relayed to another gateway waits when the call gives no ``timeout``
    service_timeout_s: float = 5.0
    #: calls from other gateways waiting for a client here, at most
    max_remote_calls: int = 1000
    #: stamp frames with the message's stamp (else the gateway's clock)
    use_message_stamps: bool = False
    tick_hz: float = 20.0
    #: client publications waiting for the node thread (zenoh) before the
    #: oldest drop, in messages and in bytes
    event_limit: int = 5000
    event_bytes: int = 16 * 1024 * 1024
    #: the process's GIL switch interval while the server runs (0: leave Python's 5 ms)
    gil_switch_interval_s: float = 0.0005
    #: also publish ``human.head_map`` (the head in ``map`` with the newest
    #: Alignment); off when the alignment node does it
    publish_head_map: bool = False
    #: the headset app's folder, served at ``/`` and ``/app/`` ("": the one in
    #: the package, ``sarw_edge/data/headset_app/``)
    app_dir: str = file_param("", _check_app_dir)
    #: how close (m) a human must be to grab a hologram, for the app (``config.json``)
    reach_m: float = 1.0
    #: agent id -> ``#rrggbb``, for the app (``config.json``)
    colours: dict[str, str] = field(default_factory=dict)
    #: ``GET /models/<hash>.glb`` waits this long for the coordinator (then 504)
    model_timeout_s: float = 5.0
    #: GLB bytes of models the gateway keeps in memory, all together
    model_cache_bytes: int = 64 * 1024 * 1024
    #: the room (a scenario's name or file, a map_server map, a mesh): its mesh
    #: at ``GET /room.glb`` for the app of a headset whose world is ``map``
    #: ("": none); a map_server map has no mesh to give
    map: str = file_param("", _check_map, names=True)
    #: the game: its drop zone in ``config.json`` for the app of a headset
    #: whose world is ``map`` ("": none)
    game: str = file_param("", _check_game, names=True)

    def __post_init__(self) -> None:
        # checked when the device file is loaded (``sarw-edge check``), not at start
        Mapping.build(self.headsets, self.routes)
        if bool(self.tls_cert) != bool(self.tls_key):
            raise ConfigError("params.tls_cert/tls_key: expected both or neither", field="params.tls_key")
        if not 0 <= self.port <= 65535:
            raise ConfigError(f"params.port: expected 0..65535, got {self.port}", field="params.port")
        for name in (
            "queue_limit",
            "max_message_bytes",
            "max_remote_calls",
            "client_queue_bytes",
            "total_queue_bytes",
            "max_depth",
            "event_bytes",
        ):
            if getattr(self, name) < 1:
                raise ConfigError(f"params.{name}: expected >= 1, got {getattr(self, name)}", field=f"params.{name}")
        if self.service_timeout_s <= 0:
            raise ConfigError(
                f"params.service_timeout_s: expected > 0, got {self.service_timeout_s}",
                field="params.service_timeout_s",
            )
        if self.max_message_bytes > DEFAULT_LIMITS.max_str:
            raise ConfigError(
                f"params.max_message_bytes: expected at most {DEFAULT_LIMITS.max_str} (the protocol's longest "
                f"string, which carries a message between gateways), got {self.max_message_bytes}",
                field="params.max_message_bytes",
            )
        if not self.max_message_bytes <= self.client_queue_bytes <= self.total_queue_bytes:
            raise ConfigError(
                "params.client_queue_bytes: expected max_message_bytes <= client_queue_bytes <= total_queue_bytes, "
                f"got {self.max_message_bytes}, {self.client_queue_bytes}, {self.total_queue_bytes}",
                field="params.client_queue_bytes",
            )
        if self.write_timeout_s < 0:
            raise ConfigError(
                f"params.write_timeout_s: expected >= 0 (0: never), got {self.write_timeout_s}",
                field="params.write_timeout_s",
            )
        if not self.reach_m > 0:
            raise ConfigError(f"params.reach_m: expected > 0, got {self.reach_m}", field="params.reach_m")
        for agent, colour in self.colours.items():
            try:
                check_id(agent, "agent_id")
            except KeyExprError as err:
                raise ConfigError(f"params.colours: {err}", field="params.colours") from None
            if not _COLOUR.match(colour):
                raise ConfigError(
                    f"params.colours.{agent}: expected #rrggbb, got {colour!r}", field=f"params.colours.{agent}"
                )
        if not self.model_timeout_s > 0 or self.model_cache_bytes < 0:
            raise ConfigError(
                "params.model_timeout_s, model_cache_bytes: expected > 0 and >= 0, got "
                f"{self.model_timeout_s}, {self.model_cache_bytes}",
                field="params.model_timeout_s",
            )
        if self.release_after_s <= 0 or self.tick_hz <= 0:
            raise ConfigError("params.release_after_s, tick_hz: expected > 0", field="params.release_after_s")


def headset_tokens(p: GatewayParams) -> dict[str, str]:
    """token -> human id of every headset's own token: its ``token``, else its
    entry in ``tokens_file`` (read at start; a missing file is an error)."""
    from_file = read_tokens_file(p.tokens_file) if p.tokens_file else {}
    out = {}
    for h in p.headsets:
        tok = h.token or from_file.get(h.human_id, "")
        if tok:
            out[tok] = h.human_id
    return out
