"""Seeded maze generator for the brain's scenario tests and benchmark: perfect mazes (one path
between any two cells, a depth-first carve) and braided ones (walls knocked out to make loops),
written as maze-file text (DESIGN.md "Maze files"), with low bars in straight corridor cells if
asked."""

from __future__ import annotations

import random

SIDES = {"n": (-1, 0), "s": (1, 0), "w": (0, -1), "e": (0, 1)}
OPPOSITE = {"n": "s", "s": "n", "w": "e", "e": "w"}
HEAD = {"n": "^", "e": ">", "s": "v", "w": "<"}


def generate(rows: int, cols: int, seed: int, loops: int = 0, far_start: bool = False, bars: int = 0,
             obstacle_h: float | None = None) -> str:
    """Maze text: a perfect maze of rows x cols cells with one exit gap in the outer wall, the
    start in a random cell (far_start: a cell furthest from the exit) facing an open side;
    `loops` extra interior walls removed; `bars` low bars (`=`) in as many straight corridor cells
    other than the start, as many as there are up to that (`obstacle_h`: their height in the
    header; None: the format's default)."""
    if rows < 1 or cols < 1:
        raise ValueError(f"maze size {rows}x{cols}: rows and cols must be at least 1")
    rng = random.Random(seed)
    walls = {(r, c, s): True for r in range(rows) for c in range(cols) for s in SIDES}

    def knock(r, c, s):
        dr, dc = SIDES[s]
        walls[(r, c, s)] = False
        if 0 <= r + dr < rows and 0 <= c + dc < cols:
            walls[(r + dr, c + dc, OPPOSITE[s])] = False

    seen = {(0, 0)}
    stack = [(0, 0)]
    while stack:
        r, c = stack[-1]
        options = [s for s, (dr, dc) in SIDES.items()
                   if 0 <= r + dr < rows and 0 <= c + dc < cols and (r + dr, c + dc) not in seen]
        if not options:
            stack.pop()
            continue
        s = rng.choice(options)
        knock(r, c, s)
        dr, dc = SIDES[s]
        seen.add((r + dr, c + dc))
        stack.append((r + dr, c + dc))

    interior = sorted(k for k, v in walls.items() if v and k[2] in "se"
                      and 0 <= k[0] + SIDES[k[2]][0] < rows and 0 <= k[1] + SIDES[k[2]][1] < cols)
    for k in rng.sample(interior, min(loops, len(interior))):
        knock(*k)

    border = [(r, 0, "w") for r in range(rows)] + [(r, cols - 1, "e") for r in range(rows)] + \
             [(0, c, "n") for c in range(cols)] + [(rows - 1, c, "s") for c in range(cols)]
    exit_cell = rng.choice(border)
    knock(*exit_cell)

    start = (rng.randrange(rows), rng.randrange(cols))
    if far_start:
        dist = {exit_cell[:2]: 0}
        frontier = [exit_cell[:2]]
        while frontier:
            nxt = []
            for r, c in frontier:
                for s, (dr, dc) in SIDES.items():
                    cell = (r + dr, c + dc)
                    if not walls[(r, c, s)] and cell not in dist and 0 <= cell[0] < rows and 0 <= cell[1] < cols:
                        dist[cell] = dist[(r, c)] + 1
                        nxt.append(cell)
            frontier = nxt
        far = max(dist.values())
        start = rng.choice(sorted(cell for cell, d in dist.items() if d == far))
    facing = rng.choice([s for s in SIDES if not walls[(start[0], start[1], s)]])
    if bars < 0:
        raise ValueError(f"bars {bars}: must be 0 or more")
    straight = [(r, c) for r in range(rows) for c in range(cols) if (r, c) != start
                and {s for s in SIDES if not walls[(r, c, s)]} in ({"n", "s"}, {"w", "e"})]
    barred = set(rng.sample(straight, min(bars, len(straight)))) if bars else set()

    name = f"gen-{rows}x{cols}-s{seed}" + (f"-l{loops}" if loops else "") + ("-far" if far_start else "") + \
        (f"-b{len(barred)}" if bars else "")
    lines = ["# hexwire maze v1", f"# name: {name}",
             "# tile: 0.80"] + ([f"# obstacle_h: {obstacle_h:g}"] if obstacle_h is not None else [])
    for r in range(rows):
        lines.append("+" + "".join(("--" if walls[(r, c, "n")] else "  ") + "+" for c in range(cols)))
        row = ""
        for c in range(cols):
            mark = HEAD[facing] + " " if (r, c) == start else "==" if (r, c) in barred else "  "
            row += ("|" if walls[(r, c, "w")] else " ") + mark
        lines.append(row + ("|" if walls[(r, cols - 1, "e")] else " "))
    lines.append("+" + "".join(("--" if walls[(rows - 1, c, "s")] else "  ") + "+" for c in range(cols)))
    return "\n".join(lines) + "\n"
