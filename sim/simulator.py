"""The simulator in-process: the robot in a maze with both firmwares in the loop, on a virtual
clock that runs as fast as the CPU allows.

Events on one timeline (integer nanoseconds), in this order when they coincide: the physics step
(servos move, forward kinematics, body motion, scoring), LIDAR line edges, IR output changes, AX-12
bus answers, sensor polls, motor polls. The motor unit is polled on a fixed period and also exactly
when its bus traffic needs it (its transmission done, an answer complete), so servo round trips
take the time they take on the wire, not a poll period.

    sim = Simulator("corridor.maze", seed=0)
    sim.advance(2.0)                                  # firmware boots and stands up
    miso = sim.spi_transfer("motor", 25_000, bytes.fromhex("00"))
    sim.truth(), sim.summary(), sim.time_s
"""

from __future__ import annotations

import heapq
import math
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from hexwire import schemas
from hexwire.maze import Maze, load

from . import kinematics
from .avr import HIL_UART, AvrUnit
from .ax12 import Servo, ServoBus
from .bars import BarFeet
from .beam import beam
from .body import Body
from .firmware import MotorUnit, SensorUnit
from .geometry import Walls
from .leg_clearance import LegClearance
from .options import FIRMWARES, OptionError, check_slip, check_start_pose
from .scoring import Scorer
from .sensors import Adc, IrSensor, Lidar
from .standup import power_on_servos

UNITS = ("motor", "sensor")
MAX_TRANSFER = 4096
DEFAULT_ROBOT = schemas.load("keys.json")["default_robot"]


_SENSOR_THREAD: ThreadPoolExecutor | None = None


def _sensor_thread() -> ThreadPoolExecutor:
    """one worker for every simulator of the process: the sensor image's runs (firmware avr)"""
    global _SENSOR_THREAD
    if _SENSOR_THREAD is None:
        _SENSOR_THREAD = ThreadPoolExecutor(max_workers=1, thread_name_prefix="hexwire-sim-sensor")
    return _SENSOR_THREAD


class SimError(ValueError):
    """A bad request to the simulator (unknown unit, bad clock rate, bad length, bad fault)."""


class Simulator:
    def __init__(self, maze: Maze | str | Path, seed: int = 0, robot: str = DEFAULT_ROBOT, *, slip: float = 0.0,
                 faults: dict | None = None, lib_dir: Path | None = None, firmware: str = "host",
                 spi_gap_ns: int = 0, elf_dir: Path | None = None,
                 start_pose: tuple[float, float, float] | None = None):
        if firmware not in FIRMWARES:
            raise SimError(f"firmware {firmware!r}: must be host (the host builds) or avr (the ELFs under simavr)")
        if not isinstance(spi_gap_ns, int) or isinstance(spi_gap_ns, bool) or not 0 <= spi_gap_ns <= 1_000_000_000:
            raise SimError(f"SPI inter-byte gap {spi_gap_ns!r} ns: must be an integer in 0..1000000000")
        self.firmware, self.spi_gap_ns = firmware, spi_gap_ns
        self.maze = maze if isinstance(maze, Maze) else load(maze)
        if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
            raise SimError(f"seed {seed!r}: must be a non-negative integer")
        try:
            slip = check_slip(slip)
            pose = None if start_pose is None else check_start_pose(self.maze, start_pose)
        except OptionError as exc:
            raise SimError(str(exc)) from None
        schemas.key("sim_truth", robot)  # validates the robot id
        self.seed, self.robot_id, self.slip = seed, robot, float(slip)
        cfg = schemas.robot()
        simcfg = cfg["sim"]
        rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(3)]
        rng_body, rng_ir, rng_lidar = rngs

        self.walls = Walls(self.maze.segments)
        self.legs = kinematics.legs()
        self._build_servos(cfg, simcfg, faults or {})

        if pose is None:  # the start cell's centre, facing as the maze's start marker says
            pose = (*self.maze.cell_centre(*self.maze.start), self.maze.start_heading)
        self.start_pose = pose
        x0, y0, heading0 = pose
        self.body = Body(x0, y0, heading0, contact_tol=float(simcfg["contact_tolerance"]),
                         slip=self.slip, rng=rng_body)
        self.bar_feet = BarFeet(self.maze.bar_at, contact_tol=float(simcfg["contact_tolerance"])) if self.maze.bars else None  # the maze's low bars under the feet
        self.body.step(self._feet(), self.bar_feet)
        self.scorer = Scorer(self.maze, self.walls, x0, y0)
        self.leg_clearance = LegClearance(self.legs)

        self.adc = Adc()
        self.ir = [IrSensor(name, p, rng_ir) for name, p in sorted(cfg["sensors"]["ir"].items(),
                                                                   key=lambda kv: kv[1]["port"])]
        self.lidar = Lidar(cfg["sensors"]["lidar"], rng_lidar)
        self.spi_max_hz = {u: int(cfg["spi"]["max_hz"][u]) for u in UNITS}

        self.physics_ns = int(simcfg["physics_dt_ms"]) * 1_000_000
        self.motor_poll_ns = int(simcfg["motor_poll_us"]) * 1000
        self.sensor_poll_ns = int(simcfg["sensor_poll_us"]) * 1000

        self.t_ns = 0
        self._uart: list[tuple[int, int, bytes]] = []  # heap of (arrival, seq, servo answer)
        self._uart_seq = 0
        if firmware == "avr":
            self.motor = AvrUnit("motor", elf_dir, int(cfg["ax12"]["baud"]))
            self.sensor = AvrUnit("sensor", elf_dir, adc_scale=(self.adc.vref, self.adc.max))
            self._run_until = self._run_until_avr
        else:
            self.motor = MotorUnit(lib_dir)
            self.sensor = SensorUnit(lib_dir)
        for s in self.ir:
            self.sensor.adc_set(s.port, s.measure(self._ir_distance(s), self.adc))
        self.motor.init(0)
        self.sensor.init(0)
        self._next_phys = self.physics_ns
        self._next_ir = min(s.next_ns for s in self.ir)
        self._next_motor = 0
        self._next_sensor = 0

    # -- set-up ---------------------------------------------------------------------------------
    def _build_servos(self, cfg: dict, simcfg: dict, faults: dict) -> None:
        unknown = sorted(set(faults) - {"silent", "duplicate"})
        if unknown:
            raise SimError(f"faults: unknown fault {unknown[0]!r} (known: silent, duplicate)")
        ids = [sid for leg in self.legs for sid in leg.servo_ids]
        silent = set(faults.get("silent", []))
        for sid in sorted(silent):
            if sid not in ids:
                raise SimError(f"faults: silent servo {sid!r} is not one of the robot's IDs {min(ids)}..{max(ids)}")
        duplicate = dict(faults.get("duplicate", {}))
        for joint, as_id in duplicate.items():
            if joint not in ids or as_id not in ids or joint == as_id:
                raise SimError(f"faults: duplicate {joint!r} -> {as_id!r}: both must be different robot servo IDs")
        skew = int(simcfg["ax12"]["duplicate_skew_us"]) * 1000
        self.servos: list[list[Servo]] = []
        flat = []
        for leg, power_on in zip(self.legs, power_on_servos()):   # the legs folded as a person set it down
            row = []
            for sid, pos in zip(leg.servo_ids, power_on):
                s = Servo(duplicate.get(sid, sid), pos, silent=sid in silent, skew_ns=skew if sid in duplicate else 0)
                row.append(s)
                flat.append(s)
            self.servos.append(row)
        self.bus = ServoBus(flat, int(cfg["ax12"]["baud"]))

    # -- the world ------------------------------------------------------------------------------
    def _feet(self) -> list[tuple[float, float, float]]:
        return [leg.foot(row[0].pos, row[1].pos, row[2].pos) for leg, row in zip(self.legs, self.servos)]

    def _ray(self, x: float, y: float, yaw: float) -> float:
        b = self.body
        wx, wy = b.to_world(x, y)
        return self.walls.ray(wx, wy, b.heading + yaw)

    def _ir_distance(self, s: IrSensor) -> float:
        if s.pitch:  # the down IR: ahead and down, from the body's height (its tilt is not modelled)
            b = self.body
            wx, wy = b.to_world(s.x, s.y)
            return beam(wx, wy, b.height + s.z, b.heading + s.yaw, s.pitch, self.walls, self.maze.bars)
        return self._ray(s.x, s.y, s.yaw)

    def _physics(self, t: int) -> None:
        self.bus.advance(t)
        b, sc = self.body, self.scorer
        before = b.pose()
        b.step(self._feet(), self.bar_feet)
        attempted = final = sc.clearance_of(b.x, b.y, b.heading, b.feet_world)
        if attempted[0] <= 0.0 < sc.body_clearance:
            # walls are solid: a motion that would push the body into one does not happen, the feet
            # slip (a foot that touches a wall scores a collision but does not hold the body)
            b.hold(before)
            final = None
        sc.update(b.x, b.y, b.heading, b.feet_world, self.physics_ns * 1e-9, attempted, final)
        self.leg_clearance.add([(row[0].pos, row[1].pos, row[2].pos) for row in self.servos])
        self._next_phys = t + self.physics_ns

    def _lidar_edge(self, t: int) -> None:
        lid = self.lidar
        dist = self._ray(lid.x, lid.y, lid.yaw) if lid.level == 0 else None
        level = lid.edge(t, dist)
        self.sensor.set_time_ns(t)
        self.sensor.lidar_pin(level)

    def _ir_update(self, t: int) -> None:
        for s in self.ir:
            if s.next_ns == t:
                self.sensor.adc_set(s.port, s.measure(self._ir_distance(s), self.adc))
                s.next_ns = t + s.curve.period_ns
        self._next_ir = min(s.next_ns for s in self.ir)

    # -- the firmware -----------------------------------------------------------------------------
    def _motor_service(self, t: int) -> None:
        m = self.motor
        m.set_time_ns(t)
        m.poll()
        self._next_motor = t + self.motor_poll_ns
        data = m.take_tx()
        if not data:
            return
        tx_end, replies = self.bus.transmit(data, t)
        if tx_end < self._next_motor:
            self._next_motor = tx_end
        for start, reply in replies:
            # the whole answer is handed over when its last byte is in; the host UART drops it if
            # the firmware is still transmitting then, as the real direction buffer would
            heapq.heappush(self._uart, (start + len(reply) * self.bus.byte_ns, self._uart_seq, reply))
            self._uart_seq += 1

    def _uart_event(self, t: int) -> None:
        m = self.motor
        while self._uart and self._uart[0][0] == t:
            reply = heapq.heappop(self._uart)[2]
            m.set_time_ns(t)
            m.put_rx(reply)
        self._motor_service(t)

    def _sensor_poll(self, t: int) -> None:
        self.sensor.set_time_ns(t)
        self.sensor.poll()
        self._next_sensor = t + self.sensor_poll_ns

    def _world_at(self, t: int) -> None:
        """The world's events due at t, in their order: the physics step, a LIDAR edge, IR outputs."""
        if t == self._next_phys:
            self._physics(t)
        if t == self.lidar.next_ns:
            self._lidar_edge(t)
        if t == self._next_ir:
            self._ir_update(t)

    def _run_until(self, t_end: int) -> None:
        inf = math.inf
        lidar = self.lidar
        while True:
            t_uart = self._uart[0][0] if self._uart else inf
            t = min(self._next_phys, lidar.next_ns, self._next_ir, t_uart, self._next_sensor, self._next_motor)
            if t > t_end:
                break
            self.t_ns = t
            self._world_at(t)
            if t == t_uart:
                self._uart_event(t)
            if t == self._next_sensor:
                self._sensor_poll(t)
            if t == self._next_motor:
                self._motor_service(t)
        self.t_ns = t_end

    # -- the firmware under simavr -----------------------------------------------------------------
    def _motor_to(self, t: int) -> None:
        """The motor image up to t. The bytes it has put on the AX-12 bus reach the servos when a
        packet is out (the harness stops then) and at t, each byte at its own start; the servos'
        answers are scheduled on its receive line."""
        m, bus = self.motor, self.bus
        while True:
            stopped = m.run(t)
            sent = m.uart_take()
            if sent:
                for at, reply in bus.transmit_timed(bytes(b for b, _ in sent), [t0 for _, t0 in sent]):
                    m.uart_put(at, reply)
            if stopped != HIL_UART:
                return

    def _run_until_avr(self, t_end: int) -> None:
        """The two images on two cores: the sensor image runs on its own thread up to the world's
        next event on it (a LIDAR edge, an IR output change) while this thread runs the motor
        image and the physics steps up to the same time (ctypes lets go of the GIL inside simavr).
        Each unit sees its inputs at the same simulated times as when run one after the other, so
        a run is as repeatable."""
        lidar = self.lidar
        while True:
            t_touch = min(lidar.next_ns, self._next_ir)
            t = min(t_touch, t_end)
            sensor = _sensor_thread().submit(self.sensor.run, t)
            try:
                while self._next_phys <= t:
                    tp = self._next_phys
                    self._motor_to(tp)
                    self.t_ns = tp
                    self._physics(tp)
                self._motor_to(t)
            finally:
                failed = sensor.exception()  # waits: the sensor unit is at t (or failed) before going on
            if failed is not None:
                raise failed
            self.t_ns = t
            if t_touch > t_end:
                return
            if t == lidar.next_ns:
                self._lidar_edge(t)
            if t == self._next_ir:
                self._ir_update(t)

    def firmware_stats(self) -> dict | None:
        """Under simavr: each unit's measured budgets (firmware/hil/avr_unit.h); None for host builds."""
        if self.firmware != "avr":
            return None
        return {u: getattr(self, u).stats() for u in UNITS}

    # -- the interface ----------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        return self.t_ns * 1e-9

    def advance(self, seconds: float) -> None:
        """Run the world and both firmwares for `seconds` of simulated time."""
        if not (isinstance(seconds, (int, float)) and math.isfinite(seconds) and seconds >= 0):
            raise SimError(f"advance: {seconds!r} is not a non-negative number of seconds")
        self._run_until(self.t_ns + int(round(seconds * 1e9)))

    def advance_to_ns(self, t_ns: int) -> None:
        if t_ns > self.t_ns:
            self._run_until(t_ns)

    def check_transfer(self, unit: str, hz: int, length: int) -> None:
        """Raise SimError naming what is wrong with a transfer request."""
        if unit not in UNITS:
            raise SimError(f"unknown unit {unit!r} (motor or sensor)")
        if not isinstance(hz, int) or isinstance(hz, bool) or hz <= 0:
            raise SimError(f"clock rate {hz!r} Hz: must be a positive integer")
        if hz > self.spi_max_hz[unit]:
            raise SimError(f"clock rate {hz} Hz is above the {unit} unit's SPI cap of {self.spi_max_hz[unit]} Hz, "
                           "the highest clock at which its SPI interrupt loads the next byte within half an SCK "
                           "period (robot.json spi.max_hz)")
        if not 1 <= length <= MAX_TRANSFER:
            raise SimError(f"transfer length {length}: must be 1..{MAX_TRANSFER} bytes")

    def spi_transfer(self, unit: str, hz: int, mosi: bytes) -> bytes:
        """Clock len(mosi) bytes through a unit's SPI slave at hz, as spidev.xfer2 does with chip
        select held; simulated time advances by 8/hz per byte, the world running meanwhile. MISO
        byte k is what the slave had loaded before byte k began."""
        mosi = bytes(mosi)
        self.check_transfer(unit, hz, len(mosi))
        fw = self.motor if unit == "motor" else self.sensor
        t0 = self.t_ns
        if self.firmware == "avr":
            self._run_until(fw.spi_begin(t0, hz, self.spi_gap_ns, mosi))
            return fw.spi_result(len(mosi))
        out = bytearray(len(mosi))
        for k, b in enumerate(mosi):
            tk = t0 + ((k + 1) * 8 * 1_000_000_000) // hz + k * self.spi_gap_ns
            self._run_until(tk)
            fw.set_time_ns(tk)
            out[k] = fw.spi_byte(b)
        return bytes(out)

    def restart(self, unit: str) -> None:
        """Reset a unit (its init again, as after a reset of the chip); the world stays as it is."""
        if unit not in UNITS:
            raise SimError(f"unknown unit {unit!r} (motor or sensor)")
        (self.motor if unit == "motor" else self.sensor).init(self.t_ns)

    def feet(self) -> list[tuple[float, float, float]]:
        """The six feet where the servos hold them now, in gait order (LF RF LM RM LB RB): robot
        frame x forward, y left, z from the coxa joints (negative: below), metres."""
        return self._feet()

    def feet_down(self) -> bool:
        """Whether all six feet carry the body (within the contact tolerance of the lowest)."""
        z = [f[2] for f in self._feet()]
        return max(z) - min(z) <= self.body.contact_tol

    @property
    def exited(self) -> bool:
        return self.scorer.exited

    def truth(self, seq: int | None = None) -> dict:
        """The true pose (schemas/zenoh/sim_truth.schema.json); with seq, also stamp_ns and seq."""
        b = self.body
        out = {"x": b.x, "y": b.y, "heading": b.heading, "collisions": self.scorer.collisions,
               "obstacle_contacts": self.obstacle_contacts, "exited": self.scorer.exited}
        if seq is not None:
            out = {"stamp_ns": self.t_ns, "seq": seq, **out}
        return out

    @property
    def obstacle_contacts(self) -> int:
        """Feet that ran into the side of a bar (sim/bars.py), each meeting once."""
        return self.bar_feet.contacts if self.bar_feet is not None else 0

    def summary(self) -> dict:
        sc = self.scorer
        return {
            "maze": self.maze.name,
            "seed": self.seed,
            "exited": sc.exited,
            "sim_time_s": self.time_s,
            "collisions": sc.collisions,
            "obstacle_contacts": self.obstacle_contacts,
            "min_wall_clearance_m": sc.min_clearance if math.isfinite(sc.min_clearance) else None,
            "min_leg_clearance_m": self.leg_clearance.least if math.isfinite(self.leg_clearance.least) else None,
            "min_leg_clearance_pair": self.leg_clearance.least_pair,
            "path_length_m": sc.path_length,
            "rms_center_offset_m": sc.rms_centre_offset,
            "optimal_path_m": self.maze.optimal_path_m(),
            "firmware": self.firmware,
            "slip": self.slip,
            "start_pose": list(self.start_pose),
            **({"avr": self.firmware_stats()} if self.firmware == "avr" else {}),
        }
