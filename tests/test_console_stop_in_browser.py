"""The console's Stop as an operator uses it: the page of a real `hexwire run` (simulator, edge,
brain, recorder, console on a private zenoh hub) in Debian's chromium. Auto on the page, the brain
walks; Space on the page engages the Stop: no body motion from 0.6 s after it (the simulator's
truth) though walks from the brain keep coming, and the page shows the latch; Release on the page
keeps the robot still."""

from __future__ import annotations

import time

from console_helpers import MAZES
from live_console import live_console
from test_console_browser import text
from test_stop_latch import BOUND_S, STILL_M, Commander
from zenoh_helpers import wait_for


def test_space_on_the_page_stops_the_brain_driven_robot_and_release_keeps_it_still(tmp_path, monkeypatch):
    commanders = []
    with live_console(tmp_path, monkeypatch, "--maze", str(MAZES / "corridor.maze"), commanders=commanders) as live:
        browser, watcher, session = live.browser, live.watcher, live.session
        browser.click("#btn-auto")
        wait_for(lambda: watcher.modes and watcher.modes[-1][1]["auto"], timeout=10, what="auto mode")
        wait_for(lambda: watcher.moved_since(0.0) > 0.03, timeout=40, what="the brain walking in auto")
        brain_like = Commander(session, "brain")  # a brain that keeps commanding through the Stop
        commanders.append(brain_like)
        brain_like.start()

        pressed = time.monotonic()
        browser.key("keyDown", " ")
        browser.key("keyUp", " ")
        wait_for(lambda: watcher.confirmed(True, pressed), timeout=5, what="the edge confirming the latch")
        t_stop = watcher.confirmed(True, pressed)
        wait_for(lambda: browser.js("!document.getElementById('stopped').hidden") is True, timeout=5,
                 what="the STOPPED banner")
        time.sleep(BOUND_S + 1.5)
        moved = watcher.moved_since(t_stop + BOUND_S)
        print(f"body motion ended {watcher.last_motion(t_stop):.3f} s after the page's Stop")
        assert moved < STILL_M, f"the body moved {moved:.4f} after {BOUND_S} s from the page's Stop"
        assert "Stop engaged by the console" in text(browser, "stopped-reason")
        browser.screenshot(tmp_path / "stopped.png")

        released = time.monotonic()
        browser.click("#btn-release")
        wait_for(lambda: watcher.confirmed(False, released), timeout=5, what="the edge confirming the release")
        t_release = watcher.confirmed(False, released)
        wait_for(lambda: browser.js("document.getElementById('stopped').hidden") is True, timeout=5,
                 what="the banner gone")
        time.sleep(2.0)  # the brain-like commander goes on; in manual mode it is not obeyed
        assert watcher.moved_since(t_release) < STILL_M, "the robot moved after Release without a manual command"
        assert text(browser, "mode-chip") == "MANUAL"
        browser.screenshot(tmp_path / "released.png")
