"""Replay speed and recorder throughput. Prints figures; it is not a test.

    .venv/bin/python bench/bench_replay.py [--runs N] [--seconds S] [--no-before] [--replay-only | --throughput-only]

1. Replay of each golden recording through the brain's pure core: recorded time over wall time
   (median of N runs), as a multiple of real time: the old path (before) and the present one
   (after) side by side, their results checked equal.
2. Side by side in one run, on one private loopback hub: the raw zenoh rate (a publisher and a
   counting subscriber session) and `hexwire record` (the real command, a separate process) at
   rising offered rates; the recorder's sustained rate is the highest offered rate at which the
   file holds every message, next to what plain zenoh delivered at that rate and its maximum."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from hexwire import schemas
from hexwire.brain import core, replay
from hexwire.record.recording import load
from hexwire.zsession import open_session

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

RATES = (1_000, 2_000, 5_000, 10_000, 15_000, 20_000, 30_000, 40_000, 50_000, 60_000, 70_000, 80_000, 100_000,
         120_000)
MESSAGE = {"stamp_ns": 0, "seq": 0, "ir_down": 0.11, "ir_fl": 0.33, "ir_bl": 0.35, "ir_fr": 0.41, "ir_br": 0.4,
           "lidar": 2.7}


@contextlib.contextmanager
def before_path():
    """The replay as it was before issue 17's speed-up, for the before figure: the old comparison
    (brain.replay.run_legacy), dataclasses.replace in the core, json.dumps for canonical JSON and the
    recursive NaN search on every message."""
    saved = core.replace, schemas.canonical_json, schemas._all_finite
    core.replace, schemas.canonical_json, schemas._all_finite = (dataclasses.replace, schemas._slow_canonical_json,
                                                                 lambda value: False)
    try:
        yield
    finally:
        core.replace, schemas.canonical_json, schemas._all_finite = saved


def timed(fn, runs: int) -> tuple[float, object]:
    walls, result = [], None
    for _ in range(runs):
        t0 = time.perf_counter()
        result = fn()
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls), result


def replay_speed(runs: int, before: bool = True) -> None:

    print("replay through the brain core (recorded time / wall time, median of %d runs)%s"
          % (runs, ": before (--no-before: leave it out) and after" if before else ""))
    for path in sorted((ROOT / "recordings").glob("*.mcap")):
        rec = load(str(path))
        wall, result = timed(lambda: replay.run(rec), runs)
        line = (f"  {path.stem:<10} {rec.duration_ns / 1e9:7.1f} s recorded, {result.inputs:6d} inputs, "
                f"{len(rec.records):6d} messages: ")
        after = rec.duration_ns / 1e9 / wall
        if before:
            with before_path():
                wall0, result0 = timed(lambda: replay.run_legacy(rec), runs)
            assert (result0.divergences, result0.compared, result0.inputs) == \
                (result.divergences, result.compared, result.inputs), path
            line += (f"before {wall0:6.3f} s, {rec.duration_ns / 1e9 / wall0:7.1f}x real time; "
                     f"after {wall:6.3f} s, {after:7.1f}x real time ({wall0 / wall:4.1f} times faster)")
        else:
            line += f"{wall:6.3f} s, {after:7.1f}x real time"
        print(line)


def offer(pub, rate: int, seconds: float, seq0: int) -> int:
    """Publish at `rate` messages/s for `seconds`; returns how many were sent."""
    n = int(rate * seconds)
    start = time.perf_counter()
    for i in range(n):
        target = start + i / rate
        while time.perf_counter() < target:
            pass
        pub.put(schemas.canonical_json(dict(MESSAGE, seq=seq0 + i)))
    return n


def throughput(seconds: float) -> None:
    import zenoh

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        os.environ["HEXWIRE_ZENOH_PORT"] = str(s.getsockname()[1])
    hub = open_session()
    key = schemas.key("sensor_ranges", "bench")
    pub = hub.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
    counter_session = open_session()
    got = []
    counter = counter_session.declare_subscriber(key, lambda smp: got.append(1))
    tmp = tempfile.mkdtemp()
    print(f"\nthroughput, {len(schemas.canonical_json(MESSAGE))} B JSON messages, {seconds:g} s per rate, "
          f"publisher with congestion control BLOCK")
    print(f"  {'offered/s':>10} {'raw zenoh got':>14} {'recorder kept':>14}  loss")
    sustained = 0
    seq = 0
    for rate in RATES:
        out = Path(tmp) / f"r{rate}.mcap"
        rec = subprocess.Popen([str(ROOT / ".venv/bin/hexwire"), "record", "--out", str(out), "--keys", key,
                                "--robot", "bench"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        while "->" not in rec.stderr.readline():
            pass
        time.sleep(1.0)  # let the recorder's subscription reach the publisher
        got.clear()
        n = offer(pub, rate, seconds, seq)
        seq += n
        time.sleep(1.0)
        raw = len(got)
        rec.send_signal(signal.SIGTERM)
        rec.communicate(timeout=60)
        kept = sum(1 for r in load(str(out)).records if r.name == "sensor_ranges")
        lost = n - kept
        print(f"  {rate:>10} {raw / seconds:>12.0f}/s {kept / seconds:>12.0f}/s  {lost} of {n}")
        if lost == 0:
            sustained = rate
        else:
            break
    # raw ceiling: as fast as the publisher can go
    got.clear()
    t0 = time.perf_counter()
    n = 0
    while time.perf_counter() - t0 < seconds:
        pub.put(schemas.canonical_json(dict(MESSAGE, seq=n)))
        n += 1
    time.sleep(0.5)
    print(f"  raw zenoh ceiling in this run: {n / seconds:.0f}/s offered, {len(got) / seconds:.0f}/s received")
    print(f"  recorder sustained with zero loss: {sustained}/s offered, "
          f"{sustained / (len(got) / seconds):.2f} of the raw ceiling measured in this run")
    counter.undeclare()
    counter_session.close()
    hub.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--no-before", action="store_true", help="leave out the replay's before figure (the old path)")
    ap.add_argument("--replay-only", action="store_true", help="only the replay speed, not the recorder's throughput")
    ap.add_argument("--throughput-only", action="store_true", help="only the recorder's throughput, not the replay")
    args = ap.parse_args()
    if not args.throughput_only:
        replay_speed(args.runs, before=not args.no_before)
    if not args.replay_only:
        throughput(args.seconds)


if __name__ == "__main__":
    main()
