"""Obstacle mode in the pure core: a bar seen ahead stops the walk, the robot squares up with the
obstacle gait asked for, walks on slowly once the edge reports the gait in force, and releases it
when its back feet are past the bar; forbidden (--no-obstacle-gait), a bar changes nothing."""

import pytest

from hexwire.brain import obstacle, params
from hexwire.brain.perception import Geometry
from hexwire.ground import OBSTACLE_RAISE_M, ground_ahead
from test_brain_core import MS, Script
from test_brain_perception import down_for

GEO = Geometry.from_schemas()
FLOOR = down_for(0.0)


def _mode(sc, gait_on):
    sc.t += 1 * MS
    return sc.feed([("mode", {"stamp_ns": sc.t, "seq": 0, "auto": True, "stopped": False, "reason": "test",
                              "obstacle_gait": gait_on})])


def _gaits(out):
    return [m["engaged"] for n, m in out if n == "cmd_obstacle_gait"]


def _walking(sc):
    sc.run(15, lidar=2.7, null=("fl", "bl"), down=FLOOR)
    assert sc.decisions() == ["go_forward"]


def test_a_bar_is_crossed_in_the_obstacle_gait_and_the_gait_released_after_it():
    sc = Script()
    _walking(sc)
    lidar = 2.6
    out = sc.frame(lidar=lidar, null=("fl", "bl"), down=down_for(0.04))
    assert sc.decisions(out) == ["engage_obstacle_gait"] and _gaits(out) == [True]
    assert "0.04 m high" in sc.reasons(out)[0]
    # squaring up, the gait asked for but not yet in force: no step forward, the ask repeated each second
    out = sc.run(25, lidar=lidar, null=("fl", "bl"), down=down_for(0.04))
    assert {w[0] for w in sc.walks(out)} == {0.0} and _gaits(out) == [True]
    _mode(sc, True)  # the body raised from the next step
    out = sc.run(3, lidar=lidar, null=("fl", "bl"), down=down_for(0.04, OBSTACLE_RAISE_M))
    assert {w[0] for w in sc.walks(out)} == {0.5} and _gaits(out) == []   # slower than forward_x 1.0
    # the robot walks on 0.02 m a frame; the bar passes under it and the floor shows again
    # the crossing is armed from the last sight of the bar: from the raised body, its spot further on
    raised = ground_ahead(down_for(0.04, OBSTACLE_RAISE_M), raised_m=OBSTACLE_RAISE_M)
    need = obstacle.needed_m(raised, GEO, params.load()["motion"]["obstacle_margin_m"])
    walked, released = 0.0, None
    while walked < need + 0.2 and released is None:
        lidar = round(lidar - 0.02, 3)
        walked += 0.02
        out = sc.frame(lidar=lidar, null=("fl", "bl"), down=down_for(0.0, OBSTACLE_RAISE_M))
        if "release_obstacle_gait" in sc.decisions(out):
            released = walked
            assert _gaits(out) == [False]
    assert released == pytest.approx(need, abs=0.03)
    _mode(sc, False)
    assert sc.state.crossing is None and _gaits(sc.run(25, lidar=lidar - 0.1, null=("fl", "bl"), down=FLOOR)) == []


def test_a_bar_seen_stops_the_walk_dead_before_the_robot_squares_up():
    """The regulator's y and rotation in a walk with x 0 would let the motor unit's step under way
    go on into the bar's face (only a zero walk cuts it): the walk is an exact zero for settle_s,
    then the regulator squares up with x 0."""
    sc = Script()
    sc.run(15, lidar=2.7, psi=0.05, offset=0.03, down=FLOOR)
    assert sc.decisions() == ["go_forward"]
    walking = sc.walks(sc.run(2, lidar=2.68, psi=0.05, offset=0.03, down=FLOOR))
    assert all(w[0] == 1.0 and w[1] != 0.0 and w[2] != 0.0 for w in walking)
    settle = sc.state.params["motion"]["settle_s"]
    out = sc.frame(lidar=2.66, psi=0.05, offset=0.03, down=down_for(0.04))
    assert sc.decisions(out) == ["engage_obstacle_gait"] and sc.walks(out) == [(0.0, 0.0, 0.0)]
    frames = round(settle / 0.05)
    stopped = sc.walks(sc.run(frames - 1, lidar=2.66, psi=0.05, offset=0.03, down=down_for(0.04)))
    assert set(stopped) == {(0.0, 0.0, 0.0)}
    squaring = sc.walks(sc.run(3, lidar=2.66, psi=0.05, offset=0.03, down=down_for(0.04)))
    assert {w[0] for w in squaring} == {0.0} and all(w[1] != 0.0 and w[2] != 0.0 for w in squaring)


def _bar(h):
    return ground_ahead(down_for(h))


def test_forbidden_the_obstacle_gait_is_never_asked_for():
    p = params.forbid_obstacle_gait(params.load())
    p["motion"].update(settle_s=0.6, vote_interval_s=0.05, max_turn_corrections=2)
    p["thresholds"].update(turn_tolerance_rad=0.12)
    sc = Script(p)
    _walking(sc)
    out = sc.run(20, lidar=2.6, null=("fl", "bl"), down=down_for(0.05))
    assert _gaits(out) == [] and "engage_obstacle_gait" not in sc.decisions(out)
    assert {w[0] for w in sc.walks(out)} == {1.0}


def test_handed_over_with_the_gait_on_it_is_kept_for_the_span_of_the_feet():
    sc = Script(squared=False)
    sc.feed([("mode", {"stamp_ns": sc.t, "seq": 1, "auto": False, "stopped": False, "reason": "test",
                       "obstacle_gait": True})])
    sc.t += MS
    out = sc.feed([("mode", {"stamp_ns": sc.t, "seq": 2, "auto": True, "stopped": False, "reason": "test",
                             "obstacle_gait": True})])
    assert "engage_obstacle_gait" in sc.decisions(out)
    assert sc.state.crossing.to_go_m == pytest.approx(obstacle.span_m(GEO, params.load()["motion"]["obstacle_margin_m"]))


def test_a_turn_over_a_bar_rearms_the_whole_span():
    c = obstacle.Crossing("cross", 0.1, 0)
    assert obstacle.turned(c, GEO, 0.05).to_go_m == pytest.approx(obstacle.span_m(GEO, 0.05))
    assert obstacle.span_m(GEO, 0.05) > obstacle.needed_m(_bar(0.05), GEO, 0.05) - _bar(0.05).ahead_m


def test_the_ask_is_repeated_only_while_the_gait_in_force_differs():
    assert obstacle.resend_due(True, False, (None, None), 0)
    assert not obstacle.resend_due(True, False, (True, 0), int(0.5e9))
    assert obstacle.resend_due(True, False, (True, 0), int(1.0e9))
    assert not obstacle.resend_due(True, True, (True, 0), int(5e9))
    assert obstacle.resend_due(False, True, (True, 0), 1)
