"""The recorder's own files in its folder (`hexwire record --out DIR/`): the names it gives them
(recorder.py `hexwire-YYYYMMDD-HHMMSS-NNN.mcap`, each with `NAME.journal` beside it while it is
written), their sizes and times, and whether one is finished. Only names of that pattern are ever
counted, served or deleted (budget.py, serve.py): a file another program put in the folder, a
symbolic link or a folder of that name, is left alone."""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

from hexwire.record.journal import journal_path

OWN_NAME = re.compile(r"hexwire-[0-9]{8}-[0-9]{6}-[0-9]{3,}\.mcap")
JOURNAL_SUFFIX = journal_path("")  # ".journal"
MCAP_MAGIC = b"\x89MCAP0\r\n"  # an MCAP file begins and, once finished, ends with it


def is_own_name(name: str) -> bool:
    return OWN_NAME.fullmatch(name) is not None


@dataclass(frozen=True)
class OwnFile:
    """One recording of the folder: NAME.mcap and its journal, if one is beside it."""

    name: str        # NAME.mcap (it may be gone, its journal left)
    size: int        # bytes of both
    mtime_ns: int    # the later modification time of the two
    journal: bool    # a journal beside it: being written, or never finished (a crash left it)


def scan(folder: str | Path) -> list[OwnFile]:
    """The recordings of `folder` by name, regular files only; a file that goes while it is read is
    left out."""
    found: dict[str, list] = {}  # name -> [size, mtime_ns, journal]
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return []
    for entry in entries:
        name = entry.name
        journal = name.endswith(JOURNAL_SUFFIX)
        base = name[:-len(JOURNAL_SUFFIX)] if journal else name
        if not is_own_name(base):
            continue
        try:
            st = entry.stat(follow_symlinks=False)
        except OSError:
            continue
        if not entry.is_file(follow_symlinks=False):
            continue
        slot = found.setdefault(base, [0, 0, False])
        slot[0] += st.st_size
        slot[1] = max(slot[1], st.st_mtime_ns)
        slot[2] = slot[2] or journal
    return [OwnFile(name, size, mtime, journal) for name, (size, mtime, journal) in sorted(found.items())]


def finished(path: str | Path) -> bool:
    """The file is a finished MCAP file: it begins and ends with the MCAP magic (a file being written,
    or cut short, does not end with it)."""
    try:
        with open(path, "rb") as f:
            head = f.read(len(MCAP_MAGIC))
            f.seek(0, os.SEEK_END)
            if f.tell() < 2 * len(MCAP_MAGIC):
                return False
            f.seek(-len(MCAP_MAGIC), os.SEEK_END)
            return head == MCAP_MAGIC and f.read(len(MCAP_MAGIC)) == MCAP_MAGIC
    except OSError:
        return False
