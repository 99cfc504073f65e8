"""The TLS files a zenoh config names, checked before a session opens (with `cryptography` x509).

A config written by `hexwire keys` names its files relative to its own folder; `prepare` reads the
config, resolves those names against that folder (zenoh alone would take them from the working
directory) and checks each file: it exists and is a readable file, parses (a PEM certificate or
private key), the certificate has not expired, is signed by the config's root CA, matches its private key, and is not revoked in the keys.json that `hexwire keys`
keeps beside the config. The first failure is a TlsFileError naming the file and the reason; the
command line turns it into `hexwire <command>: <file>: <reason>`, exit code 2.

A certificate not valid yet by this machine's clock is only a warning (logged once per file): a Pi
without a real-time clock reads 1970 until NTP answers, and refusing then would leave the edge in a
restart loop. `hexwire keys` makes certificates valid from 1970 (keys/pki.py), so a clock that is
wrong that way changes nothing for them.

Zenoh has no certificate revocation list to rely on: a revoked certificate is refused here (by its
own holder's hexwire) and by the edge's access control, from which `hexwire keys revoke` takes its
common name out (the edge must be restarted with the new robot.json5)."""

from __future__ import annotations

import datetime as dt
import json
import logging
from dataclasses import dataclass, field
from pathlib import Path

import zenoh
from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import serialization

TLS = "transport/link/tls"
CERT_KEYS = ("root_ca_certificate", "listen_certificate", "listen_private_key", "connect_certificate",
             "connect_private_key")
STATE_FILE = "keys.json"
log = logging.getLogger("hexwire.tls")
_warned: set[str] = set()  # the files whose not-before was logged (hexwire/cli.py checks them, then the command)


class TlsFileError(ValueError):
    """A TLS file a zenoh config names is missing, unreadable, malformed, expired, of another CA
    or revoked."""

    def __init__(self, path: str | Path, reason: str):
        super().__init__(f"{path}: {reason}")
        self.path, self.reason = str(path), reason


@dataclass
class Prepared:
    """A zenoh config with its TLS files resolved and checked."""

    config: zenoh.Config
    mode: str = "peer"
    tls: bool = False
    access_control: bool = False
    common_names: list[str] = field(default_factory=list)  # of the config's own certificates
    subjects: dict[str, str] = field(default_factory=dict)   # access control: common name -> role
    zid: str | None = None  # the config's own zenoh id (`hexwire keys issue` binds it to the certificate)


def _read(path: Path) -> bytes:
    if not path.exists():
        raise TlsFileError(path, "no such file")
    if not path.is_file():
        raise TlsFileError(path, "not a regular file")
    try:
        return path.read_bytes()
    except PermissionError:
        raise TlsFileError(path, "not readable (permission denied)") from None
    except OSError as exc:
        raise TlsFileError(path, f"not readable ({exc.strerror or exc})") from None


def load_cert(path: Path) -> x509.Certificate:
    data = _read(path)
    try:
        return x509.load_pem_x509_certificate(data)
    except ValueError:
        raise TlsFileError(path, "not a PEM certificate") from None


def load_key(path: Path):
    data = _read(path)
    try:
        return serialization.load_pem_private_key(data, password=None)
    except (ValueError, TypeError):
        raise TlsFileError(path, "not an unencrypted PEM private key") from None


def common_name(cert: x509.Certificate) -> str:
    names = cert.subject.get_attributes_for_oid(x509.NameOID.COMMON_NAME)
    return str(names[0].value) if names else ""


def _check_dates(path: Path, cert: x509.Certificate, now: dt.datetime) -> None:
    if now > cert.not_valid_after_utc:
        raise TlsFileError(path, f"certificate expired on {cert.not_valid_after_utc:%Y-%m-%d %H:%M} UTC")
    if now < cert.not_valid_before_utc and str(path) not in _warned:
        _warned.add(str(path))
        log.warning("%s: certificate not valid before %s UTC, and this machine's clock reads %s UTC: going on (a Pi "
                    "without a real-time clock reads 1970 until NTP answers); until the clock is set, this "
                    "machine's TLS refuses the certificates of its peers that are not valid yet by it (`hexwire "
                    "keys` issues them valid from 1970)",
                    path, f"{cert.not_valid_before_utc:%Y-%m-%d %H:%M}", f"{now:%Y-%m-%d %H:%M}")


def _revoked_serials(folder: Path) -> dict[int, str]:
    """serial -> name of every certificate keys.json (beside the config) marks revoked"""
    state = folder / STATE_FILE
    if not state.is_file():
        return {}
    try:
        entries = json.loads(state.read_text()).get("certificates", [])
        return {int(e["serial"]): e["name"] for e in entries if e.get("revoked")}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        raise TlsFileError(state, "not a keys.json written by hexwire keys") from None


def check_files(files: dict[str, Path], folder: Path, now: dt.datetime | None = None) -> list[str]:
    """Check the TLS files of one config (option name -> resolved path); the common names of its
    own certificates."""
    now = now or dt.datetime.now(dt.timezone.utc)
    ca = None
    if "root_ca_certificate" in files:
        ca_path = files["root_ca_certificate"]
        ca = load_cert(ca_path)
        _check_dates(ca_path, ca, now)
        try:
            ca_ok = ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
        except x509.ExtensionNotFound:
            ca_ok = False
        if not ca_ok:
            raise TlsFileError(ca_path, "not a certificate authority (basicConstraints CA:true missing)")
    revoked = _revoked_serials(folder)
    names = []
    for side in ("listen", "connect"):
        cert_path, key_path = files.get(f"{side}_certificate"), files.get(f"{side}_private_key")
        if cert_path is None and key_path is None:
            continue
        if cert_path is None or key_path is None:
            missing = f"{side}_certificate" if cert_path is None else f"{side}_private_key"
            raise TlsFileError(key_path or cert_path, f"the config names no {missing} to go with it")
        cert = load_cert(cert_path)
        key = load_key(key_path)
        _check_dates(cert_path, cert, now)
        if ca is not None:
            try:
                cert.verify_directly_issued_by(ca)
            except (ValueError, TypeError, InvalidSignature):
                raise TlsFileError(cert_path, f"not signed by the CA in {files['root_ca_certificate']} "
                                   "(a certificate of another robot?)") from None
        if key.public_key().public_bytes(serialization.Encoding.DER, serialization.PublicFormat.SubjectPublicKeyInfo) \
                != cert.public_key().public_bytes(serialization.Encoding.DER, serialization.PublicFormat.SubjectPublicKeyInfo):
            raise TlsFileError(key_path, f"not the private key of {cert_path}")
        if cert.serial_number in revoked:
            raise TlsFileError(cert_path, f"certificate of '{revoked[cert.serial_number]}' revoked "
                               f"(hexwire keys revoke; {folder / STATE_FILE})")
        names.append(common_name(cert))
    return names


def _get(conf: zenoh.Config, key: str):
    try:
        return json.loads(conf.get_json(key))  # zenoh answers with JSON text
    except Exception:
        return None


def prepare(config_file: str | Path) -> Prepared:
    """The config at `config_file` with its TLS file names resolved against its folder and every
    file checked (TlsFileError); zenoh's own error for a config it cannot read (ValueError)."""
    path = Path(config_file)
    if not path.is_file():
        raise TlsFileError(path, "no such file" if not path.exists() else "not a regular file")
    try:
        conf = zenoh.Config.from_file(str(path))
    except Exception as exc:  # zenoh raises its own ZError for a bad file
        raise ValueError(f"zenoh config {path}: {exc}") from None
    tls = _get(conf, TLS) or {}
    folder = path.resolve().parent
    files = {}
    for name in CERT_KEYS:
        value = tls.get(name)
        if isinstance(value, str) and value:
            p = Path(value).expanduser()
            files[name] = p if p.is_absolute() else folder / p
    names = check_files(files, folder)
    for name, p in files.items():
        conf.insert_json5(f"{TLS}/{name}", json.dumps(str(p)))
    acl = _get(conf, "access_control") or {}
    cns = {str(sub.get("id", "")): sub.get("cert_common_names") or [] for sub in acl.get("subjects") or []}
    subjects = {}
    for policy in acl.get("policies") or []:  # `hexwire keys` names a role's policy "<role>-policy"
        role = str(policy.get("id", "")).removesuffix("-policy")
        for sid in policy.get("subjects") or []:
            for cn in cns.get(str(sid), []):
                subjects[cn] = role
    zid = _get(conf, "id")
    return Prepared(conf, str(_get(conf, "mode") or "peer"), bool(files), bool(acl.get("enabled")), names, subjects,
                    zid if isinstance(zid, str) and zid else None)
