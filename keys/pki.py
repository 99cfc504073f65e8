"""Certificates and keys for one robot, made with `cryptography` (x509), never by hand.

EC P-256 keys (rustls, zenoh's TLS, takes them), SHA-256 signatures. The robot's certificate
authority signs the robot's certificate (common name: the robot id, with the SANs the laptops
connect to) and one certificate per laptop or process (common name: its NAME). A private key is
written 0600 at creation (os.open with the mode, never chmod after) and never printed."""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

CA_DAYS = 3650
LEAF_DAYS = 825
# every certificate is valid from the epoch: a Pi without a real-time clock reads 1970 (or the time
# fake-hwclock saved at its last shutdown) until NTP answers, and the edge's TLS (rustls) judges the
# laptops' certificates by that clock; valid from the day of issue, they would be "not valid yet"
# and every laptop refused (keys/README.md, "Validity")
NOT_BEFORE = dt.datetime(1970, 1, 1, tzinfo=dt.timezone.utc)


def new_key() -> ec.EllipticCurvePrivateKey:
    return ec.generate_private_key(ec.SECP256R1())


def write_private(path: Path, key: ec.EllipticCurvePrivateKey) -> None:
    """The key as PKCS#8 PEM, created 0600 (refused if the file exists)."""
    data = key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(data)


def write_public(path: Path, data: bytes) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    with os.fdopen(fd, "wb") as f:
        f.write(data)


def pem(cert: x509.Certificate) -> bytes:
    return cert.public_bytes(serialization.Encoding.PEM)


def _name(cn: str, robot: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, f"hexwire {robot}"),
                      x509.NameAttribute(NameOID.COMMON_NAME, cn)])


def make_ca(robot: str, key: ec.EllipticCurvePrivateKey, now: dt.datetime | None = None) -> x509.Certificate:
    now = now or dt.datetime.now(dt.timezone.utc)
    name = _name(f"hexwire {robot} CA", robot)
    pub = key.public_key()
    return (x509.CertificateBuilder().subject_name(name).issuer_name(name).public_key(pub)
            .serial_number(x509.random_serial_number())
            .not_valid_before(NOT_BEFORE).not_valid_after(now + dt.timedelta(days=CA_DAYS))
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                                         content_commitment=False, key_encipherment=False, data_encipherment=False,
                                         key_agreement=False, encipher_only=False, decipher_only=False), critical=True)
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(pub), critical=False)
            .sign(key, hashes.SHA256()))


def _san(host: str) -> x509.GeneralName:
    try:
        return x509.IPAddress(ipaddress.ip_address(host))
    except ValueError:
        return x509.DNSName(host)


def make_leaf(robot: str, cn: str, key: ec.EllipticCurvePrivateKey, ca_cert: x509.Certificate,
              ca_key: ec.EllipticCurvePrivateKey, hosts: list[str] = (), not_before: dt.datetime | None = None,
              not_after: dt.datetime | None = None) -> x509.Certificate:
    """A certificate for `cn`, signed by the CA, good as a TLS server (with `hosts` as SANs) and
    as a TLS client, valid from NOT_BEFORE; the validity may be given (the tests make expired ones)."""
    now = dt.datetime.now(dt.timezone.utc)
    not_before = not_before or NOT_BEFORE
    not_after = not_after or now + dt.timedelta(days=LEAF_DAYS)
    pub = key.public_key()
    b = (x509.CertificateBuilder().subject_name(_name(cn, robot)).issuer_name(ca_cert.subject).public_key(pub)
         .serial_number(x509.random_serial_number()).not_valid_before(not_before).not_valid_after(not_after)
         .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
         .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=False, crl_sign=False,
                                      content_commitment=False, key_encipherment=False, data_encipherment=False,
                                      key_agreement=False, encipher_only=False, decipher_only=False), critical=True)
         .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]),
                        critical=False)
         .add_extension(x509.SubjectKeyIdentifier.from_public_key(pub), critical=False)
         .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False))
    # rustls (webpki) wants a SAN in every end-entity certificate; a client's is its own name
    sans = [_san(h) for h in hosts] or [x509.DNSName(cn)]
    b = b.add_extension(x509.SubjectAlternativeName(sans), critical=False)
    return b.sign(ca_key, hashes.SHA256())


def load_private(path: Path) -> ec.EllipticCurvePrivateKey:
    return serialization.load_pem_private_key(Path(path).read_bytes(), password=None)


def load_cert(path: Path) -> x509.Certificate:
    return x509.load_pem_x509_certificate(Path(path).read_bytes())
