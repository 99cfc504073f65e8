"""Auto after manual driving, as an operator does it (issue 16): a real `hexwire run` in the l-turn
maze (the training maze took two minutes of wall clock; l-turn has the same start along a corridor
with walls close on both sides), its console in Debian's chromium. W on the page walks the robot a few seconds, Q turns it
off the grid, then Auto on the page: the brain squares up where it stands and leaves the maze with
no collision (the simulator's truth). Screenshots auto-manual.png and auto-exited.png."""

from __future__ import annotations

import time

from console_helpers import MAZES
from live_console import live_console
from test_console_browser import text
from test_stop_latch import STILL_M
from zenoh_helpers import wait_for

EXIT_TIMEOUT_S = 360.0   # real seconds: `hexwire run` runs the simulator on the wall clock


def hold(browser, key: str, seconds: float) -> None:
    browser.key("keyDown", key)
    time.sleep(seconds)
    browser.key("keyUp", key)


def test_auto_after_driving_and_turning_by_hand_leaves_the_maze_without_a_collision(tmp_path, monkeypatch):
    with live_console(tmp_path, monkeypatch, "--maze", str(MAZES / "l-turn.maze")) as live:
        browser, watcher = live.browser, live.watcher
        wait_for(lambda: text(browser, "mode-chip") == "MANUAL", timeout=10, what="manual mode on the page")
        wait_for(lambda: watcher.moved_since(time.monotonic() - 1.0) < STILL_M, timeout=30,
                 what="the robot standing still after standing up")
        start = watcher.truth[-1][1]

        hold(browser, "w", 4.0)      # forward along the start corridor
        hold(browser, "q", 5.5)      # and about a quarter turn: the robot stands off the grid, facing elsewhere
        time.sleep(1.0)
        manual = watcher.truth[-1][1]
        moved = max(abs(manual["x"] - start["x"]), abs(manual["y"] - start["y"]))
        turned = abs(manual["heading"] - start["heading"])
        print(f"manual: moved {moved:.3f} m, turned {turned:.2f} rad")
        assert moved > 0.03 and turned > 1.0, f"the keys moved the robot {moved:.3f} m and turned it {turned:.2f} rad"
        assert manual["collisions"] == start["collisions"] == 0, "the manual driving itself touched a wall"
        browser.screenshot(tmp_path / "auto-manual.png")

        browser.click("#btn-auto")
        wait_for(lambda: watcher.modes and watcher.modes[-1][1]["auto"], timeout=10, what="auto mode")
        began = time.monotonic()
        try:
            wait_for(lambda: watcher.truth[-1][1]["exited"] or watcher.truth[-1][1]["collisions"]
                     or live.proc.poll() is not None, timeout=EXIT_TIMEOUT_S, interval=0.2, what="the robot out of the maze")
        finally:
            browser.screenshot(tmp_path / "auto-exited.png")
        end = watcher.truth[-1][1]
        print(f"out {time.monotonic() - began:.0f} s after Auto, {end['collisions']} collisions, "
              f"last decision: {text(browser, 'decision')!r}")
        assert end["collisions"] == 0, f"{end['collisions']} collisions after Auto (last decision {text(browser, 'decision')!r})"
        assert end["exited"]
