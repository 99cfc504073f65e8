"""`hexwire keys` (hexwire.keys): the files it writes, their modes, the access control it builds
from hexwire/roles.py, and `list`."""

import json
import subprocess
import sys

from cryptography import x509

from hexwire.keys import zconfigs
from hexwire.keys.store import Deployment
from hexwire.roles import allowed_sources

HEXWIRE = [sys.executable, "-m", "hexwire.cli"]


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
    acl = zconfigs.access_control("hex1", {"operator": ["a", "b"], "observer": ["c"]})
    assert acl["enabled"] and acl["default_permission"] == "deny"
    assert acl["subjects"] == [{"id": "operators", "cert_common_names": ["a", "b"]},
                               {"id": "observers", "cert_common_names": ["c"]}]
    rules = {r["id"]: r for r in acl["rules"]}
    observer = [rules[i] for p in acl["policies"] if p["subjects"] == ["observers"] for i in p["rules"]]
    assert {(r["flows"][0], m) for r in observer for m in r["messages"]} == {
        ("ingress", "declare_subscriber"), ("ingress", "declare_liveliness_subscriber"),
        ("ingress", "liveliness_query"), ("egress", "put"), ("egress", "delete"), ("egress", "liveliness_token")}
    assert all(r["key_exprs"] == ["hex/hex1/**"] for r in observer)
    ingress_puts = {k for r in acl["rules"] if r["id"].startswith("operator") and r["flows"] == ["ingress"]
                    and "put" in r["messages"] for k in r["key_exprs"]}
    assert ingress_puts == {"hex/hex1/cmd/*", "hex/hex1/mode/set", "hex/hex1/params/brain"}


def test_sources_follow_the_roles_allowed_on_each_key():
    assert allowed_sources("cmd_walk") == {"brain", "console", "button", "cli"}
    assert allowed_sources("mode_set") == {"console", "button", "cli"}
    assert allowed_sources("cmd_neutral") == {"console", "button", "cli"}


def test_list_prints_no_key_and_json_is_one_document(tmp_path):
    d = Deployment(tmp_path / "k")
    d.init("hex1", "tls/127.0.0.1:7447")
    d.issue("obs", "observer")
    d.revoke("obs")
    r = subprocess.run(HEXWIRE + ["keys", "list", str(d.dir), "--json"], capture_output=True, text=True, check=True)
    doc = json.loads(r.stdout)
    assert doc["certificates"][1] | {"serial": "", "not_after": ""} == {
        "name": "obs", "role": "observer", "cn": "obs", "serial": "", "not_after": "", "revoked": True}
    table = subprocess.run(HEXWIRE + ["keys", "list", str(d.dir)], capture_output=True, text=True, check=True).stdout
    assert "obs" in table and "yes" in table and "KEY" not in table
