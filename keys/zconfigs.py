"""The zenoh configs `hexwire keys` writes: the edge's (a router: TLS listener, client certificates
required, access control deny by default, one subject per issued certificate common name) and a
client's (TLS to the edge with its own certificate). Pure: dicts in, JSON5 text out.

File names inside a config are relative to the config's own folder; hexwire resolves them so
(hexwire/tlsconfig.py) before zenoh reads them."""

from __future__ import annotations

import json

from hexwire.roles import COMMAND_KEYS, RIGHTS, ROLE_PRIORITY, ROLES, zid_slots


def access_control(robot: str, members: dict[str, list[tuple[str, str]]]) -> dict:
    """The edge's access_control section: `members` maps a role to the (certificate common name,
    first zenoh id) of each certificate holding it (revoked ones left out). One subject per
    certificate, its common name AND its ids (zenoh combines a subject's properties with AND), so
    a certificate has its role's rights only from a client using one of its own ids. A role
    without members gets no policy (zenoh refuses an empty list), so nothing at all."""
    rules, subjects, policies = [], [], []
    for role in ROLES:
        certs = sorted(members.get(role, []))
        if not certs:
            continue
        ids = []
        for k, (flow, messages, keys) in enumerate(RIGHTS[role]):
            rid = f"{role}-{k}-{flow}"
            rules.append({"id": rid, "messages": list(messages), "flows": [flow], "permission": "allow",
                          "key_exprs": [f"hex/{robot}/{key}" for key in keys]})
            ids.append(rid)
        for cn, zid in certs:
            subjects.append({"id": f"cert-{cn}", "cert_common_names": [cn], "zids": zid_slots(zid)})
        policies.append({"id": f"{role}-policy", "rules": ids, "subjects": [f"cert-{cn}" for cn, _ in certs]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


def role_marks(robot: str, members: dict[str, list[tuple[str, str]]]) -> list[dict]:
    """The router's qos.network overwrites: every command (COMMAND_KEYS) coming in from a role's
    ids gets that role's priority (ROLE_PRIORITY) before the router delivers it, to the edge's own
    subscribers too; the edge reads the role from it (zenoh tells a subscriber nothing else of
    the sender)."""
    marks = []
    for role in ROLES:
        zids = [z for _, first in sorted(members.get(role, [])) for z in zid_slots(first)]
        if zids:
            marks.append({"id": f"{role}-mark", "zids": zids, "messages": ["put", "delete", "query"],
                          "flows": ["ingress"], "key_exprs": [f"hex/{robot}/{key}" for key in COMMAND_KEYS],
                          "overwrite": {"priority": ROLE_PRIORITY[role]}})
    return marks


def robot_config(robot: str, listen: str, members: dict[str, list[tuple[str, str]]]) -> dict:
    return {
        "mode": "router",
        "listen": {"endpoints": [listen]},
        "connect": {"endpoints": []},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
        "transport": {"link": {"protocols": ["tls"], "tls": {
            "root_ca_certificate": "ca.pem",
            "listen_certificate": f"{robot}.pem",
            "listen_private_key": f"{robot}.key",
            "enable_mtls": True,
            "verify_name_on_connect": True,
            "close_link_on_expiration": True,
        }}},
        "access_control": access_control(robot, members),
        "qos": {"network": role_marks(robot, members)},
    }


def client_config(name: str, connect: str, role: str = "operator", zid: str | None = None) -> dict:
    """`zid`: the certificate's first zenoh id (hexwire takes the next ones of it when that one is
    in use by another process with the same certificate: hexwire/zsession.py)."""
    # the simulator serves the SPI bus the edge needs at its start, so it starts first and waits
    # for the edge's router (up to 30 s); every other client fails at once when the edge is not there
    wait = {"timeout_ms": 30000} if role == "sim" else {}
    return {
        **({"id": zid} if zid else {}),
        "mode": "client",
        "connect": {"endpoints": [connect], **wait},
        "listen": {"endpoints": []},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
        "transport": {"link": {"protocols": ["tls"], "tls": {
            "root_ca_certificate": "ca.pem",
            "connect_certificate": f"{name}.pem",
            "connect_private_key": f"{name}.key",
            "enable_mtls": True,  # without it zenoh sends no client certificate
            "verify_name_on_connect": True,
            "close_link_on_expiration": True,
        }}},
    }


def render(conf: dict, header: str) -> str:
    """JSON5 text (JSON is JSON5) under a comment header."""
    lines = "".join(f"// {line}\n" if line else "//\n" for line in header.splitlines())
    return lines + json.dumps(conf, indent=2) + "\n"
