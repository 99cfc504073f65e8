"""The web ops console's HTTP side. A small HTTP server (stdlib) bridges zenoh and a browser:
telemetry goes to the page as Server-Sent Events (GET /api/events), commands come back as JSON
POSTs (/api/command), each turned into a schema-valid message with source "console" before it is
published, or refused with the reason (commands.py). The event hub (hub.py) fans the telemetry out
to the open event streams.

The server answers only requests made to it by its own name (Host) and, when a browser says where
a request comes from (Origin, Sec-Fetch-Site), only its own pages: another web page cannot drive
the robot, and a DNS-rebound name cannot read it. Bodies have a hard limit that no Content-Length
can talk around, every request must arrive whole within REQUEST_DEADLINE_S, and the number of
connections and of event streams is capped.

Served beyond loopback, every request needs a token (auth.py): the operator's drives, the
viewer's only watches (every POST refuses it). Under `hexwire run` the console asks the
supervisor for a robot's new run over --run-control (runcontrol.py)."""

from __future__ import annotations

import json
import logging
import queue
import re
import select
import socket
import threading
import time
import urllib.parse
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

from hexwire import payload, schemas
from hexwire.ops.console import auth
from hexwire.ops.console.commands import COMMANDS, MAX_BODY, CommandError, build_command, parse_request
from hexwire.ops.console.hub import SUBSCRIBED, EventHub
from hexwire.ops.console.params import ParamsAnalysis, ParamsError, build_change, gains_of, params_fields
from hexwire.ops.console.replay_view import Recordings, ReplayError
from hexwire.ops.console.runcontrol import RunControlError, ask
from hexwire.zsession import timed_out

log = logging.getLogger("hexwire.ops")

WEB_DIR = Path(__file__).resolve().parent / "web"
STATIC_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
                ".css": "text/css; charset=utf-8", ".svg": "image/svg+xml", ".txt": "text/plain; charset=utf-8"}
PING_S = 2.0
GONE_CHECK_S = 0.25
REQUEST_TIMEOUT_S = 5.0        # any one read or write on a connection (an idle keep-alive ends too)
REQUEST_DEADLINE_S = 10.0      # a request line, its headers and its body arrive within this, or the connection is cut
MAX_CONNECTIONS = 64           # open connections at once; more are answered 503 and closed
PARAMS_TIMEOUT_S = 2.0        # a query on the brain's params/brain
RTT_EVERY_S = 1.0             # the round trip to the robot side is measured this often
RTT_TIMEOUT_S = 1.0
_ROBOT_ID = re.compile(r"[a-z0-9-]{1,32}")
_LENGTH = re.compile(r"[0-9]{1,9}")
_JSON_TYPE = re.compile(r"application/json\s*(;.*)?", re.IGNORECASE)


class DroppedByEdge(CommandError):
    """A command the edge would drop in the mode in force (a console servo speed or obstacle gait in
    auto, an obstacle gait while the Stop is engaged): refused here, so the page never shows it as sent."""


class Console:
    """The zenoh side: subscriptions into the hub, validated command publishing, a liveliness
    token hex/<r>/alive/console/<id> (the edge stops the robot when the commanding console goes),
    and the round trip of a query to the robot side, measured every RTT_EVERY_S."""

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
        self._params_seq = 0
        self.analysis = ParamsAnalysis()
        self.gains_in_force: dict | None = None   # as the last answer on params/brain had them (the prober)
        self.last_walk: dict | None = None
        self._stop = threading.Event()
        self._pump = threading.Thread(target=self.hub.pump, args=(self._stop,), name="console-pump", daemon=True)
        self._pump.start()
        self._prober = threading.Thread(target=self._probe_rtt, name="console-rtt", daemon=True)
        self._prober.start()

    def _probe_rtt(self) -> None:
        """The round trip of a get on params/brain, the one queryable of the robot side: a liveliness
        get is answered from the console's own table (0.01 ms on loopback) and says nothing of the link.
        Its answer is the parameters in force: when their gains change (another console, `hexwire
        tune suggest --apply`, a restarted brain) the pages are told, and analyse them again."""
        key = schemas.key("params_brain", self.robot)
        while not self._stop.wait(RTT_EVERY_S):
            start = time.monotonic()
            rtt, error = None, f"no answer to a get on {key} within {RTT_TIMEOUT_S:g} s"
            try:
                for reply in self.session.get(key, timeout=RTT_TIMEOUT_S):
                    rtt, error = time.monotonic() - start, ""
                    if reply.ok is not None:
                        self._saw_params(reply.ok.payload.to_bytes())
                    break
            except Exception as exc:  # noqa: BLE001 - a closed session at shutdown, zenoh's own errors
                error = f"the get on {key} failed: {exc}"
            self.hub.link.rtt(time.monotonic(), rtt, "the brain (params/brain)", error)

    def _saw_params(self, data: bytes) -> None:
        try:  # whatever answered is read like any payload, against the schema
            gains = gains_of(payload.decode("params_brain", data))
        except schemas.MessageError as exc:
            return self.hub.refuse("params_brain", exc.code, str(exc))
        if gains != self.gains_in_force:
            self.gains_in_force = gains
            self.hub.broadcast({"type": "gains", "gains": gains})

    def _check_edge_takes(self, kind) -> None:
        mode = self.hub.latest.get("mode") or {}
        if kind == "servo_speed" and mode.get("auto") is True:
            raise DroppedByEdge("cmd_servo_speed: in auto mode the brain owns the servo speed and the edge drops a "
                                "console's: switch to Manual to set it")
        if kind == "obstacle_gait" and mode.get("stopped") is True:
            raise DroppedByEdge("cmd_obstacle_gait: the Stop is engaged and the edge holds the gait as it is: "
                                "release the Stop first")
        if kind == "obstacle_gait" and mode.get("auto") is True:
            raise DroppedByEdge("cmd_obstacle_gait: in auto mode the brain commands the obstacle gait and the edge "
                                "drops a console's: switch to Manual to set it")

    def _stamp(self, kind, request: dict) -> int:
        """The edge's clock now as estimated from its samples (edgeclock.py): the edge judges a walk's
        freshness by it (and an obstacle gait's). Before any edge sample, a moving walk or an obstacle
        gait cannot be stamped and is refused; the other commands (a Stop above all) go out with this
        machine's clock."""
        local = time.monotonic_ns()
        edge = self.hub.edge_clock.now(local)
        if edge is not None:
            return edge
        if kind == "walk" and any(request.get(k) not in (0, 0.0, None) for k in ("x", "y", "rotation")):
            raise CommandError("cmd_walk: no sample from the robot's edge in the last "
                               f"{self.hub.edge_clock.window_ns / 1e9:g} s, so the walk cannot carry the edge's "
                               "time and the edge would refuse it: is the robot up and reachable?")
        if kind == "obstacle_gait":  # judged by its age as a walk is, whichever way it goes
            raise CommandError("cmd_obstacle_gait: no sample from the robot's edge in the last "
                               f"{self.hub.edge_clock.window_ns / 1e9:g} s, so it cannot carry the edge's time and "
                               "the edge would refuse it: is the robot up and reachable?")
        return local

    def command(self, request: dict) -> tuple[str, dict]:
        """Build, validate and publish one page command; raises CommandError or MessageError."""
        with self._lock:
            kind = request.get("kind")
            self._check_edge_takes(kind)
            seq = self._seq.get(COMMANDS.get(kind) if isinstance(kind, str) else None, 0)
            name, msg = build_command(request, seq, self._stamp(kind, request))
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
        """/api/state: the robot, the nodes alive, the latest message of each kind, the link's
        health, and the samples refused by key and reason ("sensor_ranges.non_finite": 3)."""
        speed = schemas.load("zenoh/cmd_servo_speed.schema.json")["properties"]["speed"]
        return {"robot": self.robot, "node_id": self.node_id, "maze": self.maze is not None,
                "alive": self.hub.alive_view(), "gone": self.hub.gone_view(), "pump": self._pump.is_alive(),
                "link": self.hub.link_event(), "servo_speed_default": schemas.robot()["motor"]["servo_speed"]["default"],
                "servo_speed": {"min": speed["minimum"], "max": speed["maximum"]},
                "lidar_no_return_m": schemas.robot()["sensors"]["lidar"]["no_return_cm"] / 100, **self.hub.snapshot()}

    # ---- the brain's parameters (the queryable hex/<r>/params/brain) ----------------------------
    def _params_query(self, body: bytes | None, timeout_s: float) -> tuple[str, object]:
        """One query on params/brain: ("ok", params in force), ("refused", the brain's reason) or
        ("none", why nothing answered)."""
        key = schemas.key("params_brain", self.robot)
        kw = {"payload": body} if body is not None else {}
        for reply in self.session.get(key, timeout=timeout_s, **kw):
            if reply.ok is not None:
                try:  # whatever answered is read like any payload, against the schema
                    return "ok", payload.decode("params_brain", reply.ok.payload.to_bytes())
                except schemas.MessageError as exc:
                    return "none", f"the answer on {key} was refused: {exc}"
            if timed_out(reply):  # zenoh's own error reply: nothing answered in time
                break
            return "refused", reply.err.payload.to_bytes()[:1000].decode("utf-8", "replace")
        return "none", f"no brain answered on {key} within {timeout_s:g} s: is the brain running?"

    def params(self, timeout_s: float = PARAMS_TIMEOUT_S) -> tuple[str, object]:
        return self._params_query(None, timeout_s)

    def change_params(self, request: dict, timeout_s: float = PARAMS_TIMEOUT_S) -> tuple[str, object]:
        """Validate a page's {"change": {group: {field: value}}} and send it to the brain; raises
        ParamsError (refused by the console: the schema's reason) before anything is sent."""
        with self._lock:
            change = build_change(request, self._params_seq, time.monotonic_ns())
            self._params_seq += 1
        log.info("asking the brain to change its parameters: %s", schemas.canonical_json(change).decode())
        return self._params_query(schemas.canonical_json(change), timeout_s)

    def close(self) -> None:
        try:
            self.stop_if_moving("the console is shutting down")
        finally:
            self._stop.set()
            self._pump.join(2)
            self._prober.join(RTT_TIMEOUT_S + 1)
            self._token.undeclare()
            for d in self._declared:
                d.undeclare()
            for p in self._publishers.values():
                p.undeclare()


MAX_ROBOTS = 16                # robots one console serves pages for at once
ROBOT_ROLES = ("edge", "brain", "sim")   # a robot is live while one of these holds a token (not consoles, not the recorder)


class Station:
    """The robots this console sees (liveliness tokens on hex/*/alive/*/*) and one Console per robot
    a page has asked for, all on the first console's session. The first console's robot is the
    default; another is served once the console has seen a liveliness token of it."""

    def __init__(self, first: Console):
        self.first = first
        self.consoles: dict[str, Console] = {first.robot: first}
        self._roles: dict[str, dict[str, set[str]]] = {}   # robot -> role -> ids
        self._gone_at: dict[str, float] = {}               # robot -> when its last robot-side token went
        self._lock = threading.Lock()
        self._sub = first.session.liveliness().declare_subscriber("hex/*/alive/*/*", self._on_alive, history=True)

    def _on_alive(self, sample) -> None:  # a zenoh thread: a dict update, nothing more
        import zenoh  # noqa: PLC0415

        parts = str(sample.key_expr).split("/")
        if len(parts) != 5 or not _ROBOT_ID.fullmatch(parts[1]):
            return
        robot, role, node = parts[1], parts[3], parts[4]
        with self._lock:
            was = self._live(robot)
            ids = self._roles.setdefault(robot, {}).setdefault(role, set())
            (ids.add if sample.kind == zenoh.SampleKind.PUT else ids.discard)(node)
            if self._live(robot):
                self._gone_at.pop(robot, None)
            elif was:
                self._gone_at[robot] = time.monotonic()

    def _live(self, robot: str) -> bool:
        return any(self._roles.get(robot, {}).get(r) for r in ROBOT_ROLES)

    def robots(self) -> list[dict]:
        """Every robot seen: {"robot", "live", "roles" (alive now), "gone_s" (since it went; None while live or never live)}."""
        now = time.monotonic()
        with self._lock:
            names = sorted(set(self._roles) | {self.first.robot})
            return [{"robot": r, "live": self._live(r),
                     "roles": sorted(role for role, ids in self._roles.get(r, {}).items() if ids),
                     "gone_s": round(now - self._gone_at[r], 1) if r in self._gone_at else None} for r in names]

    def get(self, robot: str) -> Console:
        """The Console of this robot, made on first use. Raises ValueError (not a robot id) or
        LookupError (never seen, or MAX_ROBOTS served already)."""
        with self._lock:
            if robot in self.consoles:
                return self.consoles[robot]
            if not _ROBOT_ID.fullmatch(robot):
                raise ValueError(f"robot {robot[:40]!r} is not a robot id (lowercase letters, digits and '-')")
            if robot not in self._roles:
                seen = ", ".join(sorted(set(self._roles) | {self.first.robot}))
                raise LookupError(f"robot {robot!r} is not seen by this console (robots seen: {seen})")
            if len(self.consoles) >= MAX_ROBOTS:
                raise LookupError(f"this console serves {MAX_ROBOTS} robots already")
            first = self.first
            console = self.consoles[robot] = Console(first.session, robot, first.maze, first.node_id)
            log.info("serving robot %s too", robot)
            return console

    def close(self) -> None:
        """The consoles this station made (the first one is its owner's to close)."""
        self._sub.undeclare()
        for robot, console in list(self.consoles.items()):
            if console is not self.first:
                console.close()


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
        log.debug("%s %s", self.address_string(), auth.redact(fmt % args))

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
        log.warning("refused %s %s from %s: %d %s", self.command, auth.redact(self.path)[:120], self.address_string(),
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
            if self._authorize():
                serve()
        except Refused as exc:
            self.close_connection = True  # a refused request may leave its body unread
            self._refuse(exc)
        except (BrokenPipeError, ConnectionResetError, TimeoutError):
            self.close_connection = True
        except Exception as exc:  # noqa: BLE001 - the server must answer every request
            log.exception("%s %s failed", self.command, auth.redact(self.path)[:120])
            self.close_connection = True
            try:
                self._json(HTTPStatus.INTERNAL_SERVER_ERROR, {"error": f"internal error: {type(exc).__name__}: {exc}"})
            except OSError:
                pass

    def _authorize(self) -> bool:
        """Sets self.access (auth.OPERATOR, VIEWER or OPEN). With tokens, a request without a valid
        one is refused (401); a link's ?token= is turned into the cookie and the same address
        without it (303; False: answered). Every POST is a command and refuses the viewer (403)."""
        tokens = self.server.tokens
        if tokens is None:
            self.access = auth.OPEN
            return True
        path, _, query = self.path.partition("?")
        try:
            pairs = urllib.parse.parse_qsl(query, keep_blank_values=True, max_num_fields=8) if query else []
        except ValueError as exc:
            raise Refused(HTTPStatus.BAD_REQUEST, f"the query is not name=value pairs: {exc}") from None
        from_link = [v for k, v in pairs if k == "token"]
        if from_link:
            if self.command != "GET" or len(from_link) != 1 or tokens.access(from_link[0]) is None:
                raise Refused(HTTPStatus.UNAUTHORIZED, "that link's token is not this console's: use a link it "
                              "printed at its start")
            rest = urllib.parse.urlencode([(k, v) for k, v in pairs if k != "token"])
            path = path if re.fullmatch(r"/[A-Za-z0-9._/-]*", path) and not path.startswith("//") else "/"
            self.close_connection = True
            self._send(HTTPStatus.SEE_OTHER, b"", "text/plain", {"Location": path + (f"?{rest}" if rest else ""),
                                                                    "Set-Cookie": auth.set_cookie(from_link[0])})
            return False
        presented = auth.bearer_token(self.headers.get("Authorization")) or auth.cookie_token(self.headers.get_all("Cookie") or [])
        access = tokens.access(presented)
        if access is None:
            raise Refused(HTTPStatus.UNAUTHORIZED, "this console asks for a token: open the link with ?token=... that "
                          "`hexwire console` printed at its start (or send Authorization: Bearer TOKEN)")
        if self.command != "GET" and access != auth.OPERATOR:
            raise Refused(HTTPStatus.FORBIDDEN, "a read-only link: this page watches and cannot command the robot")
        self.access = access
        return True

    def do_GET(self) -> None:  # noqa: N802 - the stdlib's naming
        self._guarded(self._get)

    def do_POST(self) -> None:  # noqa: N802
        self._guarded(self._post)

    def _target(self) -> Console:
        """The console of the robot the request names (`?robot=ID`; none: the console's own robot).
        Raises Refused: 400 for a query that is not one robot=ID, 404 for a robot not seen."""
        query = self.path.partition("?")[2]
        station = self.server.station
        if not query:
            return station.first
        try:
            params = urllib.parse.parse_qs(query, keep_blank_values=True, strict_parsing=True, max_num_fields=4)
        except ValueError as exc:
            raise Refused(HTTPStatus.BAD_REQUEST, f"the query {query[:80]!r} is not name=value pairs: {exc}") from None
        extra = sorted(set(params) - {"robot"})
        if extra:
            raise Refused(HTTPStatus.BAD_REQUEST, f"query parameter {extra[0][:40]!r} is unknown: the only one is robot=ID")
        if len(params["robot"]) != 1:
            raise Refused(HTTPStatus.BAD_REQUEST, "name one robot (robot=ID once)")
        try:
            return station.get(params["robot"][0])
        except ValueError as exc:
            raise Refused(HTTPStatus.BAD_REQUEST, str(exc)) from None
        except LookupError as exc:
            raise Refused(HTTPStatus.NOT_FOUND, str(exc)) from None

    def _get(self) -> None:
        self.server.unwatch(self.connection)  # the request is in; an event stream may last for hours
        path = self.path.split("?", 1)[0]
        if path == "/api/robots":
            return self._json(HTTPStatus.OK, {"robots": self.server.station.robots(), "default": self.server.console.robot})
        if path == "/api/ping":  # the page measures its round trip to the server with it
            return self._json(HTTPStatus.OK, {"ok": True})
        if path == "/api/run":
            return self._json(HTTPStatus.OK, self._run_control({"op": "status"}))
        if path in ("/api/recordings", "/api/replay"):
            return self._replay(path)
        if path.startswith("/api/"):
            self.console = self._target()
        console = getattr(self, "console", None)
        if path == "/api/events":
            return self._events()
        if path == "/api/state":
            return self._json(HTTPStatus.OK, {**console.state(), "access": self.access,
                                              "run_control": self.server.run_control is not None})
        if path == "/api/params":
            return self._params_get()
        if path == "/api/tune":
            return self._tune()
        if path == "/api/maze":
            if console.maze is None:
                return self._json(HTTPStatus.NOT_FOUND, {"error": "no maze: start the console with --maze FILE"})
            return self._json(HTTPStatus.OK, console.maze)
        name = "index.html" if path == "/" else path.lstrip("/")
        file = self.server.static.get(name)
        if file is None:
            return self._json(HTTPStatus.NOT_FOUND, {"error": f"{path[:120]}: no such page"})
        self._send(HTTPStatus.OK, file.read_bytes(), STATIC_TYPES[file.suffix], PAGE_HEADERS)

    def _replay(self, path: str) -> None:
        """GET /api/recordings (the folder's .mcap files), GET /api/replay?file=NAME (one as a timeline)."""
        recordings = self.server.recordings
        if recordings is None:
            raise Refused(HTTPStatus.NOT_FOUND, "no recordings folder: start the console with --recordings DIR")
        query = self.path.partition("?")[2]
        if path == "/api/recordings":
            if query:
                raise Refused(HTTPStatus.BAD_REQUEST, "/api/recordings takes no query")
            return self._json(HTTPStatus.OK, {"folder": str(recordings.folder), "recordings": recordings.listing()})
        try:
            params = urllib.parse.parse_qs(query, keep_blank_values=True, strict_parsing=True, max_num_fields=2)
        except ValueError as exc:
            raise Refused(HTTPStatus.BAD_REQUEST, f"the query {query[:80]!r} is not name=value pairs: {exc}") from None
        if set(params) != {"file"} or len(params["file"]) != 1:
            raise Refused(HTTPStatus.BAD_REQUEST, "name one recording: /api/replay?file=NAME.mcap")
        try:
            doc = recordings.load(params["file"][0])
        except ReplayError as exc:
            raise Refused(HTTPStatus(exc.status), str(exc)) from None
        self._json(HTTPStatus.OK, doc)

    def _params_get(self) -> None:
        status, got = self.console.params()
        fields = params_fields()
        if status == "ok":
            return self._json(HTTPStatus.OK, {"params": got, "fields": fields})
        self._json(HTTPStatus.GATEWAY_TIMEOUT, {"error": got, "fields": fields})

    def _tune(self) -> None:
        """The step response of both corridor loops with the gains in force (hexwire tune analyse)."""
        status, got = self.console.params()
        if status != "ok":
            return self._json(HTTPStatus.GATEWAY_TIMEOUT, {"error": got})
        ok, figures = self.server.console.analysis.figures(got)
        if not ok:
            return self._json(HTTPStatus.BAD_GATEWAY, {"error": figures})
        self._json(HTTPStatus.OK, {"figures": {loop: figures[loop] for loop in ("offset", "heading")},
                                   "target": figures["target"], "gains": gains_of(got)})

    def _post_params(self, body: bytes) -> None:
        try:
            status, got = self.console.change_params(parse_request(body))
        except (CommandError, ParamsError) as exc:
            log.warning("refused a parameter change from %s: %s", self.address_string(), exc)
            return self._json(HTTPStatus.BAD_REQUEST, {"error": str(exc), "by": "console"})
        if status == "ok":
            return self._json(HTTPStatus.OK, {"ok": True, "params": got})
        if status == "refused":
            return self._json(HTTPStatus.UNPROCESSABLE_ENTITY, {"error": got, "by": "brain"})
        self._json(HTTPStatus.GATEWAY_TIMEOUT, {"error": got, "by": "console"})

    def _post(self) -> None:
        path = self.path.split("?", 1)[0]
        if path not in ("/api/command", "/api/params", "/api/run"):
            raise Refused(HTTPStatus.NOT_FOUND, f"{self.path[:120]}: nothing to POST to here")
        self.console = self._target()
        body = self._read_body()
        self.server.unwatch(self.connection)
        if path == "/api/params":
            return self._post_params(body)
        if path == "/api/run":
            return self._post_run(body)
        try:
            name, msg = self.console.command(parse_request(body))
        except DroppedByEdge as exc:
            log.warning("refused a command from %s: %s", self.address_string(), exc)
            return self._json(HTTPStatus.CONFLICT, {"error": str(exc)})
        except (CommandError, schemas.MessageError) as exc:
            log.warning("refused a command from %s: %s", self.address_string(), exc)
            return self._json(HTTPStatus.BAD_REQUEST, {"error": str(exc)})
        self._json(HTTPStatus.OK, {"ok": True, "name": name, "message": msg})

    def _run_control(self, request: dict) -> dict:
        if self.server.run_control is None:
            raise Refused(HTTPStatus.NOT_FOUND, "not under hexwire run: this console cannot start a new run")
        try:
            return ask(self.server.run_control, request)
        except RunControlError as exc:
            raise Refused(HTTPStatus.BAD_GATEWAY, str(exc)) from None

    def _post_run(self, body: bytes) -> None:
        """POST /api/run {"new_run": true}: the robot of the page (?robot=) runs again (hexwire run
        restarts its simulator, edge and brain); the page is told by a new_run event."""
        try:
            request = parse_request(body)
        except CommandError as exc:
            return self._json(HTTPStatus.BAD_REQUEST, {"error": str(exc)})
        if request != {"new_run": True}:
            return self._json(HTTPStatus.BAD_REQUEST, {"error": 'a run request is {"new_run": true}'})
        answer = self._run_control({"op": "new_run", "robot": self.console.robot})
        if "error" in answer:
            return self._json(HTTPStatus.CONFLICT, answer)
        log.info("a new run of %s asked by %s", self.console.robot, self.address_string())
        self.console.hub.new_run()
        self._json(HTTPStatus.OK, answer)

    def _page_gone(self) -> bool:
        """The page closed its end (an EventSource never sends anything after its request)."""
        readable, _, _ = select.select([self.connection], [], [], 0)
        try:
            return bool(readable) and self.connection.recv(1, socket.MSG_PEEK) == b""
        except OSError:
            return True

    def _events(self) -> None:
        console = self.console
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

    def __init__(self, console: Console, host: str = "127.0.0.1", port: int = 8470, recordings: str | None = None,
                 tokens: auth.Tokens | None = None, run_control: str | None = None, live_recordings: str | None = None):
        self.console = console
        self.tokens = tokens
        self.run_control = run_control
        self.recordings = Recordings(recordings, live_recordings) if recordings is not None else None
        self.station = Station(console)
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
        host = socket.gethostname() if host in WILDCARD else f"[{host}]" if ":" in host else host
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
        self.station.close()
