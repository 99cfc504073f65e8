"""`hexwire foxglove [--robot R] [--port N] [--host H] [--zenoh-config FILE] [--maze NAME|FILE]`: the
live bridge (bridge.py) on Foxglove's WebSocket protocol, 127.0.0.1:8765 by default (Foxglove's
own port). Runs until SIGINT or SIGTERM (or --duration), then prints its summary as one JSON
document on stdout."""

from __future__ import annotations

import argparse
import json
import sys
import signal
import threading
import time
from pathlib import Path

import foxglove

from hexwire import schemas
from hexwire.ops.foxglove.bridge import Bridge, Listener
from hexwire.record.recorder import Inbox
from hexwire.maze import MAZES_DIR, MazeError
from hexwire.maze import load as load_maze
from hexwire.usage import fail
from hexwire.zsession import ZenohSessionError, open_session

DEFAULT_PORT = 8765


def say(line: str) -> None:
    print(f"hexwire foxglove: {line}", file=sys.stderr, flush=True)


def maze_walls(spec: str | None) -> tuple[list | None, str]:
    """--maze FILE or the NAME of a shipped maze -> its wall segments, and what to say."""
    if not spec:
        return None, "no --maze: the scene has the robot and its rays, no walls"
    path = Path(spec) if Path(spec).is_file() else MAZES_DIR / f"{spec}.maze"
    maze = load_maze(path)  # MazeError for a missing or malformed file
    return list(maze.segments), f"the scene has the walls of {path}"


def run_foxglove(args) -> int:
    try:
        schemas.key("alive", args.robot, role="foxglove", id="0")
    except ValueError as exc:
        return fail("foxglove", f"--robot {args.robot!r}: {exc}")
    if not 0 <= args.port <= 65535:
        return fail("foxglove", f"--port {args.port}: not a TCP port")
    try:
        walls, said = maze_walls(args.maze)
    except MazeError as exc:
        return fail("foxglove", f"--maze: {exc}")
    try:
        session = open_session(args.zenoh_config)
    except ZenohSessionError as exc:
        return fail("foxglove", str(exc))
    context = foxglove.Context()
    bridge = Bridge(context, args.robot, walls)
    try:
        server = foxglove.start_server(name=f"hexwire {args.robot}", host=args.host, port=args.port, context=context,
                                       server_listener=Listener(bridge))
    except Exception as exc:  # the SDK raises its own error for a port in use or a bad host
        session.close()
        return fail("foxglove", f"cannot serve on {args.host}:{args.port}: {exc}")
    inbox = Inbox()
    keys = f"hex/{args.robot}/**"
    sub = session.declare_subscriber(
        keys, lambda s: inbox.offer(str(s.key_expr), len(s.payload), s.payload.to_bytes, time.time_ns()))
    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    say(said)
    say(f"{keys} -> ws://{args.host}:{server.port} (Foxglove: Open connection, Foxglove WebSocket)")
    deadline = time.monotonic() + args.duration if args.duration else None
    try:
        while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
            item = inbox.take(0.1)
            if item is not None:
                try:
                    bridge.handle(*item)
                except Exception as exc:  # nothing a publisher sends may stop the bridge
                    bridge.skipped[f"error {type(exc).__name__}"] += 1
    finally:
        sub.undeclare()
        server.stop()
        session.close()
        for s, handler in previous.items():
            signal.signal(s, handler)
    summary = bridge.summary()
    summary["dropped"] = inbox.dropped
    print(json.dumps(summary), flush=True)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("foxglove", help="live bridge from zenoh to Foxglove's WebSocket protocol",
        description="Serves one robot's zenoh messages (hex/<robot>/**) on Foxglove's WebSocket protocol with the "
                    "foxglove-sdk: each key on a JSON channel of its own, and the scene (maze walls, robot), the "
                    "pose (world -> base_link) and the IR and LIDAR rays as Foxglove messages. Open it in Foxglove "
                    "with Open connection > Foxglove WebSocket; ops-console/foxglove/hexwire-layout.json is a layout.")
    p.add_argument("--robot", default="hex1", metavar="ID", help="robot id (default hex1)")
    p.add_argument("--port", type=int, default=DEFAULT_PORT, metavar="N",
                   help=f"WebSocket port (default {DEFAULT_PORT}, Foxglove's own; 0: any free port)")
    p.add_argument("--host", default="127.0.0.1", metavar="HOST", help="address to listen on (default 127.0.0.1)")
    p.add_argument("--zenoh-config", metavar="FILE", help="a zenoh config file (default: loopback only)")
    p.add_argument("--maze", metavar="NAME|FILE", help="the maze for the walls in the scene: a file, or a shipped "
                   "maze's name (e.g. training)")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds (default: until Ctrl-C)")
    p.set_defaults(run=run_foxglove)
