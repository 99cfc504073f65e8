"""The latched Stop end to end, with the real processes of `hexwire run` on a private zenoh hub: in
Auto, with the brain walking and commanders that keep commanding, `hexwire stop` stops the robot
(no body motion from 0.6 s after the stop, by the simulator's truth), and after `hexwire stop
--release` it stays still until a manual command."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

from hexwire import payload, schemas
from hexwire.sim.firmware import host_lib_dir
from hexwire.zsession import open_session

from console_helpers import MAZES
from zenoh_helpers import free_port, wait_for

URL = re.compile(r"http://127\.0\.0\.1:(\d+)/")
STILL_M = 1e-4      # a pose that changes by less than this is not moving
BOUND_S = 0.6


def _spread(poses: list[tuple[float, float, float]]) -> float:
    """The largest change of any pose coordinate from the first pose (0 for fewer than two)."""
    if len(poses) < 2:
        return 0.0
    return max(max(abs(a - b) for a, b in zip(p, poses[0])) for p in poses)


class Watcher:
    """The simulator's truth and the edge's mode messages, with their receive times."""

    def __init__(self, session):
        self.truth: list[tuple[float, dict]] = []
        self.modes: list[tuple[float, dict]] = []
        self.lock = threading.Lock()
        self._subs = [session.declare_subscriber(schemas.key("sim_truth", "hex1"), self._keep(self.truth, "sim_truth")),
                      session.declare_subscriber(schemas.key("mode", "hex1"), self._keep(self.modes, "mode"))]

    def _keep(self, into, name):
        def callback(sample):
            msg = payload.decode(name, sample.payload.to_bytes())
            with self.lock:
                into.append((time.monotonic(), msg))
        return callback

    def pose(self, m: dict) -> tuple[float, float, float]:
        return m["x"], m["y"], m["heading"]

    def moved_since(self, t0: float) -> float:
        with self.lock:
            poses = [self.pose(m) for t, m in self.truth if t >= t0]
        return _spread(poses)

    def moved_after(self, t0: float, after_s: float) -> float:
        """How far the robot moved from after_s of the robot's own time past t0 on: from the
        simulated stamp of the first truth that came after t0 (what the simulator had reached when
        a command sent at t0 found it; behind real time on a busy machine, so a receive-time bound
        would judge the world's past)."""
        with self.lock:
            first = next((m["stamp_ns"] for t, m in self.truth if t >= t0), None)
            poses = [] if first is None else [self.pose(m) for _, m in self.truth
                                              if m["stamp_ns"] >= first + after_s * 1e9]
        return _spread(poses)

    def robot_time_since(self, t0: float) -> float:
        """Simulated seconds from the first truth that came after t0 to the newest."""
        with self.lock:
            after = [m["stamp_ns"] for t, m in self.truth if t >= t0]
        return (after[-1] - after[0]) / 1e9 if after else 0.0

    def last_motion(self, t0: float) -> float:
        """Seconds from t0 to the last truth sample whose pose differs from the one before it."""
        with self.lock:
            samples = [(t, self.pose(m)) for t, m in self.truth if t >= t0 - 0.1]
        last = t0
        for (_, a), (t, b) in zip(samples, samples[1:]):
            if max(abs(x - y) for x, y in zip(a, b)) >= STILL_M:
                last = t
        return last - t0

    def confirmed(self, stopped: bool, since: float) -> float:
        with self.lock:
            return next((t for t, m in self.modes if t >= since and m["stopped"] is stopped), 0.0)

    def close(self):
        for s in self._subs:
            s.undeclare()


class Commander(threading.Thread):
    """Keeps publishing walk commands from one source at 10 Hz, as a brain or a console would."""

    def __init__(self, session, source: str, x: float = 0.6):
        super().__init__(daemon=True)
        self.pub = session.declare_publisher(schemas.key("cmd_walk", "hex1"))
        self.source, self.x, self.halt = source, x, threading.Event()

    def run(self):
        seq = 0
        while not self.halt.wait(0.1):
            self.pub.put(schemas.canonical_json({"stamp_ns": time.monotonic_ns(), "seq": seq, "x": self.x, "y": 0.0,
                                                 "rotation": 0.0, "source": self.source}))
            seq += 1


def shut_down(proc, session, watcher, commanders=()) -> tuple[int, str]:
    """The end of a test on a real `hexwire run`: commanders halted, zenoh left, the stack stopped
    with SIGTERM; returns its exit code and standard error."""
    for c in commanders:
        c.halt.set()
    if watcher:
        watcher.close()
    if session:
        session.close()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=40)
    return proc.returncode, err


def hexwire(*args: str, env) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hexwire.cli", *args], capture_output=True, text=True, env=env,
                          timeout=30)


def test_stop_in_auto_stops_the_robot_and_release_keeps_it_still(tmp_path, monkeypatch):
    if not (host_lib_dir() / "libmotor.so").exists():
        pytest.fail("the firmware host libraries are missing: run `make host-libs` first")
    hub = free_port()
    monkeypatch.setenv("HEXWIRE_ZENOH_PORT", str(hub))
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "hexwire.cli", "run", "--maze", str(MAZES / "corridor.maze"),
                             "--port", str(free_port()), "--record-dir", str(tmp_path / "rec")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    session = watcher = None
    commanders = []
    try:
        assert URL.search(proc.stdout.readline()), "hexwire run did not come up"
        session = open_session()
        watcher = Watcher(session)
        wait_for(lambda: watcher.truth, timeout=10, what="the simulator's truth")
        session.put(schemas.key("mode_set", "hex1"), schemas.canonical_json(
            {"stamp_ns": 1, "seq": 0, "auto": True, "source": "console"}))
        wait_for(lambda: watcher.moved_since(0.0) > 0.03, timeout=40, what="the brain walking in auto")

        brain_like = Commander(session, "brain")   # keeps commanding after the brain itself goes idle
        console_like = Commander(session, "console")
        commanders = [brain_like, console_like]
        for c in commanders:
            c.start()
        asked = time.monotonic()
        done = hexwire("stop", env=env)
        assert done.returncode == 0, done.stderr
        assert done.stdout.startswith("stopped: Stop engaged by the cli"), done.stdout
        t_stop = watcher.confirmed(True, asked)
        assert t_stop, "no mode message with stopped: true"
        time.sleep(BOUND_S + 1.5)
        moved = watcher.moved_since(t_stop + BOUND_S)
        print(f"body motion ended {watcher.last_motion(t_stop):.3f} s after the stop")
        assert moved < STILL_M, f"the body moved {moved:.4f} after {BOUND_S} s from the stop"

        asked = time.monotonic()
        console_like.halt.set()
        done = hexwire("stop", "--release", env=env)
        assert done.returncode == 0 and done.stdout.startswith("released:"), done.stdout + done.stderr
        t_release = watcher.confirmed(False, asked)
        time.sleep(2.0)   # the brain-like commander goes on: in manual mode it is not obeyed
        assert watcher.moved_since(t_release) < STILL_M, "the robot moved after the release without a command"
        assert watcher.modes[-1][1]["auto"] is False

        walker = Commander(session, "console")   # a manual command moves it again
        commanders.append(walker)
        walker.start()
        t_walk = time.monotonic()
        wait_for(lambda: watcher.moved_since(t_walk) > 0.01, timeout=10, what="walking on a manual command")
    finally:
        code, err = shut_down(proc, session, watcher, commanders)
    assert code == 0, err[-3000:]
