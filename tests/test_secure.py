"""The secure deployment (issue 14) over real sessions on loopback TLS (tls/127.0.0.1:<port>):
`hexwire keys` makes the certificates in tmp_path, `hexwire sim` and `hexwire edge --bus sim
--zenoh-config robot.json5` run as processes, and each role's client session gets exactly what its
rules give it: an observer sees everything and its commands reach the edge only to be refused and
counted by its role, an operator drives the simulated robot, a client without a certificate, with
a revoked one, with another robot's or with its own certificate under another zenoh id gets
nothing. The edge knows who put a command by the priority its router marks it with."""

import json
import signal
import subprocess
import time
from pathlib import Path

import pytest
import zenoh

from hexwire import schemas
from hexwire.keys.store import Deployment
from hexwire.record.recording import load as load_recording
from hexwire.roles import ROLE_PRIORITY, zid_slots
from hexwire.tlsconfig import TlsFileError, prepare
from hexwire.zsession import open_prepared

from secure_helpers import HEXWIRE, REPO, Client, Lines, keys, start_robot, stop
from zenoh_helpers import free_port


def unchecked(config: Path) -> zenoh.Config:
    """The config as zenoh would take it with hexwire's file checks bypassed (names resolved only), and
    one try to connect, as each of hexwire's own attempts is (hexwire/zsession.py)."""
    conf = zenoh.Config.from_file(str(config))
    conf.insert_json5("connect/timeout_ms", "0")
    for name in ("root_ca_certificate", "connect_certificate", "connect_private_key"):
        value = json.loads(conf.get_json(f"transport/link/tls/{name}"))
        if value:
            conf.insert_json5(f"transport/link/tls/{name}", json.dumps(str(config.parent / value)))
    return conf


@pytest.fixture(scope="module")
def deployment(tmp_path_factory):
    d = tmp_path_factory.mktemp("keys")
    endpoint = f"tls/127.0.0.1:{free_port()}"
    assert keys("init", d, "--robot", "hex1", "--listen", endpoint).returncode == 0
    for name, role in (("op", "operator"), ("obs", "observer"), ("simulator", "sim"), ("gone", "operator"),
                       ("br", "brain")):
        r = keys("issue", d, name, "--role", role)
        assert r.returncode == 0, r.stderr
    assert keys("revoke", d, "gone").returncode == 0
    other = tmp_path_factory.mktemp("other")
    assert keys("init", other, "--robot", "hex2", "--listen", endpoint).returncode == 0
    assert keys("issue", other, "op", "--role", "operator").returncode == 0
    return d, other, endpoint


@pytest.fixture(scope="module")
def robot(deployment, tmp_path_factory):
    d, _, _ = deployment
    sim, edge, op = start_robot(d, tmp_path_factory.mktemp("spi"))
    obs = Client(prepare(d / "obs.json5"))
    try:
        obs.wait_for("sensor/ranges", timeout=20)
    except AssertionError:
        stop(sim, edge)
        raise AssertionError(edge.stderr.read() + sim.stderr.read()) from None
    yield op, obs
    op.close()
    obs.close()
    stop(sim, edge)
    log = edge.stderr.read()
    assert edge.returncode == 0 and "Traceback" not in log, log


def stats(client, since):
    return client.wait_for("edge/stats", since=since, timeout=3)["errors"]


def test_keys_files_are_0600_and_never_printed(deployment, tmp_path):
    d, _, _ = deployment
    for key in d.glob("*.key"):
        assert key.stat().st_mode & 0o777 == 0o600, key
    r = keys("issue", d, "laptop", "--role", "observer")
    listing = keys("list", d, "--json")
    doc = json.loads(listing.stdout)
    assert {c["name"]: (c["role"], c["revoked"]) for c in doc["certificates"]} == {
        "hex1": ("robot", False), "op": ("operator", False), "obs": ("observer", False), "simulator": ("sim", False),
        "gone": ("operator", True), "br": ("brain", False), "laptop": ("observer", False)}
    for out in (r.stdout, listing.stdout, keys("list", d).stdout):
        assert "PRIVATE KEY" not in out
    again = keys("issue", d, "gone", "--role", "operator")
    assert again.returncode == 2 and "revoked" in again.stderr
    conf = (d / "robot.json5").read_text()
    assert '"gone"' not in conf and '"op"' in conf and '"enable_mtls": true' in conf


def test_observer_sees_the_ranges_and_its_commands_reach_the_edge_move_nothing_and_are_counted(robot):
    op, obs = robot
    t0 = time.monotonic()
    obs.wait_for("sensor/ranges", since=t0)
    x0 = obs.wait_for("sim/truth", since=t0)["x"]
    mode0 = obs.wait_for("mode", since=t0)
    before = stats(obs, time.monotonic())
    for k in range(15):
        obs.put("mode_set", {"auto": True, "source": "console"}, k)
        obs.put("cmd_walk", {"x": 1.0, "y": 0.0, "rotation": 0.0, "source": "console"}, k)
        obs.put("cmd_obstacle_gait", {"engaged": True, "source": "console"}, k)
        time.sleep(0.1)
    time.sleep(0.5)
    later = obs.of("sim/truth", since=time.monotonic() - 0.3)
    assert later and abs(later[-1]["x"] - x0) < 0.01
    assert not obs.wait_for("mode", since=time.monotonic())["auto"] and not mode0["auto"]
    errors = stats(obs, time.monotonic())
    # the router marked them with the observer's priority: the edge refused and counted each
    assert errors.get("cmd_walk.refused.role", 0) - before.get("cmd_walk.refused.role", 0) == 15, errors
    assert errors.get("mode_set.refused.role", 0) - before.get("mode_set.refused.role", 0) == 15, errors
    assert errors.get("cmd_obstacle_gait.refused.role", 0) - before.get("cmd_obstacle_gait.refused.role", 0) == 15, errors
    assert errors.get("acl.connected.observer", 0) >= 1 and errors.get("acl.connected.operator", 0) >= 1
    # every other client's subscriber sees the mark too (the console shows no refused walk:
    # ops-console/console/hub.py); the observer's own session delivers its own put unmarked
    marks = {(k, p) for t, k, p in op.marks if t >= t0}
    assert ("hex/hex1/cmd/walk", int(getattr(zenoh.Priority, ROLE_PRIORITY["observer"].upper()))) in marks


def test_the_operators_certificate_under_another_id_gets_nothing(deployment, robot):
    d, _, _ = deployment
    op, _ = robot
    p = prepare(d / "op.json5")
    assert p.zid is not None
    p.config.insert_json5("id", json.dumps(f"{int(p.zid, 16) + len(zid_slots(p.zid)):x}"))  # not one of its ids
    other = Client(p.config)  # TLS admits it (the CA signed the certificate): the access control gives it nothing
    try:
        time.sleep(1.5)
        assert other.samples == []
        other.put("cmd_stop", {"engaged": True, "source": "console"})
        time.sleep(0.5)
        assert not op.wait_for("mode", since=time.monotonic())["stopped"]
        assert not any(k.startswith("cmd_stop.") for k in stats(op, time.monotonic()))
    finally:
        other.close()


def test_a_client_without_certificate_cannot_open_a_session(deployment, robot):
    d, _, endpoint = deployment
    conf = zenoh.Config.from_json5(json.dumps({
        "mode": "client", "connect": {"endpoints": [endpoint]}, "scouting": {"multicast": {"enabled": False}},
        "transport": {"link": {"tls": {"root_ca_certificate": str(d / "ca.pem")}}}}))
    with pytest.raises(zenoh.ZError):
        zenoh.open(conf)
    plain = zenoh.Config.from_json5(json.dumps({"mode": "client", "scouting": {"multicast": {"enabled": False}},
                                                "connect": {"endpoints": [endpoint.replace("tls/", "tcp/")]}}))
    with pytest.raises(zenoh.ZError):
        zenoh.open(plain)


def test_a_revoked_certificate_is_refused_at_start_and_by_the_edge(deployment, robot):
    d, _, _ = deployment
    r = subprocess.run(HEXWIRE + ["stop", "--zenoh-config", str(d / "gone.json5"), "--timeout", "1"],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and f"{d / 'gone.pem'}: certificate of 'gone' revoked" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    with pytest.raises(TlsFileError, match="revoked"):
        prepare(d / "gone.json5")
    # the file check bypassed: TLS lets it in (the CA signed it), the edge's access control gives it nothing
    gone = Client(unchecked(d / "gone.json5"))
    try:
        time.sleep(1.5)
        assert gone.samples == []
        gone.put("cmd_stop", {"engaged": True, "source": "console"})
        time.sleep(0.5)
        op, _ = robot
        assert not op.wait_for("mode", since=time.monotonic())["stopped"]
        # what zenoh lets the edge know: a link with that certificate's common name, which has no subject
        assert stats(op, time.monotonic()).get("acl.no_subject", 0) >= 1
    finally:
        gone.close()


def test_another_robots_certificate_is_refused_at_start_and_by_tls(deployment, robot, tmp_path):
    d, other, endpoint = deployment
    # hex2's operator config, pointed at hex1's CA: hexwire refuses it before zenoh sees it
    mixed = tmp_path / "mixed.json5"
    for name in ("op.pem", "op.key"):
        (tmp_path / name).write_bytes((other / name).read_bytes())
    (tmp_path / "ca.pem").write_bytes((d / "ca.pem").read_bytes())
    mixed.write_text((other / "op.json5").read_text())
    r = subprocess.run(HEXWIRE + ["console", "--zenoh-config", str(mixed)], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and f"{tmp_path / 'op.pem'}: not signed by the CA in {tmp_path / 'ca.pem'}" in r.stderr
    # forced through with its own CA: the TLS handshake with hex1's edge fails
    with pytest.raises(zenoh.ZError):
        zenoh.open(unchecked(other / "op.json5"))


def test_each_role_gets_exactly_its_rules_through_the_edge(deployment, robot):
    """The brain's queryable, outputs and token through the edge's router: the operator queries the
    gains and sees the token, the observer sees the outputs but gets no reply, and nobody but the
    edge publishes the edge's keys."""
    d, _, _ = deployment
    op, obs = robot
    br = Client(prepare(d / "br.json5"))
    try:
        queryable = br.session.declare_queryable(schemas.key("params_brain", "hex1"),
                                                 lambda q: q.reply(q.key_expr, b'{"kp": 1.0}'))
        token = br.session.liveliness().declare_token(schemas.key("alive", "hex1", role="brain", id="b1"))
        obs_token = obs.session.liveliness().declare_token(schemas.key("alive", "hex1", role="console", id="o1"))
        time.sleep(0.5)
        # an operator's own queryable on the brain's key is not declared to anyone else
        fake = op.session.declare_queryable(schemas.key("params_brain", "hex1"), lambda q: q.reply(q.key_expr, b"fake"))
        time.sleep(0.3)
        op2 = Client(prepare(d / "op.json5"))  # beside op, with the certificate's next id
        try:
            replies = [r.ok.payload.to_bytes() for r in op2.session.get(schemas.key("params_brain", "hex1"), timeout=2.0)
                       if r.ok]
        finally:
            op2.close()
            fake.undeclare()
        assert replies == [b'{"kp": 1.0}']
        assert [r for r in obs.session.get(schemas.key("params_brain", "hex1"), timeout=1.0)] == []
        alive = [str(r.ok.key_expr) for r in op.session.liveliness().get("hex/hex1/alive/**", timeout=1.0) if r.ok]
        assert "hex/hex1/alive/brain/b1" in alive and "hex/hex1/alive/edge/tls" in alive
        assert "hex/hex1/alive/console/o1" not in alive  # an observer holds no token
        t0 = time.monotonic()
        br.put("brain_stats", {"ticks": 1})
        br.session.put(schemas.key("sensor_ranges", "hex1"), b'{"forged": true}')
        op.session.put(schemas.key("mode", "hex1"), b'{"forged": true}')
        time.sleep(0.5)
        assert [k for t, k, _ in obs.samples if t >= t0 and k == "hex/hex1/brain/stats"] == ["hex/hex1/brain/stats"]
        forged = [(k, who) for who, c in (("obs", obs), ("op", op)) for t, k, p in list(c.samples)
                  if t >= t0 and b"forged" in p]
        assert forged == [("hex/hex1/mode", "op")]  # the operator's own, delivered in its own session only
        token.undeclare()
        obs_token.undeclare()
        queryable.undeclare()
    finally:
        br.close()


def test_the_brain_and_stop_as_processes_with_their_certificates(deployment, robot):
    """`hexwire brain` with a brain certificate serves its gains to the operator and drives the robot
    in auto; `hexwire stop` with the operator's engages and releases the Stop."""
    d, _, _ = deployment
    op, obs = robot
    brain = subprocess.Popen(HEXWIRE + ["brain", "--zenoh-config", str(d / "br.json5"), "--node-id", "b2"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 15
        while not [r for r in op.session.liveliness().get("hex/hex1/alive/brain/b2", timeout=0.5) if r.ok]:
            assert time.monotonic() < deadline and brain.poll() is None, brain.stderr.read() if brain.poll() else "no token"
        gains = [r.ok.payload.to_bytes() for r in op.session.get(schemas.key("params_brain", "hex1"), timeout=2) if r.ok]
        assert len(gains) == 1
        schemas.validate("params_brain", json.loads(gains[0]))
        truth0 = op.wait_for("sim/truth", since=time.monotonic())
        op.put("mode_set", {"auto": True, "source": "console"})
        assert op.wait_for("mode", lambda m: m["auto"], since=time.monotonic() - 0.5)["auto"]
        op.wait_for("brain/decision", since=time.monotonic(), timeout=10)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            t = op.of("sim/truth")[-1]
            if abs(t["x"] - truth0["x"]) + abs(t["y"] - truth0["y"]) + abs(t["heading"] - truth0["heading"]) > 0.05:
                break
            time.sleep(0.1)
        else:
            raise AssertionError("the brain's walk did not move the body in auto")
    finally:
        brain.terminate()
        brain.wait(10)
    for flags, stopped in (([], True), (["--release"], False)):
        r = subprocess.run(HEXWIRE + ["stop", "--zenoh-config", str(d / "op.json5"), *flags], capture_output=True,
                           text=True, timeout=30)
        assert r.returncode == 0, r.stderr
        obs.wait_for("mode", lambda m: m["stopped"] is stopped, since=time.monotonic() - 1)  # the observer sees it
    r = subprocess.run(HEXWIRE + ["stop", "--zenoh-config", str(d / "obs.json5"), "--timeout", "1"],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "no edge daemon confirmed the Stop" in r.stderr  # an observer's Stop is refused
    assert stats(op, time.monotonic()).get("cmd_stop.refused.role", 0) >= 1


def test_clients_check_the_robots_name_against_its_certificate(tmp_path):
    """verify_name_on_connect: a client reaches the robot only by a name or address of `--host`."""
    port = free_port()
    wrong = Deployment(tmp_path / "a")
    wrong.init("hex1", f"tls/127.0.0.1:{port}", ["10.9.9.9"])
    wrong.issue("lap", "observer", connect=f"tls/localhost:{port}")
    router = zenoh.open(prepare(wrong.dir / "robot.json5").config)
    try:
        with pytest.raises(zenoh.ZError):  # the router answers and TLS refuses: no waiting
            open_prepared(prepare(wrong.dir / "lap.json5"))
    finally:
        router.close()
    right = Deployment(tmp_path / "b")
    right.init("hex1", f"tls/127.0.0.1:{port}")  # the default hosts: localhost, 127.0.0.1, hex1, hex1.local
    right.issue("lap", "observer", connect=f"tls/localhost:{port}")
    router = zenoh.open(prepare(right.dir / "robot.json5").config)
    try:
        zenoh.open(prepare(right.dir / "lap.json5").config).close()
    finally:
        router.close()


def test_the_router_marks_each_command_with_its_senders_role_before_its_own_subscribers(tmp_path):
    """What the edge's subscriber sees: the priority the router's qos.network overwrite gave the
    command on ingress, by the sender's zenoh id, whatever priority the sender put it with."""
    d = Deployment(tmp_path / "k")
    d.init("hex1", f"tls/127.0.0.1:{free_port()}")
    for name, role in (("op", "operator"), ("obs", "observer"), ("br", "brain")):
        d.issue(name, role)
    router = zenoh.open(prepare(d.dir / "robot.json5").config)
    got = []
    sub = router.declare_subscriber("hex/hex1/**", lambda s: got.append((str(s.key_expr), int(s.priority))))
    clients = {n: open_prepared(prepare(d.dir / f"{n}.json5")) for n in ("op", "obs", "br")}
    try:
        time.sleep(0.5)
        for n, s in clients.items():
            s.put("hex/hex1/cmd/walk", n.encode(), priority=zenoh.Priority.REAL_TIME)  # a lie, overwritten
            s.put("hex/hex1/mode/set", n.encode())
            s.put("hex/hex1/sim/truth", n.encode())  # no role here may put it: denied, never seen
        deadline = time.monotonic() + 5
        while len(got) < 6 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.3)
        prio = {r: int(getattr(zenoh.Priority, p.upper())) for r, p in ROLE_PRIORITY.items()}
        assert sorted(got) == sorted([("hex/hex1/cmd/walk", prio["operator"]), ("hex/hex1/mode/set", prio["operator"]),
                                      ("hex/hex1/cmd/walk", prio["observer"]), ("hex/hex1/mode/set", prio["observer"]),
                                      ("hex/hex1/cmd/walk", prio["brain"]), ("hex/hex1/mode/set", prio["brain"])])
        # a second process with the operator's certificate takes its next id, and is marked alike
        op2 = open_prepared(prepare(d.dir / "op.json5"))
        try:
            assert str(op2.zid()) == zid_slots(str(clients["op"].zid()))[1]
            time.sleep(0.3)
            op2.put("hex/hex1/cmd/stop", b"op2")
            time.sleep(0.5)
            assert ("hex/hex1/cmd/stop", prio["operator"]) in got
        finally:
            op2.close()
    finally:
        for s in clients.values():
            s.close()
        sub.undeclare()
        router.close()


def test_the_recorder_as_deploy_readme_gives_it_records_every_message_the_edge_publishes(deployment, robot, tmp_path):
    """`hexwire record --zenoh-config alice.json5` as deploy/README.md gives it, nothing added: its
    default keys are the robot's (hex/hex1/**), all the access control grants, and it records every
    message of the edge's from its start to its end."""
    d, _, _ = deployment
    op, obs = robot
    assert "hexwire record --zenoh-config ~/hex1-keys/alice.json5\n" in (REPO / "deploy" / "README.md").read_text()
    rec = subprocess.Popen(HEXWIRE + ["record", "--zenoh-config", str(d / "op.json5")], cwd=tmp_path,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    err = Lines(rec.stderr)
    try:
        err.wait_for("hexwire record: hex/hex1/** -> recordings/live/", proc=rec)
        t0 = time.monotonic()
        obs.wait_for("edge/stats", since=t0 + 0.5, timeout=10)  # a second of everything the edge publishes
        time.sleep(1.0)
    finally:
        rec.send_signal(signal.SIGTERM)
        out, _ = rec.communicate(timeout=20)
    assert rec.returncode == 0 and "Traceback" not in err.text(), err.text()
    summary = json.loads(out.strip().splitlines()[-1])
    assert summary["messages"] > 0 and summary["dropped"] == 0 and "nothing received" not in err.text(), err.text()
    [path] = sorted((tmp_path / "recordings" / "live").glob("*.mcap"))
    records = load_recording(str(path)).records
    keys = {r.key for r in records}
    assert {"hex/hex1/sensor/ranges", "hex/hex1/mode", "hex/hex1/edge/stats", "hex/hex1/motor/status",
            "hex/hex1/sim/truth"} <= keys, keys
    # every ranges message between its first and its last, as the observer saw them in that time
    seqs = [r.message["seq"] for r in records if r.key == "hex/hex1/sensor/ranges"]
    assert len(seqs) >= 20 and seqs == list(range(seqs[0], seqs[-1] + 1)), seqs
    seen = [m["seq"] for m in obs.of("sensor/ranges") if seqs[0] <= m["seq"] <= seqs[-1]]
    assert seen == seqs


def test_a_recorder_that_receives_nothing_says_so_and_why(deployment, robot, tmp_path):
    """--keys wider than the access control grants: zenoh drops the subscription without a word, and the
    recorder says so, at its start and again when nothing has come for a few seconds."""
    d, _, _ = deployment
    rec = subprocess.Popen(HEXWIRE + ["record", "--zenoh-config", str(d / "obs.json5"), "--keys", "hex/**",
                                      "--out", f"{tmp_path}/"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    err = Lines(rec.stderr)
    try:
        err.wait_for("--keys hex/** is wider than hex/hex1/**", proc=rec)
        err.wait_for("nothing received on hex/** in 5 s: is robot hex1 up and reachable?", timeout=30, proc=rec)
        assert "access control grants hex/<r>/** only" in err.text()
    finally:
        rec.send_signal(signal.SIGTERM)
        out, _ = rec.communicate(timeout=20)
    assert rec.returncode == 0 and json.loads(out.strip().splitlines()[-1])["messages"] == 0, err.text()
