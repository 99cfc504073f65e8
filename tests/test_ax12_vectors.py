"""The AX-12 emulator (sim/ax12.py) against schemas/vectors/ax12.txt, the vector file the C driver's
tests (firmware/tests/test_motor_ax12.c) read too: its encoders give every good packet's bytes,
and its packet reader, a servo's, gives every instruction line's verdict and fields."""

import pytest

from ax12_vectors import load
from hexwire.sim import ax12

VECTORS = load()
INSTRUCTIONS = {"ping": ax12.PING, "read": ax12.READ, "write": ax12.WRITE, "reg_write": ax12.REG_WRITE,
                "action": ax12.ACTION, "reset": ax12.RESET, "sync_write": ax12.SYNC_WRITE}
BYTE_NS = 10_000


def test_the_file_covers_every_instruction_and_verdict():
    assert {v.instr for v in VECTORS if v.packet == "instruction" and v.verdict == "ok"} == set(INSTRUCTIONS)
    for packet in ("instruction", "status"):
        assert {v.verdict for v in VECTORS if v.packet == packet} == {"ok", "bad_checksum", "bad_header",
                                                                       "bad_length", "truncated"}
    names = [(v.packet, v.name) for v in VECTORS]
    assert len(names) == len(set(names))


@pytest.mark.parametrize("v", [v for v in VECTORS if v.verdict == "ok"], ids=str)
def test_encoder(v):
    if v.packet == "instruction":
        assert ax12.instruction_packet(v.servo_id, INSTRUCTIONS[v.instr], v.params) == v.data
    else:
        assert ax12.status_packet(v.servo_id, v.error, v.params) == v.data


@pytest.mark.parametrize("v", [v for v in VECTORS if v.packet == "instruction"], ids=str)
@pytest.mark.parametrize("chunks", ["whole", "bytewise"])
def test_reader(v, chunks):
    reader = ax12.PacketReader(BYTE_NS)
    if chunks == "whole":
        got = reader.feed(v.data, 0)
    else:
        got = [p for i, b in enumerate(v.data) for p in reader.feed(bytes([b]), i * BYTE_NS)]
    if v.verdict in ("ok", "bad_checksum"):
        assert len(got) == 1, got
        p = got[0]
        assert (p.servo_id, p.instruction, p.params) == (v.servo_id, INSTRUCTIONS[v.instr], v.params)
        assert p.checksum_ok == (v.verdict == "ok")
        assert p.end_ns == len(v.data) * BYTE_NS
        assert not reader.buf
        return
    assert got == []
    if v.verdict == "truncated":
        assert bytes(reader.buf) == v.data  # kept, waiting for the rest
        return
    # bad_header, bad_length: dropped, and the next good packet is taken as it is
    ping = ax12.instruction_packet(1, ax12.PING)
    after = reader.feed(ping, 10**6)
    assert [(p.servo_id, p.instruction, p.checksum_ok) for p in after] == [(1, ax12.PING, True)]
