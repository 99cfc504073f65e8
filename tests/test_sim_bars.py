"""Low bars in the simulated world (sim/bars.py, the maze's `=` cells): a foot whose plan takes it
into a bar's side below its top is held there and counts one contact; one that comes over the top
stands on the bar; a walk down a corridor with a bar, with no gait that lifts the feet over it,
makes contacts, which sim/truth and the summary count; a maze without bars is as before."""

from hexwire.maze import parse
from hexwire.sim.bars import BarFeet
from hexwire.sim.scenario import harness
from hexwire.sim.simulator import Simulator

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
    z = [-0.13, -0.10]  # foot 1 swings 3 cm up: below the 4 cm bar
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


def test_walking_through_a_bar_without_lifting_the_feet_over_it_makes_contacts_and_truth_counts_them(tmp_path):
    path = tmp_path / "corridor-bar.maze"
    path.write_text(CORRIDOR_BAR)
    r = harness.run(path, seed=0, timeout_s=120)
    assert r.summary["obstacle_contacts"] > 0, r.summary
    sim = Simulator(bar_maze())
    assert sim.truth(0)["obstacle_contacts"] == 0 and sim.summary()["obstacle_contacts"] == 0
    plain = harness.run(parse(CORRIDOR_BAR.replace("==", "  ")), seed=0, timeout_s=120)
    assert plain.summary["obstacle_contacts"] == 0 and plain.summary["exited"]
