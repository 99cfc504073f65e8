"""`hexwire console`: the web ops console. A small HTTP server (stdlib) bridges zenoh and a browser:
telemetry goes to the page as Server-Sent Events (GET /api/events), commands come back as JSON
POSTs (/api/command), each turned into a schema-valid message with source "console" before it is
published, or refused with the reason. Zenoh callbacks only enqueue; one pump thread decodes every
sample (hexwire.payload against the key's schema), counts what it refuses and fans the rest out to
the open event streams, rate-limiting the fast ones for the page.

The server answers only requests made to it by its own name (Host) and, when a browser says where
a request comes from (Origin, Sec-Fetch-Site), only its own pages: another web page cannot drive
the robot, and a DNS-rebound name cannot read it. Bodies have a hard limit that no Content-Length
can talk around, every request must arrive whole within REQUEST_DEADLINE_S, and the number of
connections and of event streams is capped."""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import queue
import re
import select
import signal
import socket
import threading
import time
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

from hexwire import payload, schemas
from hexwire.refusals import Refusals
from hexwire.sim.maze import load
from hexwire.stopflag import StopFlag
from hexwire.usage import fail
from hexwire.zsession import open_session

log = logging.getLogger("hexwire.ops")

WEB_DIR = Path(__file__).resolve().parent / "web"
STATIC_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
                ".css": "text/css; charset=utf-8", ".svg": "image/svg+xml"}
SUBSCRIBED = ("sensor_ranges", "sensor_corridor", "mode", "cmd_walk", "brain_decision", "brain_regulation",
              "edge_stats", "motor_status", "motor_debug", "sim_truth")
# Fast streams reach the page at most every RATE_LIMIT_S (the latest sample wins); the others
# (decisions, debug text, mode changes, stats) are events and all of them go through.
RATE_LIMITED = frozenset({"sensor_ranges", "sensor_corridor", "cmd_walk", "brain_regulation", "motor_status", "sim_truth"})
RATE_LIMIT_S = 0.04
COMMANDS = {"walk": "cmd_walk", "mode": "mode_set", "neutral": "cmd_neutral", "servo_speed": "cmd_servo_speed",
            "stop": "cmd_stop"}
SET_BY_SERVER = ("stamp_ns", "seq", "source")
MAX_BODY = 16 * 1024           # bytes of a command body; a longer one is refused unread (413)
CLIENT_QUEUE = 1000
INBOX_MAX = 20_000             # samples waiting for the pump; beyond, new ones are dropped and counted
PING_S = 2.0
GONE_CHECK_S = 0.25
REQUEST_TIMEOUT_S = 5.0        # any one read or write on a connection (an idle keep-alive ends too)
REQUEST_DEADLINE_S = 10.0      # a request line, its headers and its body arrive within this, or the connection is cut
MAX_CONNECTIONS = 64           # open connections at once; more are answered 503 and closed
MAX_EVENT_STREAMS = 16         # open /api/events streams at once; more are answered 503
UNEXPECTED = "unexpected"      # the refusal reason of a sample the pump failed on in a way it did not foresee
_LENGTH = re.compile(r"[0-9]{1,9}")
_JSON_TYPE = re.compile(r"application/json\s*(;.*)?", re.IGNORECASE)


class CommandError(ValueError):
    """A command from the page that cannot become a message; the text says why."""


def parse_request(body: bytes) -> dict:
    """The JSON object of a POST body, read as every zenoh payload is (hexwire.payload: NaN,
    Infinity, 1e400, huge integers, duplicate fields and deep nesting refused)."""
    try:
        request = payload.parse(body)
    except payload.PayloadError as exc:
        raise CommandError(f"the command is not JSON hexwire accepts ({exc.reason}): {exc.detail}") from None
    if not isinstance(request, dict):
        raise CommandError(f"the command must be a JSON object, not {type(request).__name__}")
    return request


def build_command(request: dict, seq: int, stamp_ns: int) -> tuple[str, dict]:
    """A page command {"kind": "walk", "x": .., "y": .., "rotation": ..} (or "mode" with "auto",
    "neutral", "servo_speed" with "speed", "stop" with "engaged") -> (key-table name, validated
    message). Raises CommandError or schemas.MessageError naming what is wrong."""
    kind = request.get("kind")
    if not isinstance(kind, str) or kind not in COMMANDS:
        raise CommandError(f"unknown command kind {kind!r}: expected one of {', '.join(COMMANDS)}")
    name = COMMANDS[kind]
    fields = {k: v for k, v in request.items() if k != "kind"}
    for f in SET_BY_SERVER:
        if f in fields:
            raise CommandError(f"{name}: field '{f}': is set by the console server, not by the page")
    return name, schemas.validate(name, {"stamp_ns": stamp_ns, "seq": seq, **fields, "source": "console"})


def maze_view(path: str) -> dict:
    """The maze as the page draws it: walls as segments in metres (origin south-west, y north)."""

    m = load(path)
    return {"name": m.name, "tile": m.tile, "width": m.width, "height": m.height,
            "segments": [list(s) for s in m.segments], "start": list(m.cell_centre(*m.start)),
            "start_heading": m.start_heading}


class EventHub:
    """Fans samples out to the event-stream clients. Every client gets a snapshot of the latest
    message of each kind when it joins, then the stream. Every sample is decoded against its
    key's schema; a refused one is counted by key and reason (`refusals`), logged at most every
    few seconds per key and reason, and goes no further. Nothing a sample holds can stop the pump:
    what fails unforeseen is counted too (reason "unexpected"), with its traceback in the log."""

    def __init__(self, rate_limit_s: float = RATE_LIMIT_S, max_streams: int = MAX_EVENT_STREAMS):
        self.inbox: queue.Queue = queue.Queue(INBOX_MAX)
        self.rate_limit_s = rate_limit_s
        self.max_streams = max_streams
        self.latest: dict[str, dict] = {}
        self.alive: dict[str, set[str]] = {}
        self.refusals = Refusals()
        self.handled = 0
        self._clients: set[queue.Queue] = set()
        self._lock = threading.Lock()   # latest, alive, refusals, clients: the pump writes, HTTP threads read
        self._pending: dict[str, dict] = {}
        self._sent_at: dict[str, float] = {}

    # zenoh threads: enqueue only
    def on_sample(self, name: str):
        def callback(sample) -> None:
            size = len(sample.payload)
            if size > payload.MAX_BYTES:  # not even copied: the pump only counts it
                self._enqueue(name, ("too_large", name, size))
            else:
                self._enqueue(name, ("msg", name, sample.payload.to_bytes()))
        return callback

    def on_alive(self, sample) -> None:
        import zenoh  # noqa: PLC0415

        self._enqueue("alive", ("alive", str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT))

    def _enqueue(self, name: str, item: tuple) -> None:
        try:
            self.inbox.put_nowait(item)
        except queue.Full:  # a flood faster than the pump: the newest are dropped, and counted
            self.refuse(name, "inbox_full", f"{INBOX_MAX} samples already wait for the pump")

    def refuse(self, name: str, reason: str, detail: str, exc_info: bool = False) -> None:
        with self._lock:
            line = self.refusals.refuse(name, reason, detail, time.monotonic_ns())
        if line:
            log.warning("%s", line, exc_info=exc_info)

    # the pump thread
    def pump(self, stop: threading.Event) -> None:
        while not stop.is_set():
            try:
                now = time.monotonic()
                waits = [self._sent_at[n] + self.rate_limit_s - now for n in self._pending]
                try:
                    item = self.inbox.get(timeout=max(0.0, min(waits, default=0.25)))
                except queue.Empty:
                    item = None
                if item is not None:
                    self.handle(item)
                self.flush(time.monotonic())
            except Exception as exc:  # noqa: BLE001 - handle() catches per sample; this keeps the pump up whatever else fails
                self.refuse("pump", UNEXPECTED, f"{type(exc).__name__}: {exc}", exc_info=True)
                self._pending.clear()

    def handle(self, item: tuple) -> None:
        """One inbox item; never raises (a failure is counted against the item's key)."""
        name = "alive" if item[0] == "alive" else item[1]
        try:
            self._handle(item)
            self.handled += 1
        except Exception as exc:  # noqa: BLE001 - one sample must never stop the pump
            self.refuse(name, UNEXPECTED, f"{type(exc).__name__}: {exc}", exc_info=True)

    def _handle(self, item: tuple) -> None:
        kind, name = item[0], item[1]
        if kind == "alive":
            parts = name.split("/")
            if len(parts) != 5:
                return self.refuse("alive", "not_a_token", f"{name[:120]}: not hex/<r>/alive/<role>/<id>")
            with self._lock:
                ids = self.alive.setdefault(parts[3], set())
                (ids.add if item[2] else ids.discard)(parts[4])
            return self.broadcast({"type": "alive", "alive": self.alive_view()})
        if kind == "too_large":
            return self.refuse(name, "too_large", f"{item[2]} bytes (at most {payload.MAX_BYTES})")
        try:
            msg = payload.decode(name, item[2])
        except schemas.MessageError as exc:
            return self.refuse(name, exc.code, str(exc))
        with self._lock:
            self.latest[name] = msg
        if name in RATE_LIMITED:
            self._pending[name] = msg
            self._sent_at.setdefault(name, -math.inf)
        else:
            self.broadcast({"type": "msg", "name": name, "msg": msg})

    def flush(self, now: float) -> None:
        for name in [n for n in self._pending if now - self._sent_at[n] >= self.rate_limit_s]:
            self._sent_at[name] = now
            self.broadcast({"type": "msg", "name": name, "msg": self._pending.pop(name)})

    def alive_view(self) -> dict[str, list[str]]:
        with self._lock:
            return {role: sorted(ids) for role, ids in sorted(self.alive.items()) if ids}

    def snapshot(self) -> dict:
        """What /api/state shows of the hub, taken under the lock (the pump keeps writing)."""
        with self._lock:
            return {"clients": len(self._clients), "latest": dict(self.latest),
                    "refused": self.refusals.as_dict(), "handled": self.handled}

    def broadcast(self, event: dict) -> None:
        text = _event_text(event)
        with self._lock:
            clients = list(self._clients)
        for q in clients:
            try:
                q.put_nowait(text)
            except queue.Full:  # a stalled page: it loses its oldest events, never the newest
                try:
                    q.get_nowait()
                except queue.Empty:
                    pass
                q.put_nowait(text)

    def join(self) -> queue.Queue | None:
        """A new client's queue, primed with the snapshot; None when MAX_EVENT_STREAMS are open."""
        q: queue.Queue = queue.Queue(CLIENT_QUEUE)
        q.put_nowait(_event_text({"type": "alive", "alive": self.alive_view()}))
        with self._lock:
            if len(self._clients) >= self.max_streams:
                return None
            for name, msg in sorted(self.latest.items()):
                q.put_nowait(_event_text({"type": "msg", "name": name, "msg": msg}))
            self._clients.add(q)
        return q

    def leave(self, q: queue.Queue) -> int:
        """Returns how many clients are left."""
        with self._lock:
            self._clients.discard(q)
            return len(self._clients)

    @property
    def client_count(self) -> int:
        with self._lock:
            return len(self._clients)


def _event_text(event: dict) -> str:
    """One event as a single line of ASCII JSON (newlines and every non-ASCII character escaped,
    so it fits an SSE `data:` line)."""
    return json.dumps(event, separators=(",", ":"), allow_nan=False)


class Console:
    """The zenoh side: subscriptions into the hub, validated command publishing, a liveliness
    token hex/<r>/alive/console/<id> (the edge stops the robot when the commanding console goes)."""

    def __init__(self, session, robot: str = "hex1", maze: dict | None = None, node_id: str | None = None):
        import zenoh  # noqa: PLC0415

        self.session = session
        self.robot = robot
        self.maze = maze
        self.node_id = node_id or str(session.zid())
        self.hub = EventHub()
        self._declared = [session.declare_subscriber(schemas.key(n, robot), self.hub.on_sample(n)) for n in SUBSCRIBED]
        self._declared.append(session.liveliness().declare_subscriber(
            schemas.key("alive", robot, role="*", id="*"), self.hub.on_alive, history=True))
        self._publishers = {n: session.declare_publisher(schemas.key(n, robot), encoding=zenoh.Encoding.APPLICATION_JSON)
                            for n in COMMANDS.values()}
        self._token = session.liveliness().declare_token(schemas.key("alive", robot, role="console", id=self.node_id))
        self._lock = threading.Lock()
        self._seq = dict.fromkeys(COMMANDS.values(), 0)
        self.last_walk: dict | None = None
        self._stop = threading.Event()
        self._pump = threading.Thread(target=self.hub.pump, args=(self._stop,), name="console-pump", daemon=True)
        self._pump.start()

    def command(self, request: dict) -> tuple[str, dict]:
        """Build, validate and publish one page command; raises CommandError or MessageError."""
        with self._lock:
            kind = request.get("kind")
            seq = self._seq.get(COMMANDS.get(kind) if isinstance(kind, str) else None, 0)
            name, msg = build_command(request, seq, time.monotonic_ns())
            self._publishers[name].put(schemas.canonical_json(msg))
            self._seq[name] += 1
            if name == "cmd_walk":
                self.last_walk = msg
        if name == "cmd_stop":
            log.warning("published the Stop %s (cmd_stop seq %d)", "engaged" if msg["engaged"] else "release", msg["seq"])
        return name, msg

    def stop_if_moving(self, why: str) -> bool:
        """Publish a stop walk if the last walk this console sent was not one."""
        walk = self.last_walk
        if walk is None or (walk["x"], walk["y"], walk["rotation"]) == (0, 0, 0):
            return False
        self.command({"kind": "walk", "x": 0, "y": 0, "rotation": 0})
        log.info("sent a stop: %s", why)
        return True

    def state(self) -> dict:
        """/api/state: the robot, the nodes alive, the latest message of each kind, and the
        samples refused by key and reason ("sensor_ranges.non_finite": 3)."""
        return {"robot": self.robot, "node_id": self.node_id, "maze": self.maze is not None,
                "alive": self.hub.alive_view(), "pump": self._pump.is_alive(), **self.hub.snapshot()}

    def close(self) -> None:
        try:
            self.stop_if_moving("the console is shutting down")
        finally:
            self._stop.set()
            self._pump.join(2)
            self._token.undeclare()
            for d in self._declared:
                d.undeclare()
            for p in self._publishers.values():
                p.undeclare()


class Refused(Exception):
    """An HTTP request refused before it reaches the console: status and the reason for the body."""

    def __init__(self, status: HTTPStatus, reason: str):
        self.status = status
        self.reason = reason
        super().__init__(reason)


def _hostport(value: str) -> tuple[str, int] | None:
    """"127.0.0.1:8470" -> ("127.0.0.1", 8470), "[::1]:80" -> ("[::1]", 80), "localhost" -> ("localhost", 80);
    None for anything else."""
    m = re.fullmatch(r"(\[[0-9a-fA-F:.]+\]|[A-Za-z0-9.-]+)(?::([0-9]{1,5}))?", value.strip())
    if not m:
        return None
    return m[1].lower().rstrip("."), int(m[2]) if m[2] else 80


class _Handler(BaseHTTPRequestHandler):
    server: ConsoleServer
    protocol_version = "HTTP/1.1"
    timeout = REQUEST_TIMEOUT_S  # per read or write (StreamRequestHandler sets it on the socket)

    def log_message(self, fmt, *args) -> None:
        log.debug("%s %s", self.address_string(), fmt % args)

    def handle_one_request(self) -> None:
        # The request (line, headers, body) must be in within REQUEST_DEADLINE_S, however slowly
        # it trickles in: the server cuts connections that take longer (a slowloris client).
        self.server.watch(self.connection)
        try:
            super().handle_one_request()
        finally:
            self.server.unwatch(self.connection)

    def _send(self, status: int, body: bytes, ctype: str, extra: dict | None = None) -> None:
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        for k, v in (extra or {}).items():
            self.send_header(k, v)
        if self.close_connection:
            self.send_header("Connection", "close")
        self.end_headers()
        self.wfile.write(body)

    def _json(self, status: int, obj) -> None:
        self._send(status, json.dumps(obj, separators=(",", ":"), allow_nan=False).encode(), "application/json")

    def _refuse(self, exc: Refused) -> None:
        log.warning("refused %s %s from %s: %d %s", self.command, self.path[:120], self.address_string(),
                    exc.status, exc.reason)
        try:
            self._json(exc.status, {"error": exc.reason})
        except OSError:  # the connection is gone already (cut by the deadline, or the client left)
            pass

    def _check_caller(self) -> None:
        """Only requests to the console by its own name, and from its own pages when a browser
        says where they come from. Raises Refused (403)."""
        hosts = self.headers.get_all("Host") or []
        if len(hosts) != 1:
            raise Refused(HTTPStatus.FORBIDDEN, f"a request needs exactly one Host header, not {len(hosts)}")
        if _hostport(hosts[0]) not in self.server.served:
            raise Refused(HTTPStatus.FORBIDDEN, f"Host {hosts[0][:100]!r} is not an address this console serves "
                          f"({', '.join(self.server.origins)}): a page on another name (DNS rebinding) gets nothing")
        origins = self.headers.get_all("Origin") or []
        if len(origins) > 1 or (origins and origins[0].strip().lower() not in self.server.origins):
            raise Refused(HTTPStatus.FORBIDDEN, f"Origin {', '.join(origins)[:100]!r} is not this console "
                          f"({', '.join(self.server.origins)}): only the console's own page may use it")
        site = self.headers.get("Sec-Fetch-Site")
        if self.command == "GET" and self.headers.get("Sec-Fetch-Mode") == "navigate":
            return  # a link to the console from elsewhere opens it (it cannot be framed, and a GET changes nothing)
        if site is not None and site not in ("same-origin", "none"):
            raise Refused(HTTPStatus.FORBIDDEN, f"Sec-Fetch-Site {site[:40]!r}: only the console's own page may use it")

    def _read_body(self) -> bytes:
        """The request body, at most MAX_BODY bytes, never read beyond its declared length.
        Raises Refused (400, 411, 413, 415); a refused body is left unread and the connection closed."""
        if self.headers.get_all("Transfer-Encoding"):
            raise Refused(HTTPStatus.LENGTH_REQUIRED, "Transfer-Encoding (chunked) bodies are not accepted: "
                          "send the command with a Content-Length")
        lengths = self.headers.get_all("Content-Length") or []
        if not lengths:
            raise Refused(HTTPStatus.LENGTH_REQUIRED, "a command needs a Content-Length header")
        if len(lengths) > 1:
            raise Refused(HTTPStatus.BAD_REQUEST, f"{len(lengths)} Content-Length headers: send one")
        text = lengths[0].strip()
        if not _LENGTH.fullmatch(text):
            raise Refused(HTTPStatus.BAD_REQUEST, f"Content-Length {text[:30]!r} is not a byte count "
                          f"(digits only, at most {MAX_BODY})")
        length = int(text)
        if length > MAX_BODY:
            raise Refused(HTTPStatus.REQUEST_ENTITY_TOO_LARGE, f"a command is at most {MAX_BODY} bytes, "
                          f"this one says {length}")
        ctype = self.headers.get("Content-Type", "")
        if not _JSON_TYPE.fullmatch(ctype.strip()):
            raise Refused(HTTPStatus.UNSUPPORTED_MEDIA_TYPE, f"a command is sent as application/json, "
                          f"not {ctype[:60]!r}")
        body = self.rfile.read(length)
        if len(body) != length:
            raise Refused(HTTPStatus.BAD_REQUEST, f"the body ended after {len(body)} of its {length} bytes")
        return body

    def _guarded(self, serve) -> None:
        """Run one request's handler: the caller checked, a refusal answered with its reason, and
        anything unforeseen answered 500 (never a connection closed without an answer)."""
        try:
            self._check_caller()
            serve()
        except Refused as exc:
            self.close_connection = True  # a refused request may leave its body unread
            self._refuse(exc)
        except (BrokenPipeError, ConnectionResetError, TimeoutError):
            self.close_connection = True
        except Exception as exc:  # noqa: BLE001 - the server must answer every request
            log.exception("%s %s failed", self.command, self.path[:120])
            self.close_connection = True
            try:
                self._json(HTTPStatus.INTERNAL_SERVER_ERROR, {"error": f"internal error: {type(exc).__name__}: {exc}"})
            except OSError:
                pass

    def do_GET(self) -> None:  # noqa: N802 - the stdlib's naming
        self._guarded(self._get)

    def do_POST(self) -> None:  # noqa: N802
        self._guarded(self._post)

    def _get(self) -> None:
        self.server.unwatch(self.connection)  # the request is in; an event stream may last for hours
        path = self.path.split("?", 1)[0]
        console = self.server.console
        if path == "/api/events":
            return self._events()
        if path == "/api/state":
            return self._json(HTTPStatus.OK, console.state())
        if path == "/api/maze":
            if console.maze is None:
                return self._json(HTTPStatus.NOT_FOUND, {"error": "no maze: start the console with --maze FILE"})
            return self._json(HTTPStatus.OK, console.maze)
        name = "index.html" if path == "/" else path.lstrip("/")
        file = self.server.static.get(name)
        if file is None:
            return self._json(HTTPStatus.NOT_FOUND, {"error": f"{path[:120]}: no such page"})
        self._send(HTTPStatus.OK, file.read_bytes(), STATIC_TYPES[file.suffix], PAGE_HEADERS)

    def _post(self) -> None:
        if self.path != "/api/command":
            raise Refused(HTTPStatus.NOT_FOUND, f"{self.path[:120]}: nothing to POST to here")
        body = self._read_body()
        self.server.unwatch(self.connection)
        try:
            name, msg = self.server.console.command(parse_request(body))
        except (CommandError, schemas.MessageError) as exc:
            log.warning("refused a command from %s: %s", self.address_string(), exc)
            return self._json(HTTPStatus.BAD_REQUEST, {"error": str(exc)})
        self._json(HTTPStatus.OK, {"ok": True, "name": name, "message": msg})

    def _page_gone(self) -> bool:
        """The page closed its end (an EventSource never sends anything after its request)."""
        readable, _, _ = select.select([self.connection], [], [], 0)
        try:
            return bool(readable) and self.connection.recv(1, socket.MSG_PEEK) == b""
        except OSError:
            return True

    def _events(self) -> None:
        console = self.server.console
        q = console.hub.join()
        if q is None:
            raise Refused(HTTPStatus.SERVICE_UNAVAILABLE, f"{console.hub.max_streams} event streams are open already: "
                          "close a console page first")
        self.close_connection = True
        try:
            self.send_response(HTTPStatus.OK)
            self.send_header("Content-Type", "text/event-stream")
            self.send_header("Cache-Control", "no-store")
            self.send_header("Connection", "close")
            self.end_headers()
            self.wfile.write(b"retry: 1000\n\n")
            last_write = time.monotonic()
            while not self.server.stopping.is_set():
                try:
                    chunk = f"data: {q.get(timeout=GONE_CHECK_S)}\n\n"
                except queue.Empty:
                    if self._page_gone():
                        break
                    if time.monotonic() - last_write < PING_S:
                        continue
                    chunk = ": ping\n\n"
                self.wfile.write(chunk.encode())  # a page that stops reading times out here (REQUEST_TIMEOUT_S)
                self.wfile.flush()
                last_write = time.monotonic()
        except OSError:  # the page went away, or stalled longer than the write timeout
            pass
        finally:
            if console.hub.leave(q) == 0:
                console.stop_if_moving("the last console page went away")


# The page may not be framed by another site (a click on Auto through an invisible frame) and
# loads nothing but itself.
PAGE_HEADERS = {"Content-Security-Policy": "default-src 'self'; style-src 'self' 'unsafe-inline'; "
                "frame-ancestors 'none'; base-uri 'none'; form-action 'none'",
                "X-Frame-Options": "DENY", "Referrer-Policy": "no-referrer"}
WILDCARD = ("0.0.0.0", "::", "")
_BUSY_BODY = json.dumps({"error": f"{MAX_CONNECTIONS} connections to the console are open already"}).encode()
_BUSY = (b"HTTP/1.1 503 Service Unavailable\r\nContent-Type: application/json\r\nConnection: close\r\n"
         b"Content-Length: %d\r\n\r\n%s" % (len(_BUSY_BODY), _BUSY_BODY))


class ConsoleServer(ThreadingHTTPServer):
    daemon_threads = True
    allow_reuse_address = True
    request_queue_size = 32

    def __init__(self, console: Console, host: str = "127.0.0.1", port: int = 8470):
        self.console = console
        self.stopping = threading.Event()
        self.static = {p.name: p for p in WEB_DIR.iterdir() if p.suffix in STATIC_TYPES}
        self._watched: dict[socket.socket, float] = {}
        self._open = 0
        self._conn_lock = threading.Lock()
        super().__init__((host, port), _Handler)
        self.served, self.origins = self._names(host, self.server_address[1])

    @staticmethod
    def _names(host: str, port: int) -> tuple[set[tuple[str, int]], tuple[str, ...]]:
        """The (host, port) pairs a Host header may name, and the Origins of the console's own
        page: loopback by name and address, the bound address, and for a wildcard bind the
        machine's name and addresses."""
        names = ["127.0.0.1", "localhost", "[::1]"]
        if host in WILDCARD:
            names.append(socket.gethostname())
            try:
                names += [info[4][0] for info in socket.getaddrinfo(socket.gethostname(), None, socket.AF_INET)]
            except OSError:
                pass
        else:
            names.append(host)
        names = list(dict.fromkeys(n.lower() for n in names))
        origins = [f"http://{n}:{port}" for n in names] + ([f"http://{n}" for n in names] if port == 80 else [])
        return {(n, port) for n in names}, tuple(origins)

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        return f"http://{host}:{port}/"

    # ---- connection limits ---------------------------------------------------------------------
    def process_request(self, request, client_address) -> None:
        with self._conn_lock:
            full = self._open >= MAX_CONNECTIONS
            if not full:
                self._open += 1
        if full:
            log.warning("refused a connection from %s: %d are open already", client_address[0], MAX_CONNECTIONS)
            try:
                request.setblocking(False)  # never wait for this client
                request.send(_BUSY)
            except OSError:
                pass
            self.shutdown_request(request)
            return
        super().process_request(request, client_address)

    def process_request_thread(self, request, client_address) -> None:
        try:
            super().process_request_thread(request, client_address)
        finally:
            with self._conn_lock:
                self._open -= 1

    def watch(self, conn: socket.socket) -> None:
        with self._conn_lock:
            self._watched[conn] = time.monotonic() + REQUEST_DEADLINE_S

    def unwatch(self, conn: socket.socket) -> None:
        with self._conn_lock:
            self._watched.pop(conn, None)

    def service_actions(self) -> None:
        """Every poll of serve_forever: cut the connections whose request is overdue."""
        now = time.monotonic()
        with self._conn_lock:
            late = [c for c, deadline in self._watched.items() if now > deadline]
            for c in late:
                del self._watched[c]
        for c in late:
            log.warning("cut a connection: its request was not in within %g s", REQUEST_DEADLINE_S)
            try:
                c.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass

    def start(self) -> threading.Thread:
        t = threading.Thread(target=self.serve_forever, kwargs={"poll_interval": 0.1}, name="console-http", daemon=True)
        t.start()
        return t

    def stop(self) -> None:
        self.stopping.set()
        self.shutdown()
        self.server_close()


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("console", help="the web ops console: steer the robot, watch telemetry, switch modes",
                       description="A web page (served on loopback by default) that shows the robot live and "
                       "sends walk, mode, neutral and servo-speed commands (source \"console\").")
    p.add_argument("--robot", default="hex1", metavar="ID", help="robot id (default hex1)")
    p.add_argument("--port", type=int, default=8470, metavar="N", help="HTTP port (default 8470; 0 = any free one)")
    p.add_argument("--host", metavar="ADDR", default="127.0.0.1", help="address to serve on (default 127.0.0.1; the page has no "
                   "login, so anyone who reaches it can drive the robot)")
    p.add_argument("--maze", metavar="FILE", help="maze file to draw under the simulator's truth pose")
    p.add_argument("--zenoh-config", metavar="FILE", help="a zenoh config file (default: peer mode, loopback only)")
    p.add_argument("--node-id", metavar="ID", help="id in the liveliness token hex/<r>/alive/console/<id> (default: the process id)")
    p.set_defaults(run=run_console)




def run_console(args) -> int:

    logging.basicConfig(level=logging.INFO, format="%(asctime)s console %(levelname)s %(message)s")
    try:
        schemas.key("alive", args.robot, role="console", id="x")
    except ValueError as exc:
        return fail("console", str(exc))
    if not 0 <= args.port <= 65535:
        return fail("console", f"--port {args.port}: not a TCP port (0..65535)")
    maze = None
    if args.maze:
        try:
            maze = maze_view(args.maze)
        except (OSError, ValueError) as exc:  # MazeError is a ValueError with file:line:column
            return fail("console", f"--maze: {exc}")
    try:
        session = open_session(args.zenoh_config)
    except Exception as exc:  # ZenohSessionError names the cause; zenoh's own errors too
        return fail("console", f"cannot start the zenoh session: {exc}")
    console = Console(session, args.robot, maze, args.node_id or str(os.getpid()))
    try:
        server = ConsoleServer(console, args.host, args.port)
    except OSError as exc:
        console.close()
        session.close()
        return fail("console", f"cannot serve on {args.host}:{args.port}: {exc.strerror or exc}")
    if args.host not in ("127.0.0.1", "localhost", "::1"):
        log.warning("serving on %s: anyone who reaches this address can drive the robot", args.host)
    done = StopFlag()
    for s in (signal.SIGTERM, signal.SIGINT):
        signal.signal(s, done.set)
    server.start()
    print(f"hexwire console: {server.url}", flush=True)
    try:
        done.wait()
    finally:
        server.stop()
        console.close()
        session.close()
    return 0
