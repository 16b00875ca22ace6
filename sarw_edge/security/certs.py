"""The workspace CA and the devices' certificates (``sarw-edge certs``).

One directory per workspace::

    ca.pem  ca.key                    the workspace CA (keep ca.key off the devices)
    <device>.pem  <device>.key        a device's certificate and key (CN = device id,
                                      OU = its role, O = the workspace)
    inspect.pem  inspect.key          the inspection certificate (role ``inspect``)
    policy.json                       the access rules (:mod:`sarw_edge.security.policy`)
    policy.json.sig                   the CA's signature of policy.json's bytes

Keys are ECDSA P-256 in PKCS#8 PEM, written readable by their owner only
(0600) -- rustls, which zenoh's TLS uses, reads them. A certificate names the
hosts its device is reached by (subject alternative names: its id, the hosts
of its listen endpoints and the device file's ``security.hosts``), since
zenoh checks the name of the router it connects to against them.

The policy is signed by the CA's key (:func:`sign_policy`): a detached
signature of the file's exact bytes, ECDSA P-256 with SHA-256, DER in base64
on one line, over :data:`POLICY_CONTEXT` followed by the bytes (so it can be
taken for no other signature of the CA). A device checks it against
``ca.pem`` before it reads a rule (:func:`verify_policy`).

The CA is made once and reused; certificates are issued anew on every run
(rotation: run again, copy, restart). ``--new-ca`` replaces the CA, which is
also how a stolen device is shut out for good (``docs/security.md``).
"""

from __future__ import annotations

import base64
import binascii
import datetime as dt
import ipaddress
import os
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from sarw_edge.errors import SecurityError

CA_NAME = "ca"
INSPECT = "inspect"
DEFAULT_DAYS = 365
CA_DAYS = 3650
#: what a policy's signature covers before the policy's bytes
POLICY_CONTEXT = b"sarw-edge workspace policy\n"

Key = ec.EllipticCurvePrivateKey


@dataclass(frozen=True)
class Identity:
    """What a certificate says about its holder."""

    common_name: str
    role: str
    workspace: str
    hosts: tuple[str, ...] = ()
    not_after: dt.datetime | None = None
    serial: int = 0


@dataclass(frozen=True)
class Issued:
    """Paths of one certificate and its key."""

    name: str
    cert: Path
    key: Path


def _now() -> dt.datetime:
    return dt.datetime.now(dt.UTC)


def _new_key() -> Key:
    return ec.generate_private_key(ec.SECP256R1())


def write_private(path: Path, data: bytes) -> None:
    """Write ``data`` readable by the owner only, atomically (never briefly 0644)."""
    tmp = path.with_name(f".{path.name}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    try:
        os.fchmod(fd, 0o600)  # an umask or an old file cannot widen it
        os.write(fd, data)
    finally:
        os.close(fd)
    os.replace(tmp, path)


def _key_pem(key: Key) -> bytes:
    return key.private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()
    )


def _cert_pem(cert: x509.Certificate) -> bytes:
    return cert.public_bytes(serialization.Encoding.PEM)


def _name(cn: str, role: str, workspace: str) -> x509.Name:
    return x509.Name(
        [
            x509.NameAttribute(NameOID.ORGANIZATION_NAME, f"sarw-edge {workspace}"),
            x509.NameAttribute(NameOID.ORGANIZATIONAL_UNIT_NAME, role),
            x509.NameAttribute(NameOID.COMMON_NAME, cn),
        ]
    )


def _san(hosts: tuple[str, ...]) -> x509.SubjectAlternativeName:
    names: list[x509.GeneralName] = []
    for h in dict.fromkeys(hosts):
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(h)))
        except ValueError:
            names.append(x509.DNSName(h))
    return x509.SubjectAlternativeName(names)


def make_ca(workspace: str, days: int = CA_DAYS) -> tuple[Key, x509.Certificate]:
    key = _new_key()
    name = _name(f"sarw-edge {workspace} CA", "ca", workspace)
    now = _now()
    cert = (
        x509.CertificateBuilder()
        .subject_name(name)
        .issuer_name(name)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,  # the workspace policy's signature
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                key_cert_sign=True,
                crl_sign=True,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
        .sign(key, hashes.SHA256())
    )
    return key, cert


def issue(
    ca_key: Key,
    ca_cert: x509.Certificate,
    who: Identity,
    days: int = DEFAULT_DAYS,
) -> tuple[Key, x509.Certificate]:
    """A certificate for ``who``, usable to listen (server) and to connect (client)."""
    key = _new_key()
    now = _now()
    hosts = who.hosts or (who.common_name,)
    cert = (
        x509.CertificateBuilder()
        .subject_name(_name(who.common_name, who.role, who.workspace))
        .issuer_name(ca_cert.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(
            x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]), critical=False
        )
        .add_extension(_san(hosts), critical=False)
        .add_extension(
            x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_cert.public_key()),  # type: ignore[arg-type]
            critical=False,
        )
        .sign(ca_key, hashes.SHA256())
    )
    return key, cert


# --------------------------------------------------------------------------- the directory


class CertDir:
    """The files of one workspace's certificates."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)

    @property
    def ca_cert(self) -> Path:
        return self.path / f"{CA_NAME}.pem"

    @property
    def ca_key(self) -> Path:
        return self.path / f"{CA_NAME}.key"

    @property
    def policy(self) -> Path:
        return self.path / "policy.json"

    @property
    def policy_sig(self) -> Path:
        return self.path / "policy.json.sig"

    def cert(self, name: str) -> Path:
        return self.path / f"{name}.pem"

    def key(self, name: str) -> Path:
        return self.path / f"{name}.key"

    def load_ca(self) -> tuple[Key, x509.Certificate]:
        try:
            cert = x509.load_pem_x509_certificate(self.ca_cert.read_bytes())
            key = serialization.load_pem_private_key(self.ca_key.read_bytes(), None)
        except (OSError, ValueError) as err:
            raise SecurityError(f"{self.path}: cannot read the workspace CA: {err}", field="ca") from None
        if not isinstance(key, ec.EllipticCurvePrivateKey):
            raise SecurityError(f"{self.ca_key}: expected an EC private key, got {type(key).__name__}", field="ca")
        return key, cert

    def ensure_ca(self, workspace: str, new: bool = False) -> tuple[Key, x509.Certificate, bool]:
        """The CA of this directory, made when missing (or when ``new``);
        the flag says whether it was made now."""
        self.path.mkdir(parents=True, exist_ok=True)
        if not new and self.ca_cert.is_file() and self.ca_key.is_file():
            key, cert = self.load_ca()
            return key, cert, False
        key, cert = make_ca(workspace)
        write_private(self.ca_key, _key_pem(key))
        self.ca_cert.write_bytes(_cert_pem(cert))
        return key, cert, True

    def write(self, name: str, key: Key, cert: x509.Certificate) -> Issued:
        write_private(self.key(name), _key_pem(key))
        self.cert(name).write_bytes(_cert_pem(cert))
        return Issued(name, self.cert(name), self.key(name))


def read_identity(path: str | os.PathLike[str]) -> Identity:
    """The identity a certificate file states (no verification)."""
    try:
        cert = x509.load_pem_x509_certificate(Path(path).read_bytes())
    except (OSError, ValueError) as err:
        raise SecurityError(f"{path}: not a PEM certificate: {err}", field="cert") from None
    return _identity(cert)


def _identity(cert: x509.Certificate) -> Identity:
    def attr(oid: x509.ObjectIdentifier) -> str:
        got = cert.subject.get_attributes_for_oid(oid)
        return str(got[0].value) if got else ""

    try:
        san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
        hosts = tuple(str(v) for v in san.get_values_for_type(x509.DNSName)) + tuple(
            str(v) for v in san.get_values_for_type(x509.IPAddress)
        )
    except x509.ExtensionNotFound:
        hosts = ()
    org = attr(NameOID.ORGANIZATION_NAME)
    return Identity(
        attr(NameOID.COMMON_NAME),
        attr(NameOID.ORGANIZATIONAL_UNIT_NAME),
        org.removeprefix("sarw-edge "),
        hosts,
        cert.not_valid_after_utc,
        cert.serial_number,
    )


def verify(cert_path: str | os.PathLike[str], ca_path: str | os.PathLike[str]) -> Identity:
    """Check that ``cert_path`` is signed by the CA at ``ca_path`` and valid now;
    return what it states. Raises :class:`SecurityError` naming what is wrong."""
    try:
        cert = x509.load_pem_x509_certificate(Path(cert_path).read_bytes())
        ca = x509.load_pem_x509_certificate(Path(ca_path).read_bytes())
    except (OSError, ValueError) as err:
        raise SecurityError(f"{cert_path}: cannot read the certificate or its CA: {err}", field="cert") from None
    try:
        cert.verify_directly_issued_by(ca)
    except (ValueError, TypeError) as err:
        raise SecurityError(f"{cert_path}: not issued by the workspace CA {ca_path}: {err}", field="cert") from None
    except Exception as err:  # cryptography's InvalidSignature has no common base
        raise SecurityError(
            f"{cert_path}: signature does not verify against {ca_path}: {err!r}", field="cert"
        ) from None
    now = _now()
    if not cert.not_valid_before_utc <= now <= cert.not_valid_after_utc:
        raise SecurityError(
            f"{cert_path}: expected valid now, valid {cert.not_valid_before_utc:%Y-%m-%d} to "
            f"{cert.not_valid_after_utc:%Y-%m-%d}",
            field="cert",
        )
    return _identity(cert)


# --------------------------------------------------------------------------- the policy's signature


def sign_policy(ca_key: Key, data: bytes) -> bytes:
    """The contents of ``policy.json.sig`` for the policy bytes ``data``:
    the CA's ECDSA (SHA-256) signature of :data:`POLICY_CONTEXT` + ``data``,
    DER in base64, one line."""
    sig = ca_key.sign(POLICY_CONTEXT + data, ec.ECDSA(hashes.SHA256()))
    return base64.b64encode(sig) + b"\n"


def verify_policy(
    policy_path: str | os.PathLike[str], sig_path: str | os.PathLike[str], ca_path: str | os.PathLike[str]
) -> bytes:
    """The bytes of the policy at ``policy_path`` once its signature
    ``sig_path`` verifies against the CA certificate ``ca_path``. Raises
    :class:`SecurityError` naming the policy when it is unsigned, altered or
    signed by another CA."""
    policy, sig_file, ca_file = Path(policy_path), Path(sig_path), Path(ca_path)
    fix = f"make both with sarw-edge certs and copy {policy.name} and {sig_file.name} to every device"
    try:
        data = policy.read_bytes()
    except OSError as err:
        raise SecurityError(f"{policy}: cannot read the workspace policy: {err.strerror}", field="policy") from None
    try:
        text = sig_file.read_bytes()
    except FileNotFoundError:
        raise SecurityError(f"{policy}: refused: unsigned (no {sig_file}; {fix})", field="policy") from None
    except OSError as err:
        raise SecurityError(f"{sig_file}: cannot read the policy's signature: {err.strerror}", field="policy") from None
    try:
        sig = base64.b64decode(text.strip(), validate=True)
    except (binascii.Error, ValueError):
        raise SecurityError(
            f"{policy}: refused: its signature {sig_file} is not one (expected base64 on one line; {fix})",
            field="policy",
        ) from None
    try:
        ca = x509.load_pem_x509_certificate(ca_file.read_bytes())
    except (OSError, ValueError) as err:
        raise SecurityError(f"{ca_file}: cannot read the workspace CA: {err}", field="ca") from None
    key = ca.public_key()
    if not isinstance(key, ec.EllipticCurvePublicKey):
        raise SecurityError(f"{ca_file}: expected an EC CA certificate, got {type(key).__name__}", field="ca")
    try:
        key.verify(sig, POLICY_CONTEXT + data, ec.ECDSA(hashes.SHA256()))
    except InvalidSignature:
        raise SecurityError(
            f"{policy}: refused: its signature {sig_file} does not verify against the workspace CA {ca_file} "
            f"(the policy was altered, or signed by another CA; {fix})",
            field="policy",
        ) from None
    return data
