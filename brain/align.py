"""Squaring up and centring in a tile, and finding the robot again in its map: what the core needs
when Auto starts from wherever the robot stands (pure functions of one Perception).

- The heading error against the grid is the side IR pairs' wall angle (perception.py): walls run
  along the grid, so it is the yaw modulo a quarter turn, valid while the pairs can measure it.
- The lateral offset from the tile's centre line is the IR distances' (perception.py); the
  fore-aft error is the LIDAR's: at a tile centre facing a wall k tiles ahead the LIDAR reads
  lidar_at_centre + (k - 1) * tile.
- A map is found again when the openings seen (left, ahead, right) agree with the map's edges at
  the tile the robot last knew, for one facing: every edge seen and known agrees, at least two."""

from __future__ import annotations

from .perception import Geometry, Perception
from .tilemap import Tile, TileMap, relative

MIN_MATCHED = 2           # edges that must agree to take the old map for the robot's
LIDAR_TILES = 3           # fore-aft centring trusts the LIDAR up to this many tiles ahead


def fore_aft_error(seen: Perception, geo: Geometry) -> float | None:
    """How far behind the tile centre the body is (positive: walk forward), from the LIDAR; None
    when it sees no wall ahead near enough to tell."""
    if seen.lidar_m is None:
        return None
    k, beyond = geo.wall_tiles(seen.lidar_m)
    if k < 0 or k >= LIDAR_TILES:
        return None
    return beyond


def nearest_wall_m(seen: Perception) -> tuple[str, float] | None:
    """The nearest wall the sensors measure, (where, metres from the body centre or the LIDAR)."""
    near = [(d, name) for name, d in (("left", seen.left.distance_m), ("right", seen.right.distance_m),
                                      ("ahead", seen.lidar_m)) if d is not None]
    if not near:
        return None
    d, name = min(near)
    return name, d


def match_facings(m: TileMap, tile: Tile, openings: tuple, first: int) -> list[int]:
    """The facings (starting with `first`, then counter-clockwise) in which `openings` seen at
    `tile` agree with map `m`: none disagrees and at least MIN_MATCHED agree."""
    found = []
    for k in range(4):
        facing = (first - k) % 4
        agree, disagree = 0, 0
        for is_open, turn in zip(openings, (1, 0, -1)):
            known = m.edge(tile, relative(facing, turn))
            if is_open is None or known is None:
                continue
            if known == is_open:
                agree += 1
            else:
                disagree += 1
        if disagree == 0 and agree >= MIN_MATCHED:
            found.append(facing)
    return found
