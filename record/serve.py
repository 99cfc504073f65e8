"""`hexwire record --serve`: the recorder's closed files, to those the edge's access control lets ask
(the operator role: hexwire/roles.py RECORDINGS), on one queryable under hex/<r>/recordings/**:

- `recordings/list`: a recordings_list message (schemas/zenoh/recordings_list.schema.json): each
  closed file's name, size and sha256, the open one, the unfinished ones;
- `recordings/file?name=NAME;offset=N;length=L`: the bytes of NAME from N, at most L (default and
  bound keys.json recording.pull_chunk_max_bytes), raw in the reply's payload; an error reply says
  what was refused.

A file is served only when it is closed: its name is the recorder's own (ownfiles.py), it is not the
file being written, has no journal beside it and is a finished MCAP file. Anything else, a name
with a path in it above all, is refused by name, never looked up.

The queries are taken from zenoh's channel by a thread of this module, never in a zenoh callback:
hashing or reading a file must not hold zenoh's one worker thread, where the recorder's subscriber
runs (hexwire/zsession.py). Each file's sha256 is computed once, the first time it is listed (a
closed file never changes)."""

from __future__ import annotations

import hashlib
import os
import threading
import time
from pathlib import Path

from hexwire import schemas
from hexwire.record.journal import journal_path
from hexwire.record.ownfiles import finished, is_own_name, scan

CHUNK_MAX_BYTES = schemas.load("keys.json")["recording"]["pull_chunk_max_bytes"]


class Refused(ValueError):
    """A request served nothing; the message says why (the error reply's payload)."""


def _count(value: str | None, what: str, default: int | None = None) -> int:
    if value is None and default is not None:
        return default
    if value is None or not value.isdigit() or len(value) > 19:
        raise Refused(f"{what} {value!r}: a whole number of bytes, 0 or more")
    return int(value)


class Folder:
    """The served view of the recorder's folder; `open_name` is the file being written (the writer
    loop sets it)."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        self.open_name: str | None = None
        self._sha: dict[tuple[str, int, int], str] = {}  # (name, size, mtime_ns) -> sha256
        self._seq = 0

    def _closed(self, name: str) -> bool:
        path = self.folder / name
        return name != self.open_name and not os.path.exists(journal_path(path)) and finished(path)

    def _sha256(self, name: str, size: int, mtime_ns: int) -> str:
        key = (name, size, mtime_ns)
        if key not in self._sha:
            with open(self.folder / name, "rb") as f:
                self._sha[key] = hashlib.file_digest(f, "sha256").hexdigest()
        return self._sha[key]

    def listing(self, now_ns: int) -> dict:
        files, unfinished = [], []
        for f in scan(self.folder):
            if f.name == self.open_name or not (self.folder / f.name).is_file():
                continue  # being written; or a journal alone, or gone meanwhile (the disk budget)
            if f.journal or not self._closed(f.name):
                unfinished.append(f.name)
                continue
            try:
                files.append({"name": f.name, "size": f.size, "sha256": self._sha256(f.name, f.size, f.mtime_ns)})
            except OSError:
                continue  # gone meanwhile (the disk budget)
        message = {"stamp_ns": now_ns, "seq": self._seq, "files": files, "open": self.open_name,
                   "unfinished": unfinished, "chunk_max_bytes": CHUNK_MAX_BYTES}
        self._seq += 1
        return message

    def chunk(self, name: str | None, offset: str | None, length: str | None) -> bytes:
        if name is None:
            raise Refused("no name= given (recordings/file?name=NAME;offset=N)")
        if not is_own_name(name):
            raise Refused(f"name {name!r}: not one of the recorder's files (hexwire-YYYYMMDD-HHMMSS-NNN.mcap)")
        start = _count(offset, "offset")
        n = _count(length, "length", CHUNK_MAX_BYTES)
        if not 0 < n <= CHUNK_MAX_BYTES:
            raise Refused(f"length {n}: from 1 to {CHUNK_MAX_BYTES} bytes")
        path = self.folder / name
        if not path.is_file():
            raise Refused(f"{name}: no such recording (deleted by the disk budget?)")
        if not self._closed(name):
            raise Refused(f"{name}: not closed (being written, or never finished): not served")
        with open(path, "rb") as f:
            size = os.fstat(f.fileno()).st_size
            if start > size:
                raise Refused(f"offset {start}: beyond the end of {name} ({size} bytes)")
            f.seek(start)
            return f.read(n)


class Server:
    """The queryable hex/<robot>/recordings/** of a session, answered by a thread of its own."""

    def __init__(self, session, robot: str, folder: str | Path, say):
        self.folder = Folder(folder)
        self._list_key = schemas.key("recordings_list", robot)
        self._file_key = schemas.key("recordings_file", robot)
        self._say = say
        self.served = {"lists": 0, "chunks": 0, "bytes": 0, "refused": 0}
        self._queryable = session.declare_queryable(f"hex/{robot}/recordings/**")
        self._thread = threading.Thread(target=self._run, name="hexwire-record-serve", daemon=True)
        self._thread.start()

    def _answer(self, query) -> None:
        key = str(query.key_expr)
        try:
            if key == self._list_key:
                query.reply(key, schemas.canonical_json(self.folder.listing(time.time_ns())))
                self.served["lists"] += 1
            elif key == self._file_key:
                p = query.parameters
                data = self.folder.chunk(p.get("name"), p.get("offset"), p.get("length"))
                query.reply(key, data)
                self.served["chunks"] += 1
                self.served["bytes"] += len(data)
            else:
                raise Refused(f"{key}: ask {self._list_key} or {self._file_key}?name=NAME;offset=N")
        except Refused as exc:
            self.served["refused"] += 1
            query.reply_err(str(exc))
        except OSError as exc:
            query.reply_err(f"{key}: {exc.strerror}")

    def _run(self) -> None:
        for query in self._queryable:  # ends when the queryable is undeclared
            with query:  # finalised on leaving, so the asker's get ends at once
                try:
                    self._answer(query)
                except Exception as exc:  # noqa: BLE001 - a reply that cannot go (the asker gone) ends nothing
                    self._say(f"serve: {str(query.key_expr)}: {type(exc).__name__}: {exc}")

    def close(self) -> None:
        self._queryable.undeclare()
        self._thread.join(5)
