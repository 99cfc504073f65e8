"""The edge's fast reply decode (codec.parse_exact, the byte tables of fields.values) against the byte
decoder it stands in for: for every input, the same Frame or the same FrameError (code and detail),
and the same values or the same FieldError. The references below are the code as it was before."""

import random

import pytest

from hexwire.edge.transactions import _decode_reply
from hexwire.frame import Decoder, FieldError, Frame, FrameError, encode_frame, parse_exact, to_v2
from hexwire.frame.codec import GARBAGE, START, _ones
from hexwire.frame.fields import decode_fields, unit_u8_hundredths, values
from hexwire.frame.table import MESSAGES, by_id

from vectors import load


def _old_field_value(msg, f, raw_bytes):
    if f.type == "utf8":
        try:
            text = raw_bytes.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise FieldError(msg.name, f.name, f"not valid UTF-8 ({exc.reason} at byte {exc.start})") from None
        return {"value": text, "unit": f.unit}
    raw = int.from_bytes(raw_bytes, f.byte_order)
    if f.type == "bool":
        if raw > 1:
            raise FieldError(msg.name, f.name, f"boolean byte is {raw:#04x}, not 0 or 1")
        return {"value": bool(raw), "raw": raw, "unit": f.unit}
    if f.type == "unit_u8":
        return {"value": unit_u8_hundredths(raw) / 100, "raw": raw, "unit": f.unit}
    if f.invalid is not None and raw == f.invalid:
        return {"value": None, "raw": raw, "unit": f.unit}
    if f.maximum is not None and raw > f.maximum:
        raise FieldError(msg.name, f.name, f"raw value {raw} is over the maximum {f.maximum:g}")
    out = {"value": round(raw * f.scale, 9) if f.scale else raw, "raw": raw, "unit": f.unit}
    if f.enum:
        target = by_id(raw)
        if target is None or target.name not in f.enum:
            raise FieldError(msg.name, f.name, f"{raw:#04x} is not one of {', '.join(f.enum)}")
        out["meaning"] = target.name
    return out


def _old_decode_fields(frame):
    msg, payload, pos = frame.message, frame.payload, 0
    out = {}
    for f in msg.fields:
        size = f.size if f.size is not None else len(payload) - pos
        out[f.name] = _old_field_value(msg, f, payload[pos:pos + size])
        pos += size
    return out


def _old_decode_reply(data, v2):
    dec, out = Decoder(v2_only=v2), None
    for b in data:
        out = dec.feed(b)
        if out is not None:
            break
    if isinstance(out, Frame) and out.to_bytes() != data:
        out = FrameError("trailing_bytes", "reply frame shorter than the bytes read")
    if out is None:
        out = FrameError("truncated", f"reply ended after {len(data)} bytes")
    if isinstance(out, FrameError):
        return out, None
    try:
        return out, {k: v["value"] for k, v in _old_decode_fields(out).items()}
    except FieldError as exc:
        return out, exc


def comparable(result):
    out, vals = result
    if isinstance(out, FrameError):
        out = ("FrameError", out.code, out.detail)
    else:
        assert type(out.payload) is bytes
    if isinstance(vals, FieldError):
        vals = ("FieldError", vals.message_name, vals.field, str(vals))
    elif vals is not None:
        vals = [(k, type(v), v) for k, v in vals.items()]  # order and type too (True is not 1)
    return out, vals


def byte_decoder_frame(data, v2_only):
    """The Decoder's Frame when it completes one at exactly the last byte, fed from the first."""
    dec = Decoder(v2_only)
    for i, b in enumerate(data):
        out = dec.feed(b)
        if out is not None:
            return out if isinstance(out, Frame) and i == len(data) - 1 else None
    return None


def check(data, v2):
    assert comparable(_decode_reply.__wrapped__(data, v2)) == comparable(_old_decode_reply(data, v2)), data.hex(" ")
    fast = parse_exact(data, v2)
    if data[:1] != bytes([GARBAGE]):  # the Decoder skips garbage bytes; parse_exact refuses them
        assert fast == byte_decoder_frame(data, v2), data.hex(" ")
    elif fast is not None:
        pytest.fail(f"parse_exact took a leading garbage byte: {data.hex(' ')}")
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
def test_every_vector_decodes_as_before(vec):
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


def test_seeded_fuzz_decodes_as_before():
    rng = random.Random(20240601)
    inputs = [rng.randbytes(rng.randint(0, 26)) for _ in range(2000)]
    inputs += [bytes([START]) + rng.randbytes(rng.randint(0, 24)) for _ in range(500)]
    inputs += [m for frame in valid_frames(rng, 30) for m in (frame, *mutations(rng, frame))]
    taken = 0
    for data in inputs:
        for v2 in (False, True):
            taken += check(data, v2) is not None
    assert len(inputs) > 5000 and taken > 900  # both paths, and a mutated frame now and then still valid


def test_decode_fields_and_values_are_as_before():
    rng = random.Random(3)
    frames = [parse_exact(data) for data in valid_frames(rng, 40)]
    frames += [Frame(f.type, f.message, f.payload[:n]) for f in frames[::7] for n in range(len(f.payload))]  # short
    for frame in frames:
        try:
            want = _old_decode_fields(frame)
        except FieldError as exc:
            for fn in (decode_fields, values):
                with pytest.raises(FieldError) as info:
                    fn(frame)
                assert str(info.value) == str(exc)
            continue
        assert list(decode_fields(frame).items()) == list(want.items())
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
