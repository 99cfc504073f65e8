"""When the body came to rest, from a trace of true poses (the simulator's `truth`).

The body is at rest from the earliest sample after which every pose stays within POSITION_TOL_M
and HEADING_TOL_RAD of the last one. The tolerances allow for the shove of feet touching down:
the femur and tibia of a lowering leg move at the same angular speed and do not arrive together,
so a foot slides a few millimetres in its last 5 mm (the simulator's contact tolerance) and the
least-squares body fit follows it by up to about 1.2 mm (measured at the end of every step, a
stop's or not). A walking body covers 2 mm in under 20 ms."""

from __future__ import annotations

import math
from typing import Iterable, Sequence

POSITION_TOL_M = 0.002
HEADING_TOL_RAD = 0.01


def rest_since_ns(trace: Sequence[tuple[int, float, float, float]], position_tol_m: float = POSITION_TOL_M,
                  heading_tol_rad: float = HEADING_TOL_RAD) -> int:
    """trace: (stamp_ns, x, y, heading) in time order, the last sample at rest. Returns the stamp
    from which the body stayed within the tolerances of its last pose."""
    if not trace:
        raise ValueError("rest_since_ns: an empty trace")
    _, xf, yf, hf = trace[-1]
    since = trace[-1][0]
    for t, x, y, h in reversed(trace):
        dh = math.atan2(math.sin(h - hf), math.cos(h - hf))
        if math.hypot(x - xf, y - yf) > position_tol_m or abs(dh) > heading_tol_rad:
            break
        since = t
    return since


def moving_at(trace: Iterable[tuple[int, float, float, float]], t_ns: int, window_ns: int = 30_000_000,
              min_m: float = 0.001) -> bool:
    """Whether the body moved by more than min_m over the window_ns before t_ns."""
    pts = [(x, y) for t, x, y, _ in trace if t_ns - window_ns <= t <= t_ns]
    return len(pts) >= 2 and math.hypot(pts[-1][0] - pts[0][0], pts[-1][1] - pts[0][1]) > min_m
