"""Reader of schemas/vectors/ax12.txt (format in that file's header), shared by the tests."""

from __future__ import annotations

from dataclasses import dataclass

from hexwire import schemas
from vectors import rows

VECTOR_FILE = schemas.schemas_dir() / "vectors" / "ax12.txt"
VERDICTS = ("ok", "bad_checksum", "bad_header", "bad_length", "truncated")


@dataclass(frozen=True)
class Ax12Vector:
    line: int
    name: str
    packet: str               # instruction | status
    data: bytes
    verdict: str
    servo_id: int | None
    instr: str | None         # instruction lines: the instruction's name
    error: int | None         # status lines: the error bits
    params: bytes

    def __str__(self) -> str:
        return f"{self.packet} {self.name} (ax12.txt:{self.line})"


def _fields(path, lineno: int, packet: str, text: str) -> tuple[int | None, str | None, int | None, bytes]:
    if not text:
        return None, None, None, b""
    head, sep, params = text.partition("params=")
    if not sep:
        raise ValueError(f"{path}:{lineno}: fields: expected 'id=.. {'instr' if packet == 'instruction' else 'error'}=.. params=..'")
    kv = dict(p.split("=", 1) for p in head.split())
    want = {"id", "instr"} if packet == "instruction" else {"id", "error"}
    if set(kv) != want:
        raise ValueError(f"{path}:{lineno}: fields: expected {sorted(want)} before params, got {sorted(kv)}")
    return (int(kv["id"]), kv.get("instr"), int(kv["error"]) if "error" in kv else None,
            bytes.fromhex(params))


def load(path=VECTOR_FILE) -> list[Ax12Vector]:
    out = []
    for lineno, cols in rows(path):
        name, packet, hexbytes, verdict, fields = cols
        if packet not in ("instruction", "status"):
            raise ValueError(f"{path}:{lineno}: packet {packet!r}: expected instruction or status")
        if verdict not in VERDICTS:
            raise ValueError(f"{path}:{lineno}: verdict {verdict!r}: expected one of {', '.join(VERDICTS)}")
        servo_id, instr, error, params = _fields(path, lineno, packet, fields)
        if verdict in ("ok", "bad_checksum") and servo_id is None:
            raise ValueError(f"{path}:{lineno}: an {verdict} line needs its fields")
        out.append(Ax12Vector(lineno, name, packet, bytes.fromhex(hexbytes), verdict, servo_id, instr, error, params))
    return out


def by_name(packet: str, name: str) -> Ax12Vector:
    """One line, e.g. by_name("status", "manual_status_temperature_32_id1")."""
    for v in load():
        if v.packet == packet and v.name == name:
            return v
    raise KeyError(f"no {packet} vector {name!r} in {VECTOR_FILE}")
