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
"""

from __future__ import annotations

import json
import os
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


def open_prepared(prepared: Prepared) -> zenoh.Session:
    """zenoh.open of a prepared config; a client with its own id tries the certificate's ids in turn
    (zenoh refuses a second session of an id at once, with the same error as an edge that is not
    there: one that fails after a wait, the edge not reached in the connect timeout, ends it)."""
    one_runtime()
    if prepared.zid is None or prepared.mode != "client":
        return zenoh.open(prepared.config)
    for zid in zid_slots(prepared.zid):
        prepared.config.insert_json5("id", json.dumps(zid))
        start = time.monotonic()
        try:
            return zenoh.open(prepared.config)
        except Exception:
            if time.monotonic() - start > 2.0 or zid == zid_slots(prepared.zid)[-1]:
                raise


def open_session(config_file: str | None = None) -> zenoh.Session:
    """A session from a zenoh config file, or the loopback default described above."""
    one_runtime()
    # zenoh raises its own error type for every failure; each is turned into one with the context
    if config_file:
        try:
            prepared = prepare(config_file)
        except ValueError as exc:  # a TlsFileError says "<file>: <reason>"
            raise ZenohSessionError(str(exc)) from None
        try:
            return open_prepared(prepared)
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
