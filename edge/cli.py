"""`hexwire edge` (the daemon), `hexwire button` (the start button from a shell) and `hexwire stop`
(the latched Stop from a shell)."""

from __future__ import annotations

import argparse
import importlib
import logging
import signal

from hexwire import schemas
from hexwire.edge import button, stop
from hexwire.edge.buses import BusError, open_buses
from hexwire.edge.clock import MonotonicClock
from hexwire.edge.node import EdgeNode
from hexwire.edge.runner import EdgeRunner
from hexwire.tlsconfig import TlsFileError, prepare
from hexwire.usage import fail
from hexwire.zsession import open_session

from .config import EdgeConfig, poll_schedules

# `--record` only: the recorder brings mcap, zstandard and foxglove-sdk (the `edge` extra), which an
# edge that records nothing neither loads nor needs installed
RECORDER = "hexwire.record.recorder"


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot", metavar="ID", default=None, help="robot id (default hex1)")
    p.add_argument("--zenoh-config", metavar="FILE", help="a standard zenoh config file (default: peer mode, "
                   "loopback only, multicast scouting off)")


def register(sub) -> None:
    e = sub.add_parser("edge", help="the edge daemon: SPI to both AVR units <-> zenoh, mode and deadman",
                       description="The edge daemon: polls the sensor and motor units over SPI, publishes their "
                       "data on zenoh, forwards walk commands by mode, stops the robot when commands stop.")
    e.add_argument("--bus", choices=("spidev", "sim"), default="spidev",
                   help="spidev on the robot, sim for the simulator's virtual SPI bus (default spidev)")
    e.add_argument("--spi-dir", metavar="DIR", help="with --bus sim: where `hexwire sim` serves spi0.0.sock and "
                   "spi1.0.sock (default: the simulator's default)")
    _common(e)
    e.add_argument("--spi-hz", type=int, metavar="N", help="SPI clock in Hz (default 25000, as in 2016; at most "
                   "each unit's cap, robot.json spi.max_hz)")
    e.add_argument("--protocol", choices=("v2", "2016"), help="frame form: v2 (CRC-16, negotiated with each unit; "
                   "the default) or 2016 (the 2016 frames, for units without v2 firmware)")
    e.add_argument("--deadman-ms", type=int, metavar="N", help="stop when no walk command came for N ms while moving (default 500)")
    e.add_argument("--poll-schedule", choices=tuple(poll_schedules()), help="the poll rates of both units, "
                   "robot.json edge.poll_schedules: units (the default: as often as the units have something new) "
                   "or bus-ceiling (the sensor as fast as the bus allows, the schedule before issue 17)")
    e.add_argument("--sensor-hz", type=float, metavar="HZ", help="sensor poll rate (default: the poll schedule's; "
                   "0 = as fast as the bus allows)")
    e.add_argument("--node-id", metavar="ID", help="id in the liveliness token hex/<r>/alive/edge/<id> (default: the zenoh session id)")
    e.add_argument("--preempt", action=argparse.BooleanOptionalAction, default=None, help="a command that comes "
                   "while a poll runs goes out before the next transaction (the default, robot.json edge.preempt); "
                   "--no-preempt: it waits for the step's motor and sensor transactions")
    e.add_argument("--no-button", action="store_true", help="do not watch the start button on GPIO pin 37")
    e.add_argument("--duration", type=float, metavar="S", help="stop after S seconds (default: run until SIGINT/SIGTERM)")
    e.add_argument("--record", metavar="DIR", help="record every message the edge sends and takes to MCAP files in "
                   "DIR, on the robot itself, so a WiFi drop loses nothing (see `hexwire record`)")
    e.add_argument("--rotate-mb", type=float, default=50.0, metavar="N", help="with --record: a new file every N MB (default 50)")
    e.set_defaults(run=run_edge)
    b = sub.add_parser("button", help="toggle the robot's mode, as the start button does",
                       description="Reads the mode in force from the edge and asks for the other one (source "
                       "\"button\"); prints the mode the edge then reports.")
    _common(b)
    b.add_argument("--timeout", type=float, default=3.0, metavar="S", help="how long to wait for the edge (default 3 s)")
    b.set_defaults(run=run_button)
    s = sub.add_parser("stop", help="engage (or release) the latched Stop",
                       description="Engages the Stop latch in any mode: the edge stops the robot at once, switches to "
                       "manual and ignores every walk command until released. Waits for the edge to confirm.")
    _common(s)
    s.add_argument("--release", action="store_true", help="release the latch instead (the robot stays still, "
                   "in manual mode, until a command)")
    s.add_argument("--timeout", type=float, default=3.0, metavar="S", help="how long to wait for the edge (default 3 s)")
    s.set_defaults(run=run_stop)



def run_edge(args) -> int:
    rec = importlib.import_module(RECORDER) if args.record else None  # first: a missing package, hexwire.cli names its extra
    logging.basicConfig(level=logging.INFO, format="%(asctime)s edge %(levelname)s %(message)s")
    try:
        # robot.json5 of `hexwire keys` turns zenoh's access control on: then each command's source
        # must fit the roles allowed to put its key (DESIGN.md's key table)
        prepared = prepare(args.zenoh_config) if args.zenoh_config else None
    except TlsFileError as exc:
        return fail(args.command, str(exc))
    except ValueError:
        prepared = None  # a config zenoh cannot read: open_session below says so
    secure = prepared is not None and prepared.access_control
    try:
        cfg = EdgeConfig.defaults(robot=args.robot, spi_hz=args.spi_hz, deadman_ms=args.deadman_ms,
                                  sensor_hz=args.sensor_hz, protocol=args.protocol, source_roles=secure or None,
                                  preempt=args.preempt, poll_schedule=args.poll_schedule)
        buses = open_buses(args.bus, cfg.spi_hz, args.spi_dir)
    except (ValueError, BusError) as exc:
        return fail(args.command, str(exc))
    clock = MonotonicClock()
    recorder = None
    if args.record:
        recorder = rec.Recorder(args.record.rstrip("/") + "/", rec.default_metadata(cfg.robot, {"source": "hexwire edge --record",
                            "bus": args.bus, "spi_hz": str(cfg.spi_hz)}), int(args.rotate_mb * 1e6))
    try:
        node = EdgeNode(EdgeRunner(buses, clock, cfg), open_session(args.zenoh_config), args.node_id,
                        None if args.no_button else schemas.robot()["edge"]["button_pin"], recorder,
                        prepared.subjects if secure else None)
    except Exception as exc:  # zenoh.ZError: e.g. the listen port is taken
        return fail(args.command, f"cannot start the zenoh session: {exc}")
    signal.signal(signal.SIGTERM, lambda *_: node.stop())
    logging.getLogger("hexwire.edge").info("edge %s for robot %s on %s bus at %d Hz, %s frames%s", node.node_id,
                                           cfg.robot, args.bus, cfg.spi_hz, cfg.protocol,
                                           ", zenoh access control on (each command checked against its sender's role and source)" if secure else "")
    until = None if args.duration is None else clock.now_ns() + int(args.duration * 1e9)
    try:
        node.run(until)
    except KeyboardInterrupt:
        pass
    finally:
        node.close()
    return 0


def run_button(args) -> int:


    robot = args.robot or schemas.load("keys.json")["default_robot"]
    try:
        schemas.key("mode", robot)
        with open_session(args.zenoh_config) as session:
            auto, answer = button.toggle(session, robot, args.timeout)
    except (ValueError, TimeoutError) as exc:
        return fail(args.command, str(exc))
    print(f"{'auto' if auto else 'manual'}: {answer['reason']}")
    return 0


def run_stop(args) -> int:


    robot = args.robot or schemas.load("keys.json")["default_robot"]
    try:
        schemas.key("mode", robot)
        with open_session(args.zenoh_config) as session:
            mode = stop.set_stop(session, robot, not args.release, args.timeout)
    except (ValueError, TimeoutError) as exc:
        return fail(args.command, str(exc))
    print(f"{'stopped' if mode['stopped'] else 'released'}: {mode['reason']}")
    return 0
