"""The decision rules at a tile centre: what the robot sees there, plus the tile map, gives one
candidate decision. The core acts on a candidate only when three in a row agree (votes.py).

The LIDAR's corridor run is read as from the tile centre (`lidar_run`): a reading taken up to
0.2 m along the corridor from it still gives the right count of tiles (further off, it matches no
whole number of tiles and only the edge ahead is recorded), so `decide` may be called on the move
near a tile centre too."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from .perception import Geometry, Perception, seen_openings
from .tilemap import NAMES, Plan, Tile, TileMap, neighbour, plan, relative

TURN_DECISIONS = {0: "go_forward", 1: "turn_left", -1: "turn_right", 2: "turn_around"}
SIDE_TURNS = (("left", 1), ("ahead", 0), ("right", -1))
RUN_TOLERANCE_M = 0.2      # a LIDAR reading this close to a whole number of tiles is a corridor's end
RUN_HEADING_RAD = 0.15     # and only when the robot looks along the corridor within this much


@lru_cache(maxsize=1)
def _geometry() -> Geometry:
    return Geometry.from_schemas()


def lidar_run(seen: Perception, geo: Geometry) -> int | None:
    """How many edges ahead the LIDAR shows open before a wall, from a tile centre; None when the
    reading is not a whole number of tiles or the robot does not look along the corridor."""
    if seen.lidar_m is None or (seen.heading_rad is not None and abs(seen.heading_rad) > RUN_HEADING_RAD):
        return None     # yawed, the beam may end on a side wall
    k, beyond = geo.wall_tiles(seen.lidar_m)
    if k < 0 or abs(beyond) > RUN_TOLERANCE_M:
        return None
    return k


@dataclass(frozen=True)
class Candidate:
    decision: str
    reason: str
    openings: tuple          # (left, ahead, right): True open, False wall, None not seen
    turn: int                # quarter turns counter-clockwise to make (0 for go_forward, stop, exited)
    tile_map: TileMap        # the map with this observation in it

    @property
    def vote_key(self) -> tuple:
        return self.decision, self.reason, self.openings


def observe(m: TileMap, tile: Tile, facing: int, seen: Perception,
            geo: Geometry | None = None) -> tuple[TileMap, tuple]:
    """Record what is seen at `tile` (left, ahead, right of `facing`) and mark the tile visited.
    Ground ahead too high to step over counts as a wall there (a bar the obstacle gait crosses does not); an ahead edge that cannot be told even when looked
    at straight on is taken as a wall, so the robot does not come back to look at it forever.
    Down the corridor ahead, the LIDAR's reading of k tiles settles k open edges and a wall after
    them (`TileMap.with_run`); no reading at all with walls beside is a line out of the maze (an
    exit ray)."""
    openings = seen_openings(seen)
    for (name, turn), is_open in zip(SIDE_TURNS, openings):
        d = relative(facing, turn)
        if is_open is not None:
            m = m.with_edge(tile, d, is_open)
        elif name == "ahead" and m.edge(tile, d) is None:
            m = m.with_edge(tile, d, False)
    looks_along = seen.heading_rad is None or abs(seen.heading_rad) <= RUN_HEADING_RAD
    if openings[1] and looks_along:   # open ahead, nothing too high to step over
        if seen.lidar_m is None:      # (yawed, the beam could leave through a gap off to one side)
            m = m.with_exit(tile, facing)
        else:
            k = lidar_run(seen, geo or _geometry())
            if k is not None and k >= 1:
                m = m.with_run(tile, facing, k)
    return m.with_visit(tile), openings


def _plan_reason(p: Plan, tile: Tile, facing: int) -> str:
    where = f"tile ({p.goal[0]}, {p.goal[1]})"
    if p.kind == "exit":
        if p.goal == tile and p.turn == 0:
            return "the way out is straight ahead"
        return f"towards the way out, {NAMES[p.goal_dir]} of {where}"
    if p.kind == "unseen":
        return f"look at the unseen {NAMES[p.goal_dir]} edge of {where}"
    if p.goal == tile and p.turn == 0:
        return "ahead is open to an unvisited tile"
    if p.goal == tile:
        side = {1: "left", -1: "right", 2: "behind"}[p.turn]
        return f"{side} is open to an unvisited tile"
    nxt = neighbour(p.goal, p.goal_dir)
    return f"back towards {where}, open to unvisited ({nxt[0]}, {nxt[1]})"


def decide(m: TileMap, tile: Tile, facing: int, seen: Perception, outside_tiles: int,
           geo: Geometry | None = None) -> Candidate:
    """One candidate decision at a tile centre. `outside_tiles`: how many tiles in a row, up to the
    one before this, saw nothing at all (the robot is leaving the maze). A tile that sees nothing
    (the exit tile itself when the corridors beside it are long) makes straight on from it an exit
    of the map (a saved map's way out)."""
    if seen.sees_nothing:
        openings = (True, True, True)
        if outside_tiles >= 1:
            return Candidate("exited", "no wall within sensor range for two tiles: out of the maze",
                             openings, 0, m)
        m2 = m.with_exit(tile, facing).with_visit(tile)
        return Candidate("go_forward", "no wall within sensor range: leaving the maze", openings, 0, m2)

    m2, openings = observe(m, tile, facing, seen, geo)
    if seen.obstacle and m2.edge(tile, facing) is False and openings[1] is False:
        prefix = "ground ahead too high to step over, taken as a wall ahead; "
    else:
        prefix = ""
    p = plan(m2, tile, facing)
    if p.turn is None:
        return Candidate("stop", prefix + "every reachable tile explored and no way out", openings, 0, m2)
    if openings == (False, False, False):
        return Candidate("turn_around", prefix + "dead end: walls left, ahead and right", openings, 2, m2)
    return Candidate(TURN_DECISIONS[p.turn], prefix + _plan_reason(p, tile, facing), openings, p.turn, m2)
