"""Edge settings: defaults from schemas/robot.json ("edge") and messages.json, overridable per run."""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

from hexwire import schemas

UNITS = ("sensor", "motor")
PROTOCOLS = ("v2", "2016")


@dataclass(frozen=True)
class EdgeConfig:
    robot: str
    spi_hz: int
    deadman_ms: int
    walk_max_age_ms: int  # a walk from data older than this (or the deadman) is refused (arbiter.py, robot.json edge)
    sensor_hz: float
    corridor_hz: float
    busy_hz: float
    busy_idle_hz: float  # the busy flag's rate while no strict rotation can be under way
    servo_status_hz: float
    debug_hz: float
    busy_watch_polls: int  # busy polls at busy_hz after a rotation frame, before the flag is seen to rise
    keepalive_ms: int
    retries: int
    retry_backoff_ms: int
    retry_backoff_max_ms: int
    stats_period_ms: int
    slave_stale_ms: int
    protocol: str  # "v2" (frames with a CRC, negotiated per unit) or "2016" (the 2016 frames as they were)
    # under the secure config (zenoh access control on): a command's source must be one that a
    # role allowed to put its key may claim (hexwire/roles.py), else it is refused (source_role)
    source_roles: bool = False
    # a command that comes while a poll runs goes out before the next transaction (robot.json
    # edge.preempt, on; `hexwire edge --no-preempt` for the old way, bench/bench_walk.py)
    preempt: bool = False
    # the poll rates above come from robot.json edge.poll_schedules[poll_schedule]
    poll_schedule: str = "units"

    @classmethod
    def defaults(cls, **overrides) -> "EdgeConfig":
        e = schemas.robot()["edge"]
        proto = schemas.load("messages.json")["protocol"]
        base = {f.name: e[f.name] for f in fields(cls) if f.name in e}
        base.update(poll_rates(overrides.pop("poll_schedule", None) or e["poll_schedule"]))
        base.update(robot=schemas.load("keys.json")["default_robot"], spi_hz=proto["default_spi_hz"],
                    slave_stale_ms=proto["slave_stale_ms"])
        cfg = cls(**base)
        return cfg.with_(**overrides)

    def with_(self, **overrides) -> "EdgeConfig":
        """A copy with the given settings (None: keep); a poll_schedule brings its rates, unless a
        rate is given too."""
        overrides = {k: v for k, v in overrides.items() if v is not None}
        if "poll_schedule" in overrides:
            overrides = {**poll_rates(overrides["poll_schedule"]), **overrides}
        cfg = replace(self, **overrides)
        cfg.check()
        return cfg

    def check(self) -> None:
        """Raise ValueError naming the setting that cannot work."""
        schemas.key("mode", self.robot)  # raises on a bad robot id
        if not 1000 <= self.spi_hz <= 32_000_000:
            raise ValueError(f"spi_hz {self.spi_hz}: the SPI clock must be 1000..32000000 Hz")
        for unit, cap in spi_caps().items():
            if self.spi_hz > cap:
                raise ValueError(f"spi_hz {self.spi_hz}: above the {unit} unit's SPI cap of {cap} Hz, the highest clock "
                                 f"at which its SPI interrupt loads the next byte within half an SCK period "
                                 f"(robot.json spi.max_hz, measured by bench/bench_hil.py)")
        if self.deadman_ms <= 0:
            raise ValueError(f"deadman_ms {self.deadman_ms}: must be positive")
        if self.walk_max_age_ms <= 0:
            raise ValueError(f"walk_max_age_ms {self.walk_max_age_ms}: must be positive")
        for name in ("sensor_hz", "corridor_hz", "busy_hz", "busy_idle_hz", "servo_status_hz", "debug_hz"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} {getattr(self, name)}: a rate cannot be negative")
        if self.busy_hz > 0 and not 0 < self.busy_idle_hz <= self.busy_hz:
            raise ValueError(f"busy_idle_hz {self.busy_idle_hz}: must be above 0 and at most busy_hz {self.busy_hz}")
        if self.busy_watch_polls < 1:
            raise ValueError(f"busy_watch_polls {self.busy_watch_polls}: must be at least 1")
        if self.keepalive_ms <= 0 or self.keepalive_ms >= self.deadman_ms:
            raise ValueError(f"keepalive_ms {self.keepalive_ms}: must be positive and shorter than deadman_ms "
                             f"{self.deadman_ms}")
        if self.retries < 0:
            raise ValueError(f"retries {self.retries}: cannot be negative")
        if self.retry_backoff_ms <= self.slave_stale_ms:
            raise ValueError(f"retry_backoff_ms {self.retry_backoff_ms}: must exceed the slave's stale timeout of "
                             f"{self.slave_stale_ms} ms, or a retry can meet a slave that is still out of step")
        if self.retry_backoff_max_ms < self.retry_backoff_ms:
            raise ValueError(f"retry_backoff_max_ms {self.retry_backoff_max_ms}: below retry_backoff_ms")
        if self.protocol not in PROTOCOLS:
            raise ValueError(f"protocol {self.protocol!r}: must be one of {', '.join(PROTOCOLS)}")
        if self.stats_period_ms <= 0:
            raise ValueError(f"stats_period_ms {self.stats_period_ms}: must be positive")


def poll_schedules() -> dict[str, dict[str, float]]:
    """robot.json edge.poll_schedules: each schedule's poll rates in Hz, by name."""
    return {k: v for k, v in schemas.robot()["edge"]["poll_schedules"].items() if not k.startswith("$")}


def poll_rates(name: str) -> dict:
    """The poll rates of schedule `name` and the name, as EdgeConfig fields."""
    schedules = poll_schedules()
    if name not in schedules:
        raise ValueError(f"poll schedule {name!r}: robot.json edge.poll_schedules has {', '.join(schedules)}")
    return {**schedules[name], "poll_schedule": name}


def spi_caps() -> dict[str, int]:
    """The highest SPI clock each unit keeps up with, in Hz (robot.json spi.max_hz), in UNITS order."""
    caps = schemas.robot()["spi"]["max_hz"]
    return {unit: int(caps[unit]) for unit in UNITS}
