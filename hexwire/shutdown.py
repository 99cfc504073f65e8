"""A bounded shutdown for a node's shell: each step of closing named, and the process gone within a
deadline even when one hangs. zenoh's session close can wait on a client still trying to reach its
router (eclipse-zenoh/zenoh#2012, #2675); a node asked to stop must stop, and say which step it
left unfinished rather than hang until systemd kills it."""

from __future__ import annotations

import os
import sys
import threading
from typing import Callable

SHUTDOWN_S = 8.0


def close_all(who: str, steps: list[tuple[str, Callable[[], object]]], deadline_s: float = SHUTDOWN_S) -> None:
    """Run steps in order on a helper thread; if they are not done within deadline_s, print which
    one was in progress and end the process (status 0: the stop asked for was carried out)."""
    state = {"step": None}

    def run() -> None:
        for name, step in steps:
            state["step"] = name
            try:
                step()
            except Exception as exc:  # noqa: BLE001 - one failed close must not keep the others from running
                print(f"hexwire {who}: {name} failed while stopping: {exc}", file=sys.stderr, flush=True)
        state["step"] = None

    t = threading.Thread(target=run, name=f"{who}-shutdown", daemon=True)
    t.start()
    t.join(deadline_s)
    if t.is_alive():
        print(f"hexwire {who}: {state['step']} did not finish within {deadline_s:g} s of the stop; exiting without it",
              file=sys.stderr, flush=True)
        sys.stdout.flush()
        os._exit(0)
