"""The recorder's side journal: every message, the moment it is written to the MCAP file's open
chunk, is also appended to `<file>.journal` with one write() (no buffering in this process), so
a kill -9 loses only what had not reached the recorder yet. The journal is emptied each time the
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
        _write_all(self._fd, MAGIC)

    def append(self, index: int, log_time_ns: int, key: str, data: bytes) -> None:
        k = key.encode()
        entry = _HEAD.pack(len(data), len(k), index, log_time_ns) + k + data
        _write_all(self._fd, entry + _CRC.pack(zlib.crc32(entry)))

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
