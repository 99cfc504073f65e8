"""What is in force and how the link is, on the page, in Debian's chromium against the console's
real server on real zenoh, served with tokens as beyond loopback: without the token the page is
refused; the read-only link watches and sends nothing; the operator's link drives. The servo
speed in force comes from the edge's mode message and Set is off in auto (the server refuses it
too, 409); the brain's pose is shown in the maze's frame; the link's health (newest sample, round
trip, reconnects) shows, a robot that goes silent is "ROBOT LINK LOST" within a second and greys
the edge and the mode, and when the console server goes every chip and the mode grey at once."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from hexwire import schemas
from hexwire.ops.console import auth

from console_helpers import MAZES, Robotside, ServedConsole, ranges
from test_console_browser import CHROMIUM, Browser, text
from zenoh_helpers import use_private_hub, wait_for

PARAMS = (Path(__file__).resolve().parents[1] / "brain" / "params.json").read_bytes()


def mode(robot, seq, auto, speed=None, stopped=False, reason="test"):
    msg = {"stamp_ns": 1 + seq, "seq": seq, "auto": auto, "stopped": stopped, "reason": reason}
    if speed is not None:
        msg["servo_speed"] = speed
    robot.put("mode", msg)


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    if not os.path.exists(CHROMIUM):
        pytest.fail(f"{CHROMIUM} is missing: `make setup` installs the Debian package chromium")
    with pytest.MonkeyPatch.context() as mp:
        use_private_hub(mp)
        robot = Robotside(edge_token=True, stream=True)
        # the brain's queryable, as the brain serves it: the console's round trip is a get on it
        brain = robot.session.declare_queryable(schemas.key("params_brain", "hex1"),
                                                lambda q: q.reply(q.key_expr, PARAMS))
        tokens = auth.Tokens()
        served = ServedConsole(maze=str(MAZES / "training.maze"), tokens=tokens)
        wait_for(lambda: "edge" in served.console.hub.alive_view(), what="the edge's token")
        mode(robot, 0, False, 200, reason="start: manual until asked")
        robot.put("sensor_ranges", ranges(0))
        browser = Browser(tmp_path_factory.mktemp("chromium-profile"))
        out = Path(tmp_path_factory.getbasetemp())
        try:
            yield browser, robot, served, tokens, out
        finally:
            browser.close()
            if not served.server.stopping.is_set():
                served.server.stop()
            served.console.close()
            served.session.close()
            brain.undeclare()
            robot.close()


def open_page(browser, url: str) -> None:
    browser.call("Page.navigate", session=True, url=url)
    wait_for(lambda: browser.js("document.readyState") == "complete", timeout=15, what="the page loaded")


def connected(browser) -> bool:
    return text(browser, "link") == "connected"


def test_without_the_token_the_page_is_refused(rig):
    browser, _, served, _, _ = rig
    open_page(browser, served.url)
    body = browser.js("document.body.innerText")
    assert "asks for a token" in body and text(browser, "link") is None  # the JSON refusal, not the page


def test_the_read_only_link_watches_and_cannot_command(rig):
    browser, robot, served, tokens, out = rig
    open_page(browser, f"{served.url}?token={tokens.viewer}")
    assert browser.js("location.search") == ""  # the token left the address bar (it is a cookie now)
    wait_for(lambda: connected(browser) and not browser.js("document.getElementById('readonly').hidden"),
             timeout=10, what="the read-only page connected")
    robot.put("sensor_ranges", ranges(1, ir_fl=0.44))
    wait_for(lambda: text(browser, "range-ir_fl") == "0.440 m", what="the viewer sees the ranges")
    for name in robot.got:
        robot.drain(name)
    browser.key("keyDown", "w")
    time.sleep(0.4)
    browser.key("keyUp", "w")
    browser.key("keyDown", " ")
    browser.key("keyUp", " ")
    browser.click("#btn-auto")
    time.sleep(0.4)
    assert all(robot.drain(name) == [] for name in robot.got)  # nothing reached zenoh
    assert browser.js("document.getElementById('btn-speed').disabled") and browser.js("document.getElementById('btn-auto').disabled")
    assert "Read-only" in text(browser, "drive-hint")
    # and the server refuses the viewer's command even when the page is bypassed
    status = browser.js("fetch('api/command', {method: 'POST', headers: {'Content-Type': 'application/json'}, "
                        "body: JSON.stringify({kind: 'stop', engaged: true})}).then((r) => r.status)")
    assert status == 403 and robot.drain("cmd_stop") == []
    browser.screenshot(out / "readonly.png")


def test_the_operator_s_link_drives(rig):
    browser, robot, served, tokens, _ = rig
    open_page(browser, f"{served.url}?token={tokens.operator}")
    wait_for(lambda: connected(browser), timeout=10, what="the operator's page connected")
    assert browser.js("document.getElementById('readonly').hidden")
    robot.drain("cmd_walk")
    browser.key("keyDown", "w")
    time.sleep(0.35)
    browser.key("keyUp", "w")
    walks = wait_for(lambda: robot.drain("cmd_walk") or None, what="the operator's walk")
    assert walks[0]["x"] > 0 and walks[0]["source"] == "console"


def test_the_servo_speed_in_force_shows_and_set_is_off_in_auto(rig):
    browser, robot, served, _, out = rig
    mode(robot, 1, True, 511, reason="auto (console)")
    wait_for(lambda: text(browser, "speed-in-force") == "511 (auto: the brain's)", what="the speed in force in auto")
    assert browser.js("document.getElementById('speed').value") == "511"
    assert browser.js("document.getElementById('btn-speed').disabled")
    assert "the brain owns the servo speed" in text(browser, "speed-hint")
    browser.screenshot(out / "speed-auto.png")
    # what the page would send, the server refuses in auto (the edge would drop it): never "sent"
    for name in robot.got:
        robot.drain(name)
    answer = browser.js("fetch('api/command', {method: 'POST', headers: {'Content-Type': 'application/json'}, "
                        "body: JSON.stringify({kind: 'servo_speed', speed: 300})}).then(async (r) => [r.status, (await r.json()).error])")
    assert answer[0] == 409 and "brain owns the servo speed" in answer[1]
    time.sleep(0.3)
    assert robot.drain("cmd_servo_speed") == []
    mode(robot, 2, False, 200, reason="manual (console)")
    wait_for(lambda: text(browser, "speed-in-force") == "200", what="the speed in force in manual")
    assert not browser.js("document.getElementById('btn-speed').disabled")
    assert browser.js("document.getElementById('speed').value") == "200"
    browser.js("document.getElementById('speed').value = '350'")
    browser.click("#btn-speed")
    assert robot.next("cmd_servo_speed")["speed"] == 350
    wait_for(lambda: text(browser, "sent") == "servo speed 350", what="the speed shown as sent")


def test_the_brain_s_pose_is_shown_in_the_maze_s_frame(rig):
    browser, robot, _, _, _ = rig
    # training.maze starts facing south (v) at the west end of the third row from the top: the
    # brain's north is the maze's south, so its tile (-4, -1) facing w is the maze's (4, 2) facing e,
    # the east exit of the second row (the truth arrow there points east)
    robot.put("brain_decision", {"stamp_ns": 5, "seq": 0, "decision": "go_forward", "reason": "open ahead",
                                 "tile": [-4, -1], "facing": "w", "openings": {"left": False, "ahead": True, "right": False}})
    wait_for(lambda: "maze tile 4,2" in (text(browser, "decision-reason") or ""), what="the pose in the maze's frame")
    reason = text(browser, "decision-reason")
    assert "maze tile 4,2 (east, north from the south-west tile) facing e" in reason, reason
    assert "tile -4,-1 facing w in the brain's own map" in reason


def test_the_link_s_health_shows_and_a_silent_robot_is_lost_within_a_second(rig):
    browser, robot, _, _, out = rig
    wait_for(lambda: "robot link ok" in text(browser, "robot-link") and "rtt" in text(browser, "robot-link")
             and "rtt —" not in text(browser, "robot-link"), timeout=10, what="the link's health with a round trip")
    health = text(browser, "robot-link")
    assert "0 reconnects" in health
    assert text(browser, "mode-chip") == "MANUAL" and browser.js("document.getElementById('link-lost').hidden")
    robot.streaming.clear()   # the robot goes silent (a WiFi stall)
    silent_at = time.monotonic() + 0.02   # the last sample went out at most one stream period ago
    wait_for(lambda: not browser.js("document.getElementById('link-lost').hidden"), timeout=3, what="the link lost banner")
    shown_s = time.monotonic() - silent_at
    assert shown_s < 1.0, shown_s
    assert text(browser, "link-lost-title") == "ROBOT LINK LOST"
    assert text(browser, "mode-chip") == "mode unknown (robot link lost)"
    assert browser.js("document.getElementById('node-edge').className") == "chip gone"
    assert "LOST" in text(browser, "robot-link")
    browser.screenshot(out / "link-lost.png")
    print(f"the page said the robot link was lost {shown_s:.2f} s after the robot's last sample")
    robot.streaming.set()
    wait_for(lambda: browser.js("document.getElementById('link-lost').hidden"), timeout=3, what="the link back")
    wait_for(lambda: "1 reconnects" in text(browser, "robot-link") and "back" in text(browser, "robot-link"),
             timeout=3, what="the reconnect counted")
    wait_for(lambda: text(browser, "mode-chip") == "MANUAL", timeout=3, what="the mode back")


def test_when_the_console_server_goes_every_chip_and_the_mode_grey_at_once(rig):
    browser, _, served, _, out = rig
    wait_for(lambda: browser.js("document.getElementById('node-edge').className") == "chip ok", what="the edge chip green")
    served.server.stop()
    gone_at = time.monotonic()
    wait_for(lambda: text(browser, "mode-chip") == "mode unknown (console server unreachable)", timeout=3,
             what="the mode grey")
    took = time.monotonic() - gone_at
    chips = browser.js("[...document.querySelectorAll('#nodes .chip')].map((c) => c.className + ' ' + c.textContent)")
    assert chips == ["chip gone edge ?", "chip gone brain ?", "chip gone recorder ?", "chip gone sim ?"], chips
    assert "unreachable" in text(browser, "link") and text(browser, "link-lost-title") == "CONSOLE SERVER UNREACHABLE"
    assert "gone" in browser.js("document.getElementById('robot-link').className")
    browser.screenshot(out / "server-gone.png")
    print(f"every chip grey {took:.2f} s after the console server stopped")
    assert took < 1.0, took
