"""A whole run in one process on the simulator's clock: the simulator (both firmwares in the
loop), the edge logic over the in-process SPI bus, and the brain's core, wired as zenoh would wire
them (every message goes through the key table), as fast as the CPU allows.

Nothing here decides: the edge and the brain are the live parts' own code; this only carries
their messages between them, in order, on simulated time."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from hexwire import schemas
from hexwire.brain import core, mapfile
from hexwire.brain.tilemap import TileMap
from hexwire.edge.buses import SimBus
from hexwire.edge.clock import SimClock
from hexwire.edge.config import UNITS, EdgeConfig
from hexwire.edge.core import Liveliness, Message, Publish
from hexwire.edge.runner import EdgeRunner
from hexwire.sim.options import sim_options
from hexwire.sim.scenario.link import Link
from hexwire.sim.simulator import Simulator

BRAIN_INPUTS = ("sensor_ranges", "motor_status", "mode")
EDGE_TAKES = ("cmd_walk", "cmd_servo_speed", "cmd_obstacle_gait")   # the brain's outputs the edge takes
BOOT_S = 2.0          # the motor unit stands up before the start button is pressed
# Sensor polls per second: the live edge's default schedule (robot.json edge.poll_schedules), so a
# scenario sees what the live brain sees.
SENSOR_HZ = EdgeConfig.defaults().sensor_hz
PROGRESS_EVERY_S = 0.5
# A move to another tile counts once the body centre is this far inside it: the gait sways the body
# by a few centimetres, and on a tile boundary that would count a move back and forth.
TILE_MARGIN_M = 0.1


def _inside_by(maze, cell, x: float, y: float, margin: float) -> bool:
    cx, cy = maze.cell_centre(*cell)
    half = maze.tile / 2 - margin
    return abs(x - cx) <= half and abs(y - cy) <= half


@dataclass
class Result:
    summary: dict                          # the simulator's summary (DESIGN.md fields)
    decisions: list = field(default_factory=list)
    tiles_walked: int = 0                  # moves of the body centre from one maze tile to another (truth)
    cells_visited: set = field(default_factory=set)   # the maze tiles the body centre has been in (truth)
    collisions_at_start: int = 0           # collisions before the start button (standing up where it was put)
    wall_s: float = 0.0                    # real time the run took (for the real-time factor)
    tile_map: TileMap | None = None        # the brain's map at the end (what --save-map writes)

    @property
    def ok(self) -> bool:
        return bool(self.summary["exited"]) and self.summary["collisions"] == 0

    @property
    def real_time_factor(self) -> float:
        return self.summary["sim_time_s"] / self.wall_s if self.wall_s > 0 else float("inf")


class GaitTime:
    """Simulated time with the obstacle gait in force, from the edge's mode messages."""

    def __init__(self):
        self.on_since: int | None = None
        self.done_ns = 0

    def mode(self, now_ns: int, msg: dict) -> None:
        on = bool(msg.get("obstacle_gait", False))
        if on and self.on_since is None:
            self.on_since = now_ns
        elif not on and self.on_since is not None:
            self.done_ns += now_ns - self.on_since
            self.on_since = None

    def total_s(self, now_ns: int) -> float:
        return (self.done_ns + (now_ns - self.on_since if self.on_since is not None else 0)) / 1e9


def _brain_step(brain, name: str, payload: dict, to_edge: list, result: Result, on_message):
    """one input through the brain's core; its commands for the edge appended to to_edge"""
    brain, outs = core.step(brain, [(name, payload)])
    for out_name, msg in outs:
        if on_message is not None:
            on_message(out_name, msg)
        if out_name in EDGE_TAKES:
            to_edge.append(Message(out_name, msg))
        elif out_name == "brain_decision":
            result.decisions.append(msg)
    return brain


def run(maze, seed: int = 0, params: dict | None = None, timeout_s: float = 900.0, robot: str = "hex1",
        sensor_hz: float = SENSOR_HZ, on_message=None, firmware: str = "host", spi_hz: int | None = None,
        progress=None, slip: float = 0.0, start_pose: tuple[float, float, float] | None = None,
        tile_map: TileMap | None = None, save_map=None, link: Link | None = None) -> Result:
    """Run until the robot has left the maze, the brain has given up, or timeout_s of simulated
    time. sensor_hz: the edge's sensor poll rate (default: the live edge's schedule; 0: as fast as
    the bus allows). `on_message(name, msg)`, if given, sees every message published on the way.
    firmware: "host" (the host build) or "avr" (the ELFs under simavr); the summary's "firmware".
    spi_hz: the edge's SPI clock (default: the edge's, within the units' cap). progress(simulated s,
    None), if given, about every PROGRESS_EVERY_S of simulated time. slip and start_pose: as the
    Simulator takes them (`--slip`, `--start-pose`). Result.tiles_walked counts the body centre's
    moves from one tile of the maze to another, from the true pose (nothing the brain sees), each
    once the body is TILE_MARGIN_M inside the new tile (no flicker on a boundary);
    Result.collisions_at_start those the robot made standing up, before the brain was started.
    tile_map: a map saved by an earlier run from the same start (brain/mapfile.py `load`), which the
    brain starts from; save_map: a path the brain's map is written to at the end (atomically), as
    Result.tile_map holds it. link: the brain on the far side of a WiFi link (link.py): its inputs
    and its commands each delayed by the link's latency and jitter, in order."""

    # only what differs from the simulator's defaults
    sim_kw = sim_options(firmware, slip=slip, start_pose=start_pose)
    started = time.perf_counter()
    sim = Simulator(maze, seed=seed, robot=robot, **sim_kw)
    clock = SimClock(sim)
    cfg = EdgeConfig.defaults(robot=robot, sensor_hz=sensor_hz, **({"spi_hz": spi_hz} if spi_hz else {}))
    edge = EdgeRunner({u: SimBus(sim, u, cfg.spi_hz) for u in UNITS}, clock, cfg)
    brain = core.initial_state(params, tile_map=tile_map)
    result = Result(summary={})

    pending: list = [Liveliness(schemas.key("alive", robot, role="brain", id="scenario"), True)]
    boot_ns, timeout_ns = int(BOOT_S * 1e9), int(timeout_s * 1e9)
    pressed = False
    # sim/truth for on_message (recordings, viewers) at the rate `hexwire sim` publishes it
    truth_period_ns, truth_seq, truth_due = int(1e9 / float(schemas.robot()["sim"]["truth_hz"])), 0, 0
    progress_due = 0
    gait = GaitTime()
    tile = sim.maze.cell_at(sim.body.x, sim.body.y)
    if tile is not None:
        result.cells_visited.add(tile)
    while True:
        now = clock.now_ns()
        if progress is not None and now >= progress_due:
            progress(now / 1e9, None)
            progress_due = now + int(PROGRESS_EVERY_S * 1e9)
        if on_message is not None and now >= truth_due:
            on_message("sim_truth", sim.truth(truth_seq))
            truth_seq += 1
            truth_due = now + truth_period_ns
        if not pressed and now >= boot_ns:
            pending.append(Message("mode_set", {"stamp_ns": now, "seq": 0, "auto": True, "source": "button"}))
            pressed = True
            result.collisions_at_start = sim.scorer.collisions
        outs, pending = edge.step(pending), []
        for item in outs:
            if not isinstance(item, Publish):
                continue
            match = schemas.match_key(item.key)
            name = schemas.schema_name_of(match[0]) if match else None
            if on_message is not None and name is not None:
                on_message(name, item.payload)
            if name == "mode":
                gait.mode(now, item.payload)
            if name not in BRAIN_INPUTS:
                continue
            if link is not None:
                link.send("to_brain", now, (name, item.payload))
            else:
                brain = _brain_step(brain, name, item.payload, pending, result, on_message)
        if link is not None:
            commands: list = []
            for name, payload in link.due("to_brain", now):
                brain = _brain_step(brain, name, payload, commands, result, on_message)
            for m in commands:
                link.send("to_edge", now, m)
            pending += link.due("to_edge", now)
        here = sim.maze.cell_at(sim.body.x, sim.body.y)
        if here is not None and here != tile and _inside_by(sim.maze, here, sim.body.x, sim.body.y, TILE_MARGIN_M):
            if tile is not None:
                result.tiles_walked += 1
            tile = here
            result.cells_visited.add(here)
        if sim.exited or brain.phase == "done" or now >= timeout_ns:
            break
        if not pending:
            wake = edge.next_wake_ns()
            arrives = link.next_ns() if link is not None else None
            clock.wait_until(max(wake if arrives is None else min(wake, arrives), now + 1))
    result.summary = sim.summary()
    result.summary["obstacle_gait_s"] = round(gait.total_s(clock.now_ns()), 3)
    result.tile_map = brain.tile_map
    if save_map is not None:
        mapfile.save(save_map, brain.tile_map, sim.maze.tile, maze=sim.maze.name)
    result.wall_s = time.perf_counter() - started
    return result
