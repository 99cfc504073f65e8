"""The brain's decisions walked on a maze's tile graph, without the simulator: at each tile centre
the robot sees what perfect sensors would show (side IRs to 1.5 m, the LIDAR down the corridor),
the real `decide` chooses, and a turn or a one-tile walk follows exactly. Tiles are counted as the
scenario harness counts them (moves between two tiles of the maze), so the figures compare with
the reference explorer's (tests/reference_explorer.py) and with bench/bench_brain.py's.
Used by tests/test_brain_planner.py and tests/test_brain_decisions.py."""

from __future__ import annotations

import math
from dataclasses import dataclass

from hexwire.brain.decide import decide
from hexwire.brain.perception import OPEN, WALL, Perception, Side
from hexwire.brain.tilemap import N, TileMap, neighbour, relative
from hexwire.maze import Maze

COMPASS = "nesw"                       # clockwise, as tilemap's N, E, S, W
STEP = {"n": (-1, 0), "e": (0, 1), "s": (1, 0), "w": (0, -1)}
IR_RANGE_M = 1.5
NOTHING = Perception(Side(OPEN, None, None), Side(OPEN, None, None), OPEN, None, None, None, False, True)


def seen(left=WALL, ahead=WALL, right=WALL, lidar=0.3, obstacle=False):
    side = lambda s: Side(s, 0.0 if s == WALL else None, 0.4 if s == WALL else None)
    return Perception(side(left), side(right), ahead, lidar, 0.0, 0.0, obstacle)


def inside(mz: Maze, r: int, c: int) -> bool:
    return 0 <= r < mz.rows and 0 <= c < mz.cols


def reach(mz: Maze, r: int, c: int, d: str) -> int | None:
    """Cells beyond (r, c) in direction d before a wall; None when the line leaves the maze."""
    k = 0
    while not mz.has_wall(r, c, d):
        r, c = r + STEP[d][0], c + STEP[d][1]
        if not inside(mz, r, c):
            return None
        k += 1
    return k


def tile_view(mz: Maze, r: int, c: int, d: str) -> Perception:
    """What the robot sees at the centre of cell (r, c) facing compass d: perfect sensors (a side
    IR reads 0.32 m to its own tile's wall, 1.12 m to the next one; the LIDAR 0.3 m + a tile per
    open tile ahead, nothing when the line leaves the maze)."""
    if not inside(mz, r, c):
        return NOTHING
    left, right = COMPASS[(COMPASS.index(d) - 1) % 4], COMPASS[(COMPASS.index(d) + 1) % 4]
    ahead = reach(mz, r, c, d)
    lidar = None if ahead is None else 0.3 + 0.8 * ahead
    sides = [reach(mz, r, c, s) for s in (left, right)]
    blank = lidar is None and all(k is None or 0.32 + 0.8 * k > IR_RANGE_M for k in sides)
    state = lambda k: WALL if k == 0 else OPEN
    v = seen(state(sides[0]), WALL if ahead == 0 else OPEN, state(sides[1]), lidar=lidar)
    return Perception(v.left, v.right, v.ahead, v.lidar_m, v.heading_rad, v.offset_m, False, blank)


@dataclass(frozen=True)
class Walk:
    exited: bool
    tiles: int              # moves between two tiles of the maze (as harness.Result.tiles_walked)
    steps: int              # every one-tile walk, those outside the maze included
    turns: int              # quarter turns (a turn around is two)
    tile_map: TileMap
    decisions: tuple


def compass_of(heading_rad: float) -> str:
    return ("e", "n", "w", "s")[round(heading_rad / (math.pi / 2)) % 4]


def walk(mz: Maze, tile_map: TileMap | None = None, limit: int = 4000) -> Walk:
    """Walk from the maze's start on the brain's decisions until it says exited or stop."""
    (r, c), d = mz.start, compass_of(mz.start_heading)
    m, tile, facing, outside = tile_map or TileMap(), (0, 0), N, 0
    tiles = steps = turns = 0
    decisions = []
    for _ in range(limit):
        view = tile_view(mz, r, c, d)
        cand = decide(m, tile, facing, view, outside)
        m = cand.tile_map
        decisions.append((cand.decision, cand.reason))
        if cand.decision in ("exited", "stop"):
            return Walk(cand.decision == "exited" and not inside(mz, r, c), tiles, steps, turns, m, tuple(decisions))
        if cand.decision == "go_forward":
            was_inside = inside(mz, r, c)
            assert not (was_inside and mz.has_wall(r, c, d)), f"walked into a wall at {(r, c, d)}"
            outside = outside + 1 if view.sees_nothing else 0
            r, c = r + STEP[d][0], c + STEP[d][1]
            tile = neighbour(tile, facing)
            steps += 1
            tiles += was_inside and inside(mz, r, c)
        else:
            facing = relative(facing, cand.turn)
            d = COMPASS[(COMPASS.index(d) - cand.turn) % 4]
            turns += abs(cand.turn)
    raise AssertionError("no exit within the step limit")
