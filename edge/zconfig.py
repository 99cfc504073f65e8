"""Zenoh configs with explicit endpoints (tests, benchmarks, the button's --connect): peer mode,
multicast scouting off. The daemons' default session is hexwire.zsession.open_session (the
loopback hub); a standard zenoh config file replaces either."""

from __future__ import annotations

import json
from pathlib import Path

import zenoh

from hexwire.zsession import one_runtime


def load(path: str | Path | None = None, listen: list[str] | None = None, connect: list[str] | None = None) -> zenoh.Config:
    """The config file at `path` if given; otherwise peer mode, multicast scouting off, listening on
    `listen` and connecting to `connect` (loopback endpoints unless the caller says otherwise)."""
    one_runtime()
    if path is not None:
        p = Path(path)
        if not p.is_file():
            raise ValueError(f"zenoh config {p}: no such file")
        try:
            return zenoh.Config.from_file(str(p))
        except Exception as exc:  # zenoh raises its own ZError for a bad file
            raise ValueError(f"zenoh config {p}: {exc}") from None
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps(list(listen or [])))
    conf.insert_json5("connect/endpoints", json.dumps(list(connect or [])))
    return conf
