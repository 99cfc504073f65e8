"""The edge node over real zenoh sessions on loopback (tcp/127.0.0.1, a free port, multicast
scouting off), with both units on scripted buses paced in real time at 25 kHz."""

import json
import os
import socket
import subprocess
import sys
import threading
import time

import pytest
import zenoh

from hexwire import schemas
from hexwire.frame import to_v2
from hexwire.edge import button, zconfig
from hexwire.edge.clock import MonotonicClock
from hexwire.edge.config import EdgeConfig
from hexwire.edge.node import EdgeNode
from hexwire.edge.runner import EdgeRunner
from hexwire.edge.scripted import FakeMotorUnit, FakeSensorUnit, scripted_buses

STOP_MANUAL = bytes.fromhex("7F 7F 7F 00")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Watcher:
    """A second session that records every hex/hex1/** sample with its arrival time."""

    def __init__(self, endpoint):
        self.session = zenoh.open(zconfig.load(connect=[endpoint]))
        self.samples = []
        self.sub = self.session.declare_subscriber("hex/hex1/**", self._on)
        self.alive = []
        self.alive_sub = self.session.liveliness().declare_subscriber(
            "hex/hex1/alive/**", lambda s: self.alive.append((str(s.key_expr), s.kind)), history=True)

    def _on(self, sample):
        self.samples.append((time.monotonic(), str(sample.key_expr), json.loads(sample.payload.to_bytes())))

    def of(self, suffix, since=0.0):
        return [(t, m) for t, k, m in list(self.samples) if k == f"hex/hex1/{suffix}" and t >= since]

    def wait_for(self, suffix, pred=lambda m: True, timeout=3.0, since=0.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            for t, m in self.of(suffix, since):
                if pred(m):
                    return t, m
            time.sleep(0.01)
        raise AssertionError(f"no {suffix} sample matching within {timeout} s")

    def put(self, name, body, stamp_ns=None):
        msg = {"stamp_ns": time.monotonic_ns() if stamp_ns is None else stamp_ns, "seq": 0, **body}
        self.session.put(schemas.key(name, "hex1"), schemas.canonical_json(msg))


@pytest.fixture(scope="module")
def edge():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    cfg = EdgeConfig.defaults()
    clock = MonotonicClock()
    sensor, motor = FakeSensorUnit(), FakeMotorUnit()
    runner = EdgeRunner(scripted_buses(clock, cfg.spi_hz, real_time=True, sensor=sensor, motor=motor), clock, cfg)
    node = EdgeNode(runner, zenoh.open(zconfig.load(listen=[endpoint])), node_id="test-edge")
    thread = threading.Thread(target=node.run, daemon=True)
    thread.start()
    watcher = Watcher(endpoint)
    watcher.wait_for("sensor/ranges", timeout=5.0)
    yield node, watcher, motor, endpoint
    node.stop()
    thread.join(5)
    node.close()
    watcher.session.close()


def set_mode(watcher, auto):
    since = time.monotonic()
    watcher.put("mode_set", {"auto": auto, "source": "console"})
    watcher.wait_for("mode", lambda m: m["auto"] is auto, since=since)


def test_sensor_ranges_arrive_at_the_promised_rate_and_carry_the_unit_values(edge):
    node, watcher, motor, _ = edge
    t0 = time.monotonic()
    time.sleep(1.0)
    got = watcher.of("sensor/ranges", since=t0)
    promised = node.runner.cfg.sensor_hz  # robot.json edge.poll_schedules[poll_schedule]
    assert 0.9 * promised <= len(got) <= promised + 1
    assert all(m["ir_fl"] == 0.33 and m["ir_br"] is None and m["lidar"] == 3.85 for _, m in got)
    seqs = [m["seq"] for _, m in got]
    assert seqs == sorted(seqs)
    # telemetry is published with congestion control DROP (the safety loop never waits on the
    # network); on loopback that should lose next to nothing
    assert len(seqs) >= 0.99 * (seqs[-1] - seqs[0] + 1)
    frames = watcher.of("spi/sensor/frame", since=t0)
    assert {m["direction"] for _, m in frames} == {"mosi", "miso"}
    reply = to_v2(bytes.fromhex("90 07 0C 21 23 29 FF 01 81")).hex(" ").upper()
    assert any(m["bytes"] == reply and m["message"] == "sensor_data" for _, m in frames)


def test_stats_once_a_second_and_the_edge_token(edge):
    node, watcher, motor, _ = edge
    stats = watcher.wait_for("edge/stats", since=time.monotonic())[1]
    schemas.validate("edge_stats", stats)
    cfg = node.runner.cfg
    assert stats["poll_hz"]["sensor"] == pytest.approx(cfg.sensor_hz + cfg.corridor_hz, abs=2)
    assert 0 < stats["bus_use"]["motor"] < 0.2
    times = [t for t, _ in watcher.of("edge/stats")]
    assert all(0.8 < b - a < 1.3 for a, b in zip(times, times[1:]))
    assert ("hex/hex1/alive/edge/test-edge", zenoh.SampleKind.PUT) in watcher.alive


def test_console_walk_moves_in_manual_brain_walk_is_dropped_and_deadman_stops(edge):
    node, watcher, motor, _ = edge
    set_mode(watcher, False)
    dropped_before = node.runner.core.dropped
    watcher.put("cmd_walk", {"x": -1.0, "y": 0.0, "rotation": 0.0, "source": "brain"})
    for _ in range(3):
        watcher.put("cmd_walk", {"x": 0.5, "y": 0.0, "rotation": 0.0, "source": "console"})
        last_cmd = time.monotonic()
        time.sleep(0.1)
    assert bytes.fromhex("BF 7F 7F 00") in motor.walks()
    assert bytes.fromhex("00 7F 7F 00") not in motor.walks()
    t, mode = watcher.wait_for("mode", lambda m: m["reason"].startswith("deadman"), since=last_cmd)
    poll_period = node.runner.cfg.keepalive_ms / 1000
    assert node.runner.cfg.deadman_ms / 1000 <= t - last_cmd < node.runner.cfg.deadman_ms / 1000 + poll_period + 0.1
    assert motor.walks()[-1] == STOP_MANUAL
    assert node.runner.core.dropped == dropped_before + 1


def test_a_stale_walk_over_zenoh_moves_nothing_and_is_counted_in_edge_stats(edge):
    """A walk computed from a frame 2 s old (as a WiFi stall delivers it) is refused; the stats say so."""
    node, watcher, motor, _ = edge
    set_mode(watcher, False)
    seen = len(motor.walks())
    for i in range(5):
        watcher.put("cmd_walk", {"x": 0.9, "y": 0.0, "rotation": 0.0, "source": "console"},
                    stamp_ns=time.monotonic_ns() - 2_000_000_000)
    since = time.monotonic()
    _, stats = watcher.wait_for("edge/stats", lambda m: m["errors"].get("cmd_walk.refused.stale", 0) >= 5,
                                timeout=5.0, since=since)
    assert bytes.fromhex("F2 7F 7F 00") not in motor.walks()[seen:]
    assert not node.runner.core.arbiter.moving


def test_edge_stats_counts_the_links_that_open_and_close(edge):
    node, watcher, motor, endpoint = edge
    before = dict(node.runner.core.errors)
    laptop = zenoh.open(zconfig.load(connect=[endpoint]))
    time.sleep(0.3)
    laptop.close()
    since = time.monotonic()
    _, stats = watcher.wait_for("edge/stats", lambda m: m["errors"].get("link.closed", 0) > before.get("link.closed", 0),
                                timeout=5.0, since=since)
    assert stats["errors"]["link.opened"] > before.get("link.opened", 0)


def test_the_brain_cannot_release_a_stop_over_zenoh(edge):
    node, watcher, motor, _ = edge
    since = time.monotonic()
    watcher.put("cmd_stop", {"engaged": True, "source": "console"})
    watcher.wait_for("mode", lambda m: m["stopped"], since=since)
    watcher.put("cmd_stop", {"engaged": False, "source": "brain"})
    _, stats = watcher.wait_for("edge/stats", lambda m: m["errors"].get("cmd_stop.refused.release_not_operator", 0) >= 1,
                                timeout=5.0, since=since)
    assert node.runner.core.stopped
    since = time.monotonic()
    watcher.put("cmd_stop", {"engaged": False, "source": "console"})
    watcher.wait_for("mode", lambda m: not m["stopped"], since=since)


def test_the_commanders_token_going_away_stops_the_robot(edge):
    node, watcher, motor, endpoint = edge
    set_mode(watcher, False)
    console = zenoh.open(zconfig.load(connect=[endpoint]))
    token = console.liveliness().declare_token("hex/hex1/alive/console/laptop")
    time.sleep(0.2)
    for _ in range(2):
        watcher.put("cmd_walk", {"x": 0.2, "y": 0.0, "rotation": 0.0, "source": "console"})
        time.sleep(0.05)
    assert motor.walks()[-1] != STOP_MANUAL
    gone = time.monotonic()
    token.undeclare()
    t, mode = watcher.wait_for("mode", lambda m: "went away" in m["reason"], since=gone)
    assert t - gone < node.runner.cfg.deadman_ms / 1000  # sooner than the deadman
    assert motor.walks()[-1] == STOP_MANUAL
    console.close()


def test_button_toggles_the_mode_over_zenoh(edge):
    node, watcher, motor, endpoint = edge
    set_mode(watcher, False)
    with zenoh.open(zconfig.load(connect=[endpoint])) as session:
        auto, answer = button.toggle(session, "hex1")
        assert auto is True and answer["auto"] is True and answer["reason"].startswith("button asked for auto")
        auto, _ = button.toggle(session, "hex1")
        assert auto is False and node.runner.core.auto is False


def test_button_without_an_edge_says_so():
    with zenoh.open(zconfig.load(connect=[f"tcp/127.0.0.1:{free_port()}"])) as session:
        with pytest.raises(TimeoutError, match="no edge daemon answered on hex/nobody/mode"):
            button.toggle(session, "nobody", timeout_s=0.5)


def test_a_hexwire_session_runs_zenoh_on_one_worker_thread(tmp_path):
    # in a fresh process: zenoh reads ZENOH_RUNTIME once, when the process opens its first session
    code = ("import os, time\n"
            "from hexwire.zsession import open_session\n"
            "s = open_session()\n"
            "s.declare_publisher('t/x').put(b'1'); time.sleep(0.3)\n"
            "names = sorted(open(f'/proc/self/task/{t}/comm').read().strip() for t in os.listdir('/proc/self/task'))\n"
            "print(os.environ['ZENOH_RUNTIME']); print(','.join(n for n in names if n != 'python'))\n"
            "s.close()\n")
    env = {k: v for k, v in os.environ.items() if k != "ZENOH_RUNTIME"}
    env["HEXWIRE_ZENOH_PORT"] = str(free_port())
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=30)
    runtime, threads = out.stdout.splitlines()[:2]
    assert "(handover: app)" in runtime
    assert threads == "app-0", out.stderr  # not acc-0, net-0, rx-0, rx-1, tx-0 beside it
