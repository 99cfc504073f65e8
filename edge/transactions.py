"""The master side of the 2016 SPI transaction (reference section 1.2), one unit per Link.

On the wire, one attempt is: a garbage byte 0x00, the frame, one byte clocked to read the ACK
(0x0F) or FAIL (0x1F), and for a data request the reply frame, read by clocking 0x00s. The slave
(firmware/common/hw_spi_slave.c) answers one byte late, so the ACK arrives on MISO during the byte
after the frame's last one, and the reply during the bytes after that. The attempt is one
chip-select-held transfer when the reply's length is known from the message table, and a second
transfer for the rest of a variable-length reply.

In v2 form (EdgeConfig protocol "v2", the default; messages.json "v2") every frame goes out as
start byte + the 2016 frame + CRC-16, the ACK slot reads v2_ack (v2_ack_switched when the frame
switched a unit that was in 2016 form: at start, and after the unit reset) or v2_fail, and the
reply comes back in v2 form: a reply in 2016 form or with a bad CRC is refused and counted. The
negotiation is that first frame: a unit takes v2 frames in either form and locks into v2 when it
ACKs one, so a reset unit is back in v2 at the edge's next frame, and the edge sees it happen.

What 2016 lacked: the reply's parity and fields are checked, a failed attempt is followed by a
pause longer than the slave's stale timeout (so a slave knocked out of step by noise has dropped
its half-received frame before the retry), the pause grows with each failure in a row, and every
failure is counted by cause. The Link does one attempt per call and never sleeps: the pause is
`ready_at_ns`, a state the runner waits on, so the same code runs live and on a virtual clock."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Callable

from hexwire.frame import PROTOCOL, RAW_BYTES, Decoder, Frame, FrameError, by_id, encode_frame, parse_exact, to_v2
from hexwire.frame.fields import FieldError, values

from .buses import Bus, BusError
from .clock import Clock
from .config import EdgeConfig

ACK = PROTOCOL["ack"]
FAIL = PROTOCOL["fail"]
V2_ACK, V2_ACK_SWITCHED, V2_FAIL = RAW_BYTES["v2_ack"], RAW_BYTES["v2_ack_switched"], RAW_BYTES["v2_fail"]
GARBAGE = PROTOCOL["garbage_byte"]
DATA_REQUEST = 0x02


@dataclass(frozen=True)
class Job:
    """One transaction: `frame` to send (no garbage byte); `reply_id` set for a data request."""

    kind: str
    frame: bytes
    reply_id: int | None = None

    @classmethod
    def request(cls, kind: str, reply_id: int) -> "Job":
        return _request(kind, reply_id)


@lru_cache(maxsize=64)
def _request(kind: str, reply_id: int) -> Job:
    """A data request is the same few frames over and over: made once each (a Job is frozen)."""
    return Job(kind, encode_frame(DATA_REQUEST, bytes([reply_id])), reply_id)


@lru_cache(maxsize=1024)
def _v2(frame: bytes) -> bytes:
    return to_v2(frame)


@dataclass
class RawFrame:
    unit: str
    direction: str  # "mosi" | "miso"
    data: bytes
    message: str | None
    error: str | None
    stamp_ns: int


@dataclass
class Result:
    job: Job
    ok: bool
    # fail | fail_2016 | fail_v2 | no_ack | no_reply | bus_error | reply_parity | reply_crc | reply_form | reply_bad
    # | wrong_reply
    cause: str | None = None
    detail: str = ""
    reply: Frame | None = None
    values: dict | None = None
    frames: list[RawFrame] = field(default_factory=list)
    end_ns: int = 0
    failures_in_row: int = 0
    switched: bool = False  # the ACK was v2_ack_switched: the unit was in 2016 form (reset, or a 2016 master)


@dataclass
class LinkStats:
    """errors: failures by cause, and "v2_switched", the unit's switches from 2016 to v2 form (1
    after start, one more after each reset of the unit)."""

    attempts: int = 0
    frames: int = 0
    parity_failures: int = 0
    fails: int = 0
    retries: int = 0
    bus_s: float = 0.0
    errors: Counter = field(default_factory=Counter)


@lru_cache(maxsize=256)
def reply_head_len(reply_id: int, v2: bool) -> int:
    """Reply bytes to clock in the first transfer: the whole frame when its length is fixed,
    otherwise up to its length byte (v2: the start byte before the frame, the CRC after it)."""
    msg = by_id(reply_id)
    if msg is None:
        raise ValueError(f"reply ID {reply_id:#04x} is not in the message table")
    start, crc = (1, 2) if v2 else (0, 0)
    lo, hi = msg.length_range
    if not msg.multi:
        return start + 2 + crc
    return start + 2 + lo + crc if lo == hi else start + 2


class Link:
    def __init__(self, unit: str, bus: Bus, clock: Clock, cfg: EdgeConfig):
        self.unit = unit
        self.bus = bus
        self.clock = clock
        self.cfg = cfg
        self.stats = LinkStats()
        self.failures_in_row = 0
        self.ready_at_ns = 0
        self.v2 = cfg.protocol == "v2"

    def backoff_ns(self, failures: int) -> int:
        ms = min(self.cfg.retry_backoff_ms * 2 ** max(0, failures - 1), self.cfg.retry_backoff_max_ms)
        return int(ms * 1_000_000)

    def _xfer(self, mosi: bytes) -> bytes:
        miso = self.bus.xfer(mosi)
        if len(miso) != len(mosi):
            raise BusError(f"{self.unit} bus answered {len(miso)} bytes to a {len(mosi)}-byte transfer")
        self.stats.bus_s += len(mosi) * 8 / self.bus.hz
        return miso

    def run(self, job: Job, between: Callable[[], None] | None = None) -> Result:
        """One attempt now. The caller waits until `ready_at_ns` first. With `between`, a data
        request is two transfers, the request with its ACK slot and then the reply, the same
        bytes; between() runs in the gap once the unit has ACKed (the runner sends a waiting
        command on the other bus there; the gap is far below the slave's stale timeout)."""
        st = self.stats
        st.attempts += 1
        if self.failures_in_row:
            st.retries += 1
        res = Result(job, ok=False)
        try:
            self._attempt(job, res, between)
        except BusError as exc:
            res.cause, res.detail = "bus_error", str(exc)
        res.end_ns = self.clock.now_ns()
        for fr in res.frames:
            fr.stamp_ns = res.end_ns
        st.frames += len(res.frames)
        if res.ok:
            self.failures_in_row = 0
            self.ready_at_ns = res.end_ns
        else:
            self.failures_in_row += 1
            st.errors[res.cause] += 1
            if res.cause == "reply_parity":
                st.parity_failures += 1
            elif res.cause in ("fail", "fail_2016", "fail_v2", "no_ack", "no_reply", "bus_error"):
                st.fails += 1
            self.ready_at_ns = res.end_ns + self.backoff_ns(self.failures_in_row)
        res.failures_in_row = self.failures_in_row
        return res

    def _frame(self, direction: str, data: bytes, message: str | None, error: str | None) -> RawFrame:
        return RawFrame(self.unit, direction, bytes(data), message, error, 0)

    def _attempt(self, job: Job, res: Result, between: Callable[[], None] | None = None) -> None:
        frame = _v2(job.frame) if self.v2 else job.frame
        head = reply_head_len(job.reply_id, self.v2) if job.reply_id is not None else 0
        split = between is not None and head > 0
        mosi = bytes([GARBAGE]) + frame + bytes(1 + (0 if split else head))
        sent = by_id(job.frame[0] >> PROTOCOL["id_shift"])
        res.frames.append(self._frame("mosi", frame, sent.name if sent else None, None))
        miso = self._xfer(mosi)
        if not self._acked(miso[1 + len(frame)], job, res):
            return
        if job.reply_id is None:
            res.ok = True
            return
        if split:
            between()
            self._read_reply(job, self._xfer(bytes(head)), res)
            return
        self._read_reply(job, miso[2 + len(frame):], res)

    def _acked(self, ack: int, job: Job, res: Result) -> bool:
        if ack == (V2_ACK if self.v2 else ACK):
            return True
        if self.v2 and ack == V2_ACK_SWITCHED:
            self.stats.errors["v2_switched"] += 1
            res.switched = True
            return True
        if ack == (V2_FAIL if self.v2 else FAIL):
            res.cause, res.detail = "fail", f"{self.unit} unit answered FAIL to {job.kind}"
        elif self.v2 and ack == FAIL:
            res.cause, res.detail = "fail_2016", (f"{self.unit} unit answered the 2016 FAIL to {job.kind} in v2 form: "
                                                  "its firmware has no v2 form (run the edge with --protocol 2016)")
        elif not self.v2 and ack == V2_FAIL:
            res.cause, res.detail = "fail_v2", (f"{self.unit} unit answered v2_fail to {job.kind} in 2016 form: it is "
                                                "locked in v2 form until it resets (or run the edge in v2 form)")
        else:
            res.cause, res.detail = "no_ack", f"{self.unit} unit gave no ACK to {job.kind} (got {ack:#04x})"
        return False

    def _read_reply(self, job: Job, got: bytes, res: Result) -> None:
        data = bytearray(got)
        if data[0] == GARBAGE:
            res.cause, res.detail = "no_reply", f"{self.unit} unit ACKed {job.kind} but sent no reply frame"
            return
        expected = by_id(job.reply_id)
        start, crc = (1, 2) if self.v2 else (0, 0)
        if expected.multi and len(data) == start + 2 and 0 < data[start + 1] <= PROTOCOL["max_length"]:
            data += self._xfer(bytes(data[start + 1] + crc))
        if expected.multi and len(data) >= start + 2:
            data = data[:start + 2 + data[start + 1] + crc]
        out, vals = _decode_reply(bytes(data), self.v2)
        if isinstance(out, FrameError):
            res.frames.append(self._frame("miso", data, None, str(out)))
            res.cause = {"header_parity": "reply_parity", "payload_parity": "reply_parity", "crc": "reply_crc",
                         "form": "reply_form"}.get(out.code, "reply_bad")
            res.detail = f"{self.unit} reply to {job.kind}: {out}"
            return
        if out.id != job.reply_id:
            res.frames.append(self._frame("miso", data, out.message.name, f"expected {expected.name}"))
            res.cause, res.detail = "wrong_reply", f"{self.unit} answered {job.kind} with {out.message.name}"
            return
        if isinstance(vals, FieldError):
            res.frames.append(self._frame("miso", data, out.message.name, str(vals)))
            res.cause, res.detail = "reply_bad", f"{self.unit} reply: {vals}"
            return
        res.frames.append(self._frame("miso", data, out.message.name, None))
        res.ok, res.reply, res.values = True, out, dict(vals)


@lru_cache(maxsize=256)
def _decode_reply(data: bytes, v2: bool) -> tuple[Frame | FrameError, dict | FieldError | None]:
    """A reply's frame (or what is wrong with it) and its values (or the field that is wrong): a pure
    function of the bytes, kept for the bytes seen lately, because a unit polled faster than its
    data changes gives the same reply again and again (the IRs refresh every 50 ms)."""
    out = parse_exact(data, v2)
    if out is None:  # not exactly one valid frame: the byte decoder says what is wrong
        dec = Decoder(v2_only=v2)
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
        return out, values(out)
    except FieldError as exc:
        return out, exc
