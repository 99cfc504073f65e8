"""How far the tripod gait carries the body per step, and how close it brings neighbouring legs
(issue 27; prints figures, not a test): the motor unit's own planner (gait_plan_step of the host
build, build/host/libmotor.so) walked for --steps steps from the standard stance under each of a
set of unit commands, as the unit does (a step, or a repositioning when no tripod can make
progress). Per command: the body's mean translation and rotation per step over the last half of
the steps (the steady walk), the steps that needed repositioning, and the least horizontal
distance between neighbouring legs (robot.json motor.gait.neighbours; each leg the line from its
coxa joint to its foot, at each step's start, middle and end).

With --compare OTHER.so, the same for another build of the library, side by side in one run (for
a change to the leg regions: build the old one, copy it away, build the new).

    .venv/bin/python bench/bench_gait_reach.py [--steps 16] [--compare /tmp/old/libmotor.so]
"""

from __future__ import annotations

import argparse
import ctypes
import math
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from hexwire import schemas  # noqa: E402

LEGS = 6
# name: (x, y, rotation) in hundredths of a unit command
COMMANDS = {
    "forward": (100, 0, 0), "back": (-100, 0, 0), "left": (0, 100, 0), "right": (0, -100, 0),
    "diagonal": (71, 71, 0), "turn left": (0, 0, 100), "turn right": (0, 0, -100),
    "arc": (100, 0, 60), "side+turn": (0, 100, 60), "back+turn": (-70, 0, -70),
}


class Vec2(ctypes.Structure):
    _fields_ = [("x", ctypes.c_float), ("y", ctypes.c_float)]


class Motion(ctypes.Structure):
    _fields_ = [("x", ctypes.c_float), ("y", ctypes.c_float), ("rot", ctypes.c_float)]


class Plan(ctypes.Structure):
    _fields_ = [("raised", ctypes.c_uint8), ("start", Vec2 * LEGS), ("target", Vec2 * LEGS),
                ("body", Motion), ("fraction", ctypes.c_float)]


class Planner:
    """The host build's planner through ctypes (a private copy, so two builds can load side by side)."""

    def __init__(self, path: Path):
        with tempfile.TemporaryDirectory() as tmp:
            copy = Path(tmp) / "libmotor.so"
            shutil.copyfile(path, copy)
            self.lib = ctypes.CDLL(str(copy), mode=ctypes.RTLD_LOCAL)
        self.regions = ctypes.create_string_buffer(4096)  # leg_regions_t, opaque here
        self.lib.leg_regions_build(self.regions)
        self.lib.gait_request_from_command.restype = Motion
        self.lib.gait_request_from_command.argtypes = [ctypes.c_int8] * 3
        self.lib.gait_plan_step.argtypes = [ctypes.c_void_p, ctypes.POINTER(Vec2), Motion, ctypes.c_uint8,
                                            ctypes.POINTER(Plan)]
        self.lib.gait_plan_step.restype = ctypes.c_uint8
        self.lib.gait_plan_reposition.argtypes = [ctypes.POINTER(Vec2), ctypes.c_uint8, ctypes.POINTER(Plan)]
        self.lib.gait_tripod_furthest_from_neutral.argtypes = [ctypes.POINTER(Vec2)]
        self.lib.gait_tripod_furthest_from_neutral.restype = ctypes.c_uint8
        self.lib.leg_neutral.argtypes = [ctypes.c_uint8]
        self.lib.leg_neutral.restype = Vec2
        self.lib.leg_mount.argtypes = [ctypes.c_uint8]
        self.lib.leg_mount.restype = Vec2

    def walk(self, command: tuple[int, int, int], steps: int, scale: float = 1.0) -> dict:
        feet = (Vec2 * LEGS)(*[self.lib.leg_neutral(i) for i in range(LEGS)])
        mounts = [self.lib.leg_mount(i) for i in range(LEGS)]
        unit = self.lib.gait_request_from_command(*command)
        request = Motion(unit.x * scale, unit.y * scale, unit.rot * scale)
        plan, last_raised, repositions, moves, least = Plan(), 1, 0, [], math.inf
        for _ in range(steps):
            if self.lib.gait_plan_step(self.regions, feet, request, last_raised, ctypes.byref(plan)):
                moves.append((math.hypot(plan.body.x, plan.body.y), abs(plan.body.rot)))
            else:
                self.lib.gait_plan_reposition(feet, self.lib.gait_tripod_furthest_from_neutral(feet), ctypes.byref(plan))
                repositions += 1
                moves.append((0.0, 0.0))
            for share in (0.5, 1.0):
                at = [(plan.start[i].x + share * (plan.target[i].x - plan.start[i].x),
                       plan.start[i].y + share * (plan.target[i].y - plan.start[i].y)) for i in range(LEGS)]
                least = min(least, leg_lines_clearance(mounts, at))
            last_raised = plan.raised
            for i in range(LEGS):
                feet[i] = plan.target[i]
        steady = moves[len(moves) // 2:]
        return {"translation": sum(m[0] for m in steady) / len(steady), "rotation": sum(m[1] for m in steady) / len(steady),
                "repositions": repositions, "least_leg_m": least}


def _point_segment(p, a, b) -> float:
    dx, dy = b[0] - a[0], b[1] - a[1]
    t = max(0.0, min(1.0, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / (dx * dx + dy * dy)))
    return math.hypot(p[0] - a[0] - t * dx, p[1] - a[1] - t * dy)


def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def segments_distance(a0, a1, b0, b1) -> float:
    """Horizontal distance between segments a0-a1 and b0-b1 (0 when they cross)."""
    if (_cross(a0, a1, b0) > 0) != (_cross(a0, a1, b1) > 0) and (_cross(b0, b1, a0) > 0) != (_cross(b0, b1, a1) > 0):
        return 0.0
    return min(_point_segment(a0, b0, b1), _point_segment(a1, b0, b1), _point_segment(b0, a0, a1), _point_segment(b1, a0, a1))


def leg_lines_clearance(mounts, feet) -> float:
    """Least horizontal distance between neighbouring legs' lines (coxa joint to foot), feet joint-relative."""
    order = schemas.robot()["legs"]["order"]
    least = math.inf
    for a, b in schemas.robot()["motor"]["gait"]["neighbours"]:
        i, j = order.index(a), order.index(b)
        ma, mb = (mounts[i].x, mounts[i].y), (mounts[j].x, mounts[j].y)
        fa, fb = (ma[0] + feet[i][0], ma[1] + feet[i][1]), (mb[0] + feet[j][0], mb[1] + feet[j][1])
        least = min(least, segments_distance(ma, fa, mb, fb))
    return least


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=16, help="steps walked per command (default 16)")
    ap.add_argument("--lib", type=Path, default=ROOT / "build" / "host" / "libmotor.so", help="the motor unit's host build")
    ap.add_argument("--scale", type=float, default=1.0,
                    help="each request times this (default 1: a unit command's step, max_step_translation and "
                         "max_step_rotation); above 1 shows where the regions, not the command, stop a step")
    ap.add_argument("--compare", type=Path, help="another build of libmotor.so, printed beside --lib")
    args = ap.parse_args(argv)
    if args.steps < 2:
        ap.error("--steps must be 2 or more")
    if not (math.isfinite(args.scale) and 0.0 < args.scale <= 4.0):
        ap.error("--scale must be a number in (0, 4]")
    builds = [("this", args.lib)] + ([("compare", args.compare)] if args.compare else [])
    for _, path in builds:
        if not path.is_file():
            ap.error(f"{path} does not exist (make host-libs)")
    planners = [(name, Planner(path)) for name, path in builds]
    head = "".join(f" | {name:>7} m/step  rad/step  repos  legs m" for name, _ in planners)
    print(f"{'command':12}{head}")
    for cname, cmd in COMMANDS.items():
        row = f"{cname:12}"
        for _, planner in planners:
            r = planner.walk(cmd, args.steps, args.scale)
            row += f" | {r['translation']:14.4f} {r['rotation']:9.4f} {r['repositions']:6d} {r['least_leg_m']:7.4f}"
        print(row)
    return 0


if __name__ == "__main__":
    sys.exit(main())
