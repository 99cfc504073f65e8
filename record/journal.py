"""The recorder's side journal: every message the recorder takes is appended to `<file>.journal`
before it goes to the MCAP file's open chunk, with one write() for all the messages taken at once
(recorder.py takes what its inbox holds, a batch; no buffering in this process beyond it), so a
kill -9 loses only what had not reached the recorder yet. The journal is emptied each time the
MCAP file's chunks have all been handed to the OS, and removed when the file is finished; so it
holds at most the messages of the last flush period. `hexwire record --recover` reads it after
the file's complete chunks and adds the messages they lack.

Format: the magic b"HXJOURNAL1\\n", then per message: u32 payload length, u16 key length,
u64 message index in the MCAP file (0 for its first message), u64 log time (ns), the key
(UTF-8), the payload, and a CRC-32 of everything before it in the entry (little-endian). A torn
or damaged tail ends the reading there."""

from __future__ import annotations

import os
import struct
import zlib
from dataclasses import dataclass

MAGIC = b"HXJOURNAL1\n"
_HEAD = struct.Struct("<IHQQ")
_CRC = struct.Struct("<I")


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


def journal_path(mcap_path) -> str:
    return f"{mcap_path}.journal"


@dataclass(frozen=True)
class Entry:
    index: int
    log_time_ns: int
    key: str
    payload: bytes


class Journal:
    def __init__(self, path: str):
        self.path = path
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._keys: dict[str, bytes] = {}  # key -> its UTF-8, made once
        _write_all(self._fd, MAGIC)

    def append(self, index: int, log_time_ns: int, key: str, data: bytes) -> None:
        self.append_many(index, [(key, data, log_time_ns)])

    def append_many(self, first_index: int, messages) -> None:
        """Messages (key, payload, log time) with indexes first_index, first_index + 1, ..., in one write()."""
        out = bytearray()
        keys = self._keys
        for i, (key, data, log_time_ns) in enumerate(messages, first_index):
            k = keys.get(key)
            if k is None:
                k = keys[key] = key.encode()
            entry = _HEAD.pack(len(data), len(k), i, log_time_ns) + k + data
            out += entry
            out += _CRC.pack(zlib.crc32(entry))
        _write_all(self._fd, out)

    def reset(self) -> None:
        """Empty it: everything it held is in the MCAP file's complete chunks."""
        os.ftruncate(self._fd, len(MAGIC))
        os.lseek(self._fd, len(MAGIC), os.SEEK_SET)

    def remove(self) -> None:
        os.close(self._fd)
        try:
            os.unlink(self.path)
        except FileNotFoundError:
            pass


def read(path: str) -> tuple[list[Entry], str]:
    """The complete entries of a journal and why reading stopped ("end of file" or what was wrong)."""
    with open(path, "rb") as f:
        data = f.read()
    if not data.startswith(MAGIC):
        return [], f"{path}: not a hexwire journal (no magic)"
    entries, pos = [], len(MAGIC)
    while pos < len(data):
        if pos + _HEAD.size > len(data):
            return entries, f"a torn entry at byte {pos}"
        size, key_size, index, log_time = _HEAD.unpack_from(data, pos)
        end = pos + _HEAD.size + key_size + size
        if end + _CRC.size > len(data):
            return entries, f"a torn entry at byte {pos}"
        (crc,) = _CRC.unpack_from(data, end)
        if zlib.crc32(data[pos:end]) != crc:
            return entries, f"a damaged entry at byte {pos} (CRC mismatch)"
        key = data[pos + _HEAD.size:pos + _HEAD.size + key_size].decode("utf-8", "replace")
        entries.append(Entry(index, log_time, key, data[pos + _HEAD.size + key_size:end]))
        pos = end + _CRC.size
    return entries, "end of file"
