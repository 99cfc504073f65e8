"""Walk command to bus (issue #17; prints figures, not a test): from a zenoh put of hex/<r>/cmd/walk
to the walk frame's last byte on the motor bus, the old schedule beside the new in one run.

The real processes on a private loopback zenoh hub (HEXWIRE_ZENOH_PORT, the hub this process's
session): `hexwire sim` (its virtual SPI bus, paced in real time) and `hexwire edge --bus sim` at
--spi-hz (default 25 kHz), started once per schedule: old (`--poll-schedule bus-ceiling
--no-preempt`, the edge before issue 17: the sensor polled as fast as the bus allows, and a
command that comes while a poll runs waits for the step's motor and sensor transactions) and new
(the default: the units schedule of robot.json, and the command goes out before the next
transaction). Each schedule gets --commands walk commands (source
console, manual mode), each one different from the one before, put after a random pause of
0..--gap-ms once the previous one reached the bus, so they come at every phase of the poll cycle.

How it is timed: the put time is this process's CLOCK_MONOTONIC just before the put; the frame's
time is the stamp_ns of its hex/<r>/spi/motor/frame sample, which the edge takes (CLOCK_MONOTONIC,
the same clock, same machine) when the transfer that carried it returned, i.e. when the
simulator's socket server answered it, at the paced time of its last byte. The first MOSI frame
with the command's bytes after its put is the one counted.

    .venv/bin/python bench/bench_walk.py [--commands 1000] [--spi-hz 25000]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

from children import free_port, start, stop

from hexwire import schemas
from hexwire.edge.messages import walk_frame
from hexwire.frame import to_v2
from hexwire.maze import MAZES_DIR

HEXWIRE = [sys.executable, "-m", "hexwire.cli"]
MAZE = MAZES_DIR / "corridor.maze"
TARGET_P99_MS = 10.0
OLD, NEW = "old", "new (default)"  # the two schedules, as printed
FLAGS = {OLD: ["--poll-schedule", "bus-ceiling", "--no-preempt"], NEW: []}






class Watch:
    """MOSI frames on the motor bus: waits for the one with given bytes, returns its stamp."""

    def __init__(self, session, robot: str):
        self.cond = threading.Condition()
        self.want: str | None = None
        self.after_ns = 0
        self.got: int | None = None
        self.frames = 0
        self.ranges = 0
        session.declare_subscriber(schemas.key("spi_frame", robot, unit="motor"), self._on)
        session.declare_subscriber(schemas.key("sensor_ranges", robot), self._on_ranges)

    def _on_ranges(self, _sample) -> None:
        with self.cond:
            self.ranges += 1

    def _on(self, sample) -> None:
        msg = json.loads(sample.payload.to_bytes())
        if msg["direction"] != "mosi":
            return
        with self.cond:
            self.frames += 1
            if self.want is not None and self.got is None and msg["bytes"] == self.want and msg["stamp_ns"] >= self.after_ns:
                self.got = msg["stamp_ns"]
                self.cond.notify_all()

    def expect(self, frame: bytes, after_ns: int) -> None:
        with self.cond:
            self.want, self.after_ns, self.got = " ".join(f"{b:02X}" for b in frame), after_ns, None

    def wait(self, timeout_s: float) -> int | None:
        with self.cond:
            self.cond.wait_for(lambda: self.got is not None, timeout_s)
            return self.got


def run(session, watch: Watch, robot: str, n: int, gap_ms: float, rng: random.Random) -> tuple[list[float], int, float]:
    """(latencies in ms, commands whose frame never came, sensor/ranges per second meanwhile)"""
    pub = session.declare_publisher(schemas.key("cmd_walk", robot))
    lat, lost = [], 0
    r0, w0 = watch.ranges, time.monotonic()
    for i in range(n):
        x = (0.10 + 0.01 * (i % 40)) * (1 if i % 2 else -1)
        body = {"stamp_ns": time.monotonic_ns(), "seq": i, "x": x, "y": 0.0, "rotation": 0.0, "source": "console"}
        t0 = time.monotonic_ns()
        watch.expect(to_v2(walk_frame(x, 0.0, 0.0, False)), t0)
        pub.put(schemas.canonical_json(body))
        got = watch.wait(1.0)
        if got is None:
            lost += 1
        else:
            lat.append((got - t0) / 1e6)
        time.sleep(rng.uniform(0, gap_ms) / 1000)
    pub.undeclare()
    return lat, lost, (watch.ranges - r0) / (time.monotonic() - w0)


def pct(v: list[float], q: float) -> float:
    s = sorted(v)
    return s[min(len(s) - 1, int(q * len(s)))]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--commands", type=int, default=1000, help="walk commands per schedule (default 1000)")
    ap.add_argument("--spi-hz", type=int, default=25_000, help="SPI clock (default 25000)")
    ap.add_argument("--gap-ms", type=float, default=25.0, help="random pause after each command, 0..N ms (default 25)")
    ap.add_argument("--seed", type=int, default=17)
    ap.add_argument("--robot", default="hex1")
    args = ap.parse_args()

    from hexwire.zsession import open_session  # noqa: PLC0415 - after HEXWIRE_ZENOH_PORT is set

    port = free_port()
    os.environ["HEXWIRE_ZENOH_PORT"] = str(port)
    session = open_session()  # the hub
    watch = Watch(session, args.robot)
    rng = random.Random(args.seed)
    results = {}
    with tempfile.TemporaryDirectory(prefix="hexwire-walk-") as spi:
        sim = start(HEXWIRE + ["sim", "--maze", str(MAZE), "--robot", args.robot, "--spi-dir", spi], spi, "sim")
        try:
            end = time.monotonic() + 30
            while not (Path(spi) / "spi1.0.sock").exists():
                if time.monotonic() > end or sim.poll() is not None:
                    raise SystemExit(f"bench_walk: no simulator sockets; see {sim.log_path}")
                time.sleep(0.05)
            for name, flags in FLAGS.items():
                edge = start(HEXWIRE + ["edge", "--bus", "sim", "--spi-dir", spi, "--robot", args.robot,
                                         "--spi-hz", str(args.spi_hz), "--no-button", "--node-id", "bench-walk"] + flags,
                              spi, "edge-" + ("new" if name == NEW else "old"))
                try:
                    end = time.monotonic() + 30
                    while watch.frames < 20:
                        if time.monotonic() > end or edge.poll() is not None:
                            raise SystemExit(f"bench_walk: no motor frames from the edge; see {edge.log_path}")
                        time.sleep(0.05)
                    time.sleep(6.0)  # boot, servo scan and stand-up
                    results[name] = run(session, watch, args.robot, args.commands, args.gap_ms, rng)
                finally:
                    stop(edge)
                time.sleep(1.0)
        finally:
            stop(sim)
            session.close()
    walk_ms = (1 + len(to_v2(walk_frame(0.5, 0.0, 0.0, False))) + 1) * 8 / args.spi_hz * 1000
    print(f"zenoh cmd/walk put -> walk frame's last byte on the motor bus, {args.spi_hz / 1000:g} kHz, "
          f"{args.commands} commands per schedule (the walk transaction itself: {walk_ms:.2f} ms of bus)")
    for name, flags in FLAGS.items():
        print(f"  {name}: hexwire edge {' '.join(flags) or '(no flags: robot.json edge, poll_schedule units, preempt on)'}")
    print(f"  {'schedule':<20} {'n':>5} {'lost':>5} {'min':>7} {'median':>7} {'p90':>7} {'p99':>7} {'max':>7}  (ms)   sensor/ranges")
    for name, (lat, lost, hz) in results.items():
        print(f"  {name:<20} {len(lat):>5} {lost:>5} {min(lat):7.2f} {statistics.median(lat):7.2f} "
              f"{pct(lat, 0.9):7.2f} {pct(lat, 0.99):7.2f} {max(lat):7.2f}        {hz:5.1f} Hz")
    new_lat, new_lost, new_hz = results[NEW]
    ok = pct(new_lat, 0.99) <= TARGET_P99_MS and new_lost == 0 and new_hz >= 20
    print(f"  target: new p99 <= {TARGET_P99_MS:g} ms, no command lost, ranges >= 20 Hz: {'met' if ok else 'MISSED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
