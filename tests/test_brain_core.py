"""The pure core end to end on scripted inputs: votes, turns finished on the busy flag and the wall
angle, walking one tile on the LIDAR with the PID, live parameter changes, determinism."""

import math

import pytest

from hexwire import schemas
from hexwire.brain import initial_state, params, step
from hexwire.brain.tilemap import E, W
from hexwire.schemas import MessageError
from test_brain_perception import readings

MS = 1_000_000
PUBLISHED = ("cmd_walk", "brain_decision", "brain_regulation")


class Script:
    """Feeds the core like the edge would: a sensor frame every 50 ms, motor status on change."""

    def __init__(self, p=None, squared=True, **motion):
        if p is None:       # the frame counts below assume these, whatever params.json says
            p = params.load()
            p["motion"].update(settle_s=0.6, vote_interval_s=0.05, max_turn_corrections=2, **motion)
            p["thresholds"].update(turn_tolerance_rad=0.12)
        self.state = initial_state(p)
        self.t = 0
        self.out = []
        self.feed([("mode", {"stamp_ns": 0, "seq": 0, "auto": True, "stopped": False, "reason": "test"})])
        if squared:         # square up, centred and straight already, so the tests start at a tile centre
            self.run_until("squared up")
            self.out = []

    def run_until(self, text, limit=200, **kw):
        """Frames until a decision whose reason holds `text`; returns every output on the way."""
        out = []
        for _ in range(limit):
            out += self.frame(**kw)
            if any(n == "brain_decision" and text in m["reason"] for n, m in out):
                return out
        raise AssertionError(f"no decision saying {text!r} in {limit} frames: {self.reasons(out)}")

    def reasons(self, out=None):
        return [m["reason"] for n, m in (self.out if out is None else out) if n == "brain_decision"]

    def feed(self, inputs):
        self.state, out = step(self.state, inputs)
        for name, msg in out:
            if name in PUBLISHED:
                schemas.validate(name, msg)
        self.out += out
        return out

    def frame(self, busy=None, **kw):
        self.t += 50 * MS
        inputs = []
        if busy is not None:
            inputs.append(("motor_status", {"stamp_ns": self.t, "seq": 0, "busy_rotating": busy}))
        nulls = kw.pop("null", ())
        r = readings(kw.pop("psi", 0.0), kw.pop("offset", 0.0), **kw)
        for k in nulls:
            r[f"ir_{k}"] = None
        r["stamp_ns"] = self.t
        inputs.append(("sensor_ranges", r))
        return self.feed(inputs)

    def run(self, n, **kw):
        out = []
        for _ in range(n):
            out += self.frame(**kw)
        return out

    def decisions(self, out=None):
        return [m["decision"] for n, m in (self.out if out is None else out) if n == "brain_decision"]

    def walks(self, out):
        return [(m["x"], m["y"], m["rotation"]) for n, m in out if n == "cmd_walk"]


def test_manual_mode_publishes_no_walk():
    s = initial_state()
    s, out = step(s, [("sensor_ranges", dict(readings(0, 0), stamp_ns=1))])
    assert out == []


def test_stands_three_frames_then_acts_on_agreement():
    sc = Script()
    out = sc.run(12, lidar=1.1)            # settle 0.6 s, then observe
    assert sc.decisions(out) == []
    out = sc.run(3, lidar=1.1)
    assert sc.decisions(out) == ["go_forward"]
    assert all(w == (0.0, 0.0, 0.0) for w in sc.walks(out))


def test_disagreeing_frames_do_not_act():
    sc = Script()
    sc.run(12, lidar=1.1)
    for k in range(4):                     # alternate: left open, left wall
        sc.frame(lidar=1.1, null=("fl", "bl") if k % 2 else ())
    assert sc.decisions() == []


def test_turn_is_held_until_the_motor_reports_busy_then_finishes_on_the_wall_angle():
    sc = Script()
    sc.run(12, lidar=0.3, null=("fl", "bl"))
    out = sc.run(3, lidar=0.3, null=("fl", "bl"))
    assert sc.decisions(out) == ["turn_left"]
    out = sc.run(5, busy=False, lidar=0.3, null=("fl", "bl"))
    assert sc.walks(out) == [(0.0, 0.0, 0.5)] * 5          # a quarter turn: 0.5 * pi rad
    out = sc.run(20, busy=True, lidar=0.3, null=("fl", "bl"))
    assert sc.walks(out) == [(0.0, 0.0, 0.0)] * 20         # stop queued behind the rotation
    assert sc.decisions(out) == []                         # busy: not finished, however straight
    out = sc.run(12, busy=False, psi=0.3, lidar=1.1)       # motor idle but 17 deg off
    assert sc.decisions(out) == []
    out = sc.run(3, busy=False, psi=0.3, lidar=1.1)
    assert sc.walks(out)[-1] == (0.0, 0.0, round(-0.3 / math.pi, 2))   # correction, clockwise
    sc.run(3, busy=True, lidar=1.1)
    out = sc.run(14, busy=False, psi=0.02, lidar=1.1)
    assert sc.decisions(out) == ["complete_turn"]
    dec = [m for n, m in out if n == "brain_decision"][0]
    assert "wall angle 1.1 deg within" in dec["reason"]
    assert sc.state.facing == W
    out = sc.run(3, lidar=1.1)
    assert sc.decisions(out) == ["go_forward"]


def test_turn_right_and_no_wall_to_measure():
    sc = Script()
    sc.run(15, lidar=0.3, null=("fr", "br"))
    assert sc.decisions() == ["turn_right"]
    sc.run(2, busy=True, lidar=0.3)
    out = sc.run(14, busy=False, lidar=1.1, null=("fl", "bl", "fr", "br"))
    assert sc.decisions(out) == ["complete_turn"]
    assert "no wall beside" in [m for n, m in out if n == "brain_decision"][0]["reason"]
    assert sc.state.facing == E


def test_walks_one_tile_on_the_lidar_and_regulates():
    sc = Script(vote_window_m=0.0)      # no decisions on the move: it stops at the next centre
    sc.run(15, lidar=1.9)
    assert sc.decisions() == ["go_forward"]
    lidar, walks = 1.9, []
    for _ in range(200):
        lidar -= 0.005
        out = sc.frame(lidar=round(lidar, 3), offset=0.05, psi=0.04)
        walks += sc.walks(out)
        if sc.state.phase != "advance":
            break
    assert sc.state.phase == "settle" and sc.state.tile == (0, 1)
    assert lidar == pytest.approx(1.1 + 0.03, abs=0.006)      # the next tile centre, less the lead
    moving = walks[1:-1]
    assert all(x == 1.0 and y < 0 and rot < 0 for x, y, rot in moving)   # left of centre, nose left
    assert walks[-1] == (0.0, 0.0, 0.0)
    reg = [m for n, m in sc.out if n == "brain_regulation"][-2]
    assert reg["offset_m"] == pytest.approx(0.05, abs=1e-4)
    assert reg["command"]["y"] == round(reg["offset_terms"]["out"], 2)
    assert sc.state.speed_mps == pytest.approx(0.1, rel=0.05)


def test_wall_too_close_stops_the_walk():
    sc = Script()
    sc.run(15, lidar=1.9)
    out = sc.run(3, lidar=0.15)
    assert sc.decisions(out) == ["stop"]
    assert sc.walks(out)[-1] == (0.0, 0.0, 0.0)


def test_dead_end_then_exit():
    sc = Script()
    sc.run(15, lidar=0.3)
    assert sc.decisions() == ["turn_around"]
    assert sc.walks(sc.run(1, busy=False, lidar=0.3)) == [(0.0, 0.0, 1.0)]


def test_parameter_change_live_and_refused_with_reason():
    sc = Script()
    out = sc.feed([("params_brain", {"stamp_ns": 5, "seq": 1, "offset_pid": {"kp": 3.5}})])
    assert out[0][0] == "params_in_force"
    assert out[0][1]["params"]["offset_pid"]["kp"] == 3.5
    assert sc.state.params["offset_pid"]["kp"] == 3.5
    assert sc.state.params["offset_pid"]["ki"] == params.load()["offset_pid"]["ki"]   # the rest kept
    for change, field in [({"offset_pid": {"kp": -1}}, "offset_pid.kp"),
                          ({"heading_pid": {"out_limit": 2}}, "heading_pid.out_limit"),
                          ({"thresholds": {"nonsense_m": 1}}, "thresholds.nonsense_m"),
                          ({"thresholds": {"lidar_stop_m": 0.9}}, "thresholds.lidar_stop_m")]:
        out = sc.feed([("params_brain", {"stamp_ns": 6, "seq": 2, **change})])
        assert out[0][0] == "params_refused" and f"'{field}'" in out[0][1]["reason"], out
    assert sc.state.params["offset_pid"]["kp"] == 3.5


def test_bad_input_is_refused_naming_the_field():
    s = initial_state()
    with pytest.raises(MessageError, match="'lidar'"):
        step(s, [("sensor_ranges", dict(readings(0, 0), lidar="far"))])
    with pytest.raises(ValueError, match="brain input 'cmd_walk'"):
        step(s, [("cmd_walk", {})])
    with pytest.raises(params.ParamError, match="'offset_pid.kd' is missing"):
        p = params.load()
        del p["offset_pid"]["kd"]
        initial_state(p)


def test_same_inputs_same_bytes():
    def run():
        sc = Script()
        sc.run(15, lidar=1.9)
        lidar = 1.9
        for k in range(60):
            lidar -= 0.01
            sc.frame(lidar=round(lidar, 3), offset=0.03 * math.sin(k / 5), psi=0.02)
        return b"\n".join(schemas.canonical_json([n, m]) for n, m in sc.out), sc.state
    a, sa = run()
    b, sb = run()
    assert a == b and sa == sb
    s0 = initial_state()
    assert step(s0, [("mode", {"stamp_ns": 0, "seq": 0, "auto": True, "stopped": False, "reason": ""})]) == \
        step(s0, [("mode", {"stamp_ns": 0, "seq": 0, "auto": True, "stopped": False, "reason": ""})])


def test_switching_to_manual_stops_and_says_why():
    sc = Script()
    sc.run(15, lidar=1.9)
    out = sc.feed([("mode", {"stamp_ns": sc.t, "seq": 1, "auto": False, "stopped": False, "reason": "console"})])
    assert sc.decisions(out) == ["stop"] and sc.state.phase == "idle"
    assert sc.walks(sc.frame(lidar=1.9)) == []


def test_votes_rest_on_fresh_readings_not_repeats_of_one_frame():
    """At a 100 Hz sensor poll, three votes need 0.1 s: the IRs only refresh every 50 ms."""
    sc = Script()
    sc.run(12, lidar=1.1)                       # past the settle time
    def fast(n):
        out = []
        for _ in range(n):
            sc.t += 10 * MS - 50 * MS           # frame() adds 50 ms; net 10 ms per frame
            out += sc.frame(lidar=1.1)
        return out
    assert sc.decisions(fast(10)) == []
    assert sc.decisions(fast(1)) == ["go_forward"]


def test_obstacle_while_walking_stops_and_is_walked_around():
    sc = Script()
    sc.run(15, lidar=1.9, null=("fl", "bl"))
    assert sc.decisions() == ["go_forward"]
    out = sc.run(2, lidar=1.85, null=("fl", "bl"), down=0.03)
    stop = [m for n, m in out if n == "brain_decision"]
    assert [m["decision"] for m in stop] == ["stop"] and stop[0]["reason"].startswith("ground ahead too high")
    out = sc.run(16, lidar=1.85, null=("fl", "bl"), down=0.03)
    dec = [m for n, m in out if n == "brain_decision"]
    assert dec[0]["decision"] == "turn_left" and dec[0]["reason"].startswith("ground ahead too high to step over, taken")


# -- issue 16: Auto from any pose, decisions on the move ------------------------------------------

BLIND = ("fl", "bl", "fr", "br")


def _mode(sc, auto):
    sc.t += 1 * MS
    return sc.feed([("mode", {"stamp_ns": sc.t, "seq": 0, "auto": auto, "stopped": False, "reason": "test"})])


def test_entering_auto_puts_the_servo_speed_of_the_params():
    sc = Script(squared=False)
    speeds = [m for n, m in sc.out if n == "cmd_servo_speed"]
    assert speeds == [{"stamp_ns": 0, "seq": 0, "speed": params.load()["motion"]["servo_speed"], "source": "brain"}]
    schemas.validate("cmd_servo_speed", speeds[0])


def test_squares_up_to_the_walls_beside_first():
    sc = Script(squared=False)
    out = sc.run(14, psi=0.3)                           # settle 0.6 s, then measure
    decisions = [m for n, m in out if n == "brain_decision"]
    assert [d["decision"] for d in decisions] == ["turn_right"]
    assert decisions[0]["reason"] == "square up: 17.2 deg off the walls beside, rotating -0.10 pi rad"
    assert decisions[0]["tile"] is None and decisions[0]["facing"] is None   # not placed in a map yet
    assert sc.walks(out)[-1] == (0.0, 0.0, -0.1)        # a strict rotation against the measured angle


def test_no_wall_pair_beside_turns_to_look_then_goes_on_as_it_stands():
    sc = Script(squared=False)
    out = sc.run(14, null=BLIND, lidar=1.1)              # a wall ahead only
    assert sc.reasons(out) == ["square up: no wall pair beside gives an angle (left open, right open); rotating "
                               "+0.10 pi rad to look"]
    assert sc.walks(out)[-1] == (0.0, 0.0, 0.1)
    out = sc.run_until("after 5 looks", limit=800, null=BLIND, lidar=1.1)
    assert sc.reasons(out)[-1] == ("square up: no wall pair beside gives an angle (left open, right open) after 5 "
                                   "looks; taking the heading as it stands (the regulator squares up on the way)")


def test_nothing_in_range_says_why_and_does_not_move():
    sc = Script(squared=False)
    out = sc.run(60, null=BLIND, lidar=None)
    assert sc.reasons(out) == ["cannot square up: nothing in sensor range (no wall within the side IRs' or the "
                               "LIDAR's range); not moving"]           # said once, not every frame
    assert set(sc.walks(out)) == {(0.0, 0.0, 0.0)}
    assert sc.state.phase == "align"


def test_a_wall_too_close_to_turn_says_why_and_does_not_move():
    sc = Script(squared=False)
    out = sc.run(40, psi=0.3, left_wall=0.12)
    assert len(sc.reasons(out)) == 1 and sc.reasons(out)[0].startswith("cannot square up: wall 0.12 m left")
    assert "too close to turn" in sc.reasons(out)[0] and sc.decisions(out) == ["stop"]
    assert set(sc.walks(out)) == {(0.0, 0.0, 0.0)}


def test_centres_sideways_on_the_irs_and_fore_aft_on_the_lidar():
    sc = Script(squared=False)
    sc.run(13, offset=0.1, lidar=1.0)    # 0.1 m left of the centre line, 0.1 m short of the centre
    x, y, rot = sc.walks(sc.run(1, offset=0.1, lidar=1.0))[-1]
    assert x < 0 and y < 0 and rot == 0.0  # backwards (the wall ahead is 0.1 m further than at a centre) and right
    out = sc.run_until("squared up")      # centred now: it looks at the walls and starts its map
    assert sc.reasons(out)[-1] == "squared up and centred (left wall, ahead open, right wall): a new map, this tile (0, 0) facing n"


def test_keeps_its_map_when_the_walls_match_where_it_last_was():
    sc = Script()
    sc.run(15, lidar=1.9)
    assert sc.decisions() == ["go_forward"]
    _mode(sc, False)
    assert sc.decisions() == ["go_forward", "stop"]
    _mode(sc, True)
    out = sc.run_until("squared up", lidar=1.9)
    assert sc.reasons(out)[-1] == ("squared up and centred (left wall, ahead open, right wall): the walls match the "
                                   "map at tile (0, 0) facing n; keeping the map")
    assert sc.state.tile_map.visited == {(0, 0): 1} and sc.state.facing == 0


def test_starts_a_new_map_and_says_so_when_the_walls_do_not_match():
    sc = Script()
    sc.run(15, lidar=1.9)
    _mode(sc, False)
    _mode(sc, True)
    out = sc.run_until("squared up", lidar=1.9, null=("fl", "bl"))     # open on the left: not that tile
    assert sc.reasons(out)[-1] == ("squared up and centred (left open, ahead open, right wall): they match the map at "
                                   "tile (0, 0) in none of the 4 facings; a new map, this tile (0, 0) facing n")
    assert sc.state.tile_map.visited == {}


def _walk_on(sc, lidar, until, **kw):
    walks, votes_before = [], []
    while lidar > until:
        lidar -= 0.005
        votes_before.append(len(sc.state.votes))
        out = sc.frame(lidar=round(lidar, 3), **kw)
        walks += sc.walks(out)
    return walks, votes_before


def test_walks_on_through_a_straight_tile_centre_without_a_stop():
    sc = Script()
    sc.run(15, lidar=1.9)
    sc.run(1, lidar=1.9)                                  # the first walk frame
    walks, _ = _walk_on(sc, 1.9, 0.95)                   # past the next centre (lidar 1.1 there)
    decisions = [m for n, m in sc.out if n == "brain_decision"]
    assert [d["decision"] for d in decisions] == ["go_forward", "go_forward"]
    assert decisions[1]["reason"] == "ahead is open to an unvisited tile (on the move)"
    assert decisions[1]["tile"] == [0, 1]
    assert all(x == 1.0 for x, _, _ in walks)             # never a stop
    assert sc.state.phase == "advance" and sc.state.tile == (0, 1)
    assert sc.state.advance.goal_m == pytest.approx(0.94, abs=0.01)   # on to the centre after, on the LIDAR


def test_three_agreeing_votes_before_a_decision_on_the_move():
    sc = Script()
    sc.run(16, lidar=1.9)
    lidar, trail = 1.9, []
    while not any(d.endswith("(on the move)") for d in sc.reasons()):
        lidar -= 0.005
        a = sc.state.advance
        trail.append((len(sc.state.votes), a.goal_m - a.travelled_m))
        sc.frame(lidar=round(lidar, 3))
    # votes 0 outside the window; then one, two (0.05 s apart, each frame fresh), and on the third the decision
    assert [v for v, _ in trail[-3:]] == [0, 1, 2] and all(v == 0 for v, _ in trail[:-3])
    window = sc.state.params["motion"]["vote_window_m"]
    assert trail[-3][1] > window - 0.01 and trail[-2][1] <= window


def test_disagreeing_looks_on_the_move_stop_it_at_the_centre_to_look_again():
    sc = Script()
    sc.run(16, lidar=1.9)
    lidar, flip = 1.9, False
    for _ in range(200):
        lidar -= 0.005
        flip = not flip                                   # the left pair flickers: open, wall, open...
        sc.frame(lidar=round(lidar, 3), null=("fl", "bl") if flip else ())
        if sc.state.phase != "advance":
            break
    assert sc.decisions() == ["go_forward"]               # nothing decided on the move
    assert sc.state.phase == "settle" and sc.state.tile == (0, 1)


def test_a_turn_seen_on_the_move_is_made_at_the_centre():
    sc = Script()
    sc.run(16, lidar=1.9)
    lidar = 1.9
    for _ in range(200):
        lidar -= 0.005
        near = lidar < 1.35                               # the next tile: open on the left, wall ahead
        out = sc.frame(lidar=round(lidar - 0.8 if near else lidar, 3), null=("fl", "bl") if near else ())
        if sc.state.phase != "advance":
            break
    decisions = [m for n, m in sc.out if n == "brain_decision"]
    assert [d["decision"] for d in decisions] == ["go_forward", "turn_left"]
    assert decisions[1]["reason"].endswith("(seen on the move; made at the centre)") and decisions[1]["tile"] == [0, 1]
    assert sc.state.phase == "turn" and sc.state.tile == (0, 1)
    assert sc.walks(sc.run(1, lidar=0.3, null=("fl", "bl"))) == [(0.0, 0.0, 0.5)]   # turning, with no second look
