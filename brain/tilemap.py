"""The brain's tile map and the exploration that gets it out of any maze with an exit.

Tiles are 0.8 m squares in the brain's own frame: the start tile is (0, 0) and the robot starts
facing north (+y); east is +x. Each edge between two tiles is open, a wall, or not seen yet; an
exit is a ray (tile, direction): from that tile straight on is out of the maze (the LIDAR saw no
wall down that line, or the robot walked out along it). The map is immutable: every change
returns a new map.

Planning (`plan`) is Dijkstra over (tile, facing) through the visited tiles, a tile costing 1 and
a quarter turn TURN_COST. When an exit is known and reachable, the goal is the nearest point of
its ray (the shortest way out). Otherwise the goal is the cheapest frontier: an open edge into a
tile not visited yet, or an edge of a visited tile not seen yet (looking costs only the turn, and
between equals looking wins: it walks no tile). Entering an unvisited tile costs the step, plus
DEPTH_COST for each tile it lies inside the known extent of the map (the bounding box of the tiles
visited or seen), less OUTWARD_BONUS on its edge: the exit is a gap in the outer wall, and the
edge of what is known is where the outer wall can be, so frontiers there go first (measured on the
tile graph, tests/test_brain_planner.py: over 500 generated mazes this walks about 8 % fewer tiles
than the reference nearest-frontier explorer's default order; without it, about 15 % more). Ties
go ahead, then left, right, around. Every goal reached visits a tile, settles an edge or leaves, and a finite maze has
finitely many of both, so the robot reaches every reachable tile, the way out included, whatever
loops the maze has; only when no frontier is left is the maze known to have no exit."""

from __future__ import annotations

import heapq
from dataclasses import dataclass, field

N, E, S, W = 0, 1, 2, 3
NAMES = "nesw"
STEP = {N: (0, 1), E: (1, 0), S: (0, -1), W: (-1, 0)}
TURN_COST = 0.5
OUTWARD_BONUS = 0.5    # a frontier into a tile on the edge of the known extent costs this much less
DEPTH_COST = 3.0       # and one this many tiles inside it costs this much more per tile
UNSEEN_COST = 10.0     # looking at an unseen edge costs this beyond the turn: only when no frontier is near

Tile = tuple[int, int]


def neighbour(tile: Tile, d: int, k: int = 1) -> Tile:
    dx, dy = STEP[d]
    return tile[0] + k * dx, tile[1] + k * dy


def edge_key(tile: Tile, d: int) -> tuple[Tile, Tile]:
    a, b = tile, neighbour(tile, d)
    return (a, b) if a <= b else (b, a)


def relative(facing: int, turn: int) -> int:
    """Absolute direction of `turn` quarter turns counter-clockwise from `facing` (1 = left)."""
    return (facing - turn) % 4


def on_ray(ray: tuple[Tile, int], tile: Tile) -> bool:
    """Whether `tile` is on the ray's line, at its origin or beyond it."""
    (ox, oy), d = ray
    dx, dy = STEP[d]
    tx, ty = tile[0] - ox, tile[1] - oy
    return tx * dy == ty * dx and tx * dx + ty * dy >= 0


@dataclass(frozen=True)
class TileMap:
    edges: dict = field(default_factory=dict)     # edge_key -> True (open) / False (wall); never mutated
    visited: dict = field(default_factory=dict)   # tile -> visit count; never mutated
    exits: frozenset = frozenset()                # (tile, direction): straight on from there is outside

    def edge(self, tile: Tile, d: int) -> bool | None:
        return self.edges.get(edge_key(tile, d))

    def with_edge(self, tile: Tile, d: int, is_open: bool) -> "TileMap":
        edges = dict(self.edges)
        edges[edge_key(tile, d)] = is_open
        exits = self.exits if is_open else frozenset(r for r in self.exits if not self._blocks(r, tile, d))
        return TileMap(edges, self.visited, exits)

    @staticmethod
    def _blocks(ray: tuple[Tile, int], tile: Tile, d: int) -> bool:
        """A wall on `tile`'s side d lies across the ray's line."""
        rd = ray[1]
        if d == rd:
            return on_ray(ray, tile)
        if d == (rd + 2) % 4:
            return on_ray(ray, neighbour(tile, d))
        return False

    def with_visit(self, tile: Tile) -> "TileMap":
        visited = dict(self.visited)
        visited[tile] = visited.get(tile, 0) + 1
        return TileMap(self.edges, visited, self.exits)

    def with_exit(self, tile: Tile, d: int) -> "TileMap":
        """Straight on from `tile` along d is out of the maze (the edges on the way are open)."""
        if (tile, d) in self.exits:
            return self
        m = self if self.edge(tile, d) else self.with_edge(tile, d, True)
        return TileMap(m.edges, m.visited, m.exits | {(tile, d)})

    def without_exits_through(self, tile: Tile, d: int) -> "TileMap":
        """Forget the exits along d whose line runs through `tile` (a wall was seen ahead of it)."""
        kept = frozenset(r for r in self.exits if not (r[1] == d and on_ray(r, tile)))
        return self if kept == self.exits else TileMap(self.edges, self.visited, kept)

    def with_run(self, tile: Tile, d: int, open_tiles: int) -> "TileMap":
        """What the LIDAR measured from `tile` along d: `open_tiles` edges open, then a wall. Edges
        already settled are kept (seen from close by, they are the better measure)."""
        m = self.without_exits_through(tile, d)
        for k in range(open_tiles + 1):
            t = neighbour(tile, d, k)
            if m.edge(t, d) is None:
                m = m.with_edge(t, d, k < open_tiles)
        return m

    def is_frontier(self, tile: Tile, d: int) -> bool:
        state = self.edge(tile, d)
        if state is None:
            return True
        return state and neighbour(tile, d) not in self.visited

    def exit_at(self, tile: Tile, d: int) -> bool:
        return any(r[1] == d and on_ray(r, tile) for r in self.exits)

    def extent(self) -> tuple[int, int, int, int] | None:
        """(min x, min y, max x, max y) over the tiles visited and those behind their settled edges
        (what the LIDAR settled further away is left out: a corridor seen to its end does not make
        the tiles in it the inside of the map)."""
        tiles = list(self.visited)
        for a, b in self.edges:
            if a in self.visited or b in self.visited:
                tiles += (a, b)
        if not tiles:
            return None
        xs, ys = [t[0] for t in tiles], [t[1] for t in tiles]
        return min(xs), min(ys), max(xs), max(ys)

    def as_dict(self) -> dict:
        """JSON form: walls and openings as [x, y, direction] of their south-west tile, visits,
        exits as [x, y, direction]."""
        walls, openings = [], []
        for (a, b), is_open in sorted(self.edges.items()):
            d = N if b[1] > a[1] else E
            (openings if is_open else walls).append([a[0], a[1], NAMES[d]])
        out = {"walls": walls, "openings": openings,
               "visited": [[t[0], t[1], n] for t, n in sorted(self.visited.items())]}
        if self.exits:
            out["exits"] = [[t[0], t[1], NAMES[d]] for t, d in sorted(self.exits)]
        return out


@dataclass(frozen=True)
class Plan:
    turn: int | None       # quarter turns to make now (0 = go ahead, 1 = left, -1 = right, 2 = around)
    goal: Tile | None      # the tile whose edge is the goal
    goal_dir: int | None
    kind: str              # "exit", "unvisited", "unseen" or "none"
    cost: float = 0.0


_TURNS = ((1, TURN_COST), (-1, TURN_COST), (2, 2 * TURN_COST))


def depth(ext, t: Tile) -> int:
    """How many tiles `t` lies inside the known extent: 0 on its edge (or beyond it), 1 one tile in..."""
    if ext is None:
        return 0
    return max(0, min(t[0] - ext[0], ext[2] - t[0], t[1] - ext[1], ext[3] - t[1]))


def frontier_cost(ext, t: Tile) -> float:
    """What entering the unvisited tile `t` adds to the way there: the step, DEPTH_COST a tile it
    lies inside the known extent, less OUTWARD_BONUS on the extent's edge (the way out is a gap in
    the outer wall, so the edge of what is known is where it can be)."""
    k = depth(ext, t)
    return 1.0 + DEPTH_COST * k - (OUTWARD_BONUS if k == 0 else 0.0)


def plan(m: TileMap, tile: Tile, facing: int) -> Plan:
    """The first move towards the way out if one is known and reachable, else towards the cheapest
    frontier (module docstring). The votes before a decision ask the same question several times
    over (an equal map, the same tile and facing): the last answer is kept and given again."""
    global _last_plan
    last = _last_plan
    if last is not None and last[1] == tile and last[2] == facing and (last[0] is m or last[0] == m):
        return last[3]
    p = _plan(m, tile, facing)
    _last_plan = (m, tile, facing, p)
    return p


_last_plan: tuple | None = None   # (map, tile, facing, plan) of plan's last call


def _plan(m: TileMap, tile: Tile, facing: int) -> Plan:
    if m.exits:
        p = _search(m, tile, facing, exits=True)
        if p.turn is not None:
            return p
    return _search(m, tile, facing, exits=False)


def _search(m: TileMap, tile: Tile, facing: int, exits: bool) -> Plan:
    ext = None if exits else m.extent()
    start = (tile, facing)
    best = {start: 0.0}
    first: dict = {start: None}
    order = 0
    # (cost, preference, order, goal kind or None, tile, facing); goals are entries of their own
    heap = [(0.0, 0, order, None, tile, facing)]
    while heap:
        cost, _, _, kind, t, f = heapq.heappop(heap)
        if kind is not None:
            move = first[(t, f)]
            return Plan(0 if move is None else move, t, f, kind, cost)
        if cost > best[(t, f)]:
            continue
        if exits:
            if m.exit_at(t, f):
                order += 1
                heapq.heappush(heap, (cost, 0, order, "exit", t, f))
        elif m.is_frontier(t, f):
            if m.edge(t, f) is None:
                order += 1
                heapq.heappush(heap, (cost + UNSEEN_COST, 0, order, "unseen", t, f))
            else:
                order += 1
                heapq.heappush(heap, (cost + frontier_cost(ext, neighbour(t, f)), 1, order, "unvisited", t, f))
        moves = []
        if m.edge(t, f) and (neighbour(t, f) in m.visited or neighbour(t, f) == tile):
            moves.append((neighbour(t, f), f, 1.0, 0))
        for turn, c in _TURNS:
            moves.append((t, relative(f, turn), c, turn))
        for nt, nf, c, turn in moves:
            key = (nt, nf)
            nc = cost + c
            if nc < best.get(key, float("inf")):
                best[key] = nc
                first[key] = turn if first[(t, f)] is None else first[(t, f)]
                order += 1
                heapq.heappush(heap, (nc, 2, order, None, nt, nf))
    return Plan(None, None, None, "none")
