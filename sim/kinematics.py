"""Forward kinematics of the legs: servo positions (AX-12 units) -> foot positions in the robot frame
(x forward, y left, z up, origin at the body centre in the plane of the coxa joints).

Joint conventions, the motor firmware's (firmware/motor/ik.h, ax12_units.h; reference 4.2):
- coxa angle: the leg's horizontal direction counter-clockwise from the mount yaw (seen from above);
- femur angle: elevation of the femur above the horizontal, plus robot.json's femur offset;
- tibia angle: the tibia relative to the femur's extension (negative = bent down), plus the tibia
  offset;
- servo value = centre + units_per_rad * angle for every coxa; the femur and tibia servos of the
  left legs turn up with falling units, the right legs' with rising units (SIGNS)."""

from __future__ import annotations

import math

import numpy as np

from hexwire import schemas

# (coxa, femur, tibia) units per radian "up" (counter-clockwise for the coxa), as a factor of
# units_per_rad, per side
SIGNS = {"left": (1.0, -1.0, -1.0), "right": (1.0, 1.0, 1.0)}


class LegModel:
    def __init__(self, name: str):
        robot = schemas.robot()
        legs = robot["legs"]
        m = legs["mounts"][name]
        self.name = name
        self.mx, self.my, self.yaw = float(m["x"]), float(m["y"]), float(m["yaw"])
        self.servo_ids = list(m["servo_ids"])
        self.signs = SIGNS[m["side"]]
        seg = legs["segments"]
        self.l1, self.l2, self.l3 = float(seg["coxa"]), float(seg["femur"]), float(seg["tibia"])
        self.off_femur = float(legs["joint_offsets"]["femur"])
        self.off_tibia = float(legs["joint_offsets"]["tibia"])
        ax = robot["ax12"]
        self.centre = float(ax["centre"])
        self.upr = float(ax["units_per_rad"])
        self._cy, self._sy = math.cos(self.yaw), math.sin(self.yaw)

    def joint_angles(self, coxa: float, femur: float, tibia: float) -> tuple[float, float, float]:
        """Servo positions -> (coxa direction, femur elevation, knee bend) in radians, offsets removed."""
        sc, sf, st = self.signs
        g = sc * (coxa - self.centre) / self.upr
        a = sf * (femur - self.centre) / self.upr - self.off_femur
        b = st * (tibia - self.centre) / self.upr - self.off_tibia
        return g, a, b

    def foot(self, coxa: float, femur: float, tibia: float) -> tuple[float, float, float]:
        """Servo positions -> foot (x, y, z) in the robot frame."""
        g, a, b = self.joint_angles(coxa, femur, tibia)
        r = self.l1 + self.l2 * math.cos(a) + self.l3 * math.cos(a + b)
        z = self.l2 * math.sin(a) + self.l3 * math.sin(a + b)
        u, v = r * math.cos(g), r * math.sin(g)
        return (self.mx + u * self._cy - v * self._sy, self.my + u * self._sy + v * self._cy, z)

    def joints(self, coxa, femur, tibia) -> np.ndarray:
        """Servo positions -> the leg's chain in the robot frame: coxa joint, femur joint, knee, foot
        (three segments: coxa, femur, tibia), shape (..., 4, 3); the positions may be arrays of
        instants."""
        g, a, b = self.joint_angles(np.asarray(coxa, float), np.asarray(femur, float), np.asarray(tibia, float))
        c, s = np.cos(self.yaw + g), np.sin(self.yaw + g)
        r1 = self.l1 + 0.0 * g
        r2 = r1 + self.l2 * np.cos(a)
        r3 = r2 + self.l3 * np.cos(a + b)
        z2 = self.l2 * np.sin(a)
        z3 = z2 + self.l3 * np.sin(a + b)
        zero = 0.0 * g
        radius = np.stack([zero, r1, r2, r3], axis=-1)
        height = np.stack([zero, zero, z2, z3], axis=-1)
        return np.stack([self.mx + radius * c[..., None], self.my + radius * s[..., None], height], axis=-1)

    def servo_positions(self, x: float, y: float, z: float) -> tuple[float, float, float]:
        """Inverse of foot() for a reachable target: robot-frame foot -> servo positions (tests use
        it to pose the legs)."""
        dx, dy = x - self.mx, y - self.my
        u = dx * self._cy + dy * self._sy
        v = -dx * self._sy + dy * self._cy
        g = math.atan2(v, u)
        r = math.hypot(u, v) - self.l1
        d = math.hypot(r, z)
        cos_knee = (self.l2 ** 2 + self.l3 ** 2 - d * d) / (2 * self.l2 * self.l3)
        b = math.acos(max(-1.0, min(1.0, cos_knee))) - math.pi
        cos_f = (self.l2 ** 2 + d * d - self.l3 ** 2) / (2 * self.l2 * d)
        a = math.atan2(z, r) + math.acos(max(-1.0, min(1.0, cos_f)))
        sc, sf, st = self.signs
        return (self.centre + sc * self.upr * g,
                self.centre + sf * self.upr * (a + self.off_femur),
                self.centre + st * self.upr * (b + self.off_tibia))


def legs() -> list[LegModel]:
    """The six legs in robot.json order (lf, rf, lm, rm, lb, rb)."""
    return [LegModel(name) for name in schemas.robot()["legs"]["order"]]
