// hexwire ops console: the brain's pose in the maze's frame. The brain keeps its own map: the tile
// where it squared up and began the map is (0, 0) and it faced "n" there, whatever the maze's
// north (brain_decision's schema). The maze's frame is the simulator's truth frame: x east, y north
// from the maze's south-west corner, tiles counted (east, north) from the south-west tile. The
// anchor ties the two: the maze tile and heading where the brain's map began (the maze's start,
// or the truth pose when the brain began a new map elsewhere). Pure functions; loaded first.
"use strict";

const QUARTERS = ["e", "n", "w", "s"];   // counter-clockwise from east, as headings are

// A pose in metres and radians (truth frame) -> {tile: [east, north], quarter: 0..3}
function mazeAnchor(x, y, heading, tileM) {
  const q = ((Math.round(heading / (Math.PI / 2)) % 4) + 4) % 4;
  return { tile: [Math.floor(x / tileM), Math.floor(y / tileM)], quarter: q };
}

// The brain's tile and facing -> the maze's, given the anchor of the brain's map. The brain's "n"
// is the anchor's heading: every vector turns by (anchor quarter - 1) quarters counter-clockwise.
function brainToMaze(tile, facing, anchor) {
  const k = (((anchor.quarter - 1) % 4) + 4) % 4;
  let [e, n] = tile;
  for (let i = 0; i < k; i++) [e, n] = [-n, e];
  const q = QUARTERS.indexOf(facing);
  return { tile: [anchor.tile[0] + e, anchor.tile[1] + n], facing: q < 0 ? null : QUARTERS[(q + k) % 4] };
}
