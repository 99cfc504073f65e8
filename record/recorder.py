"""The recorder: every message it is handed to MCAP files, rotated by size or age (`hexwire record`
and `hexwire edge --record` feed it; cli.py).

Durability: each message goes to the MCAP file's open chunk and, with one write() at once, to the
file's side journal (journal.py), so a kill -9 loses only messages that had not reached the
recorder. Once a second the chunk is closed, the file fsync'd and the journal emptied; a power
cut therefore loses at most about the last second (the journal is not fsync'd, and whatever the
kernel had not yet written of it is gone). `hexwire record --recover` merges both."""

from __future__ import annotations

import collections
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

from hexwire import __version__, schemas
from hexwire.record.journal import Journal, journal_path
from hexwire.record.mcap_log import McapLog, refused_topic
from hexwire.refusals import Refusals

FLUSH_EVERY_S = 1.0          # close the chunk, fsync the file, empty the journal
QUEUE_MAX_MESSAGES = 20_000  # what the zenoh callback may queue for the writer, beyond that: dropped
QUEUE_MAX_BYTES = 64 * 1024 * 1024
DROP_LOG_EVERY_S = 5.0
STATUS_EVERY_S = 1.0         # --status FILE: rewritten this often by the loop that writes (a heartbeat)


def git_revision() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=Path(__file__).parent,
                             capture_output=True, text=True, timeout=5)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def log_line(line: str) -> None:
    print(f"hexwire record: {line}", file=sys.stderr, flush=True)


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


class Recorder:
    """Writes messages to MCAP, rotating by size or age; time comes in from the caller. Refused
    payloads (hexwire.payload) are kept raw on channels of their own, counted per key and reason
    and logged at most every few seconds per key and reason through `say`."""

    def __init__(self, out: str, metadata: dict[str, str], rotate_bytes: int | None = None,
                 rotate_ns: int | None = None, say=log_line, walls: list | None = None):
        path = Path(out)
        self._dir_mode = out.endswith(os.sep) or path.is_dir()
        if self._dir_mode:
            path.mkdir(parents=True, exist_ok=True)
        elif not path.parent.exists():
            raise SystemExit(f"hexwire record: folder {path.parent} does not exist")
        self._out = path
        self._metadata = metadata
        self._rotate_bytes = rotate_bytes
        self._rotate_ns = rotate_ns
        self._say = say
        self._walls = walls  # the maze's wall segments for the Foxglove scene (mcap_log.py), None: unknown
        self._index = 0
        self._file = None
        self._log: McapLog | None = None
        self._journal: Journal | None = None
        self._opened_ns = 0
        self._last_flush_ns = 0
        self._file_dropped = 0
        self.files: list[Path] = []
        self.messages = 0
        self.refusals = Refusals()
        self.dropped = 0

    def _next_path(self, now_ns: int) -> Path:
        if self._dir_mode:
            stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime(now_ns / 1e9))
            return self._out / f"hexwire-{stamp}-{self._index:03d}.mcap"
        if self._index == 0:
            return self._out
        return self._out.with_name(f"{self._out.stem}.{self._index:03d}{self._out.suffix or '.mcap'}")

    def _open(self, now_ns: int) -> None:
        path = self._next_path(now_ns)
        self._file = open(path, "wb")
        self._log = McapLog(self._file, dict(self._metadata, file_index=str(self._index)), walls=self._walls)
        self._file.flush()  # header and metadata on disk at once: a recovery has them even with no chunk
        self._journal = Journal(journal_path(path))
        _fsync_dir(path.parent)
        self._opened_ns = self._last_flush_ns = now_ns
        self._file_dropped = 0
        self.files.append(path)
        self._index += 1

    def _close(self) -> None:
        if self._log is not None:
            extra = {"hexwire_dropped": {"messages": self._file_dropped}} if self._file_dropped else None
            self._log.finish(extra)
            os.fsync(self._file.fileno())
            self._file.close()
            self._journal.remove()  # only once the finished file is on disk
            self._log = self._file = self._journal = None

    def write(self, key: str, payload: bytes, now_ns: int) -> None:
        if self._log is None:
            self._open(now_ns)
        elif ((self._rotate_bytes and self._file.tell() >= self._rotate_bytes)
              or (self._rotate_ns and now_ns - self._opened_ns >= self._rotate_ns)):
            self._close()
            self._open(now_ns)
        index = self._log.messages
        refused = self._log.write(key, payload, now_ns)
        self._journal.append(index, now_ns, key, payload)
        self.messages += 1
        if refused is not None:
            reason, detail = refused
            line = self.refusals.refuse(key, reason, detail, now_ns)
            if line:
                self._say(f"{line}; kept as raw bytes on {refused_topic(key, reason)}")

    def count_dropped(self, n: int) -> None:
        """Messages lost before they reached the recorder (its queue was full)."""
        self.dropped += n
        self._file_dropped += n

    def tick(self, now_ns: int) -> None:
        if self._log is not None and now_ns - self._last_flush_ns >= FLUSH_EVERY_S * 1e9:
            self._log.flush()
            os.fsync(self._file.fileno())
            self._journal.reset()  # after the fsync: what it held is in the file's chunks, on disk
            self._last_flush_ns = now_ns

    def close(self) -> None:
        self._close()

    def summary(self) -> dict:
        return {"messages": self.messages, "files": [str(p) for p in self.files],
                "refused": self.refusals.as_dict(), "dropped": self.dropped}


class Inbox:
    """What the zenoh callback hands to the writer: bounded in messages and bytes, so a flood or
    huge payloads cannot exhaust the memory; what does not fit is dropped and counted."""

    def __init__(self, max_messages: int = QUEUE_MAX_MESSAGES, max_bytes: int = QUEUE_MAX_BYTES):
        self.max_messages = max_messages
        self.max_bytes = max_bytes
        self._items: collections.deque = collections.deque()
        self._bytes = 0
        self._ready = threading.Condition()
        self.dropped = 0
        self.dropped_bytes = 0

    def offer(self, key: str, size: int, take_payload, now_ns: int) -> bool:
        """Queue a message of `size` bytes; `take_payload()` copies it out only if it fits."""
        with self._ready:
            if len(self._items) >= self.max_messages or self._bytes + size > self.max_bytes:
                self.dropped += 1
                self.dropped_bytes += size
                return False
            self._bytes += size
        try:
            data = take_payload()
        except BaseException:
            with self._ready:
                self._bytes -= size
            raise
        with self._ready:
            self._bytes += len(data) - size
            self._items.append((key, data, now_ns))
            self._ready.notify()
        return True

    def take(self, timeout_s: float):
        """The oldest message (key, payload, receive time) or None after timeout_s."""
        with self._ready:
            if not self._items and not self._ready.wait_for(lambda: self._items, timeout_s):
                return None
            item = self._items.popleft()
            self._bytes -= len(item[1])
            return item


def write_status(path: str, status: dict) -> str | None:
    """The summary so far, replacing the file at once (a reader never sees half of it); what went
    wrong, if anything."""
    tmp = f"{path}.tmp"
    try:
        with open(tmp, "w") as f:
            json.dump(dict(status, stamp_ns=time.time_ns()), f)
        os.replace(tmp, path)
    except OSError as exc:
        return f"--status {path}: {exc.strerror}"
    return None


def default_metadata(robot: str, extra: dict[str, str]) -> dict[str, str]:
    meta = {"robot": robot, "hexwire_version": __version__, "git_revision": git_revision()}
    meta.update(extra)
    return meta


def query_brain_params(session, robot: str) -> str | None:
    try:
        for reply in session.get(schemas.key("params_brain", robot), timeout=1.0):
            if reply.ok is not None:
                return reply.ok.payload.to_bytes().decode("utf-8", "replace")
    except Exception:  # no brain running is normal; the metadata then says so
        return None
    return None
