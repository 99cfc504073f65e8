"""The brain's map on disk: a TileMap saved after a run and read at the start of a later one, so
that the second run goes straight to the exit (schemas/map.schema.json; tilemap.py's frame).

Reading refuses, with a MapFileError naming the file and what was wrong, anything that is not a
map: a file too large (MAX_BYTES, checked before it is read), not UTF-8, not JSON, NaN or
Infinity, nesting too deep, the wrong schema, or an edge both a wall and an opening. Writing is
atomic: a temporary file beside the target, then a rename, so a reader never sees half a map."""

from __future__ import annotations

import functools
import json
import math
import os
from pathlib import Path

from hexwire import schemas

from .tilemap import NAMES, Tile, TileMap, edge_key

FORMAT, VERSION = "hexwire-map", 1
MAX_BYTES = 8 * 1024 * 1024
WHAT = "map file"


class MapFileError(ValueError):
    """A map file that cannot be read or written; the message names the file and the reason."""


@functools.cache
def _validator():
    import jsonschema  # noqa: PLC0415 - only for --map: not held by every brain (issue 26, memory)

    schema = schemas.load("map.schema.json")
    cls = jsonschema.validators.validator_for(schema)
    cls.check_schema(schema)
    return cls(schema)


def to_json(m: TileMap, tile_m: float, maze: str | None = None) -> dict:
    d = m.as_dict()
    doc = {"format": FORMAT, "version": VERSION,
           "frame": {"start_tile": [0, 0], "start_facing": "n", "tile_m": tile_m},
           "walls": d["walls"], "openings": d["openings"], "visited": d["visited"], "exits": d.get("exits", [])}
    if maze is not None:
        doc["maze"] = maze
    return doc


def from_json(doc, where: str = WHAT) -> TileMap:
    """The TileMap of a parsed map document, or MapFileError saying what is wrong."""
    errors = sorted(_validator().iter_errors(doc), key=lambda e: (len(e.absolute_path), str(e.absolute_path)))
    if errors:
        e = errors[0]
        at = "/".join(str(p) for p in e.absolute_path) or "(top)"
        raise MapFileError(f"{where}: not a hexwire map (schemas/map.schema.json): at {at}: {e.message[:200]}")
    edges: dict = {}
    for is_open, name in ((False, "walls"), (True, "openings")):
        for x, y, side in doc[name]:
            key = edge_key((x, y), NAMES.index(side))
            if key in edges and edges[key] != is_open:
                raise MapFileError(f"{where}: edge [{x}, {y}, \"{side}\"] is both a wall and an opening")
            edges[key] = is_open
    visited: dict[Tile, int] = {(x, y): n for x, y, n in doc["visited"]}
    exits = frozenset(((x, y), NAMES.index(d)) for x, y, d in doc["exits"])
    for (x, y), d in exits:
        if edges.get(edge_key((x, y), d)) is False:
            raise MapFileError(f"{where}: exit [{x}, {y}, \"{NAMES[d]}\"] goes through a wall")
    return TileMap(edges, visited, exits)


def _no_constant(name: str):
    raise ValueError(f"{name} is not a JSON number")


def _finite(text: str) -> float:
    v = float(text)
    if not math.isfinite(v):
        raise ValueError(f"{text} is too large for a number")
    return v


def load(path: str | Path) -> TileMap:
    """Read and check a map file; MapFileError naming the file and the reason."""
    where = f"{WHAT} {path}"
    try:
        size = os.stat(path).st_size
        if size > MAX_BYTES:
            raise MapFileError(f"{where}: too large: {size} bytes (at most {MAX_BYTES})")
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise MapFileError(f"{where}: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MapFileError(f"{where}: not UTF-8: {exc.reason} at byte {exc.start}") from None
    try:
        doc = json.loads(text, parse_constant=_no_constant, parse_float=_finite)
    except RecursionError:
        raise MapFileError(f"{where}: not JSON: nested too deep") from None
    except ValueError as exc:
        raise MapFileError(f"{where}: not JSON: {exc}") from None
    return from_json(doc, where)


def save(path: str | Path, m: TileMap, tile_m: float, maze: str | None = None) -> None:
    """Write the map atomically (a temporary file beside it, then a rename)."""
    path = Path(path)
    doc = to_json(m, tile_m, maze)
    from_json(doc, f"{WHAT} {path}")      # never write what could not be read back
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(doc, f, indent=1, sort_keys=True)
            f.write("\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise MapFileError(f"{WHAT} {path}: cannot write: {exc.strerror or exc}") from None
