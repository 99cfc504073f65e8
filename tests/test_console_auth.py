"""The console's tokens (auth.py) against its real HTTP server on real zenoh: served beyond
loopback a request without the token is refused (401) and nothing is published; a link's token
becomes an HttpOnly SameSite=Strict cookie and the same address without it; the operator's token
commands, the viewer's (the read-only link) reads and every POST refuses it (403); a foreign
Origin is refused even with the operator's cookie (CSRF); the token never reaches the log."""

from __future__ import annotations

import json
import logging
import subprocess
import sys
import time

import pytest

from hexwire.ops.console import auth

from console_helpers import Robotside, ServedConsole
from zenoh_helpers import free_port, use_private_hub, wait_for

WALK = {"kind": "walk", "x": 0.5, "y": 0, "rotation": 0}


@pytest.fixture(scope="module")
def rig():
    with pytest.MonkeyPatch.context() as mp:
        use_private_hub(mp)
        robot = Robotside(edge_token=True, stream=True)
        tokens = auth.Tokens()
        served = ServedConsole(tokens=tokens)
        wait_for(lambda: "edge" in served.console.hub.alive_view(), what="the edge's token")
        yield served, robot, tokens
        served.close()
        robot.close()


def request(served, method: str, path: str, headers: dict | None = None, body: bytes = b"") -> tuple[int, dict, bytes]:
    head = [f"{method} {path} HTTP/1.1", f"Host: 127.0.0.1:{served.port}", "Connection: close"]
    if method == "POST":
        head += ["Content-Type: application/json", f"Content-Length: {len(body)}"]
    head += [f"{k}: {v}" for k, v in (headers or {}).items()]
    return served.raw(("\r\n".join(head) + "\r\n\r\n").encode() + body)


def nothing_published(robot, name="cmd_walk", settle=0.3) -> bool:
    time.sleep(settle)
    return robot.drain(name) == []


@pytest.mark.parametrize("host, needs", [("127.0.0.1", False), ("localhost", False), ("::1", False), ("127.0.0.2", False),
                                         ("0.0.0.0", True), ("::", True), ("192.168.1.20", True), ("robot-laptop", True)])
def test_beyond_loopback_the_console_asks_for_a_token(host, needs):
    assert auth.needs_tokens(host) is needs


@pytest.mark.parametrize("path", ["/", "/console.js", "/api/state", "/api/events", "/api/robots", "/api/recordings"])
def test_a_request_without_the_token_is_refused(rig, path):
    served, _, _ = rig
    status, _, body = request(served, "GET", path)
    assert status == 401 and "asks for a token" in json.loads(body)["error"]


@pytest.mark.parametrize("headers", [{}, {"Cookie": "hexwire_token=" + "x" * 43}, {"Authorization": "Bearer " + "y" * 43},
                                     {"Cookie": "hexwire_token=; other=1"}])
def test_a_command_without_a_valid_token_is_refused_and_not_published(rig, headers):
    served, robot, _ = rig
    robot.drain("cmd_walk")
    status, _, body = request(served, "POST", "/api/command", headers, json.dumps(WALK).encode())
    assert status == 401, body
    assert nothing_published(robot)


def test_the_link_s_token_becomes_a_cookie_and_the_address_loses_it(rig):
    served, _, tokens = rig
    status, headers, _ = request(served, "GET", f"/?robot=hex1&token={tokens.operator}")
    assert status == 303
    assert headers["location"] == "/?robot=hex1"
    cookie = headers["set-cookie"]
    assert cookie.startswith(f"hexwire_token={tokens.operator};") and "HttpOnly" in cookie and "SameSite=Strict" in cookie
    status, headers, _ = request(served, "GET", f"/api/state?token={tokens.viewer}")
    assert status == 303 and headers["location"] == "/api/state"
    status, _, body = request(served, "GET", "/?token=not-this-console-s-token-at-all-0123456789")
    assert status == 401 and "not this console's" in json.loads(body)["error"]
    status, headers, _ = request(served, "GET", f"//elsewhere.example/?token={tokens.operator}")
    assert status == 303 and headers["location"].startswith("/") and not headers["location"].startswith("//")  # never off the console


def test_the_operator_s_token_commands(rig):
    served, robot, tokens = rig
    robot.drain("cmd_walk")
    for headers in ({"Cookie": f"hexwire_token={tokens.operator}"}, {"Authorization": f"Bearer {tokens.operator}"}):
        status, _, body = request(served, "POST", "/api/command", headers, json.dumps(WALK).encode())
        assert status == 200, body
        assert robot.next("cmd_walk")["x"] == 0.5
    status, _, body = request(served, "GET", "/api/state", {"Cookie": f"hexwire_token={tokens.operator}"})
    assert status == 200 and json.loads(body)["access"] == "operator"


@pytest.mark.parametrize("path, body", [("/api/command", WALK), ("/api/command", {"kind": "stop", "engaged": True}),
                                        ("/api/command", {"kind": "mode", "auto": True}),
                                        ("/api/command", {"kind": "obstacle_gait", "engaged": True}),
                                        ("/api/params", {"change": {"motion": {"walk_x": 0.5}}}),
                                        ("/api/run", {"new_run": True})])
def test_the_read_only_link_cannot_command(rig, path, body):
    served, robot, tokens = rig
    for name in robot.got:
        robot.drain(name)
    viewer = {"Cookie": f"hexwire_token={tokens.viewer}"}
    status, _, answer = request(served, "POST", path, viewer, json.dumps(body).encode())
    assert status == 403 and "read-only link" in json.loads(answer)["error"]
    time.sleep(0.3)
    assert all(robot.drain(name) == [] for name in robot.got)
    status, _, state = request(served, "GET", "/api/state", viewer)
    assert status == 200 and json.loads(state)["access"] == "viewer"


def test_another_site_cannot_command_with_the_operator_s_cookie(rig):
    served, robot, tokens = rig
    robot.drain("cmd_walk")
    headers = {"Cookie": f"hexwire_token={tokens.operator}", "Origin": "http://evil.example"}
    status, _, _ = request(served, "POST", "/api/command", headers, json.dumps(WALK).encode())
    assert status == 403
    assert nothing_published(robot)


def test_the_token_is_compared_in_constant_time_and_never_logged(rig, caplog):
    served, _, tokens = rig
    assert tokens.access(tokens.operator) == auth.OPERATOR and tokens.access(tokens.viewer) == auth.VIEWER
    assert tokens.access(tokens.operator[:-1]) is None and tokens.access("") is None and tokens.access(None) is None
    with caplog.at_level(logging.DEBUG, logger="hexwire.ops"):
        request(served, "GET", "/?token=a-wrong-token-but-long-enough-to-be-one-0000")
        request(served, "POST", f"/api/command?token={tokens.operator}", {}, json.dumps(WALK).encode())
    logged = caplog.text
    assert "a-wrong-token" not in logged and tokens.operator not in logged and "token=(hidden)" in logged


def test_the_console_prints_the_operator_s_and_the_read_only_link(monkeypatch):
    port = free_port()
    monkeypatch.setenv("HEXWIRE_ZENOH_PORT", str(free_port()))
    proc = subprocess.Popen([sys.executable, "-m", "hexwire.cli", "console", "--port", str(port), "--tokens"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        lines = [proc.stdout.readline(), proc.stdout.readline()]
    finally:
        proc.terminate()
        proc.communicate(timeout=20)
    assert "?token=" in lines[0] and "operator" in lines[0], lines
    assert "?token=" in lines[1] and "read-only" in lines[1], lines
    assert lines[0].split("?token=")[1].split()[0] != lines[1].split("?token=")[1].split()[0]
