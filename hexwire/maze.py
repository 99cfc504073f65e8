"""Maze files (DESIGN.md "Maze files"): `# key: value` header lines, then an ASCII grid of
alternating wall rows (`+--+  +`) and cell rows (`|  |`), three characters per cell. One cell holds
the start (`^ > v <`), a gap in the outer wall is an exit. A `=` inside a straight corridor cell
puts a low bar across its centre (`# obstacle_h: H` metres high, robot.json maze.obstacle_h_m by
default).

World frame of the simulator: origin at the maze's south-west corner, x east, y north, metres;
heading counter-clockwise from east. Grid row 0 is the northernmost row."""

from __future__ import annotations

import importlib.resources
import math
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

from hexwire import schemas

# the example mazes, package data of `hexwire.mazes` (mazes/ in a checkout, its copy in an installed
# wheel); the default of `hexwire run` and the test set
MAZES_DIR = Path(importlib.resources.files("hexwire.mazes"))

_MAZE = schemas.robot()["maze"]
OBSTACLE_H = float(_MAZE["obstacle_h_m"])          # a bar's height unless the file says
OBSTACLE_DEPTH = float(_MAZE["obstacle_depth_m"])  # along the corridor
OBSTACLE_H_MAX = float(_MAZE["obstacle_h_max_m"])

HEADINGS = {">": 0.0, "^": math.pi / 2, "<": math.pi, "v": -math.pi / 2}
# neighbour offsets (row, col) by compass direction; row grows southwards
STEPS = {"n": (-1, 0), "s": (1, 0), "w": (0, -1), "e": (0, 1)}


class MazeError(ValueError):
    """A malformed maze file; `line` and `column` are 1-based (column 0: the whole line)."""

    def __init__(self, source: str, line: int, column: int, reason: str):
        self.source, self.line, self.column, self.reason = source, line, column, reason
        where = f"{source}:{line}:{column}" if column else (f"{source}:{line}" if line else source)
        super().__init__(f"{where}: {reason}")


@dataclass(frozen=True)
class Exit:
    row: int
    col: int
    side: str  # "n", "s", "w" or "e": the outer wall with the gap


@dataclass(frozen=True)
class Bar:
    """A low bar across a straight corridor cell's centre, from wall to wall: `along` is the
    corridor's axis ("ns" or "ew"), the bar's depth lies along it; (x0, y0, x1, y1) its footprint
    in the world frame (x0 < x1, y0 < y1), `height` metres above the floor."""
    row: int
    col: int
    along: str
    x0: float
    y0: float
    x1: float
    y1: float
    height: float

    def covers(self, x: float, y: float) -> bool:
        return self.x0 <= x <= self.x1 and self.y0 <= y <= self.y1


@dataclass
class Maze:
    name: str
    tile: float
    rows: int
    cols: int
    # walls[(r, c, side)] is True where cell (r, c) has a wall on that side (shared walls appear
    # under both cells' keys)
    walls: dict[tuple[int, int, str], bool]
    start: tuple[int, int]
    start_heading: float
    exits: list[Exit]
    source: str = "<maze>"
    segments: list[tuple[float, float, float, float]] = field(default_factory=list)
    bars: list[Bar] = field(default_factory=list)
    obstacle_h: float = 0.0  # the bars' height (the file's `# obstacle_h:`, or robot.json's default)

    def bar_at(self, x: float, y: float) -> Bar | None:
        """The bar whose footprint holds world point (x, y), if any."""
        return next((b for b in self.bars if b.covers(x, y)), None)

    @property
    def width(self) -> float:
        return self.cols * self.tile

    @property
    def height(self) -> float:
        return self.rows * self.tile

    def has_wall(self, r: int, c: int, side: str) -> bool:
        return self.walls[(r, c, side)]

    def cell_centre(self, r: int, c: int) -> tuple[float, float]:
        return ((c + 0.5) * self.tile, (self.rows - r - 0.5) * self.tile)

    def cell_at(self, x: float, y: float) -> tuple[int, int] | None:
        """The cell holding world point (x, y), or None outside the maze."""
        if not (0.0 <= x < self.width and 0.0 <= y < self.height):
            return None
        return (self.rows - 1 - int(y // self.tile), int(x // self.tile))

    def contains(self, x: float, y: float) -> bool:
        return 0.0 <= x <= self.width and 0.0 <= y <= self.height

    def open_sides(self, r: int, c: int) -> list[str]:
        """Sides of cell (r, c) without a wall, in n, s, w, e order."""
        return [side for side in STEPS if not self.walls[(r, c, side)]]

    def neighbours(self, r: int, c: int) -> list[tuple[int, int]]:
        out = []
        for side in self.open_sides(r, c):
            dr, dc = STEPS[side]
            rr, cc = r + dr, c + dc
            if 0 <= rr < self.rows and 0 <= cc < self.cols:
                out.append((rr, cc))
        return out

    def shortest_path_cells(self, within=None) -> int | None:
        """Cell steps from the start to the nearest exit cell (breadth-first), None if none is
        reachable; `within`, if given: through those cells only (say, the ones a run has been in)."""
        exit_cells = {(e.row, e.col) for e in self.exits}
        dist = {self.start: 0}
        queue = deque([self.start])
        while queue:
            cell = queue.popleft()
            if cell in exit_cells:
                return dist[cell]
            for nb in self.neighbours(*cell):
                if nb not in dist and (within is None or nb in within):
                    dist[nb] = dist[cell] + 1
                    queue.append(nb)
        return None

    def optimal_path_m(self) -> float | None:
        """Length of the shortest centre-line path from the start cell's centre out through an exit
        gap (the last half tile leads from the exit cell's centre to the outer wall line)."""
        steps = self.shortest_path_cells()
        return None if steps is None else (steps + 0.5) * self.tile

    def centre_lines(self, r: int, c: int) -> list[tuple[float, float, float, float]]:
        """The corridor centre line inside cell (r, c): a half-tile segment from the centre towards
        every open side (also an exit side); empty for a closed cell."""
        cx, cy = self.cell_centre(r, c)
        h = self.tile / 2
        ends = {"n": (cx, cy + h), "s": (cx, cy - h), "w": (cx - h, cy), "e": (cx + h, cy)}
        return [(cx, cy, *ends[side]) for side in self.open_sides(r, c)]


def _wall_segments(m: Maze) -> list[tuple[float, float, float, float]]:
    """Every wall as a segment (x0, y0, x1, y1), collinear neighbours merged."""
    t = m.tile
    segs = []
    for i in range(m.rows + 1):  # horizontal grid lines, north to south
        y = (m.rows - i) * t
        run = None
        for c in range(m.cols + 1):
            wall = c < m.cols and (m.walls[(i, c, "n")] if i < m.rows else m.walls[(i - 1, c, "s")])
            if wall and run is None:
                run = c
            elif not wall and run is not None:
                segs.append((run * t, y, c * t, y))
                run = None
    for c in range(m.cols + 1):  # vertical grid lines, west to east
        x = c * t
        run = None
        for i in range(m.rows + 1):
            wall = i < m.rows and (m.walls[(i, c, "w")] if c < m.cols else m.walls[(i, c - 1, "e")])
            if wall and run is None:
                run = i
            elif not wall and run is not None:
                segs.append((x, (m.rows - run) * t, x, (m.rows - i) * t))
                run = None
    return segs


def _header_number(source: str, n: int, ln: str, key: str, value: str, ok, rule: str) -> float:
    """A header line's number, or MazeError at its column saying what it must be."""
    col = ln.index(":") + 1 + (ln[ln.index(":") + 1:].index(value) if value else 0) + 1
    try:
        number = float(value)
    except ValueError:
        raise MazeError(source, n, col, f"{key} {value!r} is not a number") from None
    if not (math.isfinite(number) and ok(number)):
        raise MazeError(source, n, col, f"{key} {value!r} {rule}")
    return number


def parse(text: str, source: str = "<maze>") -> Maze:
    """Parse maze text; raise MazeError naming line, column and what is wrong."""
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    lines = [ln[:-1] if ln.endswith("\r") else ln for ln in lines]

    name = Path(source).stem if source != "<maze>" else "maze"
    tile = float(schemas.robot()["maze"]["tile_m"])
    obstacle_h = OBSTACLE_H
    grid_start = None
    for n, ln in enumerate(lines, start=1):
        if ln.startswith("#"):
            body = ln[1:].strip()
            key, sep, value = body.partition(":")
            key, value = key.strip(), value.strip()
            if sep and key == "tile":
                tile = _header_number(source, n, ln, key, value, lambda v: v > 0, "must be a positive length in metres")
            elif sep and key == "name":
                name = value or name
            elif sep and key == "obstacle_h":
                obstacle_h = _header_number(source, n, ln, key, value, lambda v: 0 < v <= OBSTACLE_H_MAX,
                                            f"must be a height in metres above 0 and at most {OBSTACLE_H_MAX:g} "
                                            "(the body's clearance, robot.json maze.obstacle_h_max_m)")
            continue
        if ln.strip() == "" and grid_start is None:
            continue
        grid_start = n
        break
    if grid_start is None:
        raise MazeError(source, len(lines) + 1 if lines else 1, 0, "no grid: expected wall rows (+--+) and cell rows (|  |)")

    grid = lines[grid_start - 1:]
    while grid and grid[-1].strip() == "":
        grid.pop()
    for k, ln in enumerate(grid):
        n = grid_start + k
        if ln.strip() == "":
            raise MazeError(source, n, 0, "blank line inside the grid")
        if ln.startswith("#"):
            raise MazeError(source, n, 1, "a '#' line inside the grid (header lines come first)")
        if "\t" in ln:
            raise MazeError(source, n, ln.index("\t") + 1, "tab character: the grid is laid out with spaces")
    if len(grid) < 3:
        raise MazeError(source, grid_start + len(grid), 0, "the grid needs a wall row, a cell row and a wall row")
    if len(grid) % 2 == 0:
        raise MazeError(source, grid_start + len(grid) - 1, 0, "the grid must end with a wall row (+--+): rows alternate wall, cell, ..., wall")

    first = grid[0].rstrip()
    if len(first) < 4 or (len(first) - 1) % 3 != 0:
        raise MazeError(source, grid_start, len(first) or 1,
                        f"the first wall row is {len(first)} characters wide; a row of n cells is 3n+1 wide (+--+--+)")
    cols = (len(first) - 1) // 3
    rows = (len(grid) - 1) // 2
    width = 3 * cols + 1
    walls: dict[tuple[int, int, str], bool] = {}
    start = None
    heading = 0.0
    marked: list[tuple[int, int, int, int]] = []  # (row, col, line, column) of each cell holding a '='

    for k, raw in enumerate(grid):
        n = grid_start + k
        if len(raw.rstrip()) > width:
            raise MazeError(source, n, width + 1, f"line is wider than the first wall row ({width} characters, {cols} cells)")
        ln = raw.ljust(width)
        if k % 2 == 0:  # wall row: the line above grid row k//2 (or below the last row)
            i = k // 2
            for c in range(cols + 1):
                ch = ln[3 * c]
                if ch not in "+ ":
                    raise MazeError(source, n, 3 * c + 1, f"expected '+' at a wall-row corner, found {ch!r}")
                if c == cols:
                    break
                seg = ln[3 * c + 1:3 * c + 3]
                if seg not in ("--", "  "):
                    raise MazeError(source, n, 3 * c + 2, f"expected '--' (wall) or '  ' (open) above a cell, found {seg!r}")
                wall = seg == "--"
                if i < rows:
                    walls[(i, c, "n")] = wall
                if i > 0:
                    walls[(i - 1, c, "s")] = wall
        else:  # cell row
            r = k // 2
            for c in range(cols + 1):
                ch = ln[3 * c]
                if ch not in "| ":
                    raise MazeError(source, n, 3 * c + 1, f"expected '|' (wall) or ' ' (open) between cells, found {ch!r}")
                wall = ch == "|"
                if c < cols:
                    walls[(r, c, "w")] = wall
                if c > 0:
                    walls[(r, c - 1, "e")] = wall
                if c == cols:
                    break
                for off in (1, 2):
                    mark = ln[3 * c + off]
                    if mark == " ":
                        continue
                    if mark == "=":
                        if not marked or marked[-1][:2] != (r, c):
                            marked.append((r, c, n, 3 * c + off + 1))
                        continue
                    if mark not in HEADINGS:
                        raise MazeError(source, n, 3 * c + off + 1,
                                        f"unexpected {mark!r} inside a cell (only a start marker ^ > v <, a bar = or spaces)")
                    if start is not None:
                        raise MazeError(source, n, 3 * c + off + 1,
                                        f"a second start marker {mark!r} (the first is in row {start[0] + 1}, column {start[1] + 1})")
                    start, heading = (r, c), HEADINGS[mark]
    if start is None:
        raise MazeError(source, grid_start, 0, "no start: one cell must hold ^ > v or < (the heading)")

    exits = [Exit(0, c, "n") for c in range(cols) if not walls[(0, c, "n")]]
    exits += [Exit(rows - 1, c, "s") for c in range(cols) if not walls[(rows - 1, c, "s")]]
    exits += [Exit(r, 0, "w") for r in range(rows) if not walls[(r, 0, "w")]]
    exits += [Exit(r, cols - 1, "e") for r in range(rows) if not walls[(r, cols - 1, "e")]]
    if not exits:
        raise MazeError(source, grid_start, 0, "no exit: a maze needs a gap in its outer wall")

    maze = Maze(name=name, tile=tile, rows=rows, cols=cols, walls=walls, start=start,
                start_heading=heading, exits=exits, source=source, obstacle_h=obstacle_h)
    maze.segments = _wall_segments(maze)
    maze.bars = [_bar(maze, r, c, source, n, col) for r, c, n, col in marked]
    return maze


def _bar(m: Maze, r: int, c: int, source: str, line: int, column: int) -> Bar:
    """The bar a '=' puts in cell (r, c), or MazeError unless the cell is a straight corridor."""
    where = f"the bar '=' in row {r + 1}, column {c + 1}"
    if (r, c) == m.start:
        raise MazeError(source, line, column, f"{where}: the start cell cannot hold a bar (the robot stands up there)")
    open_sides = set(m.open_sides(r, c))
    if open_sides == {"n", "s"}:
        along = "ns"
    elif open_sides == {"w", "e"}:
        along = "ew"
    else:
        shown = ", ".join(side for side in STEPS if side in open_sides) or "no side"
        raise MazeError(source, line, column, f"{where}: a bar needs a straight corridor cell, open on exactly two "
                        f"opposite sides; this one is open on {shown}")
    cx, cy = m.cell_centre(r, c)
    half_t, half_d = m.tile / 2, OBSTACLE_DEPTH / 2
    if along == "ns":  # the corridor runs north-south: the bar lies east-west, its depth north-south
        return Bar(r, c, along, cx - half_t, cy - half_d, cx + half_t, cy + half_d, m.obstacle_h)
    return Bar(r, c, along, cx - half_d, cy - half_t, cx + half_d, cy + half_t, m.obstacle_h)


def load(path: str | Path) -> Maze:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise MazeError(str(path), 0, 0, "no such file") from None
    except UnicodeDecodeError as exc:
        raise MazeError(str(path), 0, 0, f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    return parse(text, str(path))
