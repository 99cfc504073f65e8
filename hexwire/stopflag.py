"""A stop request that a signal handler may set. threading.Event takes a lock in set(), and a
second signal that lands while the first handler holds it deadlocks the process (seen: an edge
that never exited after two SIGTERMs). StopFlag is a plain attribute plus a SimpleQueue, whose put
is reentrant; it has the Event methods the nodes use (set, is_set, wait)."""

from __future__ import annotations

import queue


class StopFlag:
    def __init__(self) -> None:
        self._set = False
        self._wake: queue.SimpleQueue = queue.SimpleQueue()

    def set(self, *_signal_args) -> None:
        """Also usable as a signal handler directly: signal.signal(SIGTERM, flag.set)."""
        self._set = True
        self._wake.put(None)

    def is_set(self) -> bool:
        return self._set

    def wait(self, timeout: float | None = None) -> bool:
        if self._set:
            return True
        try:
            self._wake.get(timeout=timeout)
            self._wake.put(None)  # leave the token for any other waiter
        except queue.Empty:
            pass
        return self._set
