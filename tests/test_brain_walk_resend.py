"""The brain sends a walk command when it changes and a repeated one again every
motion.walk_resend_s: the edge's deadman stays fed, and the edge is not woken for a command it
already carries out."""

import json
from pathlib import Path

import pytest

from hexwire import schemas
from hexwire.brain import initial_state, params, step
from hexwire.brain.replay import is_brain_output
from hexwire.record import recording
from test_brain_core import MS, Script

NS = 1_000_000_000
RECORDINGS = Path(__file__).resolve().parent.parent / "recordings"


def walks(out):
    return [m for n, m in out if n == "cmd_walk"]


def expected_walks(regulation, resend_ns):
    """(stamp, x, y, rotation) of the walks the rule sends, from every frame's command."""
    expected, last, last_ns = [], None, None
    for reg in regulation:
        cmd = (reg["command"]["x"], reg["command"]["y"], reg["command"]["rotation"])
        if cmd != last or not 0 <= reg["stamp_ns"] - last_ns < resend_ns:
            expected.append((reg["stamp_ns"], *cmd))
            last, last_ns = cmd, reg["stamp_ns"]
    return expected


def sent_walks(out):
    return [(m["stamp_ns"], m["x"], m["y"], m["rotation"]) for m in walks(out)]


def test_a_repeated_walk_goes_out_again_only_every_resend_interval():
    s = Script(squared=False, walk_resend_s=0.2)   # frames every 50 ms: squaring up, observing, walking ahead
    s.run(40)
    out = s.out
    regulation = [m for n, m in out if n == "brain_regulation"]
    assert len(regulation) == s.t // (50 * MS)      # the regulation still tells every frame's command
    sent = sent_walks(out)
    assert sent == expected_walks(regulation, 200 * MS)
    repeats = [b[0] - a[0] for a, b in zip(sent, sent[1:]) if a[1:] == b[1:]]
    assert repeats and all(g == 200 * MS for g in repeats), repeats
    assert {w[1:] for w in sent} >= {(0.0, 0.0, 0.0), (1.0, 0.0, 0.0)}   # it stood and it walked
    assert len(sent) <= 0.4 * len(regulation)


def test_resend_zero_sends_every_frame():
    s = Script(walk_resend_s=0.0)
    assert len(walks(s.run(20))) == 20


def test_a_changed_walk_goes_out_at_once():
    s = Script(squared=False, walk_resend_s=0.25)
    s.run(40)                                     # squaring up, observing (zero walks), walking ahead
    out = s.out
    frames = [m for n, m in out if n == "brain_regulation"]
    sent = {m["stamp_ns"]: m for m in walks(out)}
    last = None
    for reg in frames:
        cmd = (reg["command"]["x"], reg["command"]["y"], reg["command"]["rotation"])
        if cmd != last:
            assert reg["stamp_ns"] in sent, f"the changed walk {cmd} at {reg['stamp_ns']} was not sent"
        last = cmd
    assert last != (0.0, 0.0, 0.0)


def test_the_walk_numbers_stay_contiguous():
    s = Script(squared=False, walk_resend_s=0.2)
    s.run(40)
    sent = walks(s.out)
    assert [m["seq"] for m in sent] == list(range(sent[0]["seq"], sent[0]["seq"] + len(sent)))


def test_entering_auto_sends_the_first_walk_whatever_was_sent_before():
    s = Script(walk_resend_s=0.25)
    s.run(1)
    s.feed([("mode", {"stamp_ns": s.t, "seq": 1, "auto": False, "stopped": False, "reason": "test"})])
    s.feed([("mode", {"stamp_ns": s.t, "seq": 2, "auto": True, "stopped": False, "reason": "test"})])
    assert len(walks(s.frame())) == 1      # the same zero walk, 50 ms after the last one


def test_a_clock_that_goes_back_sends_again():
    s = Script(walk_resend_s=0.25)
    s.run(1)
    s.t = 0                                # e.g. the edge restarted on another clock
    assert len(walks(s.frame())) == 1


def test_the_resend_interval_keeps_the_edges_deadman_fed():
    """A repeated walk leaves at most walk_resend_s after the last, at the next sensor frame (one
    period of the edge's sensor poll later at worst); with the way to the edge it stays well
    under the deadman."""
    robot = schemas.robot()
    limit = schemas.load("zenoh/params_brain.schema.json")["properties"]["motion"]["properties"]["walk_resend_s"]["maximum"]
    edge = robot["edge"]
    frame_s = 1 / edge["poll_schedules"][edge["poll_schedule"]]["sensor_hz"]
    assert limit + frame_s <= 0.6 * edge["deadman_ms"] / 1000
    assert params.load()["motion"]["walk_resend_s"] <= limit


def test_a_resend_interval_out_of_range_is_refused():
    p = params.load()
    p["motion"]["walk_resend_s"] = 0.5
    with pytest.raises(params.ParamError, match="walk_resend_s"):
        params.validate(p)
    state = initial_state(params.load())
    _, out = step(state, [("params_brain", {"stamp_ns": 0, "seq": 0, "motion": {"walk_resend_s": -1}})])
    assert out[0][0] == "params_refused" and "walk_resend_s" in out[0][1]["reason"]


@pytest.mark.parametrize("name", ["corridor", "l-turn", "training"])
def test_in_the_goldens_each_walk_sent_follows_the_rule(name):
    """Over a whole golden run: the walks sent are exactly the frames' commands that changed or
    had waited walk_resend_s, and far fewer than the frames."""
    rec = recording.load(str(RECORDINGS / f"{name}.mcap"))
    resend_ns = round(json.loads(rec.metadata["hexwire"]["brain_params"])["motion"]["walk_resend_s"] * NS)
    regulation = [r.message for r in rec.records if r.name == "brain_regulation"]
    sent = [r.message for r in rec.records if r.name == "cmd_walk" and is_brain_output(r)]
    assert [(m["stamp_ns"], m["x"], m["y"], m["rotation"]) for m in sent] == expected_walks(regulation, resend_ns)
    assert len(sent) < 0.5 * len(regulation)
