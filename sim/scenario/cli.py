"""`hexwire scenario`: the simulator, the edge logic and the brain in one process on a virtual clock
(harness.py), optionally recorded to MCAP (recorder.py)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from hexwire import progress
from hexwire.brain import mapfile, params
from hexwire.maze import load as load_maze
from hexwire.sim.options import DEFAULT_FIRMWARE, FIRMWARES, add_world_arguments, sim_options, world_options
from hexwire.sim.scenario import harness
from hexwire.sim.scenario.link import Link
from hexwire.sim.scenario.recorder import ScenarioRecorder
from hexwire.usage import fail


def register(sub) -> None:
    s = sub.add_parser("scenario", help="simulator, edge logic and brain in one process on a virtual clock",
                       description="Runs the simulator (both firmwares in the loop), the edge logic and the brain "
                       "in one process, as fast as the CPU allows; prints the simulator's summary. Exit code 0 "
                       "when the robot left the maze without a collision, 1 otherwise.")
    s.add_argument("maze", metavar="MAZE", help="maze file (DESIGN.md format)")
    s.add_argument("--seed", metavar="N", type=int, default=0, help="simulator seed (default 0)")
    s.add_argument("--firmware", choices=FIRMWARES, default=DEFAULT_FIRMWARE,
                   help="the units' firmware in the simulator: host (its host build) or avr (build/firmware/"
                   "{sensor,motor}.elf under simavr; `make firmware` builds them) (default host)")
    add_world_arguments(s)
    s.add_argument("--params", metavar="FILE", help="brain parameter file (default: brain/params.json)")
    s.add_argument("--timeout", type=float, default=900.0, metavar="S", help="give up after S simulated seconds (default 900)")
    s.add_argument("--sensor-hz", type=float, default=harness.SENSOR_HZ, metavar="HZ",
                   help=f"the edge's sensor poll rate (default {harness.SENSOR_HZ:g}, the live edge's schedule; "
                   "0 = as fast as the bus allows)")
    s.add_argument("--map", metavar="FILE", help="start from the map an earlier run from the same start saved "
                   "(--save-map): the robot goes straight to the exit it knows")
    s.add_argument("--save-map", metavar="FILE", help="write the brain's map to FILE at the end of the run "
                   "(JSON, schemas/map.schema.json; atomically)")
    s.add_argument("--link", metavar="MS[+-MS]", type=_link_arg,
                   help="the brain on the far side of a WiFi link: each message to it and each command from it "
                   "waits MS milliseconds, +- the jitter (uniform, from --seed), in order (e.g. 150+-100, a "
                   "congested WiFi; the link rig's profiles, tests/link_rig/)")
    s.add_argument("--no-obstacle-gait", action="store_true", help="the brain never engages the obstacle gait "
                   "(it walks into a bar as onto a flat floor: the summary's obstacle_contacts show the bars are real)")
    s.add_argument("--json", action="store_true", help="print the summary as JSON")
    s.add_argument("--record", metavar="FILE", help="also write every message of the run to this MCAP file, "
                   "log time = simulated time (how the golden recordings in recordings/ are made)")
    s.set_defaults(run=run_scenario)


def _link_arg(text: str) -> tuple[float, float]:
    latency, _, jitter = text.partition("+-")
    try:
        return float(latency), float(jitter or 0)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected MS or MS+-MS (e.g. 150+-100)") from None


def run_scenario(args) -> int:
    if args.timeout <= 0:
        return fail(args.command, f"--timeout {args.timeout}: must be a positive number of seconds")
    try:
        p = params.load(args.params)
        if args.no_obstacle_gait:
            p = params.forbid_obstacle_gait(p)
        known = mapfile.load(args.map) if args.map else None
        maze = load_maze(args.maze)
        world = world_options(args, maze)
        sim_options(args.firmware, **world)  # refused before a --record file is made
        link = Link(*args.link, seed=args.seed) if args.link else None
        if args.save_map and not Path(args.save_map).resolve().parent.is_dir():
            raise ValueError(f"--save-map {args.save_map}: no such folder")
    except (ValueError, OSError) as exc:
        return fail(args.command, str(exc))
    recorder = None
    if args.record:
        try:
            recorder = ScenarioRecorder(args.record, robot="hex1", maze=maze.name, seed=args.seed, params=p, walls=maze.segments,
                                        firmware=args.firmware)
        except OSError as exc:
            return fail(args.command, f"--record {args.record}: {exc.strerror}")
    try:
        with progress.bar(f"scenario {maze.name} seed {args.seed}", " sim s") as b:
            result = harness.run(maze, seed=args.seed, params=p, timeout_s=args.timeout, sensor_hz=args.sensor_hz,
                                 on_message=recorder.on_message if recorder else None, firmware=args.firmware,
                                 progress=progress.tracker(b), tile_map=known, save_map=args.save_map, link=link,
                                 **world)
    # a bad seed; a missing or failing AVR image (FirmwareError, AvrFault); --save-map not writable (MapFileError)
    except (ValueError, RuntimeError) as exc:
        return fail(args.command, str(exc))
    finally:
        if recorder:
            recorder.close()
    s = result.summary
    if args.json:
        print(json.dumps(s, indent=2, sort_keys=True))
    else:
        verdict = "left the maze" if s["exited"] else "did not leave the maze"
        print(f"{s['maze']} seed {s['seed']}, {s['firmware']} firmware: {verdict} in {s['sim_time_s']:.1f} s simulated, "
              f"{s['collisions']} collisions, path {s['path_length_m']:.2f} m "
              f"(shortest {s['optimal_path_m']:.2f} m), {result.tiles_walked} tiles walked, "
              f"real-time factor {result.real_time_factor:.1f}"
              + (f", the brain across a link of {link.latency_ms:g}+-{link.jitter_ms:g} ms" if link else ""))
        if result.decisions:
            last = result.decisions[-1]
            print(f"last decision: {last['decision']}: {last['reason']}")
    return 0 if result.ok else 1
