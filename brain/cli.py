"""`hexwire brain`: the brain node on zenoh."""

from __future__ import annotations

import logging
import signal

from hexwire import schemas
from hexwire.brain import core, params
from hexwire.brain.node import BrainNode
from hexwire.usage import fail
from hexwire.zsession import open_session


def register(sub) -> None:
    b = sub.add_parser("brain", help="the brain: maze decisions and the corridor PID, on zenoh",
                       description="Subscribes hex/<r>/sensor/ranges, motor/status and mode; publishes cmd/walk, "
                       "brain/decision and brain/regulation; answers hex/<r>/params/brain (get: the parameters "
                       "in force; a query with a payload, or a put: change them).")
    b.add_argument("--robot", metavar="ID", default="hex1", help="robot id (default hex1)")
    b.add_argument("--params", metavar="FILE", help="parameter file (default: brain/params.json)")
    b.add_argument("--zenoh-config", metavar="FILE", help="a zenoh config file (default: peer mode, multicast "
                   "scouting off, loopback only: the hexwire hub on tcp/127.0.0.1:7447, see hexwire/zsession.py)")
    b.add_argument("--node-id", metavar="ID", help="id in the liveliness token hex/<r>/alive/brain/<id> (default: the zenoh session id)")
    b.add_argument("--duration", type=float, metavar="S", help="stop after S seconds (default: until SIGINT/SIGTERM)")
    b.set_defaults(run=run_brain)


def run_brain(args) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s brain %(levelname)s %(message)s")
    try:
        schemas.key("alive", args.robot, role="brain", id="x")
        state = core.initial_state(params.load(args.params))
    except (ValueError, params.ParamError) as exc:
        return fail(args.command, str(exc))
    try:
        node = BrainNode(state, open_session(args.zenoh_config), args.robot, args.node_id)
    except Exception as exc:  # ZenohSessionError names the cause; zenoh's own errors too
        return fail(args.command, f"cannot start the zenoh session: {exc}")
    signal.signal(signal.SIGTERM, lambda *_: node.stop())
    logging.getLogger("hexwire.brain").info("brain %s for robot %s", node.node_id, args.robot)
    try:
        node.run(args.duration)
    except KeyboardInterrupt:
        pass
    finally:
        node.close()
    return 0
