"""The least distance between neighbouring legs (robot.json motor.gait.neighbours): each leg as the
centre lines of its femur and tibia (sim/kinematics.py joints(); the coxa, 0.053 m from a joint
fixed to the body, turns about that joint and is covered by the femur's start), and the distance
between two neighbours is the least over their four pairs of segments, in 3-D. The servo positions
of each physics step are kept and measured in batches (numpy's per-call cost on a dozen rows was
twice the physics step's)."""

from __future__ import annotations

import math

import numpy as np

from hexwire import schemas

_EPS = 1e-12
BATCH = 256  # physics steps measured at once


def _dot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", u, v)


def segment_distances(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Distances between segments p1-q1 and p2-q2 (arrays of points, shape (..., 3)): the closest
    points of the two lines clamped to the segments (Ericson, Real-Time Collision Detection 5.1.9).
    Segments of zero length are not handled (a leg's femur and tibia have their lengths)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f, c, b = _dot(d1, d1), _dot(d2, d2), _dot(d2, r), _dot(d1, r), _dot(d1, d2)
    denom = a * e - b * b
    s = np.where(denom > _EPS, np.clip((b * f - c * e) / np.maximum(denom, _EPS), 0.0, 1.0), 0.0)
    t = (b * s + f) / e
    # t outside [0, 1]: clamp it and take s for that end of the second segment
    s = np.where(t < 0.0, np.clip(-c / a, 0.0, 1.0), np.where(t > 1.0, np.clip((b - c) / a, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    gap = (p1 + d1 * s[..., None]) - (p2 + d2 * t[..., None])
    return np.sqrt(_dot(gap, gap))


class LegClearance:
    """The least clearance between neighbouring legs over a run and which pair had it. legs: the
    sim/kinematics.py LegModels in robot.json order."""

    def __init__(self, legs):
        robot = schemas.robot()
        order = robot["legs"]["order"]
        pairs = robot["motor"]["gait"]["neighbours"]
        self.legs = legs
        self.pairs = [(order.index(a), order.index(b)) for a, b in pairs]
        self.names = [f"{a}-{b}" for a, b in pairs]
        self._least = math.inf
        self._least_pair: str | None = None
        self._pending: list[list[tuple[float, float, float]]] = []
        # the four segment pairs (femur or tibia against femur or tibia) of each neighbour pair
        rows = [(a, b, i, j) for a, b in self.pairs for i in (1, 2) for j in (1, 2)]
        self._a, self._b, self._i, self._j = (np.array(col) for col in zip(*rows))

    def distances(self, servos: np.ndarray) -> np.ndarray:
        """Clearance of each neighbour pair (columns in self.names' order) for instants of servo
        positions, shape (n, legs, 3: coxa, femur, tibia) -> (n, pairs)."""
        servos = np.asarray(servos, dtype=float)
        joints = np.stack([leg.joints(servos[:, i, 0], servos[:, i, 1], servos[:, i, 2])
                           for i, leg in enumerate(self.legs)], axis=1)  # (n, legs, 4, 3)
        a, b, i, j = self._a, self._b, self._i, self._j
        d = segment_distances(joints[:, a, i], joints[:, a, i + 1], joints[:, b, j], joints[:, b, j + 1])
        return d.reshape(len(servos), len(self.pairs), 4).min(axis=2)

    def add(self, servos: list[tuple[float, float, float]]) -> None:
        """One instant's servo positions, per leg (coxa, femur, tibia)."""
        self._pending.append(servos)
        if len(self._pending) >= BATCH:
            self._flush()

    def _flush(self) -> None:
        if not self._pending:
            return
        d = self.distances(self._pending)
        self._pending = []
        n, k = np.unravel_index(int(np.argmin(d)), d.shape)
        if d[n, k] < self._least:
            self._least, self._least_pair = float(d[n, k]), self.names[k]

    @property
    def least(self) -> float:
        self._flush()
        return self._least

    @property
    def least_pair(self) -> str | None:
        self._flush()
        return self._least_pair
