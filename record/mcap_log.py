"""Writing zenoh messages to MCAP: one channel per key, message encoding json, schema encoding
jsonschema with the schema from schemas/ (so Foxglove and rerun open the files), log time =
receive time, publish time = the message's stamp_ns, zstd chunks.

Every payload is read with hexwire.payload.parse. One that it refuses (too large, not UTF-8, too
deep, ...) or that is JSON but not an object is kept as it came, byte for byte, on a raw channel
of its own: topic `hexwire/refused/<key>/<reason>`, message encoding application/octet-stream,
no schema, channel metadata {"key": <key>, "reason": <reason>}. Readers that want JSON skip
every channel whose encoding is not json. A finished file with refused payloads has a metadata
record `hexwire_refused` ("<key> <reason>" -> count). Messages that are JSON objects stay on the
key's JSON channel whether or not they match its schema: the recorder keeps what was said, the
schema on the channel lets a reader check it."""

from __future__ import annotations

import json
from collections import Counter
from typing import BinaryIO

from mcap.records import Channel, Schema

from hexwire import __version__, payload, schemas
from hexwire.record import foxglove, foxglove_protobuf
from hexwire.record.mcap_writer import ChunkedWriter

CHUNK_SIZE = 256 * 1024
FOXGLOVE_ENCODING = "protobuf"             # the Foxglove channels (foxglove.py), topics under /foxglove/
RAW_ENCODING = "application/octet-stream"  # payloads refused by hexwire.payload or not a JSON object
REFUSED_PREFIX = "hexwire/refused/"
NOT_OBJECT = "not_object"                  # valid JSON, but an array, a string, a number, ...
RAW_REASONS = payload.REASONS + (NOT_OBJECT,)
REFUSED_METADATA = "hexwire_refused"
# A key's Foxglove views: a bucket of VIEW_BURST, refilled at VIEW_RATE_HZ by the messages' own
# stamps (so a burst after a WiFi stall, stamps 40 ms apart, and a transaction's frames sharing one
# stamp keep a view each). The JSON channel keeps every message; a flood (the recorder's throughput
# table: one key at 30k/s) spends its time on the record, not on views no panel could draw.
VIEW_RATE_HZ = 200.0
VIEW_BURST = 64.0
THINNED_METADATA = "hexwire_foxglove_thinned"   # key -> messages left without their views


def refused_topic(key: str, reason: str) -> str:
    return f"{REFUSED_PREFIX}{key}/{reason}"


def classify(data: bytes) -> tuple[dict | None, str | None, str]:
    """(the JSON object, None, "") for a payload that is one, else (None, reason, detail)."""
    try:
        value = payload.parse(data)
    except payload.PayloadError as exc:
        return None, exc.reason, exc.detail
    if not isinstance(value, dict):
        return None, NOT_OBJECT, f"a JSON {type(value).__name__}, not an object"
    return value, None, ""


class McapLog:
    """`metadata` becomes the `hexwire` metadata record (None: none, e.g. when recovering a file,
    whose records are copied with add_metadata).

    Beside our channels, every JSON message that foxglove.py maps is followed by its Foxglove
    messages on channels of their own (topics under /foxglove/, message and schema encoding
    protobuf, the foxglove-sdk's schemas), at most VIEW_RATE_HZ a key by its stamps after a burst of VIEW_BURST; `walls`: the maze's wall segments for the scene (None:
    the maze is not known, the scene has the robot only); `foxglove_on=False`: none. Those messages
    are not counted in `messages` (the journal indexes our messages only)."""

    def __init__(self, stream: BinaryIO, metadata: dict[str, str] | None, library: str | None = None,
                 walls: list | None = None, foxglove_on: bool = True):
        self._stream = stream
        self._w = ChunkedWriter(stream, CHUNK_SIZE)
        self._w.start(profile="", library=library or f"hexwire {__version__}")
        if metadata is not None:
            self.add_metadata("hexwire", metadata)
        self._schema_ids: dict[str, int] = {}          # schema record name -> id
        self._json_channels: dict[str, int] = {}       # key -> channel id
        self._raw_channels: dict[tuple[str, str], int] = {}  # (key, reason) -> channel id
        self._raw_of: dict[int, str] = {}              # raw channel id -> "<key> <reason>"
        self.refused: Counter = Counter()              # "<key> <reason>" -> messages written
        self.messages = 0
        self._mapper = foxglove_protobuf.Mapper(walls) if foxglove_on else None
        self._fox_channels: dict[str, int] = {}        # Foxglove topic -> channel id
        self._fox_ids: set[int] = set()
        # key -> (its JSON channel, its Foxglove mapping or None), made at the key's first message
        self._keys: dict[str, tuple[int, object]] = {}
        self.foxglove_messages = 0
        self._views: dict[str, tuple[float, int]] = {}  # key -> (views it may make now, the stamp then)
        self.thinned: Counter = Counter()              # key -> messages written without their views

    def add_metadata(self, name: str, data: dict) -> None:
        self._w.add_metadata(name, {k: str(v) for k, v in sorted(data.items())})

    def _schema_id(self, key: str) -> int:
        found = schemas.match_key(key)
        name = schemas.schema_name_of(found[0]) if found else None
        if name is None:
            return 0  # a key outside the key table: schemaless JSON
        record_name = f"hexwire.{name}"
        if record_name not in self._schema_ids:
            data = json.dumps(schemas.load(f"zenoh/{name}.schema.json"), sort_keys=True).encode()
            self._schema_ids[record_name] = self._w.register_schema(record_name, "jsonschema", data)
        return self._schema_ids[record_name]

    def _json_channel(self, key: str) -> int:
        if key not in self._json_channels:
            self._json_channels[key] = self._w.register_channel(key, "json", self._schema_id(key))
        return self._json_channels[key]

    def _raw_channel(self, key: str, reason: str) -> int:
        if (key, reason) not in self._raw_channels:
            cid = self._w.register_channel(refused_topic(key, reason), RAW_ENCODING, 0, {"key": key, "reason": reason})
            self._raw_channels[(key, reason)] = cid
            self._raw_of[cid] = f"{key} {reason}"
        return self._raw_channels[(key, reason)]

    def _key(self, key: str) -> tuple[int, object]:
        found = schemas.match_key(key)
        mapping = self._mapper.encoder(found[0]["name"], found[1].get("robot")) if found and self._mapper else None
        state = self._keys[key] = (self._json_channel(key), mapping)
        return state

    def write(self, key: str, data: bytes, log_time_ns: int) -> tuple[str, str] | None:
        """Writes one message; returns (reason, detail) when it went to a raw channel, else None."""
        if type(data) is not bytes:
            data = bytes(data)
        message, reason, detail = classify(data)
        if message is None:
            self.add(self._raw_channel(key, reason), log_time_ns, data, log_time_ns, 0)
            return reason, detail
        stamp, seq = message.get("stamp_ns"), message.get("seq")
        publish = stamp if isinstance(stamp, int) and 0 <= stamp < 2**64 else log_time_ns
        sequence = seq & 0xFFFFFFFF if isinstance(seq, int) and seq >= 0 else 0
        channel, mapping = self._keys.get(key) or self._key(key)
        add = self._w.add_message
        add(channel, log_time_ns, data, publish, sequence)
        self.messages += 1
        if mapping is not None:
            tokens, last = self._views.get(key, (VIEW_BURST, publish))
            if publish >= last:
                tokens = min(VIEW_BURST, tokens + (publish - last) * (VIEW_RATE_HZ / 1e9))
            else:  # the stamps went back (a restarted source): a full bucket
                tokens = VIEW_BURST
            if tokens < 1.0:
                self._views[key] = (tokens, publish)
                self.thinned[key] += 1
                return None
            self._views[key] = (tokens - 1.0, publish)
            for topic, kind, encoded in mapping(message, log_time_ns):
                add(self._fox_channels.get(topic) or self._fox_channel(topic, kind), log_time_ns, encoded, log_time_ns, 0)
                self.foxglove_messages += 1
        return None

    def _fox_channel(self, topic: str, kind) -> int:
        if topic not in self._fox_channels:
            schema = kind.get_schema()
            if schema.name not in self._schema_ids:
                self._schema_ids[schema.name] = self._w.register_schema(schema.name, schema.encoding, schema.data)
            self._fox_channels[topic] = self._w.register_channel(topic, FOXGLOVE_ENCODING, self._schema_ids[schema.name])
            self._fox_ids.add(self._fox_channels[topic])
        return self._fox_channels[topic]

    def add(self, channel_id: int, log_time_ns: int, data: bytes, publish_time_ns: int, sequence: int) -> None:
        """One message on a channel this log registered (write() or adopt())."""
        self._w.add_message(channel_id, log_time_ns, data, publish_time_ns, sequence)
        if channel_id in self._fox_ids:
            self.foxglove_messages += 1
            return
        self.messages += 1
        if channel_id in self._raw_of:
            self.refused[self._raw_of[channel_id]] += 1

    def adopt(self, schema_records: dict[int, Schema], channel_records: dict[int, Channel]) -> dict[int, int]:
        """Registers another file's schemas and channels here (recovery), so that write() puts later
        messages of the same key on the same channel; returns their old id -> new id."""
        schema_ids = {}
        for sid, s in schema_records.items():
            schema_ids[sid] = self._schema_ids.get(s.name) or self._w.register_schema(s.name, s.encoding, s.data)
            self._schema_ids.setdefault(s.name, schema_ids[sid])
        out = {}
        for cid, c in channel_records.items():
            new = out[cid] = self._w.register_channel(c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0),
                                                      dict(c.metadata))
            if c.message_encoding == "json":
                self._json_channels.setdefault(c.topic, new)
            elif foxglove.is_foxglove_topic(c.topic):
                self._fox_channels.setdefault(c.topic, new)
                self._fox_ids.add(new)
            else:  # a raw channel; one of an older recorder has the key as topic and no reason
                key, reason = c.metadata.get("key", c.topic), c.metadata.get("reason", NOT_OBJECT)
                self._raw_channels.setdefault((key, reason), new)
                self._raw_of[new] = f"{key} {reason}"
        return out

    @property
    def channels(self) -> int:
        return len(self._json_channels) + len(self._raw_channels)

    def flush(self) -> None:
        """Close the open chunk and hand everything to the OS (no fsync)."""
        self._w.flush()

    def finish(self, extra_metadata: dict[str, dict] | None = None) -> None:
        for name, data in (extra_metadata or {}).items():
            self.add_metadata(name, data)
        if self.refused:
            self.add_metadata(REFUSED_METADATA, dict(self.refused))
        if self.thinned:
            self.add_metadata(THINNED_METADATA, dict(self.thinned))
        self._w.finish()
        self._stream.flush()
