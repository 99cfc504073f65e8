"""A real `hexwire run` (simulator, edge, brain, recorder, console on a private zenoh hub) with its
console page open in Debian's chromium: what the browser tests of the whole stack start with."""

from __future__ import annotations

import contextlib
import os
import re
import subprocess
import sys
from dataclasses import dataclass

import pytest

from hexwire.sim.firmware import host_lib_dir
from hexwire.zsession import open_session

from test_console_browser import CHROMIUM, Browser, text
from test_stop_latch import Watcher, shut_down
from zenoh_helpers import free_port, wait_for

URL = re.compile(r"(http://127\.0\.0\.1:\d+/)")


@dataclass
class LiveConsole:
    proc: subprocess.Popen
    session: object
    watcher: Watcher
    browser: Browser
    url: str
    line: str                # the first line `hexwire run` printed (the console's address)
    out: str = ""            # after the stack stopped: the rest of its stdout and its stderr
    err: str = ""


@contextlib.contextmanager
def live_console(tmp_path, monkeypatch, *run_args: str, watch: bool = True, commanders: list | None = None):
    """Start `hexwire run *run_args` (a private hub, a free console port, recordings under tmp_path),
    open the console in chromium and wait until the page is connected (and, with watch, the
    simulator's truth arrives). On leaving: the browser closed, the commanders halted, the stack
    stopped with SIGTERM, and its exit code checked to be 0."""
    if not os.path.exists(CHROMIUM):
        pytest.fail(f"{CHROMIUM} is missing: `make setup` installs the Debian package chromium")
    if not (host_lib_dir() / "libmotor.so").exists():
        pytest.fail("the firmware host libraries are missing: run `make host-libs` first")
    monkeypatch.setenv("HEXWIRE_ZENOH_PORT", str(free_port()))
    proc = subprocess.Popen([sys.executable, "-m", "hexwire.cli", "run", *run_args, "--port", str(free_port()),
                             "--record-dir", str(tmp_path / "rec")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))
    session = watcher = browser = live = None
    commanders = commanders if commanders is not None else []
    try:
        line = proc.stdout.readline()
        found = URL.search(line)
        assert found, f"hexwire run did not come up: {line!r}"
        session = open_session()
        watcher = Watcher(session) if watch else None
        browser = Browser(tmp_path / "profile")
        browser.call("Page.navigate", session=True, url=found[1])
        wait_for(lambda: browser.js("document.readyState") == "complete" and text(browser, "link") == "connected",
                 timeout=15, what="the page connected")
        if watcher:
            wait_for(lambda: watcher.truth, timeout=10, what="the simulator's truth")
        live = LiveConsole(proc, session, watcher, browser, found[1], line)
        yield live
    finally:
        if browser:
            browser.close()
        code, err = shut_down(proc, session, watcher, commanders)
        if live is not None:
            live.err = err
    assert code == 0, err[-3000:]
