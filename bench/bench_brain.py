"""Brain benchmark: each maze through `hexwire scenario` (simulator, edge logic, brain in one
process), side by side: simulated time to exit, shortest path / path walked, RMS offset from the
centre line, closest approach to a wall, and the real-time factor. Prints figures; never fails on a
slow machine.

    .venv/bin/python bench/bench_brain.py [--seeds 0 1] [--generated 4x4 6x6] [--timeout 1500] [--sensor-hz 50]

Generated mazes start in a cell furthest from the exit.
"""

from __future__ import annotations

import argparse
import sys

from hexwire.sim.scenario import harness as scenario
from hexwire.sim.mazegen import generate
from hexwire.sim.maze import MAZES_DIR, load, parse

SHARED = MAZES_DIR


def mazes(generated: list[str]):
    for p in sorted(SHARED.glob("*.maze")):
        yield p.stem, load(p)
    for spec in generated:
        rows, cols = (int(v) for v in spec.split("x"))
        for loops in (0, 3):
            text = generate(rows, cols, seed=rows * 10 + cols, loops=loops, far_start=True)
            yield f"gen-{spec}" + (f"-loops{loops}" if loops else ""), parse(text)


def fmt(v, spec):
    return "-" if v is None else format(v, spec)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--generated", nargs="*", default=["4x4", "6x6"], metavar="RxC")
    ap.add_argument("--timeout", type=float, default=1500.0, metavar="S")
    ap.add_argument("--sensor-hz", type=float, default=scenario.SENSOR_HZ, metavar="HZ",
                    help="edge sensor poll rate (0: as fast as the bus allows)")
    args = ap.parse_args(argv)

    head = f"{'maze':<18} {'seed':>4} {'exit':>5} {'t_exit s':>9} {'short/walk':>10} {'rms off m':>9} " \
           f"{'min clr m':>9} {'coll':>4} {'RTF':>6}"
    print(head)
    print("-" * len(head))
    for name, maze in mazes(args.generated):
        for seed in args.seeds:
            r = scenario.run(maze, seed=seed, timeout_s=args.timeout, sensor_hz=args.sensor_hz)
            s = r.summary
            ratio = s["optimal_path_m"] / s["path_length_m"] if s["path_length_m"] and s["exited"] else None
            print(f"{name:<18} {seed:>4} {str(s['exited']):>5} {fmt(s['sim_time_s'] if s['exited'] else None, '9.1f')} "
                  f"{fmt(ratio, '10.2f')} {fmt(s['rms_center_offset_m'], '9.3f')} "
                  f"{fmt(s['min_wall_clearance_m'], '9.3f')} {s['collisions']:>4} {r.real_time_factor:>6.1f}",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
