"""The simulator options the command lines share (`hexwire sim`, `hexwire scenario`, `hexwire run`):
which firmware runs in the loop, the modelled SPI master's inter-byte gap, the slip of the body's
motion and the start pose, and the keyword arguments of `Simulator(...)` they turn into.

Only what differs from the simulator's defaults is passed, so a host run constructs the Simulator
exactly as before the AVR backend existed."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from hexwire import schemas
from hexwire.maze import Maze

from . import standup
from .avr import elf_dir as avr_elf_dir
from .geometry import point_segment_distance, segments_touch

FIRMWARES = ("host", "avr")   # host: the firmware's host build (build/host/*.so); avr: the ELFs under simavr
DEFAULT_FIRMWARE = "host"
ELF_UNITS = ("sensor", "motor")
FOOT_MARGIN_M = 0.005   # a foot standing up this much beyond its radius from a wall: the body shifts a little
MAX_SLIP = 0.5   # --slip F scales each motion by 1 +- F: below 0.5, a step never goes backwards in practice


class OptionError(ValueError):
    """A simulator option that cannot work, with the reason."""


def missing_elfs(elf_dir: Path | None = None) -> list[Path]:
    """The AVR images `--firmware avr` needs that are not there."""
    d = elf_dir or avr_elf_dir()
    return [d / f"{u}.elf" for u in ELF_UNITS if not (d / f"{u}.elf").is_file()]


def spi_gap_us_to_ns(us: float) -> int:
    """--spi-gap-us in whole nanoseconds; refuses a negative, infinite or NaN gap."""
    if not (isinstance(us, (int, float)) and math.isfinite(us) and us >= 0):
        raise OptionError(f"--spi-gap-us {us}: the SPI master's inter-byte gap must be a non-negative number of "
                          "microseconds")
    return round(us * 1000)


def check_slip(slip) -> float:
    """--slip F: the seeded slip fraction, a number in [0, MAX_SLIP); refuses NaN, infinity, a negative
    slip and one of MAX_SLIP or more, saying which."""
    if isinstance(slip, bool) or not isinstance(slip, (int, float)):
        raise OptionError(f"--slip {slip!r}: must be a number (the fraction each motion is scaled by, 1 +- F)")
    if math.isnan(slip):
        raise OptionError(f"--slip {slip}: not a number (NaN); the slip is a fraction in [0, {MAX_SLIP:g})")
    if slip < 0:
        raise OptionError(f"--slip {slip:g}: negative; the slip is a fraction in [0, {MAX_SLIP:g})")
    if slip >= MAX_SLIP:
        raise OptionError(f"--slip {slip:g}: {MAX_SLIP:g} or more would scale a motion by as little as "
                          f"{1 - slip:g}; the slip is a fraction in [0, {MAX_SLIP:g})")
    return float(slip)


def parse_start_pose(text: str) -> tuple[float, float, float]:
    """--start-pose X,Y,HEADING: three finite numbers, metres and radians in the sim/truth frame."""
    parts = text.split(",")
    if len(parts) != 3:
        raise OptionError(f"--start-pose {text!r}: expected X,Y,HEADING (metres east and north of the maze's "
                          "south-west corner, radians counter-clockwise from east)")
    values = []
    for name, part in zip(("X", "Y", "HEADING"), parts):
        try:
            v = float(part)
        except ValueError:
            raise OptionError(f"--start-pose {text!r}: {name} {part.strip()!r} is not a number") from None
        if not math.isfinite(v):
            raise OptionError(f"--start-pose {text!r}: {name} {part.strip()!r} is not a finite number")
        values.append(v)
    return values[0], values[1], values[2]


def robot_radius_m() -> float:
    """The robot's radius: the farthest point of its body footprint (schemas/robot.json) from its centre."""
    return max(math.hypot(float(px), float(py)) for px, py in schemas.robot()["body"]["footprint"])


def feet_before_start() -> list[tuple[str, str, float, float]]:
    """Where each foot is before the brain can move the robot, robot frame (x forward, y left,
    metres): at power-on (sim.power_on: the legs folded, the feet 0.18-0.21 m from the body centre)
    and along its path through the stand-up to the standard stance (sim/standup.py; no foot beyond
    0.238 m), in that order."""
    out = []
    for name, path in zip(schemas.robot()["legs"]["order"], standup.feet_path()):
        out.append((name, "at power-on", *path[0]))
        out += [(name, "standing up", x, y) for x, y in path[1:]]
    return out


def _feet_clear(maze: Maze, x: float, y: float, heading: float, shown: str) -> None:
    """OptionError when a foot, at power-on or on its way through the stand-up, would touch a wall:
    a pose the robot cannot stand up in without a collision before the brain starts."""
    foot_r = float(schemas.robot()["sim"]["foot_radius"])
    reach = standup.farthest_m() + foot_r + FOOT_MARGIN_M
    near = [w for w in maze.segments if point_segment_distance(x, y, w) <= reach]
    if not near:
        return
    c, s = math.cos(heading), math.sin(heading)
    for name, when, fx, fy in feet_before_start():
        wx, wy = x + c * fx - s * fy, y + s * fx + c * fy
        if when == "at power-on":   # the path after it is a point a millimetre: it cannot cross a wall unseen
            beyond = next((w for w in near if segments_touch((x, y), (wx, wy), w)), None)
            if beyond is not None:
                raise OptionError(f"--start-pose {shown}: the {name} foot {when} ({math.hypot(fx, fy):.3f} m from the "
                                  f"body centre) would be beyond the wall ({beyond[0]:g}, {beyond[1]:g})-({beyond[2]:g}, "
                                  f"{beyond[3]:g}): the robot cannot stand up there without a collision")
        dist, seg = min((point_segment_distance(wx, wy, w), w) for w in near)
        if dist <= foot_r + FOOT_MARGIN_M:
            raise OptionError(f"--start-pose {shown}: the {name} foot {when} ({math.hypot(fx, fy):.3f} m from the body "
                              f"centre) would touch the wall ({seg[0]:g}, {seg[1]:g})-({seg[2]:g}, {seg[3]:g}) (its "
                              f"centre {dist:.3f} m from the wall's line; radius {foot_r:g} m, margin {FOOT_MARGIN_M:g} m): "
                              "the robot cannot stand up there without a collision")


def check_start_pose(maze: Maze, pose) -> tuple[float, float, float]:
    """The start pose (x, y, heading) if the robot can stand there: inside the maze, not on a wall,
    no closer than the robot's radius to one, and every foot clear of the walls at power-on and
    all through the stand-up (feet_before_start); else OptionError saying which. The heading is wrapped
    into [-pi, pi]."""
    try:
        x, y, heading = (float(v) for v in pose)
    except (TypeError, ValueError):
        raise OptionError(f"--start-pose {pose!r}: expected three numbers x, y, heading") from None
    shown = f"{x:g},{y:g},{heading:g}"
    if not all(math.isfinite(v) for v in (x, y, heading)):
        raise OptionError(f"--start-pose {shown}: every value must be a finite number")
    if not (0.0 < x < maze.width and 0.0 < y < maze.height):
        raise OptionError(f"--start-pose {shown}: ({x:g}, {y:g}) is outside the maze (x in 0..{maze.width:g} m, "
                          f"y in 0..{maze.height:g} m)")
    radius = robot_radius_m()
    dist, seg = min((point_segment_distance(x, y, s), s) for s in maze.segments)
    wall = f"({seg[0]:g}, {seg[1]:g})-({seg[2]:g}, {seg[3]:g})"
    if dist <= 1e-9:
        raise OptionError(f"--start-pose {shown}: ({x:g}, {y:g}) is inside the wall {wall}")
    if dist < radius:
        raise OptionError(f"--start-pose {shown}: ({x:g}, {y:g}) is {dist:.3f} m from the wall {wall}, closer "
                          f"than the robot's radius ({radius:.3f} m, its footprint)")
    _feet_clear(maze, x, y, heading, shown)
    return x, y, math.atan2(math.sin(heading), math.cos(heading))


def sim_options(firmware: str = DEFAULT_FIRMWARE, spi_gap_ns: int = 0, slip: float = 0.0,
                start_pose: tuple[float, float, float] | None = None) -> dict:
    """The keyword arguments of Simulator(...) for these options: `firmware` only when it is not
    "host", `spi_gap_ns` only when it is not 0, `slip` only when it is not 0, `start_pose` only when
    given (the Simulator checks it against its maze)."""
    if firmware not in FIRMWARES:
        raise OptionError(f"--firmware {firmware!r}: must be one of {', '.join(FIRMWARES)}")
    if not isinstance(spi_gap_ns, int) or spi_gap_ns < 0:
        raise OptionError(f"spi_gap_ns {spi_gap_ns!r}: must be a non-negative integer")
    slip = check_slip(slip)
    options: dict = {}
    if firmware != DEFAULT_FIRMWARE:
        options["firmware"] = firmware
    if spi_gap_ns:
        options["spi_gap_ns"] = spi_gap_ns
    if slip:
        options["slip"] = slip
    if start_pose is not None:
        options["start_pose"] = tuple(start_pose)
    return options


def add_world_arguments(p: argparse.ArgumentParser) -> None:
    """--slip and --start-pose, as `hexwire sim` and `hexwire scenario` take them."""
    p.add_argument("--slip", type=float, default=0.0, metavar="F",
                   help=f"scale each body motion by 1 +- F, seeded by --seed (a fraction in [0, {MAX_SLIP:g}); "
                        "default 0)")
    p.add_argument("--start-pose", metavar="X,Y,HEADING",
                   help="start here instead of the start cell's centre: metres east and north of the maze's "
                        "south-west corner, radians counter-clockwise from east (the sim/truth frame); "
                        "write --start-pose=X,Y,HEADING when X is negative")


def world_options(args: argparse.Namespace, maze: Maze) -> dict:
    """The Simulator keywords of --slip and --start-pose, checked against the maze (OptionError)."""
    slip = check_slip(args.slip)
    pose = None if args.start_pose is None else check_start_pose(maze, parse_start_pose(args.start_pose))
    return {"slip": slip, "start_pose": pose}
