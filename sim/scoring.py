"""Scoring of a run: collisions (the body footprint or a foot touching a wall; each new contact
counts once, also when the wall held the robot back), the closest approach to a wall, the path length of the body centre, the RMS distance
from the corridor centre line (time-weighted, inside the maze), and whether the robot got out."""

from __future__ import annotations

import math

from hexwire import schemas
from hexwire.maze import Maze

from .geometry import Walls, point_segment_distance

NEAR_M = 0.5  # walls farther than this from every part of the robot need no exact distance


class Scorer:
    def __init__(self, maze: Maze, walls: Walls, x: float, y: float):
        robot = schemas.robot()
        self.maze = maze
        self.walls = walls
        self.footprint = [tuple(map(float, p)) for p in robot["body"]["footprint"]]
        self.footprint_radius = max(math.hypot(*p) for p in self.footprint)
        self.foot_radius = float(robot["sim"]["foot_radius"])
        self.collisions = 0
        self.in_contact = False
        self.body_clearance = math.inf  # of the last pose scored
        self.min_clearance = math.inf
        self.path_length = 0.0
        self._sq_offset_time = 0.0
        self._inside_time = 0.0
        self.exited = False
        self._last = (x, y)

    def body_outline(self, x: float, y: float, heading: float) -> list[tuple[float, float]]:
        c, s = math.cos(heading), math.sin(heading)
        return [(x + c * px - s * py, y + s * px + c * py) for px, py in self.footprint]

    def clearance_of(self, x: float, y: float, heading: float, feet_world) -> tuple[float, float]:
        """How far the robot in this pose is from the nearest wall: (body footprint, feet), 0 when
        touching or through it."""
        reach = max([self.footprint_radius] + [math.hypot(fx - x, fy - y) + self.foot_radius for fx, fy in feet_world])
        near = self.walls.near(x, y, reach + NEAR_M)
        body, feet = self.walls.clearance((x, y), self.body_outline(x, y, heading), feet_world, self.foot_radius,
                                          near if near else None)
        return max(0.0, body), max(0.0, feet)

    def update(self, x: float, y: float, heading: float, feet_world, dt: float,
               attempted: tuple[float, float] | None = None, clearance: tuple[float, float] | None = None) -> None:
        """Score one instant at the pose (x, y, heading). `attempted` is clearance_of() of the pose
        the legs tried to reach when a wall held the body back (default: this pose's); `clearance`
        this pose's, when the caller has it already."""
        lx, ly = self._last
        self.path_length += math.hypot(x - lx, y - ly)
        self._last = (x, y)

        if clearance is None:
            clearance = self.clearance_of(x, y, heading, feet_world)
        if attempted is None:
            attempted = clearance
        worst = min(min(attempted), min(clearance))
        touching = worst <= 0.0
        self.min_clearance = min(self.min_clearance, worst)
        if touching and not self.in_contact:
            self.collisions += 1
        self.in_contact = touching
        self.body_clearance = clearance[0]

        cell = self.maze.cell_at(x, y)
        if cell is None:
            if not self.maze.contains(x, y):
                self.exited = True
            return
        lines = self.maze.centre_lines(*cell)
        if lines:
            off = min(point_segment_distance(x, y, seg) for seg in lines)
        else:
            cx, cy = self.maze.cell_centre(*cell)
            off = math.hypot(x - cx, y - cy)
        self._sq_offset_time += off * off * dt
        self._inside_time += dt

    @property
    def rms_centre_offset(self) -> float:
        return math.sqrt(self._sq_offset_time / self._inside_time) if self._inside_time > 0 else 0.0
