"""The stand-up as the simulator carries it out, worked out before a run so that a start pose can be
checked (sim/options.py): where the servos stand at power-on (robot.json sim.power_on: the legs
folded as a person sets the robot down) and the path every foot takes from there through the motor
unit's stand-up poses (motor.standup; firmware/motor/standup.c makes the same poses). The servos
move as sim/ax12.py moves them, all at the stand-up's one speed towards their goals, and each next
pose starts once every servo is within thresholds.pose units of its goal (firmware/motor/motion.c),
so a joint with further to go than the others of its leg carries the foot on after they stopped:
the path is not the straight line between the poses."""

from __future__ import annotations

import math
from functools import lru_cache

from hexwire import schemas

from . import kinematics

PATH_STEP_M = 0.001   # the foot path keeps a point every millimetre of a foot's travel


def power_on_servos() -> list[tuple[int, int, int]]:
    """Each leg's (coxa, femur, tibia) present positions at power-on, AX-12 units, robot.json leg
    order: the coxa centred, the foot sim.power_on radius out along the mount yaw and height below
    the joint."""
    p = schemas.robot()["sim"]["power_on"]
    r, h = float(p["radius"]), float(p["height"])
    out = []
    for leg in kinematics.legs():
        units = leg.servo_positions(leg.mx + r * math.cos(leg.yaw), leg.my + r * math.sin(leg.yaw), h)
        out.append(tuple(int(round(u)) for u in units))
    return out


def standup_poses() -> list[list[tuple[float, float, float]]]:
    """The stand-up's poses, each the six feet joint-relative (x, y, height), as
    firmware/motor/standup.c makes them: at heights[i], the first inset of the way from the joint to
    the neutral foot, the last on it, the ones between on the straight line."""
    robot = schemas.robot()
    su, legs = robot["motor"]["standup"], robot["legs"]
    heights, inset = [float(h) for h in su["heights"]], float(su["inset"])
    n = len(heights)
    poses = []
    for i, h in enumerate(heights):
        k = 1.0 if i == n - 1 else inset + (1.0 - inset) * i / (n - 1)
        poses.append([(float(legs["neutral_feet"][name]["x"]) * k, float(legs["neutral_feet"][name]["y"]) * k, h)
                      for name in legs["order"]])
    return poses


@lru_cache(maxsize=1)
def feet_path() -> tuple[tuple[tuple[float, float], ...], ...]:
    """Per leg (robot.json order), the robot-frame (x, y) points its foot passes through from
    power-on to the end of the stand-up, the power-on point first, a point every PATH_STEP_M of
    travel and the last."""
    legs = kinematics.legs()
    threshold = float(schemas.robot()["motor"]["thresholds"]["pose"])
    pos = [list(map(float, s)) for s in power_on_servos()]
    goals = [[leg.servo_positions(leg.mx + x, leg.my + y, h) for leg, (x, y, h) in zip(legs, pose)]
             for pose in standup_poses()]
    paths = [[leg.foot(*p)[:2]] for leg, p in zip(legs, pos)]

    def move_until(goal, within):
        while max(abs(g - p) for gl, pl in zip(goal, pos) for g, p in zip(gl, pl)) > within:
            for gl, pl in zip(goal, pos):
                for j in range(3):
                    pl[j] += max(-1.0, min(1.0, gl[j] - pl[j]))   # one unit per tick, every servo alike
            for leg, p, path in zip(legs, pos, paths):
                x, y, _ = leg.foot(*p)
                if math.hypot(x - path[-1][0], y - path[-1][1]) >= PATH_STEP_M:
                    path.append((x, y))

    for i, goal in enumerate(goals):
        move_until(goal, threshold if i < len(goals) - 1 else 0.0)
    for leg, p, path in zip(legs, pos, paths):
        path.append(leg.foot(*p)[:2])
    return tuple(tuple(path) for path in paths)


def farthest_m() -> float:
    """The farthest any foot comes from the body centre from power-on to the end of the stand-up."""
    return max(math.hypot(x, y) for path in feet_path() for x, y in path)
