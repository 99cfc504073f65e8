"""`hexwire record`: every zenoh message under a key expression to MCAP files (recorder.py), and
`--recover` of a file a crash left behind (recover.py).

This command line sits above the simulator in the layering (tests/test_import_direction.py): it
finds the walls of the maze `--meta maze=NAME` names among the shipped mazes (hexwire.maze)
for the recording's Foxglove scene; the recorder itself only takes the wall segments."""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import time

import zenoh

from hexwire import schemas
from hexwire.record.budget import budget_bytes, enforce
from hexwire.record.gaps import GAP_S, GapMarks, LinkWatch
from hexwire.record.pull import Puller, PullError
from hexwire.record.recorder import (
    DROP_LOG_EVERY_S,
    PULL_FIFO,
    STATUS_EVERY_S,
    Inbox,
    Recorder,
    default_metadata,
    log_line,
    query_brain_params,
    write_status,
)
from hexwire.record.recover import RecoverError, recover
from hexwire.record.serve import Server
from hexwire.record.silence import Silence
from hexwire.maze import MAZES_DIR, MazeError
from hexwire.maze import load as load_maze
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


def keys_to_record(keys: str | None, robot: str, zenoh_config: str | None) -> str:
    """--keys, or the default: through a zenoh config (a robot's router) `hex/<robot>/**`, all its
    access control grants; on the loopback hub `hex/**`, every robot of this machine (`hexwire run
    --robots N`)."""
    if keys is None:
        keys = f"hex/{robot}/**" if zenoh_config else "hex/**"
    try:
        zenoh.KeyExpr(keys)
    except Exception:  # zenoh raises its own ZError for a malformed key expression
        raise ValueError(f"--keys {keys!r}: not a zenoh key expression (e.g. 'hex/{robot}/**')") from None
    return keys


def source_options(args) -> int | None:
    """Checks --rotate-mb, --rotate-s, --budget-mb, --serve and --gap-s (ValueError saying what is
    wrong); the budget in bytes, or None."""
    for flag, value in (("--rotate-mb", args.rotate_mb), ("--rotate-s", args.rotate_s)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ValueError(f"{flag} {value:g}: a number above 0")
    if not (math.isfinite(args.gap_s) and args.gap_s >= 0):
        raise ValueError(f"--gap-s {args.gap_s:g}: seconds, 0 or more (0: no silence marks)")
    dir_mode = args.out.endswith(os.sep) or os.path.isdir(args.out)
    if args.serve and not dir_mode:
        raise ValueError("--serve needs --out DIR/ (a folder, ending in /): it serves the recorder's own files of it")
    if args.budget_mb is None:
        return None
    return budget_bytes(args.budget_mb, args.rotate_mb, args.rotate_s, dir_mode)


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
        schemas.key("alive", args.robot, role="recorder", id="x")
        keys = keys_to_record(args.keys, args.robot, args.zenoh_config)
        budget = source_options(args)
    except ValueError as exc:
        return fail("record", str(exc))
    if args.zenoh_config and not zenoh.KeyExpr(f"hex/{args.robot}/**").includes(zenoh.KeyExpr(keys)):
        log_line(f"--keys {keys} is wider than hex/{args.robot}/**, all a robot's access control grants: through "
                 "its router zenoh drops such a subscription without a word")
    try:
        session = open_session(args.zenoh_config, wait=True, who="hexwire record")
    except ZenohSessionError as exc:
        return fail("record", str(exc))
    params = query_brain_params(session, args.robot)
    extra.setdefault("brain_params", params if params is not None else "none (no brain answered)")
    walls, said = shipped_maze_walls(extra.get("maze"))
    log_line(said)
    rec = Recorder(args.out, default_metadata(args.robot, extra),
                   int(args.rotate_mb * 1e6) if args.rotate_mb else None,
                   int(args.rotate_s * 1e9) if args.rotate_s else None, walls=walls)
    if budget is not None:
        enforce(args.out, budget, None, log_line)  # what an earlier run left
    server = Server(session, args.robot, args.out, log_line) if args.serve else None
    pending: list = []  # the batch taken, up to the next gap mark: written before the mark

    def write_pending() -> None:
        try:
            rec.write_batch(pending)
        finally:
            pending.clear()

    def write_mark(key: str, payload: bytes, t_ns: int) -> None:
        write_pending()
        rec.write(key, payload, t_ns)

    def write_taken(batch: list) -> None:
        for item in batch:
            marks.before(item[2])
            pending.append(item)
        write_pending()

    marks = GapMarks(args.robot, args.gap_s, LinkWatch(session), write_mark, log_line)
    files_seen = 0
    sub = session.declare_subscriber(keys, zenoh.handlers.FifoChannel(PULL_FIFO))
    inbox = Inbox(subscriber=sub)
    token = session.liveliness().declare_token(schemas.key("alive", args.robot, role="recorder", id=str(os.getpid())))
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append("SIGTERM"))
    print(f"hexwire record: {keys} -> {args.out}", file=sys.stderr, flush=True)
    silence = Silence(keys, args.robot, bool(args.zenoh_config), time.monotonic_ns())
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
            batch = inbox.take_batch(0.1)
            if batch:
                write_taken(batch)
            else:
                marks.idle(time.time_ns())
            if len(rec.files) != files_seen:  # a file opened: the one not to serve nor delete
                files_seen = len(rec.files)
                if server is not None:
                    server.folder.open_name = rec.files[-1].name
                if budget is not None:
                    enforce(args.out, budget, rec.files[-1], log_line)
            said = silence.heard(time.monotonic_ns()) if batch else silence.check(time.monotonic_ns())
            if said:
                log_line(said)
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
        while batch := inbox.take_batch(0):  # what arrived before the subscriber went is written too
            write_taken(batch)
        marks.close(time.time_ns())
        note_drops(time.time_ns(), final=True)
        rec.close()
        if server is not None:
            server.folder.open_name = None
            server.close()
        if budget is not None:
            enforce(args.out, budget, None, log_line)
        token.undeclare()
        session.close()
    print(json.dumps(dict(rec.summary(), gaps=marks.count)), flush=True)
    return 0


def run_pull(args) -> int:
    try:
        schemas.key("recordings_list", args.robot)
    except ValueError as exc:
        return fail("record pull", str(exc))
    if not (math.isfinite(args.timeout) and args.timeout > 0):
        return fail("record pull", f"--timeout {args.timeout:g}: seconds above 0")
    out = args.out or os.path.join("recordings", "pulled", args.robot, "")
    try:
        session = open_session(args.zenoh_config, who="hexwire record pull")
    except (ZenohSessionError, TimeoutError) as exc:
        return fail("record pull", str(exc))
    try:
        summary = Puller(session, args.robot, out, lambda line: print(f"hexwire record pull: {line}", file=sys.stderr,
                                                                       flush=True), args.timeout).run()
    except PullError as exc:
        print(f"hexwire record pull: {exc}", file=sys.stderr, flush=True)
        return 1
    finally:
        session.close()
    print(json.dumps(summary), flush=True)
    return 1 if summary["failed"] else 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("record", help="record zenoh messages to MCAP",
        description="Subscribes to a key expression (default hex/<robot>/** through a --zenoh-config, hex/** on the loopback hub) and writes every message to MCAP: one channel per key, its JSON schema, refused payloads kept raw; the file fsynced every second and a side journal of what came since, so a crash of the recorder or of the machine loses at most about a second (--recover merges the journal).")
    p.add_argument("--out", metavar="PATH", default="recordings/live/", help="FILE or DIR/ (default recordings/live/)")
    p.add_argument("--keys", metavar="KEYEXPR", help="key expression to record (default: hex/<robot>/** with "
                   "--zenoh-config, all a robot's access control grants; hex/** on the loopback hub)")
    p.add_argument("--rotate-mb", metavar="MB", type=float, help="start a new file after this many MB")
    p.add_argument("--rotate-s", metavar="S", type=float, help="start a new file after this many seconds")
    p.add_argument("--robot", metavar="ID", default="hex1", help="robot id (default hex1) for the default keys, "
                   "the liveliness token and metadata")
    p.add_argument("--zenoh-config", metavar="FILE", help="a zenoh config file (default: loopback only)")
    p.add_argument("--meta", action="append", default=[], metavar="KEY=VALUE", help="extra metadata, e.g. maze=l-turn")
    p.add_argument("--status", metavar="FILE", help="rewrite FILE every second with the summary so far "
                   "(messages, refused payloads by key and reason, dropped, files): `hexwire run` watches it")
    p.add_argument("--recover", nargs=2, metavar=("BROKEN", "OUT"), help="recover the complete messages of a broken file")
    p.add_argument("--budget-mb", metavar="MB", type=float, help="with --out DIR/ and rotation: when the closed files "
                   "of DIR add up to more than MB, delete the oldest (never the open one, never a file not named by a "
                   "recorder), each logged")
    p.add_argument("--serve", action="store_true", help="answer hex/<robot>/recordings/** with the closed files of "
                   "--out DIR/, for `hexwire record pull` (through a robot's router: a recorder certificate)")
    p.add_argument("--gap-s", metavar="S", type=float, default=GAP_S, help=f"mark a gap in the file after S s without "
                   f"a message (default {GAP_S:g}; 0: only when the link to the router is lost and back)")
    p.set_defaults(run=run_record)
    actions = p.add_subparsers(dest="record_action", metavar="ACTION")
    pull = actions.add_parser("pull", help="bring the robot's recordings to this machine",
                              description="Asks the robot's recorder (hexwire record --serve) for its closed files "
                              "and fetches those missing or partial in --out: sha256 checked, written as NAME.part "
                              "then renamed, resumed where a pull was cut short.")
    pull.add_argument("--zenoh-config", metavar="FILE", help="a zenoh config file, e.g. an operator's of hexwire keys "
                      "(default: loopback only)")
    pull.add_argument("--robot", metavar="ID", default="hex1", help="robot id (default hex1)")
    pull.add_argument("--out", metavar="DIR", help="where the files go (default recordings/pulled/<robot>/)")
    pull.add_argument("--timeout", metavar="S", type=float, default=10.0, help="seconds to wait for each answer "
                      "(default 10)")
    pull.set_defaults(run=run_pull)
