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
    assert [m["decision"] for m in stop] == ["stop"] and stop[0]["reason"].startswith("obstacle under the nose")
    out = sc.run(16, lidar=1.85, null=("fl", "bl"), down=0.03)
    dec = [m for n, m in out if n == "brain_decision"]
    assert dec[0]["decision"] == "turn_left" and dec[0]["reason"].startswith("obstacle under the nose, taken as a wall")
