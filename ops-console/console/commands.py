"""Turning a command the ops console's page posts (a JSON body) into a command message: the body
read as every zenoh payload is (hexwire.payload), the kind looked up, the fields the server sets
refused, and the message validated against its schema with source "console"."""

from __future__ import annotations

from hexwire import payload, schemas

COMMANDS = {"walk": "cmd_walk", "mode": "mode_set", "neutral": "cmd_neutral", "servo_speed": "cmd_servo_speed",
            "stop": "cmd_stop", "obstacle_gait": "cmd_obstacle_gait"}
SET_BY_SERVER = ("stamp_ns", "seq", "source")
MAX_BODY = 16 * 1024           # bytes of a command body; a longer one is refused unread (413)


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
    "neutral", "servo_speed" with "speed", "stop" with "engaged", "obstacle_gait" with "engaged")
    -> (key-table name, validated message). Raises CommandError or schemas.MessageError naming what
    is wrong."""
    kind = request.get("kind")
    if not isinstance(kind, str) or kind not in COMMANDS:
        raise CommandError(f"unknown command kind {kind!r}: expected one of {', '.join(COMMANDS)}")
    name = COMMANDS[kind]
    fields = {k: v for k, v in request.items() if k != "kind"}
    for f in SET_BY_SERVER:
        if f in fields:
            raise CommandError(f"{name}: field '{f}': is set by the console server, not by the page")
    return name, schemas.validate(name, {"stamp_ns": stamp_ns, "seq": seq, **fields, "source": "console"})
