"""The Python codec against the shared vectors (the C codec reads the same file)."""

import pytest

from hexwire.frame import RAW_BYTES, FieldError, FrameError, decode, decode_fields, encode_frame

from vectors import load

VECTORS = load()


def test_vector_file_covers_what_it_must():
    names = {v.name for v in VECTORS}
    assert len(names) == len(VECTORS), "vector names must be unique"
    worked = {v.data.hex(" ").upper() for v in VECTORS if v.kind == "frame"}
    for frame in ("00 09 24", "00 09 03", "00 81 02 C8 00", "00 87 04 FF 7F 81 01", "00 14 00"):
        assert frame in worked
    from hexwire.frame.table import MESSAGES
    assert {m.name for m in MESSAGES} <= {v.what for v in VECTORS if v.kind == "frame"}
    errors = {v.what for v in VECTORS if v.kind == "error"}
    assert {"header_parity", "payload_parity", "unknown_id", "length_over_limit", "truncated", "empty"} <= errors
    v2_frames = {v.what for v in VECTORS if v.kind == "frame" and v.data.lstrip(b"\0")[:1] == b"\xe5"}
    assert {m.name for m in MESSAGES} <= v2_frames, "every message in v2 form too"
    assert {"crc", "form", "truncated", "wrong_length"} <= {v.what for v in VECTORS if v.kind == "error" and v.v2_only}
    assert set(RAW_BYTES) == {v.what for v in VECTORS if v.kind == "raw"}


@pytest.mark.parametrize("vec", VECTORS, ids=str)
def test_vector(vec):
    if vec.kind == "raw":
        assert vec.data == bytes([RAW_BYTES[vec.what]])
        return
    if vec.kind == "error":
        with pytest.raises((FrameError, FieldError)) as info:
            decode_fields(decode(vec.data, v2_only=vec.v2_only))
        got = info.value.code if isinstance(info.value, FrameError) else "bad_field"
        assert got == vec.what, f"{vec}: expected {vec.what}, got {info.value}"
        return
    frame = decode(vec.data, v2_only=vec.v2_only)
    assert frame.message.name == vec.what
    fields = decode_fields(frame)
    got = tuple((k, f["value"] if isinstance(f["value"], str) else f["raw"]) for k, f in fields.items())
    assert got == vec.fields
    body = vec.data.lstrip(b"\0")
    assert encode_frame(frame.id, frame.payload, v2=frame.v2) == body
