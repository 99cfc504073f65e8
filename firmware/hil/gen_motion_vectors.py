"""Writes the inputs of schemas/vectors/motion.txt (the name, kind and input columns); the expected
column is then the host build's answers (`make motion-vectors-write`, which runs
build/hil/motion_vectors --write). Deterministic: the same file every time.

    python3 firmware/hil/gen_motion_vectors.py > schemas/vectors/motion.txt
"""

from __future__ import annotations

import math
import struct

HEADER = """\
# hexwire shared motion vectors (issue 12): the motor unit's IK, unit conversions and gait planner
# computed by both builds of the same C, the host's (gcc; the simulator's libmotor.so) and the
# AVR's (avr-gcc, int 16 bits, double = float; under simavr). Both must give exactly the expected
# column, which is the host build's answer (make motion-vectors-write); tests/test_motion_vectors.py
# runs build/hil/motion_vectors and build/hil/motion_vectors_sim and compares them line by line.
# The inputs come from firmware/hil/gen_motion_vectors.py.
#
# Columns, split on '|': name | kind | inputs | expected.
# Numbers in: a float is a decimal of at most 7 significant digits (read as the integer mantissa
# divided by an exact power of ten, one IEEE division), 0xXXXXXXXX (an IEEE-754 binary32 bit
# pattern, for values no decimal of 7 digits hits), nan, inf or -inf. Floats out are bit patterns.
# Kinds:
#   rad_to_units RAD            -> AX-12 units (ax12_units_from_rad: 511 + round(rad * 195.37861),
#                                  clamped to 0..1023, NaN -> 511)
#   units_to_rad U              -> the radians' bits (ax12_rad_from_units), then those radians back
#                                  to units
#   unit_byte B                 -> the walk unit byte 0..255 in hundredths (hw_unit_u8_hundredths),
#                                  then the byte those hundredths encode to
#   sqrt X                      -> the bits of sqrtf(X), the one libm function the IK and the gait
#                                  take from the C library on both targets (IEEE: correctly rounded)
#   request XB YB RB            -> the step a walk command asks for (gait_request_from_command of the
#                                  three unit bytes): x, y (m) and rotation (rad), bits
#   ik LEG X Y H                -> the IK status (ok, not_finite, too_far, too_close, joint_limit) of
#                                  the foot at X, Y (m, joint-relative, robot orientation), H (m,
#                                  relative to the coxa joint); with ok the leg's goals (coxa,
#                                  femur, tibia) and, after "rad", the servo angles' bits
#   gait XB YB RB STEP SUB [CUT] -> the walk command from the neutral stance, the motor unit's rule
#                                  per step (a step toward it, else the tripod furthest from neutral
#                                  to neutral, else blocked), steps 0..STEP each done in full, then
#                                  sub-step SUB (0..13) of step STEP: the plan (step, reposition or
#                                  "blocked N" at step N), "raised T" (the swinging tripod) and the
#                                  18 goals by servo ID 1..18, '-' where the IK refused the foot,
#                                  then LEG=status for each refused leg. With CUT, step STEP is
#                                  stopped after sub-step CUT (swing_cut): "next K" is the sub-step
#                                  it goes on with, and a SUB before it answers "-".
#   gait_then XB YB RB STEP XB2 YB2 RB2 SUB -> as gait, with step STEP toward the second command
#                                  (a zero one: the tripod furthest from neutral back to neutral)
#   obstacle_gait XB YB RB STEP SUB [CUT] -> as gait, the sub-steps the obstacle gait's box step
#                                  (SUB 0..17: rise in place, carry at the obstacle lift, lower in
#                                  place, every foot's ground obstacle_body_raise lower)
"""

LEGS = ["LF", "RF", "LM", "RM", "LB", "RB"]


def f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def bits(x: float) -> str:
    return "0x%08X" % struct.unpack("<I", struct.pack("<f", x))[0]


def next_up(x: float) -> float:
    b = struct.unpack("<I", struct.pack("<f", x))[0]
    b = b + 1 if x >= 0 else b - 1
    return struct.unpack("<f", struct.pack("<I", b))[0]


def next_down(x: float) -> float:
    b = struct.unpack("<I", struct.pack("<f", x))[0]
    b = b - 1 if x > 0 else b + 1
    return struct.unpack("<f", struct.pack("<I", b))[0]


def dec(x: float) -> str:
    """a decimal with at most 7 significant digits"""
    s = "%.6f" % x
    s = s.rstrip("0").rstrip(".") if "." in s else s
    return "0" if s in ("-0", "") else s


class Out:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def section(self, text: str) -> None:
        self.lines.append("")
        self.lines.append("# " + text)

    def add(self, name: str, kind: str, inputs: str) -> None:
        self.lines.append("%-34s | %-12s | %-36s |" % (name, kind, inputs))


def units_of(rad: float) -> float:
    """the float the C rounds: 511 + rad * units_per_rad, in binary32"""
    upr = f32(195.37861)  # HW_AX12_UNITS_PER_RAD (schemas/robot.json)
    return f32(f32(511.0) + f32(rad * upr))


def rounding_edge(k: int) -> float:
    """the smallest binary32 rad whose units_of(rad) + 0.5 reaches k + 1 (the .5 boundary of k)"""
    upr = 195.37861
    r = f32((k + 0.5 - 511) / upr)
    for _ in range(64):  # step down while it still reaches k + 1, up while it does not
        if f32(units_of(r) + 0.5) >= k + 1:
            d = next_down(r)
            if f32(units_of(d) + 0.5) >= k + 1:
                r = d
                continue
            return r
        r = next_up(r)
    return r


def conversions(o: Out) -> None:
    o.section("radians to AX-12 units: the range, the clamps, the specials")
    for i in range(-28, 29):
        r = i / 10.0
        o.add("rad_%s" % dec(r).replace("-", "m").replace(".", "_"), "rad_to_units", dec(r))
    for name, v in (("nan", "nan"), ("inf", "inf"), ("minus_inf", "-inf"), ("zero", "0"),
                    ("minus_zero", "0x80000000"), ("tiny", "0x00000001"), ("huge", "0x7F7FFFFF"),
                    ("minus_huge", "0xFF7FFFFF"), ("clamp_low_edge", dec(-511 / 195.37861)),
                    ("clamp_high_edge", dec(512 / 195.37861))):
        o.add("rad_" + name, "rad_to_units", v)
    o.section("radians to units at the rounding edges: the first binary32 that rounds up, and the one below it")
    for k in (0, 1, 100, 255, 384, 490, 510, 511, 512, 600, 777, 1000, 1021, 1022):
        r = rounding_edge(k)
        o.add("rad_edge_%d" % k, "rad_to_units", bits(r))
        o.add("rad_edge_%d_below" % k, "rad_to_units", bits(next_down(r)))
    o.section("AX-12 units to radians and back: every third unit, the ends, out of range")
    for u in list(range(0, 1024, 3)) + [1022, 1024, 2047, 65535]:
        o.add("units_%d" % u, "units_to_rad", str(u))
    o.section("the walk unit bytes 0..255 (0 = -1, 127 = 0, 255 = +1)")
    for b in range(256):
        o.add("byte_%d" % b, "unit_byte", str(b))


AXES = [0, 1, 37, 64, 100, 126, 127, 128, 150, 191, 230, 254, 255]


def roots(o: Out) -> None:
    o.section("square roots: squared lengths the IK and the gait take, pseudo-random bit patterns")
    seed = 12345
    for i in range(160):
        seed = (seed * 1103515245 + 12345) % 2**31
        lo, hi = 0x33D6BF95, 0x3F800000  # 1e-7 .. 1
        o.add("sqrt_%d" % i, "sqrt", "0x%08X" % (lo + seed % (hi - lo)))
    for name, v in (("zero", "0"), ("one", "1"), ("two", "2"), ("quarter", "0.25"), ("reach2", "0.040401"),
                    ("tiny", "0x00800000"), ("max", "0x7F7FFFFF"), ("minus", "-1"), ("nan", "nan"), ("inf", "inf")):
        o.add("sqrt_" + name, "sqrt", v)


def requests(o: Out) -> None:
    o.section("walk commands to the step they ask for")
    for rb in (127, 0, 255, 140):
        for xb in AXES:
            for yb in AXES[::2]:
                o.add("req_%d_%d_%d" % (xb, yb, rb), "request", "%d %d %d" % (xb, yb, rb))


def ik(o: Out) -> None:
    coxa, femur, tibia = 0.053, 0.066, 0.135  # schemas/robot.json
    o.section("IK: the neutral stance and the stand-up poses")
    nx = [0.08364, 0.08364, 0.0, 0.0, -0.08364, -0.08364]
    ny = [0.06364, -0.06364, 0.09, -0.09, 0.06364, -0.06364]
    yaws = [math.pi / 4, -math.pi / 4, math.pi / 2, -math.pi / 2, 3 * math.pi / 4, -3 * math.pi / 4]
    for leg in range(6):
        for h in (-0.13, -0.10, -0.07, -0.04):
            o.add("ik_%s_neutral_h%s" % (LEGS[leg], dec(-h)), "ik", "%s %s %s %s" % (LEGS[leg], dec(nx[leg]), dec(ny[leg]), dec(h)))
        # the stand-up's first pose (robot.json motor.standup: inset 0.75 of the neutral foot, heights[0]);
        # its last is the neutral stance at -0.13 above
        o.add("ik_%s_standup" % LEGS[leg], "ik",
              "%s %s %s -0.105" % (LEGS[leg], dec(0.75 * nx[leg]), dec(0.75 * ny[leg])))
    o.section("IK across the reach: per leg, radius out along the mount and across it, heights, directions")
    for leg in range(6):
        for r in (0.055, 0.07, 0.09, 0.11, 0.13, 0.15, 0.17, 0.19, 0.21, 0.23, 0.25):
            for dyaw in (-1.2, -0.6, 0.0, 0.45, 1.0, 1.6):
                for h in (-0.18, -0.13, -0.1, -0.05, 0.0, 0.06):
                    a = yaws[leg] + dyaw
                    o.add("ik_%s_r%s_a%s_h%s" % (LEGS[leg], dec(r), dec(dyaw), dec(h)), "ik",
                          "%s %s %s %s" % (LEGS[leg], dec(r * math.cos(a)), dec(r * math.sin(a)), dec(h)))
    o.section("IK at the edge of reach (femur + tibia = 0.201 m from the femur joint) and of the fold (0.069 m)")
    for leg in (0, 3):
        for d, tag in ((femur + tibia, "reach"), (tibia - femur, "fold")):
            for h in (-0.13, -0.05, 0.0):
                if d * d < h * h:
                    continue
                r = math.sqrt(d * d - h * h) + coxa
                for eps, et in ((-2e-6, "in"), (0.0, "on"), (2e-6, "out")):
                    rr = r + eps
                    a = yaws[leg]
                    o.add("ik_%s_%s_%s_h%s" % (LEGS[leg], tag, et, dec(h)), "ik",
                          "%s %s %s %s" % (LEGS[leg], bits(f32(rr * math.cos(a))), bits(f32(rr * math.sin(a))), dec(h)))
    o.section("IK refusals: not finite, too far, too close, beyond a joint limit")
    for leg in (0, 5):
        for name, x, y, h in (("nan_x", "nan", "0.1", "-0.13"), ("nan_y", "0.1", "nan", "-0.13"),
                              ("nan_h", "0.1", "0.1", "nan"), ("inf_x", "inf", "0", "-0.13"),
                              ("minus_inf_h", "0.1", "0.1", "-inf"), ("far", "0.3", "0.3", "-0.1"),
                              ("far_up", "0", "0", "0.5"), ("origin", "0", "0", "0"),
                              ("under_joint", "0", "0", "-0.13"), ("behind", "-0.12", "-0.12", "-0.13"),
                              ("huge", "0x7F7FFFFF", "0", "0"), ("tiny", "0x00000001", "0x00000001", "-0.13")):
            o.add("ik_%s_%s" % (LEGS[leg], name), "ik", "%s %s %s %s" % (LEGS[leg], x, y, h))


COMMANDS = [
    ("fwd", 255, 127, 127), ("back", 0, 127, 127), ("left", 127, 255, 127), ("right", 127, 0, 127),
    ("crab", 191, 96, 129), ("ccw", 127, 127, 255), ("cw", 127, 127, 0), ("diag_turn", 230, 37, 150),
    ("slow", 140, 127, 127), ("all_max", 255, 255, 255), ("back_cw", 0, 0, 0), ("turn_040", 127, 127, 178),
]


def gait(o: Out) -> None:
    o.section("gait: walk commands from the neutral stance, steps 0..3, lift / carry / lower sub-steps")
    for name, xb, yb, rb in COMMANDS:
        for step in range(4):
            for sub in (0, 1, 2, 6, 11, 12, 13):
                o.add("gait_%s_s%d_k%d" % (name, step, sub), "gait", "%d %d %d %d %d" % (xb, yb, rb, step, sub))
    o.section("gait: a step stopped after sub-step CUT (swing_cut), then its remaining sub-steps")
    for name, xb, yb, rb in COMMANDS[:5] + COMMANDS[7:8]:
        for cut in (0, 3, 7, 11, 12):
            for sub in (12, 13):
                o.add("gait_%s_s1_cut%d_k%d" % (name, cut, sub), "gait", "%d %d %d 1 %d %d" % (xb, yb, rb, sub, cut))


    o.section("gait: a change of command at step STEP (a zero command: back to the stance), and a zero command from it")
    for name, xb, yb, rb in COMMANDS[:2] + COMMANDS[4:8]:
        for step in (1, 2, 3):
            for tname, tx, ty, tr in (("stand", 127, 127, 127), ("back", 0, 127, 127), ("ccw", 127, 127, 255)):
                for sub in (1, 6, 13):
                    o.add("gait_%s_s%d_%s_k%d" % (name, step, tname, sub), "gait_then",
                          "%d %d %d %d %d %d %d %d" % (xb, yb, rb, step, tx, ty, tr, sub))
    o.add("gait_zero_s0_k5", "gait", "127 127 127 0 5")
    o.add("gait_zero_s3_k13", "gait", "127 127 127 3 13")
    o.section("obstacle gait: the box step's sub-steps (lift in place, carry at full height, lower in place), and cut short")
    for name, xb, yb, rb in COMMANDS[:2] + COMMANDS[4:8]:
        for step in (0, 1):
            for sub in (0, 3, 4, 8, 13, 14, 17):
                o.add("obstacle_%s_s%d_k%d" % (name, step, sub), "obstacle_gait", "%d %d %d %d %d" % (xb, yb, rb, step, sub))
    for name, xb, yb, rb in COMMANDS[:1] + COMMANDS[7:8]:
        for cut in (1, 3, 8, 13):
            for sub in (14, 15, 17):
                o.add("obstacle_%s_s1_cut%d_k%d" % (name, cut, sub), "obstacle_gait", "%d %d %d 1 %d %d" % (xb, yb, rb, sub, cut))


def main() -> None:
    o = Out()
    conversions(o)
    roots(o)
    requests(o)
    ik(o)
    gait(o)
    print(HEADER + "\n".join(o.lines).rstrip())


if __name__ == "__main__":
    main()
