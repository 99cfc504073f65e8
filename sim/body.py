"""Body motion from the legs. The body rests on its lowest feet (those within the contact tolerance
of the lowest); a foot on the ground stays where it is, so between two instants the body takes the
planar rigid motion that best keeps the feet that stayed on the ground in place (least squares,
the 2-D Kabsch solution). What that motion cannot satisfy slips. An optional seeded slip scales
each motion by a random factor near 1. The simulator holds the body where a wall stops it. Over
the maze's low bars a foot's ground is the bar's top, and a foot that runs into a bar's side is
held there (sim/bars.py)."""

from __future__ import annotations

import math

import numpy as np

from .bars import BarFeet


class Body:
    def __init__(self, x: float, y: float, heading: float, *, contact_tol: float, slip: float = 0.0,
                 rng: np.random.Generator | None = None):
        self.x, self.y, self.heading = x, y, heading
        self.height = 0.0
        self.contact_tol = contact_tol
        self.slip = slip
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.anchors: dict[int, tuple[float, float]] = {}  # leg index -> foot in the world
        self.feet_world: list[tuple[float, float]] = []
        self._feet: list[tuple[float, float, float]] = []
        self._contact: list[int] = []

    def to_world(self, bx: float, by: float) -> tuple[float, float]:
        c, s = math.cos(self.heading), math.sin(self.heading)
        return (self.x + c * bx - s * by, self.y + s * bx + c * by)

    def step(self, feet: list[tuple[float, float, float]], bars: BarFeet | None = None) -> None:
        """New foot positions in the robot frame (after the servos moved): move the body. `bars`:
        the maze's low bars under the feet (sim/bars.py): a foot may stand on one, or be held by
        its side."""
        c, s = math.cos(self.heading), math.sin(self.heading)
        moved = [(self.x + c * f[0] - s * f[1], self.y + s * f[0] + c * f[1]) for f in feet]
        if bars is None:
            zmin = min(f[2] for f in feet)
            self.height = -zmin
            contact = [i for i, f in enumerate(feet) if f[2] <= zmin + self.contact_tol]
        else:
            z = [f[2] for f in feet]
            moved, ground = bars.place(moved, z, lambda g: max(gi - zi for gi, zi in zip(g, z)))
            lift = [gi - zi for gi, zi in zip(ground, z)]
            self.height = max(lift)
            contact = [i for i, h in enumerate(lift) if h >= self.height - self.contact_tol]
        kept = [i for i in contact if i in self.anchors]
        if kept:
            dth, tx, ty, px, py = _rigid_fit([moved[i] for i in kept], [self.anchors[i] for i in kept])
            if self.slip > 0.0:
                # scale the rotation and the displacement of the feet's centroid (px, py), so a turn
                # on the spot stays a turn about the feet
                k_rot, k_lin = 1.0 + self.slip * self.rng.standard_normal(2)
                cr, sr = math.cos(dth), math.sin(dth)
                ux, uy = cr * px - sr * py + tx - px, sr * px + cr * py + ty - py
                dth *= k_rot
                cr, sr = math.cos(dth), math.sin(dth)
                tx = px + k_lin * ux - (cr * px - sr * py)
                ty = py + k_lin * uy - (sr * px + cr * py)
            if dth or tx or ty:
                cr, sr = math.cos(dth), math.sin(dth)
                self.x, self.y = cr * self.x - sr * self.y + tx, sr * self.x + cr * self.y + ty
                self.heading = _wrap(self.heading + dth)
                moved = [(cr * mx - sr * my + tx, sr * mx + cr * my + ty) for mx, my in moved]
        if bars is not None:
            moved = [bars.held.get(i, m) for i, m in enumerate(moved)]  # a held foot stays put in the world
            bars.remember(moved)
        self.feet_world = moved
        self.anchors = {i: moved[i] for i in contact}
        self._feet, self._contact = feet, contact

    def pose(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.heading)

    def hold(self, pose: tuple[float, float, float]) -> None:
        """Undo the last step's motion (something stopped the body): the feet on the ground slip."""
        self.x, self.y, self.heading = pose
        self.feet_world = [self.to_world(f[0], f[1]) for f in self._feet]
        self.anchors = {i: self.feet_world[i] for i in self._contact}


def _rigid_fit(src: list[tuple[float, float]], dst: list[tuple[float, float]]):
    """Rotation dth and translation (tx, ty) minimising sum |R src + t - dst|^2, and src's centroid."""
    n = len(src)
    sx = sum(p[0] for p in src) / n
    sy = sum(p[1] for p in src) / n
    dx = sum(p[0] for p in dst) / n
    dy = sum(p[1] for p in dst) / n
    if n == 1:
        return 0.0, dx - sx, dy - sy, sx, sy
    num = den = 0.0
    for (ax, ay), (bx, by) in zip(src, dst):
        ax, ay, bx, by = ax - sx, ay - sy, bx - dx, by - dy
        num += ax * by - ay * bx
        den += ax * bx + ay * by
    dth = math.atan2(num, den)
    c, s = math.cos(dth), math.sin(dth)
    return dth, dx - (c * sx - s * sy), dy - (s * sx + c * sy), sx, sy


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))
