"""Run one `hexwire` command with cProfile switched on and off by signals (for bench_cpu.py).

    python bench/profiled.py OUT.prof hexwire-args...

SIGUSR1 starts the profiler (on the main thread's CPU time, time.thread_time), SIGUSR2 stops it and writes OUT.prof (pstats format). Signal
handlers run in the main thread, which is where the edge's and the brain's loops do their work
(zenoh's callbacks only enqueue), so the profile is that loop, for the window between the two
signals and nothing of the start-up. Without the signals the command runs as `hexwire ...` does.
"""

from __future__ import annotations

import cProfile
import os
import signal
import sys
import time

from hexwire.cli import main as hexwire_main


def main() -> int:
    out, argv = sys.argv[1], sys.argv[2:]
    prof = cProfile.Profile(time.thread_time)  # CPU of the main thread: a blocking wait costs nothing

    def start(*_) -> None:
        prof.enable()

    def stop(*_) -> None:
        prof.disable()
        prof.dump_stats(out + ".part")
        os.replace(out + ".part", out)  # whole or not there: the bench waits for the file

    signal.signal(signal.SIGUSR1, start)
    signal.signal(signal.SIGUSR2, stop)
    return hexwire_main(argv)


if __name__ == "__main__":
    sys.exit(main())
