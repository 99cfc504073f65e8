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
from hexwire.ground import OBSTACLE_RAISE_M

from . import obstacle
from . import params as params_mod
from .align import fore_aft_error, match_facings, nearest_wall_m
from .decide import Candidate, decide
from .perception import Geometry, Perception, perceive, seen_openings
from .pid import ZERO, PidState, pid_step
from .tilemap import NAMES, N, Tile, TileMap, neighbour, relative
from .votes import vote

INPUTS = ("sensor_ranges", "motor_status", "mode", "params_brain")
QUARTER = 0.5          # walk rotation for a quarter turn: 0.5 * pi rad
SEARCH_ROTATION = 0.1  # squaring up with no wall pair's angle: turn 0.1 * pi rad (18 deg) and look again
SEARCH_STEPS = 5       # up to a quarter turn: a wall of the tile comes beside within max_wall_angle_rad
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
    pace: float = 1.0        # the last walk's x over forward_x: the share of the pace it makes


@dataclass(frozen=True)
class Align:
    stage: str               # settle -> square (-> request -> rotating -> settle) -> centre -> identify
    since_ns: int
    corrections: int = 0
    rotation: float = 0.0
    centre_rounds: int = 0
    searched: int = 0        # rotations made looking for a wall pair that gives an angle


@dataclass(frozen=True)
class Prior:
    tile_map: TileMap        # the map of the last auto run
    tile: Tile               # where it last knew it stood
    facing: int


@dataclass(frozen=True)
class BrainState:
    params: dict
    geo: Geometry
    auto: bool = False
    busy: bool = False
    now_ns: int | None = None
    seq: tuple = (("brain_decision", 0), ("brain_regulation", 0), ("cmd_obstacle_gait", 0), ("cmd_servo_speed", 0),
                  ("cmd_walk", 0))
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
    align: Align | None = None
    prior: Prior | None = None
    said: str = ""           # the last reason said while squaring up (said once, not every frame)
    planned: Candidate | None = None   # a turn agreed on the move, made at the tile centre
    crossing: obstacle.Crossing | None = None  # a bar being crossed: the obstacle gait wanted
    gait_on: bool = False              # the obstacle gait in force, as the edge's mode says
    gait_sent: tuple = (None, None)    # (engaged, stamp_ns) of the last cmd_obstacle_gait sent
    floor_m: float = 0.0               # the down IR's open-floor reading, learnt walking (obstacle.floor)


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


def _cmd(v: float) -> float:
    """A walk axis as the wire carries it: hundredths in [-1, 1], with an exact zero."""
    return round(max(-1.0, min(1.0, v)), 2) + 0.0


class _Out:
    """Collects the outputs of one step and numbers them per publisher."""

    def __init__(self, seq: tuple):
        self.seq = dict(seq)
        self.items: list[tuple[str, dict]] = []
        self.counted = False   # a numbered output was added: the state's seq changes

    def add(self, name: str, stamp_ns: int, body: dict) -> None:
        """`body`: a dict made for this output alone; it becomes the message (stamped, numbered)."""
        body["stamp_ns"] = stamp_ns
        seq = self.seq.get(name)
        if seq is not None:
            body["seq"] = seq
            self.seq[name] = seq + 1
            self.counted = True
        self.items.append((name, body))

    def seq_tuple(self) -> tuple:
        return tuple(sorted(self.seq.items()))


def _decision(out: _Out, s: BrainState, stamp: int, decision: str, reason: str, openings=None,
              placed: bool = True) -> None:
    """One brain_decision; placed False: the robot does not know its tile yet (null tile, facing)."""
    body = {"decision": decision, "reason": reason, "tile": list(s.tile) if placed else None,
            "facing": NAMES[s.facing] if placed else None,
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
    return (replace(state, seq=out.seq_tuple()) if out.counted else state), out.items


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
    gait_on = bool(msg.get("obstacle_gait", False))
    if gait_on != s.gait_on:
        s = replace(s, gait_on=gait_on)
    if msg["auto"] == s.auto:
        return s
    stamp = msg["stamp_ns"]
    if not msg["auto"]:
        s = replace(s, auto=False, phase="idle", crossing=None)
        _decision(out, s, stamp, "stop", "mode is manual: the console drives")
        return s
    # Entering auto: the robot may have been driven or carried anywhere. It squares up and centres
    # first, then looks whether the walls it sees match the map where it last knew it stood.
    prior = s.prior
    if s.tile_map.visited:
        prior = Prior(s.tile_map, s.tile, s.facing)
    elif prior is None and s.known_map is not None:
        prior = Prior(s.known_map, (0, 0), N)  # a saved map (--map) holds if the walls match at its start tile
    fresh = BrainState(params=s.params, geo=s.geo, auto=True, busy=s.busy, now_ns=s.now_ns, seq=s.seq,
                       tile_map=TileMap(), known_map=s.known_map,
                       speed_mps=s.speed_mps, pid_offset=PidState(s.pid_offset.integral),
                       pid_heading=PidState(s.pid_heading.integral), prior=prior, gait_on=s.gait_on,
                       gait_sent=s.gait_sent)
    if s.gait_on:
        # handed the robot with the gait on (the console was crossing a bar): keep it on until the
        # robot has walked the span of its feet
        span = obstacle.span_m(s.geo, s.params["motion"]["obstacle_margin_m"])
        fresh = replace(fresh, crossing=obstacle.Crossing("cross", span, stamp))
        _decision(out, fresh, stamp, "engage_obstacle_gait", "the obstacle gait is on entering auto: keeping it on "
                  f"for the next {span:.2f} m", placed=False)
    out.add("cmd_servo_speed", stamp, {"speed": s.params["motion"]["servo_speed"], "source": "brain"})
    return replace(fresh, phase="align", since_ns=stamp, align=Align(stage="settle", since_ns=stamp))


def _elapsed(s: BrainState, now: int) -> float:
    return (now - s.since_ns) / NS


def _on_ranges(s: BrainState, msg: dict, out: _Out) -> BrainState:
    now = msg["stamp_ns"]
    dt = 0.0 if s.now_ns is None else max(0, now - s.now_ns) / NS
    s = replace(s, now_ns=now)
    if not s.auto:
        return s
    seen = perceive(msg, s.params["thresholds"], s.geo, s.floor_m, OBSTACLE_RAISE_M if s.gait_on else 0.0)
    if seen.obstacle and s.crossing is not None:
        # the gait is in force before its first step has raised the body: until then the raise taken
        # makes the bar being crossed look too high; crossing it, nothing ahead is too high to cross
        seen = replace(seen, obstacle=False)
    # bars lie at tile centres: from a centre none is in the beam, so only a walk meets one (and the
    # stand-up's low body, which reads as high ground, is not taken for one)
    if s.phase == "advance" and seen.bar is not None and s.params["motion"]["obstacle_gait"]:
        s = _bar_seen(s, seen.bar, now, out)
    elif s.phase in FLOOR_PHASES and s.crossing is None and seen.ground is not None:
        floor = obstacle.floor(s.floor_m, seen.ground.height_m, s.params["thresholds"]["obstacle_rise_m"])
        if floor != s.floor_m:
            s = replace(s, floor_m=floor)
    handler = _HANDLERS[s.phase]
    s, cmd, terms = handler(s, seen, now, dt, out)
    if s.crossing is not None and s.crossing.to_go_m <= 0 and seen.bar is None:
        s = replace(s, crossing=None)
        _decision(out, s, now, "release_obstacle_gait", "walked past the bar: obstacle gait off")
    wanted = s.crossing is not None
    if obstacle.resend_due(wanted, s.gait_on, s.gait_sent, now):
        out.add("cmd_obstacle_gait", now, {"engaged": wanted, "source": "brain"})
        s = replace(s, gait_sent=(wanted, now))
    x, y, rot = _cmd(cmd[0]), _cmd(cmd[1]), _cmd(cmd[2])
    off_t, head_t = terms
    out.add("cmd_walk", now, {"x": x, "y": y, "rotation": rot, "source": "brain"})
    # six decimals, + 0.0 making -0.0 a plain zero; written out, not a helper: this runs on every
    # reading, and ten calls of a helper were a tenth of a replay
    out.add("brain_regulation", now, {
        "offset_m": None if seen.offset_m is None else round(seen.offset_m, 6) + 0.0,
        "heading_rad": None if seen.heading_rad is None else round(seen.heading_rad, 6) + 0.0,
        "offset_terms": {"p": round(off_t.p, 6) + 0.0, "i": round(off_t.i, 6) + 0.0, "d": round(off_t.d, 6) + 0.0,
                         "out": round(off_t.out, 6) + 0.0},
        "heading_terms": {"p": round(head_t.p, 6) + 0.0, "i": round(head_t.i, 6) + 0.0,
                          "d": round(head_t.d, 6) + 0.0, "out": round(head_t.out, 6) + 0.0},
        "command": {"x": x, "y": y, "rotation": rot}})
    return s


STOP = (0.0, 0.0, 0.0)
NO_TERMS = (ZERO, ZERO)
# standing at full height (not squaring up just after the stand-up) or walking: what the down IR
# reads with no bar seen is the open floor
FLOOR_PHASES = ("settle", "observe", "advance", "turn")


def _bar_seen(s: BrainState, bar, now: int, out: _Out) -> BrainState:
    margin = s.params["motion"]["obstacle_margin_m"]
    crossing = obstacle.seen(s.crossing, bar, s.geo, margin, now)
    if s.crossing is None:
        _decision(out, s, now, "engage_obstacle_gait", f"a bar {bar.height_m:.2f} m high {bar.ahead_m:.2f} m ahead: "
                  "stopping, squaring up, obstacle gait on")
    return replace(s, crossing=crossing) if crossing is not s.crossing else s


def _hold(s, seen, now, dt, out):
    return s, STOP, NO_TERMS


def _settle(s, seen, now, dt, out):
    if _elapsed(s, now) >= s.params["motion"]["settle_s"] and not s.busy:
        s = replace(s, phase="observe", since_ns=now, votes=(), observe_frames=0)
    return s, STOP, NO_TERMS


def _say(out: _Out, s: BrainState, now: int, decision: str, reason: str, openings=None) -> BrainState:
    """Say a squaring-up reason once (the robot may stand on it for many frames)."""
    if reason == s.said:
        return s
    _decision(out, s, now, decision, reason, openings, placed=False)
    return replace(s, said=reason)


def _align(s: BrainState, seen: Perception, now, dt, out):
    """Square up to the walls, centre in the tile, find the map again (or start a new one)."""
    a, motion = s.align, s.params["motion"]
    waited = (now - a.since_ns) / NS
    if a.stage == "settle":
        if waited >= motion["settle_s"] and not s.busy:
            a = replace(a, stage="square", since_ns=now)
            return replace(s, align=a), STOP, NO_TERMS
        return s, STOP, NO_TERMS
    if a.stage in ("request", "rotating"):
        return _align_rotate(s, a, now, waited)
    if a.stage == "square":
        return _square(s, seen, now, out)
    if a.stage == "centre":
        return _centre(s, seen, now, waited, out)
    return _identify(s, seen, now, out)


def _align_rotate(s: BrainState, a: Align, now: int, waited: float):
    if a.stage == "request":
        if s.busy:
            return replace(s, align=replace(a, stage="rotating", since_ns=now)), STOP, NO_TERMS
        if waited < s.params["motion"]["busy_timeout_s"]:
            return s, (0.0, 0.0, a.rotation), NO_TERMS
    elif s.busy:
        return s, STOP, NO_TERMS
    return replace(s, align=replace(a, stage="settle", since_ns=now)), STOP, NO_TERMS


def _too_close(s: BrainState, seen: Perception) -> str | None:
    near = nearest_wall_m(seen)
    limit = s.params["motion"]["turn_clearance_m"]
    if near is None:
        return None
    where, d = near
    if where == "ahead":
        d += s.geo.lidar_x_m            # the LIDAR sits ahead of the body centre
    if d < limit:
        return f"wall {d:.2f} m {where} of the body centre, closer than {limit:.2f} m: too close to turn"
    return None


def _square(s: BrainState, seen: Perception, now: int, out: _Out):
    a, th, motion = s.align, s.params["thresholds"], s.params["motion"]
    if seen.blank:
        return _say(out, s, now, "stop", "cannot square up: nothing in sensor range (no wall within the "
                                         "side IRs' or the LIDAR's range); not moving"), STOP, NO_TERMS
    angle = seen.heading_rad
    if angle is not None and abs(angle) > th["turn_tolerance_rad"] and a.corrections < motion["max_turn_corrections"] + 1:
        close = _too_close(s, seen)
        if close is not None:
            return _say(out, s, now, "stop", f"cannot square up: {close}; not moving"), STOP, NO_TERMS
        rotation = _cmd(-angle / math.pi)
        if rotation != 0.0:
            s = _say(out, s, now, "turn_left" if rotation > 0 else "turn_right",
                     f"square up: {math.degrees(angle):.1f} deg off the walls beside, rotating {rotation:+.2f} pi rad")
            a = replace(a, stage="request", since_ns=now, rotation=rotation, corrections=a.corrections + 1)
            return replace(s, align=a), STOP, NO_TERMS
    if angle is None:
        sides = f"left {seen.left.state}, right {seen.right.state}"
        if a.searched < SEARCH_STEPS and a.corrections == 0:
            close = _too_close(s, seen)
            if close is not None:
                return _say(out, s, now, "stop", f"cannot square up: {close}; not moving"), STOP, NO_TERMS
            s = _say(out, s, now, "turn_left", f"square up: no wall pair beside gives an angle ({sides}); rotating "
                                               f"{SEARCH_ROTATION:+.2f} pi rad to look")
            a = replace(a, stage="request", since_ns=now, rotation=SEARCH_ROTATION, searched=a.searched + 1)
            return replace(s, align=a), STOP, NO_TERMS
        s = _say(out, s, now, "stop", f"square up: no wall pair beside gives an angle ({sides}) after "
                                      f"{a.searched} looks; taking the heading as it stands (the regulator squares "
                                      "up on the way)")
    return replace(s, align=replace(a, stage="centre", since_ns=now, centre_rounds=0)), STOP, NO_TERMS


def _centre(s: BrainState, seen: Perception, now: int, waited: float, out: _Out):
    """Step towards the tile centre: sideways on the IRs' offset, fore-aft on the LIDAR."""
    a, motion = s.align, s.params["motion"]
    tol, step = motion["centre_tolerance_m"], s.geo.max_step_m
    lateral = seen.offset_m
    fore = fore_aft_error(seen, s.geo)
    err_y = 0.0 if lateral is None else -lateral
    err_x = 0.0 if fore is None else fore
    if (abs(err_x) <= tol and abs(err_y) <= tol) or waited >= motion["centre_timeout_s"]:
        if waited >= motion["centre_timeout_s"]:
            s = _say(out, s, now, "stop", f"centre: not within {tol:.2f} m after {motion['centre_timeout_s']:g} s "
                                          f"(x {err_x:+.2f} m, y {err_y:+.2f} m); going on from here")
        a = replace(a, stage="identify", since_ns=now)
        return replace(s, align=a, votes=(), observe_frames=0), STOP, NO_TERMS
    # one step covers most of the error; the IRs lag a step behind, so never a full one
    x = max(-0.5, min(0.5, 0.8 * err_x / step)) if abs(err_x) > tol / 2 else 0.0
    y = max(-0.5, min(0.5, 0.8 * err_y / step)) if abs(err_y) > tol / 2 else 0.0
    x = math.copysign(max(abs(x), 0.1), x) if x else 0.0
    y = math.copysign(max(abs(y), 0.1), y) if y else 0.0
    return s, (x, y, 0.0), NO_TERMS


def _identify(s: BrainState, seen: Perception, now: int, out: _Out):
    """Three agreeing looks at the walls, then: the old map if they match it, else a new one."""
    if s.votes and (now - s.vote_ns) / NS < s.params["motion"]["vote_interval_s"]:
        return s, STOP, NO_TERMS
    openings = seen_openings(seen)
    votes, agreed = vote(s.votes, openings)
    frames = s.observe_frames + 1
    if not agreed:
        if frames >= s.params["motion"]["max_observe_frames"]:
            agreed = True
        else:
            return replace(s, votes=votes, vote_ns=now, observe_frames=frames), STOP, NO_TERMS
    shown = ", ".join(f"{k} {'?' if v is None else ('open' if v else 'wall')}"
                      for k, v in zip(("left", "ahead", "right"), openings))
    p = s.prior
    s = replace(s, align=None, phase="settle", since_ns=now, votes=(), observe_frames=0, said="")
    if p is None:
        s = replace(s, tile=(0, 0), facing=N, tile_map=TileMap())
        _decision(out, s, now, "stop", f"squared up and centred ({shown}): a new map, this tile (0, 0) facing n",
                  openings)
        return s, STOP, NO_TERMS
    facings = match_facings(p.tile_map, p.tile, openings, p.facing)
    where = f"tile ({p.tile[0]}, {p.tile[1]})"
    if facings and (facings[0] == p.facing or len(facings) == 1):
        f = facings[0]
        s = replace(s, tile=p.tile, facing=f, tile_map=p.tile_map, prior=None)
        _decision(out, s, now, "stop", f"squared up and centred ({shown}): the walls match the map at {where} "
                                       f"facing {NAMES[f]}; keeping the map", openings)
        return s, STOP, NO_TERMS
    why = (f"they match {where} in {len(facings)} facings ({', '.join(NAMES[f] for f in facings)}), not the "
           f"last known {NAMES[p.facing]}" if facings else f"they match the map at {where} in none of the 4 facings")
    s = replace(s, tile=(0, 0), facing=N, tile_map=TileMap(), prior=None)
    _decision(out, s, now, "stop", f"squared up and centred ({shown}): {why}; a new map, this tile (0, 0) "
                                   "facing n", openings)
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
    if cand.decision == "go_forward":
        outside = s.outside_tiles + 1 if seen.sees_nothing else 0
        s = replace(s, phase="advance", since_ns=now, outside_tiles=outside,
                    advance=Advance(goal_m=_goal(s, seen), last_lidar_m=seen.lidar_m),
                    pid_offset=PidState(s.pid_offset.integral), pid_heading=PidState(s.pid_heading.integral),
                    votes=())
        return s, STOP, NO_TERMS
    return _act(s, cand, now)


def _goal(s: BrainState, seen: Perception, remaining: float = 0.0) -> float:
    """The distance to the next tile centre after the one `remaining` m ahead (0: the robot stands
    at a centre), snapped to the LIDAR's wall ahead when it sees one, else one tile further."""
    tile, centre = s.geo.tile_m, s.geo.lidar_at_centre_m
    plain = remaining + tile
    if seen.lidar_m is None:
        return plain
    beyond = round((seen.lidar_m - centre - remaining) / tile)   # tiles from that centre's tile to the wall
    if beyond < 1:
        return plain
    goal = seen.lidar_m - (centre + tile * (beyond - 1))
    return min(remaining + 1.5 * tile, max(remaining + 0.5 * tile, goal))


def _advance(s: BrainState, seen: Perception, now, dt, out):
    a, motion, th = s.advance, s.params["motion"], s.params["thresholds"]
    speed = s.speed_mps if s.speed_mps is not None else motion["walk_speed_mps"]
    lidar = seen.lidar_m
    if lidar is not None and a.last_lidar_m is not None and abs(a.last_lidar_m - lidar) <= motion["lidar_jump_m"]:
        moved = a.last_lidar_m - lidar
        a = replace(a, travelled_m=a.travelled_m + moved, lidar_m=a.lidar_m + moved, lidar_s=a.lidar_s + dt)
    else:
        # no LIDAR measure: the pace assumed; crossing, the obstacle gait's low bound, so that the
        # gait is never released early
        if s.crossing is not None:
            moved = motion["obstacle_speed_mps"] * dt if a.pace > 0 else 0.0
        else:
            moved = speed * dt * a.pace
        a = replace(a, travelled_m=a.travelled_m + moved)
    a = replace(a, last_lidar_m=lidar)
    crossing = s.crossing
    if crossing is not None:
        crossing = obstacle.stopped(obstacle.walked(crossing, moved), now, motion["settle_s"])
        if crossing.stage == "square" and obstacle.ready(s.gait_on, seen.heading_rad, motion["obstacle_square_rad"]):
            crossing = obstacle.Crossing("cross", crossing.to_go_m, now)
        s = replace(s, crossing=crossing)

    blocked = seen.obstacle or (lidar is not None and lidar < th["lidar_stop_m"])
    remaining = a.goal_m - a.travelled_m
    arrived = remaining <= motion["advance_lead_m"]
    if blocked or arrived:
        tile = neighbour(s.tile, s.facing) if a.travelled_m >= s.geo.tile_m / 2 else s.tile
        new_speed = s.speed_mps
        if a.lidar_m > s.geo.tile_m / 2 and a.lidar_s > 0:
            measured = a.lidar_m / a.lidar_s
            new_speed = measured if s.speed_mps is None else (s.speed_mps + measured) / 2
        planned = s.planned
        s = replace(s, phase="settle", since_ns=now, advance=None, tile=tile, speed_mps=new_speed, planned=None,
                    votes=())
        if blocked:
            what = "ground ahead too high to step over" if seen.obstacle else f"wall {lidar:.2f} m ahead"
            _decision(out, s, now, "stop", f"{what} while walking: stopped to look again")
        elif planned is not None:
            return _act(s, planned, now)
        return s, STOP, NO_TERMS

    if remaining <= motion["vote_window_m"] and s.planned is None:
        s, a = _vote_on_the_move(replace(s, advance=a), seen, now, remaining, out)

    if s.crossing is not None and s.crossing.stage == "stop":
        # an exact zero (no regulator's y or rotation): the motor unit cuts the step under way
        return replace(s, advance=replace(a, pace=0.0) if a.pace else a), STOP, NO_TERMS
    g_off, g_head = s.params["offset_pid"], s.params["heading_pid"]
    pid_off, t_off = pid_step(g_off, s.pid_offset, seen.offset_m, dt)
    pid_head, t_head = pid_step(g_head, s.pid_heading, seen.heading_rad, dt)
    x = motion["forward_x"]
    if s.crossing is not None:
        x = 0.0 if s.crossing.stage == "square" else min(x, motion["obstacle_forward_x"])
    pace = x / motion["forward_x"]
    if pace != a.pace:
        a = replace(a, pace=pace)
    s = replace(s, advance=a, pid_offset=pid_off, pid_heading=pid_head)
    return s, (x, t_off.out, t_head.out), (t_off, t_head)


def _vote_on_the_move(s: BrainState, seen: Perception, now: int, remaining: float, out: _Out):
    """Near the next tile centre, a candidate per fresh reading; three agreeing decide there. Go on:
    the walk runs on to the centre after it, without a stop. A turn (or the end): the robot walks
    on to the centre and makes it there, with no second look."""
    a = s.advance
    if s.votes and (now - s.vote_ns) / NS < s.params["motion"]["vote_interval_s"]:
        return s, a
    ahead = neighbour(s.tile, s.facing)
    cand = decide(s.tile_map, ahead, s.facing, seen, s.outside_tiles)
    votes, agreed = vote(s.votes, cand.vote_key)
    s = replace(s, votes=votes, vote_ns=now)
    if not agreed:
        return s, a
    s = replace(s, votes=())
    if cand.decision == "go_forward":
        outside = s.outside_tiles + 1 if seen.sees_nothing else 0
        s = replace(s, tile=ahead, tile_map=cand.tile_map, outside_tiles=outside)
        _decision(out, s, now, cand.decision, f"{cand.reason} (on the move)", cand.openings)
        a = Advance(goal_m=_goal(s, seen, remaining), last_lidar_m=seen.lidar_m,
                    lidar_m=a.lidar_m, lidar_s=a.lidar_s)
        return replace(s, advance=a), a
    _decision(out, replace(s, tile=ahead), now, cand.decision, f"{cand.reason} (seen on the move; made at the centre)",
              cand.openings)
    return replace(s, tile_map=cand.tile_map, planned=cand), a


def _act(s: BrainState, cand: Candidate, now: int):
    """Carry out an agreed candidate that is not a walk on: a turn on the spot, or the end."""
    if cand.decision in ("stop", "exited"):
        return replace(s, phase="done", since_ns=now), STOP, NO_TERMS
    turn = Turn(quarters=cand.turn, rotation=cand.turn * QUARTER, stage="request", since_ns=now)
    if s.crossing is not None:  # turning over a bar: it may lie anywhere under the feet after
        s = replace(s, crossing=obstacle.turned(s.crossing, s.geo, s.params["motion"]["obstacle_margin_m"]))
    return replace(s, phase="turn", since_ns=now, turn=turn), STOP, NO_TERMS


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


_HANDLERS = {"align": _align, "settle": _settle, "observe": _observe, "advance": _advance, "turn": _turn, "done": _hold, "idle": _hold}
