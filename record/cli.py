"""`hexwire record`: every zenoh message under a key expression to MCAP files (recorder.py), and
`--recover` of a file a crash left behind (recover.py).

This command line sits above the simulator in the layering (tests/test_import_direction.py): it
finds the walls of the maze `--meta maze=NAME` names among the shipped mazes (hexwire.sim.maze)
for the recording's Foxglove scene; the recorder itself only takes the wall segments."""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time

from hexwire import schemas
from hexwire.record.recorder import (
    DROP_LOG_EVERY_S,
    STATUS_EVERY_S,
    Inbox,
    Recorder,
    default_metadata,
    log_line,
    query_brain_params,
    write_status,
)
from hexwire.record.recover import RecoverError, recover
from hexwire.sim.maze import MAZES_DIR, MazeError
from hexwire.sim.maze import load as load_maze
from hexwire.usage import fail
from hexwire.zsession import ZenohSessionError, open_session


def shipped_maze_walls(name: str | None) -> tuple[list | None, str]:
    """The wall segments of the shipped maze NAME (mazes/NAME.maze), and what to say about it."""
    if not name:
        return None, "no --meta maze=NAME: the Foxglove scene has the robot and its rays, no walls"
    path = MAZES_DIR / f"{name}.maze"
    if "/" in name or not path.is_file():
        return None, f"maze {name!r} is not one of the shipped mazes: the Foxglove scene has no walls"
    try:
        return list(load_maze(path).segments), f"Foxglove scene: the walls of {path.name}"
    except MazeError as exc:
        return None, f"maze {name!r}: {exc}: the Foxglove scene has no walls"


def run_record(args) -> int:
    if args.recover:
        broken, out = args.recover
        try:
            result = recover(broken, out)
        except RecoverError as exc:
            print(f"hexwire record --recover: {exc}", file=sys.stderr)
            return 1
        print(json.dumps({"recovered_messages": result.messages, "channels": result.channels,
                          "stopped_by": result.stopped_by, "from_journal": result.from_journal,
                          "journal": result.journal, "missing": result.missing, "out": out}))
        return 0

    extra = {}
    for item in args.meta:
        if "=" not in item:
            print(f"hexwire record: --meta '{item}' is not KEY=VALUE", file=sys.stderr)
            return 2
        k, v = item.split("=", 1)
        extra[k] = v
    try:
        session = open_session(args.zenoh_config)
    except ZenohSessionError as exc:
        return fail("record", str(exc))
    params = query_brain_params(session, args.robot)
    extra.setdefault("brain_params", params if params is not None else "none (no brain answered)")
    walls, said = shipped_maze_walls(extra.get("maze"))
    log_line(said)
    rec = Recorder(args.out, default_metadata(args.robot, extra),
                   int(args.rotate_mb * 1e6) if args.rotate_mb else None,
                   int(args.rotate_s * 1e9) if args.rotate_s else None, walls=walls)
    inbox = Inbox()
    sub = session.declare_subscriber(
        args.keys, lambda s: inbox.offer(str(s.key_expr), len(s.payload), s.payload.to_bytes, time.time_ns()))
    token = session.liveliness().declare_token(schemas.key("alive", args.robot, role="recorder", id=str(os.getpid())))
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append("SIGTERM"))
    print(f"hexwire record: {args.keys} -> {args.out}", file=sys.stderr, flush=True)
    dropped_logged, dropped_logged_ns = 0, 0
    status_ns, status_problem = 0, None

    def note_drops(now_ns: int, final: bool = False) -> None:
        nonlocal dropped_logged, dropped_logged_ns
        if inbox.dropped > rec.dropped:
            rec.count_dropped(inbox.dropped - rec.dropped)
        if rec.dropped > dropped_logged and (final or now_ns - dropped_logged_ns >= DROP_LOG_EVERY_S * 1e9):
            log_line(f"dropped {rec.dropped - dropped_logged} messages: the writer fell behind and its queue was full "
                 f"({inbox.max_messages} messages or {inbox.max_bytes // 2**20} MiB); {rec.dropped} dropped in all")
            dropped_logged, dropped_logged_ns = rec.dropped, now_ns

    try:
        while not stop:
            item = inbox.take(0.1)
            if item is not None:
                rec.write(*item)
            now = time.time_ns()
            note_drops(now)
            rec.tick(now)
            if args.status and now - status_ns >= STATUS_EVERY_S * 1e9:
                problem = write_status(args.status, rec.summary())
                if problem and problem != status_problem:
                    log_line(problem)
                status_ns, status_problem = now, problem
    except KeyboardInterrupt:
        pass
    finally:
        sub.undeclare()
        while (item := inbox.take(0)) is not None:  # what arrived before the subscriber went is written too
            rec.write(*item)
        note_drops(time.time_ns(), final=True)
        rec.close()
        token.undeclare()
        session.close()
    print(json.dumps(rec.summary()), flush=True)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("record", help="record zenoh messages to MCAP",
        description="Subscribes to a key expression (default hex/**) and writes every message to MCAP: one channel per key, its JSON schema, refused payloads kept raw; a side journal fsynced every second so a crash loses at most a second (--recover merges it).")
    p.add_argument("--out", metavar="PATH", default="recordings/live/", help="FILE or DIR/ (default recordings/live/)")
    p.add_argument("--keys", metavar="KEYEXPR", default="hex/**", help="key expression to record (default hex/**)")
    p.add_argument("--rotate-mb", metavar="MB", type=float, help="start a new file after this many MB")
    p.add_argument("--rotate-s", metavar="S", type=float, help="start a new file after this many seconds")
    p.add_argument("--robot", metavar="ID", default="hex1", help="robot id for the liveliness token and metadata")
    p.add_argument("--zenoh-config", metavar="FILE", help="a zenoh config file (default: loopback only)")
    p.add_argument("--meta", action="append", default=[], metavar="KEY=VALUE", help="extra metadata, e.g. maze=l-turn")
    p.add_argument("--status", metavar="FILE", help="rewrite FILE every second with the summary so far "
                   "(messages, refused payloads by key and reason, dropped, files): `hexwire run` watches it")
    p.add_argument("--recover", nargs=2, metavar=("BROKEN", "OUT"), help="recover the complete messages of a broken file")
    p.set_defaults(run=run_record)
