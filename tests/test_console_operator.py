"""The operator station of issue 15 in Debian's chromium (driven as in test_console_browser.py):
the parameters page against a real `hexwire brain` process (the parameters in force, a change
applied, one refused by the console's schema check and one by the brain itself, each with its
reason, and the step response from `hexwire tune analyse` with the warning naming each limit of
`hexwire tune suggest` the gains in force miss, after a change on the page and after one made
elsewhere, as `hexwire tune suggest --apply` makes it); a simulated gamepad (navigator.getGamepads
overridden in the page) driving through the same server path as the keys, its deadzone, release
and disconnect stopping, B engaging the latch; the charts taking every reading at >= 10 Hz with
null readings as gaps while the page keeps its frame rate; and the node chips going grey with
"last seen" within 3 s of a node process killed, the mode unknown without the edge. Screenshots
params.png, gamepad.png, charts-mock.png, chips.png in the test session's base folder."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from hexwire.brain import params as brain_params
from hexwire.ops.tune.cli import apply as tune_apply

from console_helpers import MAZES, Robotside, ServedConsole, ranges
from live_console import live_console
from test_console_browser import CHROMIUM, Browser, text
from test_stop_latch import STILL_M
from zenoh_helpers import use_private_hub, wait_for

HOLD_TOKEN = ("import sys, time\nfrom hexwire import schemas\nfrom hexwire.zsession import open_session\n"
              "s = open_session()\nt = s.liveliness().declare_token(schemas.key('alive', 'hex1', role=sys.argv[1], id='proc'))\n"
              "print('up', flush=True)\ntime.sleep(600)\n")
PAD = """(() => {
  window.__pad = { id: "test pad (standard)", index: 0, connected: true, mapping: "standard", timestamp: 0,
                   axes: [0, 0, 0, 0], buttons: Array.from({ length: 17 }, () => ({ pressed: false, touched: false, value: 0 })) };
  window.__pads = [window.__pad];
  Object.defineProperty(navigator, "getGamepads", { configurable: true, value: () => window.__pads });
  return true;
})()"""


def axes(browser, *values) -> None:
    browser.js(f"window.__pad.axes = {json.dumps(list(values))}")


def click(browser, selector: str) -> None:
    """A real mouse click, on the element scrolled into view first (a click outside the viewport hits nothing)."""
    browser.js(f"document.querySelector({json.dumps(selector)}).scrollIntoView({{block: 'center'}})")
    browser.click(selector)


def shot(browser, path, element_id: str | None = None) -> None:
    if element_id:
        browser.js(f"document.getElementById({json.dumps(element_id)}).scrollIntoView()")
        time.sleep(0.3)
    browser.screenshot(path)


@pytest.fixture(scope="module")
def station(tmp_path_factory):
    if not os.path.exists(CHROMIUM):
        pytest.fail(f"{CHROMIUM} is missing: `make setup` installs the Debian package chromium")
    with pytest.MonkeyPatch.context() as mp:
        use_private_hub(mp)
        robot = Robotside(stream=True)
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        brain = subprocess.Popen([sys.executable, "-m", "hexwire.cli", "brain", "--robot", "hex1"], env=env,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        edge = subprocess.Popen([sys.executable, "-c", HOLD_TOKEN, "edge"], env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.DEVNULL, text=True)
        served = ServedConsole(maze=str(MAZES / "l-turn.maze"))
        browser = None
        try:
            assert edge.stdout.readline().strip() == "up"
            wait_for(lambda: {"console", "edge", "brain"} <= set(served.console.hub.alive_view()), timeout=20,
                     what="the liveliness tokens of console, edge and brain")
            robot.put("mode", {"stamp_ns": 1, "seq": 0, "auto": False, "stopped": False, "reason": "start: manual until asked"})
            robot.put("sensor_ranges", ranges(0))
            wait_for(lambda: "sensor_ranges" in served.console.hub.latest, what="the console got the ranges")
            browser = Browser(tmp_path_factory.mktemp("chromium-profile"))
            browser.call("Page.navigate", session=True, url=served.url)
            wait_for(lambda: browser.js("document.readyState") == "complete" and text(browser, "link") == "connected",
                     timeout=15, what="the page connected")
            yield browser, robot, served, {"brain": brain, "edge": edge}, tmp_path_factory.getbasetemp()
        finally:
            if browser:
                browser.close()
            for p in (brain, edge):
                if p.poll() is None:
                    p.send_signal(signal.SIGTERM)
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
            served.close()
            robot.close()


HOT_HEADING_KP = 1.5   # on the goldens' model the heading loop overshoots far past 10 % with it (stable: at 2 it is not)


def warning_lines(browser) -> list[str]:
    """The lines of the page's tune warning naming a loop (none while it is hidden)."""
    return browser.js("(() => { const w = document.getElementById('tune-warning'); return w.hidden ? [] : "
                      "[...w.querySelectorAll('div[id^=tune-warning-]')].map((d) => d.textContent); })()")


def expected_warning(served) -> list[str]:
    """What the page must warn about: the loops whose figures miss a limit, as /api/tune (tune) says."""
    status, _, body = served.get("/api/tune", timeout=70)
    figures = json.loads(body)["figures"]
    assert status == 200, body
    return [f"{loop} loop: " + "; ".join(figures[loop]["misses"].values())
            for loop in ("offset", "heading") if figures[loop]["misses"]]


def param(browser, group: str, field: str):
    return browser.js(f"document.getElementById('param-{group}-{field}')?.value ?? null")


def set_param(browser, group: str, field: str, value: str) -> None:
    browser.js(f"(() => {{ const el = document.getElementById('param-{group}-{field}'); el.value = {json.dumps(value)}; "
               "el.dispatchEvent(new Event('input')); })()")


def test_the_parameters_page_applies_a_change_and_shows_both_kinds_of_refusal(station):
    browser, _, served, _, shots = station
    shipped_kp = f"{brain_params.load()['offset_pid']['kp']:g}"
    wait_for(lambda: param(browser, "offset_pid", "kp") == shipped_kp, timeout=10, what="the parameters in force on the page")
    assert text(browser, "params-status") == "the parameters in force"
    # the schema's ranges beside each field
    assert browser.js("document.getElementById('param-offset_pid-out_limit').closest('tr').querySelector('.range').textContent") == "0 < x ≤ 1"
    assert browser.js("document.getElementById('param-motion-max_observe_frames').max") == "100"
    wait_for(lambda: text(browser, "tune-offset-stable") == "yes", timeout=60, what="the step response of the gains in force")
    # the warning says what tune says the gains in force miss of `hexwire tune suggest`'s limits (none: no warning)
    assert warning_lines(browser) == expected_warning(served)
    assert text(browser, "tune-target").startswith("limits (hexwire tune suggest's): overshoot ≤ 10 %")

    set_param(browser, "offset_pid", "kp", "1.5")
    click(browser, "#btn-params-apply")
    wait_for(lambda: text(browser, "params-status").startswith("applied"), timeout=10,
             what=f"the change applied (the page says {text(browser, 'params-status')!r})")
    assert text(browser, "params-status") == "applied: offset_pid.kp = 1.5"
    status, in_force = served.console.params()
    assert status == "ok" and in_force["offset_pid"]["kp"] == 1.5, in_force
    wait_for(lambda: "kp 1.5 " in (browser.js("document.getElementById('tune').textContent") or ""), timeout=60,
             what="the step response of the new gains")
    assert warning_lines(browser) == expected_warning(served)

    # gains changed live elsewhere (`hexwire tune suggest --apply`'s query): the page learns it from the
    # console's prober, reloads the fields and warns about the hot heading loop, its figures in red
    ok, answer = tune_apply({"stamp_ns": 1, "seq": 0, "heading_pid": {"kp": HOT_HEADING_KP}}, "hex1", None)
    assert ok, answer
    # (the shipped gains may miss a limit too: the page's warning is the hot gains' once it has them)
    wait_for(lambda: param(browser, "heading_pid", "kp") == str(HOT_HEADING_KP)
             and warning_lines(browser) == expected_warning(served), timeout=60,
             what=f"the warning about heading kp {HOT_HEADING_KP} (the page shows {warning_lines(browser)})")
    heading = [line for line in warning_lines(browser) if line.startswith("heading loop: ")][0]
    assert "overshoot" in heading and "> 10 %" in heading, heading
    assert browser.js("document.getElementById('tune-heading-overshoot_pct').className") == "missed"
    assert param(browser, "heading_pid", "kp") == str(HOT_HEADING_KP)
    assert text(browser, "params-status") == "the gains in force changed elsewhere: reloaded"

    set_param(browser, "offset_pid", "kp", "-1")  # beyond the schema's range: the console refuses, nothing is sent
    click(browser, "#btn-params-apply")
    wait_for(lambda: text(browser, "params-status").startswith("refused"), timeout=10, what="the refusal")
    assert text(browser, "params-status") == \
        "refused by the console: params_brain: field 'offset_pid.kp': -1 is less than the minimum of 0"

    set_param(browser, "offset_pid", "kp", "1.5")
    set_param(browser, "thresholds", "lidar_stop_m", "0.8")  # within its range, but not below front_wall_m: the brain refuses
    click(browser, "#btn-params-apply")
    wait_for(lambda: "by the brain" in text(browser, "params-status"), timeout=10, what="the brain's refusal")
    assert text(browser, "params-status") == ("refused by the brain: params: field 'thresholds.lidar_stop_m': 0.8 must be "
                                              "below thresholds.front_wall_m (0.7)")
    status, in_force = served.console.params()
    assert in_force["thresholds"]["lidar_stop_m"] == 0.2 and in_force["offset_pid"]["kp"] == 1.5
    shot(browser, shots / "params.png", "params-box")
    click(browser, "#btn-params-load")
    wait_for(lambda: param(browser, "thresholds", "lidar_stop_m") == "0.2", timeout=10, what="the parameters reloaded")


def walks_for(robot, seconds: float) -> list[dict]:
    time.sleep(seconds)
    return robot.drain("cmd_walk")


def test_a_gamepad_drives_through_the_server_and_release_and_disconnect_stop(station):
    browser, robot, _, _, shots = station
    browser.js("window.scrollTo(0, 0)")
    assert browser.js(PAD)
    wait_for(lambda: "test pad" in text(browser, "gamepad"), timeout=5, what="the page seeing the gamepad")
    robot.drain("cmd_walk")

    axes(browser, 0.05, -0.1, 0.12, 0)  # inside the deadzone: nothing
    assert walks_for(robot, 0.5) == []

    axes(browser, 0, -1, 0, 0)  # left stick full forward: x = command size 0.5, repeated every 100 ms
    walks = walks_for(robot, 0.7)
    assert len(walks) >= 5, f"{len(walks)} walks in 0.7 s: not repeated every 100 ms"
    assert all((w["x"], w["y"], w["rotation"], w["source"]) == (0.5, 0, 0, "console") for w in walks), walks
    shot(browser, shots / "gamepad.png")

    axes(browser, 0, 0, 0, 0)  # released: one zero walk, then nothing
    time.sleep(0.4)
    walks = robot.drain("cmd_walk")
    assert walks and (walks[-1]["x"], walks[-1]["y"], walks[-1]["rotation"]) == (0, 0, 0), walks
    assert walks_for(robot, 0.4) == [], "walk commands went on after the stick was released"

    axes(browser, -1, 0, 1, 0)  # left stick left, right stick right: y left, rotation clockwise
    wait_for(lambda: any((w["y"], w["rotation"]) == (0.5, -0.5) for w in robot.drain("cmd_walk")), timeout=3,
             what="a walk left while turning clockwise")
    browser.js("window.__pads = []")  # the pad disconnects while it drives
    time.sleep(0.4)
    walks = robot.drain("cmd_walk")
    assert walks and (walks[-1]["x"], walks[-1]["y"], walks[-1]["rotation"]) == (0, 0, 0), walks
    assert walks_for(robot, 0.4) == [], "walk commands went on after the gamepad disconnected"
    assert "disconnected" in text(browser, "gamepad")

    browser.js("window.__pads = [window.__pad]; window.__pad.axes = [0, 0, 0, 0]")
    robot.drain("cmd_stop")
    browser.js("window.__pad.buttons[1] = { pressed: true, touched: true, value: 1 }")  # B: the latched Stop
    stop = robot.next("cmd_stop")
    assert (stop["engaged"], stop["source"]) == (True, "console")
    browser.js("window.__pad.buttons[1] = { pressed: false, touched: false, value: 0 }")
    robot.put("mode", {"stamp_ns": 50, "seq": 50, "auto": False, "stopped": True, "reason": "Stop engaged by the console"})
    wait_for(lambda: text(browser, "stopped-title") == "STOPPED", timeout=5, what="the latch on the page")
    axes(browser, 0, -1, 0, 0)  # latched: the stick does nothing and the page says why
    assert walks_for(robot, 0.5) == []
    assert "ignored, the Stop is engaged" in text(browser, "gamepad")
    axes(browser, 0, 0, 0, 0)
    click(browser, "#btn-release")
    assert robot.next("cmd_stop")["engaged"] is False
    robot.put("mode", {"stamp_ns": 51, "seq": 51, "auto": False, "stopped": False, "reason": "Stop released"})
    wait_for(lambda: browser.js("document.getElementById('stopped').hidden"), timeout=5, what="the banner gone")


def test_the_charts_take_every_reading_at_10_hz_with_gaps_for_null_and_keep_the_frame_rate(station):
    browser, robot, _, _, shots = station
    halt = threading.Event()

    def publish():
        seq = 100
        while not halt.is_set():
            stamp = 40_000_000 * seq  # 25 Hz of robot time
            robot.put("sensor_ranges", ranges(seq, stamp_ns=stamp, ir_fl=0.3 + 0.2 * ((seq % 50) / 50),
                                              lidar=None if seq % 25 < 5 else 0.01 if seq % 25 < 8 else 1.0))
            if seq % 25 == 0:
                robot.put("edge_stats", {"stamp_ns": stamp, "seq": seq, "frames": seq, "parity_failures": 0,
                                         "fails": 0, "retries": 0, "dropped_commands": 0,
                                         "poll_hz": {"motor": 20.0, "sensor": 40.0}, "bus_use": {"motor": 0.1, "sensor": 0.2}})
            seq += 1
            halt.wait(0.04)
    thread = threading.Thread(target=publish, daemon=True)
    thread.start()
    try:
        browser.js("document.getElementById('charts-box').scrollIntoView()")
        time.sleep(1.0)
        n0 = browser.js("hexwireCharts.charts.ranges.cols[0].length")
        fps = browser.js("new Promise((done) => { let n = 0; const t0 = performance.now(); const f = () => { n++; "
                         "if (performance.now() - t0 < 2000) requestAnimationFrame(f); else done(n / ((performance.now() - t0) / 1000)); }; "
                         "requestAnimationFrame(f); })")
        n1 = browser.js("hexwireCharts.charts.ranges.cols[0].length")
        rate = browser.js("hexwireCharts.state.rate")
        shot(browser, shots / "charts-mock.png")
    finally:
        halt.set()
        thread.join(2)
    print(f"charts: {n1 - n0} range readings in about 2 s, {rate:.1f} redraws/s, the page at {fps:.0f} frames/s")
    assert n1 - n0 >= 20, f"{n1 - n0} readings charted in 2 s: under 10 Hz"
    assert rate >= 9, f"the charts redraw {rate:.1f} times a second"
    assert fps >= 30, f"the page draws {fps:.0f} frames a second while the charts update"
    lidar = browser.js("hexwireCharts.charts.ranges.cols[6].slice(-100)")
    assert None in lidar and 1.0 in lidar and 0 not in lidar, "a null LIDAR reading must be a gap, never a zero"
    assert 0.01 not in lidar, "the LIDAR's no-echo value (robot.json sensors.lidar no_return_cm) must be a gap"
    poll = browser.js("hexwireCharts.charts.poll.cols[2].slice(-3)")
    assert poll and all(v == 40.0 for v in poll), poll
    # Pause freezes the window while readings keep coming; the slider scrolls back
    click(browser, "#btn-pause")
    assert text(browser, "btn-pause") == "Resume"
    assert browser.js("!document.getElementById('scroll-label').hidden")
    click(browser, "#btn-pause")


def test_chips_grey_within_3_s_of_a_node_killed_and_the_mode_unknown_without_the_edge(station):
    browser, _, served, procs, shots = station
    browser.js("window.scrollTo(0, 0)")
    wait_for(lambda: text(browser, "node-brain") == "brain" and text(browser, "node-edge") == "edge", timeout=5,
             what="brain and edge chips green")
    assert text(browser, "mode-chip") == "MANUAL"
    killed = time.monotonic()
    procs["brain"].send_signal(signal.SIGKILL)
    procs["edge"].send_signal(signal.SIGKILL)
    wait_for(lambda: "last seen" in (text(browser, "node-brain") or "") and "last seen" in (text(browser, "node-edge") or ""),
             timeout=3, interval=0.05, what="the brain and edge chips grey with last seen")
    took = time.monotonic() - killed
    assert browser.js("document.getElementById('node-brain').classList.contains('gone')")
    assert browser.js("document.getElementById('node-edge').classList.contains('gone')")
    wait_for(lambda: text(browser, "mode-chip") == "mode unknown (edge gone)", timeout=1, what="the mode unknown")
    print(f"chips grey {took:.2f} s after the kill")
    time.sleep(2.2)
    assert "last seen 2 s ago" in text(browser, "node-brain") or "last seen 3 s ago" in text(browser, "node-brain")
    assert "edge was last seen" in text(browser, "mode-reason")
    shot(browser, shots / "chips.png")


def test_on_a_real_run_the_gamepad_walks_the_robot_the_charts_follow_and_release_stops_it(tmp_path, tmp_path_factory, monkeypatch):
    """`hexwire run` in the corridor: the simulated gamepad walks the simulated robot (its truth
    moves), the range and bus charts take the readings while it walks; the stick released, the
    body is still within 1 s of the robot's time; in auto the regulation charts fill from the brain."""
    shots = tmp_path_factory.getbasetemp()
    with live_console(tmp_path, monkeypatch, "--maze", str(MAZES / "corridor.maze")) as live:
        browser, watcher = live.browser, live.watcher
        wait_for(lambda: text(browser, "mode-chip") == "MANUAL", timeout=10, what="manual mode on the page")
        assert browser.js(PAD)
        wait_for(lambda: "test pad" in text(browser, "gamepad"), timeout=5, what="the page seeing the gamepad")
        browser.js("document.getElementById('charts-box').scrollIntoView()")
        n0 = browser.js("hexwireCharts.charts.ranges.cols[0].length")
        pushed = time.monotonic()
        axes(browser, 0, -1, 0, 0)
        wait_for(lambda: watcher.moved_since(pushed) > 0.03, timeout=15, what="the robot walking on the gamepad")
        time.sleep(1.0)
        n1 = browser.js("hexwireCharts.charts.ranges.cols[0].length")
        walked_s = time.monotonic() - pushed
        shot(browser, shots / "charts-walking.png")
        assert (n1 - n0) / walked_s >= 10, f"{n1 - n0} range readings charted in {walked_s:.1f} s while walking"
        assert browser.js("hexwireCharts.charts.bus.cols[0].length") >= 1
        released = time.monotonic()
        axes(browser, 0, 0, 0, 0)
        # the release reaches the edge through the page's gamepad loop, the console and zenoh, and the
        # gait ends the step it is in: still from 1 s of the robot's time on, to 2 s
        wait_for(lambda: watcher.robot_time_since(released) >= 2.0, timeout=10, what="2 s of the robot's time")
        assert watcher.moved_after(released, 1.0) < STILL_M, "the robot moved on after the stick was released"

        click(browser, "#btn-auto")  # the brain walks the corridor: the regulation charts fill
        wait_for(lambda: browser.js("hexwireCharts.charts.errors.cols[0].length") >= 20, timeout=40,
                 what="regulation on the charts while the brain walks")
        time.sleep(2.0)
        shot(browser, shots / "charts-auto.png", "charts-box")
        terms = browser.js("hexwireCharts.charts.terms.cols[1].filter((v) => v !== null).length")
        assert terms >= 10, f"{terms} offset p terms charted"


def test_with_three_robots_the_picker_lists_them_and_switching_shows_and_drives_the_other(tmp_path, tmp_path_factory, monkeypatch):
    """`hexwire run --robots 3`: three simulators, edges and brains (hex1..hex3), one recorder, one
    console. The page's picker lists the three; choosing hex2 puts it in the URL, the page shows
    hex2's telemetry, and W on the page walks hex2 (its truth moves) while hex1 stands still."""
    from hexwire import payload, schemas

    shots = tmp_path_factory.getbasetemp()
    truth: dict[str, list[tuple[float, tuple]]] = {"hex1": [], "hex2": [], "hex3": []}

    def keep(robot):
        def callback(sample):
            m = payload.decode("sim_truth", sample.payload.to_bytes())
            truth[robot].append((time.monotonic(), (m["x"], m["y"], m["heading"])))
        return callback

    def moved_since(robot, t0):
        poses = [p for t, p in list(truth[robot]) if t >= t0]
        return max((max(abs(a - b) for a, b in zip(p, poses[0])) for p in poses), default=0.0)

    with live_console(tmp_path, monkeypatch, "--robots", "3", "--maze", str(MAZES / "corridor.maze"), watch=False) as live:
        browser = live.browser
        assert "robots hex1, hex2, hex3" in live.line, live.line
        subs = [live.session.declare_subscriber(schemas.key("sim_truth", r), keep(r)) for r in truth]
        wait_for(lambda: browser.js("[...document.querySelectorAll('#robot-pick option')].map((o) => o.value)") ==
                 ["hex1", "hex2", "hex3"], timeout=10, what="the picker listing three robots")
        assert browser.js("document.getElementById('robot-pick').value") == "hex1"
        assert text(browser, "robot") == "hex1"
        wait_for(lambda: browser.js("document.querySelectorAll('#walls line').length") > 0, timeout=5, what="the maze drawn")
        shot(browser, shots / "robots-hex1.png")

        browser.js("(() => { const p = document.getElementById('robot-pick'); p.value = 'hex2'; "
                   "p.dispatchEvent(new Event('change')); })()")
        wait_for(lambda: browser.js("location.search") == "?robot=hex2" and browser.js("document.readyState") == "complete",
                 timeout=10, what="the page of hex2")
        wait_for(lambda: text(browser, "robot") == "hex2" and text(browser, "link") == "connected", timeout=10,
                 what="the page showing hex2")
        wait_for(lambda: text(browser, "mode-chip") == "MANUAL", timeout=10, what="hex2's mode on the page")
        wait_for(lambda: (text(browser, "range-ir_down") or "—") != "—", timeout=10, what="hex2's ranges on the page")
        assert browser.js("document.getElementById('robot-pick').value") == "hex2"
        wait_for(lambda: truth["hex1"] and truth["hex2"], timeout=10, what="truth of hex1 and hex2")

        # the robots settle after standing up (a started simulator moves its body for a moment)
        wait_for(lambda: all(moved_since(r, time.monotonic() - 1.0) < STILL_M for r in truth), timeout=20,
                 what="the three robots standing still")
        pressed = time.monotonic()
        browser.key("keyDown", "w")
        wait_for(lambda: moved_since("hex2", pressed) > 0.03, timeout=15, what="hex2 walking on the page's W")
        browser.key("keyUp", "w")
        walked = moved_since("hex2", pressed)
        for other in ("hex1", "hex3"):  # a walk moves a body by centimetres; the others stay within a hair
            assert moved_since(other, pressed) < 0.1 * walked, f"{other} moved: the page drove the wrong robot"
        time.sleep(1.0)  # the walk has ended; the page shows hex2's pose, not hex1's

        def page_x():
            shown = text(browser, "truth") or ""
            return float(shown.split()[1]) if shown.startswith("x ") else None
        x2, x1 = truth["hex2"][-1][1][0], truth["hex1"][-1][1][0]
        assert abs(x2 - x1) > 0.02, (x1, x2)

        def shows_hex2():  # against the newest truth of each: on a busy machine hex2 may still be finishing its step
            px, now2, now1 = page_x(), truth["hex2"][-1][1][0], truth["hex1"][-1][1][0]
            return px is not None and abs(px - now2) < 0.005 and abs(px - now1) > 0.01
        wait_for(shows_hex2, timeout=10, what=f"hex2's x {x2:.3f} on the page (hex1 is at {x1:.3f})")
        assert browser.js("document.querySelectorAll('#walls line').length") > 0, "hex2's page drew no maze"
        shot(browser, shots / "robots-hex2.png")
        for sub in subs:
            sub.undeclare()
