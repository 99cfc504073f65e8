"""`hexwire stop`: the latched Stop from a shell. Puts hex/<r>/cmd/stop (source "cli") and waits
for the edge's mode message to confirm the latch, re-sending until it does, so a message lost on
the way is not a Stop lost."""

from __future__ import annotations

import queue
import time

import zenoh

from hexwire import schemas

from .messages import parse

RESEND_S = 0.2


def set_stop(session: zenoh.Session, robot: str, engaged: bool, timeout_s: float = 3.0) -> dict:
    """Engage (or release) the Stop; returns the edge's mode message that confirmed it. Raises
    TimeoutError when no edge confirms within timeout_s."""
    mode_key, stop_key = schemas.key("mode", robot), schemas.key("cmd_stop", robot)
    seen: queue.SimpleQueue = queue.SimpleQueue()
    sub = session.declare_subscriber(mode_key, lambda s: seen.put(s.payload.to_bytes()))
    try:
        deadline, seq = time.monotonic() + timeout_s, 0
        while time.monotonic() < deadline:
            request = {"stamp_ns": time.monotonic_ns(), "seq": seq, "engaged": engaged, "source": "cli"}
            session.put(stop_key, schemas.canonical_json(schemas.validate("cmd_stop", request)),
                        encoding=zenoh.Encoding.APPLICATION_JSON)
            seq += 1
            resend = min(deadline, time.monotonic() + RESEND_S)
            while (left := resend - time.monotonic()) > 0:
                try:
                    mode = parse("mode", seen.get(timeout=left))
                except queue.Empty:
                    break
                except schemas.MessageError:
                    continue
                if mode["stopped"] == engaged and "Stop" in mode["reason"]:
                    return mode
        what = "engaged" if engaged else "released"
        raise TimeoutError(f"no edge daemon confirmed the Stop {what} on {mode_key} within {timeout_s:g} s (is "
                           f"`hexwire edge --robot {robot}` running, and does the zenoh config reach it?)")
    finally:
        sub.undeclare()
