"""Opening a zenoh session the hexwire way.

Default (no config file): peer mode, multicast scouting off, nothing beyond loopback. The first
hexwire process on the machine binds the well-known hub endpoint tcp/127.0.0.1:<port> (7447, or
HEXWIRE_ZENOH_PORT); every later one listens on a free loopback port and connects to the hub, and
gossip links the peers to each other. A standard zenoh config file (--zenoh-config) replaces all
of this, e.g. to reach a robot over WiFi; the TLS files it names are resolved against its folder
and checked first (hexwire/tlsconfig.py: a TlsFileError names the file and the reason). Either
way zenoh runs on one worker thread per process (ZENOH_RUNTIME below).

A client config of `hexwire keys` holds the certificate's first zenoh id; the edge's router takes
one session per id, so a second process with the same certificate takes the certificate's next id
(hexwire/roles.py ZID_SLOTS), and so on.

A client waits for its router: a one-shot command (`hexwire stop`) as long as the config's
`connect/timeout_ms` says (`hexwire keys`: 10 s), a long-running process (brain, console,
recorder: `wait=True`) as long as it takes. It says so on stderr once ("waiting for the robot at
tls/...:7447"), then "connected"; each attempt is a single try of zenoh's, so that a refusal (the
id in use, TLS refusing) is told apart from a router not there (nothing answers on its port), and
the next id tried. Once open, zenoh itself reconnects a lost client (the config's `connect/retry`);
hexwire says when the link went and when it came back.
"""

from __future__ import annotations

import json
import math
import os
import re
import socket
import sys
import time

import zenoh

from .roles import zid_slots
from .tlsconfig import Prepared, prepare

DEFAULT_PORT = 7447
# zenoh's tokio runtimes (app, acc, tx, rx, net) run 6 worker threads in every process by default;
# at hexwire's rates (a few hundred small messages a second) one does all of it, and handing each
# message from thread to thread costs more than the work (issue #17, bench/bench_cpu.py). RON, as
# zenoh-runtime reads it; zenoh reads it once, when the process opens its first session.
ZENOH_RUNTIME = "(rx: (handover: app), acc: (handover: app), tx: (handover: app), net: (handover: app))"


def one_runtime() -> None:
    """All of zenoh's runtimes on one worker thread (ZENOH_RUNTIME above), unless the environment
    already says otherwise; call before this process's first zenoh.open."""
    os.environ.setdefault("ZENOH_RUNTIME", ZENOH_RUNTIME)


def hub_endpoint() -> str:
    port = int(os.environ.get("HEXWIRE_ZENOH_PORT", DEFAULT_PORT))
    return f"tcp/127.0.0.1:{port}"


def _loopback_config(listen: list[str], connect: list[str]) -> zenoh.Config:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps(listen))
    conf.insert_json5("connect/endpoints", json.dumps(connect))
    return conf


class ZenohSessionError(ValueError):
    """No session: the config file is unreadable or invalid, a TLS file it names is bad, or zenoh
    refused to open (e.g. a bad endpoint or a port that is taken); the message says which."""


# a refusal by a router that is there comes back at once; an attempt across a stalled link takes
# the config's transport/unicast/open_timeout
REFUSED_WITHIN_S = 2.0
WAIT_POLL_S = 0.25
_link_listeners: list = []  # the transport-event listeners of the sessions opened here, kept alive


def say(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _endpoint(conf: zenoh.Config) -> str | None:
    try:
        endpoints = json.loads(conf.get_json("connect/endpoints"))
    except Exception:
        return None
    if isinstance(endpoints, dict):  # per mode
        endpoints = endpoints.get("client") or []
    return next((e for e in endpoints if isinstance(e, str)), None)


def _answers(endpoint: str | None) -> bool:
    """Whether anything accepts a TCP connection at the endpoint's address (tls/HOST:PORT, tcp/...)."""
    m = re.fullmatch(r"[a-z]+/(\[[^\]]+\]|[^:/?#]+):(\d+)(?:[?#].*)?", endpoint or "")
    if not m:
        return True  # not a TCP address: take each failure as a refusal, as zenoh gives it
    try:
        with socket.create_connection((m.group(1).strip("[]"), int(m.group(2))), timeout=1.0):
            return True
    except OSError:
        return False


def _connect_wait_s(conf: zenoh.Config) -> float:
    """The config's connect/timeout_ms in seconds (-1: forever; zenoh's client default 0)."""
    try:
        value = json.loads(conf.get_json("connect/timeout_ms"))
    except Exception:
        value = None
    if isinstance(value, dict):
        value = value.get("client")
    if not isinstance(value, (int, float)):
        return 0.0
    return math.inf if value < 0 else value / 1000


def _announce_link(session: zenoh.Session, who: str, endpoint: str) -> None:
    """Say on stderr when the client's link to its router goes and when zenoh has it back."""
    lost: list[float] = []

    def on_event(event) -> None:
        if event.transport.whatami != zenoh.WhatAmI.ROUTER or session.is_closed():
            return
        if event.kind == zenoh.SampleKind.DELETE:
            lost[:] = [time.monotonic()]
            say(f"{who}: lost the robot at {endpoint}; reconnecting")
        elif lost:
            say(f"{who}: connected again to the robot at {endpoint}, {time.monotonic() - lost.pop():.1f} s after "
                "losing it")

    _link_listeners.append(session.info.declare_transport_events_listener(on_event))


def open_prepared(prepared: Prepared, wait: bool = False, who: str = "hexwire") -> zenoh.Session:
    """zenoh.open of a prepared config. A client waits for its router (the config's connect timeout,
    or as long as it takes with `wait`) and, with its own id, tries the certificate's ids in turn:
    zenoh refuses a second session of an id at once, with the same error as a router not there, so
    a failure while the router's port answers is taken as a refusal and the next id tried."""
    one_runtime()
    if prepared.mode != "client":
        return zenoh.open(prepared.config)
    endpoint = _endpoint(prepared.config) or "the configured endpoint"
    bound = math.inf if wait else _connect_wait_s(prepared.config)
    prepared.config.insert_json5("connect/timeout_ms", "0")  # one try per zenoh.open: the waiting is done here
    slots = zid_slots(prepared.zid) if prepared.zid else [None]
    start, waiting = time.monotonic(), False
    while True:
        for zid in slots:
            if zid is not None:
                prepared.config.insert_json5("id", json.dumps(zid))
            tried = time.monotonic()
            try:
                session = zenoh.open(prepared.config)
            except Exception as exc:
                last = exc
                if time.monotonic() - tried < REFUSED_WITHIN_S and _answers(endpoint):
                    continue  # the router is there and refused this id: the next one
                break  # nothing answers there yet
            if waiting:
                say(f"{who}: connected to the robot at {endpoint} after {time.monotonic() - start:.1f} s")
            _announce_link(session, who, endpoint)
            return session
        else:
            raise last  # the router answers and refuses every id (TLS refused, or all of them in use)
        left = bound - (time.monotonic() - start)
        if left <= 0:
            if bound == 0:
                raise last
            raise TimeoutError(f"no answer from the robot at {endpoint} in {bound:g} s (is it on, and this machine "
                               "on its network?)")
        if not waiting:
            waiting = True
            say(f"{who}: waiting for the robot at {endpoint}" + ("" if math.isinf(bound) else f" (up to {bound:g} s)")
                + " ...")
        try:
            time.sleep(min(WAIT_POLL_S, left))
        except KeyboardInterrupt:
            raise ZenohSessionError(f"interrupted while waiting for the robot at {endpoint}") from None


def open_session(config_file: str | None = None, wait: bool = False, who: str = "hexwire") -> zenoh.Session:
    """A session from a zenoh config file, or the loopback default described above; `wait`, `who`:
    a client's waiting for its router (open_prepared)."""
    one_runtime()
    # zenoh raises its own error type for every failure; each is turned into one with the context
    if config_file:
        try:
            prepared = prepare(config_file)
        except ValueError as exc:  # a TlsFileError says "<file>: <reason>"
            raise ZenohSessionError(str(exc)) from None
        try:
            return open_prepared(prepared, wait, who)
        except Exception as exc:
            raise ZenohSessionError(f"cannot open a zenoh session with {config_file}: {exc}") from None
    hub = hub_endpoint()
    try:
        return zenoh.open(_loopback_config([hub], []))
    except Exception:
        pass  # the hub endpoint is taken: another hexwire process is the hub, join it
    try:
        return zenoh.open(_loopback_config(["tcp/127.0.0.1:0"], [hub]))
    except Exception as exc:
        raise ZenohSessionError(f"cannot open a zenoh session joining the hub {hub}: {exc}") from None


GET_TIMED_OUT = "Timeout"  # the error reply zenoh itself gives a get that nothing answered in time


def timed_out(reply: zenoh.Reply) -> bool:
    """Whether a get's error reply is zenoh's own timeout, not an answer: nothing answered yet."""
    return reply.err is not None and reply.err.payload.to_bytes() == GET_TIMED_OUT.encode()
