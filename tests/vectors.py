"""Reader of schemas/vectors/frames.txt (format in that file's header), shared by the tests."""

from __future__ import annotations

import re
from dataclasses import dataclass

from hexwire import schemas

VECTOR_FILE = schemas.schemas_dir() / "vectors" / "frames.txt"
_FIELD = re.compile(r'(\w+)=("([^"]*)"|\S+)')


@dataclass(frozen=True)
class Vector:
    line: int
    name: str
    direction: str      # mosi | miso
    v2_only: bool       # the '/v2' tag: the receiver is locked in v2 form
    data: bytes
    kind: str
    what: str
    fields: tuple[tuple[str, int | str], ...]

    def __str__(self) -> str:
        return f"{self.name} (frames.txt:{self.line})"


def rows(path, columns: int = 5):
    """(line number, stripped columns) of a vector file's lines, comments and blank lines skipped."""
    for lineno, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        cols = [c.strip() for c in s.split("|")]
        if len(cols) != columns:
            raise ValueError(f"{path}:{lineno}: expected {columns} columns separated by '|', got {len(cols)}")
        yield lineno, cols


def load(path=VECTOR_FILE) -> list[Vector]:
    out = []
    for lineno, cols in rows(path):
        name, direction, hexbytes, verdict, fields = cols
        direction, tag, v2 = direction.partition("/")
        if direction not in ("mosi", "miso") or (tag and v2 != "v2"):
            raise ValueError(f"{path}:{lineno}: direction {cols[1]!r}: expected mosi or miso, optionally with /v2")
        kind, what = verdict.split()
        parsed = tuple((m.group(1), m.group(3) if m.group(3) is not None else int(m.group(2)))
                       for m in _FIELD.finditer(fields))
        out.append(Vector(lineno, name, direction, bool(tag), bytes.fromhex(hexbytes), kind, what, parsed))
    return out
