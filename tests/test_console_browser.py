"""The page in a real browser: Debian's chromium, headless, driven over the DevTools protocol on a
pipe (no browser download, no driver package). Ranges published on zenoh show on the page; a held
key and a pad button become repeated cmd_walk messages and a stop on release; Space and the Stop
button engage the Stop latch (cmd/stop) in any mode and the page shows it from the edge's mode
message until Release; the Auto button asks for auto mode; a refused command shows its reason; O
and its button ask for the obstacle gait (cmd/obstacle_gait) and the page shows the gait in force."""

import base64
import fcntl
import json
import os
import shutil
import subprocess
import threading
import time

import pytest

from hexwire import schemas

from console_helpers import MAZES, Robotside, ServedConsole, ranges
from zenoh_helpers import use_private_hub, wait_for

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--window-size=1400,1000", "--remote-debugging-pipe"]


def _above_4(fd: int) -> int:
    high = fcntl.fcntl(fd, fcntl.F_DUPFD, 10)
    os.close(fd)
    return high


# what chromium answers an evaluation while the page navigates
NAVIGATING = ("Inspected target navigated or closed", "Cannot find context with specified id",
              "Execution context was destroyed")

class Browser:
    """Chromium with --remote-debugging-pipe: it reads commands on fd 3 and writes on fd 4, each a
    JSON message ended by a NUL byte."""

    def __init__(self, profile_dir):
        to_chrome_r, self._to_chrome = os.pipe()
        self._from_chrome, from_chrome_w = os.pipe()
        to_chrome_r, from_chrome_w = _above_4(to_chrome_r), _above_4(from_chrome_w)  # so 3 and 4 are free to take
        argv = [CHROMIUM, *FLAGS, f"--user-data-dir={profile_dir}", "about:blank"]
        shell = f'exec "$0" "$@" 3<&{to_chrome_r} 4>&{from_chrome_w} {to_chrome_r}<&- {from_chrome_w}>&-'
        self.proc = subprocess.Popen(["bash", "-c", shell, *argv], pass_fds=(to_chrome_r, from_chrome_w),
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(to_chrome_r)
        os.close(from_chrome_w)
        self._id = 0
        self._replies: dict[int, dict] = {}
        self._cond = threading.Condition()
        threading.Thread(target=self._read, daemon=True).start()
        target = self.call("Target.createTarget", url="about:blank")["targetId"]
        self.session = self.call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        self.call("Page.enable", session=True)
        self.call("Emulation.setFocusEmulationEnabled", enabled=True, session=True)

    def _read(self) -> None:
        buf = b""
        while chunk := os.read(self._from_chrome, 65536):
            buf += chunk
            *messages, buf = buf.split(b"\0")
            for raw in messages:
                msg = json.loads(raw)
                if "id" in msg:
                    with self._cond:
                        self._replies[msg["id"]] = msg
                        self._cond.notify_all()

    def call(self, method: str, session: bool = False, timeout: float = 15.0, **params) -> dict:
        with self._cond:
            self._id += 1
            mid = self._id
        msg = {"id": mid, "method": method, "params": params}
        if session:
            msg["sessionId"] = self.session
        os.write(self._to_chrome, json.dumps(msg).encode() + b"\0")
        with self._cond:
            if not self._cond.wait_for(lambda: mid in self._replies, timeout):
                raise AssertionError(f"chromium did not answer {method} within {timeout} s")
            reply = self._replies.pop(mid)
        if "error" in reply:
            raise AssertionError(f"{method}: {reply['error']}")
        return reply["result"]

    def js(self, expression: str):
        for attempt in range(40):  # while the page navigates, chromium has no context to evaluate in
            try:
                result = self.call("Runtime.evaluate", session=True, expression=expression, returnByValue=True,
                                   awaitPromise=True)
                break
            except AssertionError as exc:
                if attempt == 39 or not any(m in str(exc) for m in NAVIGATING):
                    raise
                time.sleep(0.05)
        if "exceptionDetails" in result:
            raise AssertionError(f"{expression}: {result['exceptionDetails']}")
        return result["result"].get("value")

    def key(self, kind: str, key: str) -> None:
        code = {" ": "Space"}.get(key, f"Key{key.upper()}")
        vk = 32 if key == " " else ord(key.upper())
        params = {"type": kind, "key": key, "code": code, "windowsVirtualKeyCode": vk}
        if kind == "keyDown":
            params["text"] = key
        self.call("Input.dispatchKeyEvent", session=True, **params)

    def mouse(self, selector: str, kind: str) -> None:
        """kind: "mousePressed" or "mouseReleased", at the centre of the element."""
        box = self.js(f"(() => {{ const r = document.querySelector({json.dumps(selector)}).getBoundingClientRect(); "
                      "return [r.x + r.width / 2, r.y + r.height / 2]; })()")
        self.call("Input.dispatchMouseEvent", session=True, type=kind, x=box[0], y=box[1], button="left", clickCount=1)

    def click(self, selector: str) -> None:
        self.mouse(selector, "mousePressed")
        self.mouse(selector, "mouseReleased")

    def screenshot(self, path) -> None:
        data = self.call("Page.captureScreenshot", session=True, format="png")["data"]
        path.write_bytes(base64.b64decode(data))

    def close(self) -> None:
        try:
            self.call("Browser.close", timeout=5)
        except (AssertionError, OSError):
            pass
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        os.close(self._to_chrome)


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    if not os.path.exists(CHROMIUM):
        pytest.fail(f"{CHROMIUM} is missing: `make setup` installs the Debian package chromium")
    with pytest.MonkeyPatch.context() as mp:
        use_private_hub(mp)
        robot = Robotside(edge_token=True, stream=True)
        served = ServedConsole(maze=str(MAZES / "l-turn.maze"))
        wait_for(lambda: {"console", "edge"} <= set(served.console.hub.alive_view()), what="the liveliness tokens")
        time.sleep(0.3)
        robot.put("mode", {"stamp_ns": 1, "seq": 0, "auto": False, "stopped": False, "reason": "start: manual until asked"})
        robot.put("sensor_ranges", ranges(0, ir_fl=0.42))
        wait_for(lambda: "sensor_ranges" in served.console.hub.latest, what="the console got the ranges")
        browser = Browser(tmp_path_factory.mktemp("chromium-profile"))
        browser.call("Page.navigate", session=True, url=served.url)
        wait_for(lambda: browser.js("location.href") == served.url and browser.js("document.readyState") == "complete",
                 timeout=15, what="the page loaded")
        try:
            yield browser, robot, served
        finally:
            browser.screenshot(tmp_path_factory.getbasetemp() / "console.png")
            browser.close()
            served.close()
            robot.close()


def text(browser, element_id: str) -> str:
    return browser.js(f"document.getElementById({json.dumps(element_id)})?.textContent ?? null")


def test_ranges_show_and_update_live(page):
    browser, robot, _ = page
    wait_for(lambda: text(browser, "range-ir_fl") == "0.420 m", timeout=10, what="the first ranges on the page")
    robot.put("sensor_ranges", ranges(1, ir_fl=0.55, lidar=None))
    wait_for(lambda: text(browser, "range-ir_fl") == "0.550 m", timeout=5, what="new ranges on the page")
    assert text(browser, "range-lidar") == "out"
    # the LIDAR-Lite's "nothing returned" (robot.json sensors.lidar no_return_cm) is no echo, not a wall at 1 cm
    robot.put("sensor_ranges", ranges(2, ir_fl=0.56, lidar=0.01))
    wait_for(lambda: text(browser, "range-ir_fl") == "0.560 m", timeout=5, what="the ranges with no echo")
    assert text(browser, "range-lidar") == "no echo"
    robot.put("sensor_ranges", ranges(3, ir_fl=0.57, lidar=0.02))
    wait_for(lambda: text(browser, "range-lidar") == "0.020 m", timeout=5, what="a LIDAR echo at 2 cm")
    # the ground ahead with its unit; the down IR out of range is unknown, never 0
    ground = {"stamp_ns": 4_000_000, "seq": 0, "height_m": 0.047, "ahead_m": 0.252, "unit": "m"}
    robot.put("sensor_ground", ground)
    wait_for(lambda: text(browser, "ground") == "0.047 m above the floor", timeout=5, what="the ground ahead")
    assert text(browser, "ground-ahead") == "0.25 m ahead of the body centre"
    robot.put("sensor_ground", dict(ground, seq=1, height_m=None, ahead_m=None))
    wait_for(lambda: text(browser, "ground") == "unknown (down IR out of range)", timeout=5, what="the ground unknown")
    assert text(browser, "ground-ahead") == ""
    assert browser.js("hexwireCharts.charts.ground.cols[1].slice(-2)") == [0.047, None]  # charted: a gap, not 0
    assert text(browser, "link") == "connected"
    assert text(browser, "mode-chip") == "MANUAL"


def walks_until(robot, pred, timeout=3.0) -> list[dict]:
    seen, deadline = [], time.monotonic() + timeout
    while time.monotonic() < deadline:
        seen += robot.drain("cmd_walk")
        if seen and pred(seen):
            return seen
        time.sleep(0.02)
    raise AssertionError(f"cmd_walk messages {[(w['x'], w['y'], w['rotation']) for w in seen]} never matched")


def test_a_held_key_repeats_the_walk_and_release_stops(page):
    browser, robot, _ = page
    wait_for(lambda: text(browser, "link") == "connected", timeout=10, what="the page connected")
    robot.drain("cmd_walk")
    browser.key("keyDown", "w")
    time.sleep(0.6)
    browser.key("keyUp", "w")
    walks = walks_until(robot, lambda s: s[-1]["x"] == 0)
    moving = [w for w in walks if w["x"] > 0]
    assert len(moving) >= 4, f"{len(moving)} walk commands in 0.6 s: not repeated every 100 ms"
    assert all((w["x"], w["y"], w["rotation"], w["source"]) == (0.5, 0, 0, "console") for w in moving)
    assert all(schemas.validate("cmd_walk", w) for w in walks)
    time.sleep(0.3)
    assert robot.drain("cmd_walk") == [], "walk commands went on after the key was released"


def mode(robot, seq, auto, stopped, reason):
    robot.put("mode", {"stamp_ns": 100 + seq, "seq": seq, "auto": auto, "stopped": stopped, "reason": reason})


ENGAGED = "Stop engaged by the console: robot stopped, manual mode, walk commands ignored until released"
RELEASED = "Stop released by the console: manual mode, standing still until a command"


def confirm_latch(browser, robot, seq):
    """The edge's answer to an engaged Stop, and the page showing it."""
    mode(robot, seq, False, True, ENGAGED)
    wait_for(lambda: text(browser, "stopped-title") == "STOPPED", timeout=5, what="the latch on the page")


def release(browser, robot, seq):
    """Release on the page, the edge's answer, and the banner gone."""
    browser.click("#btn-release")
    assert robot.next("cmd_stop")["engaged"] is False
    mode(robot, seq, False, False, RELEASED)
    wait_for(lambda: browser.js("document.getElementById('stopped').hidden"), timeout=5, what="the latch released on the page")


def test_the_pad_and_the_keys_combine_and_space_engages_the_stop(page):
    browser, robot, _ = page
    robot.drain("cmd_walk")
    browser.mouse('#pad button[data-key="d"]', "mousePressed")
    browser.key("keyDown", "q")
    walks = walks_until(robot, lambda s: s[-1]["y"] < 0 and s[-1]["rotation"] > 0)
    assert (walks[-1]["y"], walks[-1]["rotation"]) == (-0.5, 0.5)
    browser.key("keyDown", " ")
    stop = robot.next("cmd_stop")
    assert (stop["engaged"], stop["source"]) == (True, "console")
    confirm_latch(browser, robot, 10)
    browser.mouse('#pad button[data-key="d"]', "mouseReleased")
    browser.key("keyUp", "q")
    time.sleep(0.3)
    assert [w for w in robot.drain("cmd_walk") if (w["x"], w["y"], w["rotation"]) != (0, 0, 0)] == [], \
        "the page went on walking after Space"
    release(browser, robot, 11)


def test_in_auto_the_stop_button_engages_the_latch_and_release_lets_go(page, tmp_path_factory):
    browser, robot, _ = page
    shots = tmp_path_factory.getbasetemp()
    mode(robot, 20, True, False, "console asked for auto; robot stopped first")
    wait_for(lambda: text(browser, "mode-chip") == "AUTO", timeout=5, what="the page showing auto")
    robot.drain("cmd_stop")
    browser.click("#btn-stop")
    stop = robot.next("cmd_stop")
    assert schemas.validate("cmd_stop", stop) == stop
    assert (stop["engaged"], stop["source"]) == (True, "console")
    assert robot.drain("cmd_walk") == [], "in auto the Stop is the latch, not a console walk the edge would drop"
    assert text(browser, "stopped-title") == "STOP SENT"  # until the edge confirms
    browser.screenshot(shots / "stop-sent.png")
    mode(robot, 21, False, True, ENGAGED)
    wait_for(lambda: text(browser, "stopped-title") == "STOPPED", timeout=5, what="the latch from the mode message")
    assert text(browser, "stopped-reason") == ENGAGED
    assert text(browser, "mode-chip") == "STOPPED"
    assert browser.js("!document.getElementById('btn-release').hidden")
    assert browser.js("document.getElementById('pad').classList.contains('disabled')")
    browser.screenshot(shots / "stopped.png")
    time.sleep(1.2)
    assert robot.drain("cmd_stop") == [], "a confirmed Stop was sent again"

    robot.drain("cmd_walk")  # while latched, driving does nothing and the page says why
    browser.key("keyDown", "w")
    time.sleep(0.3)
    browser.key("keyUp", "w")
    assert robot.drain("cmd_walk") == []
    assert "The Stop is engaged" in text(browser, "drive-hint")
    browser.click("#btn-auto")
    assert "release" in text(browser, "error-text").lower()
    assert robot.drain("mode_set") == []
    browser.click("#error-close")

    browser.click("#btn-release")
    released = robot.next("cmd_stop")
    assert (released["engaged"], released["source"]) == (False, "console")
    mode(robot, 22, False, False, RELEASED)
    wait_for(lambda: browser.js("document.getElementById('stopped').hidden"), timeout=5, what="the banner gone")
    assert text(browser, "mode-chip") == "MANUAL"
    browser.screenshot(shots / "released.png")


def test_space_on_a_focused_release_button_stops_and_does_not_release(page):
    browser, robot, _ = page
    browser.key("keyDown", " ")
    browser.key("keyUp", " ")
    assert robot.next("cmd_stop")["engaged"] is True
    confirm_latch(browser, robot, 25)
    browser.js("document.getElementById('btn-release').focus()")
    assert browser.js("document.activeElement.id") == "btn-release"
    robot.drain("cmd_stop")
    browser.key("keyDown", " ")
    browser.key("keyUp", " ")
    time.sleep(0.5)
    assert [m["engaged"] for m in robot.drain("cmd_stop")] == [True]
    release(browser, robot, 26)


def test_a_stop_the_edge_does_not_confirm_is_sent_again(page):
    browser, robot, _ = page
    robot.drain("cmd_stop")
    browser.key("keyDown", " ")
    browser.key("keyUp", " ")
    time.sleep(2.5)
    sent = robot.drain("cmd_stop")
    assert len(sent) == 3 and all(m["engaged"] for m in sent), [m["seq"] for m in sent]
    confirm_latch(browser, robot, 30)
    release(browser, robot, 31)


def test_the_auto_button_asks_for_auto_mode(page):
    browser, robot, _ = page
    browser.click("#btn-auto")
    asked = robot.next("mode_set")
    assert (asked["auto"], asked["source"]) == (True, "console")
    robot.put("mode", {"stamp_ns": 2, "seq": 1, "auto": True, "stopped": False, "reason": "console asked for auto; robot stopped first"})
    wait_for(lambda: text(browser, "mode-chip") == "AUTO", timeout=5, what="the page showing auto")
    robot.drain("cmd_walk")
    browser.key("keyDown", "w")  # the brain drives in auto: the page sends nothing
    time.sleep(0.3)
    browser.key("keyUp", "w")
    assert [w for w in robot.drain("cmd_walk") if w["x"] != 0] == []
    assert "Auto mode" in text(browser, "drive-hint")
    robot.put("mode", {"stamp_ns": 3, "seq": 2, "auto": False, "stopped": False, "reason": "back to manual"})
    wait_for(lambda: text(browser, "mode-chip") == "MANUAL", timeout=5, what="the page showing manual")


def test_a_refused_command_shows_its_reason_on_the_page(page):
    browser, robot, _ = page
    browser.js("document.getElementById('speed').value = '5000'")
    browser.click("#btn-speed")
    wait_for(lambda: browser.js("!document.getElementById('error').hidden"), timeout=5, what="the error banner")
    assert "cmd_servo_speed: field 'speed': 5000 is greater than the maximum of 511" in text(browser, "error-text")
    assert robot.drain("cmd_servo_speed") == []
    browser.js("document.getElementById('speed').value = '300'")
    browser.click("#btn-speed")
    assert robot.next("cmd_servo_speed")["speed"] == 300


def shot_of(browser, selector: str) -> bytes:
    """A PNG of one element as the page draws it."""
    r = browser.js(f"(() => {{ const r = document.querySelector({json.dumps(selector)}).getBoundingClientRect(); "
                   "return {x: r.x, y: r.y, width: r.width, height: r.height}; })()")
    data = browser.call("Page.captureScreenshot", session=True, format="png", clip={**r, "scale": 1})["data"]
    return base64.b64decode(data)


def test_o_turns_the_obstacle_gait_on_and_off_and_the_page_shows_the_gait_in_force(page, tmp_path_factory):
    browser, robot, _ = page

    def gait(seq, auto, on):  # the edge's mode message with the gait in force
        robot.put("mode", {"stamp_ns": 100 + seq, "seq": seq, "auto": auto, "stopped": False, "reason": "test",
                           "obstacle_gait": on})
    mode(robot, 40, False, False, "an edge that does not say the gait")
    wait_for(lambda: text(browser, "gait-in-force") == "not reported by this edge", timeout=5, what="no gait reported")
    gait(41, False, False)
    wait_for(lambda: text(browser, "gait-in-force") == "off", timeout=5, what="the gait off on the page")
    off_png = shot_of(browser, "#btn-obstacle")
    robot.drain("cmd_obstacle_gait")
    browser.key("keyDown", "o")
    browser.key("keyUp", "o")
    asked = robot.next("cmd_obstacle_gait")
    assert schemas.validate("cmd_obstacle_gait", asked) == asked
    assert (asked["engaged"], asked["source"]) == (True, "console")
    assert text(browser, "gait-in-force") == "off"          # until the edge says the motor unit has it
    gait(42, False, True)
    wait_for(lambda: text(browser, "gait-in-force") == "ON (feet lift high)", timeout=5, what="the gait on on the page")
    assert browser.js("document.getElementById('btn-obstacle').classList.contains('on')")
    on_png = shot_of(browser, "#btn-obstacle")
    assert on_png[:8] == off_png[:8] == b"\x89PNG\r\n\x1a\n" and on_png != off_png, "the button looks the same on and off"
    browser.screenshot(tmp_path_factory.getbasetemp() / "obstacle-gait.png")
    browser.click("#btn-obstacle")                          # the button turns it off again
    assert robot.next("cmd_obstacle_gait")["engaged"] is False
    gait(43, True, True)                                    # in auto the brain commands it: the page sends nothing
    wait_for(lambda: browser.js("document.getElementById('btn-obstacle').disabled"), timeout=5,
             what="the button off in auto")
    browser.key("keyDown", "o")
    browser.key("keyUp", "o")
    time.sleep(0.3)
    assert robot.drain("cmd_obstacle_gait") == []
    assert "the brain commands the obstacle gait" in text(browser, "drive-hint")
    gait(44, False, False)
    wait_for(lambda: text(browser, "mode-chip") == "MANUAL", timeout=5, what="the page back in manual")
