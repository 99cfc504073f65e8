"""The edge's decision core: pure, deterministic, time as an input.

It is the poll scheduler of both units and the publisher of what they answer, around the
arbitration (arbiter.py: the mode, the Stop latch, the deadman, freshness, the servo speed and the
commands owed to the motor unit), which it asks first for the motor unit's next job. Inputs are
zenoh messages, liveliness changes, button presses and the results of SPI transactions; outputs
are zenoh messages to publish and log lines. It never touches a bus or a socket: the runner asks
it for the next job of each unit and hands back the result."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

from hexwire import schemas
from hexwire.frame import by_name
from hexwire.schemas import MessageError

from . import messages
from .arbiter import INPUTS, MODE, Arbiter, Log
from .config import UNITS, EdgeConfig
from .transactions import Job, LinkStats, Result

MOTOR_POLLS = ("busy_rotating", "servo_status", "debug_string")
SENSOR_POLLS = ("corridor_data", "sensor_data")
__all__ = ["INPUTS", "ButtonPress", "EdgeCore", "LinkChange", "Liveliness", "Log", "Message", "Publish", "TlsClient"]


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
class LinkChange:
    """A zenoh link of the edge's session (not a client's TLS link: TlsClient) opened or closed."""

    connected: bool
    address: str = ""


@dataclass(frozen=True)
class ButtonPress:
    """The start button (physical pin 37): toggle the mode."""


@dataclass(frozen=True)
class Publish:
    key: str
    payload: dict


def _period_ns(hz: float) -> int | None:
    return None if hz <= 0 else int(1e9 / hz)


class EdgeCore:
    def __init__(self, cfg: EdgeConfig):
        self.cfg = cfg
        self.errors: Counter = Counter()
        self.arbiter = Arbiter(cfg, self.errors)
        self.servo: dict | None = None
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

    # the arbitration's state, as the runner and the tests read it
    @property
    def auto(self) -> bool:
        return self.arbiter.auto

    @property
    def stopped(self) -> bool:
        return self.arbiter.stopped

    @property
    def dropped(self) -> int:
        return self.arbiter.dropped

    @property
    def busy(self) -> bool | None:
        return self.arbiter.busy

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
        return self._publish("mode", self.arbiter.mode_body(), now_ns)

    def _expand(self, outs: list, now_ns: int) -> list:
        """The arbiter's outputs as the edge's: `mode` published where it changed."""
        return [p for o in outs for p in (self._mode_out(now_ns) if o is MODE else [o])]

    # ---- inputs ------------------------------------------------------------------------------
    def on_input(self, item, now_ns: int) -> list:
        if isinstance(item, Message):
            return self.on_message(item.name, item.payload, now_ns, item.role)
        if isinstance(item, Liveliness):
            return self._expand(self.arbiter.on_liveliness(item.key, item.alive, now_ns), now_ns)
        if isinstance(item, TlsClient):
            return self.on_tls_client(item)
        if isinstance(item, LinkChange):
            self.errors["link.opened" if item.connected else "link.closed"] += 1
            return []
        if isinstance(item, ButtonPress):
            return self._expand(self.arbiter.on_button(now_ns), now_ns)
        raise TypeError(f"not an edge input: {item!r}")

    def on_message(self, name: str, payload, now_ns: int, role: str | None = None) -> list:
        """`role`: who put it, as the router marked it (the secure config: cfg.source_roles)."""
        return self._expand(self.arbiter.on_message(name, payload, now_ns, role), now_ns)

    def on_tls_client(self, c: TlsClient) -> list:
        """Zenoh tells the edge who connects (the certificate's common name, per link), not who sent
        a sample, nor what its access control dropped: a client with no subject is counted here
        (acl.no_subject: revoked, or issued after the edge started), the rest is logged. Every
        link that opens or closes is counted (link.opened, link.closed: a WiFi that drops shows), as
        every other link of the edge's session is (LinkChange)."""
        if not c.connected:
            self.errors["link.closed"] += 1
            return [Log("info", f"TLS client '{c.cn}' ({c.role or 'no role'}) left")]
        self.errors["link.opened"] += 1
        if c.role is None:
            self.errors["acl.no_subject"] += 1
            return [Log("warning", f"TLS client '{c.cn}' connected from {c.address}: its certificate is signed by this "
                                   "robot's CA but has no role in the access control (revoked?): it gets nothing")]
        self.errors[f"acl.connected.{c.role}"] += 1
        return [Log("info", f"TLS client '{c.cn}' connected from {c.address} as {c.role}")]

    # ---- time ----------------------------------------------------------------------------------
    def tick(self, now_ns: int, link_stats: dict[str, LinkStats]) -> list:
        outs = []
        if self._stats_at is None:
            self._stats_at = now_ns
            self._prev_bus_s = {u: s.bus_s for u, s in link_stats.items()}
            outs += self._mode_out(now_ns)
        outs += self._expand(self.arbiter.tick(now_ns), now_ns)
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
        ages = self.arbiter.take_ages()
        if ages is not None:
            body["walk_age_ms"] = ages
        self._stats_at = now_ns
        self._prev_bus_s = {u: s.bus_s for u, s in link_stats.items()}
        self._polls.clear()
        return self._publish("edge_stats", body, now_ns)

    def next_tick_ns(self) -> int:
        """When tick() next has something to do (deadman or stats), for a runner that idles."""
        t = (self._stats_at or 0) + self.cfg.stats_period_ms * 1_000_000
        deadline = self.arbiter.next_deadline_ns()
        if deadline is not None:
            t = min(t, deadline)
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
        command = self.arbiter.next_command(now_ns)
        if command is not None:
            return command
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
        """A command for the motor unit is waiting (arbiter.command_waiting): what the runner
        pre-empts a sensor poll for."""
        return self.arbiter.command_waiting()

    def next_due_ns(self, unit: str) -> int | None:
        """The earliest time next_job(unit) will have a job (None: only when an input comes)."""
        if unit == "motor":
            if self.command_waiting():
                return 0
            times = [self.arbiter.keepalive_due_ns()]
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
        if res.switched and unit == "motor":
            self.arbiter.on_motor_reset()
        if job.reply_id is None:  # a command the motor unit ACKed
            outs += self._expand(self.arbiter.on_sent(job, now_ns), now_ns)
            if job.kind in ("walk", "keepalive") and messages.starts_strict_rotation(job.frame):
                self._busy_watch = self.cfg.busy_watch_polls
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
        if kind == "sensor_data":  # the ground ahead with each frame, on the same stamp
            return (self._publish("sensor_ranges", messages.sensor_ranges(v), now_ns)
                    + self._publish("sensor_ground", messages.sensor_ground(v, bool(self.arbiter.gait_in_force)),
                                    now_ns))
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
        self.arbiter.on_busy(v["busy"])
        self._busy_slot += 1
        self._busy_watch = 0 if self.busy else max(0, self._busy_watch - 1)
        return self._publish("motor_status", {"busy_rotating": self.busy, "servo_status": self.servo}, now_ns)
