"""The edge's fast reply decode (codec.parse_exact, fields.values without the dicts) against what it
stands in for: a reply that is exactly one valid frame gives the byte Decoder's Frame and
decode_fields' values (or its FieldError); any other goes to the Decoder for its FrameError."""

import random

import pytest

from hexwire.edge.transactions import _decode_reply
from hexwire.frame import Decoder, FieldError, Frame, FrameError, encode_frame, parse_exact, to_v2
from hexwire.frame.codec import GARBAGE, START, _ones
from hexwire.frame.fields import decode_fields, values
from hexwire.frame.table import MESSAGES

from vectors import load


def byte_decoder_frame(data, v2_only):
    """The Decoder's Frame when it completes one at exactly the last byte, fed from the first."""
    dec = Decoder(v2_only)
    for i, b in enumerate(data):
        out = dec.feed(b)
        if out is not None:
            return out if isinstance(out, Frame) and i == len(data) - 1 else None
    return None


def check(data, v2):
    """parse_exact against the Decoder, and the reply decode against decode_fields: a reply that is
    exactly one valid frame takes the fast path to the Decoder's frame and decode_fields' values (or
    its FieldError); any other goes to the Decoder (unchanged) for its FrameError."""
    fast = parse_exact(data, v2)
    if data[:1] != bytes([GARBAGE]):  # the Decoder skips garbage bytes; parse_exact refuses them
        assert fast == byte_decoder_frame(data, v2), data.hex(" ")
    elif fast is not None:
        pytest.fail(f"parse_exact took a leading garbage byte: {data.hex(' ')}")
    out, vals = _decode_reply.__wrapped__(data, v2)
    if fast is None:
        assert isinstance(out, FrameError) and vals is None, data.hex(" ")
        return None
    assert out == fast and type(out.payload) is bytes
    try:
        want = {k: v["value"] for k, v in decode_fields(out).items()}
    except FieldError as exc:
        assert isinstance(vals, FieldError) and str(vals) == str(exc)
        return fast
    assert [(k, type(v), v) for k, v in vals.items()] == [(k, type(v), v) for k, v in want.items()]  # True is not 1
    return fast


def random_payload(rng, msg):
    lo, hi = msg.length_range
    return rng.randbytes(rng.randint(lo, hi))


def valid_frames(rng, per_message):
    for msg in MESSAGES:
        for _ in range(per_message):
            frame = encode_frame(msg.id, random_payload(rng, msg))
            yield frame
            yield to_v2(frame)


@pytest.mark.parametrize("vec", load(), ids=str)
def test_every_vector_decodes_as_the_byte_decoder_does(vec):
    for v2 in (False, True):
        check(vec.data, v2)
        check(vec.data.lstrip(b"\0"), v2)


def test_every_message_in_both_forms_takes_the_fast_path():
    rng = random.Random(1)
    for data in valid_frames(rng, 40):
        v2 = data[0] == START
        assert check(data, v2) is not None, data.hex(" ")
        assert check(data, False) is not None, data.hex(" ")


def test_every_byte_of_every_1_byte_field_gives_the_same_value_or_error():
    rng = random.Random(2)
    for msg in MESSAGES:
        lo, _ = msg.length_range
        pos = 0
        for f in msg.fields:
            if f.size == 1:
                for b in range(256):
                    payload = bytearray(rng.randbytes(lo))
                    payload[pos] = b
                    check(to_v2(encode_frame(msg.id, bytes(payload))), True)
            pos += f.size or 0


def mutations(rng, frame):
    i = rng.randrange(len(frame))
    flipped = bytearray(frame)
    flipped[i] ^= rng.randint(1, 255)
    one_bit = bytearray(frame)
    one_bit[i] ^= 1 << rng.randrange(8)
    yield bytes(flipped)
    yield bytes(one_bit)
    yield frame[:rng.randrange(len(frame))]
    yield frame + rng.randbytes(rng.randint(1, 3))
    yield bytes([GARBAGE]) + frame
    yield frame[1:]
    yield bytes([START]) + frame


def test_seeded_fuzz_decodes_as_the_byte_decoder_does():
    rng = random.Random(20240601)
    inputs = [rng.randbytes(rng.randint(0, 26)) for _ in range(2000)]
    inputs += [bytes([START]) + rng.randbytes(rng.randint(0, 24)) for _ in range(500)]
    inputs += [m for frame in valid_frames(rng, 30) for m in (frame, *mutations(rng, frame))]
    taken = 0
    for data in inputs:
        for v2 in (False, True):
            taken += check(data, v2) is not None
    assert len(inputs) > 5000 and taken > 900  # both paths, and a mutated frame now and then still valid


def test_values_are_those_of_decode_fields():
    rng = random.Random(3)
    frames = [parse_exact(data) for data in valid_frames(rng, 40)]
    frames += [Frame(f.type, f.message, f.payload[:n]) for f in frames[::7] for n in range(len(f.payload))]  # short
    for frame in frames:
        try:
            want = decode_fields(frame)
        except FieldError as exc:
            with pytest.raises(FieldError) as info:
                values(frame)
            assert str(info.value) == str(exc)
            continue
        assert values(frame) == {k: v["value"] for k, v in want.items()}


def test_cheap_parity_and_cached_lengths_are_as_before():
    rng = random.Random(4)
    for data in [bytes([b]) for b in range(256)] + [rng.randbytes(rng.randint(0, 25)) for _ in range(500)]:
        assert _ones(data) == sum(bin(b).count("1") for b in data)
        assert _ones(list(data)) == _ones(data)
    for msg in MESSAGES:
        fixed = sum(f.size or 0 for f in msg.fields)
        assert msg.fixed_length == fixed
        assert msg.length_range == (fixed, fixed + sum(f.max_bytes or 0 for f in msg.fields if f.size is None))
