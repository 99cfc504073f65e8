"""A sloping beam in the maze, for the down-looking IR: from a point above the floor along a
heading, pitched down from horizontal, to the first thing it meets: the floor, a low bar (a box
on the floor: its footprint from hexwire.maze.Bar, its height) or a wall (taller than anything
else in the maze, so a wall the beam's ground track reaches before the floor is hit). Pure: the
walls and the bars are handed in."""

from __future__ import annotations

import math

from hexwire.maze import Bar

from .geometry import Walls

INF = math.inf


def beam(x: float, y: float, z: float, heading: float, pitch: float, walls: Walls, bars: list[Bar]) -> float:
    """Distance from world point (x, y) at height z above the floor, along `heading` (radians
    counter-clockwise from east) and `pitch` radians below horizontal, to the first floor, bar or
    wall it meets; inf when it meets nothing (level or rising, no wall ahead)."""
    cp, sp = math.cos(pitch), math.sin(pitch)
    best = z / sp if sp > 1e-12 else INF
    if cp > 1e-12:  # the ground track reaches a wall at that horizontal distance
        best = min(best, walls.ray(x, y, heading) / cp)
    u = (math.cos(heading) * cp, math.sin(heading) * cp, -sp)
    for bar in bars:
        best = min(best, _box(x, y, z, u, bar, best))
    return best


def _box(x: float, y: float, z: float, u: tuple[float, float, float], bar: Bar, limit: float) -> float:
    """Where the ray from (x, y, z) along unit vector u enters the bar's box (its top or a face),
    inf if it misses it or enters only beyond `limit` (slabs, one axis at a time)."""
    near, far = 0.0, limit
    for o, d, lo, hi in ((x, u[0], bar.x0, bar.x1), (y, u[1], bar.y0, bar.y1), (z, u[2], 0.0, bar.height)):
        if -1e-12 < d < 1e-12:
            if not lo <= o <= hi:
                return INF
            continue
        t0, t1 = (lo - o) / d, (hi - o) / d
        if t0 > t1:
            t0, t1 = t1, t0
        near, far = max(near, t0), min(far, t1)
        if near > far:
            return INF
    return near
