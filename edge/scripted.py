"""A scripted SPI bus for tests and benchmarks: a Python twin of the slave engine
firmware/common/hw_spi_slave.c (byte for byte: ACK/FAIL after every frame, the reply streamed while
the master clocks 0x00, the one-byte MISO lag, FAIL held while a bad frame's rest is skipped, and
everything half-done dropped after slave_stale_ms without a byte; both frame forms, the switch to
v2 form at the first v2 frame it ACKs, 2016 frames refused after it until restart()), with fake sensor and motor units
behind it and faults to inject: refusals (FAIL), a slave whose SPI is off (no ACK), bit flips on
MOSI or MISO (bad parity either way), and noise bytes between frames."""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field

from hexwire.frame import (RAW_BYTES, Decoder, Frame, FrameError, PROTOCOL, by_id, encode_frame, encode_message,
                           to_v2)

from .clock import Clock

ACK, FAIL, IDLE = PROTOCOL["ack"], PROTOCOL["fail"], PROTOCOL["garbage_byte"]
V2_ACK, V2_ACK_SWITCHED, V2_FAIL = RAW_BYTES["v2_ack"], RAW_BYTES["v2_ack_switched"], RAW_BYTES["v2_fail"]
STALE_MS = PROTOCOL["slave_stale_ms"]
DATA_REQUEST = 0x02


class ScriptedSlave:
    """hw_spi_slave_byte() in Python; `unit` answers frames (on_frame) and requests (on_request)."""

    def __init__(self, unit):
        self.unit = unit
        self.refuse = 0          # frames still to refuse (fault injection)
        self.restart()

    def restart(self) -> None:
        """hw_spi_slave_init: what a unit reset does (2016 form again, counters cleared)."""
        self.dec = Decoder()
        self.reply = b""         # the reply as sent: in v2 form when the request was
        self.reply_pos = 0
        self.fail_hold = 0       # the FAIL byte held while a bad frame's rest is skipped, 0 = none
        self.last_ms = 0
        self.frames_ok = 0
        self.frames_failed = 0

    @property
    def v2(self) -> bool:
        """In v2 form (2016 frames refused)."""
        return self.dec.v2_only

    def byte(self, mosi: int, now_ms: int) -> int:
        if (now_ms - self.last_ms) & 0xFFFFFFFF > STALE_MS:
            self.dec.reset()
            self.reply = b""
            self.fail_hold = 0
        self.last_ms = now_ms
        if self.dec.idle:
            self.fail_hold = 0
            if self.reply and mosi == IDLE:
                if self.reply_pos < len(self.reply):
                    self.reply_pos += 1
                    return self.reply[self.reply_pos - 1]
                self.reply = b""
                return IDLE
            self.reply = b""
        v = self.dec.feed(mosi)
        if v is None:
            return self.fail_hold or IDLE
        answer = self._verdict(v)
        if isinstance(v, FrameError) and not self.dec.idle:
            self.fail_hold = answer
        return answer

    def _verdict(self, v: Frame | FrameError) -> int:
        v2 = self.dec.in_v2 or self.dec.v2_only
        ok = False
        if isinstance(v, Frame):
            if self.refuse:
                self.refuse -= 1
            elif v.id == DATA_REQUEST:
                self.reply = self.unit.on_request(v.payload[0]) or b""
                self.reply_pos = 0
                ok = bool(self.reply)
            else:
                ok = bool(self.unit.on_frame(v.id, v.payload))
        if ok:
            self.frames_ok += 1
        else:
            self.frames_failed += 1
            self.reply = b""
            return V2_FAIL if v2 else FAIL
        if not v2:
            return ACK
        if self.reply:
            self.reply = to_v2(self.reply)
        if self.dec.v2_only:
            return V2_ACK
        self.dec.v2_only = True  # the first v2 frame ACKed: v2 form from now on
        return V2_ACK_SWITCHED


@dataclass
class Fault:
    """One fault, applied to one transfer.
    refuse: the unit refuses the frame (FAIL). spi_off: the slave sees nothing, MISO reads
    `off_byte`. flip_mosi / flip_miso: bit `bit` of byte `index` flipped on that line.
    noise_before: the slave receives `noise` (glitches) just before the transfer. restart: the
    unit resets just before the transfer (back in 2016 form)."""

    kind: str
    index: int = -1
    bit: int = 0
    noise: bytes = b""
    off_byte: int = 0x00
    more: tuple = ()  # flip_mosi / flip_miso: further (index, bit) flips on the same line


class ScriptedBus:
    """A Bus over a ScriptedSlave. Time: each byte takes 8/hz on `clock` (a ManualClock is
    advanced; with real_time=True a live clock is paced by sleeping the transfer's duration)."""

    def __init__(self, slave: ScriptedSlave, hz: int, clock: Clock, real_time: bool = False):
        self.slave = slave
        self.hz = hz
        self.clock = clock
        self.real_time = real_time
        self.faults: deque[Fault] = deque()
        self.loaded = IDLE
        self.transfers = 0
        self.bytes = 0

    def inject(self, *faults: Fault) -> None:
        self.faults.extend(faults)

    def _ms(self) -> int:
        return self.clock.now_ns() // 1_000_000

    def _tick(self) -> None:
        if not self.real_time:
            self.clock.advance_ns(round(8e9 / self.hz))

    def xfer(self, mosi: bytes) -> bytes:
        fault = self.faults.popleft() if self.faults else None
        kind = fault.kind if fault else None
        seen = bytearray(mosi)
        if kind == "flip_mosi":
            for i, bit in ((fault.index, fault.bit), *fault.more):
                seen[i] ^= 1 << bit
        if kind == "noise_before":
            for b in fault.noise:
                self.loaded = self.slave.byte(b, self._ms())
        if kind == "refuse":
            self.slave.refuse += 1
        if kind == "restart":
            self.slave.restart()
        start = time.monotonic()
        miso = bytearray()
        for b in seen:
            self._tick()
            if kind == "spi_off":
                miso.append(fault.off_byte)
                continue
            miso.append(self.loaded)
            self.loaded = self.slave.byte(b, self._ms())
        if kind == "refuse":
            self.slave.refuse = 0
        if kind == "flip_miso":
            for i, bit in ((fault.index, fault.bit), *fault.more):
                miso[i] ^= 1 << bit
        self.transfers += 1
        self.bytes += len(mosi)
        if self.real_time:
            rest = len(mosi) * 8 / self.hz - (time.monotonic() - start)
            if rest > 0:
                time.sleep(rest)
        return bytes(miso)


class FakeSensorUnit:
    """Answers sensor_data (IR cm in port order, LIDAR cm MSB first) and corridor_data."""

    def __init__(self, ir_cm=(12, 33, 35, 41, 255), lidar_cm: int = 385):
        self.set(ir_cm, lidar_cm)
        self.requests = 0

    def set(self, ir_cm, lidar_cm: int) -> None:
        self.ir_cm = tuple(ir_cm)
        self.lidar_cm = lidar_cm

    def on_frame(self, message_id: int, payload: bytes) -> bool:
        return False  # the sensor unit takes no commands

    def on_request(self, requested_id: int) -> bytes | None:
        self.requests += 1
        lidar = self.lidar_cm.to_bytes(2, "big")
        if requested_id == 0x24:
            return encode_frame(0x24, bytes(self.ir_cm) + lidar)
        if requested_id == 0x25:
            down, fl, bl, fr, br = self.ir_cm
            left = 255 if 255 in (fl, bl) else (fl + bl) // 2
            right = 255 if 255 in (fr, br) else (fr + br) // 2
            return encode_frame(0x25, lidar + bytes([down, left, right]))
        return None


@dataclass
class FakeMotorUnit:
    """Takes walk, servo speed, neutral and obstacle gait; answers busy, servo status and debug."""

    busy: bool = False
    received: list = field(default_factory=list)      # (message name, payload) in arrival order
    debug: deque = field(default_factory=deque)        # texts waiting to be read
    debug_seq: int = 0
    servo: dict = field(default_factory=lambda: {
        "answering": (1 << 18) - 1, "duplicated": 0, "error_flags_any": 0, "last_error_id": 0,
        "last_error_flags": 0, "max_temperature": 41, "min_voltage": 11.8, "rx_timeouts": 0,
        "rx_bad_packets": 0, "step_count": 0})

    def on_frame(self, message_id: int, payload: bytes) -> bool:
        msg = by_id(message_id)
        if msg is None or msg.direction != "master_to_slave" or "motor" not in msg.units:
            return False
        self.received.append((msg.name, bytes(payload)))
        return True

    def walks(self) -> list[bytes]:
        return [p for name, p in self.received if name == "walk"]

    def on_request(self, requested_id: int) -> bytes | None:
        if requested_id == 0x03:
            return encode_message("busy_rotating", {"busy": int(self.busy)})
        if requested_id == 0x22:
            return encode_message("servo_status", self.servo)
        if requested_id == 0x23:
            text = self.debug.popleft() if self.debug else ""
            if text:
                self.debug_seq = (self.debug_seq + 1) & 0xFF
            return encode_message("debug_string", {"seq": self.debug_seq, "text": text})
        return None


def scripted_buses(clock: Clock, hz: int, real_time: bool = False, sensor: FakeSensorUnit | None = None,
                   motor: FakeMotorUnit | None = None) -> dict[str, ScriptedBus]:
    """Both units on scripted buses sharing one clock."""
    return {"sensor": ScriptedBus(ScriptedSlave(sensor or FakeSensorUnit()), hz, clock, real_time),
            "motor": ScriptedBus(ScriptedSlave(motor or FakeMotorUnit()), hz, clock, real_time)}
