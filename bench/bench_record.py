"""What the recorder's durability costs. Prints figures; it is not a test.

    .venv/bin/python bench/bench_record.py [--runs N]

The messages of recordings/training.mcap (about 330 msg/s of a simulated run), at their recorded
times, written (1) through McapLog with chunks closed every 1 s, 100 ms, 50 ms, 20 ms (file size
and CPU per message: the price of closing chunks often instead of a journal), and (2) through
`Recorder`, as `hexwire record` writes at a live run's pace: hexwire.payload, 1 s chunks, the side
journal (one write per message here: at 330 msg/s the recorder takes them one by one; under a flood
one write per batch) and an fsync each second, with and without the journal's write; (3) the Foxglove
channels' share (record/foxglove.py): McapLog with 1 s chunks with and without them, with the
training maze's walls."""

from __future__ import annotations

import argparse
import io
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def best_of(runs: int, fn) -> float:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="runs per figure, the best is printed (default 3)")
    args = ap.parse_args()

    from hexwire.record import journal
    from hexwire.record.mcap_log import McapLog
    from hexwire.record.recorder import Recorder
    from hexwire.record.recording import load

    recs = load(str(ROOT / "recordings" / "training.mcap")).records
    span = (recs[-1].log_time_ns - recs[0].log_time_ns) / 1e9
    print(f"{len(recs)} messages over {span:.0f} s ({len(recs) / span:.0f} msg/s, "
          f"{sum(len(r.data) for r in recs) / span / 1e3:.1f} KB/s of payload)")

    for period_s in (1.0, 0.1, 0.05, 0.02):
        size = []

        def chunks(period_ns=int(period_s * 1e9)):
            buf = io.BytesIO()
            log = McapLog(buf, {"robot": "hex1"})
            last = recs[0].log_time_ns
            for r in recs:
                if r.log_time_ns - last >= period_ns:
                    log.flush()
                    last = r.log_time_ns
                log.write(r.key, r.data, r.log_time_ns)
            log.finish()
            size[:] = [buf.tell()]
        cpu = best_of(args.runs, chunks)
        print(f"chunks closed every {period_s * 1000:4.0f} ms: {size[0] / 1e6:5.2f} MB, "
              f"{cpu / len(recs) * 1e6:5.1f} us per message")

    from hexwire.maze import MAZES_DIR
    from hexwire.maze import load as load_maze

    walls = load_maze(MAZES_DIR / "training.maze").segments
    for on in (False, True):
        size = []

        def plain(on=on):
            buf = io.BytesIO()
            log = McapLog(buf, {"robot": "hex1"}, walls=walls, foxglove_on=on)
            last = recs[0].log_time_ns
            for r in recs:
                if r.log_time_ns - last >= 1e9:
                    log.flush()
                    last = r.log_time_ns
                log.write(r.key, r.data, r.log_time_ns)
            log.finish()
            size[:] = [buf.tell(), log.foxglove_messages]
        cpu = best_of(args.runs, plain)
        print(f"McapLog, 1 s chunks, {'with' if on else 'without'} the Foxglove channels: {size[0] / 1e6:5.2f} MB, "
              f"{cpu / len(recs) * 1e6:5.1f} us per message ({size[1]} Foxglove messages)")

    with tempfile.TemporaryDirectory() as d:
        def record():
            rec = Recorder(os.path.join(d, "a.mcap"), {"robot": "hex1"}, say=lambda _line: None)
            for r in recs:
                rec.write(r.key, r.data, r.log_time_ns)
                rec.tick(r.log_time_ns)
            rec.close()
        cpu = best_of(args.runs, record)
        size = os.path.getsize(os.path.join(d, "a.mcap"))
        print(f"Recorder (1 s chunks, journal, fsync each second): {size / 1e6:.2f} MB, "
              f"{cpu / len(recs) * 1e6:.1f} us per message")
        journal.Journal.append_many = lambda *_a: None
        cpu = best_of(args.runs, record)
        print(f"Recorder without the journal's write: {cpu / len(recs) * 1e6:.1f} us per message")
    return 0


if __name__ == "__main__":
    sys.exit(main())
