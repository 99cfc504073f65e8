"""The zenoh configs `hexwire keys` writes: the edge's (a router: TLS listener, client certificates
required, access control deny by default, one subject per issued certificate common name) and a
client's (TLS to the edge with its own certificate). Pure: dicts in, JSON5 text out.

File names inside a config are relative to the config's own folder; hexwire resolves them so
(hexwire/tlsconfig.py) before zenoh reads them."""

from __future__ import annotations

import json

from hexwire.roles import RIGHTS, ROLES


def access_control(robot: str, members: dict[str, list[str]]) -> dict:
    """The edge's access_control section: `members` maps a role to the certificate common names
    holding it (revoked ones left out). A role without members gets no subject (zenoh refuses an
    empty list), so nothing at all."""
    rules, subjects, policies = [], [], []
    for role in ROLES:
        names = sorted(members.get(role, []))
        if not names:
            continue
        ids = []
        for k, (flow, messages, keys) in enumerate(RIGHTS[role]):
            rid = f"{role}-{k}-{flow}"
            rules.append({"id": rid, "messages": list(messages), "flows": [flow], "permission": "allow",
                          "key_exprs": [f"hex/{robot}/{key}" for key in keys]})
            ids.append(rid)
        subjects.append({"id": f"{role}s", "cert_common_names": names})
        policies.append({"id": f"{role}-policy", "rules": ids, "subjects": [f"{role}s"]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


def robot_config(robot: str, listen: str, members: dict[str, list[str]]) -> dict:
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
    }


def client_config(name: str, connect: str, role: str = "operator") -> dict:
    # the simulator serves the SPI bus the edge needs at its start, so it starts first and waits
    # for the edge's router (up to 30 s); every other client fails at once when the edge is not there
    wait = {"timeout_ms": 30000} if role == "sim" else {}
    return {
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
