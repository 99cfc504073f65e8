"""A Pi that boots offline starts (issue 26): without a real-time clock it reads 1970 until NTP
answers. The edge runs here with its wall clock at 1970 (libfaketime), everything else with the
right time, on loopback TLS: it starts, and because `hexwire keys` issues certificates valid from
1970, its TLS takes the laptops' certificates, so an operator with the right clock reads and drives
through it. Certificates valid only from the day of issue (as before) are warned of, never a reason
to exit."""

import datetime as dt
import time

import pytest
import zenoh

from hexwire.keys import pki
from hexwire.keys.store import Deployment
from hexwire.tlsconfig import prepare
from hexwire.zsession import open_prepared

from secure_helpers import clock_at, start_robot, stop
from zenoh_helpers import free_port

BOOT = "1970-01-01 00:00:30"


def deployment(tmp_path, *names):
    d = Deployment(tmp_path / "keys")
    d.init("hex1", f"tls/127.0.0.1:{free_port()}")
    for name, role in names:
        d.issue(name, role)
    return d


def test_the_edge_starts_with_its_clock_at_1970_and_an_operator_reads_and_drives_through_it(tmp_path):
    d = deployment(tmp_path, ("op", "operator"), ("simulator", "sim"))
    spi = tmp_path / "spi"
    spi.mkdir()
    sim, edge, op = start_robot(d.dir, spi, edge_env=clock_at(BOOT), duration=60)
    try:
        op.wait_for("sensor/ranges", timeout=20)
        t0 = time.monotonic()
        op.put("cmd_stop", {"engaged": True, "source": "console"})
        assert op.wait_for("mode", lambda m: m["stopped"], since=t0, timeout=10)["stopped"]
        alive = [str(r.ok.key_expr) for r in op.session.liveliness().get("hex/hex1/alive/edge/*", timeout=2.0) if r.ok]
        assert alive == ["hex/hex1/alive/edge/tls"]
    finally:
        op.close()
        stop(sim, edge)
    log = edge.stderr.read()
    assert edge.returncode == 0 and "Traceback" not in log, log
    assert "1970-01-01 00:0" in log, log  # the edge's log lines carry the clock it ran with
    assert "not valid before" not in log, log  # no certificate of hexwire keys is judged not valid yet


def test_certificates_valid_only_from_their_day_of_issue_are_warned_of_and_the_edge_runs(tmp_path):
    """The robot's own certificate valid from today: the edge at 1970 warns and runs (the laptops,
    with the right time, take it); a laptop's certificate valid from today its TLS refuses, which
    is why `hexwire keys` issues them valid from 1970."""
    d = deployment(tmp_path, ("op", "operator"), ("simulator", "sim"))
    today = dt.datetime.now(dt.timezone.utc)
    d.issue("late", "operator", not_before=today)
    ca, ca_key = pki.load_cert(d.dir / "ca.pem"), pki.load_private(d.dir / "ca.key")
    (d.dir / "hex1.pem").unlink()
    pki.write_public(d.dir / "hex1.pem", pki.pem(pki.make_leaf("hex1", "hex1", pki.load_private(d.dir / "hex1.key"), ca,
                                                               ca_key, ["127.0.0.1"], not_before=today)))
    spi = tmp_path / "spi"
    spi.mkdir()
    sim, edge, op = start_robot(d.dir, spi, edge_env=clock_at(BOOT), duration=60)
    try:
        op.wait_for("sensor/ranges", timeout=20)
        with pytest.raises(zenoh.ZError):  # "certificate not valid yet" by the edge's clock
            open_prepared(prepare(d.dir / "late.json5"))
        assert edge.poll() is None
    finally:
        op.close()
        stop(sim, edge)
    log = edge.stderr.read()
    assert f"{d.dir / 'hex1.pem'}: certificate not valid before {today:%Y-%m-%d}" in log, log
    assert "clock reads 1970-01-01" in log and "going on" in log, log
    assert log.count("certificate not valid before") == 1, log  # once, though checked twice
    assert edge.returncode == 0 and "Traceback" not in log, log
