"""The secure profile as zenoh settings: TLS with mutual authentication by
the workspace CA, and the default-deny access rules of the workspace policy.

:func:`device_cfg` checks a device's certificate and the policy before its
router opens (a wrong CA, an expired or someone else's certificate, a policy
that is unsigned, altered or signed by another CA, a policy that no longer
matches the device file: each an error naming the file), then
returns ``KEY:VALUE`` settings for :class:`~sarw_edge.bus.zenoh_bus.ZenohSettings`.
:func:`tool_cfg` is the same for ``status``, ``inspect`` and node processes
joining a device from another host with a certificate of their own (the
inspection one by default).

A router with access rules also says, on its loopback only, what its rules
let it see (:func:`device_view`): the view is the ``sarw`` entry of the
router's metadata, read from its admin space entry :data:`ADMIN_ROUTER`
(enabled read-only; the access rules let no other host ask it), so
``status`` and ``inspect`` on the device can tell a node they cannot see
from one that is silent. The router's ``metadata`` is sarw-edge's then.

:func:`zenoh_cli_config` holds the certificates and the key themselves
(base64 of the PEM files), no path: the file works wherever it is copied,
and is written readable by its owner only.
"""

from __future__ import annotations

import base64
import json
import os
from pathlib import Path
from typing import Any

from sarw_edge.errors import SecurityError
from sarw_edge.node.uses import Action
from sarw_edge.security.certs import INSPECT, CertDir, verify, verify_policy, write_private
from sarw_edge.security.policy import INSPECT as INSPECT_ROLE
from sarw_edge.security.policy import Policy, access_control, device_rules, minimal

#: the router's own admin space entry, whose ``metadata`` holds the device's view
ADMIN_ROUTER = "@/*/router"
#: the entry of the router's metadata that holds it
VIEW_KEY = "sarw"


def _cfg(key: str, value: Any) -> str:
    return f"{key}:{json.dumps(value)}"


def tls_section(certs: CertDir, name: str, embed: bool = False) -> dict[str, Any]:
    """``transport/link/tls`` for the identity ``name`` of ``certs``: the
    files' paths, or with ``embed`` their contents (base64 of the PEM text)."""
    files = {"root_ca_certificate": certs.ca_cert}
    for side in ("listen", "connect"):
        files[f"{side}_certificate"] = certs.cert(name)
        files[f"{side}_private_key"] = certs.key(name)
    if embed:
        try:
            got = {f"{k}_base64": base64.b64encode(p.read_bytes()).decode() for k, p in files.items()}
        except OSError as err:
            raise SecurityError(f"{err.filename}: cannot read: {err.strerror}") from None
    else:
        got = {k: str(p.resolve()) for k, p in files.items()}
    return {
        **got,
        "enable_mtls": True,
        "verify_name_on_connect": True,
        "close_link_on_expiration": True,
    }


def check_identity(certs: CertDir, name: str, role: str | None = None) -> None:
    """The certificate of ``name`` exists, is the workspace CA's, valid now,
    names ``name`` and (when given) ``role``; its key is the owner's only."""
    for p in (certs.ca_cert, certs.cert(name), certs.key(name)):
        if not p.is_file():
            raise SecurityError(f"{p}: not found (make it with: sarw-edge certs DEVICE_FILES --out {certs.path})")
    ident = verify(certs.cert(name), certs.ca_cert)
    if ident.common_name != name:
        raise SecurityError(f"{certs.cert(name)}: expected common name {name!r}, got {ident.common_name!r}")
    if role is not None and ident.role != role:
        raise SecurityError(f"{certs.cert(name)}: expected role {role!r}, got {ident.role!r} (re-run sarw-edge certs)")
    mode = os.stat(certs.key(name)).st_mode & 0o777
    if mode & 0o077:
        raise SecurityError(f"{certs.key(name)}: expected readable by its owner only (0600), got {mode:04o}")


def load_policy(certs: CertDir) -> Policy:
    """The workspace policy of ``certs``, read only once its signature
    (``policy.json.sig``) verifies against the workspace CA (``ca.pem``)."""
    data = verify_policy(certs.policy, certs.policy_sig, certs.ca_cert)
    try:
        text = data.decode()
    except UnicodeDecodeError as err:
        raise SecurityError(f"{certs.policy}: not UTF-8: {err}", field="policy") from None
    return Policy.from_json(text, str(certs.policy))


def device_cfg(dev: Any) -> tuple[str, ...]:
    """The zenoh settings of a device file's secure profile (none without one)."""
    sec = dev.security
    if sec is None:
        return ()
    certs = CertDir(sec.certs)
    check_identity(certs, dev.device, dev.role)
    out = [_cfg("transport/link/tls", tls_section(certs, dev.device))]
    if sec.acl:
        policy = load_policy(certs)
        if policy.workspace != dev.workspace:
            raise SecurityError(f"{certs.policy}: expected workspace {dev.workspace!r}, got {policy.workspace!r}")
        mine = device_rules(dev)
        have = policy.devices.get(dev.device)
        if have is None or have.as_dict() != mine.as_dict():
            raise SecurityError(
                f"{certs.policy}: the rules of device {dev.device!r} differ from its device file {dev.path} "
                f"(re-run sarw-edge certs with every device file, then copy {certs.policy} and "
                f"{certs.policy_sig.name} to every device)"
            )
        acl = access_control(policy, dev.device)
        out.append(_cfg("access_control", acl))
        out += view_cfg(policy, dev.device, acl)
    return tuple(out)


def view_cfg(policy: Policy, local: str, acl: dict[str, Any] | None = None) -> tuple[str, ...]:
    """Settings that put the view of device ``local`` (:func:`device_view`)
    in its router's metadata and open the admin space read-only, for
    ``status`` and ``inspect`` on its loopback (the only subject of the
    rules ``acl`` that may ask it)."""
    return (
        _cfg("adminspace", {"enabled": True, "permissions": {"read": True, "write": False}}),
        _cfg("metadata", {VIEW_KEY: device_view(policy, local, acl)}),
    )


def _local_asks(acl: dict[str, Any]) -> list[str]:
    """The workspace keys a process on loopback may ask, by the ``local`` policy of ``acl``."""
    ids = {rid for p in acl["policies"] if p["id"] == "local" for rid in p["rules"]}
    return minimal(
        k
        for r in acl["rules"]
        if r["id"] in ids and "query" in r["messages"] and "ingress" in r["flows"]
        for k in r["key_exprs"]
        if not k.startswith("@")
    )


def device_view(policy: Policy, local: str, acl: dict[str, Any] | None = None) -> dict[str, Any]:
    """What a process on the loopback of device ``local`` can see through its
    router, by the rules: ``sees``, the keys whose puts reach the router (its
    own nodes' and, from other devices, what it subscribes, or for a relay
    what each device publishes); ``watches``, the liveliness tokens; ``asks``,
    the keys it may query (what the device's nodes may, its supervisor's
    report, its nodes' presence); ``devices``, every device of the policy."""
    own = policy.devices[local]
    others = [dr for name, dr in sorted(policy.devices.items()) if name != local]
    if own.relay:  # every device's link comes in here, with what that device may send
        puts = [k for dr in others for k in dr.rules.get(Action.PUBLISH, [])]
        tokens = [k for dr in others for k in dr.rules.get(Action.TOKEN, [])]
    else:  # the relay sends it what it subscribes and watches
        puts = list(own.rules.get(Action.SUBSCRIBE, []))
        tokens = list(own.rules.get(Action.WATCH, []))
    acl = acl if acl is not None else access_control(policy, local)
    return {
        "workspace": policy.workspace,
        "device": local,
        "role": own.role,
        "relay": own.relay,
        "devices": sorted(name for name, dr in policy.devices.items() if dr.role != INSPECT_ROLE),
        "sees": minimal([*own.rules.get(Action.PUBLISH, []), *puts]),
        "watches": minimal([*own.rules.get(Action.TOKEN, []), *tokens]),
        "asks": _local_asks(acl),
    }


def tool_cfg(certs_dir: str | os.PathLike[str], name: str = INSPECT) -> tuple[str, ...]:
    """Settings for a tool joining a device over TLS as ``name`` (``--tls DIR``)."""
    certs = CertDir(certs_dir)
    check_identity(certs, name)
    return (_cfg("transport/link/tls", tls_section(certs, name)),)


def zenoh_cli_config(certs: CertDir, name: str = INSPECT) -> str:
    """A JSON5 config for the zenoh CLI (``zenoh --config FILE``) as ``name``,
    holding the CA's and ``name``'s certificates and key (no paths)."""
    conf = {
        "mode": "client",
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"link": {"tls": tls_section(certs, name, embed=True)}},
    }
    return json.dumps(conf, indent=2) + "\n"


def write_zenoh_cli_config(certs: CertDir, name: str = INSPECT) -> Path:
    """``<name>.json5`` in ``certs``, readable by its owner only (it holds the key)."""
    path = certs.path / f"{name}.json5"
    write_private(path, zenoh_cli_config(certs, name).encode())
    return path
