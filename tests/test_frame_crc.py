"""The v2 CRC-16 (messages.json "v2"): its parameters against the catalogue's check value, the table
against the bit-by-bit definition, and its Hamming distance over every v2 frame length, exhaustively
by linearity: a pattern of bit errors goes undetected exactly when the XOR of the syndromes of its
single-bit errors is zero (the syndrome of a data bit is the CRC, from 0, of that bit alone; a CRC
bit is its own syndrome), so checking every pattern of up to 4 errors is set arithmetic on at most
200 syndromes per length."""

import itertools
import random

from hexwire.frame import V2, FrameError, decode, encode_message
from hexwire.frame.crc import TABLE, crc16, crc_bitwise

MAX_COVERED = V2["max_frame_bytes"] - 2  # start byte + the longest 2016 frame
WIDTH = V2["crc_width"]


def test_catalogue_check_value_and_table():
    assert crc16(b"123456789") == crc_bitwise(b"123456789") == V2["crc_check"] == 0x772B  # CRC-16/M17
    assert TABLE == tuple(crc_bitwise(bytes([i]), 0) for i in range(256))
    rng = random.Random(1)
    for _ in range(200):
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 30)))
        assert crc16(data) == crc_bitwise(data)
        assert crc16(data + crc16(data).to_bytes(2, "big")) == 0  # a good frame's whole CRC is 0


def syndromes(n_bytes: int) -> list[int]:
    """One per bit of a codeword of n_bytes covered bytes and the CRC after them."""
    cols = []
    for i in range(n_bytes * 8):
        e = bytearray(n_bytes)
        e[i // 8] ^= 0x80 >> (i % 8)
        cols.append(crc16(bytes(e), 0))
    return cols + [1 << (WIDTH - 1 - j) for j in range(WIDTH)]


def undetected(cols: list[int], weight: int) -> tuple[int, ...] | None:
    """An undetected error pattern of exactly `weight` bits (positions), or None."""
    if weight == 1:
        return next(((i,) for i, c in enumerate(cols) if c == 0), None)
    if weight == 2:
        seen = {}
        for i, c in enumerate(cols):
            if c in seen:
                return seen[c], i
            seen[c] = i
        return None
    if weight == 3:
        where = {c: i for i, c in enumerate(cols)}
        for i, j in itertools.combinations(range(len(cols)), 2):
            k = where.get(cols[i] ^ cols[j])
            if k is not None and k not in (i, j):
                return i, j, k
        return None
    if weight == 4:  # two pairs with equal XOR; pairs sharing a bit would be a weight-2 pattern
        seen = {}
        for i, j in itertools.combinations(range(len(cols)), 2):
            x = cols[i] ^ cols[j]
            if x in seen and not {i, j} & set(seen[x]):
                return (*seen[x], i, j)
            seen.setdefault(x, (i, j))
        return None
    raise ValueError(weight)


def test_hamming_distance_at_least_5_at_every_v2_frame_length():
    assert MAX_COVERED == 23
    for n in range(1, MAX_COVERED + 1):
        cols = syndromes(n)
        for w in (1, 2, 3, 4):
            assert undetected(cols, w) is None, f"{n} covered bytes: bits {undetected(cols, w)} go undetected"


def test_the_check_finds_what_a_weak_code_misses():
    """The same search on a code it must fault: CRC-16 syndromes beyond the polynomial's HD=5 length
    (241 data bits) and a plain byte-wise parity both have short undetected patterns."""
    parity = [1 << (i % 8) for i in range(8 * 8)] + [1 << j for j in range(8)]
    assert undetected(parity, 2) is not None
    assert undetected(syndromes(40), 4) is not None  # 320 data bits: HD 4 there
    assert undetected(syndromes(40), 3) is None


def test_the_decoder_catches_every_error_of_up_to_3_bits_on_real_frames():
    """The linear model is the decoder's: exhaustively on two v2 frames, each error pattern of 1..3
    bits, the start byte's and CRC's bits included, is refused."""
    for name, values in (("walk", {"x": 1, "y": 0, "rotation": 0, "auto": 0}), ("data_request", {"requested_id": 0x24})):
        good = encode_message(name, values, v2=True)
        bits = len(good) * 8
        for w in (1, 2, 3):
            for pos in itertools.combinations(range(bits), w):
                bad = bytearray(good)
                for p in pos:
                    bad[p // 8] ^= 0x80 >> (p % 8)
                try:
                    decode(bytes(bad), v2_only=True)
                except FrameError:
                    continue
                raise AssertionError(f"{name}: flipping bits {pos} of {good.hex(' ')} went undetected")
