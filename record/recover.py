"""`hexwire record --recover BROKEN OUT`: keep every complete message of an MCAP file that was
never finished (kill -9, power loss) or was cut short, and write it out as a proper MCAP file.
The messages of BROKEN's complete chunks come first; then those of its side journal
(`BROKEN.journal`, see journal.py) that the chunks lack, matched by their index in the file."""

from __future__ import annotations

import os
from dataclasses import dataclass

from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import MAGIC_SIZE, StreamReader
from mcap.writer import MCAP0_MAGIC

from hexwire import __version__
from hexwire.record import journal
from hexwire.record.foxglove import is_foxglove_topic
from hexwire.record.mcap_log import REFUSED_METADATA, McapLog


class RecoverError(ValueError):
    """BROKEN cannot be recovered at all: it is missing, unreadable or not an MCAP file. Nothing is
    written to OUT."""


@dataclass
class Recovered:
    messages: int
    channels: int
    stopped_by: str           # why reading stopped: "end of file" or the error that ended it
    from_journal: int = 0     # of `messages`, how many came from the journal
    journal: str | None = None  # the journal read, if any, and why its reading stopped
    missing: int = 0          # messages between the chunks and the journal that neither holds


def recover(broken: str, out: str, journal_file: str | None = None) -> Recovered:
    """`journal_file` defaults to BROKEN.journal when that exists. RecoverError when BROKEN is not
    a file or does not begin with the MCAP magic (a recorder writes it before anything else)."""
    try:
        with open(broken, "rb") as f:
            head = f.read(MAGIC_SIZE)
    except OSError as exc:
        raise RecoverError(f"{broken}: {exc.strerror.lower() if exc.strerror else exc}") from None
    if head != MCAP0_MAGIC:
        what = "it is empty" if not head else f"it begins with {head[:MAGIC_SIZE]!r}, not the MCAP magic"
        raise RecoverError(f"{broken}: not an MCAP file ({what}); nothing to recover")
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    metadata: list[Metadata] = []
    messages: list[Message] = []
    stopped_by = "end of file"
    with open(broken, "rb") as f:
        try:
            for record in StreamReader(f, validate_crcs=True).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append(record)
                elif isinstance(record, Metadata):
                    metadata.append(record)
        except Exception as exc:  # the reader's errors for a cut or corrupt tail vary by where it is cut
            stopped_by = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    if journal_file is None and os.path.isfile(journal.journal_path(broken)):
        journal_file = journal.journal_path(broken)
    entries, journal_stop = journal.read(journal_file) if journal_file else ([], None)
    # the journal indexes our messages only, not the Foxglove ones derived from them (mcap_log.py)
    ours = sum(1 for m in messages if not (m.channel_id in channels and is_foxglove_topic(channels[m.channel_id].topic)))
    later = [e for e in entries if e.index >= ours]  # the rest are in the chunks already
    missing = later[0].index - ours if later else 0
    with open(out, "wb") as f:
        log = McapLog(f, None, library=f"hexwire {__version__} (recovered)")
        for m in metadata:
            if m.name != REFUSED_METADATA:  # counted again from what is kept
                log.add_metadata(m.name, dict(m.metadata))
        channel_ids = log.adopt(schemas, channels)
        for m in messages:
            if m.channel_id in channel_ids:
                log.add(channel_ids[m.channel_id], m.log_time, m.data, m.publish_time, m.sequence)
        for e in later:
            log.write(e.key, e.payload, e.log_time_ns)
        log.finish()
    return Recovered(log.messages, log.channels, stopped_by, len(later),
                     None if journal_file is None else f"{journal_file}: {journal_stop}", missing)
