"""The virtual SPI bus of DESIGN.md on Unix stream sockets, paced in real time (or R times faster).

<spi-dir>/spi0.0.sock is the motor unit, spi1.0.sock the sensor unit (robot.json "edge.spi_devices",
the 2016 wiring). One transfer: the client sends the clock rate in Hz (4 bytes, big-endian), the
length N (2 bytes, big-endian, 1..4096) and N MOSI bytes; the server answers exactly N MISO bytes,
once the transfer's N*8/Hz have passed on the paced clock. A bad request (length 0 or over 4096,
a clock rate the slave cannot take, a connection that closes inside a request) is reported with
what was wrong, and that connection is closed; the others carry on.

One thread: the loop advances the simulator to the paced target in short slices and serves the
sockets between them, so transfers happen in lockstep with the firmware."""

from __future__ import annotations

import math
import os
import selectors
import socket
import struct
import sys
import time
from pathlib import Path
from typing import Callable

from hexwire.vbus import socket_name

from .simulator import MAX_TRANSFER, UNITS, SimError, Simulator

HEADER = struct.Struct(">IH")
SLICE_NS = 5_000_000  # at most this much simulated time between two looks at the sockets
# the least simulated time worth a step when the simulator has caught up with the paced target:
# without it an idle bus makes the loop spin on steps of microseconds (a busy bus hid that: each
# transfer puts the simulator ahead of the target until its answer is due)
MIN_STEP_NS = 1_000_000


LAG_WARN_S = 0.5  # behind the paced target by more than this (real seconds): say so


class _Conn:
    def __init__(self, sock: socket.socket, unit: str, name: str):
        self.sock, self.unit, self.name = sock, unit, name
        self.buf = bytearray()
        self.out = b""          # a reply waiting for its due time
        self.due_ns = 0
        self.closed = False
        self.answered: tuple[float, int] | None = None  # (monotonic, simulated ns) of the last answer sent


class SpiServer:
    def __init__(self, sim: Simulator, spi_dir: str | Path, rate: float = 1.0,
                 log: Callable[[str], None] | None = None):
        if not (isinstance(rate, (int, float)) and rate > 0 and rate < float("inf")):
            raise SimError(f"rate {rate!r}: must be a positive number (1 = real time)")
        self.sim, self.rate = sim, float(rate)
        self.dir = Path(spi_dir)
        self.log = log or (lambda msg: print(f"hexwire sim: {msg}", file=sys.stderr, flush=True))
        self.errors: list[str] = []
        self.transfers = 0
        self.sel = selectors.DefaultSelector()
        self.dir.mkdir(parents=True, exist_ok=True)
        self.paths: dict[str, Path] = {}
        self._listeners: list[socket.socket] = []
        for unit in UNITS:
            path = self.dir / socket_name(unit)
            if path.exists() or path.is_symlink():
                if not path.is_socket():
                    raise SimError(f"{path} exists and is not a socket; not replacing it")
                path.unlink()
            ls = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            ls.bind(str(path))
            ls.listen(8)
            ls.setblocking(False)
            self.sel.register(ls, selectors.EVENT_READ, ("listen", unit))
            self._listeners.append(ls)
            self.paths[unit] = path
        self._conns: list[_Conn] = []
        self._wall0 = time.monotonic()
        self._sim0 = sim.t_ns
        self.behind_s = 0.0       # the largest lag behind the paced target seen
        self._behind_logged = -1e9

    # -- pacing ---------------------------------------------------------------------------------
    def target_ns(self) -> int:
        return self._sim0 + int((time.monotonic() - self._wall0) * self.rate * 1e9)

    def step(self, max_wait_s: float = 0.002) -> None:
        """Advance the simulator towards the paced target by at most one slice, then serve what the
        sockets have (waiting up to max_wait_s when the simulator is ahead)."""
        target = self.target_ns()
        sim = self.sim
        self._note_lag((target - sim.t_ns) * 1e-9 / self.rate)
        if target - sim.t_ns >= MIN_STEP_NS:
            sim.advance_to_ns(min(target, sim.t_ns + SLICE_NS))
            wait = 0.0
        else:  # caught up: sleep until a step's worth is due (a request wakes it, and starts on the paced clock)
            wait = min(max_wait_s, (MIN_STEP_NS - (target - sim.t_ns)) / (self.rate * 1e9))
        self._flush_due()
        pending = [c for c in self._conns if c.out]
        timeout = wait
        if pending:
            soonest = min(c.due_ns for c in pending)
            wait = min(wait, max(0.0, (soonest - self.target_ns()) / (self.rate * 1e9)))
            # epoll counts whole milliseconds and rounds a timeout up: an answer would go out up to
            # 1 ms late. Wait the whole milliseconds there, the rest below on a precise sleep
            timeout = math.floor(wait * 1000) / 1000
        events = self.sel.select(timeout=timeout)
        for key, _ in events:
            kind, obj = key.data
            if kind == "listen":
                self._accept(key.fileobj, obj)
            else:
                self._read(obj)
        if pending and not events:
            rest = (soonest - self.target_ns()) / (self.rate * 1e9)
            if 0 < rest <= wait:
                time.sleep(rest)
        self._flush_due()

    def _note_lag(self, lag_s: float) -> None:
        """Say so, at most every 5 s, when the simulator falls behind its pace by more than half a
        second of real time (the CPU cannot keep up, e.g. --firmware avr on a busy machine):
        clients see slow transfers and time-outs, and should know why."""
        self.behind_s = max(self.behind_s, lag_s)
        now = time.monotonic()
        if lag_s > LAG_WARN_S and now - self._behind_logged >= 5.0:
            self._behind_logged = now
            self.log(f"{lag_s:.1f} s behind real time x {self.rate:g} (the CPU cannot keep up; "
                     "transfers are answered late)")

    def _flush_due(self) -> None:
        now = self.target_ns()
        for c in list(self._conns):
            if c.out and c.due_ns <= now:
                out, c.out = c.out, b""
                c.answered = (time.monotonic(), c.due_ns)
                try:
                    c.sock.sendall(out)
                except OSError as exc:
                    self._drop(c, f"client went away before its answer was sent ({exc.strerror or exc})")
                    continue
                self._serve(c)  # a client may have sent its next request already

    # -- connections --------------------------------------------------------------------------
    def _accept(self, ls: socket.socket, unit: str) -> None:
        try:
            sock, _ = ls.accept()
        except BlockingIOError:
            return
        sock.setblocking(False)
        c = _Conn(sock, unit, socket_name(unit))
        self._conns.append(c)
        self.sel.register(sock, selectors.EVENT_READ, ("conn", c))

    def _read(self, c: _Conn) -> None:
        try:
            data = c.sock.recv(65536)
        except BlockingIOError:
            return
        except OSError as exc:
            self._drop(c, f"read failed: {exc.strerror or exc}")
            return
        if not data:
            if c.buf:
                self._error(c, self._short_read(c))
            self._drop(c, None)
            return
        c.buf += data
        self._serve(c)

    def _short_read(self, c: _Conn) -> str:
        if len(c.buf) < HEADER.size:
            return (f"short read: the connection closed {len(c.buf)} bytes into a {HEADER.size}-byte "
                    f"request header (4-byte clock rate, 2-byte length)")
        _, n = HEADER.unpack_from(c.buf)
        return f"short read: the connection closed after {len(c.buf) - HEADER.size} of {n} MOSI bytes"

    def _serve(self, c: _Conn) -> None:
        """Carry out the next complete request of c, unless its previous answer is still due."""
        if c.closed or c.out or len(c.buf) < HEADER.size:
            return
        hz, n = HEADER.unpack_from(c.buf)
        if not 1 <= n <= MAX_TRANSFER:
            self._error(c, f"bad request: length {n} (a transfer carries 1..{MAX_TRANSFER} bytes)")
            self._drop(c, None)
            return
        try:
            self.sim.check_transfer(c.unit, hz, n)
        except SimError as exc:
            self._error(c, f"bad request: {exc}")
            self._drop(c, None)
            return
        if len(c.buf) < HEADER.size + n:
            return
        mosi = bytes(c.buf[HEADER.size:HEADER.size + n])
        del c.buf[:HEADER.size + n]
        # the transfer starts when the request is complete on the paced clock; a simulator behind
        # that clock keeps the client's pause since its last answer instead (catching up at once
        # would stretch the gap between a request and its follow-up by the whole lag, past the
        # slave's stale timeout, and a slow host would read as a broken bus)
        start = self.target_ns()
        if c.answered is not None:
            wall, sim_ns = c.answered
            start = min(start, sim_ns + int((time.monotonic() - wall) * self.rate * 1e9))
        self.sim.advance_to_ns(start)
        c.out = self.sim.spi_transfer(c.unit, hz, mosi)
        c.due_ns = self.sim.t_ns
        self.transfers += 1

    def _error(self, c: _Conn, msg: str) -> None:
        text = f"{c.name}: {msg}"
        self.errors.append(text)
        self.log(text)

    def _drop(self, c: _Conn, msg: str | None) -> None:
        if msg:
            self._error(c, msg)
        if c.closed:
            return
        c.closed = True
        try:
            self.sel.unregister(c.sock)
        except (KeyError, ValueError):
            pass
        c.sock.close()
        self._conns.remove(c)

    def close(self) -> None:
        for c in list(self._conns):
            self._drop(c, None)
        for ls in self._listeners:
            self.sel.unregister(ls)
            ls.close()
        for path in self.paths.values():
            try:
                os.unlink(path)
            except FileNotFoundError:
                pass
        self.sel.close()
