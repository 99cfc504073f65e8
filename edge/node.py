"""The thin zenoh shell around EdgeRunner: subscriptions and liveliness feed a queue, the loop
steps the runner and publishes what it returns. Zenoh callbacks only enqueue (they run on zenoh's
threads); everything that decides runs in the loop's thread."""

from __future__ import annotations

import logging
import queue
import time

import zenoh

from hexwire import schemas
from hexwire.roles import role_of_priority
from hexwire.stopflag import StopFlag

from .core import INPUTS, ButtonPress, LinkChange, Liveliness, Log, Message, Publish, TlsClient
from .gpio_button import GpioButton
from .runner import EdgeRunner

log = logging.getLogger("hexwire.edge")
_WAKE = object()  # put by stop() to end an idle wait; never reaches the core


class EdgeNode:
    def __init__(self, runner: EdgeRunner, session: zenoh.Session, node_id: str | None = None,
                 button_pin: int | None = None, recorder=None, subjects: dict[str, str] | None = None):
        """`session` becomes the node's: close() closes it. `recorder` (a hexwire.record.recorder
        Recorder), if given, gets every message the edge publishes and every input it takes.
        `subjects` (certificate common name -> role, from the access control of the secure config):
        each TLS client link is reported to the core with its role."""
        self.recorder = recorder
        self.runner = runner
        self.robot = runner.cfg.robot
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()
        self.session = session
        self.node_id = node_id or str(self.session.zid())
        schemas.key("alive", self.robot, role="edge", id=self.node_id)  # checks the robot id
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._declared = []
        for name in INPUTS:
            key = schemas.key(name, self.robot)
            self._declared.append(self.session.declare_subscriber(key, self._on_sample(name)))
        alive = schemas.key("alive", self.robot, role="*", id="*")
        self._declared.append(self.session.liveliness().declare_subscriber(alive, self._on_alive, history=True))
        self._token = self.session.liveliness().declare_token(schemas.key("alive", self.robot, role="edge", id=self.node_id))
        self.subjects = subjects
        self._declared.append(self.session.info.declare_link_events_listener(self._on_link, history=True))
        self.button = GpioButton(button_pin, lambda: self.inbox.put(ButtonPress())) if button_pin else None
        self._stop = StopFlag()  # stop() runs in a signal handler

    def _on_sample(self, name: str):
        def callback(sample: zenoh.Sample) -> None:
            # the secure config: the router marked it with its sender's role in its priority
            self.inbox.put(Message(name, sample.payload.to_bytes(), role_of_priority(sample.priority)))
        return callback

    def _on_link(self, event) -> None:
        cn = event.link.auth_identifier
        opened = event.kind == zenoh.SampleKind.PUT
        if cn and self.subjects is not None:
            self.inbox.put(TlsClient(cn, self.subjects.get(cn), opened, event.link.dst))
        else:
            self.inbox.put(LinkChange(opened, str(event.link.dst)))

    def _on_alive(self, sample: zenoh.Sample) -> None:
        self.inbox.put(Liveliness(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT))

    def _emit(self, outs: list) -> None:
        # every payload serialised before the first put, so the puts of one step follow each other
        # closely enough for zenoh to send them in one batch (one write and one wake-up a peer)
        ready = []
        for out in outs:
            if isinstance(out, Publish):
                ready.append((self._publisher(out.key), out.key, schemas.canonical_json(out.payload)))
            elif isinstance(out, Log):
                log.log(logging.WARNING if out.level == "warning" else logging.INFO, "%s", out.text)
        for pub, key, data in ready:
            pub.put(data)
            if self.recorder is not None:
                self.recorder.write(key, data, time.time_ns())

    def _publisher(self, key: str) -> zenoh.Publisher:
        pub = self._publishers.get(key)
        if pub is None:
            pub = self._publishers[key] = self.session.declare_publisher(key, encoding=zenoh.Encoding.APPLICATION_JSON)
        return pub

    def _drain(self, items: list) -> list:
        while True:
            try:
                item = self.inbox.get_nowait()
            except queue.Empty:
                return items
            if item is not _WAKE:
                items.append(item)
                self._record_input(item)

    def _record_input(self, item) -> None:
        if self.recorder is not None and isinstance(item, Message):
            p = item.payload
            data = schemas.canonical_json(p) if isinstance(p, dict) else p.encode() if isinstance(p, str) else bytes(p)
            self.recorder.write(schemas.key(item.name, self.robot), data, time.time_ns())

    def run(self, until_ns: int | None = None) -> None:
        """Step until stop() (or until the clock reaches until_ns); idles on the inbox."""
        clock, first = self.runner.clock, []
        while not self._stop.is_set():
            if self.recorder is not None:
                self.recorder.tick(time.time_ns())
            self.runner.step(self._drain(first), emit=self._emit, poll=lambda: self._drain([]))
            first = []
            now = clock.now_ns()
            if until_ns is not None and now >= until_ns:
                break
            wake = self.runner.next_wake_ns()
            if until_ns is not None:
                wake = min(wake, until_ns)
            if wake > now:
                try:
                    item = self.inbox.get(timeout=(wake - now) / 1e9)
                except queue.Empty:
                    continue
                if item is not _WAKE:
                    first = [item]
                    self._record_input(item)

    def stop(self) -> None:
        self._stop.set()
        self.inbox.put(_WAKE)

    def close(self) -> None:
        """Stop the robot, then leave zenoh (the liveliness token goes with the session)."""
        try:
            self._emit(self.runner.stop_robot())
        finally:
            if self.button is not None:
                self.button.close()
            if self.recorder is not None:
                self.recorder.close()
            self._token.undeclare()
            for d in self._declared:
                d.undeclare()
            for p in self._publishers.values():
                p.undeclare()
            self.session.close()

