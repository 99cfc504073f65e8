"""Hostile payloads on every key a process takes, against the real processes of `hexwire run`
(simulator, edge, brain, recorder, console) on a private zenoh hub: every payload is refused and
counted by key and reason, and no process exits or stops answering.

The generator (hypothesis) mixes the probe's list (empty, text, bad UTF-8, 1 MB binary,
null/array/number, NaN/Infinity, 1e400, 5000-digit integers, 1 MB strings, deep nesting) with
random JSON and with valid messages broken one field at a time (wrong type, missing, extra,
duplicated). Only payloads that hexwire.payload refuses are sent, so no command can move the robot;
the reason each one must be counted under is computed with the same parser."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
import urllib.request
from collections import Counter
from pathlib import Path

import pytest
import zenoh
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from hexwire import payload, schemas
from hexwire.ops.console.hub import SUBSCRIBED as CONSOLE_TAKES
from hexwire.record.recording import load
from hexwire.sim.firmware import host_lib_dir
from hexwire.zsession import open_session

from console_helpers import MAZES
from zenoh_helpers import free_port, wait_for

ROBOT = "hex1"
URL = re.compile(r"http://127\.0\.0\.1:(\d+)/")
EDGE_TAKES = ("cmd_walk", "cmd_neutral", "cmd_servo_speed", "cmd_obstacle_gait", "mode_set", "cmd_stop")
BRAIN_TAKES = ("sensor_ranges", "motor_status", "mode", "params_brain")
KEYS = EDGE_TAKES + BRAIN_TAKES + ("brain_decision", "brain_regulation", "sensor_corridor", "sensor_ground",
                                   "edge_stats", "motor_debug", "sim_truth")
MB = 1_000_000

VALID = {
    "cmd_walk": {"stamp_ns": 1, "seq": 0, "x": 0.5, "y": 0.0, "rotation": 0.0, "source": "console"},
    "cmd_neutral": {"stamp_ns": 1, "seq": 0, "source": "console"},
    "cmd_servo_speed": {"stamp_ns": 1, "seq": 0, "speed": 200, "source": "console"},
    "mode_set": {"stamp_ns": 1, "seq": 0, "auto": True, "source": "console"},
    "cmd_stop": {"stamp_ns": 1, "seq": 0, "engaged": True, "source": "console"},
    "cmd_obstacle_gait": {"stamp_ns": 1, "seq": 0, "engaged": True, "source": "console"},
    "sensor_ranges": {"stamp_ns": 1, "seq": 0, "ir_down": 0.1, "ir_fl": 0.3, "ir_bl": 0.3, "ir_fr": 0.3,
                      "ir_br": 0.3, "lidar": 1.0},
    "mode": {"stamp_ns": 1, "seq": 0, "auto": True, "stopped": False, "reason": "x"},
    "sensor_ground": {"stamp_ns": 1, "seq": 0, "height_m": 0.05, "ahead_m": 0.25, "unit": "m"},
    "brain_decision": {"stamp_ns": 1, "seq": 0, "decision": "x", "reason": "x", "tile": [0, 0], "facing": "N",
                       "openings": None},
}

FIXED = [b"", b"text", b"\xff\xfe\xfd", bytes(MB), b"null", b"[1, 2]", b"42", b"NaN", b'{"x": NaN}',
         b'{"stamp_ns":1,"seq":0,"decision":"x","reason":NaN}', b"Infinity", b"-Infinity", b"1e400",
         b"9" * 5000, b'{"stamp_ns":' + b"9" * 5000 + b"}", b'{"s":"' + b"x" * MB + b'"}', b"[" * 1000,
         b'{"a":' * 1000, b"[" * 20 + b"]" * 20, b'{"stamp_ns":1,"stamp_ns":2}', b"\x00" * 10]


def _json_values():
    leaves = st.none() | st.booleans() | st.integers() | st.floats(allow_nan=True) | st.text(max_size=20)
    return st.recursive(leaves, lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=8), c, max_size=4),
                        max_leaves=20)


def _broken(name: str, draw) -> bytes:
    """A valid message of `name` with one thing wrong."""
    msg = dict(VALID.get(name, VALID["cmd_walk"]))
    field = draw(st.sampled_from(sorted(msg)))
    how = draw(st.sampled_from(["type", "missing", "extra", "duplicate", "huge"]))
    if how == "missing":
        del msg[field]
    elif how == "extra":
        msg["turbo"] = 1
    elif how == "huge":
        msg[field] = "x" * (MB if draw(st.booleans()) else 70_000)
    elif how == "type":
        msg[field] = draw(_json_values())
    text = json.dumps(msg, allow_nan=True)
    if how == "duplicate":
        text = text[:-1] + f', "{field}": 0}}'
    return text.encode()


@st.composite
def hostile(draw):
    name = draw(st.sampled_from(KEYS))
    kind = draw(st.sampled_from(["fixed", "binary", "json", "broken"]))
    if kind == "fixed":
        data = draw(st.sampled_from(FIXED))
    elif kind == "binary":
        data = draw(st.binary(max_size=300))
    elif kind == "json":
        data = json.dumps(draw(_json_values()), allow_nan=True).encode()
    else:
        data = _broken(name, draw)
    return name, data


def reason_of(name: str, data: bytes) -> str | None:
    """Why the node taking `name` refuses it (the brain reads a parameter change without its
    schema first), or None when it would be taken."""
    try:
        if name == "params_brain":
            change = payload.parse(data)
            from hexwire.brain.params import ParamError, load, merge  # noqa: PLC0415
            try:
                merge(load(), change)
            except ParamError:
                return "schema"
            return None
        payload.decode(schemas.schema_name_of(schemas.key_table()[name]), data)
    except payload.PayloadError as exc:
        return exc.reason
    except schemas.MessageError as exc:
        return exc.code
    return None


class Stack:
    def __init__(self, tmp: Path):
        if not (host_lib_dir() / "libmotor.so").exists():
            pytest.fail("the firmware host libraries are missing: run `make host-libs` first")
        self.port = free_port()
        self.hub = free_port()
        env = dict(os.environ, HEXWIRE_ZENOH_PORT=str(self.hub), PYTHONUNBUFFERED="1")
        os.environ["HEXWIRE_ZENOH_PORT"] = str(self.hub)
        self.proc = subprocess.Popen([sys.executable, "-m", "hexwire.cli", "run", "--maze", str(MAZES / "corridor.maze"),
                                      "--port", str(self.port), "--record-dir", str(tmp / "rec")],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        line = self.proc.stdout.readline()
        assert URL.search(line), f"hexwire run did not come up: {line!r}"
        self.session = open_session()
        self.sent: Counter = Counter()     # (name, reason) -> payloads sent
        self.raw: Counter = Counter()      # (key, reason) -> payloads the recorder must keep raw
        self.queries: Counter = Counter()  # reason -> parameter queries sent
        self.stats: dict[str, dict] = {}
        self._subs = [self.session.declare_subscriber(schemas.key(n, ROBOT), self._keep(n))
                      for n in ("edge_stats", "brain_stats")]
        self._wait_for_links()

    def _wait_for_links(self) -> None:
        """Peers link to each other after they meet through the hub, one by one; a put made before
        this session has its own link to a node never reaches that node (peers do not forward for
        each other). Wait until every node is alive and this session's peer links have settled."""
        roles = {"edge", "brain", "recorder", "console"}

        def alive() -> set[str]:
            replies = self.session.liveliness().get(schemas.key("alive", ROBOT, role="*", id="*"), timeout=2.0)
            return {str(r.ok.key_expr).split("/")[-2] for r in replies if r.ok is not None}
        wait_for(lambda: roles <= alive(), timeout=30, what=f"the liveliness of {sorted(roles)}")
        seen, since = -1, time.monotonic()
        deadline = since + 30
        while time.monotonic() < deadline:  # the simulator and the supervisor have sessions too
            n = len(list(self.session.info.peers_zid()))
            if n != seen:
                seen, since = n, time.monotonic()
            elif n >= len(roles) + 1 and time.monotonic() - since >= 1.0:
                return
            time.sleep(0.05)
        raise AssertionError(f"this session's peer links did not settle ({seen} peers)")

    def _keep(self, name):
        def callback(sample):
            try:
                self.stats[name] = payload.decode(name, sample.payload.to_bytes())
            except schemas.MessageError:
                pass  # ours, on the same key: not the node's
        return callback

    def put(self, name: str, data: bytes) -> None:
        # BLOCK: zenoh's default drops a put when its send queue is full (a loaded CI machine); this
        # test counts refusals, so every hostile payload must reach the nodes
        self.session.put(schemas.key(name, ROBOT), data, congestion_control=zenoh.CongestionControl.BLOCK)

    def query(self, data: bytes):
        for _ in range(10):
            replies = list(self.session.get(schemas.key("params_brain", ROBOT), payload=data, timeout=2.0))
            if replies:
                return replies
            if self.proc.poll() is not None:
                raise AssertionError("hexwire run exited:\n" + self.proc.stderr.read()[-4000:])
        return []

    def state(self) -> dict:
        with urllib.request.urlopen(f"http://127.0.0.1:{self.port}/api/state", timeout=5) as r:
            return json.loads(r.read())

    def close(self) -> tuple[int, str, str]:
        if self._subs:
            for s in self._subs:
                s.undeclare()
            self._subs = []
            self.session.close()
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            out, err = self.proc.communicate(timeout=40)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, err = self.proc.communicate()
        return self.proc.returncode, out, err


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    old = os.environ.get("HEXWIRE_ZENOH_PORT")
    s = Stack(tmp_path_factory.mktemp("hostile"))
    yield s
    s.close()
    if old is None:
        os.environ.pop("HEXWIRE_ZENOH_PORT", None)
    else:
        os.environ["HEXWIRE_ZENOH_PORT"] = old


@settings(max_examples=300)
@given(hostile())
def test_hostile_payloads_go_to_every_key(stack, example):
    name, data = example
    reason = reason_of(name, data)
    assume(reason is not None)
    stack.put(name, data)
    stack.sent[(name, reason)] += 1
    raw = reason if reason != "schema" else (None if isinstance(payload.parse(data), dict) else "not_object")
    if raw:
        stack.raw[(schemas.key(name, ROBOT), raw)] += 1
    time.sleep(0.002 if len(data) < 10_000 else 0.02)  # a steady stream, not zenoh's congestion control


def test_parameter_queries_with_hostile_payloads_are_answered_with_the_reason(stack):
    for data in FIXED + [b'{"heading_pid":{"kp":-1}}', b'{"offset_pid":[]}']:
        if not data:
            continue  # an empty payload is a plain get
        reason = reason_of("params_brain", data)
        replies = stack.query(data)
        assert len(replies) == 1 and replies[0].err is not None, data[:40]
        assert reason in replies[0].err.payload.to_bytes().decode("utf-8", "replace") or reason == "schema"
        stack.queries[reason] += 1


def test_every_refusal_is_counted_and_every_process_still_serves(stack):
    assert sum(stack.sent.values()) > 200, "the generator sent too little to mean anything"
    by_reason = Counter()
    for (_, r), k in stack.sent.items():
        by_reason[r] += k
    print(f"sent {sum(stack.sent.values())} hostile payloads on {len({n for n, _ in stack.sent})} keys: "
          f"{dict(sorted(by_reason.items()))}; {sum(stack.queries.values())} hostile parameter queries")
    edge_want = {f"{n}.refused.{r}": k for (n, r), k in stack.sent.items() if n in EDGE_TAKES}
    brain_want = Counter({f"{n}.{r}": k for (n, r), k in stack.sent.items() if n in BRAIN_TAKES})
    for r, k in stack.queries.items():
        brain_want[f"params_brain.{r}"] += k

    def counted():
        e = stack.stats.get("edge_stats", {}).get("errors", {})
        b = stack.stats.get("brain_stats", {}).get("refused", {})
        return all(e.get(k) == v for k, v in edge_want.items()) and all(b.get(k) == v for k, v in brain_want.items())
    try:
        wait_for(counted, timeout=15, what="every refusal in edge/stats and brain/stats")
    finally:
        e = stack.stats.get("edge_stats", {}).get("errors", {})
        b = stack.stats.get("brain_stats", {}).get("refused", {})
        print("edge:", {k: (v, e.get(k)) for k, v in edge_want.items() if e.get(k) != v})
        print("brain:", {k: (v, b.get(k)) for k, v in brain_want.items() if b.get(k) != v})
    console_want = {f"{n}.{r}": k for (n, r), k in stack.sent.items() if n in CONSOLE_TAKES}
    wait_for(lambda: all(stack.state()["refused"].get(k) == v for k, v in console_want.items()), timeout=10,
             what="every refusal in the console's /api/state")
    state = stack.state()
    assert state["pump"] is True
    assert {"edge", "brain", "recorder", "console"} <= set(state["alive"]), state["alive"]
    assert stack.proc.poll() is None, "hexwire run exited"
    code, out, err = stack.close()
    assert code == 0, err[-3000:]
    assert "Traceback" not in err, err[-3000:]
    files = re.findall(r"recorded \d+ messages to (\S+\.mcap)", out)
    assert len(files) == 1, out
    kept = Counter((r.key, r.refused) for r in load(files[0]).refused)
    assert all(kept[k] == v for k, v in stack.raw.items()), {k: (v, kept[k]) for k, v in stack.raw.items() if kept[k] != v}
