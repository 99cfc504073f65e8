"""The firmware in the loop: the units' host builds (build/host/libsensor.so, libmotor.so, made by
`make host-libs`) loaded with ctypes. Each Simulator loads private copies, so two simulators in one
process never share a unit's globals; restarting a unit is calling its init again."""

from __future__ import annotations

import ctypes
import os
import shutil
import tempfile
from pathlib import Path


class FirmwareError(RuntimeError):
    pass


def host_lib_dir() -> Path:
    """build/host beside the package folders: the repository's in a checkout or an editable install,
    the copy a wheel built after `make host-libs` carries in an install (setup.py); HEXWIRE_HOST_LIBS
    overrides it."""
    override = os.environ.get("HEXWIRE_HOST_LIBS")
    if override:
        return Path(override)
    return Path(__file__).resolve().parent.parent / "build" / "host"


def _load_private(path: Path) -> ctypes.CDLL:
    if not path.is_file():
        raise FirmwareError(f"{path} does not exist: build the firmware host libraries with `make host-libs` (for an "
                            "installed hexwire, before building its wheel, or point HEXWIRE_HOST_LIBS at them)")
    with tempfile.TemporaryDirectory(prefix="hexwire-sim-") as tmp:
        copy = Path(tmp) / path.name
        shutil.copyfile(path, copy)
        try:
            return ctypes.CDLL(str(copy), mode=ctypes.RTLD_LOCAL)
        except OSError as exc:
            raise FirmwareError(f"{path}: cannot load: {exc}") from None


class FirmwareUnit:
    """One unit's host build: init/poll, its clock and its SPI slave."""

    def __init__(self, unit: str, lib_dir: Path | None = None):
        self.unit = unit
        self.path = (lib_dir or host_lib_dir()) / f"lib{unit}.so"
        self.lib = _load_private(self.path)
        self.init_fn = self._fn(f"{unit}_init", [], None)
        self.poll = self._fn(f"{unit}_poll", [], None)
        self._set_time = self._fn("hal_host_set_time_us", [ctypes.c_uint64], None)
        self.spi_byte = self._fn("hal_host_spi_transfer", [ctypes.c_uint8], ctypes.c_uint8)
        self._us = -1

    def _fn(self, name: str, argtypes, restype):
        try:
            f = getattr(self.lib, name)
        except AttributeError:
            raise FirmwareError(f"{self.path} does not export {name}()") from None
        f.argtypes = argtypes
        f.restype = restype
        return f

    def set_time_ns(self, t_ns: int) -> None:
        us = t_ns // 1000
        if us != self._us:
            self._set_time(us)
            self._us = us

    def init(self, t_ns: int) -> None:
        self._us = -1
        self.set_time_ns(t_ns)
        self.init_fn()


class SensorUnit(FirmwareUnit):
    def __init__(self, lib_dir: Path | None = None):
        super().__init__("sensor", lib_dir)
        self.adc_set = self._fn("hal_host_adc_set", [ctypes.c_uint8, ctypes.c_uint16], None)
        self.lidar_pin = self._fn("hal_host_lidar_pin", [ctypes.c_uint8], None)


class MotorUnit(FirmwareUnit):
    def __init__(self, lib_dir: Path | None = None):
        super().__init__("motor", lib_dir)
        self._take_tx = self._fn("hal_host_uart_take_tx", [ctypes.c_void_p, ctypes.c_uint16], ctypes.c_uint16)
        self._put_rx = self._fn("hal_host_uart_put_rx", [ctypes.c_char_p, ctypes.c_uint16], None)
        self.receiving = self._fn("hal_host_uart_receiving", [], ctypes.c_uint8)
        self._state_name = self._fn("motor_state_name", [], ctypes.c_char_p)
        self._buf = ctypes.create_string_buffer(1024)

    def state_name(self) -> str:
        """boot, configure, scan, standup, stance, ready, step or rotate (motor.h)"""
        return self._state_name().decode()

    def take_tx(self) -> bytes:
        out = b""
        while True:
            n = self._take_tx(self._buf, len(self._buf))
            if not n:
                return out
            out += self._buf.raw[:n]

    def put_rx(self, data: bytes) -> None:
        self._put_rx(data, len(data))
