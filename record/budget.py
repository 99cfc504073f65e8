"""A disk budget for the recorder's folder (`hexwire record --out DIR/ --budget-mb MB`): when its
closed recordings add up to more than MB, the oldest go, one at a time and each logged, until the
rest fit. The open file is never deleted (nor one with a journal written in the last seconds:
another recorder's open file), nor any file the recorder did not name (ownfiles.py); a recording's
journal goes with it. The folder so holds at most the budget plus the open file, which
rotation bounds (--rotate-mb, --rotate-s): a budget without rotation is refused, as it would never
have a closed file to delete.

"Oldest" is by modification time (then name): the clock of the machine that wrote them. A
Raspberry Pi without a real-time clock that boots offline reads 1970, or with fake-hwclock (in
Raspberry Pi OS by default) about its last shutdown, until NTP answers; files written before NTP
then look older than they are, and go first."""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

from hexwire.record.journal import journal_path
from hexwire.record.ownfiles import OwnFile, scan

MB = 1_000_000  # as --rotate-mb counts
# a recording whose journal was written this recently is open in some recorder (each writes its
# journal at every message and empties it every second): another process's, never deleted either
LIVE_JOURNAL_S = 10.0


def budget_bytes(budget_mb: float, rotate_mb: float | None, rotate_s: float | None, dir_mode: bool) -> int:
    """--budget-mb in bytes, or ValueError saying what is wrong with it."""
    if not (isinstance(budget_mb, (int, float)) and math.isfinite(budget_mb) and budget_mb > 0):
        raise ValueError(f"--budget-mb {budget_mb:g}: a number of MB above 0")
    if not dir_mode:
        raise ValueError("--budget-mb needs --out DIR/ (a folder, ending in /): the budget keeps the recorder's own "
                         "files of that folder")
    if not rotate_mb and not rotate_s:
        raise ValueError("--budget-mb needs --rotate-mb or --rotate-s: the budget deletes closed files only, and "
                         "without rotation the one open file grows without end")
    if rotate_mb and budget_mb < rotate_mb:
        raise ValueError(f"--budget-mb {budget_mb:g} is less than --rotate-mb {rotate_mb:g}: every file would be "
                         "over the budget alone, and deleted as soon as it is closed")
    return int(budget_mb * MB)


def over_budget(files: list[OwnFile], budget: int, keep: frozenset[str] | set[str] = frozenset()) -> list[OwnFile]:
    """The closed recordings to delete, oldest first (modification time, then name), so that those
    left add up to at most `budget` bytes; never one named in `keep` (the open file), which counts
    for nothing."""
    closed = sorted((f for f in files if f.name not in keep), key=lambda f: (f.mtime_ns, f.name))
    total = sum(f.size for f in closed)
    out = []
    for f in closed:
        if total <= budget:
            break
        out.append(f)
        total -= f.size
    return out


def _when(mtime_ns: int) -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(mtime_ns / 1e9))


def enforce(folder: str | Path, budget: int, open_path: str | Path | None, say) -> list[str]:
    """Delete what over_budget names in `folder` (the open file left out), saying each; returns the
    names deleted."""
    folder = Path(folder)
    files = scan(folder)
    live_after = time.time_ns() - int(LIVE_JOURNAL_S * 1e9)
    keep = {f.name for f in files if f.journal and f.mtime_ns > live_after}
    if open_path is not None:
        keep.add(Path(open_path).name)
    doomed = over_budget(files, budget, keep)
    if not doomed:
        return []
    total = sum(f.size for f in files if f.name not in keep)
    deleted = []
    for f in doomed:
        try:
            for path in (folder / f.name, Path(journal_path(folder / f.name))):
                if path.exists():
                    os.remove(path)
        except OSError as exc:
            say(f"budget: cannot delete {folder / f.name}: {exc.strerror}")
            continue
        deleted.append(f.name)
        say(f"budget: deleted {f.name} ({f.size} bytes, last written {_when(f.mtime_ns)}): the closed recordings "
            f"of {folder} were {total / MB:.3f} MB, over --budget-mb {budget / MB:g}")
        total -= f.size
    return deleted
