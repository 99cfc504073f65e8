"""Opening a zenoh session the hexwire way.

Default (no config file): peer mode, multicast scouting off, nothing beyond loopback. The first
hexwire process on the machine binds the well-known hub endpoint tcp/127.0.0.1:<port> (7447, or
HEXWIRE_ZENOH_PORT); every later one listens on a free loopback port and connects to the hub, and
gossip links the peers to each other. A standard zenoh config file (--zenoh-config) replaces all
of this, e.g. to reach a robot over WiFi; the TLS files it names are resolved against its folder
and checked first (hexwire/tlsconfig.py: a TlsFileError names the file and the reason).
"""

from __future__ import annotations

import json
import os

import zenoh

from .tlsconfig import prepare

DEFAULT_PORT = 7447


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


def open_session(config_file: str | None = None) -> zenoh.Session:
    """A session from a zenoh config file, or the loopback default described above."""
    # zenoh raises its own error type for every failure; each is turned into one with the context
    if config_file:
        try:
            conf = prepare(config_file).config
        except ValueError as exc:  # a TlsFileError says "<file>: <reason>"
            raise ZenohSessionError(str(exc)) from None
        try:
            return zenoh.open(conf)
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
