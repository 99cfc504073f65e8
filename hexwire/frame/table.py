"""The message table of schemas/messages.json as Python objects."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

from .. import schemas

_SPEC = schemas.load("messages.json")
PROTOCOL: dict = _SPEC["protocol"]
V2: dict = _SPEC["v2"]
RAW_BYTES: dict[str, int] = {r["name"]: r["value"] for r in _SPEC["raw_bytes"]}
FIELD_BYTES: dict[str, int | None] = {name: t["bytes"] for name, t in _SPEC["field_types"].items()}
ERROR_CODES: tuple[str, ...] = tuple(e["name"] for e in _SPEC["errors"])
ERROR_DOCS: dict[str, str] = {e["name"]: e["doc"] for e in _SPEC["errors"]}


@dataclass(frozen=True)
class FieldDef:
    name: str
    type: str
    unit: str
    byte_order: str = "little"
    scale: float | None = None
    invalid: int | None = None
    minimum: float | None = None
    maximum: float | None = None
    max_bytes: int | None = None
    enum: tuple[str, ...] | None = None
    default: int | None = None
    doc: str = ""

    @cached_property
    def size(self) -> int | None:
        return FIELD_BYTES[self.type]


@dataclass(frozen=True)
class MessageDef:
    id: int
    name: str
    direction: str
    units: tuple[str, ...]
    fields: tuple[FieldDef, ...]
    doc: str

    @property
    def multi(self) -> bool:
        return self.id >= PROTOCOL["multi_byte_id_min"]

    @cached_property
    def fixed_length(self) -> int:
        return sum(f.size or 0 for f in self.fields)

    @cached_property
    def length_range(self) -> tuple[int, int]:
        """Allowed payload lengths (inclusive)."""
        extra = sum(f.max_bytes or 0 for f in self.fields if f.size is None)
        return self.fixed_length, self.fixed_length + extra


def _field(d: dict) -> FieldDef:
    return FieldDef(
        name=d["name"], type=d["type"], unit=d.get("unit", ""), byte_order=d.get("byte_order", "little"),
        scale=d.get("scale"), invalid=d.get("invalid"), minimum=d.get("min"), maximum=d.get("max"),
        max_bytes=d.get("max_bytes"), enum=tuple(d["enum"]) if "enum" in d else None,
        default=d.get("default"), doc=d.get("doc", ""),
    )


MESSAGES: tuple[MessageDef, ...] = tuple(
    MessageDef(id=m["id"], name=m["name"], direction=m["direction"], units=tuple(m["units"]),
               fields=tuple(_field(f) for f in m["fields"]), doc=m["doc"])
    for m in _SPEC["messages"]
)
_BY_ID = {m.id: m for m in MESSAGES}
_BY_NAME = {m.name: m for m in MESSAGES}


def by_id(message_id: int) -> MessageDef | None:
    return _BY_ID.get(message_id)


def by_name(name: str) -> MessageDef:
    try:
        return _BY_NAME[name]
    except KeyError:
        raise KeyError(f"unknown message '{name}'; known: {', '.join(sorted(_BY_NAME))}") from None
