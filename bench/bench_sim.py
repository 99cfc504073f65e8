"""Real-time factor of the simulator's fast mode (in-process, virtual clock) with both firmwares
in the loop, on one core. Prints figures; it is not a test.

    .venv/bin/python bench/bench_sim.py [--maze FILE] [--seconds S]

Phases: boot and stand-up (servo scan, stance), then walking forward while a 2016-style master
polls the sensor unit and sends the walk frame every 40 ms at 25 kHz (the 2016 auto loop), then
standing idle."""

from __future__ import annotations

import argparse
import time

from hexwire.frame import encode_message
from hexwire.sim import Simulator
from hexwire.maze import MAZES_DIR

MAZES = MAZES_DIR
HZ = 25_000


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--maze", default=str(MAZES / "corridor.maze"))
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds of walking")
    args = ap.parse_args()

    t0 = time.perf_counter()
    sim = Simulator(args.maze, seed=0)
    print(f"set-up (maze, two firmware libraries, 18 servos): {time.perf_counter() - t0:.3f} s")

    def phase(name, run):
        s0, c0, w0 = sim.time_s, time.process_time(), time.perf_counter()
        run()
        ds, dc, dw = sim.time_s - s0, time.process_time() - c0, time.perf_counter() - w0
        print(f"{name:<38} {ds:7.2f} s simulated in {dw:6.3f} s ({dc:6.3f} s CPU): {ds / dw:6.1f}x real time")
        return ds, dw

    walk = b"\x00" + encode_message("walk", {"x": 1, "y": 0, "rotation": 0, "auto": 1}) + b"\x00"
    request = b"\x00" + encode_message("data_request", {"requested_id": 0x24}) + bytes(11)

    def walking():
        end = sim.time_s + args.seconds
        while sim.time_s < end:
            sim.spi_transfer("sensor", HZ, request)
            sim.spi_transfer("motor", HZ, walk)
            sim.advance(0.040)

    total = [phase("boot and stand up", lambda: sim.advance(4.0)),
             phase("walking, master at 25 Hz", walking),
             phase("standing idle", lambda: sim.advance(5.0))]
    ds, dw = sum(t[0] for t in total), sum(t[1] for t in total)
    print(f"{'all':<38} {ds:7.2f} s simulated in {dw:6.3f} s: {ds / dw:6.1f}x real time")
    print(f"servo bus: {sim.bus.packets} instruction packets; robot at x={sim.body.x:.3f} y={sim.body.y:.3f} m")


if __name__ == "__main__":
    main()
