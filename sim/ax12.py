"""Emulated Dynamixel AX-12 servos on one half-duplex bus (protocol 1.0, as in the AX-12 manual).

Packets: FF FF ID LEN INSTR P1..Pn CHK with LEN = n + 2 and CHK = ~(ID + LEN + INSTR + sum P) & 0xFF;
status packets FF FF ID LEN ERR P1..Pn CHK. Instructions: PING, READ, WRITE, REG_WRITE, ACTION,
RESET, SYNC_WRITE. Each servo has the AX-12's control table (EEPROM 0..23, RAM 24..49), answers
after its return delay time (register 5, 2 us per unit) as its status return level (register 16)
allows, sets the error bits of the manual, and moves its present position towards the goal at the
moving speed (about 0.111 rpm per unit, 0 = as fast as the motor goes).

Faults: a servo can be `silent` (it obeys but never answers, a broken return line) and a servo can
carry another servo's ID; then both answer the same packets, and their replies, a few microseconds
apart, collide on the wire: the line is low whenever either drives it low (bit-level AND), and the
bytes are re-read from the merged line as a UART would.

Time is integer nanoseconds. Instruction codes and the addresses the firmware uses come from
schemas/robot.json "ax12_protocol"."""

from __future__ import annotations

from dataclasses import dataclass

from hexwire import schemas

_PROTOCOL = schemas.robot()["ax12_protocol"]
_INS, _ADDR = _PROTOCOL["instructions"], _PROTOCOL["addresses"]
PING, READ, WRITE = _INS["ping"], _INS["read"], _INS["write"]
REG_WRITE, ACTION, SYNC_WRITE = _INS["reg_write"], _INS["action"], _INS["sync_write"]
RESET = 0x06  # factory reset; the firmware never sends it

ERR_VOLTAGE, ERR_ANGLE, ERR_OVERHEAT, ERR_RANGE, ERR_CHECKSUM, ERR_OVERLOAD, ERR_INSTRUCTION = (
    1 << 0, 1 << 1, 1 << 2, 1 << 3, 1 << 4, 1 << 5, 1 << 6)

A_ID, A_RETURN_DELAY = _ADDR["id"], _ADDR["return_delay"]
A_CW_LIMIT, A_CCW_LIMIT = _ADDR["cw_angle_limit"], _ADDR["ccw_angle_limit"]
A_STATUS_RETURN, A_TORQUE_ENABLE = _ADDR["status_return_level"], _ADDR["torque_enable"]
A_GOAL, A_SPEED = _ADDR["goal_position"], _ADDR["moving_speed"]
A_PRESENT_POS, A_PRESENT_SPEED = _ADDR["present_position"], _ADDR["present_speed"]
A_VOLTAGE, A_TEMPERATURE, A_MOVING = _ADDR["present_voltage"], _ADDR["present_temperature"], _ADDR["moving"]
# the rest of the AX-12 manual's control table, which the firmware does not use
A_MODEL, A_REGISTERED, A_LOCK = 0, 44, 47
TABLE_SIZE = 50

# factory values; the temperature and voltage are the emulator's steady state (32 C, 12.0 V, as in
# the manual's example READ of the internal temperature)
_DEFAULTS = {
    0: 12, 1: 0, 2: 24, 3: 1, 4: 1, 5: 250, 6: 0, 7: 0, 8: 0xFF, 9: 0x03, 11: 70, 12: 60, 13: 140,
    14: 0xFF, 15: 0x03, 16: 2, 17: 36, 18: 36,
    24: 0, 25: 0, 26: 1, 27: 1, 28: 32, 29: 32, 34: 0xFF, 35: 0x03, 42: 120, 43: 32, 48: 32, 49: 0,
}
# writable addresses and the largest value of each (two-byte registers by their low address)
_WRITABLE_BYTE = {3: 253, 4: 254, 5: 254, 11: 150, 12: 250, 13: 250, 16: 2, 17: 0x7F, 18: 0x7F,
                  24: 1, 25: 1, 26: 254, 27: 254, 28: 254, 29: 254, 47: 1}
_WRITABLE_WORD = {6: 1023, 8: 1023, 14: 1023, 30: 1023, 32: 1023, 34: 1023, 48: 1023}
_EEPROM_END = 24


def checksum(body: bytes) -> int:
    """~(ID + LEN + INSTR/ERR + params) & 0xFF over the packet without its FF FF header."""
    return (~sum(body)) & 0xFF


def instruction_packet(servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    body = bytes([servo_id, len(params) + 2, instruction]) + bytes(params)
    return b"\xff\xff" + body + bytes([checksum(body)])


def status_packet(servo_id: int, error: int, params: bytes = b"") -> bytes:
    return instruction_packet(servo_id, error, params)


@dataclass
class Packet:
    servo_id: int
    instruction: int
    params: bytes
    checksum_ok: bool
    end_ns: int  # when its last byte was complete on the wire


class PacketReader:
    """Byte-stream parser for instruction packets; resynchronises on FF FF like a servo does.
    Bytes come in chunks sent back to back from a start time, byte_ns each."""

    def __init__(self, byte_ns: int):
        self.byte_ns = byte_ns
        self.buf = bytearray()
        self.chunks: list[tuple[int, int]] = []  # (index in buf of a chunk's first byte, its start)

    def _end_ns(self, index: int) -> int:
        """When byte `index` of the buffer was complete on the wire."""
        base, start = self.chunks[0]
        for b, t in self.chunks:
            if b > index:
                break
            base, start = b, t
        return start + (index - base + 1) * self.byte_ns

    def _drop(self, n: int) -> None:
        del self.buf[:n]
        kept = [(b - n, t) for b, t in self.chunks if b - n > 0]
        first = [(b - n, t) for b, t in self.chunks if b - n <= 0][-1:]
        # the chunk that the new first byte belongs to starts before it: move its base, keep timing
        self.chunks = [(0, t + (n - b) * self.byte_ns) for b, t in first] + kept if first else kept

    def feed_timed(self, data: bytes, starts: list[int]) -> list[Packet]:
        """Bytes each with its own start (a UART that leaves gaps between them)."""
        n = len(data)
        if not self.buf and n >= 6 and data[0] == 0xFF and data[1] == 0xFF and data[2] != 0xFF and data[3] + 4 == n:
            body = data[2:-1]
            return [Packet(servo_id=body[0], instruction=body[2], params=body[3:],
                           checksum_ok=checksum(body) == data[-1], end_ns=starts[-1] + self.byte_ns)]
        if not self.buf:
            self.chunks = []
        base = len(self.buf)
        self.chunks += [(base + k, t) for k, t in enumerate(starts)]
        self.buf += data
        return self._packets()

    def feed(self, data: bytes, start_ns: int) -> list[Packet]:
        if not self.buf:
            n = len(data)
            if n >= 6 and data[0] == 0xFF and data[1] == 0xFF and data[2] != 0xFF and data[3] + 4 == n:
                body = data[2:-1]  # the usual case: exactly one whole packet
                return [Packet(servo_id=body[0], instruction=body[2], params=body[3:],
                               checksum_ok=checksum(body) == data[-1], end_ns=start_ns + n * self.byte_ns)]
            self.chunks = []
        self.chunks.append((len(self.buf), start_ns))
        self.buf += data
        return self._packets()

    def _packets(self) -> list[Packet]:
        out = []
        buf = self.buf
        while buf:
            i = buf.find(b"\xff\xff")
            if i < 0:
                self._drop(len(buf) - (1 if buf[-1] == 0xFF else 0))
                break
            j = i + 2
            while j < len(buf) and buf[j] == 0xFF:  # a third FF is still header; ID 0xFF is invalid
                j += 1
            if j + 2 > len(buf):
                self._drop(j - 2)
                break
            length = buf[j + 1]
            if length < 2:
                self._drop(j)
                continue
            end = j + 2 + length  # one past the checksum
            if end > len(buf):
                self._drop(j - 2)
                break
            body = bytes(buf[j:end - 1])
            out.append(Packet(servo_id=body[0], instruction=body[2], params=body[3:],
                              checksum_ok=checksum(body) == buf[end - 1], end_ns=self._end_ns(end - 1)))
            self._drop(end)
        return out


class Servo:
    """One AX-12: its control table, its motion, and its answers."""

    def __init__(self, servo_id: int, position: int, *, silent: bool = False, skew_ns: int = 0):
        ax = schemas.robot()["ax12"]
        self.units_per_rad = float(ax["units_per_rad"])
        self.rpm_per_unit = float(ax["rpm_per_speed_unit"])
        self.no_load_rpm = float(schemas.robot()["sim"]["ax12"]["no_load_rpm"])
        self.table = bytearray(TABLE_SIZE)
        for addr, value in _DEFAULTS.items():
            self.table[addr] = value
        self.table[A_ID] = servo_id
        self.pos = float(position)
        self._set_word(A_GOAL, int(position))
        self._set_word(A_PRESENT_POS, int(position))
        self.silent = silent
        self.skew_ns = skew_ns
        self.pending: tuple[int, bytes] | None = None
        self.t_ns = 0
        self.active = False

    # -- registers ----------------------------------------------------------------------------
    def word(self, addr: int) -> int:
        return self.table[addr] | (self.table[addr + 1] << 8)

    def _set_word(self, addr: int, value: int) -> None:
        self.table[addr] = value & 0xFF
        self.table[addr + 1] = (value >> 8) & 0xFF

    @property
    def servo_id(self) -> int:
        return self.table[A_ID]

    @property
    def position(self) -> float:
        """Present position in AX-12 units (continuous; the register holds it rounded)."""
        return self.pos

    # -- motion -------------------------------------------------------------------------------
    def speed_units_per_s(self) -> float:
        v = self.word(A_SPEED) & 0x3FF
        rpm = self.no_load_rpm if v == 0 else min(v * self.rpm_per_unit, self.no_load_rpm)
        return rpm / 60.0 * 2.0 * 3.141592653589793 * self.units_per_rad

    def advance(self, t_ns: int) -> None:
        """Move towards the goal until t_ns."""
        if t_ns <= self.t_ns:
            return
        dt = (t_ns - self.t_ns) * 1e-9
        self.t_ns = t_ns
        if not self.active:
            return
        goal = float(self.word(A_GOAL))
        step = self.speed_units_per_s() * dt
        if abs(goal - self.pos) <= step:
            self.pos = goal
            self.active = False
        else:
            self.pos += step if goal > self.pos else -step
        self._present()

    def _present(self) -> None:
        self._set_word(A_PRESENT_POS, int(round(self.pos)))
        self._set_word(A_PRESENT_SPEED, (self.word(A_SPEED) & 0x3FF) if self.active else 0)
        self.table[A_MOVING] = 1 if self.active else 0

    def _start(self) -> None:
        """Goal, speed or torque changed: move if there is somewhere to go."""
        self.active = bool(self.table[A_TORQUE_ENABLE]) and self.pos != float(self.word(A_GOAL))
        self._present()

    # -- instructions -------------------------------------------------------------------------
    def _check_write(self, addr: int, data: bytes) -> int:
        """Error bits of writing data at addr (0: fine)."""
        if not data or addr + len(data) > TABLE_SIZE:
            return ERR_RANGE
        a = addr
        while a < addr + len(data):
            if a in _WRITABLE_WORD and a + 1 < addr + len(data):
                value = data[a - addr] | (data[a - addr + 1] << 8)
                if value > _WRITABLE_WORD[a]:
                    return ERR_RANGE
                a += 2
                continue
            hi = a - 1 in _WRITABLE_WORD
            if not (a in _WRITABLE_BYTE or a in _WRITABLE_WORD or hi):
                return ERR_RANGE
            if a in _WRITABLE_BYTE and data[a - addr] > _WRITABLE_BYTE[a]:
                return ERR_RANGE
            if hi and data[a - addr] > (_WRITABLE_WORD[a - 1] >> 8):
                return ERR_RANGE
            if a < _EEPROM_END and self.table[A_LOCK]:
                return ERR_RANGE
            a += 1
        return 0

    def _write(self, addr: int, data: bytes) -> int:
        err = self._check_write(addr, data)
        if err:
            return err
        new = bytearray(self.table)
        new[addr:addr + len(data)] = data
        touches_goal = addr <= A_GOAL + 1 and addr + len(data) > A_GOAL
        if touches_goal:
            goal = new[A_GOAL] | (new[A_GOAL + 1] << 8)
            cw, ccw = new[A_CW_LIMIT] | (new[A_CW_LIMIT + 1] << 8), new[A_CCW_LIMIT] | (new[A_CCW_LIMIT + 1] << 8)
            if (cw or ccw) and not (cw <= goal <= ccw):
                return ERR_ANGLE
            new[A_TORQUE_ENABLE] = 1  # writing a goal position turns the torque on
        self.table[:] = new
        self._start()
        return 0

    def _reset(self) -> None:
        pos = self.pos
        self.table[:] = bytes(TABLE_SIZE)
        for a, value in _DEFAULTS.items():
            self.table[a] = value
        self.pos = pos
        self._set_word(A_GOAL, int(round(pos)))
        self._set_word(A_PRESENT_POS, int(round(pos)))
        self.pending = None
        self._start()

    def execute(self, pkt: Packet, broadcast: bool) -> bytes | None:
        """Carry out one instruction packet addressed to this servo; the status packet to send
        (None: no answer)."""
        self.advance(pkt.end_ns)
        level = self.table[A_STATUS_RETURN]
        ins, p = pkt.instruction, pkt.params
        own_id = self.servo_id
        if not pkt.checksum_ok:
            err, data = ERR_CHECKSUM, b""
        elif ins == PING:
            err, data = (ERR_RANGE if p else 0), b""
        elif ins == READ:
            if len(p) != 2:
                err, data = ERR_INSTRUCTION, b""
            elif p[0] + p[1] > TABLE_SIZE or p[1] == 0:
                err, data = ERR_RANGE, b""
            else:
                err, data = 0, bytes(self.table[p[0]:p[0] + p[1]])
        elif ins == WRITE:
            err = ERR_INSTRUCTION if len(p) < 2 else self._write(p[0], p[1:])
            data = b""
        elif ins == REG_WRITE:
            if len(p) < 2:
                err = ERR_INSTRUCTION
            else:
                err = self._check_write(p[0], p[1:])
                if not err:
                    self.pending = (p[0], bytes(p[1:]))
                    self.table[A_REGISTERED] = 1
            data = b""
        elif ins == ACTION:
            if self.pending is None:
                err = ERR_INSTRUCTION
            else:
                err = self._write(*self.pending)
                self.pending = None
                self.table[A_REGISTERED] = 0
            data = b""
        elif ins == RESET:
            self._reset()
            err, data = 0, b""
        else:
            err, data = ERR_INSTRUCTION, b""
        if broadcast or self.silent:
            return None
        answers = ins == PING or level == 2 or (level == 1 and ins == READ)
        if not answers:
            return None
        return status_packet(own_id, err, data)

    def sync_write(self, pkt: Packet) -> None:
        """Take this servo's slice of a SYNC_WRITE (never answered)."""
        p = pkt.params
        if not pkt.checksum_ok or len(p) < 2:
            return
        addr, n = p[0], p[1]
        block = n + 1
        if n == 0 or (len(p) - 2) % block:
            return
        for k in range(2, len(p), block):
            if p[k] == self.servo_id:
                self.advance(pkt.end_ns)
                self._write(addr, p[k + 1:k + 1 + n])


class ServoBus:
    """The AX-12 bus: every servo hears every byte the master sends; answers come back as
    (start_ns, bytes) after each servo's return delay."""

    def __init__(self, servos: list[Servo], baud: int):
        self.servos = servos
        self.bit_ns = 1_000_000_000 // baud
        self.byte_ns = 10 * self.bit_ns  # 8N1: start bit, 8 data bits, stop bit
        self.reader = PacketReader(self.byte_ns)
        self.busy_until_ns = 0
        self.packets = 0
        self.bad_packets = 0
        self.broadcast_id = int(schemas.robot()["ax12"]["broadcast_id"])
        self._index()

    def _index(self) -> None:
        self.by_id: dict[int, list[Servo]] = {}
        for s in self.servos:
            self.by_id.setdefault(s.servo_id, []).append(s)

    def advance(self, t_ns: int) -> None:
        for s in self.servos:
            if s.active:
                s.advance(t_ns)
            else:
                s.t_ns = max(s.t_ns, t_ns)

    def transmit(self, data: bytes, t_ns: int) -> tuple[int, list[tuple[int, bytes]]]:
        """Master bytes handed to the UART at t_ns (back to back from when the line is free);
        returns when the last one has left and the answers, each as (start_ns, bytes)."""
        start = max(t_ns, self.busy_until_ns)
        if not data:
            return start, []
        end = start + len(data) * self.byte_ns
        self.busy_until_ns = end
        return end, self._answer(self.reader.feed(bytes(data), start))

    def transmit_timed(self, data: bytes, starts: list[int]) -> list[tuple[int, bytes]]:
        """Master bytes each starting at its own time (a UART that leaves gaps between bytes, as
        simavr's does); returns the answers, each as (start_ns, bytes)."""
        busy, at = self.busy_until_ns, []
        for t in starts:
            busy = max(t, busy)
            at.append(busy)
            busy += self.byte_ns
        self.busy_until_ns = busy
        return self._answer(self.reader.feed_timed(bytes(data), at))

    def _answer(self, packets: list[Packet]) -> list[tuple[int, bytes]]:
        replies: list[tuple[int, bytes]] = []
        for pkt in packets:
            self.packets += 1
            if not pkt.checksum_ok:
                self.bad_packets += 1
            replies += self._dispatch(pkt)
        return replies

    def _dispatch(self, pkt: Packet) -> list[tuple[int, bytes]]:
        broadcast = pkt.servo_id == self.broadcast_id
        if pkt.instruction == SYNC_WRITE and broadcast:
            for s in self.servos:
                s.sync_write(pkt)
            return []
        answers = []
        for s in (self.servos if broadcast else self.by_id.get(pkt.servo_id, ())):
            reply = s.execute(pkt, broadcast)
            if reply is not None:
                delay = 2000 * s.table[A_RETURN_DELAY]
                answers.append((pkt.end_ns + delay + s.skew_ns, reply))
        if pkt.instruction in (WRITE, ACTION, RESET):
            self._index()  # an ID may have changed
        if len(answers) > 1:
            answers = [self._collide(answers)]
        if answers:
            start, data = answers[0]
            self.busy_until_ns = max(self.busy_until_ns, start + len(data) * self.byte_ns)
        return answers

    def _collide(self, answers: list[tuple[int, bytes]]) -> tuple[int, bytes]:
        """Several servos driving the line at once: AND of their bit streams, read back as a UART
        reads (a start bit, 8 data bits LSB first, the stop bit ignored)."""
        t0 = min(t for t, _ in answers)
        span = max((t - t0) // self.bit_ns + 10 * len(d) for t, d in answers)
        line = [1] * (span + 10)
        for t, data in answers:
            off = (t - t0) // self.bit_ns
            for k, byte in enumerate(data):
                bits = [0] + [(byte >> b) & 1 for b in range(8)] + [1]
                for b, level in enumerate(bits):
                    line[off + 10 * k + b] &= level
        out = bytearray()
        i = 0
        while i < span:
            if line[i] == 0:
                out.append(sum(line[i + 1 + b] << b for b in range(8)))
                i += 10
            else:
                i += 1
        return t0, bytes(out)
