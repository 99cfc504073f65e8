"""`hexwire console [--robot ID] [--port N] [--host ADDR] [--tokens] [--maze FILE] [--zenoh-config FILE]
[--node-id ID] [--recordings DIR] [--run-control PATH]`:
serve the web ops console (server.py) until SIGTERM or Ctrl-C. Beyond loopback (or with --tokens)
it prints two links with their tokens: the operator's, and a read-only one (auth.py)."""

from __future__ import annotations

import argparse
import logging
import os
import signal
from pathlib import Path

from hexwire import schemas
from hexwire.ops.console import auth
from hexwire.ops.console.server import Console, ConsoleServer
from hexwire.shutdown import close_all
from hexwire.maze import load
from hexwire.stopflag import StopFlag
from hexwire.usage import fail
from hexwire.zsession import open_session

log = logging.getLogger("hexwire.ops")


def maze_view(path: str) -> dict:
    """The maze as the page draws it: walls as segments in metres (origin south-west, y north)."""
    m = load(path)
    return {"name": m.name, "tile": m.tile, "width": m.width, "height": m.height,
            "segments": [list(s) for s in m.segments], "start": list(m.cell_centre(*m.start)),
            "start_heading": m.start_heading}


def default_recordings() -> str:
    repo = Path(__file__).resolve().parents[2] / "recordings"
    return str(repo) if repo.is_dir() else os.path.join(os.getcwd(), "recordings")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("console", help="the web ops console: steer the robot, watch telemetry, switch modes",
                       description="A web page (served on loopback by default) that shows the robot live and "
                       "sends walk, mode, neutral and servo-speed commands (source \"console\").")
    p.add_argument("--robot", default="hex1", metavar="ID", help="robot id (default hex1)")
    p.add_argument("--port", type=int, default=8470, metavar="N", help="HTTP port (default 8470; 0 = any free one)")
    p.add_argument("--host", metavar="ADDR", default="127.0.0.1", help="address to serve on (default 127.0.0.1); beyond "
                   "loopback every request needs a token: the console prints an operator's link and a read-only one")
    p.add_argument("--tokens", action="store_true", help="ask for a token on loopback too")
    p.add_argument("--maze", metavar="FILE", help="maze file to draw under the simulator's truth pose")
    p.add_argument("--zenoh-config", metavar="FILE", help="a zenoh config file (default: peer mode, loopback only)")
    p.add_argument("--recordings", metavar="DIR", default=default_recordings(),
                   help="the folder of MCAP recordings the Replay view opens (default: the repository's recordings/ "
                   "when it exists, else ./recordings)")
    p.add_argument("--live-recordings", metavar="DIR", help="the live recordings the Replay view lists too, as "
                   "live/NAME.mcap (default: the recordings folder's live/; `hexwire run` passes its --record-dir)")
    p.add_argument("--node-id", metavar="ID", help="id in the liveliness token hex/<r>/alive/console/<id> (default: the process id)")
    p.add_argument("--run-control", metavar="PATH", help="the Unix socket of `hexwire run` (it passes this): the page "
                   "offers a new run when a robot has left the maze")
    p.set_defaults(run=run_console)


def run_console(args) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s console %(levelname)s %(message)s")
    try:
        schemas.key("alive", args.robot, role="console", id="x")
    except ValueError as exc:
        return fail("console", str(exc))
    if not 0 <= args.port <= 65535:
        return fail("console", f"--port {args.port}: not a TCP port (0..65535)")
    maze = None
    if args.maze:
        try:
            maze = maze_view(args.maze)
        except (OSError, ValueError) as exc:  # MazeError is a ValueError with file:line:column
            return fail("console", f"--maze: {exc}")
    try:
        session = open_session(args.zenoh_config, wait=True, who="hexwire console")  # waits for the robot
    except Exception as exc:  # ZenohSessionError names the cause; zenoh's own errors too
        return fail("console", f"cannot start the zenoh session: {exc}")
    tokens = auth.Tokens() if args.tokens or auth.needs_tokens(args.host) else None
    console = Console(session, args.robot, maze, args.node_id or str(os.getpid()))
    try:
        server = ConsoleServer(console, args.host, args.port, args.recordings, tokens, args.run_control,
                               args.live_recordings)
    except OSError as exc:
        console.close()
        session.close()
        return fail("console", f"cannot serve on {args.host}:{args.port}: {exc.strerror or exc}")
    done = StopFlag()
    for s in (signal.SIGTERM, signal.SIGINT):
        signal.signal(s, done.set)
    server.start()
    if tokens is None:
        print(f"hexwire console: {server.url}", flush=True)
    else:  # plain HTTP: whoever can read the traffic can read the token (an ssh tunnel or a trusted network)
        print(f"hexwire console: {server.url}?token={tokens.operator} (the operator's link: it drives)\n"
              f"hexwire console: {server.url}?token={tokens.viewer} (read-only: it watches and cannot command)",
              flush=True)
    try:
        done.wait()
    finally:
        close_all("console", [("the web server's stop", server.stop), ("the console's close", console.close),
                              ("the zenoh session's close", session.close)])
    return 0
