"""The link rig's figures, worked out from what a robot-side session saw (pure: lists in, dicts out).

Times are seconds on this host's CLOCK_MONOTONIC, as the robot-side session received each sample;
the edge stamps its frames on the same clock (edge/clock.py), and so a walk's `stamp_ns`, its sensor
frame's stamp, compares with the time the walk reached the robot. The brain stamps brain/stats with
the wall clock: `wall_offset_s` (wall minus monotonic) brings those onto the same axis.

- Standing: the body's true pose (sim/truth) moves less than STILL_MM and STILL_RAD over a centred
  window of WINDOW_S. Walking, it moves 25-80 mm or 0.18-0.36 rad in 0.2 s; between two of the brain's
  actions it stands for 0.3-0.8 s, so "stood" is the still stretch that lasts until the link is back.
- A fault's window runs from its begin to the next fault's begin (or the end of the run): losses
  count over all of it, so what a stall held and let go afterwards is not counted lost. The
  brain's side is read off its once-a-second brain/stats, which count a frame when the brain has
  handled it: a brain that lags behind (a loaded CPU) shifts some frames from one window to the
  next, so a window's loss is good to about a second of frames."""

from __future__ import annotations

import bisect
import math
import statistics
from dataclasses import dataclass

WINDOW_S = 0.2
STILL_MM = 6.0
STILL_RAD = 0.03
STALE_S = 0.5  # a walk whose sensor frame is older than this when it reaches the robot


@dataclass(frozen=True)
class Window:
    name: str
    begin: float   # the fault began
    back: float    # the link came back (the fault ended)
    until: float   # the next fault began, or the run ended


def still_intervals(truth: list[tuple[float, float, float, float]]) -> list[tuple[float, float]]:
    """[(t_from, t_to)] of standing, from (t, x, y, heading) samples in time order."""
    times = [s[0] for s in truth]
    half = WINDOW_S / 2
    still = []
    for t, *_ in truth:
        i = bisect.bisect_left(times, t - half)
        j = min(len(truth) - 1, bisect.bisect_right(times, t + half) - 1)
        a, b = truth[i], truth[j]
        moved = math.hypot(b[1] - a[1], b[2] - a[2]) * 1000 > STILL_MM or abs(_turn(a[3], b[3])) > STILL_RAD
        still.append(not moved)
    out, start = [], None
    for (t, *_), s in zip(truth, still):
        if s and start is None:
            start = t
        elif not s and start is not None:
            out.append((start, t))
            start = None
    if start is not None:
        out.append((start, truth[-1][0]))
    return out


def _turn(a: float, b: float) -> float:
    return (b - a + math.pi) % (2 * math.pi) - math.pi


def standing(intervals, w: Window) -> dict:
    """stood: s after the fault began until the robot stood for good (still until the link came
    back; 0 when it already stood); walked_again: s after the link came back until it moved;
    still_s: how long it stood between begin and back."""
    still_s = sum(max(0.0, min(b, w.back) - max(a, w.begin)) for a, b in intervals)
    at_back = next(((a, b) for a, b in intervals if a <= w.back <= b), None)
    stood = walked = None
    if at_back is not None:
        stood = max(0.0, at_back[0] - w.begin)
        walked = at_back[1] - w.back if at_back[1] < w.until else None
    return {"stood_s": stood, "walked_again_s": walked, "still_s": still_s}


def walk_ages(walks: list[tuple[float, int, int]], t0: float, t1: float) -> dict:
    """Decision latency of the walks (t received, stamp_ns, seq) that reached the robot in [t0, t1)."""
    ages = sorted(t - stamp / 1e9 for t, stamp, _ in walks if t0 <= t < t1)
    if not ages:
        return {"n": 0}
    return {"n": len(ages), "median_ms": 1000 * statistics.median(ages), "p90_ms": 1000 * _pct(ages, 0.9),
            "max_ms": 1000 * ages[-1], "stale": sum(a > STALE_S for a in ages)}


def _pct(xs: list[float], q: float) -> float:
    return xs[min(len(xs) - 1, int(q * len(xs)))]


def walks_lost(walks: list[tuple[float, int, int]], w: Window) -> dict:
    """Walks the brain put for sensor frames of the window against those that reached the robot,
    by the brain's seq (it numbers every walk it puts, in frame order): put = the seqs after the
    last walk of an earlier frame up to the last walk seen of the window's frames. A walk lost
    between two windows counts in the later one."""
    frames_t0, frames_t1 = w.begin * 1e9, w.until * 1e9
    seen = sorted({seq for _, stamp, seq in walks if frames_t0 <= stamp < frames_t1})
    if not seen:
        return {"put": None, "got": 0}
    before = [seq for _, stamp, seq in walks if stamp < frames_t0]
    lo = max(before) + 1 if before else seen[0]
    return {"put": seen[-1] - lo + 1, "got": sum(s >= lo for s in seen)}


def frames_lost(ranges: list[tuple[float, int]], brain_stats: list[tuple[float, int]], w: Window,
                wall_offset_s: float) -> dict:
    """sensor/ranges the edge published in the window (the robot side's seq span) against those the
    brain got (brain/stats: those it acted on and those a newer one overtook, at the window's ends)."""
    seqs = [seq for t, seq in ranges if w.begin <= t < w.until]
    published = (max(seqs) - min(seqs) + 1) if seqs else 0
    points = sorted((stamp - wall_offset_s, n) for stamp, n in brain_stats)
    got = None
    if points and points[0][0] <= w.begin and points[-1][0] >= w.until - 1.5:  # the run's end: its last stats
        got = round(count_at(points, w.until) - count_at(points, w.begin))
    return {"published": published, "robot_side_got": len(set(seqs)), "brain_got": got}


def count_at(points: list[tuple[float, int]], t: float) -> float:
    """A once-a-second counter (time, count) read at t: the last count before t, grown at the pace
    of the second before it, and never past the next count (a count that fell: the brain started
    again). Interpolating across a fault instead would spread the fault's loss over its edges,
    since the brain's stats of the fault itself are lost with it."""
    times = [p[0] for p in points]
    j = bisect.bisect_right(times, t)
    if j == 0:
        return points[0][1]
    ta, na = points[j - 1]
    if j == len(points):
        return na
    nb = points[j][1]
    if nb < na:
        return na
    rate = (na - points[j - 2][1]) / (ta - points[j - 2][0]) if j >= 2 and ta > points[j - 2][0] else 0.0
    return min(nb, na + max(0.0, rate) * (t - ta))


def counter_delta(stats: list[tuple[float, dict]], prefix: str, t0: float, t1: float) -> dict:
    """How much each edge/stats `errors` counter starting with PREFIX grew between t0 and t1 (the
    last stats at or before each)."""
    def at(t):
        last = {}
        for ts, errors in stats:
            if ts > t:
                break
            last = errors
        return last
    a, b = at(t0), at(t1)
    return {k: b[k] - a.get(k, 0) for k in sorted(b) if k.startswith(prefix) and b[k] - a.get(k, 0)}
