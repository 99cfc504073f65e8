// hexwire ops console: the run under `hexwire run` (GET /api/run, the supervisor's word on each
// robot's run). When this page's robot has left the maze the stack stays up: the page says "out in
// N s" and offers a new run (POST /api/run: hexwire run restarts the robot's simulator, brain and
// edge, and with one robot the recorder); the new_run event then clears what the page kept of the
// last run. Loaded last.
"use strict";

const RUN_POLL_MS = 1000;

function runText(r) {
  if (r.state === "out") {
    const t = r.out_s === null ? "?" : r.out_s.toFixed(0);
    return r.exited ? `${r.robot} out in ${t} s (${r.collisions} collisions, path ${r.path_m === null ? "?" : r.path_m.toFixed(2)} m): run ${r.run} is over`
      : `${r.robot}: the simulator stopped by itself after ${t} s: run ${r.run} is over`;
  }
  if (r.state === "restarting") return `${r.robot}: a new run is starting…`;
  if (r.state === "failed") return `${r.robot}: the new run did not come up: ${r.why}`;
  return `${r.robot}: run ${r.run}`;
}

async function pollRun() {
  if (!state.runControl) return;
  try {
    const r = await fetch(api("run"));
    const answer = await r.json();
    if (!r.ok) throw new Error(answer.error);
    const mine = answer.robots.find((b) => b.robot === (ROBOT || $("robot").textContent));
    if (!mine) return;
    state.runOver = mine.state !== "running";
    $("run").hidden = mine.state === "running";
    $("run").className = "run " + mine.state;
    $("run-text").textContent = runText(mine);
    $("btn-new-run").hidden = mine.state === "restarting";
    $("btn-new-run").title = `start ${mine.robot}'s run again: hexwire run restarts its ${answer.restarts.join(", ")}`;
  } catch (err) { /* the link chip says when the server is unreachable */ }
}
setInterval(pollRun, RUN_POLL_MS);

$("btn-new-run").onclick = async () => {
  if (state.readonly) { showError(READONLY_BLOCKED); return; }
  try {
    const r = await fetch(api("run"), { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify({ new_run: true }) });
    const answer = await r.json();
    if (!r.ok) throw new Error(answer.error);
    $("run-text").textContent = "a new run is starting…";
    $("btn-new-run").hidden = true;
  } catch (err) { showError("new run: " + err.message); }
};

// What the page kept of the last run goes: trail, decisions, debug text, run time, charts, the
// brain's frame (its new map begins at the maze's start again).
function newRun() {
  state.trail = [];
  $("trail").setAttribute("points", "");
  $("bot").style.display = "none";
  state.decisions = [];
  $("decisions").innerHTML = "";
  state.debug = [];
  $("debug").innerHTML = "";
  state.origin = null;
  state.lastStamp = undefined;
  state.seenAt = {};
  state.decided = false;
  state.lastMode = null;
  if (state.maze && state.maze.start) state.anchor = mazeAnchor(state.maze.start[0], state.maze.start[1], state.maze.start_heading, state.maze.tile);
  $("decision").textContent = "—";
  $("decision-reason").textContent = "";
  $("decision-none").hidden = false;
  for (const c of Object.values(charts)) { c.cols = c.cols.map(() => []); c.dirty = true; }
  chartState.latest = null;
  pollRun();
}
