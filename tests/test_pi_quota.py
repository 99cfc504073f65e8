"""The Pi's CPU and memory, kept (issue 26): the stack with the brain on the Pi, its three Pi processes
(`hexwire record`, `hexwire edge --bus sim`, `hexwire brain`) each held to about a Pi 3 core by a
cgroup v1 cpu quota of 1 ms per 8 ms, beside the same stack unthrottled, at once, on the same maze
and seed (the world, `hexwire sim`, unthrottled in both; bench/pi_stack.py runs them, and
bench/bench_pi_quota.py prints the same figures). The l-turn maze: the smallest with a turn, so the
busy flag, a rotation and the brain's decisions are all in it; about 30 s for both stacks.

Held to: the throttled robot's exit time at most 1.15 times the unthrottled one's, the ranges at
20 Hz or more (or, on a machine so loaded that the unthrottled stack misses that too, at 0.9 of its
rate), its recorder keeping every message the edge and the brain published, each process
really throttled (else the quota was not in force), and the three Pi processes within 150 MB
together (their distinct resident pages, bench/bench_memory.py says why that figure). A machine
where the cgroup cannot be made fails the test, saying why."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from sim_helpers import MAZES, need_host_libs

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
import pi_stack  # noqa: E402  (bench/: the stack the benchmarks run)

MAZE = MAZES / "l-turn.maze"
MAX_RATIO = 1.15
MIN_RANGES_HZ = 20.0
MAX_TOGETHER_MB = 150.0


@pytest.fixture(scope="module")
def side_by_side(tmp_path_factory):
    need_host_libs()
    why = pi_stack.cgroup_unavailable()
    if why:
        pytest.fail(f"the Pi-quota test needs a cpu cgroup: {why}")
    result = pi_stack.side_by_side(MAZE, 0, tmp_path_factory.mktemp("pi-quota"), timeout_s=300)
    print("\n" + pi_stack.report(result))
    return result


def test_both_robots_leave_without_a_collision(side_by_side):
    for name in ("unthrottled", "throttled"):
        r = side_by_side[name]
        assert r["exited"] and r["exit_s"] is not None, f"{name}: the robot did not leave the maze: {r}"
        assert r["collisions"] == 0, f"{name}: {r['collisions']} collisions"


def test_the_quota_was_in_force(side_by_side):
    for proc, st in side_by_side["throttled"]["throttled"].items():
        assert st["nr_throttled"] > 0, f"the {proc} was never throttled: {st} (the quota did not hold it)"


def test_the_throttled_robot_is_as_fast(side_by_side):
    ratio = side_by_side["ratio"]
    assert ratio is not None and ratio <= MAX_RATIO, (
        f"exit {side_by_side['throttled']['exit_s']:.2f} s under the Pi's quota against "
        f"{side_by_side['unthrottled']['exit_s']:.2f} s unthrottled: {ratio:.3f} > {MAX_RATIO}")


def test_the_ranges_keep_their_rate_under_the_quota(side_by_side):
    """20 Hz or more (the schedule's 25 Hz). A machine so loaded that the unthrottled stack beside it
    falls short of that too (other jobs on this 2-core machine took both to 13 Hz) is what limits
    then, not the quota: the throttled rate is then held to 0.9 of the unthrottled one."""
    hz, free_hz = side_by_side["throttled"]["ranges_hz"], side_by_side["unthrottled"]["ranges_hz"]
    if free_hz >= MIN_RANGES_HZ + 2:
        assert hz >= MIN_RANGES_HZ, f"sensor/ranges at {hz:.1f} Hz under the Pi's quota (< {MIN_RANGES_HZ:g}), " \
            f"{free_hz:.1f} Hz unthrottled"
    else:
        assert hz >= 0.9 * free_hz, f"sensor/ranges at {hz:.1f} Hz under the Pi's quota against {free_hz:.1f} Hz " \
            f"unthrottled (this machine is loaded: the unthrottled stack is below {MIN_RANGES_HZ + 2:g} Hz too)"


@pytest.mark.parametrize("stack", ["throttled", "unthrottled"])
def test_the_recorder_keeps_every_message(side_by_side, stack):
    rec = side_by_side[stack]["recorder"]
    assert rec["sensor/ranges"]["published"] > 200, rec["sensor/ranges"]   # the run itself, not its start
    assert rec["cmd/walk"]["published"] > 100, rec["cmd/walk"]
    lost = {k: v for k, v in rec.items() if v["recorded"] != v["published"]}
    assert not lost, f"{stack}: the recorder lacks messages (key: published, recorded, first missing seqs): " + \
        "; ".join(f"{k}: {v['published']}, {v['recorded']}, {v['missing']}" for k, v in lost.items())


def test_the_pi_processes_fit_a_pi_zero(side_by_side):
    m = side_by_side["memory"]
    assert m is not None, "no memory sample was taken during the run"
    together = m["together"] / 2 ** 20
    assert together <= MAX_TOGETHER_MB, (
        f"the Pi's three processes hold {together:.1f} MB together (> {MAX_TOGETHER_MB:g}): "
        + ", ".join(f"{n} RSS {v['rss'] / 2**20:.0f} USS {v['uss'] / 2**20:.0f} MB" for n, v in m["each"].items()))


# compiled packages a Pi process must not load: numpy (the simulator's), foxglove-sdk, zstandard and lz4
# (the recorder's, in the edge only with --record), rpds (jsonschema's: only to explain a refusal)
NOT_LOADED = {"edge": {"numpy", "foxglove", "zstandard", "lz4", "rpds"},
              "brain": {"numpy", "foxglove", "zstandard", "lz4", "rpds"},
              "recorder": {"numpy", "rpds"}}


@pytest.mark.parametrize("proc", sorted(NOT_LOADED))
def test_each_pi_process_loads_only_what_it_uses(side_by_side, proc):
    mapped = set(side_by_side["memory"]["mapped"][proc])
    assert "zenoh" in mapped, mapped  # the check sees the process's libraries at all
    assert not mapped & NOT_LOADED[proc], f"the {proc} has loaded {sorted(mapped & NOT_LOADED[proc])}"
