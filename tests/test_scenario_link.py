"""The scenario harness's WiFi link (sim/scenario/link.py): the brain's inputs and commands each
delayed by latency +- jitter on the simulated clock, in order, seeded; and a run across a congested
link (150 +- 100 ms each way, the link rig's profile) still leaves the maze without a collision,
slower, the same way every time."""

import pytest

from hexwire.maze import MAZES_DIR
from hexwire.sim.scenario import harness
from hexwire.sim.scenario.link import Link, LinkError


def schedule(link, direction, sends):
    for t, item in sends:
        link.send(direction, t, item)
    got = []
    while (t := link.next_ns()) is not None:
        got += [(t, item) for item in link.due(direction, t)]
    return got


def test_each_direction_keeps_its_order_and_every_delay_is_within_latency_and_jitter():
    sparse = schedule(Link(150, 100, seed=3), "to_brain", [(i * 300_000_000, i) for i in range(200)])
    delays = [(t - i * 300_000_000) / 1e6 for t, i in sparse]
    assert all(50 <= d <= 250 for d in delays) and min(delays) < 60 and max(delays) > 240
    dense = schedule(Link(150, 100, seed=3), "to_brain", [(i * 1_000_000, i) for i in range(200)])
    assert [i for _, i in dense] == list(range(200))  # a slow one holds the later ones behind it, as TCP does
    assert all(b[0] >= a[0] for a, b in zip(dense, dense[1:]))


def test_the_directions_are_apart_and_the_same_seed_gives_the_same_delays():
    link = Link(40, 25, seed=1)
    link.send("to_edge", 0, "walk")
    assert link.due("to_brain", 10**12) == [] and link.due("to_edge", 10**12) == ["walk"]
    sends = [(i * 7_000_000, i) for i in range(100)]
    assert schedule(Link(40, 25, seed=1), "to_edge", sends) == schedule(Link(40, 25, seed=1), "to_edge", sends)
    assert schedule(Link(40, 25, seed=1), "to_edge", sends) != schedule(Link(40, 25, seed=2), "to_edge", sends)


@pytest.mark.parametrize("latency, jitter, what", [
    (float("nan"), 0, "link latency nan ms"), (-1, 0, "link latency -1 ms"), (10, 20, "more than its latency"),
    (True, 0, "link latency True ms"), (1e9, 0, "link latency 1000000000.0 ms")])
def test_a_bad_link_is_refused_naming_what(latency, jitter, what):
    with pytest.raises(LinkError, match=what):
        Link(latency, jitter)


def test_across_a_congested_link_the_brain_leaves_the_maze_without_a_collision_slower_and_repeatably():
    maze = MAZES_DIR / "l-turn.maze"
    direct = harness.run(maze, seed=0)
    far = [harness.run(maze, seed=0, link=Link(150, 100, seed=0)) for _ in range(2)]
    assert direct.ok and all(r.ok for r in far), [r.summary for r in far]
    assert far[0].summary == far[1].summary and far[0].decisions == far[1].decisions
    slower = far[0].summary["sim_time_s"] / direct.summary["sim_time_s"]
    print(f"l-turn across 150+-100 ms: {far[0].summary['sim_time_s']:.1f} s against {direct.summary['sim_time_s']:.1f} s "
          f"direct ({slower:.2f}x)")
    assert slower > 1.2  # the edge slows walks computed on readings a quarter of a second old
