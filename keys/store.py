"""A deployment folder DIR of `hexwire keys`: the robot's certificate authority, its certificate,
one certificate per laptop or process, the zenoh configs, and DIR/keys.json, the record of what was
issued and revoked (name, role, common name, serial, not-after, revoked).

    ca.pem, ca.key                 the CA (ca.key stays in DIR: it signs new certificates)
    <robot>.pem, <robot>.key       the robot's certificate (common name: the robot id)
    robot.json5                    the edge's zenoh config (router, TLS + client certificates, access control)
    <name>.pem, <name>.key         one per `issue` (common name: the name)
    <name>.json5                   its zenoh config (client, TLS to the edge)
    keys.json                      the record

Key files are created 0600 and never printed."""

from __future__ import annotations

import datetime as dt
import ipaddress
import json
import os
import re
from pathlib import Path

from hexwire import schemas
from hexwire.roles import ROLES
from hexwire.tlsconfig import STATE_FILE

from . import pki, zconfigs

NAME = re.compile(r"^[a-z0-9][a-z0-9-]{0,62}$")
RESERVED = {"ca", "robot", "keys"}
DEFAULT_LISTEN = "tls/0.0.0.0:7447"


def zid_of(serial: int) -> str:
    """A certificate's first zenoh id, from its serial: the serial's low 124 bits, shifted one hex
    digit up (the last digit numbers the ZID_SLOTS ids of the certificate): lowercase hex, no
    leading zeros, 128 bits at most, as zenoh takes an id."""
    return f"{max(serial & (2 ** 124 - 1), 1) << 4:x}"


class KeysError(ValueError):
    """Bad input to `hexwire keys`: the message says what and where."""


def _endpoint(ep: str, what: str) -> tuple[str, int]:
    m = re.fullmatch(r"tls/(\[[0-9a-fA-F:.]+\]|[^:/\[\]]+):(\d{1,5})", ep)
    if not m or not 0 < int(m.group(2)) < 65536:
        raise KeysError(f"{what} {ep!r}: not a TLS endpoint tls/HOST:PORT")
    return m.group(1).strip("[]"), int(m.group(2))


def _unspecified(host: str) -> bool:
    try:
        return ipaddress.ip_address(host).is_unspecified
    except ValueError:
        return False


class Deployment:
    def __init__(self, folder: str | Path):
        self.dir = Path(folder)
        self.state_path = self.dir / STATE_FILE

    # ---- the record ---------------------------------------------------------------------------
    def load(self) -> dict:
        if not self.state_path.is_file():
            raise KeysError(f"{self.state_path}: no such file (make the deployment with `hexwire keys init {self.dir} "
                            "--robot R` first)")
        try:
            return json.loads(self.state_path.read_text())
        except (OSError, ValueError) as exc:
            raise KeysError(f"{self.state_path}: unreadable ({exc})") from None

    def _save(self, state: dict) -> None:
        tmp = self.state_path.with_suffix(".tmp")
        tmp.write_text(json.dumps(state, indent=2) + "\n")
        os.replace(tmp, self.state_path)

    def _write_robot_config(self, state: dict) -> None:
        members: dict[str, list[tuple[str, str]]] = {}
        for c in state["certificates"]:
            if not c["revoked"] and c["role"] in ROLES:
                members.setdefault(c["role"], []).append((c["cn"], c.get("zid") or zid_of(int(c["serial"]))))
        conf = zconfigs.robot_config(state["robot"], state["listen"], members)
        text = zconfigs.render(conf, f"Zenoh config of the edge of robot {state['robot']} (hexwire keys; do not edit, "
                               "re-made by issue and revoke).\nhexwire edge --zenoh-config robot.json5: a router "
                               "on TLS with client certificates required,\naccess control deny by default, one "
                               "subject per issued certificate and its zenoh ids,\neach role's commands marked with "
                               "its priority (hexwire/roles.py).\nFile names are relative to "
                               "this file's folder (hexwire resolves them).")
        tmp = self.dir / "robot.json5.tmp"
        tmp.write_text(text)
        os.replace(tmp, self.dir / "robot.json5")

    # ---- the commands -------------------------------------------------------------------------
    def init(self, robot: str, listen: str = DEFAULT_LISTEN, hosts: list[str] | None = None) -> list[Path]:
        try:
            schemas.key("mode", robot)
        except ValueError as exc:
            raise KeysError(str(exc)) from None
        host, port = _endpoint(listen, "--listen")
        if hosts is None:
            hosts = ([] if _unspecified(host) else [host]) + ["localhost", "127.0.0.1", robot, f"{robot}.local"]
        hosts = list(dict.fromkeys(hosts))
        if self.state_path.exists() or (self.dir / "ca.key").exists():
            raise KeysError(f"{self.dir}: already holds a deployment (keys.json or ca.key); use another folder")
        if not self.dir.exists():
            self.dir.parent.mkdir(parents=True, exist_ok=True)
            self.dir.mkdir(mode=0o700)  # a folder of yours given as DIR keeps its mode
        ca_key = pki.new_key()
        ca = pki.make_ca(robot, ca_key)
        pki.write_private(self.dir / "ca.key", ca_key)
        pki.write_public(self.dir / "ca.pem", pki.pem(ca))
        key = pki.new_key()
        cert = pki.make_leaf(robot, robot, key, ca, ca_key, hosts)
        pki.write_private(self.dir / f"{robot}.key", key)
        pki.write_public(self.dir / f"{robot}.pem", pki.pem(cert))
        connect_host = next((h for h in hosts if not _unspecified(h)), "127.0.0.1")
        if ":" in connect_host:
            connect_host = f"[{connect_host}]"
        state = {"robot": robot, "listen": listen, "hosts": hosts, "connect": f"tls/{connect_host}:{port}",
                 "certificates": [self._entry(robot, "robot", cert)]}
        self._save(state)
        self._write_robot_config(state)
        return [self.dir / n for n in ("ca.pem", "ca.key", f"{robot}.pem", f"{robot}.key", "robot.json5", STATE_FILE)]

    @staticmethod
    def _entry(name: str, role: str, cert) -> dict:
        return {"name": name, "role": role, "cn": name, "serial": str(cert.serial_number),
                **({} if role == "robot" else {"zid": zid_of(cert.serial_number)}),
                "not_after": cert.not_valid_after_utc.strftime("%Y-%m-%dT%H:%M:%SZ"), "revoked": False}

    def issue(self, name: str, role: str, connect: str | None = None, not_before: dt.datetime | None = None,
              not_after: dt.datetime | None = None) -> list[Path]:
        """A certificate for `name` in `role` and its client config; not_before/not_after are for
        tests (an expired certificate)."""
        state = self.load()
        if role not in ROLES:
            raise KeysError(f"--role {role!r}: the roles are {', '.join(ROLES)}")
        if not NAME.match(name) or name in RESERVED or name == state["robot"]:
            raise KeysError(f"NAME {name!r}: lowercase letters, digits and '-', at most 63, not "
                            f"{', '.join(sorted(RESERVED | {state['robot']}))}")
        for c in state["certificates"]:
            if c["name"] == name:
                why = "was revoked; a revoked name is not issued again, choose another" if c["revoked"] else "is issued already"
                raise KeysError(f"NAME {name!r} {why} ({self.state_path})")
        connect = connect or state["connect"]
        _endpoint(connect, "--connect")
        ca = pki.load_cert(self.dir / "ca.pem")
        ca_key = pki.load_private(self.dir / "ca.key")
        key = pki.new_key()
        cert = pki.make_leaf(state["robot"], name, key, ca, ca_key, not_before=not_before, not_after=not_after)
        zid = zid_of(cert.serial_number)
        if any(zid == c.get("zid") for c in state["certificates"]):  # 124 random bits: never in practice
            raise KeysError(f"NAME {name!r}: its zenoh id {zid} is another certificate's; issue it again")
        pki.write_private(self.dir / f"{name}.key", key)
        pki.write_public(self.dir / f"{name}.pem", pki.pem(cert))
        text = zconfigs.render(zconfigs.client_config(name, connect, role, zid),
                               f"Zenoh config of '{name}' ({role}) for robot {state['robot']} (hexwire keys).\n"
                               f"hexwire <command> --zenoh-config {name}.json5: a client on TLS to the edge, "
                               f"with its own certificate\nand its own zenoh id (the edge's access control "
                               f"takes the certificate only with its ids).\nKeep ca.pem, {name}.pem and {name}.key beside it.")
        (self.dir / f"{name}.json5").write_text(text)
        state["certificates"].append(self._entry(name, role, cert))
        self._save(state)
        self._write_robot_config(state)
        return [self.dir / n for n in (f"{name}.pem", f"{name}.key", f"{name}.json5")]

    def revoke(self, name: str) -> dict:
        state = self.load()
        for c in state["certificates"]:
            if c["name"] == name:
                if c["role"] == "robot":
                    raise KeysError(f"NAME {name!r} is the robot's own certificate; make a new deployment instead")
                if c["revoked"]:
                    raise KeysError(f"NAME {name!r} is revoked already")
                c["revoked"] = True
                self._save(state)
                self._write_robot_config(state)
                return c
        raise KeysError(f"NAME {name!r}: no such certificate in {self.state_path}")

    def certificates(self) -> list[dict]:
        return list(self.load()["certificates"])
