"""Between SPI reply values and zenoh payloads (schemas/zenoh/), and strict parsing of what comes in."""

from __future__ import annotations

from functools import lru_cache

from hexwire.frame import decode as decode_frame
from hexwire.frame import encode_message
from hexwire.frame.fields import values
from hexwire.ground import OBSTACLE_RAISE_M, ground_ahead
from hexwire.payload import decode

from .transactions import RawFrame


def parse(schema_name: str, payload: bytes | str | dict) -> dict:
    """An incoming message (zenoh payload bytes, or a dict in process) checked against its schema;
    raises hexwire.schemas.MessageError naming the offending field."""
    return decode(schema_name, payload)


@lru_cache(maxsize=512)
def walk_frame(x: float, y: float, rotation: float, auto: bool) -> bytes:
    """The walk frame (2016 form). Cached: the core asks for the frame of the walk in force on
    every step (is it moving? is it sent?), and a commander repeats the same few walks."""
    return encode_message("walk", {"x": x, "y": y, "rotation": rotation, "auto": int(auto)})


@lru_cache(maxsize=512)
def starts_strict_rotation(frame: bytes) -> bool:
    """A walk frame on which the motor unit may begin a strict rotation (and set its busy flag):
    the auto form, x and y zero, a rotation (firmware/motor/motor.c, ready())."""
    v = values(decode_frame(frame))
    return bool(v["auto"]) and v["x"] == 0 and v["y"] == 0 and v["rotation"] != 0


def speed_frame(speed: int) -> bytes:
    return encode_message("set_servo_speed", {"speed": speed})


def neutral_frame() -> bytes:
    return encode_message("return_to_neutral", {})


@lru_cache(maxsize=2)
def obstacle_gait_frame(engaged: bool) -> bytes:
    """set_obstacle_gait (ID 0x06 in both forms: the 2016 document's 0x03 is the busy reply's ID,
    and its type byte with payload 1 would be 0x0F, the ACK): 18 00 off, 1B 01 on."""
    return encode_message("set_obstacle_gait", {"enabled": int(engaged)})


def sensor_ranges(v: dict) -> dict:
    return {k: v[k] for k in ("ir_down", "ir_fl", "ir_bl", "ir_fr", "ir_br", "lidar")}


def sensor_ground(v: dict, raised: bool = False) -> dict:
    """The ground ahead from the frame's down IR (hexwire/ground.py); null when it is out of range.
    raised: the obstacle gait is in force, the body stands obstacle_body_raise higher."""
    g = ground_ahead(v["ir_down"], raised_m=OBSTACLE_RAISE_M if raised else 0.0)
    return {"height_m": None if g is None else g.height_m, "ahead_m": None if g is None else g.ahead_m, "unit": "m"}


def sensor_corridor(v: dict) -> dict:
    return {k: v[k] for k in ("lidar", "down", "left", "right")}


def _ids(mask: int) -> list[int]:
    """Bit i of a servo mask is servo ID i+1."""
    return [i + 1 for i in range(mask.bit_length()) if mask >> i & 1]


def servo_status(v: dict) -> dict:
    return {
        "answering": _ids(v["answering"]), "duplicated": _ids(v["duplicated"]), "error": _ids(v["error_flags_any"]),
        "last_error_id": v["last_error_id"], "last_error_flags": v["last_error_flags"],
        "max_temperature_c": v["max_temperature"], "min_voltage_v": v["min_voltage"],
        "rx_timeouts": v["rx_timeouts"], "rx_bad_packets": v["rx_bad_packets"], "step_count": v["step_count"],
    }


def motor_debug(v: dict) -> dict:
    return {"text": v["text"], "unit_seq": v["seq"]}


def spi_frame(fr: RawFrame) -> dict:
    return {"unit": fr.unit, "direction": fr.direction, "bytes": fr.data.hex(" ").upper(),
            "message": fr.message, "error": fr.error}
