"""Message layer: payload fields <-> values with units, per schemas/messages.json."""

from __future__ import annotations

import math
from typing import Any

from .codec import START, Frame, encode_frame, header_parity_ok, is_multi, payload_parity_ok
from .crc import crc16
from .table import FieldDef, MessageDef, by_id, by_name


class FieldError(ValueError):
    """A field value outside its definition; names the message and the field."""

    def __init__(self, message: str, field: str, reason: str):
        self.message_name = message
        self.field = field
        super().__init__(f"{message}: field '{field}': {reason}")


def unit_u8_encode(v: float) -> int:
    """[-1, 1] -> byte: hundredths h = floor(100 v + 1/2), byte = nearest, ties down (0 -> 127)."""
    h = max(-100, min(100, math.floor(v * 100 + 0.5)))
    return ((h + 100) * 255 + 99) // 200


def unit_u8_hundredths(b: int) -> int:
    """byte -> hundredths, round((200 b - 25500) / 255) half away from zero, exact in integers."""
    num = 200 * b - 25500
    h = (abs(num) * 2 + 255) // 510
    return -h if num < 0 else h


def _int_bytes(value: int, f: FieldDef) -> bytes:
    return value.to_bytes(f.size, f.byte_order)


def _raw_of(msg: MessageDef, f: FieldDef, value: Any) -> bytes:
    def bad(reason: str) -> FieldError:
        return FieldError(msg.name, f.name, reason)

    if f.type == "utf8":
        if not isinstance(value, str):
            raise bad(f"wants text, got {value!r}")
        raw = value.encode("utf-8")
        if len(raw) > f.max_bytes:
            raise bad(f"text of {len(raw)} UTF-8 bytes is over {f.max_bytes}")
        return raw
    if f.type == "bool":
        if value in (True, False, 0, 1):
            return bytes([int(value)])
        raise bad(f"wants true/false or 0/1, got {value!r}")
    if f.type == "unit_u8":
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise bad(f"wants a number in [-1, 1], got {value!r}")
        if not -1 <= value <= 1:
            raise bad(f"{value} is outside [-1, 1]")
        return bytes([unit_u8_encode(value)])
    # integers: u8, u16, u24, maybe scaled, maybe with an invalid sentinel, maybe an enum of IDs
    top = (1 << (8 * f.size)) - 1
    if value is None:
        if f.invalid is None:
            raise bad("has no 'invalid' value, so it cannot be null")
        return _int_bytes(f.invalid, f)
    if f.enum and isinstance(value, str):
        try:
            value = by_name(value).id
        except KeyError as exc:
            raise bad(str(exc.args[0])) from None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise bad(f"wants a number, got {value!r}")
    raw = round(value / f.scale) if f.scale else value
    if raw != int(raw):
        raise bad(f"{value} is not a whole number")
    raw = int(raw)
    lo = 0 if f.minimum is None else f.minimum
    hi = top if f.maximum is None else f.maximum
    if f.invalid is not None and raw == f.invalid:
        raise bad(f"{value} would be the 'invalid' marker {f.invalid}; send null for that")
    if not (0 <= raw <= top and lo <= raw <= hi):
        raise bad(f"{value} is outside {lo}..{hi}" + (f" (raw {raw})" if f.scale else ""))
    if f.enum and (by_id(raw) is None or by_id(raw).name not in f.enum):
        raise bad(f"{raw:#04x} is not one of {', '.join(f.enum)}")
    return _int_bytes(raw, f)


def encode_payload(msg: MessageDef, values: dict[str, Any]) -> bytes:
    unknown = sorted(set(values) - {f.name for f in msg.fields})
    if unknown:
        raise FieldError(msg.name, unknown[0], f"is not a field of {msg.name} ({', '.join(f.name for f in msg.fields)})")
    out = bytearray()
    for f in msg.fields:
        if f.name in values:
            value = values[f.name]
        elif f.default is not None:
            value = f.default
        else:
            raise FieldError(msg.name, f.name, "is required but missing")
        out += _raw_of(msg, f, value)
    return bytes(out)


def encode_message(name: str, values: dict[str, Any], garbage: bool = False, v2: bool = False) -> bytes:
    msg = by_name(name)
    return encode_frame(msg.id, encode_payload(msg, values), garbage=garbage, v2=v2)


def _decoded(msg: MessageDef, f: FieldDef, raw_bytes: bytes) -> tuple[Any, int | None, str | None]:
    """A field's (value, raw wire integer or None for text, enum meaning or None); FieldError when
    its bytes are no value of it."""
    if f.type == "utf8":
        try:
            return raw_bytes.decode("utf-8"), None, None
        except UnicodeDecodeError as exc:
            raise FieldError(msg.name, f.name, f"not valid UTF-8 ({exc.reason} at byte {exc.start})") from None
    raw = int.from_bytes(raw_bytes, f.byte_order)
    if f.type == "bool":
        if raw > 1:
            raise FieldError(msg.name, f.name, f"boolean byte is {raw:#04x}, not 0 or 1")
        return bool(raw), raw, None
    if f.type == "unit_u8":
        return unit_u8_hundredths(raw) / 100, raw, None
    if f.invalid is not None and raw == f.invalid:
        return None, raw, None
    if f.maximum is not None and raw > f.maximum:
        raise FieldError(msg.name, f.name, f"raw value {raw} is over the maximum {f.maximum:g}")
    value = round(raw * f.scale, 9) if f.scale else raw
    if not f.enum:
        return value, raw, None
    target = by_id(raw)
    if target is None or target.name not in f.enum:
        raise FieldError(msg.name, f.name, f"{raw:#04x} is not one of {', '.join(f.enum)}")
    return value, raw, target.name


def _field_value(msg: MessageDef, f: FieldDef, raw_bytes: bytes) -> dict[str, Any]:
    value, raw, meaning = _decoded(msg, f, raw_bytes)
    out: dict[str, Any] = {"value": value}
    if raw is not None:
        out["raw"] = raw
    out["unit"] = f.unit
    if meaning is not None:
        out["meaning"] = meaning
    return out


def _field_bytes(frame: Frame):
    """(field, its bytes) for each field of a frame, in order; a variable field takes the rest."""
    payload, pos = frame.payload, 0
    for f in frame.message.fields:
        size = f.size if f.size is not None else len(payload) - pos
        yield f, payload[pos:pos + size]
        pos += size


def decode_fields(frame: Frame) -> dict[str, dict[str, Any]]:
    """Every field of a valid frame as {"value", "raw", "unit"}; raises FieldError on a bad field."""
    return {f.name: _field_value(frame.message, f, raw) for f, raw in _field_bytes(frame)}


def values(frame: Frame) -> dict[str, Any]:
    """Only the values of decode_fields (without building the dicts: the edge takes those of
    every reply it reads)."""
    return {f.name: _decoded(frame.message, f, raw)[0] for f, raw in _field_bytes(frame)}


def parity_verdict(data: bytes) -> dict[str, str]:
    """Both parity bits of a byte string read as one frame (leading garbage skipped), for reports."""
    body = bytes(data).lstrip(b"\x00")
    if body[:1] == bytes([START]):
        body = body[1:]
    if not body:
        return {"header": "absent", "payload": "absent"}
    t = body[0]
    if is_multi(t) and len(body) >= 2:
        covered = body[1:2 + body[1]]
    else:
        covered = body[1:2]
    return {"header": "ok" if header_parity_ok(t) else "bad (bit 0)",
            "payload": ("ok" if payload_parity_ok(t, covered) else "bad (bit 1)") if covered else "absent"}


def explain(frame: Frame, data: bytes) -> dict[str, Any]:
    """A JSON-ready description of a valid frame."""
    msg = frame.message
    out = {
        "message": msg.name, "id": f"0x{msg.id:02X}", "direction": msg.direction,
        "form": "multi" if msg.multi else "single", "protocol": "v2" if frame.v2 else "2016",
        "length": len(frame.payload), "fields": decode_fields(frame), "parity": parity_verdict(data),
        "bytes": " ".join(f"{b:02X}" for b in data),
    }
    if frame.v2:
        out["crc"] = f"0x{crc16(frame.to_bytes()[:-2]):04X}"
    return out
