"""`hexwire foxglove`: the live bridge, with a real zenoh publisher on loopback and a plain
websocket client speaking Foxglove's WebSocket protocol (subprotocol foxglove.sdk.v1, the one the
foxglove-sdk 0.30 server accepts; the messages are those of foxglove.websocket.v1:
serverInfo and advertise as JSON text, subscribe, then binary message data: opcode 1, u32
subscription id, u64 log time, the payload)."""

import asyncio
import base64
import json
import math
import re
import signal
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import websockets
from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory
from zenoh_helpers import subprocess_env, use_private_hub, wait_for

from hexwire import schemas
from hexwire.ops.foxglove.bridge import robot_keys
from hexwire.zsession import open_session

TOOL = str(Path(sys.executable).parent / "hexwire")
ROBOT = "fxb1"


def truth(i):
    return {"stamp_ns": i * 50_000_000, "seq": i, "x": 0.4 + 0.01 * i, "y": 0.4, "heading": 0.1 * i,
            "collisions": 0, "exited": False}


def ranges(i):
    return {"stamp_ns": i * 50_000_000, "seq": i, "ir_down": 0.05, "ir_fl": 0.3, "ir_bl": None, "ir_fr": 0.35,
            "ir_br": 0.35, "lidar": 1.2}


class Stderr:
    """The bridge's stderr, read on a thread (the port line, then whatever it says)."""

    def __init__(self, proc):
        self.lines = []
        threading.Thread(target=self._read, args=(proc,), daemon=True).start()

    def _read(self, proc):
        for line in proc.stderr:
            self.lines.append(line)

    def port(self):
        for line in self.lines:
            m = re.search(r"ws://127\.0\.0\.1:(\d+)", line)
            if m:
                return int(m.group(1))
        return None


ops = []


async def client(port, publish, want):
    """Connect, subscribe to every channel advertised, publish (in a thread), collect messages
    until every topic of `want` has some; returns (server info, channels by topic, {topic: [(log
    time, payload)]})."""
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"],
                                  max_size=None) as ws:
        assert ws.subprotocol == "foxglove.sdk.v1"
        info = json.loads(await ws.recv())
        assert info["op"] == "serverInfo"
        channels, by_sub, got, next_sub = {}, {}, {}, 1
        ops.clear()
        publisher = None
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not all(got.get(t) for t in want):
            try:
                frame = await asyncio.wait_for(ws.recv(), 1.0)
            except asyncio.TimeoutError:
                continue
            if isinstance(frame, str):
                msg = json.loads(frame)
                ops.append((msg["op"], [(c.get("id"), c.get("topic")) for c in msg.get("channels", [])], msg.get("channelIds")))
                if msg["op"] == "advertise":
                    subs = []
                    for c in msg["channels"]:
                        channels[c["topic"]] = c
                        by_sub[next_sub] = c["topic"]
                        subs.append({"id": next_sub, "channelId": c["id"]})
                        next_sub += 1
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                    if publisher is None and any(t.startswith("/foxglove/") for t in channels):
                        publisher = threading.Thread(target=publish, daemon=True)
                        publisher.start()
            else:
                assert frame[0] == 1  # message data
                sub_id, log_time = struct.unpack_from("<IQ", frame, 1)
                got.setdefault(by_sub[sub_id], []).append((log_time, bytes(frame[13:])))
        return info, channels, got


def decoder(channel):
    schema = Schema(id=1, name=channel["schemaName"], encoding=channel["schemaEncoding"],
                    data=base64.b64decode(channel["schema"]))
    return DecoderFactory().decoder_for(channel["encoding"], schema)


def test_the_bridge_serves_our_channels_and_the_foxglove_ones_and_survives_bad_payloads(monkeypatch):
    use_private_hub(monkeypatch)
    proc = subprocess.Popen([TOOL, "foxglove", "--robot", ROBOT, "--port", "0", "--maze", "corridor"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=subprocess_env())
    err = Stderr(proc)
    session = open_session()
    try:
        port = wait_for(err.port, timeout=30, what="the bridge's port line")
        stop = threading.Event()

        def publish():
            i = 0
            while not stop.is_set() and i < 400:
                session.put(schemas.key("sim_truth", ROBOT), schemas.canonical_json(truth(i)))
                session.put(schemas.key("sensor_ranges", ROBOT), schemas.canonical_json(ranges(i)))
                for bad in (b"\xff\xfe", b"[1, 2]", b'{"x": NaN}', b"{"):  # skipped and counted
                    session.put(schemas.key("sim_truth", ROBOT), bad)
                session.put(f"hex/{ROBOT}/no/such/key", b"{}")
                i += 1
                time.sleep(0.02)

        truth_key, ranges_key = schemas.key("sim_truth", ROBOT), schemas.key("sensor_ranges", ROBOT)
        want = [f"/foxglove/{ROBOT}/scene", f"/foxglove/{ROBOT}/tf", f"/foxglove/{ROBOT}/rays", truth_key, ranges_key]
        try:
            info, channels, got = asyncio.run(client(port, publish, want))
        finally:
            stop.set()
        assert info["name"] == f"hexwire {ROBOT}"
        # every channel is advertised at once, before the first message: our keys and the Foxglove topics
        assert len(ops[0][1]) == len(channels) and {k for k, _ in robot_keys(ROBOT)} | set(want[:3]) == set(channels)
        assert all(got.get(t) for t in want), ({t: len(got.get(t, [])) for t in want}, ops, "".join(err.lines))
        assert (channels[truth_key]["encoding"], channels[truth_key]["schemaEncoding"],
                channels[truth_key]["schemaName"]) == ("json", "jsonschema", "hexwire.sim_truth")
        assert json.loads(channels[truth_key]["schema"]) == schemas.load("zenoh/sim_truth.schema.json")
        sent = {json.dumps(truth(i), sort_keys=True) for i in range(400)}
        assert all(json.dumps(json.loads(p), sort_keys=True) in sent for _, p in got[truth_key])
        tf = channels[f"/foxglove/{ROBOT}/tf"]
        assert (tf["encoding"], tf["schemaName"]) == ("protobuf", "foxglove.FrameTransform")
        for _, p in got[f"/foxglove/{ROBOT}/tf"]:
            d = decoder(tf)(p)
            i = round((d.translation.x - 0.4) / 0.01)
            assert (d.parent_frame_id, d.child_frame_id) == ("world", "base_link")
            assert 2 * math.atan2(d.rotation.z, d.rotation.w) == pytest.approx(truth(i)["heading"])
        rays = decoder(channels[f"/foxglove/{ROBOT}/rays"])(got[f"/foxglove/{ROBOT}/rays"][0][1])
        assert len(rays.entities[0].lines) == 5  # ir_bl is null
        scene = decoder(channels[f"/foxglove/{ROBOT}/scene"])(got[f"/foxglove/{ROBOT}/scene"][0][1])
        assert [e.id for e in scene.entities] == ["maze", "robot"] and scene.entities[0].cubes
        assert proc.poll() is None  # the bad payloads did not stop it
    finally:
        session.close()
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, "".join(err.lines)
    summary = json.loads(out)
    assert summary["sent"]["json"] > 0 and summary["sent"]["foxglove.FrameTransform"] > 0
    assert {"not_utf8", "not_object", "unknown_key"} <= set(summary["skipped"]), summary
    assert sum(summary["skipped"].values()) >= 4


def test_a_bad_maze_or_port_is_refused_with_one_line():
    r = subprocess.run([TOOL, "foxglove", "--maze", "no-such-maze", "--port", "0"], capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "no-such-maze" in r.stderr
    r = subprocess.run([TOOL, "foxglove", "--port", "70000"], capture_output=True, text=True)
    assert r.returncode == 2 and "70000" in r.stderr


def test_a_bad_zenoh_config_is_refused_with_one_line(tmp_path):
    bad = tmp_path / "bad.json5"
    bad.write_text("{ this is not a zenoh config")
    r = subprocess.run([TOOL, "foxglove", "--port", "0", "--zenoh-config", str(bad)], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2 and "bad.json5" in r.stderr and r.stdout == ""
