"""Access to `schemas/`, the single source of truth: the SPI message table, the robot constants,
the zenoh key table and the JSON Schemas of every zenoh message."""

from __future__ import annotations

import functools
import importlib.resources
import json
import math
import os
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

import jsonschema_rs

if TYPE_CHECKING:
    import jsonschema


def schemas_dir() -> Path:
    """The folder of the package `hexwire.schema_files`: `schemas/` in a checkout or an editable
    install, the copy shipped as package data in an installed wheel (HEXWIRE_SCHEMAS overrides it)."""
    override = os.environ.get("HEXWIRE_SCHEMAS")
    if override:
        return Path(override)
    return Path(importlib.resources.files("hexwire.schema_files"))


@functools.cache
def load(name: str) -> Any:
    """A JSON file of `schemas/` by relative path, e.g. "messages.json"."""
    path = schemas_dir() / name
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def robot() -> dict:
    return load("robot.json")


def key_table() -> dict[str, dict]:
    return {k["name"]: k for k in load("keys.json")["keys"]}


def key(name: str, robot_id: str = "hex1", **parts: str) -> str:
    """The key expression of a key-table entry, e.g. key("cmd_walk", "hex1") -> "hex/hex1/cmd/walk"."""
    if not re.fullmatch(load("keys.json")["robot_pattern"], robot_id):
        raise ValueError(f"robot id {robot_id!r}: only lowercase letters, digits and '-' are allowed")
    return key_table()[name]["key"].format(robot=robot_id, **parts)


@functools.cache
def _key_patterns() -> list[tuple[re.Pattern, dict]]:
    out = []
    for entry in load("keys.json")["keys"]:
        rx = re.sub(r"\\{(\w+)\\}", r"(?P<\1>[a-z0-9_-]+)", re.escape(entry["key"]))
        out.append((re.compile(rx + "$"), entry))
    return out


def match_key(key_expr: str) -> tuple[dict, dict[str, str]] | None:
    """The key-table entry a concrete key belongs to and its parts ({"robot": "hex1", ...}), or None."""
    for rx, entry in _key_patterns():
        m = rx.match(str(key_expr))
        if m:
            return entry, m.groupdict()
    return None


def schema_name_of(entry: dict) -> str | None:
    """"zenoh/cmd_walk.schema.json" -> "cmd_walk"."""
    s = entry.get("schema")
    return s.split("/")[-1].removesuffix(".schema.json") if s else None


class MessageError(ValueError):
    """A zenoh message that breaks its schema; `field` names the offending field."""

    def __init__(self, schema_name: str, field: str, reason: str, code: str = "schema"):
        self.schema_name = schema_name
        self.field = field
        self.reason = reason
        self.code = code  # "schema", or why the payload was refused before (hexwire.payload.REASONS)
        super().__init__(f"{schema_name}: field '{field}': {reason}")


@functools.cache
def _validator(schema_name: str) -> jsonschema.protocols.Validator:
    # jsonschema (with referencing, rpds, attrs: about 8 MB a process) only explains what the compiled
    # validator refuses: loaded at the first refusal, not by every process on the Pi (issue 26)
    import jsonschema  # noqa: PLC0415

    schema = load(f"zenoh/{schema_name}.schema.json")
    cls = jsonschema.validators.validator_for(schema)
    cls.check_schema(schema)
    return cls(schema)


@functools.cache
def _fast_validator(schema_name: str):
    return jsonschema_rs.validator_for(load(f"zenoh/{schema_name}.schema.json")).is_valid


_CONSTRAINTS = ("type", "enum", "const")


def _closed(schema) -> bool:
    """Every place a value can take in `schema` has a type, enum or const (objects with their
    properties closed and no open additional ones, arrays with closed items), and nothing the
    check below does not follow (a $ref, a combinator)."""
    if not isinstance(schema, dict) or not any(k in schema for k in _CONSTRAINTS):
        return False
    if any(k in schema for k in ("$ref", "$dynamicRef", "allOf", "anyOf", "oneOf", "not", "if", "patternProperties",
                                 "prefixItems", "additionalItems", "unevaluatedProperties", "unevaluatedItems",
                                 "dependentSchemas", "contains")):
        return False
    if "properties" in schema and not all(_closed(sub) for sub in schema["properties"].values()):
        return False
    types = schema.get("type")
    types = [types] if isinstance(types, str) else types or []
    extra = schema.get("additionalProperties", True)
    if "object" in types and extra is not False and not (isinstance(extra, dict) and _closed(extra)):
        return False
    if "items" in schema and not _closed(schema["items"]):
        return False
    return not ("array" in types and "items" not in schema)


def _probe_refuses_non_finite() -> bool:
    """Whether the compiled validator refuses NaN and infinity wherever a type, enum or const
    applies, as jsonschema-rs does (a value it cannot represent fits no constraint); checked on
    this install, so another version that lets them through loses only the shortcut."""
    cases = [({"type": ["number", "null"]}, v) for v in (math.nan, math.inf, -math.inf)]
    cases += [({"type": "object", "properties": {"a": {"enum": [None, 1]}}, "additionalProperties": False},
               {"a": math.nan}),
              ({"type": "array", "items": {"type": "integer"}}, [math.inf]),
              ({"type": "object", "additionalProperties": {"type": ["object", "null"], "properties":
                {"b": {"type": "number"}}, "additionalProperties": False}}, {"x": {"b": math.nan}})]
    try:
        return all(_closed(sch) and not jsonschema_rs.validator_for(sch).is_valid(v) for sch, v in cases)
    except Exception:
        return False


_FAST_REFUSES_NON_FINITE = _probe_refuses_non_finite()


@functools.cache
def _finite_when_valid(schema_name: str) -> bool:
    """A message the compiled validator takes for this schema holds no NaN or infinity."""
    return _FAST_REFUSES_NON_FINITE and _closed(load(f"zenoh/{schema_name}.schema.json"))


def _non_finite(value: Any, path: str = "") -> str | None:
    """The path of the first NaN or infinity in a message (JSON has no way to carry them), or None."""
    if isinstance(value, float):
        return None if math.isfinite(value) else (path or "(message)")
    if isinstance(value, dict):
        for k, v in value.items():
            found = _non_finite(v, f"{path}.{k}" if path else str(k))
            if found:
                return found
    elif isinstance(value, list):
        for i, v in enumerate(value):
            found = _non_finite(v, f"{path}.{i}" if path else str(i))
            if found:
                return found
    return None


def _all_finite(value: Any) -> bool:
    """True when `value` surely holds no NaN or infinity (then _non_finite would say None); False
    sends the caller to _non_finite for the path. No paths are built: the common case is cheap."""
    cls = value.__class__
    if cls is float:
        return value - value == 0.0  # inf - inf and nan - nan are nan
    if cls is dict:
        items = value.values()
    elif cls is list:
        items = value
    elif cls in (int, str, bool) or value is None:
        return True
    else:
        return False  # a subclass or another type: let _non_finite judge it
    for v in items:
        c = v.__class__
        if c is float:
            if v - v != 0.0:
                return False
        elif c is dict or c is list:
            if not _all_finite(v):
                return False
        elif not (v is None or c is int or c is str or c is bool):
            return False
    return True


def validate(schema_name: str, message: Any) -> dict:
    """Return `message` if it fits `schemas/zenoh/<schema_name>.schema.json`, else raise MessageError
    naming the first offending field (errors are ordered by path so the choice is deterministic).

    A compiled validator (jsonschema-rs, in Rust: about 5 times faster than fastjsonschema was on the
    sensor and motor messages, and over 100 times jsonschema) decides the common case, a valid
    message; jsonschema, the reference, judges and explains every message the fast one refuses (it
    refuses NaN and infinity, which the reference lets through: the finiteness check names them).
    Where every place of the schema is typed (all of ours: _finite_when_valid), the compiled
    validator's yes already means finite, and the finiteness check is left out."""
    try:
        fast_ok = _fast_validator(schema_name)(message)
    except Exception:
        fast_ok = False  # a value it cannot take in (a key that is not a string, ...): the reference judges
    if fast_ok:
        if _finite_when_valid(schema_name):
            return message
        errors = []
    else:
        errors = sorted(_validator(schema_name).iter_errors(message), key=lambda e: (list(map(str, e.path)), e.message))
    if not errors:
        bad = None if _all_finite(message) else _non_finite(message)
        if bad is not None:
            raise MessageError(schema_name, bad, "is not a finite number (NaN or infinity)")
        return message
    err = errors[0]
    path = ".".join(str(p) for p in err.path)
    if err.validator == "required":
        missing = next((r for r in err.validator_value if isinstance(err.instance, dict) and r not in err.instance), "?")
        path = f"{path}.{missing}" if path else missing
        raise MessageError(schema_name, path, "is required but missing")
    if err.validator == "additionalProperties":
        extra = sorted(set(err.instance) - set(err.schema.get("properties", {})))
        name = extra[0] if extra else "?"
        raise MessageError(schema_name, f"{path}.{name}" if path else name, "is not a field of this message")
    raise MessageError(schema_name, path or "(message)", err.message)


def _slow_canonical_json(message: Any) -> bytes:
    return json.dumps(message, sort_keys=True, separators=(",", ":"), ensure_ascii=False).encode("utf-8")


def _make_fast_encoder():
    """json.dumps builds an encoder on every call, a large part of its cost on a small message: this
    is the C encoder json.dumps(sort_keys=True, separators=(",", ":"), ensure_ascii=False) builds,
    made once (no circular-reference markers: a failure of any kind goes to json.dumps, which then
    raises its own error). None if this Python has no C encoder or it does not give json.dumps's
    bytes on a probe."""
    make = getattr(json.encoder, "c_make_encoder", None)
    if make is None:
        return None
    try:
        enc = make(None, json.JSONEncoder().default, json.encoder.encode_basestring, None, ":", ",", True, False, True)
        probe = {"z": [1, -0.0, 1e-07, 1e16, 0.1, True, None, "é\u2028\"\\"], "a": {"b": -3, "c": 2.5}, "é": ""}
        if "".join(enc(probe, 0)).encode("utf-8") != _slow_canonical_json(probe):
            return None
    except Exception:
        return None
    return enc


_FAST_ENCODER = _make_fast_encoder()


def canonical_json(message: Any) -> bytes:
    """The one byte form of a message: sorted keys, no spaces, UTF-8."""
    if _FAST_ENCODER is not None and message.__class__ is dict:
        try:
            return "".join(_FAST_ENCODER(message, 0)).encode("utf-8")
        except Exception:
            pass  # json.dumps says what is wrong (or, for a circular message, that it is circular)
    return _slow_canonical_json(message)
