"""The one way every hexwire process reads a zenoh payload: bytes in, a JSON value out, or a
PayloadError whose `reason` names what was wrong. The limits (schemas/keys.json "payload_limits")
come before any parsing, so no payload can exhaust the parser, the stack or the memory of a node:

    too_large        more bytes than max_bytes
    not_utf8         bytes that are not UTF-8
    too_deep         arrays/objects nested deeper than max_depth
    non_finite       NaN, Infinity, or a number too large for a double (1e400)
    number_too_long  an integer of more than max_integer_digits digits
    out_of_range     an integer outside [integer_min, integer_max] (int64)
    duplicate_field  an object naming one field twice
    not_json         anything else the JSON grammar refuses

decode() adds the schema check, whose refusals have the reason "schema"."""

from __future__ import annotations

import json
import math
import re
import threading
from typing import Any

import orjson

from . import schemas

REASONS = ("too_large", "not_utf8", "too_deep", "non_finite", "number_too_long", "out_of_range",
           "duplicate_field", "not_json")
_LIMITS = schemas.load("keys.json")["payload_limits"]
MAX_BYTES: int = _LIMITS["max_bytes"]
MAX_DEPTH: int = _LIMITS["max_depth"]
MAX_DIGITS: int = _LIMITS["max_integer_digits"]
INT_MIN: int = _LIMITS["integer_min"]
INT_MAX: int = _LIMITS["integer_max"]
_SPECIAL = re.compile(rb'[\[\]{}"\\]')
_OPENERS = frozenset(b"[{")


class PayloadError(ValueError):
    """A payload refused before its schema: `reason` is one of REASONS, `detail` says more."""

    def __init__(self, reason: str, detail: str):
        assert reason in REASONS, reason
        self.reason = reason
        self.detail = detail
        super().__init__(f"{reason}: {detail}")


def _depth(data: bytes) -> int:
    """The deepest nesting of arrays and objects, brackets inside strings not counted. Linear in
    the payload: only the special characters are visited."""
    if data.count(b"[") + data.count(b"{") <= MAX_DEPTH:
        return 0  # cannot be deeper than the limit: skip the scan (the common case)
    depth = deepest = 0
    in_string = False
    skip_at = -1
    for m in _SPECIAL.finditer(data):
        i = m.start()
        if i == skip_at:
            continue  # the character after a backslash in a string
        ch = data[i]
        if in_string:
            if ch == 0x5C:  # backslash
                skip_at = i + 1
            elif ch == 0x22:
                in_string = False
        elif ch == 0x22:
            in_string = True
        elif ch in _OPENERS:
            depth += 1
            deepest = max(deepest, depth)
        elif ch != 0x5C:
            depth -= 1
    return deepest


def _constant(name: str):
    raise PayloadError("non_finite", f"{name} is not a JSON number")


def _float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise PayloadError("non_finite", f"the number {text[:40]} is too large for a double")
    return value


def _int(text: str) -> int:
    if len(text) < 19:
        return int(text)  # at most 18 digits: within the limits (the common case, checked first)
    digits = len(text) - (text[0] == "-")
    if digits > MAX_DIGITS:
        raise PayloadError("number_too_long", f"an integer of {digits} digits (at most {MAX_DIGITS})")
    value = int(text)
    if not INT_MIN <= value <= INT_MAX:
        raise PayloadError("out_of_range", f"the integer {value} is outside the 64-bit range")
    return value


def _object(pairs: list) -> dict:
    out = dict(pairs)
    if len(out) != len(pairs):
        seen = set()
        for k, _ in pairs:
            if k in seen:
                raise PayloadError("duplicate_field", f"field '{k[:60]}' appears twice")
            seen.add(k)
    return out


# json.loads builds a decoder (and its scanner) on every call with these hooks, a large part of its
# cost on a small message: one per thread, made once (the scanner keeps a memo during a parse)
_decoders = threading.local()


def _decoder() -> json.JSONDecoder:
    dec = getattr(_decoders, "dec", None)
    if dec is None:
        dec = _decoders.dec = json.JSONDecoder(parse_constant=_constant, parse_float=_float, parse_int=_int,
                                               object_pairs_hook=_object)
    return dec


_BIG = float(2**63)  # a float this large may be an integer beyond int64 that orjson read as a float


def _keys_if_allowed(value) -> int:
    """How many object fields a parsed value holds in all, or -1 when a number in it is outside the
    limits (not finite; an integer outside [INT_MIN, INT_MAX]) or is a float of 2**63 or more,
    which orjson also makes of an integer beyond int64 (one the full path refuses: number_too_long,
    out_of_range; a float literal that large goes to the full path too, which returns it)."""
    t = type(value)
    if t is float:
        return 0 if -_BIG < value < _BIG else -1
    if t is int:
        return 0 if INT_MIN <= value <= INT_MAX else -1
    if t is dict:
        keys, values = len(value), value.values()
    elif t is list:
        keys, values = 0, value
    else:
        return 0
    for v in values:
        t = type(v)
        if t is float:
            if not -_BIG < v < _BIG:  # also NaN and the infinities
                return -1
        elif t is int:
            if not INT_MIN <= v <= INT_MAX:
                return -1
        elif t is dict or t is list:
            k = _keys_if_allowed(v)
            if k < 0:
                return -1
            keys += k
    return keys


_UNSURE = object()
_WHITESPACE = b" \t\n\r"  # JSON's
# every integer the range allows has at most MAX_DIGITS digits: else the fast path could pass one the limits refuse
_FAST = max(len(str(INT_MAX)), len(str(-INT_MIN))) <= MAX_DIGITS and INT_MAX < 2**63 and INT_MIN >= -2**63


def _parse_fast(raw: bytes):
    """The value parse() gives, through orjson (a tenth of the cost of the standard library's
    scanner with our hooks on a small message), or _UNSURE: then the full path decides, and says
    why it refuses. Only a value the full path returns equal is returned: orjson refuses NaN,
    Infinity, 1e400, a BOM and a lone surrogate as the full path does; numbers are held to the
    same limits after (_keys_if_allowed); a duplicate field, which orjson would let the later one
    win, is ruled out by counting: with no whitespace in the payload every field name is followed
    by `":` at once, so as many `":` as fields parsed means no name came twice (and none was inside
    a string). Whitespace anywhere, or any error -> _UNSURE."""
    if not _FAST or len(raw.translate(None, _WHITESPACE)) != len(raw):  # one pass in C
        return _UNSURE
    try:
        value = orjson.loads(raw)
    except orjson.JSONDecodeError:
        return _UNSURE
    keys = _keys_if_allowed(value)
    if keys < 0 or raw.count(b'":') != keys:
        return _UNSURE
    return value


def parse(data: bytes | bytearray | memoryview | str) -> Any:
    """The JSON value of a payload, or PayloadError."""
    if isinstance(data, str):
        raw = data.encode("utf-8", "surrogatepass")
    elif isinstance(data, (bytes, bytearray, memoryview)):
        raw = bytes(data)
    else:
        raise TypeError(f"a payload is bytes or str, not {type(data).__name__}")
    if len(raw) > MAX_BYTES:
        raise PayloadError("too_large", f"{len(raw)} bytes (at most {MAX_BYTES})")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise PayloadError("not_utf8", f"byte {exc.start} is not UTF-8") from None
    depth = _depth(raw)
    if depth > MAX_DEPTH:
        raise PayloadError("too_deep", f"nested {depth} deep (at most {MAX_DEPTH})")
    value = _parse_fast(raw)
    if value is not _UNSURE:
        return value
    try:
        if text.startswith("\ufeff"):  # what json.loads says of it
            raise json.JSONDecodeError("Unexpected UTF-8 BOM (decode using utf-8-sig)", text, 0)
        return _decoder().decode(text)
    except PayloadError:
        raise
    except RecursionError:  # cannot happen within MAX_DEPTH; kept so no payload can crash a node
        raise PayloadError("too_deep", "nested too deep for the parser") from None
    except ValueError as exc:
        raise PayloadError("not_json", str(exc)[:200]) from None


def decode(schema_name: str, payload: bytes | bytearray | str | dict) -> dict:
    """A message of `schemas/zenoh/<schema_name>.schema.json` from its payload (or a dict, in
    process), or hexwire.schemas.MessageError with `code` the reason (REASONS, or "schema")."""
    if not isinstance(payload, dict):
        try:
            payload = parse(payload)
        except PayloadError as exc:
            raise schemas.MessageError(schema_name, "(payload)", str(exc), code=exc.reason) from None
    return schemas.validate(schema_name, payload)
