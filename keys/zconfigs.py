"""The zenoh configs `hexwire keys` writes: the edge's (a router: TLS listener, client certificates
required, access control deny by default, one subject per issued certificate common name) and a
client's (TLS to the edge with its own certificate). Pure: dicts in, JSON5 text out.

File names inside a config are relative to the config's own folder; hexwire resolves them so
(hexwire/tlsconfig.py) before zenoh reads them."""

from __future__ import annotations

import json

from hexwire.roles import COMMAND_KEYS, RIGHTS, ROLE_PRIORITY, ROLES, zid_slots

# The link's liveness and reconnection, the same on both ends (keys/README.md, "Link timing"): a
# link silent for LEASE_MS is closed (keep-alives every LEASE_MS / KEEP_ALIVE when nothing else is
# sent); a client then tries again at once and every RETRY_MS after (250 ms, doubling to 1 s), each
# attempt (TCP, TLS, zenoh's handshake) given OPEN_TIMEOUT_MS; a one-shot command waits
# CONNECT_TIMEOUT_MS for the robot at its start (the brain, the console and the recorder, as long
# as it takes: hexwire/zsession.py).
LEASE_MS = 5000
KEEP_ALIVE = 4
OPEN_TIMEOUT_MS = 4000
RETRY_MS = {"period_init_ms": 250, "period_max_ms": 1000, "period_increase_factor": 2}
CONNECT_TIMEOUT_MS = 10000
SIM_CONNECT_TIMEOUT_MS = 30000  # the simulator starts before the edge, which needs its SPI bus first


def transport(tls: dict) -> dict:
    """The transport section of both ends: TLS only, with the link timing above."""
    return {"unicast": {"open_timeout": OPEN_TIMEOUT_MS},
            "link": {"tx": {"lease": LEASE_MS, "keep_alive": KEEP_ALIVE}, "protocols": ["tls"], "tls": tls}}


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
        "transport": transport({
            "root_ca_certificate": "ca.pem",
            "listen_certificate": f"{robot}.pem",
            "listen_private_key": f"{robot}.key",
            "enable_mtls": True,
            "verify_name_on_connect": True,
            "close_link_on_expiration": True,
        }),
        "access_control": access_control(robot, members),
        "qos": {"network": role_marks(robot, members)},
    }


def client_config(name: str, connect: str, role: str = "operator", zid: str | None = None) -> dict:
    """`zid`: the certificate's first zenoh id (hexwire takes the next ones of it when that one is
    in use by another process with the same certificate: hexwire/zsession.py)."""
    wait = SIM_CONNECT_TIMEOUT_MS if role == "sim" else CONNECT_TIMEOUT_MS
    return {
        **({"id": zid} if zid else {}),
        "mode": "client",
        "connect": {"endpoints": [connect], "timeout_ms": wait, "exit_on_failure": True, "retry": dict(RETRY_MS)},
        "listen": {"endpoints": []},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
        "transport": transport({
            "root_ca_certificate": "ca.pem",
            "connect_certificate": f"{name}.pem",
            "connect_private_key": f"{name}.key",
            "enable_mtls": True,  # without it zenoh sends no client certificate
            "verify_name_on_connect": True,
            "close_link_on_expiration": True,
        }),
    }


def render(conf: dict, header: str) -> str:
    """JSON5 text (JSON is JSON5) under a comment header."""
    lines = "".join(f"// {line}\n" if line else "//\n" for line in header.splitlines())
    return lines + json.dumps(conf, indent=2) + "\n"
