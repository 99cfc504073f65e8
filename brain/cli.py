"""`hexwire brain`: the brain node on zenoh."""

from __future__ import annotations

import logging
import signal
from pathlib import Path

from hexwire import schemas
from hexwire.brain import core, mapfile, params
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
    b.add_argument("--map", metavar="FILE", help="start from a map an earlier run from the same start saved "
                   "(--save-map): the robot goes straight to the exit it knows")
    b.add_argument("--save-map", metavar="FILE", help="write the brain's map to FILE (JSON, schemas/map.schema.json; "
                   "atomically) when the robot has left the maze and when the brain stops")
    b.add_argument("--no-obstacle-gait", action="store_true", help="never engage the obstacle gait (motion.obstacle_gait "
                   "off): a bar ahead is walked into as a flat floor")
    b.add_argument("--duration", type=float, metavar="S", help="stop after S seconds (default: until SIGINT/SIGTERM)")
    b.set_defaults(run=run_brain)


def run_brain(args) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s brain %(levelname)s %(message)s")
    try:
        schemas.key("alive", args.robot, role="brain", id="x")
        known = mapfile.load(args.map) if args.map else None
        p = params.load(args.params)
        state = core.initial_state(params.forbid_obstacle_gait(p) if args.no_obstacle_gait else p, tile_map=known)
        if args.save_map and not Path(args.save_map).resolve().parent.is_dir():
            raise ValueError(f"--save-map {args.save_map}: no such folder")
    except (ValueError, params.ParamError) as exc:
        return fail(args.command, str(exc))
    try:
        # a client of a robot's router waits for it, however long (hexwire/zsession.py)
        node = BrainNode(state, open_session(args.zenoh_config, wait=True, who="hexwire brain"), args.robot, args.node_id, save_map=args.save_map)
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
