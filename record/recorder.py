"""The recorder: every message it is handed to MCAP files, rotated by size or age (`hexwire record`
and `hexwire edge --record` feed it; cli.py).

Durability: the messages the writer takes from its inbox at once (a batch: one message at a
live run's rates, up to BATCH_MAX under a flood) go with one write() to the file's side journal
(journal.py), then to the MCAP file's open chunk, so a kill -9 loses only messages that had not
reached the recorder. Once a second the chunk is closed, the file fsync'd and the journal emptied;
a power cut therefore loses at most about the last second (the journal is not fsync'd, and
whatever the kernel had not yet written of it is gone). `hexwire record --recover` merges both."""

from __future__ import annotations

import collections
import json
import operator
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
QUEUE_MAX_MESSAGES = 20_000  # what the inbox may hold for the writer, beyond that: dropped
QUEUE_MAX_BYTES = 64 * 1024 * 1024
BATCH_MAX = 64               # messages the writer takes from the inbox at once (one journal write), then pulls
PULL_FIFO = 256              # samples zenoh holds for the writer between two pulls (its default handler's size)
IDLE_PULL_FIRST_S = 0.0005   # nothing came: the writer looks again after this, doubling up to
IDLE_PULL_MAX_S = 0.008
DROP_LOG_EVERY_S = 5.0
STATUS_EVERY_S = 1.0         # --status FILE: rewritten this often by the loop that writes (a heartbeat)
_PAYLOAD = operator.itemgetter(1)  # of an inbox item (key, payload, receive time)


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

    def _rotation_due(self, now_ns: int) -> bool:
        return bool((self._rotate_bytes and self._file.tell() >= self._rotate_bytes)
                    or (self._rotate_ns and now_ns - self._opened_ns >= self._rotate_ns))

    def write(self, key: str, payload: bytes, now_ns: int) -> None:
        self.write_batch([(key, payload, now_ns)])

    def write_batch(self, items: list) -> None:
        """Messages (key, payload, receive time) in the order received: each run of them that goes
        to one file is in its journal (one write) before the file's chunk has it. A new file is
        started by age at the message that is due, by size at the start of a batch."""
        i, n = 0, len(items)
        while i < n:
            now_ns = items[i][2]
            if self._log is None:
                self._open(now_ns)
            elif self._rotation_due(now_ns):
                self._close()
                self._open(now_ns)
            j = n
            if self._rotate_ns:
                until = self._opened_ns + self._rotate_ns
                j = next((k for k in range(i + 1, n) if items[k][2] >= until), n)
            run = items if (i, j) == (0, n) else items[i:j]
            log = self._log
            first = log.messages  # each write() adds one (its JSON or its raw channel): the journal's indexes
            self._journal.append_many(first, run)
            try:
                for key, payload, t in run:
                    refused = log.write(key, payload, t)
                    if refused is not None:
                        reason, detail = refused
                        line = self.refusals.refuse(key, reason, detail, t)
                        if line:
                            self._say(f"{line}; kept as raw bytes on {refused_topic(key, reason)}")
            finally:
                self.messages += log.messages - first
            i = j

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
    """What zenoh hands to the writer: bounded in messages and bytes, so a flood or huge payloads
    cannot exhaust the memory; what does not fit is dropped before it is copied, and counted.

    `subscriber`: a zenoh subscriber declared with `zenoh.handlers.FifoChannel(PULL_FIFO)`; take_batch
    pulls its samples in the writer's own thread, between batches of at most BATCH_MAX. Why not a
    callback: zenoh runs a Python callback in a thread of its own that releases and takes the GIL
    again for every sample, and a thread doing that starves a busy one (CPython asks the holder
    to let go only after 5 ms without any switch): under a flood the writer got one batch of 1024
    every third of a second, about 3000 messages a second, and the inbox overflowed. Without
    `subscriber`, offer() is the callback (the lock: zenoh may call it from several threads)."""

    def __init__(self, max_messages: int = QUEUE_MAX_MESSAGES, max_bytes: int = QUEUE_MAX_BYTES, subscriber=None):
        self.max_messages = max_messages
        self.max_bytes = max_bytes
        self._items: collections.deque = collections.deque()
        self._lock = threading.Lock()
        self._bytes_in = 0   # queued so far (offer: under the lock)
        self._bytes_out = 0  # taken so far (the writer's alone)
        self._wake = threading.Event()
        self._asleep = False
        self._fifo = subscriber.handler if subscriber is not None else None
        self.dropped = 0
        self.dropped_bytes = 0

    def offer(self, key: str, size: int, take_payload, now_ns: int) -> bool:
        """Queue a message of `size` bytes; `take_payload()` copies it out only if it fits."""
        with self._lock:
            if len(self._items) >= self.max_messages or self._bytes_in - self._bytes_out + size > self.max_bytes:
                self.dropped += 1
                self.dropped_bytes += size
                return False
            self._bytes_in += size
        try:
            data = take_payload()
        except BaseException:
            with self._lock:
                self._bytes_in -= size
            raise
        if len(data) != size:
            with self._lock:
                self._bytes_in += len(data) - size
        self._items.append((key, data, now_ns))
        if self._asleep:
            self._wake.set()
        return True

    def _pull(self) -> None:
        """What the subscriber's FIFO holds, into the inbox (the writer's thread: no lock)."""
        try_recv, items, clock = self._fifo.try_recv, self._items, time.time_ns
        most, room = self.max_messages, self.max_bytes - (self._bytes_in - self._bytes_out)
        queued = 0
        try:
            while (sample := try_recv()) is not None:
                payload = sample.payload
                size = len(payload)
                if len(items) >= most or size > room:
                    self.dropped += 1
                    self.dropped_bytes += size
                    continue
                data = payload.to_bytes()
                room -= len(data)
                queued += len(data)
                items.append((str(sample.key_expr), data, clock()))
        except Exception:  # zenoh.ZError: undeclared, and all it held taken
            pass
        finally:
            self._bytes_in += queued

    def _wait_pulling(self, timeout_s: float) -> None:
        """Pull until something comes or timeout_s passes, sleeping a little longer each time."""
        deadline = time.monotonic() + timeout_s
        pause = IDLE_PULL_FIRST_S
        while not self._items:
            left = deadline - time.monotonic()
            if left <= 0:
                return
            time.sleep(min(pause, left))
            pause = min(2 * pause, IDLE_PULL_MAX_S)
            self._pull()

    def take_batch(self, timeout_s: float, most: int = BATCH_MAX) -> list:
        """The oldest messages (key, payload, receive time), at most `most`, waiting up to timeout_s
        for one; [] if none came."""
        items = self._items
        if self._fifo is not None:
            self._pull()
            if not items:
                self._wait_pulling(timeout_s)
        elif not items:
            self._asleep = True
            self._wake.clear()
            if not items:  # again: a message queued before the callback could see _asleep
                self._wake.wait(timeout_s)
            self._asleep = False
        if not items:
            return []
        batch = [items.popleft() for _ in range(min(len(items), most))]
        self._bytes_out += sum(map(len, map(_PAYLOAD, batch)))
        return batch

    def take(self, timeout_s: float):
        """The oldest message (key, payload, receive time) or None after timeout_s."""
        batch = self.take_batch(timeout_s, 1)
        return batch[0] if batch else None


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
