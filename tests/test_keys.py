"""`hexwire keys` (hexwire.keys): the files it writes, their modes, the access control it builds
from hexwire/roles.py, and `list`."""

import json
import re
import subprocess
import sys

import zenoh
from cryptography import x509

from hexwire.keys import zconfigs
from hexwire.keys.store import Deployment, zid_of
from hexwire.roles import (PRIORITIES, PRIORITY_ROLE, ROLE_PRIORITY, ZID_SLOTS, allowed_sources, refusal,
                           role_of_priority, zid_slots)

HEXWIRE = [sys.executable, "-m", "hexwire.cli"]


def _json5(text: str) -> str:
    """What `hexwire keys` writes: JSON under // comment lines."""
    return "".join(line for line in text.splitlines(True) if not line.startswith("//"))


def test_init_and_issue_write_keys_0600_and_certificates_zenoh_takes(tmp_path):
    d = Deployment(tmp_path / "k")
    d.init("hex1", "tls/0.0.0.0:7447", None)
    d.issue("lap", "operator")
    assert (tmp_path / "k").stat().st_mode & 0o777 == 0o700
    for name in ("ca.key", "hex1.key", "lap.key"):
        assert (d.dir / name).stat().st_mode & 0o777 == 0o600
    ca = x509.load_pem_x509_certificate((d.dir / "ca.pem").read_bytes())
    assert ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    robot = x509.load_pem_x509_certificate((d.dir / "hex1.pem").read_bytes())
    sans = robot.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert set(sans.get_values_for_type(x509.DNSName)) == {"localhost", "hex1", "hex1.local"}
    assert [str(a) for a in sans.get_values_for_type(x509.IPAddress)] == ["127.0.0.1"]
    robot.verify_directly_issued_by(ca)
    state = json.loads((d.dir / "keys.json").read_text())
    assert state["connect"] == "tls/localhost:7447" and [c["name"] for c in state["certificates"]] == ["hex1", "lap"]


def test_the_access_control_gives_each_role_its_rules_and_denies_the_rest():
    acl = zconfigs.access_control("hex1", {"operator": [("a", "a0"), ("b", "b0")], "observer": [("c", "c0")]})
    assert acl["enabled"] and acl["default_permission"] == "deny"
    # one subject per certificate: its common name AND its ids (ZID_SLOTS from its first)
    assert acl["subjects"] == [{"id": f"cert-{cn}", "cert_common_names": [cn], "zids": zid_slots(f"{cn}0")}
                               for cn in ("a", "b", "c")]
    assert zid_slots("a0")[:2] == ["a0", "a1"] and len(zid_slots("a0")) == ZID_SLOTS
    assert [p["subjects"] for p in acl["policies"]] == [["cert-a", "cert-b"], ["cert-c"]]
    rules = {r["id"]: r for r in acl["rules"]}
    observer = [rules[i] for p in acl["policies"] if p["subjects"] == ["cert-c"] for i in p["rules"]]
    # an observer sees hex/<r>/**, and may put the commands only to have the edge refuse them
    assert {(r["flows"][0], m) for r in observer for m in r["messages"]} == {
        ("ingress", "declare_subscriber"), ("ingress", "declare_liveliness_subscriber"),
        ("ingress", "liveliness_query"), ("egress", "put"), ("egress", "delete"), ("egress", "liveliness_token"),
        ("ingress", "put"), ("egress", "declare_subscriber")}
    assert {k for r in observer if r["flows"] == ["ingress"] and "put" in r["messages"] for k in r["key_exprs"]} == {
        "hex/hex1/cmd/*", "hex/hex1/mode/set"}
    ingress_puts = {k for r in acl["rules"] if r["id"].startswith("operator") and r["flows"] == ["ingress"]
                    and "put" in r["messages"] for k in r["key_exprs"]}
    assert ingress_puts == {"hex/hex1/cmd/*", "hex/hex1/mode/set", "hex/hex1/params/brain"}


def test_the_router_marks_each_roles_commands_with_its_priority(tmp_path):
    d = Deployment(tmp_path / "k")
    d.init("hex1", "tls/127.0.0.1:7447")
    d.issue("op", "operator")
    d.issue("obs", "observer")
    state = json.loads((d.dir / "keys.json").read_text())
    zids = {c["name"]: c["zid"] for c in state["certificates"] if c["role"] != "robot"}
    for c in state["certificates"][1:]:
        assert c["zid"] == zid_of(int(c["serial"])) and re.fullmatch(r"[1-9a-f][0-9a-f]{0,31}", c["zid"])
        assert c["zid"].endswith("0")  # the last hex digit numbers the certificate's ids
    assert zids["op"] != zids["obs"]
    client = json.loads(_json5((d.dir / "op.json5").read_text()))
    assert client["id"] == zids["op"]
    robot = json.loads(_json5((d.dir / "robot.json5").read_text()))
    marks = {m["id"]: m for m in robot["qos"]["network"]}
    assert marks["operator-mark"] == {"id": "operator-mark", "zids": zid_slots(zids["op"]),
                                      "messages": ["put", "delete", "query"], "flows": ["ingress"],
                                      "key_exprs": ["hex/hex1/cmd/*", "hex/hex1/mode/set"],
                                      "overwrite": {"priority": "interactive_high"}}
    assert marks["observer-mark"]["overwrite"] == {"priority": ROLE_PRIORITY["observer"]} == {"priority": "background"}
    # each role's own priority, none zenoh's default, which every hexwire publisher uses
    assert len(set(ROLE_PRIORITY.values())) == len(ROLE_PRIORITY) and "data" not in ROLE_PRIORITY.values()
    assert {PRIORITY_ROLE[p] for p in ROLE_PRIORITY.values()} == set(ROLE_PRIORITY)


def test_the_edge_refuses_by_role_then_by_source():
    assert refusal("cmd_walk", "observer", "console") == "role"
    assert refusal("mode_set", None, "console") == "role"
    assert refusal("mode_set", "brain", "brain") == "role"
    assert refusal("cmd_walk", "operator", "brain") == "source_role"
    assert refusal("cmd_walk", "brain", "console") == "source_role"
    assert refusal("cmd_walk", "brain", "brain") is None and refusal("cmd_stop", "operator", "cli") is None
    assert refusal("cmd_obstacle_gait", "observer", "console") == "role"
    assert refusal("cmd_obstacle_gait", "brain", "console") == "source_role"
    assert refusal("cmd_obstacle_gait", "brain", "brain") is None
    assert refusal("cmd_obstacle_gait", "operator", "console") is None


def test_sources_follow_the_roles_allowed_on_each_key():
    assert allowed_sources("cmd_walk") == {"brain", "console", "button", "cli"}
    assert allowed_sources("mode_set") == {"console", "button", "cli"}
    assert allowed_sources("cmd_neutral") == {"console", "button", "cli"}
    assert allowed_sources("cmd_obstacle_gait") == allowed_sources("cmd_walk")


def test_list_prints_no_key_and_json_is_one_document(tmp_path):
    d = Deployment(tmp_path / "k")
    d.init("hex1", "tls/127.0.0.1:7447")
    d.issue("obs", "observer")
    d.revoke("obs")
    r = subprocess.run(HEXWIRE + ["keys", "list", str(d.dir), "--json"], capture_output=True, text=True, check=True)
    doc = json.loads(r.stdout)
    assert doc["certificates"][1] | {"serial": "", "not_after": "", "zid": ""} == {
        "name": "obs", "role": "observer", "cn": "obs", "serial": "", "zid": "", "not_after": "", "revoked": True}
    table = subprocess.run(HEXWIRE + ["keys", "list", str(d.dir)], capture_output=True, text=True, check=True).stdout
    assert "obs" in table and "yes" in table and "KEY" not in table


def test_the_priority_numbers_are_zenohs():
    assert {p: int(getattr(zenoh.Priority, p.upper())) for p in PRIORITIES} == PRIORITIES
    assert role_of_priority(zenoh.Priority.INTERACTIVE_HIGH) == "operator"
    assert role_of_priority(zenoh.Priority.DEFAULT) is None  # what every hexwire publisher uses


def _rules(acl: dict, role: str) -> set[tuple[str, str, str]]:
    """(flow, message, key expression) of every rule of a role's policy."""
    rules = {r["id"]: r for r in acl["rules"]}
    return {(rules[i]["flows"][0], m, k) for p in acl["policies"] if p["id"] == f"{role}-policy" for i in p["rules"]
            for m in rules[i]["messages"] for k in rules[i]["key_exprs"]}


def test_the_recorder_role_records_serves_its_files_and_moves_nothing(tmp_path):
    members = {role: [(role[:3], f"{k + 1}0")] for k, role in enumerate(("operator", "observer", "brain", "sim",
                                                                           "recorder"))}
    acl = zconfigs.access_control("hex1", members)
    rec = _rules(acl, "recorder")
    assert ("ingress", "declare_subscriber", "hex/hex1/**") in rec and ("egress", "put", "hex/hex1/**") in rec
    assert ("ingress", "liveliness_token", "hex/hex1/alive/recorder/*") in rec
    assert ("ingress", "query", "hex/hex1/params/brain") in rec  # the gains, for its metadata
    assert {("ingress", "declare_queryable", "hex/hex1/recordings/**"), ("ingress", "reply", "hex/hex1/recordings/**"),
            ("egress", "query", "hex/hex1/recordings/**")} <= rec
    # it puts the edge's inputs only to have them refused and counted by its role, like an observer
    assert {k for f, m, k in rec if f == "ingress" and m == "put"} == {"hex/hex1/cmd/*", "hex/hex1/mode/set"}
    assert refusal("cmd_walk", "recorder", "console") == "role" and refusal("cmd_stop", "recorder", "cli") == "role"
    assert role_of_priority(getattr(zenoh.Priority, ROLE_PRIORITY["recorder"].upper())) == "recorder"
    # only an operator may ask for the recordings; nobody but the recorder serves them
    askers = {role for role in members if ("ingress", "query", "hex/hex1/recordings/**") in _rules(acl, role)}
    servers = {role for role in members if ("ingress", "declare_queryable", "hex/hex1/recordings/**") in _rules(acl, role)}
    assert askers == {"operator"} and servers == {"recorder"}
    # `hexwire keys issue --role recorder` writes it into robot.json5 with its own priority mark
    d = Deployment(tmp_path / "k")
    d.init("hex1", "tls/127.0.0.1:7447")
    r = subprocess.run(HEXWIRE + ["keys", "issue", str(d.dir), "pi-rec", "--role", "recorder", "--connect",
                                  "tls/localhost:7447"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    robot = json.loads(_json5((d.dir / "robot.json5").read_text()))
    assert [p["subjects"] for p in robot["access_control"]["policies"] if p["id"] == "recorder-policy"] == [["cert-pi-rec"]]
    marks = {m["id"]: m for m in robot["qos"]["network"]}
    assert marks["recorder-mark"]["overwrite"] == {"priority": "data_high"}
    client = json.loads(_json5((d.dir / "pi-rec.json5").read_text()))
    assert client["connect"]["endpoints"] == ["tls/localhost:7447"]
