"""The brain's pure core: step(state, inputs) -> (state, outputs).

Inputs are (name, message) pairs, named as in schemas/keys.json: "sensor_ranges", "motor_status",
"mode", and "params_brain" for a parameter change. Outputs are (name, message) pairs: "cmd_walk",
"brain_decision" and "brain_regulation" to publish, and "params_in_force" / "params_refused" as
the answer to a parameter change. Time is the inputs' stamp_ns; there is no clock, no randomness
and no I/O here, so the same inputs give the same outputs, byte for byte (canonical_json).

The robot works tile by tile. At a tile centre it stands and observes; when three candidate
decisions in a row agree it acts: it walks one tile (the LIDAR measures the way, the PID keeps it
on the centre line), or it turns on the spot (a strict rotation of rotation*pi rad, reference 4.4)
and finishes the turn on the motor's busy flag and the measured wall angle. A sensor frame drives
each step; one walk command goes out per frame, so the edge's deadman never starves."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from hexwire import schemas

from . import params as params_mod
from .decide import Candidate, decide
from .perception import Geometry, Perception, perceive
from .pid import ZERO, PidState, pid_step
from .tilemap import NAMES, N, Tile, TileMap, neighbour, relative
from .votes import vote

INPUTS = ("sensor_ranges", "motor_status", "mode", "params_brain")
QUARTER = 0.5          # walk rotation for a quarter turn: 0.5 * pi rad
NS = 1_000_000_000


@dataclass(frozen=True)
class Turn:
    quarters: int            # the turn decided, counter-clockwise quarters
    rotation: float          # the rotation being asked of the motor now
    stage: str               # request -> rotating -> settle -> check
    since_ns: int
    corrections: int = 0


@dataclass(frozen=True)
class Advance:
    goal_m: float            # distance to the next tile centre
    travelled_m: float = 0.0
    last_lidar_m: float | None = None
    lidar_m: float = 0.0     # part of travelled_m measured with the LIDAR
    lidar_s: float = 0.0     # and the time it took


@dataclass(frozen=True)
class BrainState:
    params: dict
    geo: Geometry
    auto: bool = False
    busy: bool = False
    now_ns: int | None = None
    seq: tuple = (("brain_decision", 0), ("brain_regulation", 0), ("cmd_walk", 0))
    phase: str = "idle"      # idle, settle, observe, advance, turn, done
    since_ns: int = 0
    tile: Tile = (0, 0)
    facing: int = N
    tile_map: TileMap = field(default_factory=TileMap)
    known_map: TileMap | None = None   # a saved map (--map) the robot starts from at its start tile
    outside_tiles: int = 0
    votes: tuple = ()
    vote_ns: int = 0
    observe_frames: int = 0
    turn: Turn | None = None
    advance: Advance | None = None
    speed_mps: float | None = None
    pid_offset: PidState = PidState()
    pid_heading: PidState = PidState()


def replace(obj, **changes):
    """dataclasses.replace for the frozen, slot-less dataclasses of this module (plain fields, no
    __post_init__, no InitVar): the same new object, without dataclasses' walk over the fields,
    which was the largest single cost of a step. An unknown field name is refused as there."""
    new = object.__new__(obj.__class__)
    d = new.__dict__
    d.update(obj.__dict__)
    for k in changes:
        if k not in d:
            raise TypeError(f"{obj.__class__.__name__}: no field '{k}'")
    d.update(changes)
    return new


def initial_state(params: dict | None = None, tile_map: TileMap | None = None) -> BrainState:
    """`tile_map`: a map saved by an earlier run from the same start (brain/mapfile.py); the robot
    plans on it from the start, so it goes straight to a known exit."""
    p = params_mod.validate(params) if params is not None else params_mod.load()
    return BrainState(params=p, geo=Geometry.from_schemas(), tile_map=tile_map or TileMap(), known_map=tile_map)


def _r(v: float) -> float:
    return round(v, 6) + 0.0


def _cmd(v: float) -> float:
    """A walk axis as the wire carries it: hundredths in [-1, 1], with an exact zero."""
    return round(max(-1.0, min(1.0, v)), 2) + 0.0


class _Out:
    """Collects the outputs of one step and numbers them per publisher."""

    def __init__(self, seq: tuple):
        self.seq = dict(seq)
        self.items: list[tuple[str, dict]] = []

    def add(self, name: str, stamp_ns: int, body: dict) -> None:
        if name in self.seq:
            msg = {"stamp_ns": stamp_ns, "seq": self.seq[name], **body}
            self.seq[name] += 1
        else:
            msg = {"stamp_ns": stamp_ns, **body}
        self.items.append((name, msg))

    def seq_tuple(self) -> tuple:
        return tuple(sorted(self.seq.items()))


def _decision(out: _Out, s: BrainState, stamp: int, decision: str, reason: str, openings=None) -> None:
    body = {"decision": decision, "reason": reason, "tile": list(s.tile), "facing": NAMES[s.facing],
            "openings": None if openings is None else dict(zip(("left", "ahead", "right"), openings))}
    out.add("brain_decision", stamp, body)


def step(state: BrainState, inputs) -> tuple[BrainState, list[tuple[str, dict]]]:
    """Apply the inputs in order; return the new state and every output, in order."""
    out = _Out(state.seq)
    for name, msg in inputs:
        if name not in INPUTS:
            raise ValueError(f"brain input '{name}': expected one of {', '.join(INPUTS)}")
        if name == "params_brain":
            state = _on_params(state, msg, out)
            continue
        schemas.validate(name, msg)
        if name == "motor_status":
            state = replace(state, busy=msg["busy_rotating"])
        elif name == "mode":
            state = _on_mode(state, msg, out)
        else:
            state = _on_ranges(state, msg, out)
    return replace(state, seq=out.seq_tuple()), out.items


def _on_params(s: BrainState, change, out: _Out) -> BrainState:
    stamp = change.get("stamp_ns") if isinstance(change, dict) else None
    stamp = stamp if isinstance(stamp, int) and stamp >= 0 else 0
    try:
        merged = params_mod.merge(s.params, change)
    except params_mod.ParamError as exc:
        out.add("params_refused", stamp, {"reason": str(exc)})
        return s
    out.add("params_in_force", stamp, {"params": merged})
    return replace(s, params=merged)


def _on_mode(s: BrainState, msg: dict, out: _Out) -> BrainState:
    if msg["auto"] == s.auto:
        return s
    stamp = msg["stamp_ns"]
    if not msg["auto"]:
        s = replace(s, auto=False, phase="idle")
        _decision(out, s, stamp, "stop", "mode is manual: the console drives")
        return s
    # Entering auto: wherever the robot was carried, the old map no longer holds.
    fresh = BrainState(params=s.params, geo=s.geo, auto=True, busy=s.busy, now_ns=s.now_ns, seq=s.seq,
                       tile_map=s.known_map or TileMap(), known_map=s.known_map,  # a --map holds at the start tile
                       speed_mps=s.speed_mps, pid_offset=PidState(s.pid_offset.integral),
                       pid_heading=PidState(s.pid_heading.integral))
    return replace(fresh, phase="settle", since_ns=stamp)


def _elapsed(s: BrainState, now: int) -> float:
    return (now - s.since_ns) / NS


def _on_ranges(s: BrainState, msg: dict, out: _Out) -> BrainState:
    now = msg["stamp_ns"]
    dt = 0.0 if s.now_ns is None else max(0, now - s.now_ns) / NS
    s = replace(s, now_ns=now)
    if not s.auto:
        return s
    seen = perceive(msg, s.params["thresholds"], s.geo)
    handler = _HANDLERS[s.phase]
    s, cmd, terms = handler(s, seen, now, dt, out)
    x, y, rot = _cmd(cmd[0]), _cmd(cmd[1]), _cmd(cmd[2])
    off_t, head_t = terms
    out.add("cmd_walk", now, {"x": x, "y": y, "rotation": rot, "source": "brain"})
    out.add("brain_regulation", now, {
        "offset_m": None if seen.offset_m is None else _r(seen.offset_m),
        "heading_rad": None if seen.heading_rad is None else _r(seen.heading_rad),
        "offset_terms": {"p": _r(off_t.p), "i": _r(off_t.i), "d": _r(off_t.d), "out": _r(off_t.out)},
        "heading_terms": {"p": _r(head_t.p), "i": _r(head_t.i), "d": _r(head_t.d), "out": _r(head_t.out)},
        "command": {"x": x, "y": y, "rotation": rot}})
    return s


STOP = (0.0, 0.0, 0.0)
NO_TERMS = (ZERO, ZERO)


def _hold(s, seen, now, dt, out):
    return s, STOP, NO_TERMS


def _settle(s, seen, now, dt, out):
    if _elapsed(s, now) >= s.params["motion"]["settle_s"] and not s.busy:
        s = replace(s, phase="observe", since_ns=now, votes=(), observe_frames=0)
    return s, STOP, NO_TERMS


def _observe(s: BrainState, seen: Perception, now, dt, out):
    if s.votes and (now - s.vote_ns) / NS < s.params["motion"]["vote_interval_s"]:
        return s, STOP, NO_TERMS
    s = replace(s, vote_ns=now)
    cand = decide(s.tile_map, s.tile, s.facing, seen, s.outside_tiles)
    votes, agreed = vote(s.votes, cand.vote_key)
    frames = s.observe_frames + 1
    if not agreed:
        if frames >= s.params["motion"]["max_observe_frames"]:
            _decision(out, s, now, "stop", f"no three agreeing observations in {frames} frames; looking again")
            return replace(s, phase="settle", since_ns=now, votes=()), STOP, NO_TERMS
        return replace(s, votes=votes, observe_frames=frames), STOP, NO_TERMS
    return _commit(replace(s, votes=(), observe_frames=0), cand, seen, now, out)


def _commit(s: BrainState, cand: Candidate, seen: Perception, now: int, out: _Out):
    s = replace(s, tile_map=cand.tile_map)
    _decision(out, s, now, cand.decision, cand.reason, cand.openings)
    if cand.decision in ("stop", "exited"):
        return replace(s, phase="done", since_ns=now), STOP, NO_TERMS
    if cand.decision == "go_forward":
        outside = s.outside_tiles + 1 if seen.sees_nothing else 0
        s = replace(s, phase="advance", since_ns=now, outside_tiles=outside,
                    advance=Advance(goal_m=_goal(s, seen), last_lidar_m=seen.lidar_m),
                    pid_offset=PidState(s.pid_offset.integral), pid_heading=PidState(s.pid_heading.integral))
        return s, STOP, NO_TERMS
    turn = Turn(quarters=cand.turn, rotation=cand.turn * QUARTER, stage="request", since_ns=now)
    return replace(s, phase="turn", since_ns=now, turn=turn), STOP, NO_TERMS


def _goal(s: BrainState, seen: Perception) -> float:
    """Distance to the next tile centre: snapped to the LIDAR's wall ahead, else one tile."""
    tile, centre = s.geo.tile_m, s.geo.lidar_at_centre_m
    if seen.lidar_m is None:
        return tile
    walls_ahead = round((seen.lidar_m - centre) / tile)
    if walls_ahead < 1:
        return tile
    goal = seen.lidar_m - (centre + tile * (walls_ahead - 1))
    return min(1.5 * tile, max(0.5 * tile, goal))


def _advance(s: BrainState, seen: Perception, now, dt, out):
    a, motion, th = s.advance, s.params["motion"], s.params["thresholds"]
    speed = s.speed_mps if s.speed_mps is not None else motion["walk_speed_mps"]
    lidar = seen.lidar_m
    if lidar is not None and a.last_lidar_m is not None and abs(a.last_lidar_m - lidar) <= motion["lidar_jump_m"]:
        moved = a.last_lidar_m - lidar
        a = replace(a, travelled_m=a.travelled_m + moved, lidar_m=a.lidar_m + moved, lidar_s=a.lidar_s + dt)
    else:
        a = replace(a, travelled_m=a.travelled_m + speed * dt)
    a = replace(a, last_lidar_m=lidar)

    blocked = seen.obstacle or (lidar is not None and lidar < th["lidar_stop_m"])
    arrived = a.travelled_m >= a.goal_m - motion["advance_lead_m"]
    if blocked or arrived:
        tile = neighbour(s.tile, s.facing) if a.travelled_m >= s.geo.tile_m / 2 else s.tile
        new_speed = s.speed_mps
        if a.lidar_m > s.geo.tile_m / 2 and a.lidar_s > 0:
            measured = a.lidar_m / a.lidar_s
            new_speed = measured if s.speed_mps is None else (s.speed_mps + measured) / 2
        s = replace(s, phase="settle", since_ns=now, advance=None, tile=tile, speed_mps=new_speed)
        if blocked:
            what = "obstacle under the nose" if seen.obstacle else f"wall {lidar:.2f} m ahead"
            _decision(out, s, now, "stop", f"{what} while walking: stopped to look again")
        return s, STOP, NO_TERMS

    g_off, g_head = s.params["offset_pid"], s.params["heading_pid"]
    pid_off, t_off = pid_step(g_off, s.pid_offset, seen.offset_m, dt)
    pid_head, t_head = pid_step(g_head, s.pid_heading, seen.heading_rad, dt)
    s = replace(s, advance=a, pid_offset=pid_off, pid_heading=pid_head)
    return s, (motion["forward_x"], t_off.out, t_head.out), (t_off, t_head)


def _turn(s: BrainState, seen: Perception, now, dt, out):
    t, motion = s.turn, s.params["motion"]
    waited = (now - t.since_ns) / NS
    if t.stage == "request":
        if s.busy:
            t = replace(t, stage="rotating", since_ns=now)
        elif waited >= motion["busy_timeout_s"]:
            _decision(out, s, now, "stop", f"motor did not report a rotation within {motion['busy_timeout_s']} s; "
                                           "checking the wall angle")
            t = replace(t, stage="settle", since_ns=now)
        else:
            return s, (0.0, 0.0, t.rotation), NO_TERMS
    elif t.stage == "rotating":
        if not s.busy:
            t = replace(t, stage="settle", since_ns=now)
    elif t.stage == "settle":
        if waited >= motion["settle_s"]:
            t = replace(t, stage="check", since_ns=now)
    else:
        return _check_turn(s, seen, now, out)
    return replace(s, turn=t), STOP, NO_TERMS


def _check_turn(s: BrainState, seen: Perception, now: int, out: _Out):
    t, tol = s.turn, s.params["thresholds"]["turn_tolerance_rad"]
    angle = seen.heading_rad
    if angle is not None and abs(angle) > tol and t.corrections < s.params["motion"]["max_turn_corrections"]:
        rotation = _cmd(-angle / math.pi)
        if rotation != 0.0:
            t = replace(t, rotation=rotation, stage="request", since_ns=now, corrections=t.corrections + 1)
            return replace(s, turn=t), STOP, NO_TERMS
    if angle is None:
        why = "no wall beside to measure the angle against"
    elif abs(angle) <= tol:
        why = f"wall angle {math.degrees(angle):.1f} deg within {math.degrees(tol):.1f}"
    else:
        why = f"wall angle {math.degrees(angle):.1f} deg after {t.corrections} corrections; the regulator takes over"
    s = replace(s, facing=relative(s.facing, t.quarters), turn=None, phase="observe", since_ns=now,
                votes=(), observe_frames=0)
    _decision(out, s, now, "complete_turn", f"motor idle, {why}")
    return s, STOP, NO_TERMS


_HANDLERS = {"settle": _settle, "observe": _observe, "advance": _advance, "turn": _turn, "done": _hold, "idle": _hold}
