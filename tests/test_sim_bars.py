"""Low bars in the simulated world (sim/bars.py, the maze's `=` cells): a foot whose plan takes it
into a bar's side below its top is held there and counts one contact (once the plan goes further
in than the servos' placement noise); one that comes over the top stands on the bar; a walk down a
corridor with a bar, with no gait that lifts the feet over it, makes contacts, which sim/truth and
the summary count; a maze without bars is as before."""

import json
import subprocess

from hexwire.maze import MAZES_DIR, parse
from hexwire.sim.bars import BarFeet
from hexwire.sim.scenario import harness
from hexwire.sim.simulator import Simulator
from secure_helpers import HEXWIRE

CORRIDOR_BAR = """# obstacle_h: 0.04
+--+--+--+--+
|>     ==    
+--+--+--+--+
"""


def bar_maze():
    return parse(CORRIDOR_BAR, "corridor-bar.maze")


def test_a_low_foot_into_the_side_is_held_once_and_a_foot_over_the_top_stands_on_it():
    m = bar_maze()
    bar = m.bars[0]
    feet = BarFeet(m.bar_at, feet=2)
    body = lambda g: max(gi - zi for gi, zi in zip(g, z))  # noqa: E731 - the body rests on the highest push
    y = 0.4
    outside, inside = (bar.x0 - 0.01, y), (bar.x0 + 0.02, y)
    z = [-0.13, -0.13]  # both on the floor
    feet.place([outside, outside], z, body)
    feet.remember([outside, outside])
    z = [-0.13, -0.10]  # foot 1 rises 3 cm in place, then swings: below the 4 cm bar
    feet.place([outside, outside], z, body)
    feet.remember([outside, outside])
    pos, ground = feet.place([outside, inside], z, body)
    assert feet.contacts == 1 and pos[1] == outside and ground == [0.0, 0.0]
    feet.remember(pos)
    pos, _ = feet.place([outside, inside], z, body)
    assert feet.contacts == 1 and pos[1] == outside  # still held: the same meeting
    feet.remember(pos)
    z = [-0.13, -0.07]  # lifted to 6 cm: over the top, it goes where it was planned
    feet.place([outside, inside], z, body)
    pos, ground = feet.place([outside, inside], z, body)
    assert pos[1] == inside and ground[1] == bar.height
    z = [-0.13, -0.09]  # coming down on the bar: it stands on it, the body rises with it
    pos, ground = feet.place([outside, inside], z, body)
    assert pos[1] == inside and ground[1] == bar.height and feet.contacts == 1


def test_a_standing_foot_at_a_bars_edge_is_held_but_is_no_contact():
    m = bar_maze()
    bar = m.bars[0]
    feet = BarFeet(m.bar_at, feet=1)
    body = lambda g: max(gi - zi for gi, zi in zip(g, z))  # noqa: E731
    outside, inside = (bar.x0 - 0.001, 0.4), (bar.x0 + 0.002, 0.4)
    z = [-0.13]
    feet.place([outside], z, body)
    feet.remember([outside])
    pos, ground = feet.place([inside], z, body)  # the body's fit moved it 3 mm, on the floor
    assert feet.contacts == 0 and pos[0] == outside and ground == [0.0]


def test_a_foot_set_down_on_a_bars_edge_line_is_no_contact_until_the_side_stops_its_plan():
    """The servos place a foot to about a millimetre: set down in place on the edge line, its plan
    wanders across it below the top (held each time, the bar never stops it: no contact); a plan
    that goes on more than sim.bar_contact_depth into the side is one contact."""
    m = bar_maze()
    bar = m.bars[0]
    feet = BarFeet(m.bar_at, feet=2)
    body = lambda g: max(gi - zi for gi, zi in zip(g, z))  # noqa: E731
    stand, out, inside = (bar.x1 + 0.05, 0.4), (bar.x1 + 0.0004, 0.4), (bar.x1 - 0.0008, 0.4)
    for z, plan in (([-0.13, -0.07], out), ([-0.13, -0.10], out), ([-0.13, -0.11], inside),
                    ([-0.13, -0.115], out), ([-0.13, -0.12], inside)):  # foot 1 comes down from 6 cm
        pos, _ = feet.place([stand, plan], z, body)
        feet.remember(pos)
    assert feet.contacts == 0 and 1 in feet.held and pos[1] == out
    pos, _ = feet.place([stand, (bar.x1 - feet.contact_depth - 0.001, 0.4)], z, body)
    assert feet.contacts == 1 and pos[1] == out
    feet.remember(pos)
    feet.place([stand, (bar.x1 - 0.01, 0.4)], z, body)
    assert feet.contacts == 1  # the same meeting


def test_a_stance_foot_the_level_body_hangs_off_the_floor_is_no_contact_when_the_body_sinks_onto_it():
    """The body rests level on a foot on the bar, so a stance foot beside it hangs at the bar's
    height; as the bar foot lifts the body sinks onto it and the fit moves it 0.3 mm into the
    footprint (bars.maze, the obstacle gait's 5th step): it stands, in the robot frame."""
    m = bar_maze()
    bar = m.bars[0]
    feet = BarFeet(m.bar_at, feet=2)
    body = lambda g: max(gi - zi for gi, zi in zip(g, z))  # noqa: E731
    on_bar, beside, drifted = (bar.x0 + 0.02, 0.4), (bar.x1 + 0.0002, 0.4), (bar.x1 - 0.0001, 0.4)
    z = [-0.17, -0.17]  # the obstacle gait's stance: foot 0 on the bar holds the body up
    feet.place([on_bar, beside], z, body)
    feet.remember([on_bar, beside])
    z = [-0.165, -0.17]  # foot 0 lifts: the body sinks, foot 1 is below the bar's top
    pos, ground = feet.place([on_bar, beside], z, body)
    assert feet.bottom[1] < bar.height and ground == [bar.height, 0.0]
    feet.remember(pos)
    pos, ground = feet.place([on_bar, drifted], z, body)
    assert feet.contacts == 0 and pos[1] == beside and ground[1] == 0.0


def test_walking_through_a_bar_without_lifting_the_feet_over_it_makes_contacts_and_truth_counts_them():
    """`hexwire scenario --no-obstacle-gait`: the brain walks into the bar as onto a flat floor."""
    run = subprocess.run(HEXWIRE + ["scenario", str(MAZES_DIR / "corridor-bar.maze"), "--no-obstacle-gait", "--json"],
                         capture_output=True, text=True, timeout=300)
    summary = json.loads(run.stdout)
    assert summary["obstacle_contacts"] > 0 and summary["obstacle_gait_s"] == 0, (summary, run.stderr)
    sim = Simulator(bar_maze())
    assert sim.truth(0)["obstacle_contacts"] == 0 and sim.summary()["obstacle_contacts"] == 0
    plain = harness.run(parse(CORRIDOR_BAR.replace("==", "  ")), seed=0, timeout_s=120)
    assert plain.summary["obstacle_contacts"] == 0 and plain.summary["exited"]
