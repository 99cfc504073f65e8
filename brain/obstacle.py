"""Obstacle mode: a low bar across the corridor ahead, seen by the down IR (perception's `bar`),
crossed in the obstacle gait. Pure, like the rest of the core.

Seen while walking, the robot stops dead (an exact zero walk, so the motor unit cuts the step under
way at its next sub-step boundary and sets the raised feet down in place: the bar shows late, its
face some 0.29 m ahead, and a normal step planned before it showed would carry a front foot 0.32 m
past where its body started, into the face), holds the stop for `settle_s`, squares up to the
corridor with the gait asked for, and walks on slowly once the edge reports the gait in force (its
`mode` message) and the heading is within `obstacle_square_rad`. The gait stays on until the robot has walked far enough for its back feet
to be `obstacle_margin_m` past the bar's far side (measured as the walk measures: the LIDAR, else
the pace), and the bar no longer shows ahead; a turn meanwhile re-arms the whole span of the feet,
since the bar may then lie anywhere under the robot. The command is sent when the wanted gait and
the one in force differ, and again every RESEND_S while they still do (a put lost on a bad link)."""

from __future__ import annotations

from dataclasses import dataclass

from hexwire.ground import Ground

from .perception import Geometry

RESEND_S = 1.0
FLOOR_GAIN = 0.1   # a new open-floor reading's weight in the learnt floor
FLOOR_MAX_M = 0.03  # the learnt floor stays within this of the nominal (a calibration's bias, never a bar)


@dataclass(frozen=True)
class Crossing:
    stage: str        # "stop": an exact stop -> "square": squaring up, the gait asked for -> "cross": walking over slowly
    to_go_m: float    # forward travel left before the gait may be released
    since_ns: int


def needed_m(bar: Ground, geo: Geometry, margin_m: float) -> float:
    """Forward travel until the back feet are margin_m past the far side of a bar seen at bar.ahead_m."""
    return bar.ahead_m + geo.bar_depth_m + geo.back_reach_m + margin_m


def span_m(geo: Geometry, margin_m: float) -> float:
    """Forward travel that clears a bar lying anywhere under the feet (the legs are symmetric fore and aft)."""
    return 2 * geo.back_reach_m + geo.bar_depth_m + margin_m


def seen(crossing: Crossing | None, bar: Ground, geo: Geometry, margin_m: float, now_ns: int) -> Crossing:
    """A bar seen: a new crossing, or the one under way re-armed to cover it."""
    need = needed_m(bar, geo, margin_m)
    if crossing is None:
        return Crossing("stop", need, now_ns)
    if need <= crossing.to_go_m:
        return crossing
    return Crossing(crossing.stage, need, crossing.since_ns)


def walked(crossing: Crossing, metres: float) -> Crossing:
    return Crossing(crossing.stage, crossing.to_go_m - metres, crossing.since_ns)


def turned(crossing: Crossing, geo: Geometry, margin_m: float) -> Crossing:
    return Crossing(crossing.stage, max(crossing.to_go_m, span_m(geo, margin_m)), crossing.since_ns)


def floor(floor_m: float, height_m: float, rise_m: float) -> float:
    """The open-floor reading learnt from one more reading while walking with no bar seen: the
    calibration's bias, against which a rise is judged. A reading off it by more than rise_m (a
    wall under the beam, a bar's face) teaches nothing."""
    if abs(height_m - floor_m) > rise_m:
        return floor_m
    new = floor_m + FLOOR_GAIN * (height_m - floor_m)
    return max(-FLOOR_MAX_M, min(FLOOR_MAX_M, new))


def stopped(crossing: Crossing, now_ns: int, settle_s: float) -> Crossing:
    """The stop held settle_s: the step under way cut and its feet down, the robot may square up."""
    if crossing.stage == "stop" and now_ns - crossing.since_ns >= settle_s * 1e9:
        return Crossing("square", crossing.to_go_m, now_ns)
    return crossing


def ready(gait_on: bool, heading_rad: float | None, square_rad: float) -> bool:
    """Squared up with the gait in force: the crossing may walk on. No wall pair to measure the
    heading against is no reason to stand for ever: the regulator squares up on the way."""
    return gait_on and (heading_rad is None or abs(heading_rad) <= square_rad)


def resend_due(wanted: bool, gait_on: bool, sent: tuple, now_ns: int) -> bool:
    """sent: (the engaged last sent, when; None before any)."""
    if wanted == gait_on:
        return False
    last, at = sent
    return last != wanted or at is None or now_ns - at >= RESEND_S * 1e9
