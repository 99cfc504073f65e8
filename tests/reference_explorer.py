"""The reference explorer of issue 16: nearest frontier on the tile graph, knowing only the walls of
the tiles it has stood on. What the brain's tile count is measured against (tests/test_reference_explorer.py,
bench/bench_brain.py).

It stands on a tile and learns that tile's four walls (nothing more), then goes to the nearest
unvisited tile it knows an open way into (breadth-first over the open edges between the tiles it
has visited), tile by tile along that shortest way, until it stands on an exit tile (one with a gap
in the outer wall). Ties between frontier tiles at the same distance are broken by `order`, the
relative directions in which the search looks from each tile (seen from the robot's heading when
it plans). A pure function of the maze, the start and the order."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from itertools import permutations

from hexwire.maze import STEPS, Maze

CLOCKWISE = ("n", "e", "s", "w")
RELATIVE = {"ahead": 0, "right": 1, "back": 2, "left": 3}   # quarter turns clockwise from the heading
DEFAULT_ORDER = ("ahead", "left", "right", "back")
ORDERS = tuple(permutations(DEFAULT_ORDER))                # every tie-break order (24)


@dataclass(frozen=True)
class Walk:
    exited: bool      # stands on an exit tile (False: no exit tile reachable)
    tiles: int        # moves from one tile to the next
    turns: int        # quarter turns (a turn around is two)
    path: tuple       # the tiles stood on, in order, the start first


def side_of(heading_rad: float) -> str:
    """The grid direction nearest to a heading (radians counter-clockwise from east)."""
    quarter = round(heading_rad / (math.pi / 2)) % 4
    return ("e", "n", "w", "s")[quarter]


def quarter_turns(a: str, b: str) -> int:
    d = (CLOCKWISE.index(b) - CLOCKWISE.index(a)) % 4
    return min(d, 4 - d)


def _inside(maze: Maze, tile) -> bool:
    return 0 <= tile[0] < maze.rows and 0 <= tile[1] < maze.cols


def _next(tile, side):
    dr, dc = STEPS[side]
    return tile[0] + dr, tile[1] + dc


def explore(maze: Maze, start: tuple[int, int], heading: str, order=DEFAULT_ORDER) -> Walk:
    """Walk from `start` facing `heading` ("n", "e", "s" or "w") to the first exit tile stood on."""
    if heading not in CLOCKWISE:
        raise ValueError(f"heading {heading!r}: one of n, e, s, w")
    if sorted(order) != sorted(RELATIVE):
        raise ValueError(f"order {order!r}: a permutation of {', '.join(RELATIVE)}")
    if not _inside(maze, start):
        raise ValueError(f"start {start}: not a tile of the {maze.rows}x{maze.cols} maze")
    open_sides: dict = {}   # visited tile -> the sides it has no wall on (learnt standing there)
    at, facing = start, heading
    path, tiles, turns = [start], 0, 0
    while True:
        open_sides[at] = [s for s in CLOCKWISE if not maze.has_wall(*at, s)]
        if any(not _inside(maze, _next(at, s)) for s in open_sides[at]):
            return Walk(True, tiles, turns, tuple(path))
        way = _nearest_frontier(maze, open_sides, at, facing, order)
        if way is None:
            return Walk(False, tiles, turns, tuple(path))
        for side in way:
            turns += quarter_turns(facing, side)
            facing, at = side, _next(at, side)
            tiles += 1
            path.append(at)


def _nearest_frontier(maze: Maze, open_sides: dict, at, facing: str, order) -> list[str] | None:
    """The sides to walk, one per tile, to the nearest unvisited tile known open from a visited
    one; None when there is none."""
    looks = [CLOCKWISE[(CLOCKWISE.index(facing) + RELATIVE[r]) % 4] for r in order]
    came = {at: None}
    queue = deque([at])
    while queue:
        tile = queue.popleft()
        if tile not in open_sides:     # an unvisited tile: the nearest frontier, first in the order
            way = []
            while came[tile] is not None:
                prev, side = came[tile]
                way.append(side)
                tile = prev
            return way[::-1]
        for side in looks:
            if side in open_sides[tile]:
                nxt = _next(tile, side)
                if _inside(maze, nxt) and nxt not in came:
                    came[nxt] = (tile, side)
                    queue.append(nxt)
    return None


def best_and_worst(maze: Maze, start: tuple[int, int], heading: str) -> tuple[Walk, Walk]:
    """The walks with the fewest and the most tiles over every tie-break order (fewest turns, then
    the first order, between equals)."""
    walks = [explore(maze, start, heading, order) for order in ORDERS]
    return (min(walks, key=lambda w: (w.tiles, w.turns)), max(walks, key=lambda w: (w.tiles, -w.turns)))
