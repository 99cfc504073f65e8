"""The edge's arbitration: one state machine for who may move the robot, and how.

It holds the mode (auto: the brain commands; manual: the console), the Stop latch, the deadman,
the freshness of walk commands, the ownership of the servo speed, and the commands still owed to
the motor unit. Inputs are parsed commands with the role the router marked them with, liveliness
changes, the start button and the clock; outputs are Log lines and ModeChanged (publish `mode`),
and the motor commands the poll scheduler (core.py) asks for with next_command(). It never
touches a bus, a socket or a clock.

The rules, each one tested in tests/test_edge_arbiter.py:
- A walk moves the robot only when it comes from the commander of the mode, the Stop is released,
  and it is fresh. Its stamp_ns is the edge's own clock carried across (the brain stamps a walk
  with the sensor frame it was computed from; the console with the newest edge stamp it has seen,
  moved on by its own clock), so its age here is the whole loop: sensor frame out, decision, walk
  back. Up to two sensor periods old (full_authority_ns) it is executed as it is. Older, its
  speeds are scaled by full_authority / age, so the robot covers no more ground on a reading it
  has not seen than it would on one two periods old, and the regulation's gain times its delay
  stays what it is on the Pi (a loop that closes across a congested WiFi slows down instead of
  weaving into the walls). A strict rotation (an angle, not a speed) is never scaled. A walk older
  than cfg.walk_max_age_ms or the deadman (no command keeps the robot walking longer) or stamped
  ahead of the edge's clock is refused and counted; it neither refreshes the deadman nor ends a
  halt, so a burst of old walks after a stall moves nothing.
- The deadman: no fresh walk for cfg.deadman_ms while the robot moves (or carries out a strict
  rotation), or the commander's last liveliness token gone, stops the robot, in either mode.
- The Stop: any role may engage it, in any mode. Only an operator releases it (source console,
  cli or button, the start button on the Pi itself); the brain's release is refused and counted.
- The servo speed belongs to the commander of the mode; leaving auto gives the operator's back.
- The obstacle gait follows a walk's rules (the commander of the mode, the Stop released, fresh by
  the same bounds) and holds until the commander in charge changes it: a mode change and the Stop
  leave it as it is (the Stop holds back motion; while it is engaged the gait cannot change
  either). It is sent when the gait asked for differs from the one the motor unit last ACKed, and
  `mode` reports that one. An edge start sends "off" (the unit may hold an older edge's gait); a
  motor unit seen to reset (it switched to v2 form again) gets the gait asked for again.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

from hexwire import schemas
from hexwire.refusals import Refusals
from hexwire.roles import PUTTERS, ROLE_SOURCES, allowed_sources, refusal
from hexwire.schemas import MessageError

from . import messages
from .config import EdgeConfig
from .transactions import Job

COMMANDS = ("cmd_walk", "cmd_neutral", "cmd_servo_speed", "cmd_obstacle_gait")
INPUTS = COMMANDS + ("mode_set", "cmd_stop")
HELD_BY_STOP = ("cmd_walk", "cmd_neutral", "cmd_obstacle_gait")  # what the Stop latch holds back
COMMANDER = {True: "brain", False: "console"}
RELEASERS = ROLE_SOURCES["operator"]           # the sources that may release the Stop
ZERO = (0.0, 0.0, 0.0)
_STOP_FRAME = messages.walk_frame(*ZERO, False)
MS = 1_000_000


@dataclass(frozen=True)
class Log:
    level: str  # "info" | "warning"
    text: str


@dataclass(frozen=True)
class ModeChanged:
    """The mode in force (or its reason) changed: publish `mode`."""


MODE = ModeChanged()


class Arbiter:
    def __init__(self, cfg: EdgeConfig, errors: Counter | None = None):
        """`errors`: the counter edge/stats publishes (shared with the poll scheduler)."""
        self.cfg = cfg
        self.errors: Counter = Counter() if errors is None else errors
        self.dropped = 0
        self.refusals = Refusals()
        self._logged: set = set()
        self.auto = False
        self.reason = "start: manual until asked"
        self.stopped = False                   # the Stop latch
        self.halted = False                    # the deadman or a lost commander stopped the robot
        self.walk = ZERO
        self.walk_source: str | None = None
        self.last_walk_ns: int | None = None   # the last fresh walk taken
        self.ages_ns: list[int] = []           # the ages of the walks taken since take_ages()
        self.slowed = 0                        # walks scaled down for their age, since start
        self.walk_dirty = True                 # the motor unit has not yet got self.walk
        self.walk_sent_ns: int | None = None
        self._sent_walk: bytes | None = None   # the walk frame the motor unit last ACKed
        self._sent_gait: bytes | None = None   # the obstacle gait frame the motor unit last ACKed
        self.stop_first: bytes | None = None   # the stop owed before anything else after a mode change
        self.speed_pending: int | None = None
        # The motor unit starts at robot.json's default; the operator's speed holds in manual mode,
        # the brain's in auto, and leaving auto gives the operator's back.
        self.manual_speed = int(schemas.robot()["motor"]["servo_speed"]["default"])
        self.speed = self.manual_speed         # the speed the motor unit has (or is being sent)
        self.neutral_pending = False
        self.gait = False                      # the obstacle gait asked for (off at start)
        self.gait_in_force: bool | None = None  # what the motor unit last ACKed of it (None: not known)
        self.gait_dirty = True                 # the motor unit has not ACKed self.gait: the start sends "off"
        self.busy: bool | None = None          # the motor unit's busy flag, as last polled
        self.alive: dict[str, set[str]] = {}

    # ---- what is in force ------------------------------------------------------------------
    @property
    def moving(self) -> bool:
        """A walk that the motor unit would carry out: not all axes zero once in whole hundredths."""
        return messages.walk_frame(*self.walk, False) != _STOP_FRAME

    @property
    def rotating(self) -> bool:
        """A strict rotation of auto mode under way (the brain waits it out with zero walks, so it
        is not `moving`)."""
        return self.auto and self.busy is True

    def in_motion(self) -> bool:
        return self.moving or self.rotating

    def mode_body(self) -> dict:
        body = {"auto": self.auto, "stopped": self.stopped, "reason": self.reason, "servo_speed": self.speed}
        if self.gait_in_force is not None:
            body["obstacle_gait"] = self.gait_in_force
        return body

    # ---- inputs ----------------------------------------------------------------------------
    def on_message(self, name: str, payload, now_ns: int, role: str | None = None) -> list:
        """A message on one of the edge's input keys; `role`: who put it, as the router marked it
        (the secure config: cfg.source_roles)."""
        if name not in INPUTS:
            raise ValueError(f"the edge takes no '{name}' messages; it takes {', '.join(INPUTS)}")
        try:
            msg = messages.parse(name, payload)
        except MessageError as exc:
            return self._refuse(name, exc.code, str(exc), now_ns)
        why = refusal(name, role, msg["source"]) if self.cfg.source_roles else None
        if why == "role":
            return self._refuse(name, why, f"put by {'the ' + role if role else 'no role'}: only "
                                           f"{' and '.join(PUTTERS[name])} may put {name} (source {msg['source']!r})", now_ns)
        if why is not None:
            return self._refuse(name, why, f"source {msg['source']!r} from the {role}: its programs send "
                                           f"{', '.join(ROLE_SOURCES[role])} (on {name}, the roles allowed may claim "
                                           f"{', '.join(sorted(allowed_sources(name)))})", now_ns)
        if name == "cmd_stop":
            if msg["engaged"]:
                return self._engage(msg["source"], now_ns)
            return self._release(msg["source"], role, now_ns)
        if self.stopped and (name in HELD_BY_STOP or (name == "mode_set" and msg["auto"])):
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
            return self._walk(msg, now_ns)
        if name == "cmd_obstacle_gait":
            return self._obstacle_gait(msg, now_ns)
        if name == "cmd_servo_speed":
            self.speed_pending = self.speed = msg["speed"]
            if not self.auto:
                self.manual_speed = msg["speed"]
            return [MODE]
        self.neutral_pending = True
        self._stop()
        return []

    @property
    def full_authority_ns(self) -> int:
        """How old a walk's data may be and the walk still go out as it is: two sensor periods."""
        return int(2e9 / self.cfg.sensor_hz) if self.cfg.sensor_hz > 0 else 80 * MS

    def _age_refusal(self, name: str, what: str, msg: dict, now_ns: int) -> list | None:
        """The refusal (stale, future) of a command outside a walk's freshness bounds; None within them."""
        age = now_ns - msg["stamp_ns"]
        limit_ms = min(self.cfg.walk_max_age_ms, self.cfg.deadman_ms)
        if -self.full_authority_ns <= age <= limit_ms * MS:
            return None
        when = (f"{age / 1e6:.0f} ms old, older than the {limit_ms} ms a {what} may be" if age > 0 else
                f"stamped {-age / 1e6:.0f} ms ahead of the edge's clock (not the edge's clock carried across)")
        return self._refuse(name, "stale" if age > 0 else "future",
                            f"{what} from the {msg['source']} {when}: not executed", now_ns)

    def _walk(self, msg: dict, now_ns: int) -> list:
        refused = self._age_refusal("cmd_walk", "walk", msg, now_ns)
        if refused is not None:
            return refused
        age = now_ns - msg["stamp_ns"]
        full = self.full_authority_ns
        walk = (msg["x"], msg["y"], msg["rotation"])
        if age > full and not messages.starts_strict_rotation(messages.walk_frame(*walk, self.auto)):
            k = full / age
            walk = tuple(round(v * k, 2) + 0.0 for v in walk)
            self.slowed += 1
        self.walk = walk
        self.walk_source = msg["source"]
        self.last_walk_ns = now_ns
        self.ages_ns.append(max(0, age))
        if messages.walk_frame(*self.walk, self.auto) != self._sent_walk:
            self.walk_dirty = True
        if self.halted and self.moving:
            self.halted = False
            self.reason = f"walking again on commands from the {msg['source']}"
            return [MODE]
        return []

    def _obstacle_gait(self, msg: dict, now_ns: int) -> list:
        """It neither refreshes the deadman nor ends a halt: it moves nothing."""
        refused = self._age_refusal("cmd_obstacle_gait", "obstacle gait command", msg, now_ns)
        if refused is not None:
            return refused
        if msg["engaged"] == self.gait:
            return []
        self.gait = msg["engaged"]
        self.gait_dirty = messages.obstacle_gait_frame(self.gait) != self._sent_gait
        return [Log("info", f"obstacle gait {'on' if self.gait else 'off'} asked by the {msg['source']}")]

    def _refuse(self, name: str, why: str, text: str, now_ns: int) -> list:
        self.dropped += 1
        self.errors[f"{name}.refused.{why}"] += 1
        line = self.refusals.refuse(name, why, text, now_ns)
        return [Log("warning", line)] if line else []

    def _engage(self, source: str, now_ns: int) -> list:
        """The stop frame goes out before any other job (again if engaged already), the mode
        becomes manual, walks are ignored until an operator releases it."""
        # in manual form (auto 0): the motor unit ends a strict rotation of auto mode on it too
        self.stop_first = messages.walk_frame(*ZERO, False)
        self.neutral_pending = False
        self._stop()
        again = " (already engaged)" if self.stopped else ""
        if self.auto:
            self._manual_speed_back()
        self.stopped, self.auto, self.walk_source, self.halted = True, False, None, False
        self.reason = f"Stop engaged by the {source}{again}: robot stopped, manual mode, walk commands ignored until released"
        return [MODE, Log("warning", self.reason)]

    def _release(self, source: str, role: str | None, now_ns: int) -> list:
        """Only an operator releases: the robot then stays still, in manual mode."""
        if source not in RELEASERS or (self.cfg.source_roles and role != "operator"):
            return self._refuse("cmd_stop", "release_not_operator",
                                f"the {source} asked to release the Stop: only an operator releases it (the console, "
                                f"`hexwire stop --release` with an operator certificate, the start button)", now_ns)
        if not self.stopped:
            self.reason = f"the {source} released the Stop, which was not engaged"
            return [MODE]
        self.stopped = False
        self.reason = f"Stop released by the {source}: manual mode, standing still until a command"
        return [MODE, Log("info", self.reason)]

    def on_button(self, now_ns: int) -> list:
        """The start button on the robot: releases an engaged Stop, else toggles the mode."""
        if self.stopped:
            return self._release("button", "operator", now_ns)
        return self._set_mode(not self.auto, "button", now_ns)

    def _set_mode(self, auto: bool, source: str, now_ns: int) -> list:
        asked = "auto" if auto else "manual"
        if auto == self.auto:
            self.reason = f"{source} asked for {asked}, already in force"
            return [MODE]
        self.stop_first = messages.walk_frame(*ZERO, self.auto)
        self._stop()
        if not auto:
            self._manual_speed_back()
        self.auto = auto
        self.walk_source = None
        self.halted = False
        self.reason = f"{source} asked for {asked}; robot stopped first"
        return [MODE, Log("info", f"mode {asked} ({source}); robot stopped first")]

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
        if ids or role != self.walk_source or not self.in_motion():
            return []
        self._halt()
        self.errors["liveliness_stop"] += 1
        self.reason = f"stopped: the {role} node '{node}' went away (liveliness token gone)"
        return [MODE, Log("warning", self.reason)]

    def take_ages(self) -> dict | None:
        """The ages of the walks taken since the last call (edge/stats walk_age_ms), None if none."""
        ages, self.ages_ns = sorted(self.ages_ns), []
        if not ages:
            return None
        return {"n": len(ages), "median": round(ages[len(ages) // 2] / 1e6, 1), "max": round(ages[-1] / 1e6, 1),
                "slowed": self.slowed}

    def on_busy(self, busy: bool) -> None:
        self.busy = busy

    # ---- time --------------------------------------------------------------------------------
    def _deadman_due(self, now_ns: int) -> bool:
        return (self.in_motion() and not self.halted and self.last_walk_ns is not None
                and now_ns - self.last_walk_ns >= self.cfg.deadman_ms * MS)

    def tick(self, now_ns: int) -> list:
        if not self._deadman_due(now_ns):
            return []
        src = self.walk_source
        self._halt()
        self.errors["deadman_stop"] += 1
        self.reason = f"deadman: no fresh walk command from the {src} for {self.cfg.deadman_ms} ms; robot stopped"
        return [MODE, Log("warning", self.reason)]

    def next_deadline_ns(self) -> int | None:
        """When tick() may next stop the robot (None: nothing to time)."""
        if self.in_motion() and self.last_walk_ns is not None and not self.halted:
            return self.last_walk_ns + self.cfg.deadman_ms * MS
        return None

    # ---- the motor unit's commands ---------------------------------------------------------
    def next_command(self, now_ns: int) -> Job | None:
        """The command owed to the motor unit now, stop first; a keep-alive of the walk in force
        when it is due; None when nothing is owed (the scheduler polls then)."""
        if self.stop_first is not None:
            return Job("stop", self.stop_first)
        if self.neutral_pending:
            return Job("neutral", messages.neutral_frame())
        if self.gait_dirty:  # before the walk: a crossing's first step goes with the gait it was asked with
            return Job("obstacle_gait", messages.obstacle_gait_frame(self.gait))
        if self.walk_dirty:
            return Job("walk", messages.walk_frame(*self.walk, self.auto))
        if self.speed_pending is not None:
            return Job("servo_speed", messages.speed_frame(self.speed_pending))
        if now_ns >= self.keepalive_due_ns():
            return Job("keepalive", messages.walk_frame(*self.walk, self.auto))
        return None

    def keepalive_due_ns(self) -> int:
        return 0 if self.walk_sent_ns is None else self.walk_sent_ns + self.cfg.keepalive_ms * MS

    def command_waiting(self) -> bool:
        """A command for the motor unit is waiting (stop, neutral, a changed walk or obstacle gait, a speed): what
        the runner pre-empts a sensor poll for. Keep-alives and polls are not commands."""
        return (self.stop_first is not None or self.neutral_pending or self.walk_dirty or self.gait_dirty
                or self.speed_pending is not None)

    def on_motor_reset(self) -> None:
        """The motor unit switched to v2 form again: it has reset (or a master in 2016 form talked to
        it), so its obstacle gait is not known any more; the gait asked for goes out again."""
        self._sent_gait = None
        self.gait_in_force = None
        self.gait_dirty = True

    def on_sent(self, job: Job, now_ns: int) -> list:
        """The motor unit ACKed `job`; [MODE] when the obstacle gait in force changed with it."""
        if job.kind == "obstacle_gait":
            engaged = job.frame == messages.obstacle_gait_frame(True)
            changed = engaged != self.gait_in_force
            self._sent_gait, self.gait_in_force = job.frame, engaged
            if job.frame == messages.obstacle_gait_frame(self.gait):
                self.gait_dirty = False
            return [MODE, Log("info", f"obstacle gait {'on' if engaged else 'off'} in force")] if changed else []
        if job.kind == "stop":
            if job.frame == self.stop_first:
                self.stop_first = None
        elif job.kind == "neutral":
            self.neutral_pending = False
        elif job.kind in ("walk", "keepalive"):
            self._sent_walk = job.frame
            self.walk_sent_ns = now_ns
            if job.frame == messages.walk_frame(*self.walk, self.auto):
                self.walk_dirty = False
        elif job.kind == "servo_speed":
            if job.frame == messages.speed_frame(self.speed_pending):
                self.speed_pending = None
        return []

    # ---- helpers -----------------------------------------------------------------------------
    def _stop(self) -> None:
        self.walk = ZERO
        self.walk_dirty = True

    def _halt(self) -> None:
        """The commander is gone: stop. A strict rotation ends only on a zero walk in manual form."""
        if self.rotating:
            self.stop_first = messages.walk_frame(*ZERO, False)
        self._stop()
        self.halted = True

    def _manual_speed_back(self) -> None:
        """Leaving auto: the servo speed the operator set (or the default) goes out again, so
        manual driving is as fast as the console says, not as fast as the brain walked."""
        self.speed_pending = self.speed = self.manual_speed

    def _log_once(self, cause, level: str, text: str) -> list:
        if cause in self._logged:
            return []
        self._logged.add(cause)
        return [Log(level, text)]
