"""The live bridge: zenoh messages of one robot to Foxglove's WebSocket protocol, through the
foxglove-sdk's own server (`foxglove.start_server`).

Each message under hex/<r>/** that the key table knows goes out twice: as it came, on a JSON
channel named by its key (schema encoding jsonschema, its schema from schemas/zenoh/, as in a
recording), and as the Foxglove messages record/foxglove.py maps it to (the scene, the transform
world -> base_link, the rays). The zenoh callback only queues (record.recorder.Inbox, bounded);
one loop maps and sends. A payload that is not a JSON object, or a key outside the key table, is
skipped and counted, never sent; nothing a publisher sends stops the bridge."""

from __future__ import annotations

import json
import threading
from collections import Counter

import foxglove
from foxglove.channels import FrameTransformChannel, SceneUpdateChannel
from foxglove.messages import FrameTransform, SceneUpdate
from foxglove.websocket import ServerListener

from hexwire import schemas
from hexwire.record import foxglove as mapping
from hexwire.record.mcap_log import classify

TYPED_CHANNELS = {SceneUpdate: SceneUpdateChannel, FrameTransform: FrameTransformChannel}


def robot_keys(robot: str) -> list[tuple[str, dict]]:
    """(key, key-table entry) of every message key of the robot; spi/<unit>/frame for each SPI unit."""
    units = sorted(schemas.load("robot.json")["edge"]["spi_devices"])
    out = []
    for name, entry in schemas.key_table().items():
        if entry["kind"] != "pubsub":
            continue
        if "{unit}" in entry["key"]:
            out += [(schemas.key(name, robot, unit=u), entry) for u in units]
        else:
            out.append((schemas.key(name, robot), entry))
    return out


class Listener(ServerListener):
    """The server's callbacks: a new subscription asks for the scene again (it is sent only every
    few seconds otherwise)."""

    def __init__(self, bridge: "Bridge"):
        self._bridge = bridge

    def on_subscribe(self, client, channel) -> None:
        self._bridge.subscribed.set()


class Bridge:
    """Sends our messages and their Foxglove messages on channels of `context` (a foxglove.Context
    that the server was started with). `walls`: the maze's segments for the scene, or None."""

    def __init__(self, context: foxglove.Context, robot: str, walls: list | None = None):
        self._context = context
        self._mapper = mapping.Mapper(walls)
        self._json: dict[str, foxglove.Channel] = {}
        # the Foxglove channels at once, so a client sees them advertised before the first message
        self._typed: dict[str, object] = {
            mapping.topic(robot, "scene"): SceneUpdateChannel(mapping.topic(robot, "scene"), context=context),
            mapping.topic(robot, "tf"): FrameTransformChannel(mapping.topic(robot, "tf"), context=context),
            mapping.topic(robot, "rays"): SceneUpdateChannel(mapping.topic(robot, "rays"), context=context)}
        # and every key of the key table too: a channel made when its first message comes is advertised
        # while clients are connected, and the SDK's server (0.30) may refuse a subscription that follows
        # its advertisement at once ("unknown channel")
        for key, entry in robot_keys(robot):
            self._json_channel(key, entry)
        self.subscribed = threading.Event()  # set by the server's thread (Listener), read by the loop
        self.sent = Counter()     # "json" / Foxglove schema name -> messages sent
        self.skipped = Counter()  # reason -> messages skipped

    def _json_channel(self, key: str, entry: dict) -> foxglove.Channel:
        if key not in self._json:
            schema_name = schemas.schema_name_of(entry)
            schema = None
            if schema_name is not None:
                data = json.dumps(schemas.load(f"zenoh/{schema_name}.schema.json"), sort_keys=True).encode()
                schema = foxglove.Schema(name=f"hexwire.{schema_name}", encoding="jsonschema", data=data)
            self._json[key] = foxglove.Channel(key, message_encoding="json", schema=schema, context=self._context)
        return self._json[key]

    def _typed_channel(self, topic: str, msg):
        if topic not in self._typed:
            self._typed[topic] = TYPED_CHANNELS[type(msg)](topic, context=self._context)
        return self._typed[topic]

    def handle(self, key: str, data: bytes, now_ns: int) -> None:
        if self.subscribed.is_set():  # a client has just subscribed: the scene (walls) with this message
            self.subscribed.clear()
            self._mapper.resend_scene()
        found = schemas.match_key(key)
        if not found:
            self.skipped["unknown_key"] += 1
            return
        entry, parts = found
        message, reason, _ = classify(data)
        if message is None:
            self.skipped[reason] += 1
            return
        self._json_channel(key, entry).log(bytes(data), log_time=now_ns)
        self.sent["json"] += 1
        for topic, msg in self._mapper.map(entry["name"], parts.get("robot"), message, now_ns):
            self._typed_channel(topic, msg).log(msg, log_time=now_ns)
            self.sent[msg.get_schema().name] += 1

    def summary(self) -> dict:
        return {"sent": dict(sorted(self.sent.items())), "skipped": dict(sorted(self.skipped.items())),
                "channels": sorted(list(self._json) + list(self._typed))}
