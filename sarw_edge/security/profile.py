"""The secure profile as zenoh settings: TLS with mutual authentication by
the workspace CA, and the default-deny access rules of the workspace policy.

:func:`device_cfg` checks a device's certificate and the policy before its
router opens (a wrong CA, an expired or someone else's certificate, a policy
that no longer matches the device file: each an error naming the file), then
returns ``KEY:VALUE`` settings for :class:`~sarw_edge.bus.zenoh_bus.ZenohSettings`.
:func:`tool_cfg` is the same for ``status``, ``inspect`` and node processes
joining a device from another host with a certificate of their own (the
inspection one by default).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from sarw_edge.errors import SecurityError
from sarw_edge.security.certs import INSPECT, CertDir, verify
from sarw_edge.security.policy import Policy, access_control, device_rules


def _cfg(key: str, value: Any) -> str:
    return f"{key}:{json.dumps(value)}"


def tls_section(certs: CertDir, name: str) -> dict[str, Any]:
    """``transport/link/tls`` for the identity ``name`` of ``certs``."""
    cert, key = str(certs.cert(name).resolve()), str(certs.key(name).resolve())
    return {
        "root_ca_certificate": str(certs.ca_cert.resolve()),
        "listen_certificate": cert,
        "listen_private_key": key,
        "connect_certificate": cert,
        "connect_private_key": key,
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
    try:
        text = certs.policy.read_text()
    except OSError as err:
        raise SecurityError(f"{certs.policy}: cannot read the workspace policy: {err.strerror}") from None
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
                f"(re-run sarw-edge certs with every device file, then copy {certs.policy} to every device)"
            )
        out.append(_cfg("access_control", access_control(policy, dev.device)))
    return tuple(out)


def tool_cfg(certs_dir: str | os.PathLike[str], name: str = INSPECT) -> tuple[str, ...]:
    """Settings for a tool joining a device over TLS as ``name`` (``--tls DIR``)."""
    certs = CertDir(certs_dir)
    check_identity(certs, name)
    return (_cfg("transport/link/tls", tls_section(certs, name)),)


def zenoh_cli_config(certs: CertDir, name: str = INSPECT) -> str:
    """A JSON5 config for the zenoh CLI (``zenoh --config FILE``) as ``name``."""
    conf = {
        "mode": "client",
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"link": {"tls": tls_section(certs, name)}},
    }
    return json.dumps(conf, indent=2) + "\n"


def write_zenoh_cli_config(certs: CertDir, name: str = INSPECT) -> Path:
    path = certs.path / f"{name}.json5"
    path.write_text(zenoh_cli_config(certs, name))
    return path
