"""Frame layer: type byte with its two parity bits, the byte-at-a-time decoder, and encoding.

Type byte: bits 7..2 the message ID (bit 7 = multi-byte form), bit 1 even parity over the length
byte and payload, bit 0 even parity over bits 7..1. The decoder mirrors firmware/common/hw_frame.c
state for state: an error is reported at the byte where it becomes known, and the rest of the
frame, as its header declares it, is skipped so the stream stays in step with the master.

v2 form (messages.json "v2"): the start byte, the 2016 frame, the CRC-16 of crc.py over both, MSB
first. In v2 the length is checked at the length byte, and after any error every byte is
discarded until reset() (the slave resets after its stale time), never resynchronised inside.
"""

from __future__ import annotations

from dataclasses import dataclass

from .crc import INIT as CRC_INIT
from .crc import crc16, crc_update
from .table import PROTOCOL, V2, MessageDef, by_id

GARBAGE = PROTOCOL["garbage_byte"]
MAX_LENGTH = PROTOCOL["max_length"]
SHIFT = PROTOCOL["id_shift"]
MULTI_MIN = PROTOCOL["multi_byte_id_min"]
P_MASK = PROTOCOL["payload_parity_mask"]
H_MASK = PROTOCOL["header_parity_mask"]
START = V2["start_byte"]


def _ones(data) -> int:
    return int.from_bytes(data, "big").bit_count()


def payload_parity_bit(covered: bytes) -> int:
    """1 when the covered bytes (length byte and payload) hold an odd number of ones."""
    return _ones(covered) & 1


def type_byte(message_id: int, covered: bytes) -> int:
    if not 0 < message_id < 64:
        raise ValueError(f"message ID {message_id:#x} is not a 6-bit ID other than 0")
    t = (message_id << SHIFT) | (P_MASK if payload_parity_bit(covered) else 0)
    return t | (_ones([t]) & 1)


def header_parity_ok(t: int) -> bool:
    return t.bit_count() % 2 == 0


def payload_parity_ok(t: int, covered: bytes) -> bool:
    return bool(t & P_MASK) == bool(payload_parity_bit(covered))


def is_multi(t: int) -> bool:
    return (t >> SHIFT) >= MULTI_MIN


def to_v2(frame: bytes) -> bytes:
    """A 2016 frame (no garbage byte) in v2 form: start byte + frame + CRC-16, MSB first."""
    body = bytes([START]) + bytes(frame)
    return body + crc16(body).to_bytes(2, "big")


def encode_frame(message_id: int, payload: bytes, garbage: bool = False, v2: bool = False) -> bytes:
    """The frame's bytes (in v2 form with v2=True); with garbage=True preceded by the 0x00 wake
    byte the master sends."""
    payload = bytes(payload)
    if message_id >= MULTI_MIN:
        if len(payload) > MAX_LENGTH:
            raise ValueError(f"payload of {len(payload)} bytes is over the limit of {MAX_LENGTH}")
        covered = bytes([len(payload)]) + payload
    else:
        if len(payload) != 1:
            raise ValueError(f"single-byte message {message_id:#04x} takes exactly 1 payload byte, not {len(payload)}")
        covered = payload
    frame = bytes([type_byte(message_id, covered)]) + covered
    if v2:
        frame = to_v2(frame)
    return (bytes([GARBAGE]) + frame) if garbage else frame


@dataclass(frozen=True)
class Frame:
    type: int
    message: MessageDef
    payload: bytes
    v2: bool = False

    @property
    def id(self) -> int:
        return self.type >> SHIFT

    def to_bytes(self) -> bytes:
        return encode_frame(self.id, self.payload, v2=self.v2)


class FrameError(ValueError):
    """A rejected frame: `code` is one of the error names of schemas/messages.json."""

    def __init__(self, code: str, detail: str):
        self.code = code
        self.detail = detail
        super().__init__(f"{code}: {detail}")


_IDLE, _LENGTH, _PAYLOAD, _SKIP_LENGTH, _SKIP, _TYPE, _CRC_HI, _CRC_LO, _DISCARD = range(9)


class Decoder:
    """Fed one byte at a time, as an SPI interrupt would feed it. `feed` returns None while a frame
    is incomplete, a Frame when one is complete and valid, or a FrameError (not raised). Both forms
    are taken; with v2_only=True a 2016-form frame is the error "form"."""

    def __init__(self, v2_only: bool = False) -> None:
        self.v2_only = v2_only
        self.reset()

    def reset(self) -> None:
        """Back to waiting for a frame (the slave does this after its stale time)."""
        self._state = _IDLE
        self._type = 0
        self._covered = bytearray()
        self._need = 0
        self._v2 = False
        self._crc = 0
        self._want = 0
        self._got_crc = 0
        self._frame: Frame | None = None

    @property
    def idle(self) -> bool:
        return self._state == _IDLE

    @property
    def in_v2(self) -> bool:
        """The frame being received (or the last one) is in v2 form."""
        return self._v2

    def _discard(self, code: str, detail: str) -> FrameError:
        self._state = _DISCARD
        return FrameError(code, detail)

    def _fail(self, code: str, detail: str, skip_state: int, need: int = 0) -> FrameError:
        if self._v2:
            return self._discard(code, detail)
        self._state = skip_state
        self._need = need
        if skip_state == _SKIP and need == 0:
            self._state = _IDLE
        return FrameError(code, detail)

    def feed(self, b: int) -> Frame | FrameError | None:
        st = self._state
        if self._v2 and st not in (_IDLE, _DISCARD):
            self._crc = crc_update(self._crc, b)
        if st == _IDLE:
            if b == GARBAGE:
                return None
            if b == START:
                self._v2, self._crc, self._state = True, crc_update(CRC_INIT, b), _TYPE
                return None
            self._v2 = False
            if self.v2_only:
                return self._discard("form", f"byte {b:#04x} where a v2 frame's start byte {START:#04x} was due "
                                     "(2016-form frames are refused in v2 form)")
            return self._type_byte(b)
        if st == _TYPE:
            return self._type_byte(b)
        if st == _CRC_HI:
            self._got_crc, self._state = b << 8, _CRC_LO
            return None
        if st == _CRC_LO:
            if self._crc != 0:
                return self._discard("crc", f"the CRC-16 over the start byte and the frame is {self._want:#06x}, "
                                     f"the frame carries {self._got_crc | b:#06x}")
            self._state = _IDLE
            return self._frame
        if st == _DISCARD:
            return None
        if st == _LENGTH:
            self._covered.append(b)
            if b > MAX_LENGTH:
                return self._fail("length_over_limit", f"length byte {b} is over the receiver's limit of {MAX_LENGTH}",
                                  _SKIP, b)
            if self._v2:
                message = by_id(self._type >> SHIFT)
                lo, hi = message.length_range
                if not lo <= b <= hi:
                    return self._discard("wrong_length", self._length_detail(message, b))
            self._need = b
            self._state = _PAYLOAD
            return self._complete() if b == 0 else None
        if st == _PAYLOAD:
            self._covered.append(b)
            self._need -= 1
            return self._complete() if self._need == 0 else None
        if st == _SKIP_LENGTH:
            self._state, self._need = _SKIP, b
            if b == 0:
                self._state = _IDLE
            return None
        # _SKIP
        self._need -= 1
        if self._need <= 0:
            self._state = _IDLE
        return None

    @staticmethod
    def _length_detail(message: MessageDef, n: int) -> str:
        lo, hi = message.length_range
        want = f"{lo}" if lo == hi else f"{lo}..{hi}"
        return f"{message.name} carries {want} payload bytes, this frame has {n}"

    def _type_byte(self, b: int) -> FrameError | None:
        self._type = b
        self._covered = bytearray()
        multi = is_multi(b)
        skip = (_SKIP_LENGTH, 0) if multi else (_SKIP, 1)
        if not header_parity_ok(b):
            return self._fail("header_parity", f"type byte {b:#04x}: bit 0 is {b & 1} but bits 7..1 hold "
                              f"{_ones([b & 0xFE])} ones (even parity wants bit 0 = {_ones([b & 0xFE]) & 1})", *skip)
        if by_id(b >> SHIFT) is None:
            return self._fail("unknown_id", f"type byte {b:#04x}: ID {b >> SHIFT:#04x} is not in the message table", *skip)
        self._state, self._need = (_LENGTH, 0) if multi else (_PAYLOAD, 1)
        return None

    def _complete(self) -> Frame | FrameError:
        self._state = _IDLE
        t, covered = self._type, bytes(self._covered)
        message = by_id(t >> SHIFT)
        assert message is not None
        if not payload_parity_ok(t, covered):
            return self._fail("payload_parity", f"type byte {t:#04x}: bit 1 is {(t >> 1) & 1} but the "
                              f"{'length byte and payload' if is_multi(t) else 'payload byte'} hold {_ones(covered)} ones "
                              f"(even parity wants bit 1 = {_ones(covered) & 1})", _IDLE)
        payload = covered[1:] if is_multi(t) else covered
        lo, hi = message.length_range
        if not lo <= len(payload) <= hi:
            return self._fail("wrong_length", self._length_detail(message, len(payload)), _IDLE)
        if self._v2:
            self._frame, self._want, self._state = Frame(t, message, payload, v2=True), self._crc, _CRC_HI
            return None
        return Frame(t, message, payload)


def parse_exact(data: bytes, v2_only: bool = False) -> Frame | None:
    """The Frame when `data` is exactly one valid frame (no garbage byte before it, nothing after
    it), else None; the Decoder then says what is wrong. A deliberate twin of the Decoder's
    acceptance rule, a whole buffer at once for speed: tests/test_frame_fast_path.py ties the two
    (a Frame here is the Decoder's equal Frame at the last byte, and the other way round)."""
    if len(data) < 2:
        return None
    v2 = data[0] == START
    if v2:
        if crc16(data) != 0:  # the Decoder's check: the CRC over the start byte..the CRC bytes is 0
            return None
        t, covered = data[1], data[2:-2]
    elif v2_only or data[0] == GARBAGE:
        return None
    else:
        t, covered = data[0], data[1:]
    message = by_id(t >> SHIFT)
    if message is None or not header_parity_ok(t) or not payload_parity_ok(t, covered):
        return None
    if is_multi(t):
        if not covered or covered[0] != len(covered) - 1 or covered[0] > MAX_LENGTH:
            return None
        payload = covered[1:]
    elif len(covered) == 1:
        payload = covered
    else:
        return None
    lo, hi = message.length_range
    return Frame(t, message, payload, v2) if lo <= len(payload) <= hi else None


def decode(data: bytes, v2_only: bool = False) -> Frame:
    """Decode one whole frame, either form (only v2 with v2_only=True; leading 0x00 garbage bytes
    allowed); raise FrameError otherwise."""
    dec = Decoder(v2_only)
    seen_type = False
    for i, b in enumerate(data):
        seen_type = seen_type or not dec.idle or b != GARBAGE
        result = dec.feed(b)
        if isinstance(result, FrameError):
            raise result
        if isinstance(result, Frame):
            rest = data[i + 1:]
            if rest:
                raise FrameError("trailing_bytes", f"{len(rest)} byte(s) after a complete {result.message.name} frame: "
                                 + " ".join(f"{x:02X}" for x in rest))
            return result
    if not seen_type:
        raise FrameError("empty", f"{len(data)} garbage byte(s) and no frame" if data else "no bytes")
    raise FrameError("truncated", f"the bytes ended {dec._need or 1} byte(s) before the frame was complete"
                     if dec._state in (_PAYLOAD, _SKIP) else "the bytes ended before the frame was complete")
