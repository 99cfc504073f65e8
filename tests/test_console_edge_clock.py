"""A walk from the console carries the edge's time (ops-console/console/edgeclock.py): on a laptop
the console's monotonic clock has nothing to do with the Pi's, and the edge judges a walk's
freshness by its stamp (edge/arbiter.py). The estimate is the largest (stamp - receive time) of the
edge's samples in a window: never ahead of the edge's clock, behind it by the quickest sample's
delay; a rebooted Pi (its clock begun again) starts the window over. And over real zenoh: a robot
side whose clock runs 1000 s ahead of this machine's gets walks (and obstacle gaits) stamped in its clock."""

import time

import pytest

from hexwire.ops.console.edgeclock import EdgeClock

from console_helpers import Robotside, ServedConsole
from zenoh_helpers import use_private_hub, wait_for

S = 1_000_000_000
MS = 1_000_000


def test_the_estimate_is_the_edge_clock_less_the_quickest_delay_and_never_ahead():
    clock, offset = EdgeClock(), 500 * S   # the edge's clock = local + 500 s
    for i, delay_ms in enumerate((90, 40, 130, 25, 60, 110)):
        sent = 10 * S + i * 40 * MS
        clock.observe(sent + offset, sent + delay_ms * MS)
    local = 11 * S
    assert clock.now(local) == local + offset - 25 * MS   # the quickest sample's 25 ms
    assert clock.now(local) <= local + offset


def test_nothing_seen_within_the_window_gives_no_estimate():
    clock = EdgeClock(window_s=10)
    assert clock.now(5 * S) is None
    clock.observe(100 * S, 5 * S)
    assert clock.now(14 * S) == 109 * S
    assert clock.now(16 * S) is None   # the only sample is older than the window: the robot is not reachable


def test_an_old_quick_sample_leaves_the_window_and_the_next_best_takes_over():
    clock = EdgeClock(window_s=10)
    clock.observe(100 * S, 1 * S)               # offset 99 s (a quick sample)
    clock.observe(105 * S - 0, 6 * S + 50 * MS)  # offset 98.95 s
    assert clock.now(8 * S) == 8 * S + 99 * S
    assert clock.now(12 * S) == 12 * S + 99 * S - 50 * MS


def test_a_rebooted_edge_starts_the_estimate_over():
    clock = EdgeClock()
    clock.observe(9000 * S, 10 * S)             # a Pi up for hours
    clock.observe(3 * S, 11 * S)                # rebooted: its monotonic clock began again
    assert clock.now(12 * S) == 12 * S - 8 * S
    clock.reset()
    assert clock.now(12 * S) is None


@pytest.fixture()
def rig(monkeypatch):
    use_private_hub(monkeypatch)
    robot = Robotside(edge_token=True)
    served = ServedConsole()
    yield robot, served
    served.close()
    robot.close()


def test_a_console_walk_is_stamped_in_the_clock_of_the_robot_it_drives(rig):
    robot, served = rig
    ahead = 1000 * S   # the robot's clock, as a Pi's monotonic clock is to a laptop's
    status, body = served.post({"kind": "walk", "x": 0.3, "y": 0, "rotation": 0})
    assert status == 400 and "no sample from the robot's edge" in body["error"], body   # before any edge sample
    status, body = served.post({"kind": "obstacle_gait", "engaged": False})  # judged by its age too, either way
    assert status == 400 and "cmd_obstacle_gait: no sample from the robot's edge" in body["error"], body
    assert robot.drain("cmd_walk") == [] and robot.drain("cmd_obstacle_gait") == []
    wait_for(lambda: "console" in served.console.hub.alive_view(), what="the console's token")
    time.sleep(0.3)
    for seq in range(10):
        robot.put("sensor_ranges", {"stamp_ns": time.monotonic_ns() + ahead, "seq": seq, "ir_down": 0.12,
                                    "ir_fl": 0.3, "ir_bl": 0.3, "ir_fr": 0.3, "ir_br": 0.3, "lidar": 1.1})
        time.sleep(0.02)
    wait_for(lambda: served.console.hub.edge_clock.now(time.monotonic_ns()) is not None, what="the edge's clock seen")
    status, body = served.post({"kind": "walk", "x": 0.3, "y": 0, "rotation": 0})
    robot_now = time.monotonic_ns() + ahead
    assert status == 200, body
    walk = robot.next("cmd_walk")
    age_ms = (robot_now - walk["stamp_ns"]) / MS
    assert 0 <= age_ms < 100, age_ms   # in the robot's clock, a loopback delay old, never ahead of it
    assert served.post({"kind": "obstacle_gait", "engaged": True})[0] == 200
    age_ms = (time.monotonic_ns() + ahead - robot.next("cmd_obstacle_gait")["stamp_ns"]) / MS
    assert 0 <= age_ms < 100, age_ms
