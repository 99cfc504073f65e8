"""The CRC-16 of the v2 frame form, from schemas/messages.json "v2" (the C twin is
firmware/common/hw_crc.c with the table schemas/gen_c.py generates)."""

from __future__ import annotations

from .table import V2

WIDTH = V2["crc_width"]
POLY = V2["crc_poly"]
INIT = V2["crc_init"]
_MASK = (1 << WIDTH) - 1
_TOP = 1 << (WIDTH - 1)


def crc_bitwise(data: bytes, init: int = INIT) -> int:
    """Bit by bit, MSB first: the definition, against which the table is checked."""
    c = init
    for b in data:
        c ^= b << (WIDTH - 8)
        for _ in range(8):
            c = ((c << 1) ^ POLY) & _MASK if c & _TOP else (c << 1) & _MASK
    return c


TABLE: tuple[int, ...] = tuple(crc_bitwise(bytes([i]), 0) for i in range(256))


def crc_update(crc: int, b: int) -> int:
    return ((crc << 8) & _MASK) ^ TABLE[(crc >> (WIDTH - 8)) ^ b]


def crc16(data: bytes, init: int = INIT) -> int:
    c = init
    for b in data:
        c = crc_update(c, b)
    return c
