"""Shared pieces of the simulator tests: the shipped mazes (mazes/), the firmware host libraries, and a
2016-style SPI master (each write its own transfer, as the 2016 central unit's spidev calls)."""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Callable

import pytest

from hexwire.frame import FrameError, decode, decode_fields, encode_message
from hexwire.sim.firmware import host_lib_dir
from hexwire.maze import MAZES_DIR

MAZES = MAZES_DIR
HZ = 25_000  # the 2016 spidev clock
ACK = 0x0F


def need_host_libs() -> None:
    missing = [p for p in (host_lib_dir() / "libmotor.so", host_lib_dir() / "libsensor.so") if not p.is_file()]
    if missing:
        pytest.skip(f"{', '.join(map(str, missing))} missing: `make host-libs` builds them (make test does)")


def serve_in_background(server) -> Callable[[], None]:
    """Steps an SpiServer in a daemon thread (as `hexwire sim` steps it in its loop); the returned
    function stops the thread, waits for it and closes the server."""
    stop = threading.Event()

    def loop():
        while not stop.is_set():
            server.step()

    th = threading.Thread(target=loop, daemon=True)
    th.start()

    def finish():
        stop.set()
        th.join(10)
        server.close()
    return finish


class Master2016:
    """The 2016 transaction (reference 1.2): garbage byte 0x00, the frame, read the ACK, then for a
    data request the reply (type byte, length byte, payload), every write and read a transfer of
    its own. `xfer(unit, mosi) -> miso` is the bus."""

    def __init__(self, xfer):
        self.xfer = xfer

    def send(self, unit: str, name: str, values: dict) -> int:
        self.xfer(unit, b"\x00")
        self.xfer(unit, encode_message(name, values))
        return self.xfer(unit, b"\x00")[0]

    def walk(self, x: float, y: float, rotation: float, auto: bool = True) -> int:
        return self.send("motor", "walk", {"x": x, "y": y, "rotation": rotation, "auto": int(auto)})

    def request(self, unit: str, requested_id: int) -> dict | None:
        """The decoded reply of a DATA_REQUEST, None when the slave did not ACK."""
        if self.send(unit, "data_request", {"requested_id": requested_id}) != ACK:
            return None
        t = self.xfer(unit, b"\x00")[0]
        if t & 0x80:
            n = self.xfer(unit, b"\x00")[0]
            frame = bytes([t, n]) + self.xfer(unit, bytes(n))
        else:
            frame = bytes([t]) + self.xfer(unit, b"\x00")
        try:
            return {k: v["value"] for k, v in decode_fields(decode(frame)).items()}
        except FrameError:
            return None  # e.g. the slave dropped the reply after a pause longer than its stale time

    def ask(self, unit: str, requested_id: int, tries: int = 20) -> dict:
        """request() retried as the 2016 master retried (it caught every error and tried again)."""
        for _ in range(tries):
            reply = self.request(unit, requested_id)
            if reply is not None:
                return reply
        raise AssertionError(f"{unit}: no reply to DATA_REQUEST {requested_id:#04x} in {tries} tries")


class SocketClient:
    """A client of the virtual SPI bus (DESIGN.md): 4-byte BE clock rate, 2-byte BE length, N MOSI
    bytes -> N MISO bytes; one connection per unit."""

    def __init__(self, spi_dir: Path, hz: int = HZ):
        import socket

        self.hz = hz
        self.socks = {}
        for unit, name in (("motor", "spi0.0.sock"), ("sensor", "spi1.0.sock")):
            s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            s.settimeout(20)
            s.connect(str(spi_dir / name))
            self.socks[unit] = s

    def xfer(self, unit: str, mosi: bytes) -> bytes:
        s = self.socks[unit]
        s.sendall(self.hz.to_bytes(4, "big") + len(mosi).to_bytes(2, "big") + mosi)
        out = b""
        while len(out) < len(mosi):
            chunk = s.recv(len(mosi) - len(out))
            assert chunk, f"{unit}: the server closed the connection"
            out += chunk
        return out

    def close(self) -> None:
        for s in self.socks.values():
            s.close()


def is_stop_frame(hex_bytes: str) -> bool:
    """A raw frame (spi/<unit>/frame "bytes", either form) that is a walk with x = y = rotation = 0
    in manual mode: the edge's stop frame."""
    frame = decode(bytes.fromhex(hex_bytes))
    return frame.message.name == "walk" and frame.payload == bytes.fromhex("7F 7F 7F 00")
