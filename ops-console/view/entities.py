"""What `hexwire view` shows of each message, as rerun entity paths: pure, no rerun import.

A message becomes a list of items (path, kind, value): kind "scalar" (a float, one point of a
time series), "text" (a line of a text log, value = (level, text)) or "pose" (value = (x, y,
heading) of the simulator's truth). A null field (out of range, not measured) and the LIDAR's
no-echo value give no item, so a series has a gap there rather than a made-up value."""

from __future__ import annotations

from typing import NamedTuple

from hexwire.ranges import measured

RANGES = ("ir_fl", "ir_fr", "ir_bl", "ir_br", "ir_down", "lidar")
PID_TERMS = ("p", "i", "d", "out")
AXES = ("x", "y", "rotation")
EDGE_COUNTERS = ("frames", "fails", "parity_failures", "retries", "dropped_commands")

POSE = "world/robot"
PATH = "world/path"
WALLS = "world/maze"


class Item(NamedTuple):
    path: str
    kind: str  # "scalar", "text" or "pose"
    value: object


def _scalar(path: str, value) -> list[Item]:
    if value is None or isinstance(value, bool):
        return []
    return [Item(path, "scalar", float(value))]


def _ranges(m: dict) -> list[Item]:
    return [i for k in RANGES for i in _scalar(f"ranges/{k}", measured(k, m.get(k)))]


def _ground(m: dict) -> list[Item]:
    """The ground ahead (sensor/ground): its height above the floor, m; null (unknown) is a gap."""
    return _scalar("ground/height_m", m.get("height_m"))


def _regulation(m: dict) -> list[Item]:
    items = _scalar("regulation/offset_m", m.get("offset_m")) + _scalar("regulation/heading_rad", m.get("heading_rad"))
    for loop in ("offset", "heading"):
        terms = m.get(f"{loop}_terms") or {}
        items += [i for t in PID_TERMS for i in _scalar(f"regulation/{loop}_pid/{t}", terms.get(t))]
    command = m.get("command") or {}
    items += [i for a in AXES for i in _scalar(f"regulation/command/{a}", command.get(a))]
    return items


def _walk(m: dict) -> list[Item]:
    return [i for a in AXES for i in _scalar(f"walk/{a}", m.get(a))]


def _decision(m: dict) -> list[Item]:
    where = []
    if m.get("tile") is not None:
        where.append(f"tile {tuple(m['tile'])}")
    if m.get("facing") is not None:
        where.append(f"facing {m['facing']}")
    openings = m.get("openings")
    if openings:
        open_sides = [side for side in ("left", "ahead", "right") if openings.get(side)]
        where.append("open " + ("/".join(open_sides) if open_sides else "nowhere"))
    text = f"{m['decision']}: {m['reason']}" + (f" ({', '.join(where)})" if where else "")
    return [Item("log/decisions", "text", ("INFO", text))]


def _mode(m: dict) -> list[Item]:
    items = [Item("log/mode", "text", ("INFO", f"{'auto' if m['auto'] else 'manual'}: {m['reason']}"))]
    if isinstance(m.get("obstacle_gait"), bool):  # the gait in force, 1 on; absent in older recordings
        items.append(Item("gait/obstacle", "scalar", float(m["obstacle_gait"])))
    return items


def _obstacle_gait(m: dict) -> list[Item]:
    """An ask for the obstacle gait (the gait in force is the mode's)."""
    return [Item("log/obstacle_gait", "text", ("INFO", f"obstacle gait {'on' if m['engaged'] else 'off'} asked by the "
                                                         f"{m['source']}"))]


def _motor_debug(m: dict) -> list[Item]:
    return [Item("log/motor", "text", ("DEBUG", m["text"]))]


def _edge_stats(m: dict) -> list[Item]:
    items = [i for k in EDGE_COUNTERS for i in _scalar(f"edge/{k}", m.get(k))]
    for unit, use in sorted((m.get("bus_use") or {}).items()):
        items += _scalar(f"edge/bus_use/{unit}", use)
    return items


def _gap(m: dict) -> list[Item]:
    """A gap mark of the recorder (record/gaps.py): where messages may be missing."""
    return [Item("log/gaps", "text", ("WARN", f"{m['reason']}: messages may be missing for "
                                               f"{(m['end_ns'] - m['start_ns']) / 1e9:.1f} s from here"))]


def _truth(m: dict) -> list[Item]:
    return [Item(POSE, "pose", (float(m["x"]), float(m["y"]), float(m["heading"])))] + \
        _scalar("truth/collisions", m.get("collisions"))


SHOWN = {
    "sensor_ranges": _ranges,
    "sensor_ground": _ground,
    "brain_regulation": _regulation,
    "cmd_walk": _walk,
    "cmd_obstacle_gait": _obstacle_gait,
    "brain_decision": _decision,
    "mode": _mode,
    "motor_debug": _motor_debug,
    "edge_stats": _edge_stats,
    "sim_truth": _truth,
    "record_gap": _gap,
}


def items(name: str | None, message: dict | None) -> list[Item]:
    """The items of one message (key-table name and JSON object); nothing for what is not shown."""
    show = SHOWN.get(name)
    if show is None or message is None:
        return []
    try:
        return show(message)
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{name}: malformed message ({type(exc).__name__}: {exc})") from None
