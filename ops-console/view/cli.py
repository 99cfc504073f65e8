"""`hexwire view`: a recording, or the robot live, in the rerun viewer.

    hexwire view FILE.mcap [--out FILE.rrd] [--maze FILE] [--spawn]
    hexwire view --live [--robot ID] [--zenoh-config FILE] [--duration S] [--out FILE.rrd] [--maze FILE] [--spawn]
"""

from __future__ import annotations

import argparse
import os
import queue
import signal
import sys
import time
from pathlib import Path

from hexwire import payload as hexwire_payload
from hexwire import progress, schemas
from hexwire.ops.view.entities import items
from hexwire.ops.view.rerun_log import Columns, log_item, log_path, log_world, new_stream
from hexwire.record.recording import RecordingError, load
from hexwire.refusals import Refusals
from hexwire.maze import MAZES_DIR
from hexwire.maze import load as load_maze
from hexwire.stopflag import StopFlag
from hexwire.usage import fail
from hexwire.zsession import open_session


class ViewError(ValueError):
    pass


def maze_segments(path: str) -> list[tuple[float, float, float, float]]:

    try:
        return list(load_maze(path).segments)
    except OSError as exc:
        raise ViewError(f"--maze {path}: {exc.strerror}") from None
    except ValueError as exc:  # MazeError names file:line:column
        raise ViewError(f"--maze: {exc}") from None


def recorded_maze(recording) -> str | None:
    """The maze file the recording's metadata names, if it is on this machine."""
    name = recording.metadata.get("hexwire", {}).get("maze")
    if not name:
        return None
    path = MAZES_DIR / f"{name}.maze"
    return str(path) if path.is_file() else None


def attach_sinks(stream, out: str | None, spawn: bool) -> str | None:
    """File and/or a spawned viewer; with neither, serve over gRPC and return the address."""
    import rerun as rr  # noqa: PLC0415

    sinks = []
    if spawn:
        stream.spawn(connect=False)
        sinks.append(rr.GrpcSink())
    if out:
        sinks.append(rr.FileSink(out))
    if sinks:
        stream.set_sinks(*sinks)
        return None
    return stream.serve_grpc()


def convert(recording, out: str | None, maze: str | None, spawn: bool = False) -> dict:
    """The recording as a rerun recording; returns a summary with the row count per entity."""

    robot = recording.robot
    columns = Columns()
    start = recording.records[0].log_time_ns if recording.records else 0
    shown = 0
    for r in recording.records:
        if robot and r.robot != robot:
            continue
        try:
            found = items(r.name, r.message)
        except ValueError as exc:
            raise ViewError(f"{recording.path}: at {(r.log_time_ns - start) / 1e9:.3f} s: {exc}") from None
        stamp = r.message.get("stamp_ns") if found else None
        for item in found:
            columns.add(r.log_time_ns - start, stamp if isinstance(stamp, int) else None, item)
        shown += bool(found)
    stream = new_stream(Path(recording.path).stem)
    attach_sinks(stream, out, spawn)
    log_world(stream, maze_segments(maze) if maze else None)
    counts = columns.send(stream)
    log_path(stream, columns.poses())
    stream.flush()
    stream.disconnect()
    return {"file": recording.path, "out": out, "robot": robot, "messages_shown": shown,
            "maze": maze, "truth": bool(columns.poses()), "entities": counts}


class LiveView:
    """Messages under hex/<robot>/** into a rerun stream as they come. The zenoh callback only
    enqueues; `run` logs on the calling thread."""

    def __init__(self, session, robot: str, stream):
        self.stream = stream
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()
        self.poses: list[tuple[float, float, float]] = []
        self.logged = 0
        self.refusals = Refusals()
        self._start_ns = time.monotonic_ns()
        self._sub = session.declare_subscriber(
            f"hex/{robot}/**", lambda s: self.inbox.put((str(s.key_expr), s.payload.to_bytes(), time.monotonic_ns())))

    def handle(self, key: str, payload: bytes, received_ns: int) -> None:

        found = schemas.match_key(key)
        if not found:
            return
        name, schema = found[0]["name"], schemas.schema_name_of(found[0])
        if schema is None:
            return
        try:
            message = hexwire_payload.decode(schema, payload)
            shown = items(name, message)
        except schemas.MessageError as exc:
            line = self.refusals.refuse(name, exc.code, str(exc), received_ns)
            if line:
                print(f"hexwire view: {key}: not shown: {line}", file=sys.stderr, flush=True)
            return
        stamp = message.get("stamp_ns")
        for item in shown:
            log_item(self.stream, received_ns - self._start_ns, stamp if isinstance(stamp, int) else None, item)
            if item.kind == "pose":
                self.poses.append(item.value)
        self.logged += bool(shown)

    def run(self, stop: StopFlag, duration_s: float | None) -> None:
        deadline = None if duration_s is None else time.monotonic() + duration_s
        while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
            try:
                self.handle(*self.inbox.get(timeout=0.05))
            except queue.Empty:
                continue

    def close(self) -> None:
        self._sub.undeclare()


def run_live(args) -> int:


    try:
        schemas.key("sensor_ranges", args.robot)
    except ValueError as exc:
        return fail("view", f"--robot: {exc}")
    if args.duration is not None and not args.duration > 0:
        return fail("view", f"--duration {args.duration}: must be more than 0 seconds")
    try:
        segments = maze_segments(args.maze) if args.maze else None
        _check_out(args.out)
    except ViewError as exc:
        return fail("view", str(exc))
    try:
        session = open_session(args.zenoh_config)
    except Exception as exc:  # ZenohSessionError names the cause; zenoh's own errors too
        return fail("view", f"cannot start the zenoh session: {exc}")
    stream = new_stream(f"{args.robot}-live-{time.strftime('%Y%m%d-%H%M%S', time.gmtime())}")
    address = attach_sinks(stream, args.out, args.spawn)
    if address:
        print(f"hexwire view: serving at {address} (open it with `rerun {address}`)", flush=True)
    log_world(stream, segments)
    stop = StopFlag()
    previous = {s: signal.signal(s, stop.set) for s in (signal.SIGINT, signal.SIGTERM)}
    view = LiveView(session, args.robot, stream)
    try:
        view.run(stop, args.duration)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        view.close()
        session.close()
        log_path(stream, view.poses)
        stream.flush()
        stream.disconnect()
    print(f"hexwire view: {view.logged} messages from hex/{args.robot}/**" + (f" in {args.out}" if args.out else ""),
          flush=True)
    return 0


def _check_out(out: str | None) -> None:
    if out is None:
        return
    if not out.endswith(".rrd"):
        raise ViewError(f"--out {out}: a rerun recording's name ends in .rrd")
    folder = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(folder):
        raise ViewError(f"--out {out}: folder {folder} does not exist")


def run_view(args) -> int:
    try:
        import rerun  # noqa: F401, PLC0415 - an optional dependency, the `view` extra
    except ImportError:
        return fail("view", "rerun-sdk is not installed: pip install -e '.[view]'")
    if args.live:
        if args.file:
            return fail("view", "give either a recording or --live, not both")
        return run_live(args)
    if not args.file:
        return fail("view", "give a recording (FILE.mcap) or --live")
    for flag in ("duration", "zenoh_config"):
        if getattr(args, flag) is not None:
            return fail("view", f"--{flag.replace('_', '-')} is for --live only")
    out = args.out or str(Path(args.file).with_suffix(".rrd"))
    try:
        _check_out(out)
        with progress.bar(f"reading {os.path.basename(args.file)}", " msg") as b:
            recording = load(args.file, progress.tracker(b))
        maze = args.maze or recorded_maze(recording)
        if args.maze:
            maze_segments(args.maze)  # refuse a bad maze before writing anything
        elif maze is None and recording.metadata.get("hexwire", {}).get("maze"):
            print(f"hexwire view: maze '{recording.metadata['hexwire']['maze']}' not found in {MAZES_DIR}: walls not "
                  f"drawn (pass --maze FILE)", file=sys.stderr)
        summary = convert(recording, out, maze, args.spawn)
    except (RecordingError, ViewError) as exc:
        return fail("view", str(exc))
    rows = sum(summary["entities"].values())
    print(f"hexwire view: {args.file} -> {out}: {summary['messages_shown']} messages, {len(summary['entities'])} "
          f"series and logs, {rows} rows" + ("" if summary["truth"] else " (no simulator truth in it)"))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("view", help="a recording, or the robot live, in the rerun viewer",
                       description="Converts an MCAP recording into a rerun recording (maze, true path and pose, "
                       "ranges, regulation terms, walks, edge statistics as series, decisions and modes as logs), "
                       "or logs the robot's messages live.")
    p.add_argument("file", nargs="?", help="an MCAP recording")
    p.add_argument("--out", metavar="FILE.rrd", help="rerun recording to write (default: next to the input, .rrd)")
    p.add_argument("--maze", metavar="FILE", help="maze file to draw (default: the one the recording names, "
                   "from the repository's mazes/)")
    p.add_argument("--spawn", action="store_true", help="open the rerun viewer and stream to it")
    p.add_argument("--live", action="store_true", help="subscribe to hex/<robot>/** instead of reading a file")
    p.add_argument("--robot", default="hex1", metavar="ID", help="robot id for --live (default hex1)")
    p.add_argument("--zenoh-config", metavar="FILE", help="zenoh config file for --live (default: peer, loopback)")
    p.add_argument("--duration", type=float, metavar="S", help="with --live: stop after S seconds (default: Ctrl-C)")
    p.set_defaults(run=run_view)
