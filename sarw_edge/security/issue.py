"""``sarw-edge certs FILE...``: certificates and the policy for a workspace.

Loads every device file (strictly, as ``up`` would), checks that they name
one workspace and distinct devices, then in the output directory (the files'
``security.certs``, or ``--out``): makes the workspace CA unless it is there
(``new_ca`` replaces it), issues a certificate per device (its role, and the
hosts it is reached by) and the inspection certificate(s), writes the access
policy computed from the files and its signature by the CA's key
(``policy.json.sig``, which every device checks), a zenoh CLI config for
inspection (owner-only, the inspection certificate and key inside it: it
works wherever it is copied),
and for each gateway a tokens file (``tokens-<device>.json``, owner-only): a
random token per headset, kept across runs (``new_tokens`` replaces them).
None of these files holds a path.
"""

from __future__ import annotations

import json
import os
import secrets
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from sarw_edge.errors import ConfigError
from sarw_edge.runtime.device import DeviceFile, endpoint_host, load_device
from sarw_edge.security.certs import DEFAULT_DAYS, INSPECT, CertDir, Identity, issue, sign_policy, write_private
from sarw_edge.security.policy import INSPECT as INSPECT_ROLE
from sarw_edge.security.policy import Policy, device_rules, inspect_rules
from sarw_edge.security.profile import write_zenoh_cli_config


@dataclass
class Report:
    out: Path
    ca_made: bool
    issued: list[str] = field(default_factory=list)
    policy: Path | None = None
    cli_config: Path | None = None
    tokens: list[Path] = field(default_factory=list)

    def text(self) -> str:
        lines = [f"{self.out}: workspace CA {'made' if self.ca_made else 'kept'} ({self.out / 'ca.pem'})"]
        lines += [
            f"  certificate {n}: {self.out / (n + '.pem')}, key {self.out / (n + '.key')} (0600)" for n in self.issued
        ]
        if self.policy is not None:
            lines.append(f"  access policy: {self.policy}, signed by the CA: {self.policy}.sig")
        if self.cli_config is not None:
            lines.append(f"  zenoh CLI config (inspection, its certificates and key inside): {self.cli_config} (0600)")
        lines += [f"  headset tokens (give each headset its own): {p} (0600)" for p in self.tokens]
        lines.append(
            "  copy to each device: ca.pem, policy.json, policy.json.sig and its own .pem/.key; keep ca.key off the devices"
        )
        return "\n".join(lines)


def _hosts(dev: DeviceFile) -> tuple[str, ...]:
    """The names a device is reached by: its id, its exposed listen hosts, ``security.hosts``."""
    hosts = [dev.device]
    for ep in dev.exposed():
        host = endpoint_host(ep)[1].strip("[]")
        if host not in ("0.0.0.0", "::", ""):
            hosts.append(host)
    if dev.security is not None:
        hosts += dev.security.hosts
    return tuple(dict.fromkeys(hosts))


def make_certs(
    files: Sequence[str | os.PathLike[str]],
    out: str | os.PathLike[str] | None = None,
    days: int = DEFAULT_DAYS,
    new_ca: bool = False,
    inspect: Sequence[str] = (INSPECT,),
    new_tokens: bool = False,
) -> Report:
    if not files:
        raise ConfigError("certs: expected at least one device file", field="files")
    devs = [load_device(f, check_files=False) for f in files]  # it writes some of the files they name
    workspaces = {d.workspace for d in devs}
    if len(workspaces) != 1:
        raise ConfigError(f"certs: expected device files of one workspace, got {sorted(workspaces)}", field="workspace")
    (workspace,) = workspaces
    seen: dict[str, str] = {}
    for d in devs:
        if d.device in seen:
            raise ConfigError(f"{d.path}: device {d.device!r} is also {seen[d.device]}", field="device")
        if d.role is None:
            raise ConfigError(f"{d.path}: role: required to be certified", field="role")
        seen[d.device] = d.path
    for name in inspect:
        if name in seen:
            raise ConfigError(f"certs: inspection name {name!r} is also a device ({seen[name]})", field="inspect")
    dirs = {os.path.normpath(d.security.certs) for d in devs if d.security is not None}
    if out is None:
        if len(dirs) != 1:
            raise ConfigError(
                f"certs: the device files name {len(dirs)} certificate directories ({sorted(dirs)}): give --out",
                field="out",
            )
        out = dirs.pop()
    if days < 1:
        raise ConfigError(f"certs: --days: expected >= 1, got {days}", field="days")
    certs = CertDir(out)
    ca_key, ca_cert, made = certs.ensure_ca(workspace, new=new_ca)
    report = Report(certs.path, made)
    policy = Policy(workspace)
    for d in devs:
        policy.devices[d.device] = device_rules(d)
    policy.check_agents()
    for d in devs:
        key, cert = issue(ca_key, ca_cert, Identity(d.device, d.role or "", workspace, _hosts(d)), days)
        certs.write(d.device, key, cert)
        report.issued.append(d.device)
    for name in inspect:
        policy.devices[name] = inspect_rules(workspace, name)
        key, cert = issue(ca_key, ca_cert, Identity(name, INSPECT_ROLE, workspace, (name,)), days)
        certs.write(name, key, cert)
        report.issued.append(name)
    for d in devs:
        humans = [h["human_id"] for n in d.nodes if n.kind == "gateway" for h in n.params.get("headsets", [])]
        if humans:
            report.tokens.append(_tokens(certs.path / f"tokens-{d.device}.json", humans, new_tokens))
    data = (policy.to_json() + "\n").encode()
    certs.policy.write_bytes(data)
    certs.policy_sig.write_bytes(sign_policy(ca_key, data))
    report.policy = certs.policy
    if inspect:
        report.cli_config = write_zenoh_cli_config(certs, inspect[0])
    return report


def _tokens(path: Path, humans: list[str], new: bool) -> Path:
    """A random token per human, those already in ``path`` kept unless ``new``."""
    old: dict[str, str] = {}
    if path.is_file() and not new:
        try:
            data = json.loads(path.read_text())
            old = {k: v for k, v in data.items() if isinstance(k, str) and isinstance(v, str)}
        except (OSError, ValueError, AttributeError):
            old = {}
    tokens = {h: old.get(h) or secrets.token_urlsafe(24) for h in humans}
    write_private(path, (json.dumps(tokens, indent=1, sort_keys=True) + "\n").encode())
    return path
