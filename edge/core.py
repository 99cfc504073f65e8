"""The edge's decision core: pure, deterministic, time as an input.

It holds the mode (auto: walk commands from the brain only; manual: from the console only), the
Stop latch (engaged from any source: stop frame first, manual mode, every walk ignored until
released), the deadman, the polling schedule of both units and the commands still to send. Inputs are zenoh
messages (validated against schemas/), liveliness changes, button presses and the results of SPI
transactions; outputs are zenoh messages to publish and log lines. It never touches a bus or a
socket: the runner asks it for the next job of each unit and hands back the result."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

from hexwire import schemas
from hexwire.frame import by_name
from hexwire.refusals import Refusals
from hexwire.roles import PUTTERS, ROLE_SOURCES, allowed_sources, refusal
from hexwire.schemas import MessageError

from . import messages
from .config import UNITS, EdgeConfig
from .transactions import Job, LinkStats, Result

COMMANDS = ("cmd_walk", "cmd_neutral", "cmd_servo_speed")
INPUTS = COMMANDS + ("mode_set", "cmd_stop")
MOVING_COMMANDS = ("cmd_walk", "cmd_neutral")  # what the Stop latch holds back
COMMANDER = {True: "brain", False: "console"}
MOTOR_POLLS = ("busy_rotating", "servo_status", "debug_string")
SENSOR_POLLS = ("corridor_data", "sensor_data")
ZERO = (0.0, 0.0, 0.0)
_STOP_FRAME = messages.walk_frame(*ZERO, False)


@dataclass(frozen=True)
class Message:
    """A message on one of the edge's input keys, by key-table name (e.g. "cmd_walk")."""

    name: str
    payload: bytes | str | dict
    # under the secure config: the role the edge's router marked it with (None: no role's id)
    role: str | None = None


@dataclass(frozen=True)
class Liveliness:
    """A liveliness token hex/<r>/alive/<role>/<id> appeared (alive) or went away."""

    key: str
    alive: bool


@dataclass(frozen=True)
class TlsClient:
    """A TLS link to the edge's router opened (connected) or closed: the client certificate's
    common name and the role the edge's access control gives it (None: no subject, nothing)."""

    cn: str
    role: str | None
    connected: bool
    address: str = ""


@dataclass(frozen=True)
class ButtonPress:
    """The start button (physical pin 37): toggle the mode."""


@dataclass(frozen=True)
class Publish:
    key: str
    payload: dict


@dataclass(frozen=True)
class Log:
    level: str  # "info" | "warning"
    text: str


def _period_ns(hz: float) -> int | None:
    return None if hz <= 0 else int(1e9 / hz)


class EdgeCore:
    def __init__(self, cfg: EdgeConfig):
        self.cfg = cfg
        self.auto = False
        self.mode_reason = "start: manual until asked"
        self.stopped = False                   # the Stop latch
        self.halted = False                    # the deadman or a lost commander stopped the robot
        self.walk = ZERO
        self.walk_source: str | None = None
        self.last_walk_ns: int | None = None   # last valid walk command
        self.walk_dirty = True                 # the motor unit has not yet got self.walk
        self.walk_sent_ns: int | None = None
        self._sent_walk: bytes | None = None   # the walk frame the motor unit last ACKed
        self.stop_first: bytes | None = None   # the stop owed before anything else after a mode change
        self.speed_pending: int | None = None
        # The servo speed is the operator's in manual mode (the motor unit starts at robot.json's
        # default) and the brain's in auto; leaving auto gives the operator's back.
        self.manual_speed = int(schemas.robot()["motor"]["servo_speed"]["default"])
        self.neutral_pending = False
        self.busy: bool | None = None
        self.servo: dict | None = None
        self.alive: dict[str, set[str]] = {}
        self.errors: Counter = Counter()
        self.dropped = 0
        self.refusals = Refusals()
        self._logged: set = set()
        self._seq: Counter = Counter()
        self._keys: dict[tuple, str] = {}      # (schema name, key parts...) -> key
        self._due: dict[str, int] = {k: 0 for k in MOTOR_POLLS + SENSOR_POLLS}
        self._poll_failures: Counter = Counter()
        self._polls: Counter = Counter()       # successful polls per unit in the stats window
        self._stats_at: int | None = None
        self._prev_bus_s: dict[str, float] = {}
        self._period = {"sensor_data": _period_ns(cfg.sensor_hz), "corridor_data": _period_ns(cfg.corridor_hz),
                        "busy_rotating": _period_ns(cfg.busy_hz), "servo_status": _period_ns(cfg.servo_status_hz),
                        "debug_string": _period_ns(cfg.debug_hz)}
        for kind in ("corridor_data", "busy_rotating", "servo_status", "debug_string"):
            if self._period[kind] is None:
                self._due[kind] = -1  # rate 0: never polled
        # The busy flag rises only on a strict rotation's frame: polled on every slot of its grid
        # from such a frame until it has risen and cleared (or busy_watch_polls polls without it),
        # else on every _busy_every-th slot (busy_idle_hz). _busy_slot: the grid slot _due is at.
        self._busy_every = max(1, round(cfg.busy_hz / cfg.busy_idle_hz)) if cfg.busy_hz > 0 else 1
        self._busy_slot = 0
        self._busy_watch = 0

    # ---- outputs -----------------------------------------------------------------------------
    def _publish(self, name: str, body: dict, now_ns: int, **key_parts: str) -> list:
        cached = (name, *key_parts.values())
        key = self._keys.get(cached)
        if key is None:
            key = self._keys[cached] = schemas.key(name, self.cfg.robot, **key_parts)
        msg = {"stamp_ns": max(0, now_ns), "seq": self._seq[key], **body}
        try:
            schemas.validate(name, msg)
        except MessageError as exc:
            self.errors[f"{name}.invalid_output"] += 1
            return self._log_once(("out", name, exc.field), "warning", f"not published: {exc}")
        self._seq[key] += 1
        return [Publish(key, msg)]

    def _log_once(self, cause, level: str, text: str) -> list:
        if cause in self._logged:
            return []
        self._logged.add(cause)
        return [Log(level, text)]

    def _mode_out(self, now_ns: int) -> list:
        return self._publish("mode", {"auto": self.auto, "stopped": self.stopped, "reason": self.mode_reason}, now_ns)

    def _stop(self) -> None:
        self.walk = ZERO
        self.walk_dirty = True

    def _manual_speed_back(self) -> None:
        """Leaving auto: the servo speed the operator set (or the default) goes out again, so
        manual driving is as fast as the console says, not as fast as the brain walked."""
        self.speed_pending = self.manual_speed

    @property
    def rotating(self) -> bool:
        """A strict rotation of auto mode under way (the brain waits it out with zero walks, so it
        is not `moving`)."""
        return self.auto and self.busy is True

    def _in_motion(self) -> bool:
        return self.moving or self.rotating

    def _deadman_due(self, now_ns: int) -> bool:
        return (self._in_motion() and not self.halted and self.last_walk_ns is not None
                and now_ns - self.last_walk_ns >= self.cfg.deadman_ms * 1_000_000)

    def _halt(self) -> None:
        """The commander is gone: stop. A strict rotation ends only on a zero walk in manual form."""
        if self.rotating:
            self.stop_first = messages.walk_frame(*ZERO, False)
        self._stop()
        self.halted = True

    @property
    def moving(self) -> bool:
        """A walk that the motor unit would carry out: not all axes zero once in whole hundredths."""
        return messages.walk_frame(*self.walk, False) != _STOP_FRAME

    # ---- inputs ------------------------------------------------------------------------------
    def on_input(self, item, now_ns: int) -> list:
        if isinstance(item, Message):
            return self.on_message(item.name, item.payload, now_ns, item.role)
        if isinstance(item, Liveliness):
            return self.on_liveliness(item.key, item.alive, now_ns)
        if isinstance(item, TlsClient):
            return self.on_tls_client(item)
        if isinstance(item, ButtonPress):
            if self.stopped:
                self.errors["button.stopped"] += 1
                return [Log("warning", "ignored the start button: the Stop is engaged; release it first")]
            return self._set_mode(not self.auto, "button", now_ns)
        raise TypeError(f"not an edge input: {item!r}")

    def on_message(self, name: str, payload, now_ns: int, role: str | None = None) -> list:
        """`role`: who put it, as the router marked it (the secure config: cfg.source_roles)."""
        if name not in INPUTS:
            raise ValueError(f"the edge takes no '{name}' messages; it takes {', '.join(INPUTS)}")
        try:
            msg = messages.parse(name, payload)
        except MessageError as exc:
            self.dropped += 1
            self.errors[f"{name}.refused.{exc.code}"] += 1
            line = self.refusals.refuse(name, exc.code, str(exc), now_ns)
            return [Log("warning", line)] if line else []
        why = refusal(name, role, msg["source"]) if self.cfg.source_roles else None
        if why is not None:
            self.dropped += 1
            self.errors[f"{name}.refused.{why}"] += 1
            if why == "role":
                text = (f"put by {'the ' + role if role else 'no role'}: only {' and '.join(PUTTERS[name])} may put "
                        f"{name} (source {msg['source']!r})")
            else:
                text = (f"source {msg['source']!r} from the {role}: its programs send "
                        f"{', '.join(ROLE_SOURCES[role])} (on {name}, the roles allowed may claim "
                        f"{', '.join(sorted(allowed_sources(name)))})")
            line = self.refusals.refuse(name, why, text, now_ns)
            return [Log("warning", line)] if line else []
        if name == "cmd_stop":
            return self._on_stop(msg["engaged"], msg["source"], now_ns)
        if self.stopped and (name in MOVING_COMMANDS or (name == "mode_set" and msg["auto"])):
            self.dropped += 1
            self.errors[f"{name}.stopped"] += 1
            return self._log_once(("stopped", name, msg["source"]), "warning",
                                  f"ignored {name} from {msg['source']}: the Stop is engaged; release it first")
        if name == "mode_set":
            return self._set_mode(msg["auto"], msg["source"], now_ns)
        commander = COMMANDER[self.auto]
        if msg["source"] != commander:
            self.dropped += 1
            self.errors[f"{name}.wrong_mode"] += 1
            mode = "auto" if self.auto else "manual"
            return self._log_once(("mode", name, msg["source"], self.auto), "warning",
                                  f"dropped {name} from {msg['source']}: in {mode} mode only the {commander} commands")
        if name == "cmd_walk":
            self.walk = (msg["x"], msg["y"], msg["rotation"])
            self.walk_source = msg["source"]
            self.last_walk_ns = now_ns
            if messages.walk_frame(*self.walk, self.auto) != self._sent_walk:
                self.walk_dirty = True
            if self.halted and self.moving:
                self.halted = False
                self.mode_reason = f"walking again on commands from the {msg['source']}"
                return self._mode_out(now_ns)
        elif name == "cmd_servo_speed":
            self.speed_pending = msg["speed"]
            if not self.auto:
                self.manual_speed = msg["speed"]
        else:
            self.neutral_pending = True
            self._stop()
        return []

    def _on_stop(self, engaged: bool, source: str, now_ns: int) -> list:
        """Engage: the stop frame goes out before any other job (again if engaged already), the
        mode becomes manual, walks are ignored. Release: the robot stays still, in manual mode."""
        if engaged:
            # in manual form (auto 0): the motor unit ends a strict rotation of auto mode on it too
            self.stop_first = messages.walk_frame(*ZERO, False)
            self.neutral_pending = False
            self._stop()
            again = " (already engaged)" if self.stopped else ""
            if self.auto:
                self._manual_speed_back()
            self.stopped, self.auto, self.walk_source, self.halted = True, False, None, False
            self.mode_reason = f"Stop engaged by the {source}{again}: robot stopped, manual mode, walk commands ignored until released"
            return self._mode_out(now_ns) + [Log("warning", self.mode_reason)]
        if not self.stopped:
            self.mode_reason = f"the {source} released the Stop, which was not engaged"
            return self._mode_out(now_ns)
        self.stopped = False
        self.mode_reason = f"Stop released by the {source}: manual mode, standing still until a command"
        return self._mode_out(now_ns) + [Log("info", self.mode_reason)]

    def _set_mode(self, auto: bool, source: str, now_ns: int) -> list:
        asked = "auto" if auto else "manual"
        if auto == self.auto:
            self.mode_reason = f"{source} asked for {asked}, already in force"
            return self._mode_out(now_ns)
        self.stop_first = messages.walk_frame(*ZERO, self.auto)
        self._stop()
        if not auto:
            self._manual_speed_back()
        self.auto = auto
        self.walk_source = None
        self.halted = False
        self.mode_reason = f"{source} asked for {asked}; robot stopped first"
        return self._mode_out(now_ns) + [Log("info", f"mode {asked} ({source}); robot stopped first")]

    def on_tls_client(self, c: TlsClient) -> list:
        """Zenoh tells the edge who connects (the certificate's common name, per link), not who sent
        a sample, nor what its access control dropped: a client with no subject is counted here
        (acl.no_subject: revoked, or issued after the edge started), the rest is logged."""
        if not c.connected:
            return [Log("info", f"TLS client '{c.cn}' ({c.role or 'no role'}) left")]
        if c.role is None:
            self.errors["acl.no_subject"] += 1
            return [Log("warning", f"TLS client '{c.cn}' connected from {c.address}: its certificate is signed by this "
                                   "robot's CA but has no role in the access control (revoked?): it gets nothing")]
        self.errors[f"acl.connected.{c.role}"] += 1
        return [Log("info", f"TLS client '{c.cn}' connected from {c.address} as {c.role}")]

    def on_liveliness(self, key: str, alive: bool, now_ns: int) -> list:
        parts = key.split("/")
        if len(parts) != 5 or parts[:3] != ["hex", self.cfg.robot, "alive"]:
            return self._log_once(("liveliness", key), "warning", f"ignored liveliness key {key}: not hex/<r>/alive/<role>/<id>")
        role, node = parts[3], parts[4]
        ids = self.alive.setdefault(role, set())
        if alive:
            ids.add(node)
            return []
        ids.discard(node)
        if ids or role != self.walk_source or not self._in_motion():
            return []
        self._halt()
        self.errors["liveliness_stop"] += 1
        self.mode_reason = f"stopped: the {role} node '{node}' went away (liveliness token gone)"
        return self._mode_out(now_ns) + [Log("warning", self.mode_reason)]

    # ---- time ----------------------------------------------------------------------------------
    def tick(self, now_ns: int, link_stats: dict[str, LinkStats]) -> list:
        outs = []
        if self._stats_at is None:
            self._stats_at = now_ns
            self._prev_bus_s = {u: s.bus_s for u, s in link_stats.items()}
            outs += self._mode_out(now_ns)
        if self._deadman_due(now_ns):
            src = self.walk_source
            self._halt()
            self.errors["deadman_stop"] += 1
            self.mode_reason = f"deadman: no walk command from the {src} for {self.cfg.deadman_ms} ms; robot stopped"
            outs += self._mode_out(now_ns) + [Log("warning", self.mode_reason)]
        if now_ns - self._stats_at >= self.cfg.stats_period_ms * 1_000_000:
            outs += self._stats(now_ns, link_stats) + self._mode_out(now_ns)
        return outs

    def _stats(self, now_ns: int, link_stats: dict[str, LinkStats]) -> list:
        window = (now_ns - self._stats_at) / 1e9
        errors = Counter(self.errors)
        poll_hz, bus_use = {}, {}
        for unit, s in sorted(link_stats.items()):
            bus_use[unit] = min(1.0, max(0.0, (s.bus_s - self._prev_bus_s.get(unit, 0.0)) / window))
            poll_hz[unit] = self._polls[unit] / window
            for cause, n in s.errors.items():
                errors[f"{unit}.{cause}"] += n
        body = {
            "frames": sum(s.frames for s in link_stats.values()),
            "parity_failures": sum(s.parity_failures for s in link_stats.values()),
            "fails": sum(s.fails for s in link_stats.values()),
            "retries": sum(s.retries for s in link_stats.values()),
            "dropped_commands": self.dropped, "poll_hz": poll_hz, "bus_use": bus_use,
            "errors": dict(sorted(errors.items())),
        }
        self._stats_at = now_ns
        self._prev_bus_s = {u: s.bus_s for u, s in link_stats.items()}
        self._polls.clear()
        return self._publish("edge_stats", body, now_ns)

    def next_tick_ns(self) -> int:
        """When tick() next has something to do (deadman or stats), for a runner that idles."""
        t = (self._stats_at or 0) + self.cfg.stats_period_ms * 1_000_000
        if self._in_motion() and self.last_walk_ns is not None and not self.halted:
            t = min(t, self.last_walk_ns + self.cfg.deadman_ms * 1_000_000)
        return t

    # ---- jobs ----------------------------------------------------------------------------------
    def next_job(self, unit: str, now_ns: int) -> Job | None:
        if unit == "motor":
            return self._motor_job(now_ns)
        if unit == "sensor":
            for kind in SENSOR_POLLS:
                if 0 <= self._due[kind] <= now_ns:
                    return Job.request(kind, by_name(kind).id)
            return None
        raise ValueError(f"unknown unit '{unit}': the units are {', '.join(UNITS)}")

    def _motor_job(self, now_ns: int) -> Job | None:
        if self.stop_first is not None:
            return Job("stop", self.stop_first)
        if self.neutral_pending:
            return Job("neutral", messages.neutral_frame())
        if self.walk_dirty:
            return Job("walk", messages.walk_frame(*self.walk, self.auto))
        if self.speed_pending is not None:
            return Job("servo_speed", messages.speed_frame(self.speed_pending))
        if self.walk_sent_ns is None or now_ns - self.walk_sent_ns >= self.cfg.keepalive_ms * 1_000_000:
            return Job("keepalive", messages.walk_frame(*self.walk, self.auto))
        for kind in MOTOR_POLLS:
            due = self._poll_due(kind)
            if 0 <= due <= now_ns:
                if kind == "busy_rotating":  # to the grid's slot just passed (not one behind it)
                    period = self._period[kind]
                    due += (now_ns - due) // period * period
                    self._busy_slot += (due - self._due[kind]) // period
                    self._due[kind] = due
                return Job.request(kind, by_name(kind).id)
        return None

    def _poll_due(self, kind: str) -> int:
        """When a motor poll is next due (-1: never). The busy flag's: its grid's next slot while a
        strict rotation may be under way, else the grid's next idle slot."""
        due = self._due[kind]
        if kind != "busy_rotating" or due < 0 or (self.auto and (self.busy or self._busy_watch > 0)):
            return due
        return due + (-self._busy_slot % self._busy_every) * self._period[kind]

    def command_waiting(self) -> bool:
        """A command for the motor unit is waiting (stop, neutral, a changed walk, a speed): what
        the runner pre-empts a sensor poll for. Keep-alives and polls are not commands."""
        return (self.stop_first is not None or self.neutral_pending or self.walk_dirty
                or self.speed_pending is not None)

    def next_due_ns(self, unit: str) -> int | None:
        """The earliest time next_job(unit) will have a job (None: only when an input comes)."""
        if unit == "motor":
            if self.command_waiting():
                return 0
            times = [0 if self.walk_sent_ns is None else self.walk_sent_ns + self.cfg.keepalive_ms * 1_000_000]
            times += [self._poll_due(k) for k in MOTOR_POLLS if self._due[k] >= 0]
        else:
            times = [self._due[k] for k in SENSOR_POLLS if self._due[k] >= 0]
        return min(times) if times else None

    def on_result(self, unit: str, res: Result, now_ns: int) -> list:
        outs = [p for fr in res.frames
                for p in self._publish("spi_frame", messages.spi_frame(fr), fr.stamp_ns, unit=fr.unit)]
        job = res.job
        if not res.ok:
            outs += self._log_once((unit, job.kind, res.cause), "warning", f"{res.detail} (retrying; logged once)")
            if job.reply_id is not None:
                self._poll_failures[job.kind] += 1
                if self._poll_failures[job.kind] > self.cfg.retries:
                    self.errors[f"{unit}.{job.kind}.gave_up"] += 1
                    self._poll_failures[job.kind] = 0
                    self._schedule(job.kind, now_ns)
            return outs
        if job.kind == "stop":
            if job.frame == self.stop_first:
                self.stop_first = None
        elif job.kind == "neutral":
            self.neutral_pending = False
        elif job.kind in ("walk", "keepalive"):
            self._sent_walk = job.frame
            self.walk_sent_ns = now_ns
            if messages.starts_strict_rotation(job.frame):
                self._busy_watch = self.cfg.busy_watch_polls
            if job.frame == messages.walk_frame(*self.walk, self.auto):
                self.walk_dirty = False
        elif job.kind == "servo_speed":
            if job.frame == messages.speed_frame(self.speed_pending):
                self.speed_pending = None
        else:
            self._poll_failures[job.kind] = 0
            self._polls[unit] += 1
            outs += self._on_reply(job.kind, res.values, now_ns)
        return outs

    def _schedule(self, kind: str, now_ns: int) -> None:
        period = self._period[kind]
        self._due[kind] = now_ns if period is None else self._due[kind] + period
        if self._due[kind] < now_ns - (period or 0):  # fell behind (a stall): do not catch up in a burst
            self._due[kind] = now_ns

    def _on_reply(self, kind: str, v: dict, now_ns: int) -> list:
        self._schedule(kind, now_ns)
        if kind == "sensor_data":
            return self._publish("sensor_ranges", messages.sensor_ranges(v), now_ns)
        if kind == "corridor_data":
            return self._publish("sensor_corridor", messages.sensor_corridor(v), now_ns)
        if kind == "servo_status":
            self.servo = messages.servo_status(v)
            return []
        if kind == "debug_string":
            if not v["text"]:
                return []
            self._due[kind] = now_ns  # more may be waiting in the unit's ring buffer
            return self._publish("motor_debug", messages.motor_debug(v), now_ns)
        self.busy = v["busy"]
        self._busy_slot += 1
        self._busy_watch = 0 if self.busy else max(0, self._busy_watch - 1)
        return self._publish("motor_status", {"busy_rotating": self.busy, "servo_status": self.servo}, now_ns)
