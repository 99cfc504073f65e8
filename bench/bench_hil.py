"""Hardware in the loop: both AVR images (build/firmware/*.elf) under simavr in the simulated world,
the edge and the brain driving a corridor walk (`hexwire scenario --firmware avr`), first at the
live 25 kHz SPI clock, then at the highest clock the measured SPI budget allows. Per unit and
interrupt vector the cycles per entry, the SPDR margins and late loads, the main loop's iteration
time, the longest stretch with interrupts off, the stack's high-water mark, the AX-12 bytes lost,
and the real-time factor. Prints figures; the budget checks are tests/test_avr_*.py.

    .venv/bin/python bench/bench_hil.py [--maze mazes/corridor.maze] [--timeout 120]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

from hexwire import schemas
from hexwire.sim.scenario import harness as scenario
from hexwire.sim.simulator import Simulator

ROOT = Path(__file__).resolve().parent.parent
BUDGET_HZ = 25_000


def walk(maze: str, timeout_s: float, spi_hz: int) -> scenario.Result:
    caps = schemas.robot()["spi"]["max_hz"]
    saved = dict(caps)
    caps.update({u: max(int(v), spi_hz) for u, v in caps.items()})  # a what-if above the cap, in this process only
    try:
        return scenario.run(maze, seed=0, timeout_s=timeout_s, firmware="avr", spi_hz=spi_hz)
    finally:
        caps.update(saved)


def half_period_budget(f_cpu: int, hz: int) -> int:
    return f_cpu // (2 * hz)


def report(title: str, res: scenario.Result, hz: int) -> dict:
    s = res.summary
    print(f"\n== {title}: SPI {hz} Hz, {s['maze']}: {'left the maze' if s['exited'] else 'did not leave'} in "
          f"{s['sim_time_s']:.1f} s simulated, {s['collisions']} collisions; real-time factor "
          f"{res.real_time_factor:.2f} (edge, brain and both units on one core)")
    print(f"{'unit':7} {'vector':13} {'entries':>8} {'worst':>7} {'median':>7}   cycles per entry, entry to RETI "
          "(with the interrupts that nest into it)")
    for unit, st in s["avr"].items():
        for name, v in st["vectors"].items():
            print(f"{unit:7} {name:13} {v['entries']:8} {v['worst_cycles']:7} {v['median_cycles']:7}")
    print(f"{'unit':7} {'MHz':>4} {'budget':>6} {'arr->SPDR worst/median':>23} {'margin min':>10} {'late':>5} "
          f"{'bytes':>7} {'loop worst/median':>18} {'irq off worst':>20} {'stack used':>10} {'ax12 lost tx/rx':>15}")
    for unit, st in s["avr"].items():
        spi, loop, off, stack, uart = st["spi"], st["main_loop"], st["interrupts_off"], st["stack"], st["uart"]
        print(f"{unit:7} {st['f_cpu_hz'] // 1_000_000:4} {half_period_budget(st['f_cpu_hz'], hz):6} "
              f"{spi['arrival_to_spdr_worst_cycles']:>11} / {spi['arrival_to_spdr_median_cycles']:<9} "
              f"{spi['margin_min_cycles'] if spi['margin_min_cycles'] is not None else '-':>10} {spi['late']:5} "
              f"{spi['bytes']:7} {loop['worst_cycles']:>8} / {loop['median_cycles']:<7} "
              f"{str(off['worst_cycles']) + ' ' + off['at']:>20} {stack['high_water_bytes']:>8} B "
              f"{str(uart['tx_lost']) + ' / ' + str(uart['rx_lost']):>15}")
    print("cycles; budget: half an SCK period, from a byte's last edge to the next byte's first sampling edge")
    return s["avr"]


def highest_hz(stats: dict) -> int:
    """the highest SCK at which every unit's worst arrival->SPDR fits in half a period, in kHz steps"""
    hz = min(st["f_cpu_hz"] // (2 * max(1, st["spi"]["arrival_to_spdr_worst_cycles"])) for st in stats.values())
    return hz - hz % 1000


def units_alone(maze: str, seconds: float = 3.0, runs: int = 5) -> tuple[float, float]:
    """real-time factors (median of runs) of the world with both units, no edge: host builds, AVR"""
    out = []
    for firmware in ("host", "avr"):
        factors = []
        for _ in range(runs):
            sim = Simulator(maze, firmware=firmware)
            t = time.perf_counter()
            sim.advance(seconds)
            factors.append(seconds / (time.perf_counter() - t))
        out.append(statistics.median(factors))
    return out[0], out[1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maze", default=str(ROOT / "mazes" / "corridor.maze"), metavar="FILE")
    ap.add_argument("--timeout", type=float, default=120.0, metavar="S", help="simulated seconds per walk at most")
    args = ap.parse_args(argv)
    subprocess.run(["make", "-s", "hil-lib", "host-libs"], cwd=ROOT, check=True)
    host, avr = units_alone(args.maze)
    print(f"the world with both units standing, no edge (median of 5 x 3 s): host builds {host:.1f}x real time, "
          f"AVR images under simavr {avr:.2f}x ({host / avr:.0f} times slower)")
    stats = report("live clock", walk(args.maze, args.timeout, BUDGET_HZ), BUDGET_HZ)
    hz = highest_hz(stats)
    print(f"\nhighest SPI clock the measured worst case allows: {hz} Hz (robot.json spi.max_hz: "
          f"{schemas.robot()['spi']['max_hz']})")
    if hz > BUDGET_HZ:
        report("highest clock", walk(args.maze, args.timeout, hz), hz)
    return 0


if __name__ == "__main__":
    sys.exit(main())
