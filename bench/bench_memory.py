"""The Pi's memory (issue 26; prints figures, not a test): the resident memory of the three processes
the Pi runs with the brain on it, `hexwire edge`, `hexwire record` and `hexwire brain`, while the
brain drives the robot through a maze (`hexwire sim`, the world, beside them, not counted).

For each process, sampled every --every-s over --seconds after --warmup-s, its peak of: RSS (every
page it has resident, shared ones too), PSS (each shared page divided among the processes mapping
it: the machine's whole memory is the sum of every process's PSS) and USS (its private pages), from
/proc/<pid>/smaps_rollup. Together: the distinct physical pages the three hold (their page frame
numbers in /proc/<pid>/pagemap, the union counted once), the figure quoted against the target of
150 MB, since a shared library's pages are held once by the machine (a sum of RSS counts libzenoh,
libpython and jsonschema-rs three times) and since PSS shares a page with whatever else maps it
(here other engineers' Python processes from the same venv, on the Pi nobody), so a sum of PSS
would count the Pi's processes short. Then each process's RSS by mapping (its top --top files and
anonymous memory), to see what takes it.

    .venv/bin/python bench/bench_memory.py [--maze mazes/training.maze] [--warmup-s 8] [--seconds 20]
"""

from __future__ import annotations

import argparse
import collections
import re
import sys
import tempfile
import time
from pathlib import Path

import pi_stack

from hexwire.maze import MAZES_DIR

TARGET_MB = 150.0
MB = 2 ** 20


def rss_by_mapping(pid: int) -> collections.Counter:
    """RSS bytes of a process by what is mapped: a site-packages distribution, a library file,
    [heap], [anon] (anonymous mappings: thread stacks, arenas, zenoh's buffers)."""
    out: collections.Counter = collections.Counter()
    name = "[anon]"
    with open(f"/proc/{pid}/smaps") as f:
        for line in f:
            if re.match(r"^[0-9a-f]+-[0-9a-f]+ ", line):
                parts = line.split()
                name = parts[5] if len(parts) > 5 else "[anon]"
                name = re.sub(r".*/site-packages/([^/]+)/.*", r"\1", name)
            elif line.startswith("Rss:"):
                out[name] += int(line.split()[1]) * 1024
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--maze", type=Path, default=MAZES_DIR / "training.maze")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--warmup-s", type=float, default=8.0, help="seconds of driving before sampling (default 8)")
    ap.add_argument("--seconds", type=float, default=20.0, help="seconds sampled (default 20)")
    ap.add_argument("--every-s", type=float, default=2.0, help="sampling period (default 2)")
    ap.add_argument("--top", type=int, default=8, help="mappings listed per process (default 8)")
    args = ap.parse_args()
    samples = []
    with tempfile.TemporaryDirectory(prefix="hexwire-mem-") as tmp:
        run = pi_stack.start("mem", args.maze, args.seed, Path(tmp), throttled=False)
        try:
            pi_stack.switch_to_auto(run)
            time.sleep(args.warmup_s)
            end = time.monotonic() + args.seconds
            while time.monotonic() < end and run.procs["sim"].poll() is None:
                samples.append(pi_stack.memory(run.pi_pids))
                time.sleep(args.every_s)
            maps = {n: rss_by_mapping(p) for n, p in run.pi_pids.items()}
            threads = {n: len(list(Path(f"/proc/{p}/task").iterdir())) for n, p in run.pi_pids.items()}
        finally:
            pi_stack.stop(run)
    if not samples:
        print("bench_memory: the robot left the maze before the first sample; use a larger maze or less --warmup-s")
        return 1
    peak = {n: {k: max(s["each"][n][k] for s in samples) for k in ("rss", "pss", "uss")} for n in pi_stack.PI_PROCESSES}
    together = max(s["together"] for s in samples)
    print(f"the Pi's processes, brain driving in {args.maze.name}: peak of {len(samples)} samples over "
          f"{args.seconds:g} s after {args.warmup_s:g} s (MB)")
    print(f"  {'process':<10} {'RSS':>7} {'PSS':>7} {'USS':>7} {'threads':>8}")
    for n in pi_stack.PI_PROCESSES:
        print(f"  {n:<10} {peak[n]['rss'] / MB:7.1f} {peak[n]['pss'] / MB:7.1f} {peak[n]['uss'] / MB:7.1f} {threads[n]:8d}")
    sums = {k: max(s["sum"][k] for s in samples) for k in ("rss", "pss", "uss")}
    print(f"  {'sum':<10} {sums['rss'] / MB:7.1f} {sums['pss'] / MB:7.1f} {sums['uss'] / MB:7.1f}")
    print(f"  together (distinct resident pages of the three): {together / MB:.1f} MB "
          f"(target <= {TARGET_MB:g}: {'met' if together / MB <= TARGET_MB else 'MISSED'})")
    for n in pi_stack.PI_PROCESSES:
        print(f"\n  {n}: RSS by mapping, top {args.top} (MB)")
        for name, b in maps[n].most_common(args.top):
            print(f"    {b / MB:6.1f}  {name}")
    return 0 if together / MB <= TARGET_MB else 1


if __name__ == "__main__":
    sys.exit(main())
