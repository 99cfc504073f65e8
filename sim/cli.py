"""`hexwire sim`: the robot in a maze, both firmwares in the loop, served on the virtual SPI bus,
publishing the ground truth on zenoh, writing the run's summary on exit."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from pathlib import Path

from hexwire import schemas
from hexwire.maze import MazeError, load
from hexwire.vbus import default_spi_dir
from hexwire.zsession import open_session

from .avr import AvrFault
from .firmware import FirmwareError
from .options import (DEFAULT_FIRMWARE, FIRMWARES, OptionError, add_world_arguments, sim_options, spi_gap_us_to_ns,
                      world_options)
from .simulator import DEFAULT_ROBOT, SimError, Simulator
from .spi_server import SpiServer


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sim", help="run the simulator: the robot in a maze, served on the virtual SPI bus",
                       description="Run the robot in a maze with both firmwares in the loop. Serves "
                                   "DIR/spi0.0.sock (motor) and DIR/spi1.0.sock (sensor), publishes "
                                   "hex/<robot>/sim/truth on zenoh, and on exit (Ctrl-C, SIGTERM, --duration "
                                   "or the robot leaving the maze) writes the summary JSON.")
    p.add_argument("--maze", required=True, metavar="FILE", help="maze file (format: DESIGN.md)")
    p.add_argument("--robot", default=DEFAULT_ROBOT, metavar="ID",
                   help="robot id in the zenoh keys (default %(default)s)")
    p.add_argument("--spi-dir", metavar="DIR", help=f"where to serve the sockets (default {default_spi_dir()})")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="seed of every random draw (default 0)")
    p.add_argument("--firmware", choices=FIRMWARES, default=DEFAULT_FIRMWARE,
                   help="the units' firmware in the loop: host (its host build, build/host/*.so) or avr "
                        "(build/firmware/{sensor,motor}.elf under simavr; `make firmware` builds them) "
                        "(default %(default)s)")
    p.add_argument("--spi-gap-us", type=float, default=0.0, metavar="US",
                   help="the modelled SPI master's gap between two bytes of a transfer, in microseconds (default 0)")
    add_world_arguments(p)
    p.add_argument("--rate", type=float, default=1.0, metavar="R", help="simulated seconds per real second (default 1)")
    p.add_argument("--summary", metavar="FILE", help="write the summary JSON here (default: standard output)")
    p.add_argument("--zenoh-config", metavar="FILE", help="a zenoh config file (default: peer on loopback, no multicast)")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S simulated seconds")
    p.add_argument("--truth-hz", type=float, metavar="HZ",
                   help=f"sim/truth messages per simulated second (default {default_truth_hz():g}; the body moves "
                        f"every {physics_dt_ms()} ms, so above {1000 / physics_dt_ms():g} Hz poses repeat)")
    p.set_defaults(run=run)


def default_truth_hz() -> float:
    return float(schemas.robot()["sim"]["truth_hz"])


def physics_dt_ms() -> int:
    return int(schemas.robot()["sim"]["physics_dt_ms"])


MAX_TRUTH_HZ = 1000.0  # the server loop turns at least every 2 ms; faster would only repeat poses


class _Stop:
    def __init__(self):
        self.reason = None

    def __call__(self, signum, _frame):
        self.reason = signal.Signals(signum).name


def run(args: argparse.Namespace) -> int:

    if args.duration is not None and not args.duration > 0:
        print(f"hexwire sim: --duration {args.duration}: must be a positive number of seconds", file=sys.stderr)
        return 2
    truth_hz = default_truth_hz() if args.truth_hz is None else args.truth_hz
    if not 0 < truth_hz <= MAX_TRUTH_HZ:
        print(f"hexwire sim: --truth-hz {args.truth_hz}: must be above 0 and at most {MAX_TRUTH_HZ:g}", file=sys.stderr)
        return 2
    if args.summary and not Path(args.summary).resolve().parent.is_dir():
        print(f"hexwire sim: --summary {args.summary}: its folder does not exist", file=sys.stderr)
        return 2
    try:
        maze = load(args.maze)
        options = sim_options(args.firmware, spi_gap_us_to_ns(args.spi_gap_us), **world_options(args, maze))
    except (MazeError, OptionError) as exc:
        print(f"hexwire sim: {exc}", file=sys.stderr)
        return 2
    try:
        sim = Simulator(maze, seed=args.seed, robot=args.robot, **options)
        server = SpiServer(sim, args.spi_dir or default_spi_dir(), rate=args.rate)
    except (MazeError, SimError, FirmwareError, ValueError, OSError) as exc:
        print(f"hexwire sim: {exc}", file=sys.stderr)
        return 2

    stop = _Stop()
    old = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    publisher = None
    session = None
    try:
        opener = None
        if args.zenoh_config:
            # with a config (the secure one: a client of the edge's router) the session opens beside the
            # loop, so the SPI bus the edge needs at its start is served while the client waits for it
            opener = _TruthOpener(args.zenoh_config, args.robot)
        else:
            try:
                publisher, session = _open_truth(args.zenoh_config, args.robot)
            except Exception as exc:  # zenoh's own error types
                print(f"hexwire sim: zenoh: {exc}", file=sys.stderr)
                return 2
        print(f"hexwire sim: {maze.name}: {args.firmware} firmware, motor on {server.paths['motor']}, sensor on "
              f"{server.paths['sensor']}, truth on {schemas.key('sim_truth', args.robot)} at {truth_hz:g} Hz, "
              f"{args.rate:g}x real time", file=sys.stderr, flush=True)
        period_ns = int(1e9 / truth_hz)
        end_ns = int(args.duration * 1e9) if args.duration is not None else None
        next_truth, seq = 0, 0
        fault = None
        while stop.reason is None:
            try:
                server.step()
            except AvrFault as exc:  # a dead unit is not served: the bus closes with the simulator
                fault = str(exc)
                stop.reason = "a unit's firmware failed"
                print(f"hexwire sim: {fault}", file=sys.stderr, flush=True)
                break
            if opener is not None and publisher is None:
                if opener.error is not None:
                    print(f"hexwire sim: zenoh: {opener.error}", file=sys.stderr)
                    return 2
                publisher, session = opener.publisher, opener.session
            if sim.t_ns >= next_truth:
                msg = schemas.validate("sim_truth", sim.truth(seq))
                if publisher is not None:
                    publisher.put(schemas.canonical_json(msg))
                seq += 1
                next_truth = sim.t_ns - sim.t_ns % period_ns + period_ns
            if sim.exited:
                stop.reason = "the robot left the maze"
            elif end_ns is not None and sim.t_ns >= end_ns:
                stop.reason = "duration"
        if publisher is not None:  # the last pose, with how the run ended (exited), before the loop's period comes round
            publisher.put(schemas.canonical_json(schemas.validate("sim_truth", sim.truth(seq))))
        summary = sim.summary()
        if fault:
            summary["fault"] = fault
        text = json.dumps(summary, indent=2) + "\n"
        if args.summary:
            Path(args.summary).write_text(text, encoding="utf-8")
        else:
            sys.stdout.write(text)
            sys.stdout.flush()
        print(f"hexwire sim: stopped ({stop.reason}) at {sim.time_s:.3f} s simulated", file=sys.stderr)
        return 3 if fault else 0
    finally:
        server.close()
        if session is not None:
            session.close()
        for s, h in old.items():
            signal.signal(s, h)


class _TruthOpener:
    """_open_truth in a thread: publisher and session once open, or the error."""

    def __init__(self, config_file: str, robot: str):
        self.publisher = self.session = self.error = None
        threading.Thread(target=self._open, args=(config_file, robot), daemon=True).start()

    def _open(self, config_file: str, robot: str) -> None:
        try:
            publisher, session = _open_truth(config_file, robot)
        except Exception as exc:  # zenoh's own error types
            self.error = exc
            return
        self.session, self.publisher = session, publisher  # publisher last: the loop reads it first


def _open_truth(config_file: str | None, robot: str):

    session = open_session(config_file)
    return session.declare_publisher(schemas.key("sim_truth", robot)), session
