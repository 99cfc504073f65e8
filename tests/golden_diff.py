"""The first difference between two MCAP recordings, told as a person needs it to find the cause:
the first differing message (channel, log time, sequence, the payload fields that differ), or the
header, metadata or channels when the messages are all the same."""

from __future__ import annotations

import json
from dataclasses import dataclass
from datetime import datetime, timedelta, timezone

from mcap.reader import make_reader

MAX_FIELDS = 6  # differing payload fields shown


@dataclass(frozen=True)
class Msg:
    topic: str
    log_time: int
    publish_time: int
    sequence: int
    data: bytes

    def same(self, other: "Msg") -> bool:
        return (self.topic, self.log_time, self.publish_time, self.sequence, self.data) == \
            (other.topic, other.log_time, other.publish_time, other.sequence, other.data)


@dataclass
class Contents:
    library: str
    profile: str
    metadata: dict[str, dict[str, str]]
    channels: dict[str, tuple[str, str | None, dict[str, str]]]  # topic -> (encoding, schema name, metadata)
    schemas: dict[str, bytes]                                    # schema name -> data
    messages: list[Msg]


def metadata(path: str) -> dict[str, dict[str, str]]:
    """The metadata records alone (without reading the messages)."""
    with open(path, "rb") as f:
        return {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}


def read(path: str) -> Contents:
    with open(path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        schemas = {s.name: bytes(s.data) for s in summary.schemas.values()} if summary else {}
        channels = {}
        if summary:
            for c in summary.channels.values():
                s = summary.schemas.get(c.schema_id)
                channels[c.topic] = (c.message_encoding, s.name if s else None, dict(c.metadata))
        messages = [Msg(c.topic, m.log_time, m.publish_time, m.sequence, bytes(m.data))
                    for _, c, m in reader.iter_messages(log_time_order=False)]
    return Contents(header.library, header.profile, metadata, channels, schemas, messages)


def _when(log_time: int, epoch_ns: int | None) -> str:
    utc = datetime(1970, 1, 1, tzinfo=timezone.utc) + timedelta(microseconds=log_time // 1000)
    text = f"{log_time} ns ({utc.strftime('%Y-%m-%dT%H:%M:%S.%f')}Z"
    if epoch_ns is not None:
        text += f", {(log_time - epoch_ns) / 1e9:.6f} s simulated"
    return text + ")"


def _flatten(value, prefix: str = "") -> dict[str, object]:
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            out.update(_flatten(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    if isinstance(value, list):
        out = {}
        for i, v in enumerate(value):
            out.update(_flatten(v, f"{prefix}[{i}]"))
        return out
    return {prefix: value}


def payload_diff(expected: bytes, got: bytes) -> str:
    """The differing fields of two JSON payloads (`field: expected -> got`), else the bytes around
    the first differing one."""
    try:
        a, b = _flatten(json.loads(expected)), _flatten(json.loads(got))
    except ValueError:
        a = b = None
    if a is not None and b is not None and (a != b):
        missing = object()
        fields = [k for k in list(a) + [k for k in b if k not in a] if a.get(k, missing) != b.get(k, missing)]
        shown = [f"{k}: {json.dumps(a[k]) if k in a else '(absent)'} -> {json.dumps(b[k]) if k in b else '(absent)'}"
                 for k in fields[:MAX_FIELDS]]
        more = f"; and {len(fields) - MAX_FIELDS} more fields" if len(fields) > MAX_FIELDS else ""
        return "; ".join(shown) + more
    i = next((i for i, (x, y) in enumerate(zip(expected, got)) if x != y), min(len(expected), len(got)))
    return (f"bytes differ from offset {i}: {expected[max(0, i - 20):i + 40]!r} -> {got[max(0, i - 20):i + 40]!r}"
            f" (lengths {len(expected)} and {len(got)})")


def _describe(m: Msg, epoch_ns: int | None) -> str:
    return f"{m.topic}, log time {_when(m.log_time, epoch_ns)}, publish time {m.publish_time}, sequence {m.sequence}"


def _dict_diff(a: dict, b: dict) -> str:
    keys = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
    shown = [f"{k}: {a.get(k, '(absent)')!r:.120} -> {b.get(k, '(absent)')!r:.120}" for k in keys[:MAX_FIELDS]]
    return "; ".join(shown) + (f"; and {len(keys) - MAX_FIELDS} more" if len(keys) > MAX_FIELDS else "")


def first_difference(expected_path: str, got_path: str) -> str | None:
    """None when the two files are the same bytes; else what differs first, in a few lines."""
    with open(expected_path, "rb") as f:
        exp_bytes = f.read()
    with open(got_path, "rb") as f:
        got_bytes = f.read()
    if exp_bytes == got_bytes:
        return None
    exp, got = read(expected_path), read(got_path)
    epoch = exp.metadata.get("hexwire", {}).get("log_time_epoch_ns")
    epoch_ns = int(epoch) if epoch and epoch.isdigit() else None
    differing = sum(1 for a, b in zip(exp.messages, got.messages) if not a.same(b))
    for i, (a, b) in enumerate(zip(exp.messages, got.messages)):
        if not a.same(b):
            lines = [f"message #{i} of {len(exp.messages)} differs first ({differing} of the messages both "
                     f"files have differ; {len(exp.messages)} expected, {len(got.messages)} re-recorded)",
                     f"  expected: {_describe(a, epoch_ns)}",
                     f"  got:      {_describe(b, epoch_ns)}"]
            if a.topic == b.topic and a.data != b.data:
                lines.append(f"  payload:  {payload_diff(a.data, b.data)}")
            elif a.topic != b.topic:
                lines.append(f"  expected payload: {a.data[:160]!r}\n  got payload:      {b.data[:160]!r}")
            return "\n".join(lines)
    if len(exp.messages) != len(got.messages):
        n = min(len(exp.messages), len(got.messages))
        longer, which = (exp, "expected") if len(exp.messages) > n else (got, "re-recorded")
        return (f"the first {n} messages are the same, then the {which} file has "
                f"{len(longer.messages) - n} more, the first: {_describe(longer.messages[n], epoch_ns)}")
    if exp.metadata != got.metadata:
        names = sorted(set(exp.metadata) | set(got.metadata))
        return "same messages; metadata differs: " + "; ".join(
            f"record {n!r}: {_dict_diff(exp.metadata.get(n, {}), got.metadata.get(n, {}))}"
            for n in names if exp.metadata.get(n) != got.metadata.get(n))
    if exp.channels != got.channels or exp.schemas != got.schemas:
        return (f"same messages; channels or schemas differ: channels {_dict_diff(exp.channels, got.channels)}; "
                f"schemas {_dict_diff(exp.schemas, got.schemas)}")
    if (exp.library, exp.profile) != (got.library, got.profile):
        return f"same messages; header differs: library {exp.library!r} -> {got.library!r}"
    return (f"same messages, metadata, channels and schemas, but the bytes differ ({len(exp_bytes)} and "
            f"{len(got_bytes)} bytes): the chunking or compression changed (the mcap or zstandard package?)")
