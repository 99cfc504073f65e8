"""record/mcap_writer.py writes what the mcap package's Writer writes, byte for byte, for the same
calls: generated sequences of schemas, channels, metadata, messages (out of time order, on many
channels, across chunk boundaries), flushes and the finish; and the file reads back with the
mcap reader, CRCs checked."""

import io
import random

import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from hexwire.record.mcap_writer import ChunkedWriter


def _calls(seed: int) -> list[tuple]:
    rng = random.Random(seed)
    calls, schemas, channels = [("start", "", f"lib {seed}")], 0, 0
    t = rng.randrange(0, 2**40)
    for _ in range(rng.randrange(1, 600)):
        what = rng.random()
        if what < 0.03 or channels == 0:
            if rng.random() < 0.5:
                schemas += 1
                calls.append(("schema", f"s{schemas}", rng.choice(["jsonschema", "protobuf"]), rng.randbytes(rng.randrange(0, 300))))
            channels += 1
            meta = {"key": f"k{channels}", "reason": "r"} if rng.random() < 0.3 else {}
            calls.append(("channel", f"/t/{channels}", "json", rng.randrange(0, schemas + 1), meta))
        elif what < 0.05:
            calls.append(("metadata", f"m{len(calls)}", {f"k{i}": rng.choice(["", "v", "é" * 3]) for i in range(rng.randrange(0, 4))}))
        elif what < 0.07:
            calls.append(("flush",))
        else:
            t += rng.randrange(-10**6, 10**7)  # now and then earlier than the last
            t = max(t, 0)
            calls.append(("message", rng.randrange(1, channels + 1), t, rng.randbytes(rng.randrange(0, 2000)),
                          rng.randrange(0, 2**64), rng.randrange(0, 2**32)))
    calls.append(("finish",))
    return calls


def _play(writer, calls) -> None:
    for call in calls:
        name, args = call[0], call[1:]
        if name == "start":
            writer.start(profile=args[0], library=args[1])
        elif name == "schema":
            writer.register_schema(*args)
        elif name == "channel":
            writer.register_channel(*args)
        elif name == "metadata":
            writer.add_metadata(*args)
        elif name == "message":
            writer.add_message(*args)
        elif name == "flush":
            writer.flush()
        else:
            writer.finish()


@pytest.mark.parametrize("seed", range(40))
@pytest.mark.parametrize("chunk_size", [1024, 64 * 1024, 256 * 1024])
def test_the_same_bytes_as_the_mcap_packages_writer(seed, chunk_size):
    calls = _calls(seed)
    theirs, ours = io.BytesIO(), io.BytesIO()
    _play(Writer(theirs, chunk_size=chunk_size, compression=CompressionType.ZSTD), calls)
    _play(ChunkedWriter(ours, chunk_size), calls)
    assert ours.getvalue() == theirs.getvalue()
    ours.seek(0)
    reader = make_reader(ours, validate_crcs=True)
    sent = [c for c in calls if c[0] == "message"]
    assert reader.get_summary().statistics.message_count == len(sent)
    got = [(c.id, m.log_time, m.data, m.publish_time, m.sequence) for _, c, m in reader.iter_messages(log_time_order=False)]
    assert got == [c[1:] for c in sent]


def test_a_file_without_messages():
    theirs, ours = io.BytesIO(), io.BytesIO()
    calls = [("start", "", "x"), ("metadata", "hexwire", {"a": "b"}), ("schema", "s", "jsonschema", b"{}"),
             ("channel", "/a", "json", 1, {}), ("flush",), ("finish",)]
    _play(Writer(theirs, chunk_size=1024, compression=CompressionType.ZSTD), calls)
    _play(ChunkedWriter(ours, 1024), calls)
    assert ours.getvalue() == theirs.getvalue()
