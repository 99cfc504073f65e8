"""Pieces the console tests share: a console server in this process on real zenoh (private loopback
hub), a reader of its event stream, and a zenoh watcher of what it publishes."""

from __future__ import annotations

import http.client
import json
import queue
import socket
import threading
import time

import zenoh

from hexwire import schemas
from hexwire.ops.console.cli import maze_view
from hexwire.ops.console.server import Console, ConsoleServer
from hexwire.zsession import open_session
from hexwire.maze import MAZES_DIR

MAZES = MAZES_DIR


def ranges(seq: int = 0, **values) -> dict:
    msg = {"stamp_ns": 1_000_000 * (seq + 1), "seq": seq, "ir_down": 0.12, "ir_fl": 0.3, "ir_bl": 0.31,
           "ir_fr": 0.29, "ir_br": 0.3, "lidar": 1.1}
    msg.update(values)
    return schemas.validate("sensor_ranges", msg)


STREAM_HZ = 25   # the edge publishes sensor frames at 25 Hz: without them the console calls the link lost


class Robotside:
    """A zenoh session standing in for the edge: publishes telemetry, collects what the console sends.
    With stream, it keeps publishing sensor/corridor at STREAM_HZ as an edge does (the page does not
    show it; the console's link health counts it), until pause_stream() or close()."""

    def __init__(self, robot: str = "hex1", edge_token: bool = False, stream: bool = False):
        self.robot = robot
        self.session = open_session()  # first on the private hub port: the hub
        # the edge's liveliness token, as the real edge holds it (the page shows the mode only while it is there)
        self.token = (self.session.liveliness().declare_token(schemas.key("alive", robot, role="edge", id="robotside"))
                      if edge_token else None)
        self.got: dict[str, queue.SimpleQueue] = {n: queue.SimpleQueue() for n in
                                                  ("cmd_walk", "mode_set", "cmd_neutral", "cmd_servo_speed", "cmd_stop",
                                                   "cmd_obstacle_gait")}
        self._subs = [self.session.declare_subscriber(schemas.key(n, robot), self._collect(n)) for n in self.got]
        self.streaming = threading.Event()
        self._closing = threading.Event()
        self._stream = threading.Thread(target=self._keep_streaming, daemon=True) if stream else None
        if stream:
            self.streaming.set()
            self._stream.start()

    def _keep_streaming(self) -> None:
        seq = 0
        while not self._closing.wait(1 / STREAM_HZ):
            if self.streaming.is_set():
                self.put("sensor_corridor", {"stamp_ns": 1, "seq": seq, "lidar": 1.0, "down": 0.1, "left": 0.3, "right": 0.3})
                seq += 1

    def _collect(self, name):
        return lambda s: self.got[name].put(json.loads(s.payload.to_bytes()))

    def put(self, name: str, msg: dict) -> None:
        self.put_raw(name, schemas.canonical_json(msg))

    def put_raw(self, name: str, payload: bytes) -> None:
        # BLOCK: a flood from the test must reach the console whole (zenoh's default drops when its queue is full)
        self.session.put(schemas.key(name, self.robot), payload, congestion_control=zenoh.CongestionControl.BLOCK)

    def next(self, name: str, timeout: float = 5.0) -> dict:
        try:
            return self.got[name].get(timeout=timeout)
        except queue.Empty:
            raise AssertionError(f"no {name} on zenoh within {timeout} s") from None

    def drain(self, name: str) -> list[dict]:
        out = []
        while True:
            try:
                out.append(self.got[name].get_nowait())
            except queue.Empty:
                return out

    def close(self) -> None:
        self._closing.set()
        if self._stream is not None:
            self._stream.join(2)
        if self.token is not None:
            self.token.undeclare()
        for s in self._subs:
            s.undeclare()
        self.session.close()


class ServedConsole:
    def __init__(self, robot: str = "hex1", maze: str | None = None, recordings: str | None = None, tokens=None,
                 run_control: str | None = None):
        self.session = open_session()
        self.console = Console(self.session, robot, maze_view(maze) if maze else None, node_id="test")
        self.server = ConsoleServer(self.console, "127.0.0.1", 0, recordings, tokens, run_control)
        self.server.start()
        self.port = self.server.server_address[1]
        self.url = self.server.url

    def post(self, body, headers: dict | None = None, path: str = "/api/command") -> tuple[int, dict]:
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=5)
        data = body if isinstance(body, bytes) else json.dumps(body).encode()
        conn.request("POST", path, data, {"Content-Type": "application/json", **(headers or {})})
        r = conn.getresponse()
        raw = r.read()
        out = (r.status, json.loads(raw) if raw else {})
        conn.close()
        return out

    def get(self, path: str, headers: dict | None = None, timeout: float = 5.0) -> tuple[int, str, bytes]:
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=timeout)
        conn.request("GET", path, headers=headers or {})
        r = conn.getresponse()
        out = (r.status, r.getheader("Content-Type"), r.read())
        conn.close()
        return out

    def state(self) -> dict:
        status, _, body = self.get("/api/state")
        assert status == 200, (status, body)
        return json.loads(body)

    def raw(self, data: bytes, timeout: float = 5.0) -> tuple[int | None, dict, bytes]:
        """Send exactly these bytes; the status, headers and body of the answer (None: the
        connection closed without one)."""
        with socket.create_connection(("127.0.0.1", self.port), timeout=timeout) as s:
            s.sendall(data)
            return read_response(s)

    def close(self) -> None:
        self.server.stop()
        self.console.close()
        self.session.close()


def read_response(s: socket.socket) -> tuple[int | None, dict, bytes]:
    """One HTTP response from a socket: (status, lower-case headers, body), (None, {}, b"") if
    the server closed the connection without answering."""
    buf = b""
    while b"\r\n\r\n" not in buf:
        chunk = s.recv(65536)
        if not chunk:
            return (None, {}, b"") if not buf else (int(buf.split()[1]), {}, b"")
        buf += chunk
    head, body = buf.split(b"\r\n\r\n", 1)
    lines = head.decode("latin-1").split("\r\n")
    headers = dict((k.strip().lower(), v.strip()) for k, v in (line.split(":", 1) for line in lines[1:]))
    length = int(headers.get("content-length", "0"))
    while len(body) < length:
        chunk = s.recv(65536)
        if not chunk:
            break
        body += chunk
    return int(lines[0].split()[1]), headers, body


class EventStream:
    """GET /api/events, parsed: each `data:` line is one JSON event."""

    def __init__(self, port: int):
        self.conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
        self.conn.request("GET", "/api/events")
        self.response = self.conn.getresponse()
        assert self.response.status == 200
        assert self.response.getheader("Content-Type") == "text/event-stream"

    def events(self, timeout: float):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            line = self.response.fp.readline()
            if not line:
                return
            if line.startswith(b"data: "):
                yield json.loads(line[6:])

    def wait_for(self, pred, timeout: float = 5.0, what: str = "event") -> dict:
        for event in self.events(timeout):
            if pred(event):
                return event
        raise AssertionError(f"no {what} on the event stream within {timeout} s")

    def close(self) -> None:
        self.response.close()   # the response holds the socket open as long as it lives
        self.conn.close()

    def __enter__(self) -> EventStream:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
