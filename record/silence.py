"""A recorder that receives nothing says so: a pure watch over the times messages arrive.

Through a robot's router, zenoh's access control drops a subscription wider than the rights it
grants (`hex/<r>/**`) without a word to the subscriber; a robot that is off or out of reach looks
the same. Either way the recorder would write nothing and say nothing, so after SILENCE_S without a
message it names the keys and the likely cause, once per silent spell, and says when messages come
again."""

from __future__ import annotations

SILENCE_S = 5.0


class Silence:
    def __init__(self, keys: str, robot: str, through_config: bool, start_ns: int, after_s: float = SILENCE_S):
        self.keys, self.robot, self.through_config = keys, robot, through_config
        self.after_ns = int(after_s * 1e9)
        self.last_ns = start_ns
        self.ever = False   # any message yet
        self.said = False   # this silent spell reported

    def heard(self, now_ns: int) -> str | None:
        """A message arrived: what to say if it ends a reported silence."""
        gap_s = (now_ns - self.last_ns) / 1e9
        said, self.said, self.ever, self.last_ns = self.said, False, True, now_ns
        return f"receiving again after {gap_s:.1f} s of silence" if said else None

    def check(self, now_ns: int) -> str | None:
        """What to say, once, when nothing has arrived for the silence bound."""
        if self.said or now_ns - self.last_ns < self.after_ns:
            return None
        self.said = True
        s = f"{self.after_ns / 1e9:g} s"
        if self.ever:
            return f"nothing received on {self.keys} for {s} (is the link to the robot down?); still recording"
        if self.through_config:
            return (f"nothing received on {self.keys} in {s}: is robot {self.robot} up and reachable? Through a "
                    f"robot's router the access control grants hex/<r>/** only, and zenoh drops a subscription "
                    f"outside it without a word: give the robot's id with --robot (now {self.robot}), or --keys "
                    f"'hex/<r>/**'")
        return (f"nothing received on {self.keys} in {s}: is anything publishing on this machine's loopback hub? "
                "(a robot elsewhere needs --zenoh-config)")
