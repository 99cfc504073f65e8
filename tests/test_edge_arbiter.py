"""The edge's arbitration (edge/arbiter.py) as one state machine: mode, Stop latch, deadman,
freshness of walks and the servo speed, driven with commands and a clock, no bus."""

import pytest

from hexwire import schemas
from hexwire.edge.arbiter import MODE, Arbiter, Log
from hexwire.edge.config import EdgeConfig
from hexwire.edge.transactions import Job

MS = 1_000_000
DEFAULT_SPEED = schemas.robot()["motor"]["servo_speed"]["default"]


def cmd(name, now, role=None, **body):
    return name, {"stamp_ns": now, "seq": 0, **body}, role


class Robot:
    """An arbiter and a motor unit that ACKs every command it is given."""

    def __init__(self, **cfg):
        self.cfg = EdgeConfig.defaults(**cfg)
        self.arb = Arbiter(self.cfg)
        self.now = 0
        self.sent: list[Job] = []
        self.outs: list = []

    def at(self, t_ms):
        self.now = int(t_ms * MS)
        self.outs += self.arb.tick(self.now)
        self.flush()
        return self

    def put(self, name, role=None, stamp_ms=None, **body):
        stamp = self.now if stamp_ms is None else int(stamp_ms * MS)
        self.outs += self.arb.on_message(name, {"stamp_ns": stamp, "seq": 0, **body}, self.now, role)
        self.flush()
        return self

    def walk(self, x=0.0, y=0.0, rotation=0.0, source="console", **kw):
        return self.put("cmd_walk", x=x, y=y, rotation=rotation, source=source, **kw)

    def flush(self):
        while (job := self.arb.next_command(self.now)) is not None and job.kind != "keepalive":
            self.sent.append(job)
            self.outs += self.arb.on_sent(job, self.now)

    def walks(self):
        from hexwire.frame import decode
        from hexwire.frame.fields import values
        return [(v["x"], v["y"], v["rotation"], v["auto"]) for j in self.sent if j.kind in ("walk", "stop")
                for v in [values(decode(j.frame))]]

    def logs(self):
        return [o.text for o in self.outs if isinstance(o, Log)]

    def gait(self, engaged, source="console", **kw):
        return self.put("cmd_obstacle_gait", engaged=engaged, source=source, **kw)

    def gait_frames(self):
        return [j.frame for j in self.sent if j.kind == "obstacle_gait"]


def test_a_fresh_walk_goes_out_as_it_is():
    r = Robot().at(100).walk(0.5, stamp_ms=90)
    assert r.arb.walk == (0.5, 0.0, 0.0) and r.arb.moving
    assert r.arb.errors == {}


def test_a_walk_older_than_the_bound_is_refused_counted_and_refreshes_no_deadman():
    r = Robot().at(1000).walk(0.5)
    r.at(1400).walk(0.5, stamp_ms=1400 - 501)     # computed from a frame 501 ms old
    assert r.arb.errors["cmd_walk.refused.stale"] == 1 and r.arb.dropped == 1
    assert r.arb.walk == (0.5, 0.0, 0.0) and r.arb.last_walk_ns == 1000 * MS
    r.at(1500)                                     # the deadman counts from the fresh walk
    assert r.arb.halted and r.arb.walk == (0.0, 0.0, 0.0) and r.arb.errors["deadman_stop"] == 1
    assert any("501 ms old, older than the 500 ms a walk may be" in t for t in r.logs())


def test_a_walk_stamped_ahead_of_the_edges_clock_is_refused():
    r = Robot().at(1000).walk(0.5, stamp_ms=1000 + 81)
    assert r.arb.errors["cmd_walk.refused.future"] == 1 and not r.arb.moving
    r.walk(0.5, stamp_ms=1000 + 79)                # within two sensor periods: a clock estimate's slack
    assert r.arb.moving


@pytest.mark.parametrize("age_ms,scale", [(80, 1.0), (160, 0.5), (320, 0.25), (400, 0.2)])
def test_an_aged_walk_is_slowed_by_two_sensor_periods_over_its_age(age_ms, scale):
    r = Robot().at(1000).walk(0.8, -0.4, 0.2, stamp_ms=1000 - age_ms)
    assert r.arb.full_authority_ns == 80 * MS   # sensor_hz 25
    assert r.arb.walk == tuple(round(v * scale, 2) + 0.0 for v in (0.8, -0.4, 0.2))
    assert r.arb.take_ages() == {"n": 1, "median": float(age_ms), "max": float(age_ms),
                                 "slowed": 0 if scale == 1.0 else 1}
    assert r.arb.take_ages() is None


def test_a_strict_rotation_is_an_angle_and_is_never_slowed():
    r = Robot().at(0)
    r.put("mode_set", auto=True, source="console")
    r.at(1000).walk(rotation=0.5, source="brain", stamp_ms=1000 - 300)
    assert r.arb.walk == (0.0, 0.0, 0.5)


def test_after_a_stall_a_burst_of_old_walks_moves_nothing_and_a_fresh_one_walks_again():
    r = Robot().at(0)
    for t in range(0, 1000, 40):
        r.at(t).walk(0.6, stamp_ms=t - 10)
    r.at(1500)                                     # the link stalled at 1000: the deadman stopped it
    assert r.arb.halted and not r.arb.moving
    stopped_at = len(r.sent)
    r.at(4000)                                     # the link is back: everything queued arrives at once
    for t in range(500, 1000, 10):
        r.walk(0.6, stamp_ms=t)                    # computed before the stall, held up in it
    assert r.arb.errors["cmd_walk.refused.stale"] == 50
    assert r.arb.halted and not r.arb.moving and all(j.kind != "walk" or j.frame == r.sent[stopped_at - 1].frame
                                                     for j in r.sent[stopped_at:])
    r.walk(0.6, stamp_ms=4000 - 30)                # the first walk on a new frame
    assert not r.arb.halted and r.arb.walk == (0.6, 0.0, 0.0)
    assert r.outs[-1] is MODE and r.arb.reason == "walking again on commands from the console"


@pytest.mark.parametrize("auto", [False, True])
def test_the_deadman_stops_in_either_mode(auto):
    src = "brain" if auto else "console"
    r = Robot().at(0)
    if auto:
        r.put("mode_set", auto=True, source="console")
    r.at(100).walk(0.7, source=src)
    r.at(599)
    assert r.arb.moving
    r.at(600)
    assert not r.arb.moving and r.arb.halted and r.arb.errors["deadman_stop"] == 1
    assert f"no fresh walk command from the {src} for 500 ms" in r.arb.reason


def test_a_lost_commander_stops_the_robot():
    r = Robot().at(0)
    r.arb.on_liveliness("hex/hex1/alive/console/c1", True, 0)
    r.at(10).walk(0.5)
    outs = r.arb.on_liveliness("hex/hex1/alive/console/c1", False, 20 * MS)
    assert MODE in outs and r.arb.halted and r.arb.errors["liveliness_stop"] == 1


def test_the_brains_release_is_refused_and_the_stop_holds():
    r = Robot().at(0).put("cmd_stop", engaged=True, source="console")
    r.at(100).put("cmd_stop", engaged=False, source="brain")
    assert r.arb.stopped and r.arb.errors["cmd_stop.refused.release_not_operator"] == 1
    r.walk(0.5)
    assert not r.arb.moving and r.arb.errors["cmd_walk.stopped"] == 1


def test_the_brain_may_engage_the_stop_but_only_the_operator_releases_it_under_roles():
    r = Robot(source_roles=True).at(0).put("cmd_stop", role="brain", engaged=True, source="brain")
    assert r.arb.stopped and "Stop engaged by the brain" in r.arb.reason
    r.put("cmd_stop", role="brain", engaged=False, source="brain")
    assert r.arb.stopped and r.arb.errors["cmd_stop.refused.release_not_operator"] == 1
    r.put("cmd_stop", role="observer", engaged=False, source="console")
    assert r.arb.stopped and r.arb.errors["cmd_stop.refused.role"] == 1
    r.put("cmd_stop", role="operator", engaged=False, source="cli")
    assert not r.arb.stopped and "Stop released by the cli" in r.arb.reason


def test_the_start_button_releases_the_stop_then_toggles_the_mode():
    r = Robot().at(0).put("cmd_stop", engaged=True, source="brain")
    r.outs += r.arb.on_button(r.now)
    assert not r.arb.stopped and not r.arb.auto and "released by the button" in r.arb.reason
    r.outs += r.arb.on_button(r.now)
    assert r.arb.auto


def test_the_servo_speed_in_force_belongs_to_the_commander_of_the_mode():
    r = Robot().at(0)
    assert r.arb.mode_body()["servo_speed"] == DEFAULT_SPEED
    r.put("cmd_servo_speed", speed=300, source="console")
    assert r.arb.mode_body()["servo_speed"] == 300
    r.put("mode_set", auto=True, source="console").put("cmd_servo_speed", speed=511, source="brain")
    r.put("cmd_servo_speed", speed=100, source="console")        # the console's Set in auto: dropped
    assert r.arb.mode_body()["servo_speed"] == 511 and r.arb.errors["cmd_servo_speed.wrong_mode"] == 1
    r.put("mode_set", auto=False, source="console")               # leaving auto: the operator's again
    assert r.arb.mode_body()["servo_speed"] == 300
    assert [j.kind for j in r.sent].count("servo_speed") == 3
    schemas.validate("mode", {"stamp_ns": 0, "seq": 0, **r.arb.mode_body()})


# ---- the obstacle gait: cmd_walk's rules, the frame once per change, the gait in force on `mode` ----
GAIT_OFF, GAIT_ON = bytes.fromhex("18 00"), bytes.fromhex("1B 01")  # schemas/vectors/frames.txt obstacle_gait_*


def test_the_edge_starts_by_sending_the_obstacle_gait_off_and_reports_it_once_acked():
    r = Robot()
    assert "obstacle_gait" not in r.arb.mode_body()   # not known before the motor unit ACKs one
    assert r.arb.command_waiting() and r.arb.next_command(0) == Job("obstacle_gait", GAIT_OFF)
    r.at(0)
    assert r.gait_frames() == [GAIT_OFF] and r.arb.mode_body()["obstacle_gait"] is False and MODE in r.outs
    schemas.validate("mode", {"stamp_ns": 0, "seq": 0, **r.arb.mode_body()})


def test_in_auto_the_brains_obstacle_gait_is_taken_and_the_consoles_refused():
    r = Robot().at(0).put("mode_set", auto=True, source="console")
    r.at(100).gait(True, source="brain", stamp_ms=90)
    assert r.gait_frames() == [GAIT_OFF, GAIT_ON] and r.arb.mode_body()["obstacle_gait"] is True
    assert "obstacle gait on asked by the brain" in r.logs()
    r.gait(False, source="console")
    assert r.gait_frames() == [GAIT_OFF, GAIT_ON] and r.arb.mode_body()["obstacle_gait"] is True
    assert r.arb.errors["cmd_obstacle_gait.wrong_mode"] == 1 and r.arb.dropped == 1
    assert any("in auto mode only the brain commands" in t for t in r.logs())


def test_in_manual_the_consoles_obstacle_gait_is_taken_and_the_brains_refused():
    r = Robot().at(0).gait(True, source="brain")
    assert r.gait_frames() == [GAIT_OFF] and r.arb.errors["cmd_obstacle_gait.wrong_mode"] == 1
    r.gait(True)
    assert r.gait_frames() == [GAIT_OFF, GAIT_ON]


def test_the_obstacle_gait_frame_goes_out_once_per_change_and_stays_owed_until_acked():
    r = Robot().at(0)
    for t in range(10, 60, 10):
        r.at(t).gait(True)                                   # the same ask, five times
    r.at(70).gait(False)
    assert r.gait_frames() == [GAIT_OFF, GAIT_ON, GAIT_OFF]
    arb = r.arb

    def ask(engaged):  # no flush: the motor unit gets nothing in between
        msg = {"stamp_ns": r.now, "seq": 9, "engaged": engaged, "source": "console"}
        arb.on_message("cmd_obstacle_gait", msg, r.now)
    ask(True)
    ask(False)                                               # on and off again before anything went out: nothing owed
    assert not arb.command_waiting()
    ask(True)                                                # a motor unit that does not ACK: the frame stays owed
    for _ in range(3):
        assert arb.command_waiting() and arb.next_command(r.now) == Job("obstacle_gait", GAIT_ON)
    assert arb.mode_body()["obstacle_gait"] is False        # what the unit last ACKed, not what was asked
    assert arb.on_sent(Job("obstacle_gait", GAIT_ON), r.now) == [MODE, Log("info", "obstacle gait on in force")]
    assert not arb.command_waiting() and arb.mode_body()["obstacle_gait"] is True


def test_a_stale_or_future_obstacle_gait_is_refused_like_a_walk():
    r = Robot().at(1000).gait(True, stamp_ms=1000 - 501)
    r.gait(True, stamp_ms=1000 + 81)
    errors = r.arb.errors
    assert errors["cmd_obstacle_gait.refused.stale"] == 1 and errors["cmd_obstacle_gait.refused.future"] == 1
    assert r.gait_frames() == [GAIT_OFF] and not r.arb.gait
    assert any("obstacle gait command from the console 501 ms old, older than the 500 ms" in t for t in r.logs())
    r.gait(True, stamp_ms=1000 - 499)
    assert r.gait_frames() == [GAIT_OFF, GAIT_ON]


def test_while_the_stop_is_engaged_the_obstacle_gait_is_refused_and_the_stop_leaves_it_as_it_was():
    r = Robot().at(0).gait(True)
    r.at(10).put("cmd_stop", engaged=True, source="console")
    assert r.arb.mode_body()["obstacle_gait"] is True       # the Stop holds back motion, not the gait
    r.at(20).gait(False)
    assert r.arb.errors["cmd_obstacle_gait.stopped"] == 1 and r.gait_frames() == [GAIT_OFF, GAIT_ON]
    r.at(30).put("cmd_stop", engaged=False, source="console").gait(False)
    assert r.gait_frames() == [GAIT_OFF, GAIT_ON, GAIT_OFF]


def test_a_mode_change_leaves_the_obstacle_gait_to_the_new_commander_and_it_moves_nothing():
    r = Robot().at(0).put("mode_set", auto=True, source="console").gait(True, source="brain")
    r.at(10).put("mode_set", auto=False, source="console")
    assert r.arb.mode_body()["obstacle_gait"] is True and r.gait_frames() == [GAIT_OFF, GAIT_ON]
    assert r.arb.last_walk_ns is None and not r.arb.moving  # no deadman refreshed, no motion
    r.at(20).gait(False)
    assert r.gait_frames() == [GAIT_OFF, GAIT_ON, GAIT_OFF]


def test_a_motor_unit_seen_to_reset_gets_the_obstacle_gait_again():
    r = Robot().at(0).gait(True)
    r.arb.on_motor_reset()                                   # it switched to v2 form again: its gait is off
    assert "obstacle_gait" not in r.arb.mode_body()
    r.at(10)
    assert r.gait_frames() == [GAIT_OFF, GAIT_ON, GAIT_ON] and r.arb.mode_body()["obstacle_gait"] is True


def test_under_roles_an_observer_or_a_lying_source_moves_no_obstacle_gait():
    r = Robot(source_roles=True).at(0)
    r.gait(True, role="observer")
    r.gait(True, role="brain")                               # the brain claiming the console's source
    errors = r.arb.errors
    assert errors["cmd_obstacle_gait.refused.role"] == 1 and errors["cmd_obstacle_gait.refused.source_role"] == 1
    r.gait(True, role="operator")
    assert r.gait_frames() == [GAIT_OFF, GAIT_ON]
