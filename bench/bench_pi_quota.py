"""The Pi's CPU, kept (issue 26; prints figures, not a test): the stack with the brain on the Pi run
twice at once on the same maze and seed, once as it is and once with each of the Pi's processes
(`hexwire record`, `hexwire edge`, `hexwire brain`) held to about a Pi 3 core, a cgroup v1 cpu
quota of 1 ms per 8 ms each (bench/pi_stack.py; the world, `hexwire sim`, unthrottled in both).
Prints each stack's exit time (simulated seconds from the switch to auto to the robot out), the
ratio, sensor/ranges a second (the edge's stamps), collisions, what the recorder lost of what the
edge published (every seq of every edge key, checked against the recording), how often each
throttled process was held (cpu.stat), and the throttled processes' memory. Needs root and a
cgroup v1 cpu hierarchy at /sys/fs/cgroup/cpu. tests/test_pi_quota.py holds the same run to issue
26's bounds.

    .venv/bin/python bench/bench_pi_quota.py [--maze mazes/training.maze] [--seed 0] [--runs 1]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import pi_stack

from hexwire.maze import MAZES_DIR

MAX_RATIO = 1.15      # issue 26: the throttled stack's exit time at most 1.15 times the unthrottled one's
MIN_RANGES_HZ = 20.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--maze", type=Path, default=MAZES_DIR / "training.maze")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--runs", type=int, default=1, help="side-by-side runs, one after the other (default 1)")
    ap.add_argument("--timeout-s", type=float, default=600.0, help="per run (default 600)")
    args = ap.parse_args()
    why = pi_stack.cgroup_unavailable()
    if why:
        print(f"bench_pi_quota: {why}", file=sys.stderr)
        return 2
    ok = True
    for k in range(args.runs):
        t0 = time.monotonic()
        with tempfile.TemporaryDirectory(prefix="hexwire-quota-") as tmp:
            result = pi_stack.side_by_side(args.maze, args.seed, Path(tmp), args.timeout_s)
        print(f"run {k + 1}: {args.maze.name}, seed {args.seed}, both stacks at once "
              f"(quota {pi_stack.PI_QUOTA_US} us per {pi_stack.PI_PERIOD_US} us each), {time.monotonic() - t0:.0f} s wall")
        print(pi_stack.report(result))
        thr = result["throttled"]
        lost = sum(v["published"] - v["recorded"] for v in thr["recorder"].values())
        run_ok = (result["ratio"] is not None and result["ratio"] <= MAX_RATIO and thr["ranges_hz"] >= MIN_RANGES_HZ
                  and lost == 0)
        print(f"  (ratio <= {MAX_RATIO}, ranges >= {MIN_RANGES_HZ:g} Hz, recorder lost 0: {'met' if run_ok else 'MISSED'})")
        ok &= run_ok
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
