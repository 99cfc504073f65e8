"""The Bus interface and its implementations.

A Bus is one SPI slave on its chip select: `xfer(mosi) -> miso` is one transfer with chip select
held for its length (what spidev.xfer2 does), and `hz` is its clock. MISO byte k is what the slave
had loaded before byte k began (the one-byte lag). A bus that cannot transfer raises BusError
with what is missing."""

from __future__ import annotations

import os
import socket
import struct
from pathlib import Path
from typing import Protocol

from hexwire.vbus import default_spi_dir, socket_path, spi_device

MAX_SOCKET_TRANSFER = 4096


class Bus(Protocol):
    hz: int

    def xfer(self, mosi: bytes) -> bytes: ...


class BusError(OSError):
    """A transfer that did not happen (device missing, simulator gone, short answer)."""


class SpidevBus:
    """/dev/spidevB.C through the spidev module (installed on the Pi only)."""

    def __init__(self, bus: int, cs: int, hz: int):
        path = f"/dev/spidev{bus}.{cs}"
        try:
            import spidev  # noqa: PLC0415 - optional: only the Pi has it
        except ImportError:
            raise BusError("--bus spidev needs the Python module 'spidev', which is not installed "
                           "(on the Pi: .venv/bin/pip install spidev)") from None
        if not os.path.exists(path):
            raise BusError(f"SPI device {path} does not exist (enable SPI on the Pi: dtparam=spi=on, and for "
                           f"bus 1 dtoverlay=spi1-1cs in /boot/firmware/config.txt)")
        self.hz = hz
        self.path = path
        self._dev = spidev.SpiDev()
        try:
            self._dev.open(bus, cs)
        except OSError as exc:
            raise BusError(f"cannot open {path}: {exc.strerror} (is the user in the 'spi' group?)") from None
        self._dev.mode = 0
        self._dev.max_speed_hz = hz

    def xfer(self, mosi: bytes) -> bytes:
        try:
            return bytes(self._dev.xfer2(list(mosi)))
        except OSError as exc:
            raise BusError(f"{self.path}: transfer failed: {exc}") from None

    def close(self) -> None:
        self._dev.close()


class SocketBus:
    """The simulator's virtual SPI bus (DESIGN.md): 4-byte BE clock Hz, 2-byte BE length, N MOSI
    bytes -> N MISO bytes. Reconnects on the next transfer after the simulator went away."""

    def __init__(self, path: str | Path, hz: int, timeout_s: float = 5.0):
        self.path = str(path)
        self.hz = hz
        self._timeout = timeout_s
        self._sock: socket.socket | None = None

    def _connect(self) -> socket.socket:
        if self._sock is None:
            s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            s.settimeout(self._timeout)
            try:
                s.connect(self.path)
            except (FileNotFoundError, ConnectionRefusedError) as exc:
                s.close()
                raise BusError(f"no simulator SPI bus at {self.path} ({exc.strerror}): start `hexwire sim` with "
                               f"the same --spi-dir") from None
            # blocking, with the timeout in the kernel: a Python timeout would poll() before every
            # send and recv, two more system calls a transfer
            s.settimeout(None)
            tv = struct.pack("ll", int(self._timeout), int(self._timeout % 1 * 1e6))
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, tv)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_SNDTIMEO, tv)
            self._sock = s
        return self._sock

    def xfer(self, mosi: bytes) -> bytes:
        if not 1 <= len(mosi) <= MAX_SOCKET_TRANSFER:
            raise ValueError(f"a transfer carries 1..{MAX_SOCKET_TRANSFER} bytes, not {len(mosi)}")
        s = self._connect()
        try:
            s.sendall(struct.pack(">IH", self.hz, len(mosi)) + bytes(mosi))
            out = bytearray()
            while len(out) < len(mosi):
                chunk = s.recv(len(mosi) - len(out))
                if not chunk:
                    raise BusError(f"{self.path}: the simulator closed the connection after {len(out)} of "
                                   f"{len(mosi)} bytes")
                out += chunk
            return bytes(out)
        except BlockingIOError:  # SO_RCVTIMEO or SO_SNDTIMEO ran out
            self.close()
            raise BusError(f"{self.path}: the simulator did not answer within {self._timeout:g} s") from None
        except (OSError, BusError) as exc:
            self.close()
            if isinstance(exc, BusError):
                raise
            raise BusError(f"{self.path}: {exc}") from None

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None


class SimBus:
    """An in-process simulator: `sim.spi_transfer(unit, hz, mosi) -> miso`, which advances the
    simulated time by N*8/hz while clocking the bytes through the firmware."""

    def __init__(self, sim, unit: str, hz: int):
        self._sim = sim
        self.unit = unit
        self.hz = hz

    def xfer(self, mosi: bytes) -> bytes:
        return bytes(self._sim.spi_transfer(self.unit, self.hz, bytes(mosi)))


def open_buses(kind: str, hz: int, spi_dir: str | Path | None = None) -> dict[str, Bus]:
    """Both units' buses for `hexwire edge --bus KIND`."""
    if kind == "spidev":
        return {unit: SpidevBus(*spi_device(unit), hz) for unit in ("motor", "sensor")}
    if kind == "sim":
        if spi_dir is None:
            spi_dir = default_spi_dir()
        buses = {unit: SocketBus(socket_path(spi_dir, unit), hz) for unit in ("motor", "sensor")}
        for bus in buses.values():
            bus.xfer(bytes(1))  # fail now, with what is missing, rather than retry forever; 0x00 is idle
        return buses
    raise BusError(f"unknown bus '{kind}': use spidev or sim")
