"""Low bars under the feet (the maze's `=` cells, hexwire.maze.Bar): what a foot stands on, and
when a foot meets one. Pure: the body hands in where the feet would go and how high they are.

A swinging foot (raised above the lowest foot in the robot frame in the last step) whose
planned path takes it into a bar's footprint below the bar's top, coming from outside that
footprint, has run into the bar's side: it stays where it met it (held on the floor outside) until
its plan lifts it above the top or takes it out of the footprint again, and that meeting is one
contact once its plan goes more than `contact_depth` (robot.json sim.bar_contact_depth) into the
footprint: the bar then stops the step. A foot is a point here and the footprint's edge a line,
while the servos place a foot only to about a millimetre (an AX-12 unit is 0.29 deg, 0.3-0.7 mm at
the foot, and between two sub-steps' goals the joints go straight in joint space, so a foot set
down or lifted in place wanders up to about 0.8 mm either way of its vertical line): a foot set
down on the edge line crosses it back and forth as it comes down, its plan never more than a
millimetre inside, and the bar does not stop it (a real foot, a 10 mm sphere, rests on the edge).
A foot that comes into the footprint above the top stands on the bar when it comes down: its
ground is the bar's height there. A foot standing on the floor is held the same way at a bar's
edge, but that is no contact: the millimetres the body's fit moves a standing foot by
(the feet never stay exactly where they stood) are no step. Swinging is judged in the robot frame,
not by the height above the floor: the body is modelled level, resting on the feet that push it
highest, so with a foot on a bar the other stance feet hang up to the bar's height above the floor,
and as that foot lifts off the body sinks onto them; they stand, in the gait, and a real body would
tilt onto them instead."""

from __future__ import annotations

from typing import Callable

from hexwire import schemas

BarAt = Callable[[float, float], object]  # (x, y) -> the Bar there, or None
CONTACT_DEPTH_M = float(schemas.robot()["sim"]["bar_contact_depth"])


def depth_in(bar, x: float, y: float) -> float:
    """How far (x, y) lies inside the bar's footprint: its distance to the nearest edge."""
    return min(x - bar.x0, bar.x1 - x, y - bar.y0, bar.y1 - y)


class BarFeet:
    def __init__(self, bar_at: BarAt, feet: int = 6, contact_tol: float = 0.005,
                 contact_depth: float = CONTACT_DEPTH_M):
        self.bar_at = bar_at
        self.contact_tol = contact_tol
        self.contact_depth = contact_depth
        self.lifted = [False] * feet                     # each foot raised above the stance, last step
        self.held: dict[int, tuple[float, float]] = {}   # foot -> where a bar's side holds it
        self.meeting: set[int] = set()  # held feet that were swinging when they met the side, not yet counted
        self.bottom: list[float | None] = [None] * feet  # each foot's height above the floor, last step
        self.where: list[object] = [None] * feet         # the bar each foot was over, last step
        self.last: list[tuple[float, float]] | None = None  # the feet in the world after the last step
        self.contacts = 0

    def place(self, planned: list[tuple[float, float]], z: list[float], height_of) -> tuple[list, list[float]]:
        """The feet's world positions and their ground heights this step, from their planned world
        positions and their heights below the body (negative); height_of(grounds) is the body's
        height above the floor for given grounds (the body rests on the feet that push it highest)."""
        at = [self.bar_at(x, y) for x, y in planned]
        for i, bar in enumerate(at):
            if i in self.held:
                if bar is None or self.bottom[i] is None or self.bottom[i] >= bar.height:
                    del self.held[i]  # the plan took it out of the footprint, or over the top
                    self.meeting.discard(i)
            elif bar is not None and bar is not self.where[i] and self.bottom[i] is not None \
                    and self.bottom[i] < bar.height:
                self.held[i] = self.last[i] if self.last else planned[i]
                if self.lifted[i]:
                    self.meeting.add(i)
            if i in self.meeting and depth_in(bar, *planned[i]) > self.contact_depth:
                self.contacts += 1  # the side stops the step: one contact for the meeting
                self.meeting.discard(i)
        pos = [self.held.get(i, p) for i, p in enumerate(planned)]
        ground = [0.0 if i in self.held or bar is None else bar.height for i, bar in enumerate(at)]
        body = height_of(ground)
        stance = min(z)
        for i in range(len(planned)):
            # the planned height above the floor: what decides whether a held foot is over the top
            self.bottom[i] = body + z[i]
            self.lifted[i] = z[i] > stance + self.contact_tol
            self.where[i] = None if i in self.held else at[i]
        return pos, ground

    def remember(self, world: list[tuple[float, float]]) -> None:
        """Where the feet were after the step (the body moved them): a foot that meets a bar next
        step is held there."""
        self.last = list(world)
