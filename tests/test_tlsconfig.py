"""The TLS files of a --zenoh-config, checked before any session opens (hexwire/tlsconfig.py): each
bad file is refused at start naming the file and the reason, `hexwire <command>: <file>: <reason>`,
exit code 2, never a traceback. The certificates come from `hexwire keys` (hexwire.keys)."""

import datetime as dt
import logging
import subprocess
import sys

import pytest

from hexwire.keys.store import Deployment
from hexwire.tlsconfig import TlsFileError, check_files, prepare
from hexwire.zsession import ZenohSessionError, open_session

HEXWIRE = [sys.executable, "-m", "hexwire.cli"]
NOW = dt.datetime.now(dt.timezone.utc)


@pytest.fixture()
def d(tmp_path):
    dep = Deployment(tmp_path / "keys")
    dep.init("hex1", "tls/127.0.0.1:7447")
    dep.issue("op", "operator")
    return dep.dir


def refused(config, match):
    with pytest.raises(TlsFileError, match=match) as info:
        prepare(config)
    return info.value


def test_good_configs_resolve_their_files_against_their_folder(d):
    robot = prepare(d / "robot.json5")
    assert robot.mode == "router" and robot.access_control and robot.common_names == ["hex1"]
    assert robot.subjects == {"op": "operator"}
    op = prepare(d / "op.json5")
    assert op.mode == "client" and not op.access_control and op.common_names == ["op"]
    assert '"' + str(d / "op.key") + '"' in op.config.get_json("transport/link/tls/connect_private_key")


def test_a_missing_file(d):
    (d / "op.pem").unlink()
    e = refused(d / "op.json5", "no such file")
    assert e.path == str(d / "op.pem")


def test_an_unreadable_file(d):
    (d / "op.key").unlink()
    (d / "op.key").mkdir()  # root reads any file whatever its mode; a directory in its place it cannot
    refused(d / "op.json5", "not a regular file")


def test_a_malformed_pem(d):
    (d / "op.pem").write_text("-----BEGIN CERTIFICATE-----\nnot base64 at all\n-----END CERTIFICATE-----\n")
    refused(d / "op.json5", "not a PEM certificate")
    (d / "ca.pem").write_bytes(b"")
    refused(d / "op.json5", f"{d / 'ca.pem'}: not a PEM certificate")


def test_an_expired_certificate_is_refused_and_a_not_yet_valid_one_only_warned_of(d, caplog):
    Deployment(d).issue("old", "observer", not_before=NOW - dt.timedelta(days=30), not_after=NOW - dt.timedelta(days=1))
    e = refused(d / "old.json5", "certificate expired on")
    assert e.path == str(d / "old.pem")
    # a clock behind the not-before (a Pi without RTC reads 1970 until NTP answers) is no reason to exit
    Deployment(d).issue("soon", "observer", not_before=NOW + dt.timedelta(days=1), not_after=NOW + dt.timedelta(days=30))
    with caplog.at_level(logging.WARNING, logger="hexwire.tls"):
        assert prepare(d / "soon.json5").common_names == ["soon"]
        prepare(d / "soon.json5")
    warned = [r.getMessage() for r in caplog.records if r.name == "hexwire.tls"]
    assert len(warned) == 1, warned  # once per file, though hexwire/cli.py and the command both check it
    assert warned[0].startswith(f"{d / 'soon.pem'}: certificate not valid before ") and "going on" in warned[0]


def test_the_certificates_of_hexwire_keys_are_valid_from_1970(d, caplog):
    """So that the edge's clock at 1970 judges none of them not valid yet (keys/README.md, "Validity")."""
    files = {"root_ca_certificate": d / "ca.pem", "connect_certificate": d / "op.pem", "connect_private_key": d / "op.key"}
    boot = dt.datetime(1970, 1, 1, 0, 0, 30, tzinfo=dt.timezone.utc)
    with caplog.at_level(logging.WARNING, logger="hexwire.tls"):
        assert check_files(files, d, now=boot) == ["op"]
        assert check_files({"listen_certificate": d / "hex1.pem", "listen_private_key": d / "hex1.key"}, d,
                           now=boot) == ["hex1"]
    assert not [r for r in caplog.records if r.name == "hexwire.tls"]


def test_a_key_of_another_certificate(d):
    Deployment(d).issue("other", "observer")
    (d / "op.key").unlink()
    (d / "op.key").write_bytes((d / "other.key").read_bytes())
    refused(d / "op.json5", "not the private key of")


def test_another_robots_ca_and_a_revoked_certificate(d, tmp_path):
    other = Deployment(tmp_path / "hex2")
    other.init("hex2")
    (d / "ca.pem").write_bytes((other.dir / "ca.pem").read_bytes())
    refused(d / "op.json5", "not signed by the CA in .*another robot")


def test_the_command_line_says_file_and_reason_with_exit_code_2(d):
    Deployment(d).revoke("op")
    for argv in (["stop"], ["button"], ["brain"], ["edge", "--bus", "sim"], ["record", "--out", str(d / "rec")]):
        r = subprocess.run(HEXWIRE + argv + ["--zenoh-config", str(d / "op.json5")], capture_output=True, text=True,
                           timeout=30)
        assert r.returncode == 2, (argv, r.stderr)
        assert r.stderr.strip() == f"hexwire {argv[0]}: {d / 'op.pem'}: certificate of 'op' revoked (hexwire keys " \
                                   f"revoke; {d / 'keys.json'})", r.stderr


def test_keys_refuses_bad_input(d, tmp_path):
    r = subprocess.run(HEXWIRE + ["keys", "init", str(d), "--robot", "hex1"], capture_output=True, text=True)
    assert r.returncode == 2 and "already holds a deployment" in r.stderr
    r = subprocess.run(HEXWIRE + ["keys", "init", str(tmp_path / "x"), "--robot", "hex1", "--listen", "tcp/0.0.0.0:1"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "not a TLS endpoint" in r.stderr
    r = subprocess.run(HEXWIRE + ["keys", "issue", str(d), "op", "--role", "observer"], capture_output=True, text=True)
    assert r.returncode == 2 and "issued already" in r.stderr
    r = subprocess.run(HEXWIRE + ["keys", "issue", str(d), "Bad_Name", "--role", "observer"], capture_output=True, text=True)
    assert r.returncode == 2 and "NAME 'Bad_Name'" in r.stderr


def test_open_session_refuses_a_bad_file_before_zenoh_sees_it(d):
    (d / "op.key").unlink()
    with pytest.raises(ZenohSessionError, match=f"^{d / 'op.key'}: no such file$"):
        open_session(str(d / "op.json5"))
