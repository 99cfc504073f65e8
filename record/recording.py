"""Reading a recording: every message of an MCAP file in log-time order, with its metadata.
A file that is cut short or was never finished is refused with what is wrong and how to mend it.
Payloads the recorder kept raw (channels whose encoding is not json, see mcap_log.py) are not
among the records every reader goes through; they are in `refused`, under their zenoh key. The
Foxglove channels (topics under /foxglove/, record/foxglove.py) are in neither: they are derived
from the JSON channels for Foxglove, and no hexwire reader reads them."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from mcap.reader import make_reader

from hexwire import payload, schemas
from hexwire.record.foxglove import is_foxglove_topic
from hexwire.record.mcap_log import NOT_OBJECT

PROGRESS_EVERY = 2000


class RecordingError(ValueError):
    pass


@dataclass(frozen=True)
class Record:
    log_time_ns: int
    key: str
    name: str | None      # key-table name ("sensor_ranges", ...) or None for keys outside the table
    robot: str | None
    data: bytes
    message: dict | None  # the JSON object, or None if the payload was not one
    refused: str | None = None  # for a payload kept raw: why (hexwire.payload's reason, or not_object)


@dataclass(frozen=True)
class Recording:
    path: str
    records: tuple[Record, ...]   # the messages of the JSON channels
    metadata: dict[str, dict[str, str]]
    channels: dict[str, tuple[str, str | None]]  # topic -> (message encoding, schema name), Foxglove's left out
    refused: tuple[Record, ...] = ()  # payloads kept raw, in log-time order, `key` their zenoh key

    @property
    def robot(self) -> str | None:
        meta = self.metadata.get("hexwire", {}).get("robot")
        if meta:
            return meta
        robots = sorted({r.robot for r in self.records if r.robot})
        return robots[0] if robots else None

    @property
    def duration_ns(self) -> int:
        return self.records[-1].log_time_ns - self.records[0].log_time_ns if self.records else 0


def _record(log_time: int, topic: str, data: bytes, refused: str | None = None) -> Record:
    found = schemas.match_key(topic)
    name, robot = (found[0]["name"], found[1].get("robot")) if found else (None, None)
    message = None
    if refused is None:
        try:
            message = payload.parse(data)
        except payload.PayloadError:
            message = None
    return Record(log_time, topic, name, robot, bytes(data), message if isinstance(message, dict) else None, refused)


def load(path: str, progress: Callable[[int, int], None] | None = None) -> Recording:
    """progress(messages read, messages in the file), if given, every PROGRESS_EVERY messages."""
    try:
        f = open(path, "rb")
    except OSError as exc:
        raise RecordingError(f"{path}: {exc.strerror}") from None
    with f:
        try:
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is None:
                raise RecordingError(f"{path}: the file has no summary: it was never finished (the recorder was "
                                     f"killed, or the file is cut short); `hexwire record --recover {path} OUT` "
                                     f"keeps every complete message")
            metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            channels = {c.topic: (c.message_encoding, summary.schemas[c.schema_id].name if c.schema_id else None)
                        for c in summary.channels.values() if not is_foxglove_topic(c.topic)}
            records, refused = [], []
            total = summary.statistics.message_count if summary.statistics else 0
            for i, (_, c, m) in enumerate(reader.iter_messages(log_time_order=True)):
                if progress is not None and i % PROGRESS_EVERY == 0:
                    progress(i, total)
                if is_foxglove_topic(c.topic):
                    continue  # the Foxglove channels (foxglove.py): derived for players, not ours to read
                if c.message_encoding == "json":
                    records.append(_record(m.log_time, c.topic, m.data))
                else:
                    refused.append(_record(m.log_time, c.metadata.get("key", c.topic), m.data,
                                           c.metadata.get("reason", NOT_OBJECT)))
        except RecordingError:
            raise
        except Exception as exc:  # mcap raises several types for a damaged file
            raise RecordingError(f"{path}: not a readable MCAP file ({type(exc).__name__}: {exc}); if it was cut "
                                 f"short, `hexwire record --recover {path} OUT` keeps every complete message") from None
    if progress is not None:
        progress(len(records) + len(refused), total)
    return Recording(path, tuple(records), metadata, channels, tuple(refused))
