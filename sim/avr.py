"""The firmware in the loop as it would be flashed: build/firmware/{sensor,motor}.elf under simavr,
through build/hil/libhexwire_avr.so (firmware/hil/avr_unit.c, made by `make hil-lib`).

Each unit runs instruction by instruction at the F_CPU its image names; the library models the
wires around it (the SPI master at the wire's clock, USART0 with the AX-12 direction pin, the ADC
pins, the LIDAR line) and measures the budgets (`stats()`). A unit that crashes, hangs or resets
raises AvrFault naming the unit, the PC and the simulated time."""

from __future__ import annotations

import ctypes
import json
import os
from pathlib import Path

from .firmware import FirmwareError

HIL_REACHED, HIL_UART, HIL_FAULT = 0, 1, -1
LIDAR_PIN = ("D", 5)  # PD5, PCINT29 (firmware/hal/avr/lidar_capture.c)
_ROOT = Path(__file__).resolve().parent.parent
_lib: ctypes.CDLL | None = None


class AvrFault(RuntimeError):
    """A unit's image crashed, hung or reset itself; the simulator must not serve it any more."""


def elf_dir() -> Path:
    """build/firmware of the repository (HEXWIRE_ELF_DIR overrides it)."""
    override = os.environ.get("HEXWIRE_ELF_DIR")
    return Path(override) if override else _ROOT / "build" / "firmware"


def _library() -> ctypes.CDLL:
    global _lib
    if _lib is not None:
        return _lib
    path = Path(os.environ.get("HEXWIRE_HIL_LIB", _ROOT / "build" / "hil" / "libhexwire_avr.so"))
    if not path.is_file():
        raise FirmwareError(f"{path} does not exist: build the simavr harness with `make hil-lib`")
    try:
        lib = ctypes.CDLL(str(path))
    except OSError as exc:
        raise FirmwareError(f"{path}: cannot load: {exc}") from None
    p, u8p, u64, u32, u16 = ctypes.c_void_p, ctypes.c_char_p, ctypes.c_uint64, ctypes.c_uint32, ctypes.c_uint16
    for name, args, res in (
            ("hil_open", [ctypes.c_char_p, ctypes.c_char_p, u32, ctypes.c_char_p, ctypes.c_size_t], p),
            ("hil_close", [p], None),
            ("hil_reset", [p, u64], None),
            ("hil_run", [p, u64], ctypes.c_int),
            ("hil_time_ns", [p], u64),
            ("hil_fault", [p], ctypes.c_char_p),
            ("hil_f_cpu", [p], u32),
            ("hil_spi_begin", [p, u64, u32, u32, u8p, u16], ctypes.c_int),
            ("hil_spi_result", [p, ctypes.c_void_p, u16], ctypes.c_int),
            ("hil_uart_take", [p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int], ctypes.c_int),
            ("hil_uart_put", [p, u64, u8p, ctypes.c_int], None),
            ("hil_adc_mv", [p, ctypes.c_uint8, u32], None),
            ("hil_pin", [p, ctypes.c_char, ctypes.c_uint8, ctypes.c_uint8], None),
            ("hil_stats_json", [p, ctypes.c_char_p, ctypes.c_size_t], ctypes.c_int)):
        f = getattr(lib, name)
        f.argtypes, f.restype = args, res
    _lib = lib
    return lib


class AvrUnit:
    """One unit's image under simavr, with the host build's interface where the simulator uses both
    (init, set_time_ns, adc_set, lidar_pin); its time moves only by run()."""

    def __init__(self, unit: str, directory: Path | None = None, uart_baud: int = 1_000_000,
                 adc_scale: tuple[float, int] = (5.0, 1023)):
        self.unit = unit
        self.h = None
        self.adc_scale = adc_scale  # (Vref in volts, the converter's largest count)
        self.path = (directory or elf_dir()) / f"{unit}.elf"
        self.lib = _library()
        err = ctypes.create_string_buffer(512)
        h = self.lib.hil_open(str(self.path).encode(), unit.encode(), uart_baud, err, len(err))
        if not h:
            raise FirmwareError(err.value.decode(errors="replace"))
        self.h = ctypes.c_void_p(h)
        self.f_cpu = int(self.lib.hil_f_cpu(self.h))
        self._bytes = ctypes.create_string_buffer(512)
        self._times = (ctypes.c_uint64 * 512)()
        self._miso = ctypes.create_string_buffer(4096)

    def close(self) -> None:
        """frees the unit's slot in the library (a process holds at most 64 at once)"""
        if self.h is not None:
            self.lib.hil_close(self.h)
            self.h = None

    def __del__(self):
        self.close()

    def init(self, t_ns: int) -> None:
        """a reset of the chip at t_ns (the host build's init)"""
        self.lib.hil_reset(self.h, t_ns)

    def set_time_ns(self, t_ns: int) -> None:
        """nothing: the image keeps its own clock, which run() moves"""

    def adc_set(self, channel: int, count: int) -> None:
        """the IR model's count on an ADC pin, as the millivolts that give it (adc_millivolts)"""
        self.adc_mv(channel, adc_millivolts(count, *self.adc_scale))

    def lidar_pin(self, level: int) -> None:
        self.pin(*LIDAR_PIN, level)

    def run(self, t_ns: int) -> int:
        r = self.lib.hil_run(self.h, t_ns)
        if r == HIL_FAULT:
            raise AvrFault(self.fault())
        return r

    def fault(self) -> str:
        return self.lib.hil_fault(self.h).decode(errors="replace")

    def spi_begin(self, t0_ns: int, hz: int, gap_ns: int, mosi: bytes) -> int:
        """starts a transfer; returns when its last byte ends"""
        if self.lib.hil_spi_begin(self.h, t0_ns, hz, gap_ns, mosi, len(mosi)) != 0:
            raise FirmwareError(f"{self.unit} unit: a transfer is already running")
        return t0_ns + (len(mosi) * 8 * 1_000_000_000) // hz + (len(mosi) - 1) * gap_ns

    def spi_result(self, n: int) -> bytes:
        if self.lib.hil_spi_result(self.h, self._miso, n) != n:
            raise FirmwareError(f"{self.unit} unit: the transfer has not ended")
        return self._miso.raw[:n]

    def uart_take(self) -> list[tuple[int, int]]:
        n = self.lib.hil_uart_take(self.h, self._bytes, self._times, len(self._bytes))
        raw = self._bytes.raw
        return [(raw[i], self._times[i]) for i in range(n)]

    def uart_put(self, t_ns: int, data: bytes) -> None:
        self.lib.hil_uart_put(self.h, t_ns, data, len(data))

    def adc_mv(self, channel: int, millivolts: int) -> None:
        self.lib.hil_adc_mv(self.h, channel, millivolts)

    def pin(self, port: str, bit: int, level: int) -> None:
        self.lib.hil_pin(self.h, port.encode(), bit, level)

    def stats(self) -> dict:
        buf = ctypes.create_string_buffer(8192)
        if self.lib.hil_stats_json(self.h, buf, len(buf)) < 0:
            raise FirmwareError(f"{self.unit} unit: statistics do not fit {len(buf)} bytes")
        return json.loads(buf.value)


def adc_millivolts(count: int, vref_volts: float, adc_max: int) -> int:
    """The pin voltage, in whole millivolts, that simavr's converter (mV * max / Vref) turns into
    `count`: the chip's own conversion is V * (max + 1) / Vref, which the IR model already did."""
    vref_mv = int(round(vref_volts * 1000))
    return -(-count * vref_mv // adc_max) if count > 0 else 0
