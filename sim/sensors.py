"""The sensor unit's world: IR sensors as voltages on the ADC pins and the LIDAR as a PWM line.

IR: a ray from the sensor's placement (schemas/robot.json "sensors") to the first wall, turned into
the typical voltage of the sensor's datasheet curve (robot.json "sim.ir_curves"), seeded noise on
the voltage, then the ATmega's 10-bit conversion (ADC = V * 1024 / Vref). A Sharp sensor measures
on its own clock and holds its output between measurements, so each sensor's output changes once
per measuring period, at a seeded phase. The down-looking GP2D120 (a placement with a `pitch`)
looks ahead and down from its height `z` above the body's coxa-joint plane: its ray meets the
floor, a bar or a wall (sim/beam.py).

LIDAR-Lite v3 in PWM mode: it measures continuously; each measurement is a high pulse of 10 us per
cm of the (noisy, whole-cm) distance, then the line stays low until the next measurement."""

from __future__ import annotations

import bisect
import math

import numpy as np

from hexwire import schemas


class IrCurve:
    """Typical output voltage of a Sharp sensor against distance, from its datasheet figure:
    linear between the points in 1/distance (the curves are near hyperbolic), beyond the last
    point falling as 1/distance to the floor voltage (nothing in range)."""

    def __init__(self, model: str):
        c = schemas.robot()["sim"]["ir_curves"][model]
        self.cm = [float(v) for v in c["cm"]]
        self.volts = [float(v) for v in c["volts"]]
        self.floor = float(c["floor_volts"])
        self.period_ns = int(round(float(c["period_ms"]) * 1e6))
        self.noise = float(c["noise_volts"])
        self.accuracy = float(c["accuracy_frac"])

    def voltage(self, distance_m: float) -> float:
        d = distance_m * 100.0
        cm, v = self.cm, self.volts
        if d <= cm[0]:
            return v[0] * max(d, 0.0) / cm[0]
        if d >= cm[-1]:
            return max(self.floor, v[-1] * cm[-1] / d) if math.isfinite(d) else self.floor
        k = bisect.bisect_right(cm, d)
        x0, x1 = 1.0 / cm[k - 1], 1.0 / cm[k]
        f = (1.0 / d - x0) / (x1 - x0)
        return v[k - 1] + f * (v[k] - v[k - 1])


class Adc:
    def __init__(self):
        a = schemas.robot()["sim"]["adc"]
        self.vref = float(a["vref_volts"])
        self.max = int(a["max"])

    def convert(self, volts: float) -> int:
        return max(0, min(self.max, int(volts * (self.max + 1) / self.vref)))


class IrSensor:
    """One IR sensor: placement, curve, and when its output next changes."""

    def __init__(self, name: str, placement: dict, rng: np.random.Generator):
        self.name = name
        self.port = int(placement["port"])
        self.model = placement["model"]
        self.x, self.y, self.yaw = float(placement["x"]), float(placement["y"]), float(placement["yaw"])
        self.pitch = float(placement.get("pitch", 0.0))  # below horizontal; 0: a level beam at the body's height
        self.z = float(placement.get("z", 0.0))          # above the coxa-joint plane
        self.curve = IrCurve(self.model)
        self.rng = rng
        self.next_ns = int(rng.integers(0, self.curve.period_ns))
        self.distance_m = math.inf
        self.adc_value = 0

    def measure(self, distance_m: float, adc: Adc) -> int:
        self.distance_m = distance_m
        v = self.curve.voltage(distance_m) + self.noise()
        self.adc_value = adc.convert(v)
        return self.adc_value

    def noise(self) -> float:
        return float(self.rng.normal(0.0, self.curve.noise)) if self.curve.noise > 0 else 0.0


class Lidar:
    """The PWM line of the LIDAR-Lite v3: `next_ns` is the next edge, `level` the line now."""

    def __init__(self, placement: dict, rng: np.random.Generator):
        s = schemas.robot()
        model = s["sim"]["lidar"]
        self.x, self.y, self.yaw = float(placement["x"]), float(placement["y"]), float(placement["yaw"])
        self.us_per_cm = int(placement["us_per_cm"])
        self.max_cm = int(placement["max_cm"])
        self.period_ns = int(round(1e9 / float(model["rate_hz"])))
        self.min_low_ns = int(model["min_low_us"]) * 1000
        self.noise_cm = float(model["noise_cm"])
        self.no_return_cm = int(placement["no_return_cm"])
        self.rng = rng
        self.level = 0
        self.next_ns = int(rng.integers(0, self.period_ns))
        self.rise_ns = 0
        self.cm = 0
        self.distance_m = math.inf

    def pulse_cm(self, distance_m: float) -> int:
        """The whole-cm distance the LIDAR reports for a true distance."""
        self.distance_m = distance_m
        if not math.isfinite(distance_m) or distance_m * 100.0 > self.max_cm:
            return self.no_return_cm
        cm = distance_m * 100.0 + (float(self.rng.normal(0.0, self.noise_cm)) if self.noise_cm > 0 else 0.0)
        return max(1, min(self.max_cm, int(round(cm))))

    def edge(self, t_ns: int, distance_m: float | None) -> int:
        """Take the edge due at t_ns (a measurement starts a pulse: distance_m is the true range
        then); returns the new line level and schedules the next edge."""
        if self.level == 0:
            self.cm = self.pulse_cm(distance_m)
            self.level = 1
            self.rise_ns = t_ns
            self.next_ns = t_ns + self.cm * self.us_per_cm * 1000
        else:
            self.level = 0
            self.next_ns = max(self.rise_ns + self.period_ns, t_ns + self.min_low_ns)
        return self.level
