"""What the rig does to the link, through one toxiproxy proxy: a standing profile (latency with
jitter each way) and the faults, each begun and ended by the caller:

| fault | how |
|---|---|
| `bandwidth` | 1 Mbit/s each way (a `bandwidth` toxic of 125 KB/s per direction) for 10 s |
| `stall3`, `stall15` | every byte held for 3 s or 15 s, none lost: a `latency` toxic of an hour each way, removed at the end, which lets what it holds go in order (toxiproxy.py); 15 s is past the lease `hexwire keys` sets (keys/zconfigs.py LEASE_MS, 5 s) |
| `reset8` | the proxy disabled: every connection through it closes at once and new ones are refused for 8 s |

Each direction's chain holds three toxics from the start, changed in place and never removed: the
profile's latency, the stall's latency (0 when no stall) and the bandwidth (open when no limit), so a
fault adds to the profile, which stands through it. Toxiproxy v2.11.0 flushes a removed toxic's
queue with a 5 s wait per chunk and no reader once a connection through it has died (a lease
expired in the stall), which held its API for minutes; an update lets the held chunk go, and the
toxic, now 0, passes the rest at once."""

from __future__ import annotations

from dataclasses import dataclass

from hexwire.keys.zconfigs import LEASE_MS

from .toxiproxy import Proxy

STREAMS = ("upstream", "downstream")
STALL_HOLD_MS = 3_600_000  # longer than any stall; the toxic is set back to 0 at the stall's end
# no limit: bandwidth's rate 0 is not "off" in v2.11.0 (it splits each chunk into empty pieces, one
# every 100 ms, for ever), so the standing toxic passes a rate no link reaches
RATE_OPEN_KB_S = 10**9

# name -> (latency ms, jitter ms) each way
PROFILES = {"none": (0, 0), "wifi": (40, 25), "congested": (150, 100)}


@dataclass(frozen=True)
class Fault:
    name: str
    kind: str          # "bandwidth", "stall" or "reset"
    seconds: float
    kbit_s: int = 0    # bandwidth only
    what: str = ""


FAULTS = {f.name: f for f in (
    Fault("bandwidth", "bandwidth", 10.0, kbit_s=1000, what="1 Mbit/s each way for 10 s"),
    Fault("stall3", "stall", 3.0, what="a 3 s stall, every byte held"),
    Fault("stall15", "stall", 15.0, what=f"a 15 s stall, past zenoh's {LEASE_MS / 1000:g} s lease"),
    Fault("reset8", "reset", 8.0, what="a reset, then connections refused for 8 s"),
)}


def profile(name: str) -> tuple[int, int]:
    if name not in PROFILES:
        raise ValueError(f"link profile {name!r}: one of {', '.join(PROFILES)}")
    return PROFILES[name]


class Link:
    """The proxy between the laptop side and the robot side, with its profile and faults."""

    def __init__(self, proxy: Proxy, latency_ms: int = 0, jitter_ms: int = 0):
        self.proxy = proxy
        self.active: Fault | None = None
        _check_profile(latency_ms, jitter_ms)
        for stream in STREAMS:
            proxy.add_toxic(f"profile_{stream}", "latency", stream, latency=latency_ms, jitter=jitter_ms)
            proxy.add_toxic(f"stall_{stream}", "latency", stream, latency=0, jitter=0)
            proxy.add_toxic(f"rate_{stream}", "bandwidth", stream, rate=RATE_OPEN_KB_S)

    def set_profile(self, latency_ms: int, jitter_ms: int) -> None:
        _check_profile(latency_ms, jitter_ms)
        for stream in STREAMS:
            self.proxy.update_toxic(f"profile_{stream}", latency=latency_ms, jitter=jitter_ms)

    def begin(self, fault: Fault) -> None:
        if self.active is not None:
            raise RuntimeError(f"fault {self.active.name} is still on")
        if fault.kind == "bandwidth":
            for stream in STREAMS:
                self.proxy.update_toxic(f"rate_{stream}", rate=fault.kbit_s // 8)  # KB/s
        elif fault.kind == "stall":
            for stream in STREAMS:
                self.proxy.update_toxic(f"stall_{stream}", latency=STALL_HOLD_MS, jitter=0)
        elif fault.kind == "reset":
            self.proxy.set_enabled(False)
        else:
            raise ValueError(f"fault kind {fault.kind!r}")
        self.active = fault

    def end(self) -> None:
        fault, self.active = self.active, None
        if fault is None:
            return
        if fault.kind == "reset":
            self.proxy.set_enabled(True)
        elif fault.kind == "bandwidth":
            for stream in STREAMS:
                self.proxy.update_toxic(f"rate_{stream}", rate=RATE_OPEN_KB_S)
        else:
            for stream in STREAMS:
                self.proxy.update_toxic(f"stall_{stream}", latency=0, jitter=0)


def _check_profile(latency_ms: int, jitter_ms: int) -> None:
    if latency_ms < 0 or jitter_ms < 0 or jitter_ms > latency_ms:
        raise ValueError(f"latency {latency_ms} +- {jitter_ms} ms: both >= 0 and the jitter at most the latency")
