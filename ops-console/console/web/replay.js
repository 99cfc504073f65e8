// hexwire ops console: the Replay view. A recording of the console's --recordings folder (GET
// /api/recordings, /api/replay?file=NAME) is played on a replay clock (play/pause, scrub, 0.25x to
// 10x); the ranges, the truth pose on the maze, the brain panel and the charts follow that clock
// instead of live data, and the brain's outputs recomputed by the replay core are shown beside the
// recorded ones with every divergence marked on the timeline. Live commands are off meanwhile
// (console.js: state.replay). Loaded after console.js and charts.js.
"use strict";

const replay = { doc: null, clock: 0, playing: false, speed: 1, last: null, timer: null };
charts.replay = new Rolling($("chart-replay"), ["recorded heading out", "recomputed heading out", "recorded walk rotation", "recomputed walk rotation"], () => []);
// recorded thick and pale, recomputed thin on top: where they agree, one line inside the other
for (const [k, s] of charts.replay.plot.series.entries()) if (k) { s.width = k % 2 ? 5 : 1.5; s.stroke = () => ["#9db5ea", "#c62828", "#9fd3ad", "#1a7f37"][k - 1]; }
function fitCharts() {
  for (const c of Object.values(charts)) c.plot.setSize({ width: Math.max(300, c.plot.root.parentElement.clientWidth), height: 170 });
}

function lastAt(list, t) {  // index of the last [time, msg] at or before t, -1 if none
  let lo = 0, hi = list.length - 1, found = -1;
  while (lo <= hi) {
    const mid = (lo + hi) >> 1;
    if (list[mid][0] <= t) { found = mid; lo = mid + 1; } else hi = mid - 1;
  }
  return found;
}
const at = (list, t) => { const k = lastAt(list || [], t); return k < 0 ? null : list[k][1]; };

function setMode(replaying) {
  if (replaying && !state.replay) releaseAll();  // never leave the live robot walking: a zero walk, before sends are off
  state.replay = replaying;
  document.body.classList.toggle("replaying", replaying);
  $("btn-replay").classList.toggle("on", replaying);
  $("btn-live").classList.toggle("on", !replaying);
  $("replay-box").hidden = !replaying;
  for (const e of document.querySelectorAll(".not-replayed")) e.hidden = !replaying;  // the panels the replay cannot fill say so
  if (replaying) {
    $("drive-hint").textContent = REPLAY_BLOCKED;
    chartState.replay = { clock: replay.clock };
    fitCharts();
    listRecordings();
  } else {
    pause();
    chartState.replay = null;
    for (const c of Object.values(charts)) { c.cols = c.cols.map(() => []); c.dirty = true; }
    chartState.latest = null;
    state.trail = [];
    $("trail").setAttribute("points", "");
    $("drive-hint").textContent = "Hold W/S, A/D, Q/E (or a pad button) to walk; O turns the obstacle gait on or off; Space stops (latched).";
    if (state.lastMode) show.mode(state.lastMode);
  }
}

async function listRecordings() {
  try {
    const r = await fetch("api/recordings");
    const answer = await r.json();
    if (!r.ok) throw new Error(answer.error);
    const keep = $("replay-file").value;
    $("replay-file").innerHTML = `<option value="">(pick one of ${answer.recordings.length})</option>` + answer.recordings.map((f) =>
      `<option value="${escapeHtml(f.name)}">${escapeHtml(f.name)}${f.duration_s === null ? "" : ` (${f.duration_s.toFixed(0)} s, ${escapeHtml(String(f.maze))})`}</option>`).join("");
    $("replay-file").value = keep;
  } catch (err) { showError("recordings: " + err.message); }
}

async function openRecording(name) {
  pause();
  replay.doc = null;
  $("replay-play").disabled = true;
  $("replay-scrub").disabled = true;
  if (!name) return;
  $("replay-status").textContent = `loading ${name}, the replay core recomputing the brain…`;
  try {
    const r = await fetch(`api/replay?file=${encodeURIComponent(name)}`);
    const doc = await r.json();
    if (!r.ok) throw new Error(doc.error);
    replay.doc = doc;
  } catch (err) {
    $("replay-status").textContent = `refused: ${err.message}`;
    showError("replay: " + err.message);
    return;
  }
  const d = replay.doc;
  $("replay-status").textContent = `${d.file}: robot ${d.robot}, maze ${d.maze_name}, ${d.duration_s.toFixed(1)} s, ` +
    `${d.compared} outputs compared`;
  $("replay-count").textContent = `${d.divergence_count} divergence${d.divergence_count === 1 ? "" : "s"}`;
  $("replay-count").className = "chip " + (d.divergence_count ? "bad" : "ok");
  $("replay-scrub").max = d.duration_s;
  $("replay-scrub").disabled = false;
  $("replay-play").disabled = false;
  $("replay-marks").innerHTML = d.divergences.map((v) =>
    `<span style="left: ${(100 * v.t / Math.max(d.duration_s, 1e-9)).toFixed(3)}%" title="${v.t.toFixed(2)} s ${escapeHtml(v.output)}"></span>`).join("") +
    `<span class="clock" id="replay-clock-mark"></span>`;
  $("replay-divergences").innerHTML = d.divergences.slice(0, 50).map((v) =>
    `<li>${v.t.toFixed(3)} s ${escapeHtml(v.output)} #${v.index}: recorded ${escapeHtml(JSON.stringify(v.recorded))} | recomputed ${escapeHtml(JSON.stringify(v.recomputed))}</li>`).join("") +
    (d.divergence_count > 50 ? `<li>… ${d.divergence_count - 50} more</li>` : "");
  if (d.maze) drawMaze(d.maze);
  loadCharts(d);
  seek(0);
}

function loadCharts(d) {
  for (const c of Object.values(charts)) c.cols = c.cols.map(() => []);
  for (const [t, m] of d.series.sensor_ranges) charts.ranges.add(t, charts.ranges.extract(m));
  for (const [t, m] of d.series.sensor_ground) charts.ground.add(t, charts.ground.extract(m));
  for (const [t, m] of d.series.brain_regulation) for (const c of ["errors", "terms", "commands"]) charts[c].add(t, charts[c].extract(m));
  // recorded and recomputed side by side: one time axis, each series where it has a sample
  const rows = [];
  const push = (list, k, f) => { for (const [t, m] of list) rows.push([t, k, f(m)]); };
  push(d.series.brain_regulation, 0, (m) => m.heading_terms && m.heading_terms.out);
  push(d.recomputed.brain_regulation, 1, (m) => m.heading_terms && m.heading_terms.out);
  push(d.series.cmd_walk, 2, (m) => m.rotation);
  push(d.recomputed.cmd_walk, 3, (m) => m.rotation);
  rows.sort((a, b) => a[0] - b[0] || a[1] - b[1]);
  for (const [t, k, v] of rows) { const vals = [null, null, null, null]; vals[k] = v; charts.replay.add(t, vals); }
  for (const s of charts.replay.plot.series.slice(1)) s.spanGaps = true;
  for (const c of Object.values(charts)) c.dirty = true;
}

function seek(t) {
  const d = replay.doc;
  if (!d) return;
  replay.clock = Math.max(0, Math.min(d.duration_s, t));
  $("replay-scrub").value = replay.clock;
  $("replay-clock").textContent = `${replay.clock.toFixed(2)} s / ${d.duration_s.toFixed(1)} s`;
  const mark = $("replay-clock-mark");
  if (mark) mark.style.left = `${(100 * replay.clock / Math.max(d.duration_s, 1e-9)).toFixed(3)}%`;
  chartState.replay = { clock: replay.clock };
  chartState.latest = replay.clock;
  render(replay.clock);
}

function render(t) {
  const d = replay.doc, s = d.series, rc = d.recomputed;
  const ranges = at(s.sensor_ranges, t);
  if (ranges) show.sensor_ranges(ranges);
  const ground = at(s.sensor_ground, t);
  if (ground) show.sensor_ground(ground);
  const mode = at(s.mode, t);
  if (mode) $("mode-reason").textContent = `recorded mode: ${mode.stopped ? "stopped" : mode.auto ? "auto" : "manual"} (${mode.reason})` +
    (typeof mode.obstacle_gait === "boolean" ? `, obstacle gait ${mode.obstacle_gait ? "on" : "off"}` : "");
  const k = lastAt(s.sim_truth, t);
  if (k >= 0) {
    const m = s.sim_truth[k][1];
    $("truth").textContent = `replay ${t.toFixed(2)} s: x ${m.x.toFixed(3)} m, y ${m.y.toFixed(3)} m, heading ${(m.heading * 180 / Math.PI).toFixed(1)}°, collisions ${m.collisions}`;
    $("bot").style.display = "";
    $("bot").setAttribute("transform", `translate(${m.x} ${m.y}) rotate(${m.heading * 180 / Math.PI})`);
    state.trail = s.sim_truth.slice(0, k + 1).map(([, p]) => [p.x, p.y]);
    $("trail").setAttribute("points", state.trail.map((p) => p.join(",")).join(" "));
    replay.pose = [m.x, m.y, m.heading];
  }
  const reg = at(s.brain_regulation, t), reg2 = at(rc.brain_regulation, t);
  if (reg) show.brain_regulation(reg);
  const dec = at(s.brain_decision, t), dec2 = at(rc.brain_decision, t);
  if (dec) {
    $("decision").textContent = dec.decision.replace("_", " ");
    $("decision-none").hidden = true;
    $("decision-reason").textContent = dec.reason;
  }
  const upto = s.brain_decision.slice(0, lastAt(s.brain_decision, t) + 1).reverse().slice(0, 20);
  $("decisions").innerHTML = upto.map(([dt, m]) => `<li>${dt.toFixed(1)} s ${escapeHtml(m.decision)}: ${escapeHtml(m.reason)}</li>`).join("");
  const walk = at(s.cmd_walk, t), walk2 = at(rc.cmd_walk, t);
  const w = (m) => (m ? `x ${fmt(m.x, 2)} y ${fmt(m.y, 2)} rot ${fmt(m.rotation, 2)}` : "—");
  const out = (m, g) => (m && m[g] ? fmt(m[g].out) : "—");
  const pairs = [
    ["offset (m)", reg && fmt(reg.offset_m), reg2 && fmt(reg2.offset_m)],
    ["heading (rad)", reg && fmt(reg.heading_rad), reg2 && fmt(reg2.heading_rad)],
    ["offset PID out", out(reg, "offset_terms"), out(reg2, "offset_terms")],
    ["heading PID out", out(reg, "heading_terms"), out(reg2, "heading_terms")],
    ["decision", dec ? dec.decision : "—", dec2 ? dec2.decision : "—"],
    ["walk", w(walk), w(walk2)],
  ];
  const before = d.divergences.filter((v) => v.t <= t).length;
  $("replay-compare").innerHTML = `<tr><th></th><th>recorded</th><th>recomputed</th></tr>` + pairs.map(([n, a, b]) =>
    `<tr><td class="name">${n}</td><td>${escapeHtml(String(a ?? "—"))}</td><td class="${(a ?? "—") === (b ?? "—") ? "" : "diff"}">${escapeHtml(String(b ?? "—"))}</td></tr>`).join("") +
    `<tr><td class="name">divergences so far</td><td colspan="2">${before} of ${d.divergence_count}</td></tr>`;
}

function tick() {
  const now = performance.now();
  const dt = replay.last === null ? 0 : (now - replay.last) / 1000;
  replay.last = now;
  seek(replay.clock + dt * replay.speed);
  if (replay.clock >= replay.doc.duration_s) pause();
}
function play() {
  if (!replay.doc) return;
  if (replay.clock >= replay.doc.duration_s) seek(0);
  replay.playing = true;
  replay.last = null;
  clearInterval(replay.timer);
  replay.timer = setInterval(tick, 50);
  $("replay-play").textContent = "Pause";
}
function pause() {
  replay.playing = false;
  clearInterval(replay.timer);
  replay.timer = null;
  $("replay-play").textContent = "Play";
}

$("btn-replay").onclick = () => setMode(true);
$("btn-live").onclick = () => setMode(false);
$("replay-file").onchange = () => openRecording($("replay-file").value);
$("replay-play").onclick = () => (replay.playing ? pause() : play());
$("replay-speed").onchange = () => { replay.speed = Number($("replay-speed").value); };
$("replay-scrub").oninput = () => seek(Number($("replay-scrub").value));

// For the browser tests (read only)
window.hexwireReplay = replay;
