"""The brain node over real zenoh on loopback: subscriptions, publications, the params/brain
queryable (get, change, refusal with the reason) and the liveliness token."""

import json
import socket
import threading
import time

import pytest
import zenoh

from hexwire import schemas
from hexwire.brain import initial_state, mapfile, params
from hexwire.brain.node import BrainNode
from hexwire.brain.tilemap import E, N, W, TileMap
from test_brain_perception import readings


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def conf(listen=(), connect=()):
    c = zenoh.Config()
    c.insert_json5("mode", '"peer"')
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("listen/endpoints", json.dumps(list(listen)))
    c.insert_json5("connect/endpoints", json.dumps(list(connect)))
    return c


def wait_for(pred, timeout=5.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.02)
    return False


@pytest.fixture()
def pair():
    port = free_port()
    node = BrainNode(initial_state(), zenoh.open(conf(listen=[f"tcp/127.0.0.1:{port}"])), "hex7", "t1")
    thread = threading.Thread(target=node.run, daemon=True)
    thread.start()
    peer = zenoh.open(conf(connect=[f"tcp/127.0.0.1:{port}"]))
    yield node, peer
    node.stop()
    thread.join(5)
    node.close()
    peer.close()


def get(peer, payload=None):
    kw = {} if payload is None else {"payload": payload if isinstance(payload, bytes) else json.dumps(payload)}
    for _ in range(50):
        replies = list(peer.get("hex/hex7/params/brain", timeout=2.0, **kw))
        if replies:
            return replies[0]
        time.sleep(0.1)
    raise AssertionError("no reply from params/brain")


def test_node_end_to_end(pair):
    node, peer = pair
    got = {"cmd_walk": [], "brain_decision": [], "brain_regulation": []}
    subs = [peer.declare_subscriber(f"hex/hex7/{k.replace('_', '/', 1)}",
                                    lambda s, k=k: got[k].append(json.loads(s.payload.to_bytes())))
            for k in got]
    alive = list(peer.liveliness().get("hex/hex7/alive/brain/*", timeout=2.0))
    assert wait_for(lambda: bool(alive) or bool(list(peer.liveliness().get("hex/hex7/alive/brain/*", timeout=1.0))))

    reply = get(peer)
    assert json.loads(reply.ok.payload.to_bytes()) == params.load()

    reply = get(peer, {"stamp_ns": 1, "seq": 0, "heading_pid": {"kd": 0.4}})
    assert json.loads(reply.ok.payload.to_bytes())["heading_pid"]["kd"] == 0.4
    reply = get(peer, {"stamp_ns": 2, "seq": 1, "heading_pid": {"kd": -3}})
    assert reply.ok is None and "'heading_pid.kd'" in reply.err.payload.to_string()
    assert json.loads(get(peer).ok.payload.to_bytes())["heading_pid"]["kd"] == 0.4

    peer.put("hex/hex7/mode", json.dumps({"stamp_ns": 0, "seq": 0, "auto": True, "stopped": False, "reason": "test"}))
    peer.put("hex/hex7/sensor/ranges", b"{not json")          # dropped with a warning, node lives on
    assert wait_for(lambda: node.state.auto)
    k = 0
    while len(got["brain_decision"]) < 2 and k < 400:   # paced as the edge sends them (a frame the
        k += 1                                          # node did not take in time is passed over)
        r = readings(0.0, 0.0, lidar=1.9)
        r.update(stamp_ns=k * 50_000_000, seq=k)
        peer.put("hex/hex7/sensor/ranges", json.dumps(r))
        time.sleep(0.02)
    assert wait_for(lambda: len(got["cmd_walk"]) + node.skipped.get("sensor_ranges", 0) == k)
    assert len(got["brain_decision"]) >= 2
    for name, msgs in got.items():
        for m in msgs:
            schemas.validate(name, m)
    assert all(m["source"] == "brain" for m in got["cmd_walk"])
    assert got["brain_decision"][0]["reason"].startswith("squared up and centred")   # issue 16: first the square-up
    assert got["brain_decision"][1]["decision"] == "go_forward"
    del subs


HOSTILE = [b"", b"text", b"\xff\xfe", b"\x00" * 1_000_000, b"null", b"[1]", b"5", b'{"x":NaN}', b'{"x":Infinity}',
           b"1e400", b"9" * 5000, b'{"stamp_ns":"x","seq":0}', b'{"a":1,"a":2}', b'{"s":"' + b"x" * 1_000_000 + b'"}',
           b"[" * 1000, b"{" * 1000]


def test_hostile_payloads_on_every_input_are_refused_counted_and_the_node_serves_on(pair):
    node, peer = pair
    stats = []
    sub = peer.declare_subscriber("hex/hex7/brain/stats", lambda s: stats.append(json.loads(s.payload.to_bytes())))
    for data in HOSTILE:
        for key in ("sensor/ranges", "motor/status", "mode", "params/brain"):
            # BLOCK: four 1 MB puts in a row must not be dropped in the peer's own queue (the count
            # below is of what reached the node)
            peer.put(f"hex/hex7/{key}", data, congestion_control=zenoh.CongestionControl.BLOCK)
        if data:  # a query with an empty payload is a plain get
            assert get(peer, data).err is not None
    total = len(HOSTILE) * 5 - 1
    assert wait_for(lambda: sum(node.refusals.counts.values()) >= total, timeout=20)
    counts = node.refusals.counts
    assert counts["sensor_ranges.too_deep"] == 2 and counts["mode.non_finite"] == 3
    assert counts["params_brain.too_large"] == 4 and counts["sensor_ranges.schema"] >= 4
    assert json.loads(get(peer).ok.payload.to_bytes()) == params.load()  # still answering
    assert wait_for(lambda: stats and stats[-1]["refused"].get("sensor_ranges.too_deep") == 2, timeout=5)
    schemas.validate("brain_stats", stats[-1])
    del sub


def test_the_node_writes_its_map_when_the_robot_exits_and_when_it_closes(tmp_path):
    known = (TileMap().with_visit((0, 0)).with_edge((0, 0), N, True).with_edge((0, 0), E, False)
             .with_edge((0, 0), W, False).with_exit((0, 0), N))
    saved = tmp_path / "m.json"
    node = BrainNode(initial_state(tile_map=known), zenoh.open(conf(listen=[f"tcp/127.0.0.1:{free_port()}"])), "hex7",
                     "t2", save_map=saved)
    try:
        node._step([("mode", {"stamp_ns": 0, "seq": 0, "auto": True, "stopped": False, "reason": "test"})])
        assert node.state.known_map == known                   # Auto starts from the map it was given
        corridor = {"ir_down": 0.28, "ir_fl": 0.3, "ir_bl": 0.3, "ir_fr": 0.3, "ir_br": 0.3, "lidar": 3.0}
        blank = {"ir_down": None, "ir_fl": None, "ir_bl": None, "ir_fr": None, "ir_br": None, "lidar": None}
        decisions = []
        for k in range(1, 1200):                               # squared up in a corridor, then out of the maze
            outs = node._step([("sensor_ranges", {"stamp_ns": k * 50_000_000, "seq": k,
                                                  **(corridor if k < 100 else blank)})])
            decisions += [m for n, m in outs if n == "brain_decision"]
            if any(m["decision"] == "exited" for m in decisions):
                break
        else:
            raise AssertionError(f"never exited: {[(m['decision'], m['reason']) for m in decisions]}")
        assert "keeping the map" in decisions[0]["reason"], decisions[0]   # the walls match the given map
        assert saved.is_file() and ((0, 0), N) in mapfile.load(saved).exits
        saved.unlink()
    finally:
        node.close()
    assert mapfile.load(saved).visited == node.state.tile_map.visited


def test_after_a_stall_the_brain_acts_on_the_newest_frame_only():
    """Frames that queued while the node could not run (a stall that ends in a burst) are passed
    over for the newest: one walk comes out, computed from the newest frame, and brain/stats counts
    the rest as skipped."""
    port = free_port()
    node = BrainNode(initial_state(), zenoh.open(conf(listen=[f"tcp/127.0.0.1:{port}"])), "hex7", "t3")
    peer = zenoh.open(conf(connect=[f"tcp/127.0.0.1:{port}"]))
    walks, stats = [], []
    subs = [peer.declare_subscriber("hex/hex7/cmd/walk", lambda s: walks.append(json.loads(s.payload.to_bytes()))),
            peer.declare_subscriber("hex/hex7/brain/stats", lambda s: stats.append(json.loads(s.payload.to_bytes())))]
    thread = None
    try:
        node._step([("mode", {"stamp_ns": 0, "seq": 0, "auto": True, "stopped": False, "reason": "test"})])
        assert wait_for(lambda: bool(list(peer.liveliness().get("hex/hex7/alive/brain/*", timeout=1.0))))
        for k in range(1, 41):       # 40 frames while the node's loop is not running
            r = readings(0.0, 0.0, lidar=1.9)
            r.update(stamp_ns=k * 40_000_000, seq=k)
            peer.put("hex/hex7/sensor/ranges", json.dumps(r), congestion_control=zenoh.CongestionControl.BLOCK)
        assert wait_for(lambda: node.inbox.qsize() >= 40)
        thread = threading.Thread(target=node.run, daemon=True)
        thread.start()
        assert wait_for(lambda: walks and stats and stats[-1].get("skipped", {}).get("sensor_ranges") == 39)
        time.sleep(0.3)
        assert [w["stamp_ns"] for w in walks] == [40 * 40_000_000]
        assert node.inputs["sensor_ranges"] == 1
        schemas.validate("brain_stats", stats[-1])
    finally:
        node.stop()
        if thread is not None:
            thread.join(5)
        node.close()
        peer.close()
        del subs


def test_newest_only_keeps_every_other_input_in_order():
    from hexwire.brain.node import newest_only
    batch = [("sensor_ranges", b"1"), ("mode", b"m"), ("sensor_ranges", b"2"), ("motor_status", b"s"),
             ("sensor_ranges", b"3"), "query"]
    kept, skipped = newest_only(batch)
    assert kept == [("mode", b"m"), ("motor_status", b"s"), ("sensor_ranges", b"3"), "query"]
    assert skipped == {"sensor_ranges": 2}


def test_a_loop_stuck_in_a_step_writes_every_threads_stack_and_runs_on_after(monkeypatch, capfd):
    """A brain that stands with its token up must say where it is stuck: after STUCK_S without the
    loop coming round, faulthandler writes each thread's stack to the process's stderr; a step
    that returns lets the loop go on."""
    from hexwire.brain import node as node_mod

    port = free_port()
    session = zenoh.open(conf(listen=[f"tcp/127.0.0.1:{port}"]))
    monkeypatch.setattr(node_mod, "STUCK_S", 0.5)
    node = BrainNode(initial_state(), session, "hex1", "stuck-test")
    stuck = threading.Event()
    real = node.take

    def slow_take(parsed):
        stuck.set()
        time.sleep(1.5)
        real(parsed)

    node.take = slow_take
    thread = threading.Thread(target=node.run, daemon=True)
    thread.start()
    try:
        node.inbox.put(("sensor_ranges", schemas.canonical_json(dict(readings(0.0, 0.0), stamp_ns=1))))
        assert stuck.wait(5)
        time.sleep(2.0)
        err = capfd.readouterr().err
        assert "slow_take" in err and "(most recent call first)" in err, err[-2000:]
        assert thread.is_alive() and node.inputs.get("sensor_ranges") == 1
    finally:
        node.stop()
        thread.join(5)
        node.close()
