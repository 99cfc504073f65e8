"""Brain benchmark (issue 16's measure): each maze through `hexwire scenario` (simulator, edge logic,
brain in one process), in the ideal world and in a less ideal one (slip 0.05 and a start pose
jittered up to +-0.12 m and +-0.4 rad off the start tile's centre and heading, seeded; only poses the
robot can stand up in are drawn: a draw that the simulator's start-pose check refuses, a foot on a
wall at power-on or in the stand-up pose (sim/options.py check_start_pose), is drawn again), side by side
in one run: exit time, tiles walked, the reference explorer's tiles (tests/reference_explorer.py:
nearest frontier knowing only the walls of tiles visited; with its default tie-break order, the
fair reference, and its best and worst order per maze, which only hindsight can choose),
simulated seconds per tile, RMS centre offset, collisions (and how many of them the robot made
standing up where it was put, before the brain started), and the totals. Prints figures; never
fails on a slow machine.

    .venv/bin/python bench/bench_brain.py [--set full|small] [--sizes 3 4 5 6 7 8] [--seeds 0 1 2] \\
        [--loops 0 3] [--params shipped FILE ...] [--jobs 2] [--sensor-hz 50] [--second-run] [--tile-graph]

`--second-run`: after each run, a second one through the simulator from the same start (the same
pose and slip) with the first run's map (as `hexwire scenario --map`), its tiles ("2nd" column)
against the shortest path through the tiles the first run walked ("known": all a map of that run
can show the way through) and against the maze's shortest path (in a maze with loops the first run
may never have come near the shortcut); totals: the sums and the worst ratios.

`--params FILE ...`: each run once with each parameter set, side by side in one run (a "params"
column, totals per set): a whole params file, or a fragment of one such as `hexwire tune suggest
--out` writes, over brain/params.json; `shipped` names brain/params.json itself.

`--tile-graph`: no simulator, the brain's decisions walked on each maze's tile graph with perfect
sensors (tests/tile_walker.py), against the reference explorer, and a second run with the map of
the first; seconds for a set.

Generated mazes (sim/mazegen.py; maze seed = run seed) start in a cell furthest from the exit;
`--loops 0 3`: perfect, and braided with three walls knocked out. A run that does not leave the
maze within its time limit (60 s + 30 s per tile of the maze) counts as not out, and stays out of
the tile totals.
"""

from __future__ import annotations

import argparse
import random
import statistics
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from hexwire import schemas
from hexwire.brain import params as brain_params
from hexwire.jsonfile import read_json_file
from hexwire.maze import MAZES_DIR, load, parse
from hexwire.sim.mazegen import generate
from hexwire.sim.options import OptionError, check_start_pose
from hexwire.sim.scenario import harness as scenario

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from reference_explorer import best_and_worst, explore, side_of  # noqa: E402  (tests/, not a hexwire module)
from tile_walker import walk  # noqa: E402  (tests/: the brain's decisions on the tile graph)

SETS = {"full": {"sizes": [3, 4, 5, 6, 7, 8], "seeds": [0, 1, 2], "loops": [0, 3]},
        "small": {"sizes": [3, 5, 8], "seeds": [0, 1], "loops": [0, 3]}}
SLIP = 0.05
JITTER_M, JITTER_RAD = 0.12, 0.4
LEG_CLEARANCE_M = float(schemas.robot()["motor"]["gait"]["leg_clearance"])
WORLDS = ("ideal", "slip+pose")


def mazes(sizes, seeds, loops, shipped=True, bars=(0,), bar_hs=(None,)):
    """(label, maze text or path, run seed); each generated maze with each count of bars, each of
    bar_hs m high (None: the format's); with several heights the label ends in the height"""
    if shipped:
        for p in sorted(MAZES_DIR.glob("*.maze")):
            yield p.stem, str(p), 0
    for n in sizes:
        for lp in loops:
            for seed in seeds:
                for b in bars:
                    for h in (bar_hs if b else bar_hs[:1]):
                        yield f"gen-{n}x{n}" + (f"-l{lp}" if lp else "") + (f"-b{b}" if b else "") + f"-s{seed}" \
                            + (f"-h{h:g}" if b and len(bar_hs) > 1 else ""), \
                            generate(n, n, seed=seed, loops=lp, far_start=True, bars=b, obstacle_h=h), seed


def _maze(source: str):
    return load(source) if source.endswith(".maze") and "\n" not in source else parse(source)


def jittered_pose(maze, label: str, seed: int) -> tuple[tuple[float, float, float], int]:
    """The start tile's centre and heading, each moved by a seeded uniform draw within the jitter,
    and how many draws before it the simulator refused (a foot on a wall at power-on or standing
    up, which no brain can help: sim/options.py check_start_pose); those are drawn again with the
    same generator."""
    rng = random.Random(f"bench_brain {label} {seed}")
    x, y = maze.cell_centre(*maze.start)
    refused = 0
    while True:
        pose = (x + rng.uniform(-JITTER_M, JITTER_M), y + rng.uniform(-JITTER_M, JITTER_M),
                maze.start_heading + rng.uniform(-JITTER_RAD, JITTER_RAD))
        try:
            return check_start_pose(maze, pose), refused
        except OptionError:
            refused += 1


SHIPPED = "shipped"


def param_sets(names: list[str] | None) -> dict[str, dict | None]:
    """label -> parameters (None: brain/params.json, as scenario.run takes it) of --params: a whole
    file or a fragment over brain/params.json; ParamError names the file and what is wrong."""
    out = {}
    for name in names or [SHIPPED]:
        if name == SHIPPED:
            out[SHIPPED] = None
            continue
        doc = read_json_file(name, "params file", brain_params.ParamError)
        try:
            p = brain_params.validate(doc) if isinstance(doc, dict) and set(brain_params.GROUPS) <= set(doc) \
                else brain_params.merge(brain_params.load(), doc)
        except brain_params.ParamError as exc:
            raise brain_params.ParamError(f"--params {name}: {exc}") from None
        out[Path(name).stem] = p
    return out


def one_run(job) -> dict:
    label, source, seed, world, sensor_hz, second_run, (set_name, params) = job
    maze = _maze(source)
    kw, refused = {}, 0
    if world != "ideal":
        pose, refused = jittered_pose(maze, label, seed)
        kw = {"slip": SLIP, "start_pose": pose}
    timeout = 60.0 + 30.0 * maze.rows * maze.cols
    r = scenario.run(maze, seed=seed, params=params, timeout_s=timeout, sensor_hz=sensor_hz, **kw)
    second = None
    if second_run and r.ok:
        again = scenario.run(maze, seed=seed, params=params, timeout_s=timeout, sensor_hz=sensor_hz,
                             tile_map=r.tile_map, **kw)
        second = {"maze": label, "tiles": again.tiles_walked, "ok": again.ok, "shortest": maze.shortest_path_cells(),
                  "known": maze.shortest_path_cells(within=r.cells_visited)}
    best, worst = best_and_worst(maze, maze.start, side_of(maze.start_heading))
    default = explore(maze, maze.start, side_of(maze.start_heading))
    s = r.summary
    return {"maze": label, "world": world, "params": set_name, "seed": seed, "exited": bool(s["exited"]), "t": s["sim_time_s"],
            "tiles": r.tiles_walked, "ref": default.tiles, "ref_best": best.tiles, "ref_worst": worst.tiles,
            "shortest": maze.shortest_path_cells(), "rms": s["rms_center_offset_m"], "coll": s["collisions"],
            "coll0": r.collisions_at_start, "contacts": s["obstacle_contacts"], "gait_s": s["obstacle_gait_s"],
            "legs": s["min_leg_clearance_m"], "legs_pair": s["min_leg_clearance_pair"], "refused": refused,
            "rtf": r.real_time_factor, "last": r.decisions[-1]["reason"] if r.decisions else "", "second": second}


def fmt(v, spec):
    return "-" if v is None else format(v, spec)


HEAD = (f"{'maze':<16} {'world':<9} {'params':<10} {'seed':>4} {'out':>4} {'t_exit s':>8} {'tiles':>5} {'ref':>4} {'ref b/w':>7} "
        f"{'short':>5} {'s/tile':>6} {'rms m':>6} {'coll':>4} {'at 0':>4} {'bar':>4} {'gait s':>6} {'legs m':>6} {'RTF':>5} "
        f"{'2nd':>4} {'known':>5}")


def row(r: dict) -> str:
    per_tile = r["t"] / r["tiles"] if r["exited"] and r["tiles"] else None
    return (f"{r['maze']:<16} {r['world']:<9} {r['params']:<10} {r['seed']:>4} {('yes' if r['exited'] else 'NO'):>4} "
            f"{fmt(r['t'] if r['exited'] else None, '8.1f')} {r['tiles']:>5} {r['ref']:>4} "
            f"{str(r['ref_best']) + '/' + str(r['ref_worst']):>7} {r['shortest']:>5} {fmt(per_tile, '6.2f')} "
            f"{r['rms']:>6.3f} {r['coll']:>4} {r['coll0']:>4} {r['contacts']:>4} {r['gait_s']:>6.1f} {fmt(r['legs'], '6.3f')} {r['rtf']:>5.1f} {_second(r['second']):>4} {'-' if r['second'] is None else r['second']['known']:>5}"
            + ("" if r["exited"] else f"  last: {r['last']}"))


def _second(second: dict | None) -> str:
    if second is None:
        return "-"
    return str(second["tiles"]) + ("" if second["ok"] else "!")


def totals(results: list[dict]) -> None:
    print()
    print("totals per world and parameter set (tile totals over the runs that left the maze):")
    for world, set_name in [(w, p) for w in WORLDS for p in dict.fromkeys(r["params"] for r in results)]:
        rs = [r for r in results if r["world"] == world and r["params"] == set_name]
        if not rs:
            continue
        out = [r for r in rs if r["exited"]]
        clean = [r for r in out if r["coll"] == 0]
        tiles = sum(r["tiles"] for r in out)
        default = sum(r["ref"] for r in out)
        best = sum(r["ref_best"] for r in out)
        worst = sum(r["ref_worst"] for r in out)
        t = sum(r["t"] for r in out)
        print(f"  {world}, {set_name}: {len(out)}/{len(rs)} out, {len(clean)}/{len(rs)} out without a collision, "
              f"{sum(r['coll'] for r in rs)} collisions in all, {sum(r['coll0'] for r in rs)} of them standing up "
              f"(before the brain started), in {sum(1 for r in rs if r['coll0'])} runs; "
              f"{sum(r['contacts'] for r in rs)} feet into a bar in {sum(1 for r in rs if r['contacts'])} runs, "
              f"{sum(r['gait_s'] for r in rs):.0f} s in the obstacle gait")
        if world != "ideal":
            print(f"    start poses the simulator refused (drawn again): {sum(r['refused'] for r in rs)} in "
                  f"{sum(1 for r in rs if r['refused'])} of {len(rs)} runs")
        legs = [r for r in rs if r["legs"] is not None]
        if legs:
            closest = min(legs, key=lambda r: r["legs"])
            print(f"    least clearance between neighbouring legs {closest['legs']:.3f} m ({closest['legs_pair']}, "
                  f"{closest['maze']}); the clearance chosen {LEG_CLEARANCE_M:.3f} m")
        if out:
            print(f"    tiles walked {tiles} vs the reference explorer's {default} (its default order, "
                  f"ahead left right back): {tiles / default:.2f}x; {best} (best order) / {worst} (worst order): "
                  f"{tiles / best:.2f}x / {tiles / worst:.2f}x; shortest paths {sum(r['shortest'] for r in out)}")
            print(f"    simulated time per tile walked {t / tiles:.2f} s ({t:.0f} s over {tiles} tiles); "
                  f"median per run {statistics.median(r['t'] / r['tiles'] for r in out if r['tiles']):.2f} s; "
                  f"median tiles/reference best {statistics.median(r['tiles'] / r['ref_best'] for r in out if r['ref_best']):.2f}")
            print(f"    median exit time {statistics.median(r['t'] for r in out):.1f} s, "
                  f"median RMS centre offset {statistics.median(r['rms'] for r in out):.3f} m")
        seconds = [r for r in out if r["second"] is not None]
        if seconds:
            failed = sum(1 for r in seconds if not r["second"]["ok"])
            walked = sum(r["second"]["tiles"] for r in seconds)
            print(f"    second runs with the first run's map: {len(seconds) - failed}/{len(seconds)} out without a "
                  f"collision; tiles {walked}")
            for what, ref in (("the shortest paths through the tiles the first run walked", "known"),
                              ("the mazes' shortest paths", "shortest")):
                total = sum(r["second"][ref] for r in seconds)
                worst = max(seconds, key=lambda r: r["second"]["tiles"] / r["second"][ref])["second"]
                over = sum(1 for r in seconds if r["second"]["tiles"] > 1.05 * r["second"][ref])
                print(f"      vs {what} {total}: {walked / total:.3f}x; {over} above 1.05x; the worst {worst['maze']} "
                      f"{worst['tiles']} vs {worst[ref]} ({worst['tiles'] / worst[ref]:.2f}x)")


def tile_graph(sets) -> None:
    """The brain's decisions walked on each maze's tile graph (tests/tile_walker.py: perfect sensors,
    no simulator; seconds for the whole set), then a second run with the first run's map."""
    head = f"{'maze':<16} {'tiles':>5} {'ref':>4} {'ref b/w':>7} {'short':>5} {'2nd':>4} {'turns':>5}"
    print(head)
    print("-" * len(head))
    tot = {"tiles": 0, "ref": 0, "best": 0, "worst": 0, "short": 0, "second": 0}
    for label, source, _seed in sets:
        maze = _maze(source)
        first = walk(maze)
        second = walk(maze, first.tile_map)
        heading = side_of(maze.start_heading)
        best, worst = best_and_worst(maze, maze.start, heading)
        row = {"tiles": first.tiles, "ref": explore(maze, maze.start, heading).tiles, "best": best.tiles,
               "worst": worst.tiles, "short": maze.shortest_path_cells(), "second": second.tiles}
        for k in tot:
            tot[k] += row[k]
        print(f"{label:<16} {row['tiles']:>5} {row['ref']:>4} {str(best.tiles) + '/' + str(worst.tiles):>7} "
              f"{row['short']:>5} {row['second']:>4} {first.turns:>5}" + ("" if first.exited else "  NOT OUT"))
    print()
    print(f"tile graph: tiles walked {tot['tiles']} vs the reference explorer's {tot['ref']} (default order): "
          f"{tot['tiles'] / tot['ref']:.2f}x; {tot['best']} (best order) / {tot['worst']} (worst order): "
          f"{tot['tiles'] / tot['best']:.2f}x / {tot['tiles'] / tot['worst']:.2f}x; shortest paths {tot['short']}; "
          f"second runs with the first run's map {tot['second']} ({tot['second'] / tot['short']:.3f}x the shortest)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", choices=sorted(SETS), default="full",
                    help="the maze set: full (3x3..8x8, seeds 0-2) or small (3x3, 5x5, 8x8, seeds 0-1)")
    ap.add_argument("--sizes", type=int, nargs="+", metavar="N", help="square generated mazes NxN (overrides --set)")
    ap.add_argument("--seeds", type=int, nargs="+", metavar="S", help="maze and run seeds (overrides --set)")
    ap.add_argument("--loops", type=int, nargs="+", metavar="L", help="walls knocked out (overrides --set)")
    ap.add_argument("--no-shipped", action="store_true", help="leave out the shipped mazes (mazes/)")
    ap.add_argument("--bars", type=int, nargs="+", default=[0], metavar="B",
                    help="each generated maze with each of these counts of bars (default 0: none)")
    ap.add_argument("--bar-h", type=float, nargs="+", default=[None], metavar="H",
                    help="the bars' height in metres, each maze with bars once per height (default: the format's)")
    ap.add_argument("--worlds", nargs="+", choices=WORLDS, default=list(WORLDS))
    ap.add_argument("--params", nargs="+", metavar="FILE", help="each run with each of these parameter sets "
                    f"(a params file or a fragment over brain/params.json; '{SHIPPED}': brain/params.json)")
    ap.add_argument("--jobs", type=int, default=1, metavar="N", help="runs side by side (processes; default 1)")
    ap.add_argument("--sensor-hz", type=float, default=scenario.SENSOR_HZ, metavar="HZ",
                    help="edge sensor poll rate (0: as fast as the bus allows)")
    ap.add_argument("--second-run", action="store_true", help="after each run, a second from the same start "
                    "with the first run's map (tiles against the shortest path)")
    ap.add_argument("--tile-graph", action="store_true", help="no simulator: the brain's decisions on each "
                    "maze's tile graph with perfect sensors (seconds), and a second run with the first run's map")
    args = ap.parse_args(argv)
    chosen = SETS[args.set]
    sizes, seeds, loops = (args.sizes or chosen["sizes"]), (args.seeds or chosen["seeds"]), \
        (args.loops or chosen["loops"])
    if args.tile_graph:
        tile_graph(list(mazes(sizes, seeds, loops, not args.no_shipped)))
        return 0

    try:
        sets = param_sets(args.params)
    except brain_params.ParamError as exc:
        ap.error(str(exc))
    jobs = [(label, source, seed, world, args.sensor_hz, args.second_run, pair)
            for label, source, seed in mazes(sizes, seeds, loops, not args.no_shipped, args.bars, args.bar_h)
            for world in args.worlds for pair in sets.items()]
    print(f"slip+pose: slip {SLIP}, start pose within +-{JITTER_M} m and +-{JITTER_RAD} rad of the start tile's "
          f"centre and heading; ref: the reference explorer's tiles with its default tie-break order (ahead, left, "
          f"right, back), ref b/w: with its best/worst order (chosen per maze, knowing the maze); "
          f"short: the shortest path's tiles; at 0: collisions standing up, before the brain started; bar: feet "
          f"that ran into a bar (obstacle contacts); gait s: simulated seconds in the obstacle gait; legs m: the least distance between neighbouring legs' "
          f"femur and tibia centre lines (sim/leg_clearance.py)")
    print(HEAD)
    print("-" * len(HEAD))
    results = []
    with ProcessPoolExecutor(max(1, args.jobs)) as pool:
        for r in pool.map(one_run, jobs):
            results.append(r)
            print(row(r), flush=True)
    totals(results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
