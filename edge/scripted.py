"""A scripted SPI bus for tests and benchmarks: the units' own SPI slave engine
(firmware/common/hw_spi_slave.c with the frame codec, built as build/host/libspislave.so by `make
host-libs`, loaded with ctypes) with fake sensor and motor units behind it, and faults to inject:
refusals (FAIL), a slave whose SPI is off (no ACK), bit flips on MOSI or MISO (bad parity either
way), and noise bytes between frames. The engine is the real one byte for byte: ACK/FAIL after
every frame, the reply streamed while the master clocks 0x00, the one-byte MISO lag, FAIL held
while a bad frame's rest is skipped, everything half-done dropped after slave_stale_ms without a
byte, both frame forms, the switch to v2 form at the first v2 frame it ACKs and 2016 frames
refused after it until restart(). What the fakes simulate sits above it, in its handlers."""

from __future__ import annotations

import ctypes
import os
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

from hexwire.frame import PROTOCOL, by_id, encode_frame, encode_message

from .clock import Clock

IDLE = PROTOCOL["garbage_byte"]
DATA_REQUEST = 0x02

_U8P = ctypes.POINTER(ctypes.c_uint8)
_FRAME_FN = ctypes.CFUNCTYPE(ctypes.c_uint8, ctypes.c_void_p, ctypes.c_uint8, _U8P, ctypes.c_uint8)
_REQUEST_FN = ctypes.CFUNCTYPE(ctypes.c_uint8, ctypes.c_void_p, ctypes.c_uint8, _U8P, ctypes.c_uint8)
_TAKES_ID_FN = ctypes.CFUNCTYPE(ctypes.c_uint8, ctypes.c_void_p, ctypes.c_uint8)
_lib: ctypes.CDLL | None = None


class EngineMissing(RuntimeError):
    pass


def engine_path() -> Path:
    """build/host/libspislave.so of the repository (HEXWIRE_HOST_LIBS overrides the folder)."""
    folder = os.environ.get("HEXWIRE_HOST_LIBS")
    base = Path(folder) if folder else Path(__file__).resolve().parent.parent / "build" / "host"
    return base / "libspislave.so"


def _engine() -> ctypes.CDLL:
    global _lib
    if _lib is None:
        path = engine_path()
        if not path.is_file():
            raise EngineMissing(f"{path} does not exist: build it with `make host-libs`")
        lib = ctypes.CDLL(str(path))
        lib.hwx_slave_size.restype = ctypes.c_size_t
        lib.hwx_slave_size.argtypes = []
        lib.hwx_slave_init.restype = None
        lib.hwx_slave_init.argtypes = [ctypes.c_void_p, _FRAME_FN, _REQUEST_FN, _FRAME_FN, _TAKES_ID_FN]
        lib.hwx_slave_byte.restype = ctypes.c_uint8
        lib.hwx_slave_byte.argtypes = [ctypes.c_void_p, ctypes.c_uint8, ctypes.c_uint32]
        for name in ("hwx_slave_v2", "hwx_slave_idle"):
            getattr(lib, name).restype = ctypes.c_uint8
            getattr(lib, name).argtypes = [ctypes.c_void_p]
        for name in ("hwx_slave_frames_ok", "hwx_slave_frames_failed", "hwx_slave_plan_misses"):
            getattr(lib, name).restype = ctypes.c_uint16
            getattr(lib, name).argtypes = [ctypes.c_void_p]
        _lib = lib
    return _lib


class ScriptedSlave:
    """The C engine (hw_spi_slave_byte) with `unit` as its handlers: the unit answers frames
    (on_frame) and requests (on_request); what it takes, the engine asks first, purely, of
    `takes(message_id, payload)` and `answers` (the requested IDs it has a reply for; without
    them: every frame and request), as the units' accepts() handler says before an ACK slot."""

    def __init__(self, unit):
        self.unit = unit
        self.refuse = 0          # frames still to refuse (fault injection)
        self._lib = _engine()
        self._state = ctypes.create_string_buffer(self._lib.hwx_slave_size())
        # kept alive as long as the engine may call them
        self._handlers = (_FRAME_FN(self._on_frame), _REQUEST_FN(self._on_request), _FRAME_FN(self._accepts),
                          _TAKES_ID_FN(self._takes_id))
        self.restart()

    def restart(self) -> None:
        """hw_spi_slave_init: what a unit reset does (2016 form again, counters cleared)."""
        self._lib.hwx_slave_init(self._state, *self._handlers)

    @property
    def v2(self) -> bool:
        """In v2 form (2016 frames refused)."""
        return bool(self._lib.hwx_slave_v2(self._state))

    @property
    def idle(self) -> bool:
        """Between frames (the engine's decoder waits for a frame's first byte)."""
        return bool(self._lib.hwx_slave_idle(self._state))

    @property
    def frames_ok(self) -> int:
        return self._lib.hwx_slave_frames_ok(self._state)

    @property
    def frames_failed(self) -> int:
        return self._lib.hwx_slave_frames_failed(self._state)

    @property
    def plan_misses(self) -> int:
        """Bytes whose planned (fast) answer was not the engine's long way: none expected."""
        return self._lib.hwx_slave_plan_misses(self._state)

    def byte(self, mosi: int, now_ms: int) -> int:
        """One MOSI byte at now_ms; the byte loaded for the next one."""
        return self._lib.hwx_slave_byte(self._state, mosi, now_ms & 0xFFFFFFFF)

    # ---- the handlers (in the units: the interrupt's; here: the fake unit's) ----
    def _accepts(self, _ctx, message_id: int, payload, length: int) -> int:
        if self.refuse:
            return 0
        if message_id == DATA_REQUEST:
            answers = getattr(self.unit, "answers", None)
            return int(answers is None or payload[0] in answers)
        takes = getattr(self.unit, "takes", None)
        return int(takes is None or bool(takes(message_id, ctypes.string_at(payload, length))))

    def _takes_id(self, _ctx, message_id: int) -> int:
        takes = getattr(self.unit, "takes", None)
        return int(takes is None or bool(takes(message_id, None)))

    def _on_frame(self, _ctx, message_id: int, payload, length: int) -> int:
        if self.refuse:
            self.refuse -= 1
            return 0
        return int(bool(self.unit.on_frame(message_id, ctypes.string_at(payload, length))))

    def _on_request(self, _ctx, requested_id: int, out, cap: int) -> int:
        if self.refuse:
            self.refuse -= 1
            return 0
        reply = self.unit.on_request(requested_id) or b""
        if len(reply) > cap:
            return 0
        ctypes.memmove(out, reply, len(reply))
        return len(reply)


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
                if -len(seen) <= i < len(seen):  # a byte past a short transfer's end: nothing to hit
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
                if -len(miso) <= i < len(miso):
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

    answers = frozenset({0x24, 0x25})  # the requested IDs it has a reply for

    def takes(self, message_id: int, payload: bytes | None) -> bool:
        return False  # the sensor unit takes no commands

    def on_frame(self, message_id: int, payload: bytes) -> bool:
        return False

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

    answers = frozenset({0x03, 0x22, 0x23})  # the requested IDs it has a reply for

    def takes(self, message_id: int, payload: bytes | None) -> bool:
        """Pure: whether it takes a frame of this ID (payload None: whatever its payload)."""
        msg = by_id(message_id)
        return msg is not None and msg.direction == "master_to_slave" and "motor" in msg.units

    def on_frame(self, message_id: int, payload: bytes) -> bool:
        if not self.takes(message_id, payload):
            return False
        self.received.append((by_id(message_id).name, bytes(payload)))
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
