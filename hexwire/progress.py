"""A progress bar on stderr for work that takes more than a few seconds (tqdm), drawn only when
stderr is a terminal: in a pipe, a log or a test it writes nothing.

The pure parts take a `progress(done, total)` callback, total None when unknown; `tracker` makes
one of a bar."""

from __future__ import annotations

import sys
from typing import Callable

from tqdm import tqdm

Progress = Callable[[float, "float | None"], None]


def bar(desc: str, unit: str, total: float | None = None) -> tqdm:
    return tqdm(desc=desc, unit=unit, total=total, file=sys.stderr, disable=None, leave=False, mininterval=0.2,
                dynamic_ncols=True)


def tracker(b: tqdm) -> Progress:
    def update(done: float, total: float | None) -> None:
        if total is not None and b.total != total:
            b.total = total
        b.update(done - b.n)
    return update
