"""The motor unit's obstacle gait (issue 27) in the simulated world, with no brain: the host
firmware walked straight down a corridor with a 5 cm bar through its SPI interface, as a 2016
master drives it. With the gait engaged (set_obstacle_gait, 0x06) the box step lifts every foot
over the bar (0 obstacle contacts) and the robot gets all six feet past it; without it the same
walk runs the feet into the bar's side (contacts). The C tests hold the profile itself
(firmware/tests/test_motor_gait.c, test_motor_ik.c, test_motor_loop.c)."""

from __future__ import annotations

from hexwire.maze import parse
from hexwire.sim.simulator import Simulator
from sim_helpers import HZ, Master2016, need_host_libs

CORRIDOR_BAR = """# obstacle_h: 0.05
+--+--+--+--+
|>     ==    
+--+--+--+--+
"""
# the body centre 0.36 m before the bar (the front feet reach 0.24 m ahead). At this start no foot
# is set down within 8 mm of a bar edge: the simulator counts a standing foot that its body fit
# moves a few millimetres across an edge as a contact, which a gait that does not know where the
# bar is cannot rule out (firmware/README.md, the obstacle gait)
START_X = 1.59
PAST_BAR_X = 2.4  # the back feet (0.26 m behind the centre at most) past the bar's far side
TIMEOUT_S = 20.0


def walk_over_the_bar(gait: bool) -> tuple[dict, int]:
    """Stands up, engages the gait or not, walks forward at full servo speed until the body is
    PAST_BAR_X along the corridor (or the timeout); the truth at the end and the contacts."""
    sim = Simulator(parse(CORRIDOR_BAR, "corridor-bar.maze"), start_pose=(START_X, 0.4, 0.0))
    m = Master2016(lambda unit, mosi: sim.spi_transfer(unit, HZ, mosi))
    sim.advance(4.0)
    assert m.send("motor", "set_servo_speed", {"speed": 511}) == 0x0F
    assert m.send("motor", "set_obstacle_gait", {"enabled": int(gait)}) == 0x0F
    end = sim.time_s + TIMEOUT_S
    while sim.time_s < end and sim.truth()["x"] < PAST_BAR_X:
        assert m.walk(1.0, 0.0, 0.0) == 0x0F
        sim.advance(0.1)
    truth = sim.truth()
    return truth, truth["obstacle_contacts"]


def test_the_obstacle_gait_steps_over_a_5_cm_bar_and_the_normal_gait_runs_into_it():
    need_host_libs()
    truth, contacts = walk_over_the_bar(gait=True)
    assert truth["x"] >= PAST_BAR_X, truth  # across, every foot beyond the bar
    assert contacts == 0 and truth["collisions"] == 0, truth
    truth, contacts = walk_over_the_bar(gait=False)
    assert contacts > 0, truth
