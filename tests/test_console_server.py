"""The console server against real zenoh on a private loopback hub: telemetry reaches the page's
event stream, page commands become schema-valid messages with source "console", bad ones are
refused with the reason and never published; requests from other origins, other host names and
with bodies that lie about their length are refused; hostile payloads on every subscribed key are
counted and never stop the pump."""

import json
import socket
import time
from collections import Counter
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexwire import payload, schemas
from hexwire.cli import main
from hexwire.ops.console import hub as hub_mod
from hexwire.ops.console import server as server_mod
from hexwire.ops.console.params import ANALYSE_TIMEOUT_S
from hexwire.ops.tune.cli import apply as tune_apply
from hexwire.ops.tune.loop import Target
from hexwire.record.recording import load

from console_helpers import MAZES, EventStream, Robotside, ServedConsole, ranges, read_response
from zenoh_helpers import use_private_hub, wait_for

RECORDING = Path(__file__).resolve().parents[1] / "recordings" / "corridor.mcap"


@pytest.fixture(scope="module")
def shared_rig():
    with pytest.MonkeyPatch.context() as mp:
        use_private_hub(mp)
        robot = Robotside()
        served = ServedConsole(maze=str(MAZES / "l-turn.maze"))
        wait_for(lambda: "console" in served.console.hub.alive_view(), what="the console's liveliness token")
        time.sleep(0.3)  # the subscriptions are declared; give zenoh's routing a moment
        yield robot, served
        served.close()
        robot.close()


@pytest.fixture
def rig(shared_rig):
    robot, served = shared_rig
    for name in robot.got:
        robot.drain(name)
    served.console.last_walk = None
    # the robot side here sends samples only when a test does: the console's estimate of the edge's
    # clock (tests/test_console_edge_clock.py) is given one, as an edge's 25 Hz ranges would
    now = time.monotonic_ns()
    served.console.hub.edge_clock.observe(now, now)
    return robot, served


def is_msg(name, pred=lambda m: True):
    return lambda e: e["type"] == "msg" and e["name"] == name and pred(e["msg"])


def test_a_sensor_frame_reaches_the_event_stream(rig):
    robot, served = rig
    stream = EventStream(served.port)
    try:
        sent = ranges(7, ir_fl=0.42, lidar=None)
        robot.put("sensor_ranges", sent)
        event = stream.wait_for(is_msg("sensor_ranges", lambda m: m["seq"] == 7), what="sensor_ranges seq 7")
        assert event["msg"] == sent
        # a page that opens later gets the latest of each kind at once
        late = EventStream(served.port)
        assert late.wait_for(is_msg("sensor_ranges"), timeout=2)["msg"] == sent
        late.close()
    finally:
        stream.close()


def test_fast_streams_are_rate_limited_but_the_latest_sample_always_arrives(rig):
    robot, served = rig
    stream = EventStream(served.port)
    try:
        for seq in range(60):
            robot.put("sensor_ranges", ranges(seq, lidar=seq / 10))
        seen = []
        for event in stream.events(3.0):
            if event["type"] == "msg" and event["name"] == "sensor_ranges":
                seen.append(event["msg"]["seq"])
                if seen[-1] == 59:
                    break
        assert seen[-1] == 59
        assert len(seen) < 30, f"{len(seen)} of 60 ranges forwarded: not rate-limited"
    finally:
        stream.close()


def test_liveliness_of_the_nodes_reaches_the_page(rig):
    robot, served = rig
    token = robot.session.liveliness().declare_token(schemas.key("alive", "hex1", role="edge", id="e1"))
    stream = EventStream(served.port)
    try:
        stream.wait_for(lambda e: e["type"] == "alive" and e["alive"].get("edge") == ["e1"], what="edge alive")
        token.undeclare()
        gone = stream.wait_for(lambda e: e["type"] == "alive" and "edge" not in e["alive"], what="edge gone")
        assert 0 <= gone["gone"]["edge"] < 1, gone  # seconds since its last token went: the page's "last seen"
        time.sleep(0.3)
        assert served.console.state()["gone"]["edge"] >= 0.3
    finally:
        stream.close()


def test_a_page_walk_becomes_a_schema_valid_cmd_walk_from_the_console(rig):
    robot, served = rig
    status, answer = served.post({"kind": "walk", "x": 0.5, "y": -0.25, "rotation": 0})
    assert status == 200 and answer["ok"] is True
    got = robot.next("cmd_walk")
    assert schemas.validate("cmd_walk", got) == got
    assert (got["x"], got["y"], got["rotation"], got["source"]) == (0.5, -0.25, 0, "console")
    assert got == answer["message"]
    served.post({"kind": "walk", "x": 0, "y": 0, "rotation": 0})
    assert robot.next("cmd_walk")["seq"] == got["seq"] + 1


def test_mode_neutral_and_servo_speed(rig):
    robot, served = rig
    assert served.post({"kind": "mode", "auto": True})[0] == 200
    assert served.post({"kind": "neutral"})[0] == 200
    assert served.post({"kind": "servo_speed", "speed": 300})[0] == 200
    mode, neutral, speed = robot.next("mode_set"), robot.next("cmd_neutral"), robot.next("cmd_servo_speed")
    assert (mode["auto"], mode["source"]) == (True, "console")
    assert neutral["source"] == "console" and schemas.validate("cmd_neutral", neutral)
    assert (speed["speed"], speed["source"]) == (300, "console")


@pytest.mark.parametrize("body, says", [
    ({"kind": "walk", "x": 2, "y": 0, "rotation": 0}, "cmd_walk: field 'x': 2 is greater than the maximum of 1"),
    ({"kind": "walk", "x": 0.5, "y": 0}, "cmd_walk: field 'rotation': is required but missing"),
    ({"kind": "walk", "x": "fast", "y": 0, "rotation": 0}, "cmd_walk: field 'x': 'fast' is not of type 'number'"),
    ({"kind": "walk", "x": True, "y": 0, "rotation": 0}, "cmd_walk: field 'x': True is not of type 'number'"),
    ({"kind": "walk", "x": 0, "y": 0, "rotation": 0, "speed": 3}, "cmd_walk: field 'speed': is not a field of this message"),
    ({"kind": "walk", "x": 0, "y": 0, "rotation": 0, "source": "brain"}, "field 'source': is set by the console server"),
    ({"kind": "fly"}, "unknown command kind 'fly': expected one of walk, mode, neutral, servo_speed, stop, obstacle_gait"),
    ({"kind": ["walk"]}, "unknown command kind ['walk']"),
    ({"kind": "servo_speed", "speed": 5000}, "cmd_servo_speed: field 'speed': 5000 is greater than the maximum of 511"),
    ({"kind": "mode", "auto": "yes"}, "mode_set: field 'auto': 'yes' is not of type 'boolean'"),
    (b'{"kind": "walk", "x": NaN, "y": 0, "rotation": 0}', "(non_finite): NaN is not a JSON number"),
    (b'{"kind": "walk", "x": 1e400, "y": 0, "rotation": 0}', "(non_finite): the number 1e400 is too large"),
    (b'{"kind": "walk", "kind": "stop", "engaged": true}', "(duplicate_field): field 'kind' appears twice"),
    (b"[" * 1000, "(too_deep): nested 1000 deep"),
    (b"walk forward", "the command is not JSON hexwire accepts (not_json)"),
    (b"\xff\xfe", "(not_utf8): byte 0 is not UTF-8"),
    (b"[1, 2]", "the command must be a JSON object, not list"),
    ({"kind": "stop"}, "cmd_stop: field 'engaged': is required but missing"),
    ({"kind": "stop", "engaged": 1}, "cmd_stop: field 'engaged': 1 is not of type 'boolean'"),
    ({"kind": "obstacle_gait"}, "cmd_obstacle_gait: field 'engaged': is required but missing"),
    ({"kind": "obstacle_gait", "engaged": "on"}, "cmd_obstacle_gait: field 'engaged': 'on' is not of type 'boolean'"),
    ({"kind": "obstacle_gait", "engaged": True, "source": "brain"}, "field 'source': is set by the console server"),
])
def test_a_bad_command_is_refused_with_the_reason_and_not_published(rig, body, says):
    robot, served = rig
    status, answer = served.post(body)
    assert status == 400
    assert says in answer["error"]
    time.sleep(0.2)
    assert all(robot.drain(n) == [] for n in robot.got), "a refused command reached zenoh"


def test_the_last_page_leaving_stops_a_robot_it_was_moving(rig):
    robot, served = rig
    stream = EventStream(served.port)
    wait_for(lambda: served.console.hub.client_count == 1, what="the page joined")
    served.post({"kind": "walk", "x": 0.5, "y": 0, "rotation": 0})
    assert robot.next("cmd_walk")["x"] == 0.5
    stream.close()
    stop = robot.next("cmd_walk", timeout=5)   # the server notices within a quarter second
    assert (stop["x"], stop["y"], stop["rotation"], stop["source"]) == (0, 0, 0, "console")


def test_pages_and_the_maze_are_served_and_nothing_else(rig):
    _, served = rig
    status, ctype, body = served.get("/")
    assert status == 200 and ctype.startswith("text/html") and b"console.js" in body
    assert served.get("/console.js")[1].startswith("text/javascript")
    assert served.get("/console.css")[1].startswith("text/css")
    for path in ("/../pyproject.toml", "/console.py", "/web/index.html", "/nothing"):
        assert served.get(path)[0] == 404, path
    status, _, body = served.get("/api/maze")
    maze = json.loads(body)
    assert status == 200 and maze["name"] == "l-turn" and maze["segments"]
    assert all(len(s) == 4 for s in maze["segments"])
    state = json.loads(served.get("/api/state")[2])
    assert state["robot"] == "hex1" and state["maze"] is True
    _, headers, _ = served.raw(f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{served.port}\r\nConnection: close\r\n\r\n".encode())
    assert "frame-ancestors 'none'" in headers["content-security-policy"] and headers["x-frame-options"] == "DENY"


def test_command_line_errors_name_what_is_wrong(capsys, tmp_path):
    assert main(["console", "--maze", str(tmp_path / "none.maze")]) == 2
    assert "none.maze" in capsys.readouterr().err
    bad = tmp_path / "bad.maze"
    bad.write_text("+--+\n|x |\n+--+\n")
    assert main(["console", "--maze", str(bad)]) == 2
    assert "bad.maze:" in capsys.readouterr().err
    assert main(["console", "--robot", "Hex_1"]) == 2
    assert "only lowercase letters" in capsys.readouterr().err
    assert main(["console", "--port", "70000"]) == 2
    assert "not a TCP port" in capsys.readouterr().err


def test_the_stop_command_publishes_the_latch_from_the_console(rig):
    robot, served = rig
    status, answer = served.post({"kind": "stop", "engaged": True})
    assert status == 200 and answer["name"] == "cmd_stop"
    got = robot.next("cmd_stop")
    assert schemas.validate("cmd_stop", got) == got == answer["message"]
    assert (got["engaged"], got["source"]) == (True, "console")
    assert served.post({"kind": "stop", "engaged": False})[0] == 200
    released = robot.next("cmd_stop")
    assert (released["engaged"], released["seq"]) == (False, got["seq"] + 1)


def test_the_obstacle_gait_is_published_and_refused_where_the_edge_would_drop_it(rig):
    robot, served = rig
    status, answer = served.post({"kind": "obstacle_gait", "engaged": True})
    got = robot.next("cmd_obstacle_gait")
    assert status == 200 and schemas.validate("cmd_obstacle_gait", got) == got == answer["message"]
    assert (got["engaged"], got["source"]) == (True, "console")
    assert abs(got["stamp_ns"] - time.monotonic_ns()) < 1e9  # the rig's edge clock is this host's
    hub = served.console.hub
    for mode, says in (({"auto": True, "stopped": False}, "in auto mode the brain commands the obstacle gait"),
                       ({"auto": False, "stopped": True}, "the Stop is engaged")):
        hub.latest["mode"] = {"stamp_ns": 1, "seq": 0, "reason": "test", **mode}
        status, answer = served.post({"kind": "obstacle_gait", "engaged": False})
        assert status == 409 and says in answer["error"]
    hub.latest.pop("mode")
    assert nothing_published(robot)


# ---- who may use the console --------------------------------------------------------------------

def nothing_published(robot, settle: float = 0.3) -> bool:
    time.sleep(settle)
    return all(robot.drain(n) == [] for n in robot.got)


@pytest.mark.parametrize("origin", ["http://evil.example", "null", "http://127.0.0.1:1", "https://127.0.0.1:{port}",
                                    "http://localhost.evil.example:{port}"])
def test_a_command_from_another_origin_is_refused_and_not_published(rig, origin):
    robot, served = rig
    origin = origin.format(port=served.port)
    for body in ({"kind": "walk", "x": 0.5, "y": 0, "rotation": 0}, {"kind": "obstacle_gait", "engaged": True}):
        status, answer = served.post(body, {"Origin": origin})
        assert status == 403
        assert f"Origin '{origin}' is not this console" in answer["error"]
    assert nothing_published(robot), "a command from a foreign origin reached zenoh"


def test_the_text_plain_form_post_of_the_probe_is_refused(rig):
    """The probe's attack: a page elsewhere posting text/plain (a 'simple' request, no preflight)."""
    robot, served = rig
    body = b'{"kind": "walk", "x": 1, "y": 0, "rotation": 0}'
    for _ in range(25):
        status, _, answer = served.raw(b"POST /api/command HTTP/1.1\r\nHost: 127.0.0.1:%d\r\nOrigin: http://evil.example\r\n"
                                       b"Content-Type: text/plain\r\nContent-Length: %d\r\n\r\n%s" % (served.port, len(body), body))
        assert status == 403 and b"http://evil.example" in answer
    assert nothing_published(robot)


def test_the_page_s_own_origins_and_names_are_accepted(rig):
    robot, served = rig
    for host, origin in [("127.0.0.1", "127.0.0.1"), ("localhost", "localhost"), ("LOCALHOST", "localhost")]:
        status, _ = served.post({"kind": "neutral"}, {"Host": f"{host}:{served.port}", "Origin": f"http://{origin}:{served.port}",
                                                      "Sec-Fetch-Site": "same-origin"})
        assert status == 200, host
        assert robot.next("cmd_neutral")["source"] == "console"


@pytest.mark.parametrize("host", ["evil.example", "evil.example:{port}", "127.0.0.1:1", "127.0.0.1.evil.example:{port}", ""])
def test_a_request_to_another_host_name_is_refused_dns_rebinding(rig, host):
    _, served = rig
    host = host.format(port=served.port)
    for path in ("/api/state", "/", "/api/events", "/api/maze"):
        status, _, body = served.raw(f"GET {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n".encode())
        assert status == 403, (path, host)
        assert "is not an address this console serves" in json.loads(body)["error"]


def test_a_cross_site_fetch_is_refused_by_its_fetch_metadata(rig):
    robot, served = rig
    status, answer = served.post({"kind": "neutral"}, {"Sec-Fetch-Site": "cross-site"})
    assert status == 403 and "Sec-Fetch-Site 'cross-site'" in answer["error"]
    assert served.post({"kind": "obstacle_gait", "engaged": True}, {"Sec-Fetch-Site": "cross-site"})[0] == 403
    assert served.get("/api/state", {"Sec-Fetch-Site": "same-site"})[0] == 403
    assert nothing_published(robot)
    # a link from another site opens the page (a navigation: it cannot be framed, and reads nothing)
    status, _, body = served.get("/", {"Sec-Fetch-Site": "cross-site", "Sec-Fetch-Mode": "navigate"})
    assert status == 200 and b"console.js" in body
    assert served.post({"kind": "neutral"}, {"Sec-Fetch-Site": "cross-site", "Sec-Fetch-Mode": "navigate"})[0] == 403


def test_a_request_without_host_or_with_two_is_refused(rig):
    _, served = rig
    assert served.raw(b"GET /api/state HTTP/1.0\r\n\r\n")[0] == 403
    two = f"GET /api/state HTTP/1.1\r\nHost: 127.0.0.1:{served.port}\r\nHost: evil.example\r\n\r\n".encode()
    assert b"exactly one Host header" in served.raw(two)[2]


# ---- bodies that lie about their length ---------------------------------------------------------

def post_head(served, *headers: str) -> bytes:
    lines = ["POST /api/command HTTP/1.1", f"Host: 127.0.0.1:{served.port}", *headers]
    return ("\r\n".join(lines) + "\r\n\r\n").encode()


@pytest.mark.parametrize("headers, status, says", [
    (["Content-Type: application/json", "Content-Length: -1"], 400, "Content-Length '-1' is not a byte count"),
    (["Content-Type: application/json", "Content-Length: 12abc"], 400, "Content-Length '12abc' is not a byte count"),
    (["Content-Type: application/json", "Content-Length: \u0661\u0662"], 400, "is not a byte count"),
    (["Content-Type: application/json", "Content-Length: 99999999999999999999"], 400, "is not a byte count"),
    (["Content-Type: application/json", "Content-Length: 2", "Content-Length: 2"], 400, "2 Content-Length headers"),
    (["Content-Type: application/json"], 411, "a command needs a Content-Length header"),
    (["Content-Type: application/json", "Transfer-Encoding: chunked"], 411, "Transfer-Encoding (chunked) bodies are not accepted"),
    (["Content-Type: application/json", "Transfer-Encoding: chunked", "Content-Length: 5"], 411, "Transfer-Encoding"),
    (["Content-Type: application/json", "Content-Length: 200000000"], 413, "a command is at most 16384 bytes, this one says 200000000"),
    (["Content-Type: text/plain", "Content-Length: 2"], 415, "a command is sent as application/json, not 'text/plain'"),
    (["Content-Length: 2"], 415, "a command is sent as application/json, not ''"),
    (["Content-Type: application/x-www-form-urlencoded", "Content-Length: 2"], 415, "not 'application/x-www-form-urlencoded'"),
    (["Content-Type: application/jsonx", "Content-Length: 2"], 415, "not 'application/jsonx'"),
])
def test_a_body_that_lies_about_its_length_or_type_is_refused_unread(rig, headers, status, says):
    robot, served = rig
    with socket.create_connection(("127.0.0.1", served.port), timeout=5) as s:
        s.sendall(post_head(served, *headers))  # no body sent at all: the answer must not wait for one
        got, answer_headers, body = read_response(s)
        assert got == status, body
        assert says in json.loads(body)["error"]
        assert answer_headers["connection"] == "close"
        assert s.recv(1) == b""  # and the server closed: no body is read in its place
    assert nothing_published(robot, 0.1)


def test_an_oversized_body_is_refused_without_being_read(rig):
    robot, served = rig
    with socket.create_connection(("127.0.0.1", served.port), timeout=5) as s:
        s.sendall(post_head(served, "Content-Type: application/json", f"Content-Length: {server_mod.MAX_BODY + 1}"))
        s.sendall(b"{" * 8192)
        status, _, body = read_response(s)
    assert status == 413 and "at most 16384 bytes" in json.loads(body)["error"]
    assert nothing_published(robot, 0.1)


def test_a_body_shorter_than_its_length_is_refused(rig):
    robot, served = rig
    with socket.create_connection(("127.0.0.1", served.port), timeout=5) as s:
        s.sendall(post_head(served, "Content-Type: application/json", "Content-Length: 100") + b'{"kind": "neutral"}')
        s.shutdown(socket.SHUT_WR)
        status, _, body = read_response(s)
    assert status == 400 and "the body ended after 19 of its 100 bytes" in json.loads(body)["error"]
    assert nothing_published(robot, 0.1)


def test_json_with_a_charset_is_a_command(rig):
    robot, served = rig
    status, answer = served.post({"kind": "neutral"}, {"Content-Type": "application/json; charset=utf-8"})
    assert status == 200
    assert robot.next("cmd_neutral")["source"] == "console"


def test_a_slow_client_is_cut_and_the_console_still_answers(rig, monkeypatch):
    """Slowloris: a header every second never finishes its request; the deadline cuts it."""
    _, served = rig
    monkeypatch.setattr(server_mod, "REQUEST_DEADLINE_S", 1.5)
    with socket.create_connection(("127.0.0.1", served.port), timeout=10) as s:
        s.sendall(f"GET /api/state HTTP/1.1\r\nHost: 127.0.0.1:{served.port}\r\n".encode())
        started = time.monotonic()
        cut = None
        for i in range(8):
            time.sleep(0.5)
            try:
                s.sendall(f"X-Slow-{i}: 1\r\n".encode())
                assert served.state()["robot"] == "hex1"  # others are served meanwhile
            except (BrokenPipeError, ConnectionResetError):
                cut = time.monotonic() - started
                break
        if cut is None:
            s.settimeout(3)
            assert s.recv(1) == b"", "the slow request was answered"
            cut = time.monotonic() - started
    assert cut < 4.5, f"a request trickling in was cut only after {cut:.1f} s"


def test_an_idle_connection_times_out(rig, monkeypatch):
    _, served = rig
    monkeypatch.setattr(server_mod._Handler, "timeout", 0.5)
    with socket.create_connection(("127.0.0.1", served.port), timeout=5) as s:
        started = time.monotonic()
        assert s.recv(1) == b""
        assert time.monotonic() - started < 3


def test_a_header_flood_is_refused(rig):
    _, served = rig
    flood = "".join(f"X-{i}: {'a' * 100}\r\n" for i in range(200))
    status, _, _ = served.raw(f"GET /api/state HTTP/1.1\r\nHost: 127.0.0.1:{served.port}\r\n{flood}\r\n".encode())
    assert status == 431
    long_line = f"GET /api/state HTTP/1.1\r\nHost: 127.0.0.1:{served.port}\r\nX: {'a' * 70000}\r\n\r\n".encode()
    assert served.raw(long_line)[0] == 431
    assert served.state()["robot"] == "hex1"


def test_event_streams_are_capped(rig, monkeypatch):
    _, served = rig
    monkeypatch.setattr(served.console.hub, "max_streams", 3)
    streams = [EventStream(served.port) for _ in range(3)]
    try:
        status, _, body = served.get("/api/events")
        assert status == 503 and "3 event streams are open already" in json.loads(body)["error"]
    finally:
        for st_ in streams:
            st_.close()
    wait_for(lambda: served.console.hub.client_count == 0, what="the streams closed")
    EventStream(served.port).close()


def test_connections_are_capped(rig, monkeypatch):
    _, served = rig
    monkeypatch.setattr(server_mod, "MAX_CONNECTIONS", 4)
    wait_for(lambda: served.server._open == 0, what="earlier connections closed")
    held = [socket.create_connection(("127.0.0.1", served.port), timeout=5) for _ in range(4)]
    try:
        wait_for(lambda: served.server._open == 4, what="four connections open")
        status, _, body = served.raw(b"GET /api/state HTTP/1.1\r\n\r\n")
        assert status == 503 and b"4 connections to the console are open already" in body
    finally:
        for s in held:
            s.close()
    wait_for(lambda: served.server._open == 0, what="the held connections closed")
    assert served.state()["robot"] == "hex1"


# ---- hostile payloads on every key the console subscribes to -----------------------------------

def _valid_messages() -> dict[str, dict]:
    out = {}
    for r in load(RECORDING).records:
        out.setdefault(r.name, r.message)
    return out


VALID = _valid_messages()
MB = 1 << 20


def hostile(name: str) -> list[tuple[str, bytes, str]]:
    """(what, payload, the reason it is refused for) for a key's schema."""
    good = VALID[name]
    text = json.dumps(good)
    field = next(k for k in good if k not in ("stamp_ns", "seq"))
    return [
        ("empty", b"", "not_json"),
        ("text", b"walk forward", "not_json"),
        ("bad UTF-8", b'{"a": "\xff\xfe"}', "not_utf8"),
        ("1 MB binary", bytes(range(256)) * (MB // 256), "too_large"),
        ("null", b"null", "schema"),
        ("array", b"[1, 2, 3]", "schema"),
        ("number", b"42", "schema"),
        ("NaN", b'{"stamp_ns":1,"seq":0,"decision":"x","reason":NaN}', "non_finite"),
        ("NaN in a valid message", json.dumps({**good, "seq": "@NaN@"}).replace('"@NaN@"', "NaN").encode(), "non_finite"),
        ("Infinity", b'{"stamp_ns": Infinity, "seq": 0}', "non_finite"),
        ("-Infinity", b'{"stamp_ns": 1, "seq": -Infinity}', "non_finite"),
        ("1e400", b'{"stamp_ns": 1e400, "seq": 0}', "non_finite"),
        ("5000 digits", b'{"stamp_ns": ' + b"7" * 5000 + b', "seq": 0}', "number_too_long"),
        ("beyond int64", b'{"stamp_ns": 9999999999999999999, "seq": 0}', "out_of_range"),
        ("wrong type", json.dumps({**good, "stamp_ns": "soon"}).encode(), "schema"),
        ("wrong type of a field", json.dumps({**good, field: {"nested": [1]}}).encode(), "schema"),
        ("missing field", json.dumps({k: v for k, v in good.items() if k != field}).encode(), "schema"),
        ("extra field", json.dumps({**good, "zz_extra": 1}).encode(), "schema"),
        ("duplicate field", ('{"seq": 0, ' + text[1:]).encode(), "duplicate_field"),
        ("1 MB string", json.dumps({**good, field: "x" * MB}).encode(), "too_large"),
        ("1000 nested [", b"[" * 1000, "too_deep"),
        ("1000 nested [ closed", b"[" * 1000 + b"]" * 1000, "too_deep"),
        ("deep objects", b'{"a":' * 40 + b"1" + b"}" * 40, "too_deep"),
    ]


def test_hostile_payloads_on_every_key_are_counted_and_the_console_keeps_answering(rig):
    robot, served = rig
    before = Counter(served.state()["refused"])
    expected = Counter()
    stream = EventStream(served.port)
    try:
        for name in hub_mod.SUBSCRIBED:
            for what, data, reason in hostile(name):
                robot.put_raw(name, data)
                expected[f"{name}.{reason}"] += 1

        def counted():
            got = Counter(served.state()["refused"]) - before
            return got if got == expected else None
        try:
            wait_for(counted, timeout=30, what="every hostile payload counted")
        except AssertionError:
            got = Counter(served.state()["refused"]) - before
            raise AssertionError(f"refused counts differ: missing {expected - got}, extra {got - expected}") from None
        state = served.state()
        assert state["pump"] is True
        assert not any(k.endswith(f".{hub_mod.UNEXPECTED}") for k in state["refused"])
        # the pump still carries good messages to the page, and none of the hostile ones got there
        for name in hub_mod.SUBSCRIBED:
            robot.put(name, VALID[name])
        robot.put("sensor_ranges", ranges(4242))
        stream.wait_for(is_msg("sensor_ranges", lambda m: m["seq"] == 4242), timeout=10, what="a good sample after the flood")
        latest = served.state()["latest"]
        assert all(latest[n] == VALID[n] for n in hub_mod.SUBSCRIBED if n != "sensor_ranges")
    finally:
        stream.close()


def test_the_probe_nan_decision_is_refused_and_the_event_stream_goes_on(rig):
    robot, served = rig
    with EventStream(served.port) as stream:
        robot.put_raw("brain_decision", b'{"stamp_ns":1,"seq":0,"decision":"x","reason":NaN}')
        wait_for(lambda: served.state()["refused"].get("brain_decision.non_finite"), what="the NaN counted")
        decision = dict(VALID["brain_decision"], seq=777)
        robot.put("brain_decision", decision)
        assert stream.wait_for(is_msg("brain_decision", lambda m: m["seq"] == 777))["msg"] == decision


def test_a_failure_the_pump_did_not_foresee_is_counted_per_key_and_the_pump_goes_on(rig, monkeypatch):
    robot, served = rig
    hub = served.console.hub
    real = hub.broadcast
    calls = []

    def broken_once(event):
        if event.get("name") == "motor_debug" and not calls:
            calls.append(event)
            raise RuntimeError("a bug in the fan-out")
        return real(event)
    monkeypatch.setattr(hub, "broadcast", broken_once)
    before = served.state()["refused"].get("motor_debug.unexpected", 0)
    robot.put("motor_debug", VALID["motor_debug"])
    wait_for(lambda: served.state()["refused"].get("motor_debug.unexpected", 0) == before + 1, what="the failure counted")
    with EventStream(served.port) as stream:
        robot.put("motor_debug", dict(VALID["motor_debug"], seq=99))
        stream.wait_for(is_msg("motor_debug", lambda m: m["seq"] == 99), what="the next motor_debug")
    assert served.state()["pump"] is True


json_values = st.recursive(st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=20),
                           lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=8), kids, max_size=4),
                           max_leaves=30)


def _hostile_bytes():
    valid = st.sampled_from(sorted(hub_mod.SUBSCRIBED)).map(lambda n: json.dumps(VALID[n]).encode())
    mutated = st.tuples(valid, st.integers(0, 400), st.binary(min_size=1, max_size=8)).map(
        lambda t: t[0][:t[1]] + t[2] + t[0][t[1]:])
    structured = json_values.map(lambda v: json.dumps(v, allow_nan=True).encode())
    nested = st.tuples(st.integers(1, 3000), st.sampled_from([b"[", b'{"a":', b"[{\"b\":"])).map(lambda t: t[1] * t[0])
    return st.one_of(st.binary(max_size=200), valid, mutated, structured, nested)


@settings(max_examples=400)
@given(name=st.sampled_from(sorted(hub_mod.SUBSCRIBED)), data=_hostile_bytes())
def test_the_pump_handles_any_payload_it_is_either_a_message_or_a_counted_refusal(name, data):
    hub = hub_mod.EventHub(rate_limit_s=0.0)
    hub.handle(("msg", name, data))
    hub.flush(time.monotonic())
    refused = hub.refusals.as_dict()
    try:
        expected = payload.decode(name, data)
    except schemas.MessageError as exc:
        assert refused == {f"{name}.{exc.code}": 1}
        assert exc.code in payload.REASONS + ("schema",)
        assert name not in hub.latest
    else:
        assert refused == {} and hub.latest[name] == expected
        json.dumps(hub.snapshot(), allow_nan=False)  # what /api/state answers can always be written


class _Sample:
    def __init__(self, data: bytes):
        import zenoh  # noqa: PLC0415

        self.payload = zenoh.ZBytes(data)


def test_a_flood_faster_than_the_pump_is_dropped_and_counted_and_a_huge_sample_is_not_copied(monkeypatch):
    monkeypatch.setattr(hub_mod, "INBOX_MAX", 3)
    hub = hub_mod.EventHub()  # no pump running: the inbox fills
    callback = hub.on_sample("sensor_ranges")
    for seq in range(5):
        callback(_Sample(schemas.canonical_json(ranges(seq))))
    hub.on_sample("mode")(_Sample(b"x" * (payload.MAX_BYTES + 1)))
    assert hub.refusals.as_dict() == {"sensor_ranges.inbox_full": 2, "mode.inbox_full": 1}
    while not hub.inbox.empty():
        hub.handle(hub.inbox.get_nowait())
    assert hub.latest["sensor_ranges"]["seq"] == 2  # the oldest three were kept, in order
    hub.on_sample("mode")(_Sample(b"x" * (payload.MAX_BYTES + 1)))
    item = hub.inbox.get_nowait()
    assert item == ("too_large", "mode", payload.MAX_BYTES + 1)  # the size only, not the bytes
    hub.handle(item)
    assert hub.refusals.as_dict()["mode.too_large"] == 1


# ---- the brain's parameters (/api/params, /api/tune) ---------------------------------------------
@pytest.fixture
def brain(rig):
    import threading

    from hexwire.brain import initial_state
    from hexwire.brain.node import BrainNode
    from hexwire.zsession import open_session

    node = BrainNode(initial_state(), open_session(None), "hex1", "console-test")
    thread = threading.Thread(target=node.run, daemon=True)
    thread.start()
    wait_for(lambda: served_params(rig[1])[0] == 200, timeout=10, what="the brain answering params/brain")
    yield node
    node.stop()
    thread.join(5)
    node.close()


def served_params(served):
    status, _, body = served.get("/api/params")
    return status, json.loads(body)


def post_params(served, body, headers: dict | None = None):
    import http.client

    conn = http.client.HTTPConnection("127.0.0.1", served.port, timeout=10)
    data = body if isinstance(body, bytes) else json.dumps(body).encode()
    conn.request("POST", "/api/params", data, {"Content-Type": "application/json", **(headers or {})})
    r = conn.getresponse()
    out = (r.status, json.loads(r.read()))
    conn.close()
    return out


def test_params_are_the_brain_s_in_force_with_the_schema_s_fields(rig, brain):
    _, served = rig
    status, answer = served_params(served)
    assert status == 200
    assert answer["params"]["offset_pid"] == brain.state.params["offset_pid"]
    kp = next(f for f in answer["fields"] if (f["group"], f["field"]) == ("offset_pid", "out_limit"))
    assert (kp["exclusive_minimum"], kp["maximum"], kp["type"]) == (0, 1, "number")
    assert len(answer["fields"]) == sum(len(g) for k, g in brain.state.params.items() if isinstance(g, dict))


def test_a_param_change_is_applied_by_the_brain(rig, brain):
    _, served = rig
    status, answer = post_params(served, {"change": {"heading_pid": {"kd": 0.25}}})
    assert status == 200 and answer["params"]["heading_pid"]["kd"] == 0.25
    assert brain.state.params["heading_pid"]["kd"] == 0.25


@pytest.mark.parametrize("body, by, says", [
    ({"change": {"offset_pid": {"kp": -1}}}, "console", "params_brain: field 'offset_pid.kp': -1 is less than the minimum of 0"),
    ({"change": {"offset_pid": {"kq": 1}}}, "console", "params_brain: field 'offset_pid.kq': is not a field of this message"),
    ({"change": {"motion": {"max_observe_frames": 2.5}}}, "console", "field 'motion.max_observe_frames'"),
    ({"change": {"offset_pid": {"kp": "2"}}}, "console", "field 'offset_pid.kp'"),
    ({"change": {}}, "console", "the change is empty"),
    ({"change": {"seq": 3, "offset_pid": {"kp": 1}}}, "console", "field 'seq': is set by the console server"),
    ({"change": [1]}, "console", "field 'change': must be an object"),
    ({"offset_pid": {"kp": 1}}, "console", "field 'offset_pid': is not part of a parameter change"),
    (b'{"change": {"offset_pid": {"kp": NaN}}}', "console", "not JSON hexwire accepts (non_finite)"),
    ({"change": {"thresholds": {"lidar_stop_m": 0.8}}}, "brain",
     "params: field 'thresholds.lidar_stop_m': 0.8 must be below thresholds.front_wall_m (0.7)"),
])
def test_a_bad_param_change_is_refused_with_the_reason_and_who_refused(rig, brain, body, by, says):
    _, served = rig
    before = json.loads(json.dumps(brain.state.params))
    status, answer = post_params(served, body)
    assert status == (422 if by == "brain" else 400), answer
    assert answer["by"] == by and says in answer["error"], answer
    assert {k: v for k, v in brain.state.params.items() if k not in ("stamp_ns", "seq")} == \
        {k: v for k, v in before.items() if k not in ("stamp_ns", "seq")}


def test_a_param_change_from_another_origin_is_refused_and_never_reaches_the_brain(rig, brain):
    _, served = rig
    status, answer = post_params(served, {"change": {"offset_pid": {"kp": 0.7}}}, {"Origin": "http://evil.example"})
    assert status == 403 and "is not this console" in answer["error"]
    status, answer = post_params(served, {"change": {"offset_pid": {"kp": 0.7}}}, {"Sec-Fetch-Site": "cross-site"})
    assert status == 403
    status, answer = post_params(served, b"offset_pid.kp=0.7", {"Content-Type": "text/plain"})
    assert status == 415
    assert brain.state.params["offset_pid"]["kp"] != 0.7


def test_without_a_brain_params_says_so(rig):
    _, served = rig
    status, answer = served_params(served)
    assert status == 504 and "no brain answered on hex/hex1/params/brain" in answer["error"]
    assert answer["fields"]
    status, answer = post_params(served, {"change": {"offset_pid": {"kp": 1}}})
    assert status == 504 and answer["by"] == "console" and "no brain answered" in answer["error"]


def test_tune_gives_the_step_response_of_the_gains_in_force(rig, brain):
    _, served = rig
    status, _, body = served.get("/api/tune", timeout=ANALYSE_TIMEOUT_S + 5)  # it runs `hexwire tune analyse`
    answer = json.loads(body)
    assert status == 200, answer
    assert set(answer["figures"]) == {"offset", "heading"} and answer["figures"]["heading"]["stable"] is True
    assert answer["gains"]["offset_pid"] == brain.state.params["offset_pid"]
    # the limits of `hexwire tune suggest` (tune/loop.py Target) and what each loop misses of them, said by tune
    assert answer["target"] == Target().as_dict()
    assert all(isinstance(answer["figures"][loop]["misses"], dict) for loop in ("offset", "heading"))


def test_gains_changed_elsewhere_reach_the_pages_as_an_event(rig, brain):
    """The console's prober asks params/brain every second: a change by another client (here
    `hexwire tune suggest --apply`'s query) is told to the pages, which analyse the new gains."""
    _, served = rig
    with EventStream(served.port) as stream:
        ok, _ = tune_apply({"stamp_ns": 1, "seq": 0, "heading_pid": {"kp": 1.7}}, "hex1", None)
        assert ok
        event = stream.wait_for(lambda e: e["type"] == "gains" and e["gains"]["heading_pid"]["kp"] == 1.7,
                                timeout=5, what="the gains event")
    assert event["gains"] == {g: brain.state.params[g] for g in ("offset_pid", "heading_pid")}


def test_a_failing_analysis_is_an_error_with_its_reason(rig, brain, monkeypatch):
    _, served = rig
    from hexwire.ops.console.params import ParamsAnalysis
    import sys
    monkeypatch.setattr(served.console, "analysis", ParamsAnalysis([sys.executable, "-c", "import sys; sys.exit('no model here')"]))
    status, _, body = served.get("/api/tune")
    assert status == 502 and "hexwire tune analyse failed (exit 1): no model here" in json.loads(body)["error"]


def test_the_servo_speed_range_is_the_motor_unit_s():
    speed = schemas.load("zenoh/cmd_servo_speed.schema.json")["properties"]["speed"]
    robot = schemas.robot()["motor"]["servo_speed"]
    assert (speed["minimum"], speed["maximum"]) == (robot["min"], robot["max"]) == (1, 511)


def test_the_console_lists_the_robots_it_sees_and_a_robot_that_goes_is_gone_never_live(rig):
    robot, served = rig
    tokens = [robot.session.liveliness().declare_token(schemas.key("alive", "hex7", role=role, id="t"))
              for role in ("edge", "brain")]
    try:
        def hex7():
            status, _, body = served.get("/api/robots")
            return next((r for r in json.loads(body)["robots"] if r["robot"] == "hex7"), None)
        wait_for(lambda: hex7() and hex7()["live"], what="hex7 listed live")
        assert hex7()["roles"] == ["brain", "edge"] and hex7()["gone_s"] is None
        tokens.pop().undeclare()
        time.sleep(0.3)
        assert hex7()["live"] is True  # its edge is still there
        status, _, body = served.get("/api/state?robot=hex7")
        assert status == 200 and json.loads(body)["robot"] == "hex7"
        assert served.console.hub.alive_view().get("brain") is None  # hex1's view holds nothing of hex7
        tokens.pop().undeclare()
        wait_for(lambda: hex7()["live"] is False, what="hex7 gone")
        assert hex7()["gone_s"] is not None and hex7()["gone_s"] >= 0
    finally:
        for t in tokens:
            t.undeclare()


@pytest.mark.parametrize("query, status, says", [
    ("robot=hex8", 404, "robot 'hex8' is not seen by this console (robots seen: "),
    ("robot=HEX1", 400, "is not a robot id"),
    ("robot=hex1&robot=hex2", 400, "name one robot"),
    ("bot=hex1", 400, "query parameter 'bot' is unknown"),
    ("robot", 400, "is not name=value pairs"),
])
def test_a_request_for_a_robot_the_console_does_not_serve_is_refused(rig, query, status, says):
    robot, served = rig
    for path in ("/api/state", "/api/events", "/api/params"):
        got, _, body = served.get(f"{path}?{query}")
        assert got == status and says in json.loads(body)["error"], (path, got, body)
    code, answer = served.post({"kind": "neutral"}, path=f"/api/command?{query}")
    assert code == status and says in answer["error"]
    assert robot.drain("cmd_neutral") == []


def test_a_walk_the_edge_refuses_by_its_senders_role_is_counted_never_shown_in_force():
    """Under the secure config the edge's router marks each command with its sender's role (its
    priority): the console shows the walk in force only from a role whose walk the edge takes."""
    hub = hub_mod.EventHub()

    def walk(seq, source, role):
        return ("msg", "cmd_walk", schemas.canonical_json({"stamp_ns": 1, "seq": seq, "x": 1.0, "y": 0.0,
                                                           "rotation": 0.0, "source": source}), role)

    hub.handle(walk(0, "console", "operator"))
    hub.handle(walk(1, "console", "observer"))
    hub.handle(walk(2, "brain", "operator"))
    assert hub.latest["cmd_walk"]["seq"] == 0
    hub.handle(walk(3, "brain", None))  # unmarked: the default path, no roles
    assert hub.latest["cmd_walk"]["seq"] == 3
    assert hub.refusals.as_dict() == {"cmd_walk.role": 1, "cmd_walk.source_role": 1}
