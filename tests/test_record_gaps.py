"""Gap marks (record/gaps.py): the pure core on times in, the mark's schema, the readers that meet it
(recording.load, replay, view), and `hexwire record` through a router that is restarted, whose file
then has a "link lost" mark covering the outage and a "silence" mark where the robot went quiet."""

import json
import signal
import subprocess
import sys
import time

import pytest

from hexwire import schemas
from hexwire.brain import replay
from hexwire.keys.store import Deployment
from hexwire.ops.view.entities import items
from hexwire.record.gaps import LINK_LOST, SILENCE, Gap, Gaps, mark
from hexwire.record.mcap_log import McapLog
from hexwire.record.recording import load

from secure_helpers import HEXWIRE, Lines
from zenoh_helpers import free_port

S = 10**9


def test_silence_longer_than_the_bound_is_a_gap_from_the_last_message_to_the_next():
    g = Gaps(2 * S)
    assert g.message(100 * S) == []              # the first message of all ends no gap
    assert g.message(101 * S) == []
    assert g.message(103 * S) == []              # exactly the bound: not past it
    assert g.message(105 * S + 1) == [Gap(103 * S, 105 * S + 1, SILENCE)]
    assert g.tick(200 * S) == []                 # a silence is marked when it ends, by the next message
    assert Gaps(None).message(1) == [] and Gaps(None).message(10**6 * S) == []
    off = Gaps(0)
    off.message(1)
    assert off.message(100 * S) == []            # --gap-s 0: no silence marks


def test_a_lost_link_is_a_gap_from_the_last_message_to_the_first_after_its_return():
    g = Gaps(2 * S)
    g.message(10 * S)
    g.link_lost(11 * S)
    g.link_lost(12 * S)                           # said twice: still one gap
    g.link_back(20 * S)
    assert g.tick(21 * S) == []
    assert g.message(20 * S + 30_000_000) == [Gap(10 * S, 20 * S + 30_000_000, LINK_LOST)]
    g.link_back(21 * S)                           # a transport opened with none lost: nothing
    assert g.message(21 * S) == []
    # back, then nothing past the bound: the link's gap ends at the return, a silence follows
    g2 = Gaps(2 * S)
    g2.message(10 * S)
    g2.link_lost(11 * S)
    g2.link_back(20 * S)
    assert g2.tick(22 * S) == [] and g2.tick(22 * S + 1) == [Gap(10 * S, 20 * S, LINK_LOST)]
    assert g2.message(23 * S) == [Gap(20 * S, 23 * S, SILENCE)]
    g3 = Gaps(2 * S)                              # the same when the late message comes before any tick
    g3.message(10 * S)
    g3.link_lost(11 * S)
    g3.link_back(20 * S)
    assert g3.message(23 * S) == [Gap(10 * S, 20 * S, LINK_LOST), Gap(20 * S, 23 * S, SILENCE)]
    # without a silence bound the link's gap waits for the first message, however late
    g4 = Gaps(None)
    g4.message(1 * S)
    g4.link_lost(2 * S)
    g4.link_back(3 * S)
    assert g4.tick(10**4 * S) == [] and g4.message(10**4 * S) == [Gap(1 * S, 10**4 * S, LINK_LOST)]
    # lost before any message: from the loss; lost again before anything came: the same gap;
    # still open when the recording ends: to its end
    g5 = Gaps(2 * S)
    g5.link_lost(5 * S)
    g5.link_back(6 * S)
    g5.link_lost(6 * S + 1)
    assert g5.tick(9 * S) == []
    assert g5.close(9 * S) == [Gap(5 * S, 9 * S, LINK_LOST)] and g5.close(10 * S) == []
    # a message while the link is down (another transport's) ends the gap there
    g6 = Gaps(2 * S)
    g6.message(1 * S)
    g6.link_lost(2 * S)
    assert g6.message(4 * S) == [Gap(1 * S, 4 * S, LINK_LOST)]


def test_the_mark_fits_its_schema_and_the_readers_take_it(tmp_path):
    payload = mark(Gap(10 * S, 22 * S, LINK_LOST), 3)
    msg = schemas.validate("record_gap", json.loads(payload))
    assert msg == {"stamp_ns": 22 * S, "seq": 3, "start_ns": 10 * S, "end_ns": 22 * S, "reason": "link lost"}
    for bad in ({"reason": "tired"}, {"start_ns": -1}, {"extra": 1}):
        with pytest.raises(schemas.MessageError):
            schemas.validate("record_gap", dict(msg, **bad))
    # in a file beside the robot's messages: its own JSON channel with its schema, read back by name
    path = tmp_path / "gap.mcap"
    ranges = {"stamp_ns": 1, "seq": 0, "ir_down": 0.1, "ir_fl": 0.3, "ir_bl": 0.3, "ir_fr": 0.3, "ir_br": 0.3, "lidar": 2.0}
    with open(path, "wb") as f:
        log = McapLog(f, {"robot": "hex1"})
        log.write("hex/hex1/sensor/ranges", schemas.canonical_json(ranges), 9 * S)
        log.write(schemas.key("record_gap", "hex1"), payload, 10 * S)
        log.write("hex/hex1/sensor/ranges", schemas.canonical_json(dict(ranges, seq=1)), 22 * S)
        log.finish()
    rec = load(str(path))
    assert [r.name for r in rec.records] == ["sensor_ranges", "record_gap", "sensor_ranges"]
    assert rec.channels[schemas.key("record_gap", "hex1")] == ("json", "hexwire.record_gap")
    assert rec.records[1].message == msg
    # replay takes the brain's inputs only; view shows it as a warning in its own text log
    assert "record_gap" not in replay.INPUTS and "record_gap" not in replay.OUTPUTS
    [item] = items("record_gap", msg)
    assert item.path == "log/gaps" and item.value == ("WARN", "link lost: messages may be missing for 12.0 s from here")


ROUTER = r"""
import itertools, sys, time
from hexwire import schemas
from hexwire.tlsconfig import prepare
from hexwire.zsession import open_prepared
session = open_prepared(prepare(sys.argv[1]))
print("up", time.time_ns(), flush=True)
first, quiet_at = int(sys.argv[2]), int(sys.argv[3])
for seq in itertools.count(first):
    if seq == quiet_at:
        print("quiet", time.time_ns(), flush=True)
        time.sleep(3.0)
    session.put("hex/hex1/sensor/ranges", schemas.canonical_json({"stamp_ns": time.time_ns(), "seq": seq,
                "ir_down": 0.1, "ir_fl": 0.3, "ir_bl": 0.3, "ir_fr": 0.3, "ir_br": 0.3, "lidar": 2.0}))
    time.sleep(0.02)
"""


def router(d, first: int, quiet_at: int = -1):
    p = subprocess.Popen([sys.executable, "-c", ROUTER, str(d / "robot.json5"), str(first), str(quiet_at)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = p.stdout.readline()
    assert line.startswith("up "), p.stderr.read()
    return p


def test_a_recorder_over_a_restarted_router_marks_the_outage_and_a_silence(tmp_path):
    d = Deployment(tmp_path / "keys")
    d.init("hex1", f"tls/127.0.0.1:{free_port()}")
    d.issue("lap", "recorder")
    r1 = router(d.dir, 0)
    rec = subprocess.Popen(HEXWIRE + ["record", "--zenoh-config", str(d.dir / "lap.json5"), "--out", f"{tmp_path}/"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    err = Lines(rec.stderr)
    r2 = None
    try:
        err.wait_for("hexwire record: hex/hex1/** -> ", proc=rec)
        time.sleep(1.5)
        r1.terminate()
        r1.wait(10)
        down_ns = time.time_ns()
        err.wait_for("lost the robot at", proc=rec)
        time.sleep(2.0)
        restart_ns = time.time_ns()
        r2 = router(d.dir, 100_000, quiet_at=100_050)  # back, then quiet for 3 s after 50 messages
        err.wait_for("connected again to the robot at", proc=rec)
        assert r2.stdout.readline().startswith("quiet ")
        time.sleep(4.5)
    finally:
        rec.send_signal(signal.SIGTERM)  # before the router goes, or the end would be a lost link too
        stdout, _ = rec.communicate(timeout=20)
        for r in (r1, r2):
            if r is not None and r.poll() is None:
                r.terminate()
                r.wait(10)
    assert rec.returncode == 0 and "Traceback" not in err.text(), err.text()
    summary = json.loads(stdout.strip().splitlines()[-1])
    records = [r for path in summary["files"] for r in load(path).records]
    gaps = [r for r in records if r.name == "record_gap"]
    ranges = [r for r in records if r.name == "sensor_ranges"]
    assert summary["gaps"] == len(gaps), (gaps, err.text())
    before = [r for r in ranges if r.message["seq"] < 100_000]
    after = [r for r in ranges if r.message["seq"] >= 100_000]
    lost = gaps[0].message
    # the link's mark: from the last message before the router went to the first after it was back;
    # on a loaded machine that first message may come past the silence bound after the transport's
    # return, and then the link's mark ends at the return and a silence runs on to that message
    assert lost["reason"] == "link lost" and lost["start_ns"] == before[-1].log_time_ns <= down_ns
    assert gaps[0].log_time_ns == lost["start_ns"]  # where a reader in log-time order meets it
    if len(gaps) == 3:
        late = gaps[1].message
        assert late["reason"] == "silence" and late["start_ns"] == lost["end_ns"] > restart_ns, (gaps, err.text())
        assert late["end_ns"] == after[0].log_time_ns and late["end_ns"] - late["start_ns"] > 2e9
    else:
        assert len(gaps) == 2, (gaps, err.text())
        assert lost["end_ns"] == after[0].log_time_ns > restart_ns
    quiet = gaps[-1].message
    # the silence: between the 50th message of the second router and the next, 3 s later
    assert quiet["reason"] == "silence"
    by_seq = {r.message["seq"]: r for r in after}  # the first few after the return may have come before the
    last, next_ = by_seq[100_049], by_seq[100_050]  # recorder's subscription was back: not these
    assert (quiet["start_ns"], quiet["end_ns"]) == (last.log_time_ns, next_.log_time_ns)
    assert quiet["end_ns"] - quiet["start_ns"] >= 2.9e9
    # each mark sits between the messages it separates
    assert before[-1].log_time_ns <= gaps[0].log_time_ns < after[0].log_time_ns
    print(f"first message after the return: seq {after[0].message['seq']} (the second router's first: 100000)")
    assert last.log_time_ns <= gaps[-1].log_time_ns < next_.log_time_ns
    print(f"link lost mark {(lost['end_ns'] - lost['start_ns']) / 1e9:.2f} s (router down "
          f"{(restart_ns - down_ns) / 1e9:.2f} s), silence mark {(quiet['end_ns'] - quiet['start_ns']) / 1e9:.2f} s")
