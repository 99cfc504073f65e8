// hexwire ops console: telemetry from /api/events (Server-Sent Events), commands to /api/command.
// The edge's deadman stops the robot 500 ms after walk commands stop, so a held key or pad button
// repeats its command every REPEAT_MS, and release, blur, a hidden tab and closing send a zero walk.
// Stop (the button or Space) is the latch, cmd/stop, in any mode: the edge stops the robot, goes to
// manual and ignores every walk until Release; the page shows the latch from the edge's mode message.
"use strict";

const REPEAT_MS = 100;
const STOP_RESEND_MS = 1000;  // a Stop the edge has not confirmed is sent again this often
const STOP_TRIES = 5;
const DEADZONE = 0.15;         // a gamepad stick within this of its centre is at rest
const PAD_POLL_MS = 50;        // the gamepad is read this often (the Gamepad API has no events for axes)
const PAD_STOP_BUTTON = 1;     // standard mapping: the right face button (B / circle) is the Stop
const SERVER_SILENT_MS = 1000; // the server sends the link's health every 250 ms: a second without any event is a lost server
const PING_MS = 1000;          // the page's round trip to the console server is measured this often
const KEYS = { w: { x: 1 }, s: { x: -1 }, a: { y: 1 }, d: { y: -1 }, q: { rotation: 1 }, e: { rotation: -1 } };
const GAIT_KEY = "o";          // toggles the obstacle gait (cmd/obstacle_gait), as its button does
const GAIT_TITLE = "obstacle gait on or off (O), as the commander in manual mode: the feet lift high enough to step over a bar";
const RANGES = [  // name, label, full scale of the bar (m)
  ["ir_down", "IR down", 0.3], ["ir_fl", "IR front-left", 1.5], ["ir_bl", "IR back-left", 1.5],
  ["ir_fr", "IR front-right", 1.5], ["ir_br", "IR back-right", 1.5], ["lidar", "LIDAR", 5.0]];
// The LIDAR-Lite reports a fixed small distance when nothing returns (robot.json sensors.lidar
// no_return_cm, from /api/state): shown as "no echo" and charted as a gap, never as a wall that close.
let lidarNoReturnM = 0.01;
const rangeOf = (name, v) => (v === null || v === undefined || (name === "lidar" && v <= lidarNoReturnM + 1e-9) ? null : v);
const ROLES = ["edge", "brain", "recorder"];
const $ = (id) => document.getElementById(id);
// The robot this page shows and drives: the URL names it (?robot=hex2); none is the console's own.
const ROBOT = new URLSearchParams(location.search).get("robot");
const api = (path) => (ROBOT ? `api/${path}?robot=${encodeURIComponent(ROBOT)}` : `api/${path}`);
const state = { auto: null, stopped: false, stopReason: "", stopWanted: null, stopTimer: null, stopUnconfirmed: false,
                held: new Set(), walking: false, timer: null, inflight: 0, seenAt: {}, alive: {},
                trail: [], maze: null, decisions: [], debug: [], gone: {}, origin: null,
                pad: { x: 0, y: 0, rotation: 0 }, padIndex: null, padStopDown: false, replay: false,
                server: { up: false, lastEvent: 0, rttMs: null }, link: null, readonly: false, speedEdited: false,
                anchor: null, decided: false };
// In Replay (replay.js) the page shows a recording: live commands are off (the Stop stays live).
const REPLAY_BLOCKED = "Replay: live commands are disabled (the Stop still works); back to Live to drive.";
const READONLY_BLOCKED = "Read-only link: this page cannot command the robot.";
const telemetryListeners = [];  // (name, msg) for every telemetry message: the charts (charts.js)
// Run time: seconds since the first robot-clock message the console received (the server's origin)
const runTime = (stampNs) => (state.origin === null ? null : (stampNs - state.origin) / 1e9);

// ---- commands ------------------------------------------------------------------------------
function showError(text) { $("error-text").textContent = text; $("error").hidden = false; }
$("error-close").onclick = () => { $("error").hidden = true; };

// Commands go out one after another, never side by side: the server handles requests on
// several threads, so a repeat sent just before a stop could otherwise overtake it and keep the
// robot walking until the edge's deadman.
let lastSend = Promise.resolve();
// A walk waiting behind the command in flight: a newer walk takes its place, so a slow answer never
// lets an old walk (the stick already released) reach the edge late with a fresh stamp.
let queuedWalk = null;
function send(cmd) {
  if (state.readonly) { $("drive-hint").textContent = READONLY_BLOCKED; return Promise.resolve(false); }
  if (state.replay && cmd.kind !== "stop") { $("drive-hint").textContent = REPLAY_BLOCKED; return Promise.resolve(false); }
  if (cmd.kind === "walk" && queuedWalk) { queuedWalk.cmd = cmd; return queuedWalk.promise; }
  state.inflight++;
  const slot = { cmd };
  if (cmd.kind === "walk") queuedWalk = slot;
  slot.promise = lastSend.then(() => {
    if (queuedWalk === slot) queuedWalk = null;
    return post(slot.cmd);
  });
  lastSend = slot.promise.catch(() => {});
  return slot.promise;
}

async function post(cmd) {
  try {
    const r = await fetch(api("command"), { method: "POST", headers: { "Content-Type": "application/json" },
                                           body: JSON.stringify(cmd) });
    const answer = await r.json();
    if (!r.ok) { showError("refused: " + answer.error); return false; }
    $("sent").textContent = describe(answer.name, answer.message);
    if (answer.name === "cmd_servo_speed") state.speedEdited = false;
    return true;
  } catch (err) {
    showError("the console server did not answer: " + err);
    return false;
  } finally { state.inflight--; }
}

function describe(name, m) {
  if (name === "cmd_walk") return `walk x ${m.x} y ${m.y} rotation ${m.rotation}`;
  if (name === "mode_set") return `mode ${m.auto ? "auto" : "manual"} asked`;
  if (name === "cmd_servo_speed") return `servo speed ${m.speed}`;
  if (name === "cmd_stop") return m.engaged ? "Stop engaged" : "Stop released";
  if (name === "cmd_obstacle_gait") return `obstacle gait ${m.engaged ? "on" : "off"} asked`;
  return name.replace("cmd_", "");
}

function heldWalk() {
  const gain = Number($("gain").value);
  const w = { x: 0, y: 0, rotation: 0 };
  for (const k of state.held) for (const [axis, v] of Object.entries(KEYS[k])) w[axis] += v;
  for (const axis in w) w[axis] += state.pad[axis];
  for (const axis in w) w[axis] = Math.round(Math.max(-1, Math.min(1, w[axis])) * gain * 100) / 100;
  return { kind: "walk", ...w };
}

const padActive = () => state.pad.x !== 0 || state.pad.y !== 0 || state.pad.rotation !== 0;
function drive() {
  for (const b of document.querySelectorAll("#pad button[data-key]")) b.classList.toggle("held", state.held.has(b.dataset.key));
  if (state.held.size || padActive()) {
    state.walking = true;
    send(heldWalk());
    if (!state.timer) state.timer = setInterval(() => { if (state.inflight < 3) send(heldWalk()); }, REPEAT_MS);
  } else {
    clearInterval(state.timer);
    state.timer = null;
    if (state.walking) { state.walking = false; send({ kind: "walk", x: 0, y: 0, rotation: 0 }); }
  }
}

function releaseAll() {  // nothing held any more: a zero walk if the page was driving
  state.held.clear();
  state.pad = { x: 0, y: 0, rotation: 0 };
  drive();
}

// ---- the Stop latch ----------------------------------------------------------------------------
// Engage goes out at once, beside the queue of walks: once the edge has it, walks from anyone are
// ignored, so no walk can overtake it. It is sent again until the edge's mode message confirms it.
function stopLatch() {
  if (state.readonly) { showError(READONLY_BLOCKED); return; }
  state.held.clear();
  state.pad = { x: 0, y: 0, rotation: 0 };
  clearInterval(state.timer);
  state.timer = null;
  state.walking = false;
  for (const b of document.querySelectorAll("#pad button[data-key]")) b.classList.remove("held");
  wantStop(true);
}
function wantStop(engaged) {
  state.stopWanted = engaged;
  state.stopUnconfirmed = false;
  clearInterval(state.stopTimer);
  let tries = 1;
  const sendIt = () => (engaged ? post : send)({ kind: "stop", engaged });
  sendIt();
  state.stopTimer = setInterval(() => {
    if (state.stopWanted === null) { clearInterval(state.stopTimer); return; }
    if (tries++ >= STOP_TRIES) { clearInterval(state.stopTimer); state.stopUnconfirmed = true; renderStop(); return; }
    sendIt();
  }, STOP_RESEND_MS);
  renderStop();
}
function renderStop() {
  const waiting = state.stopWanted !== null;
  $("stopped").hidden = !state.stopped && !waiting;
  $("stopped").classList.toggle("pending", waiting);
  if (waiting) {
    $("stopped-title").textContent = state.stopWanted ? "STOP SENT" : "RELEASING";
    $("stopped-reason").textContent = state.stopUnconfirmed
      ? `the edge has not confirmed it after ${STOP_TRIES} tries: is the edge running?` : "waiting for the edge to confirm";
  } else if (state.stopped) {
    $("stopped-title").textContent = "STOPPED";
    $("stopped-reason").textContent = state.stopReason;
  }
  $("btn-release").hidden = !state.stopped;
  $("pad").classList.toggle("disabled", state.auto === true || state.stopped);
}

function press(key) {
  if (state.readonly) { $("drive-hint").textContent = READONLY_BLOCKED; return; }
  if (state.replay) { $("drive-hint").textContent = REPLAY_BLOCKED; return; }
  if (state.stopped) { $("drive-hint").textContent = "The Stop is engaged: the edge ignores every walk. Release it first."; return; }
  if (state.auto === true) { $("drive-hint").textContent = "Auto mode: the brain drives. Switch to Manual to steer."; return; }
  if (!state.held.has(key)) { state.held.add(key); drive(); }
}
function release(key) { if (state.held.delete(key)) drive(); }

// The obstacle gait: the commander of manual mode asks for the opposite of the gait in force that
// the edge's mode message reports (what the motor unit last ACKed); the edge takes it by cmd/walk's rules.
function gaitBlocked() {
  return state.readonly ? READONLY_BLOCKED : state.replay ? REPLAY_BLOCKED
    : state.stopped ? "The Stop is engaged: the edge holds the obstacle gait as it is. Release it first."
    : state.auto === true ? "Auto mode: the brain commands the obstacle gait. Switch to Manual to set it." : "";
}
function toggleGait() {
  const blocked = gaitBlocked();
  if (blocked) { $("drive-hint").textContent = blocked; return; }
  send({ kind: "obstacle_gait", engaged: !(state.lastMode && state.lastMode.obstacle_gait === true) });
}
function renderGait(m) {
  const known = typeof m.obstacle_gait === "boolean";
  $("gait-in-force").textContent = !known ? "not reported by this edge" : m.obstacle_gait ? "ON (feet lift high)" : "off";
  $("btn-obstacle").classList.toggle("on", known && m.obstacle_gait);
  const blocked = gaitBlocked();
  $("btn-obstacle").disabled = Boolean(blocked);
  $("btn-obstacle").title = blocked || GAIT_TITLE;
}

document.addEventListener("keydown", (ev) => {
  if (ev.target instanceof HTMLInputElement || ev.ctrlKey || ev.metaKey || ev.altKey) return;
  const key = ev.key.toLowerCase();
  if (key === " ") { ev.preventDefault(); if (!ev.repeat) stopLatch(); } else if (key in KEYS) { ev.preventDefault(); press(key); }
  else if (key === GAIT_KEY) { ev.preventDefault(); if (!ev.repeat) toggleGait(); }
});
document.addEventListener("keyup", (ev) => {
  const key = ev.key.toLowerCase();
  if (key === " ") ev.preventDefault();  // Space is the Stop: never also a click on a focused button (Release)
  else if (key in KEYS) release(key);
});
for (const b of document.querySelectorAll("#pad button[data-key]")) {
  b.addEventListener("pointerdown", (ev) => { b.setPointerCapture(ev.pointerId); press(b.dataset.key); });
  for (const t of ["pointerup", "pointercancel", "lostpointercapture"]) b.addEventListener(t, () => release(b.dataset.key));
}
// ---- the gamepad (the browser's Gamepad API) ---------------------------------------------------
// Left stick: translation (up = forward, left = left); right stick: rotation (left = counter-
// clockwise); the deadzone keeps a stick at rest still. The stick's walk joins the keys' and goes
// out through the same repeat (REPEAT_MS) and the same server path; back to rest sends the zero
// walk, as a released key does. B (button 1) is the latched Stop. A pad that disconnects while it
// drives stops the walk at once.
const dead = (v) => (typeof v === "number" && Math.abs(v) > DEADZONE ? Math.sign(v) * (Math.abs(v) - DEADZONE) / (1 - DEADZONE) : 0);
function readPad() {
  const pads = navigator.getGamepads ? Array.from(navigator.getGamepads() || []) : [];
  let gp = state.padIndex === null ? null : pads.find((p) => p && p.index === state.padIndex && p.connected);
  if (!gp) {
    if (state.padIndex !== null) {  // it went away
      state.padIndex = null;
      $("gamepad").textContent = "Gamepad disconnected: walk stopped.";
      if (padActive()) { state.pad = { x: 0, y: 0, rotation: 0 }; drive(); }
    }
    gp = pads.find((p) => p && p.connected && p.mapping === "standard") || pads.find((p) => p && p.connected);
    if (!gp) return;
    state.padIndex = gp.index;
    state.padStopDown = false;
  }
  const stopDown = Boolean(gp.buttons[PAD_STOP_BUTTON] && gp.buttons[PAD_STOP_BUTTON].pressed);
  if (stopDown && !state.padStopDown) stopLatch();
  state.padStopDown = stopDown;
  const want = { x: -dead(gp.axes[1]), y: -dead(gp.axes[0]), rotation: -dead(gp.axes[2]) };
  for (const k in want) want[k] = Math.round(want[k] * 100) / 100 || 0;
  const moving = want.x !== 0 || want.y !== 0 || want.rotation !== 0;
  const blocked = state.replay ? "Replay: live commands are disabled" : state.stopped ? "the Stop is engaged: release it first" : state.auto === true ? "auto mode: the brain drives" : "";
  $("gamepad").textContent = `Gamepad ${gp.id.slice(0, 40)}: ` + (blocked && moving ? `ignored, ${blocked}.`
    : moving ? `walk x ${want.x} y ${want.y} rotation ${want.rotation}` : "at rest (left stick walks, right stick turns, B stops)");
  const next = blocked ? { x: 0, y: 0, rotation: 0 } : want;
  const changed = next.x !== state.pad.x || next.y !== state.pad.y || next.rotation !== state.pad.rotation;
  const was = padActive();
  state.pad = next;
  if (changed && (was !== padActive() || !state.timer)) drive();  // start, or stop; the repeat sends the rest
}
setInterval(readPad, PAD_POLL_MS);
window.addEventListener("gamepaddisconnected", readPad);

$("btn-stop").onclick = stopLatch;
$("btn-release").onclick = () => wantStop(false);
window.addEventListener("blur", () => { if (state.held.size) releaseAll(); });
document.addEventListener("visibilitychange", () => { if (document.hidden && state.held.size) releaseAll(); });
window.addEventListener("pagehide", () => {  // keepalive: the request outlives the page; JSON as every command
  if (state.walking) fetch(api("command"), { method: "POST", keepalive: true, headers: { "Content-Type": "application/json" },
                                            body: JSON.stringify({ kind: "walk", x: 0, y: 0, rotation: 0 }) });
});

$("btn-auto").onclick = () => {
  if (state.stopped) { showError("the Stop is engaged: the edge stays in manual until it is released (Release)"); return; }
  releaseAll();
  send({ kind: "mode", auto: true });
};
$("btn-manual").onclick = () => send({ kind: "mode", auto: false });
$("btn-neutral").onclick = () => send({ kind: "neutral" });
$("btn-obstacle").onclick = toggleGait;
$("speed").oninput = () => { state.speedEdited = true; };
$("btn-speed").onclick = () => {
  const text = $("speed").value.trim();
  const speed = /^-?\d+$/.test(text) ? Number(text) : text;  // anything else: the server says what is wrong
  send({ kind: "servo_speed", speed });
};
$("gain").oninput = () => { $("gain-out").textContent = $("gain").value; };

// ---- telemetry -------------------------------------------------------------------------------
const fmt = (v, digits = 3) => (v === null || v === undefined ? "—" : typeof v === "number" ? v.toFixed(digits) : String(v));
const rows = (table, pairs) => {
  $(table).innerHTML = pairs.map(([k, v]) => `<tr><td class="name">${escapeHtml(String(k))}</td><td>${escapeHtml(String(v))}</td></tr>`).join("");
};
function escapeHtml(s) { return s.replace(/[&<>"]/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" }[c])); }

$("ranges").innerHTML = RANGES.map(([name, label]) =>
  `<tr><td class="name">${label}</td><td><div class="bar" id="bar-${name}"><div></div></div></td>` +
  `<td class="num" id="range-${name}">—</td></tr>`).join("");

const show = {
  sensor_ranges(m) {
    for (const [name, , full] of RANGES) {
      const v = rangeOf(name, m[name]);
      $(`range-${name}`).textContent = v !== null ? `${v.toFixed(3)} m` : m[name] === null ? "out" : "no echo";
      $(`bar-${name}`).classList.toggle("none", v === null);
      $(`bar-${name}`).firstChild.style.width = v === null ? "0" : `${Math.min(100, (100 * v) / full)}%`;
    }
  },
  sensor_ground(m) {  // the ground ahead (requirement 18): null is the down IR out of range, unknown, never 0
    const known = typeof m.height_m === "number";
    $("ground").textContent = known ? `${m.height_m.toFixed(3)} ${m.unit} above the floor` : "unknown (down IR out of range)";
    $("ground-ahead").textContent = known && typeof m.ahead_m === "number" ? `${m.ahead_m.toFixed(2)} ${m.unit} ahead of the body centre` : "";
  },
  mode(m) {
    state.lastMode = m;
    state.auto = m.auto;
    state.stopped = m.stopped;
    state.stopReason = m.reason;
    if (state.stopWanted === m.stopped) { state.stopWanted = null; clearInterval(state.stopTimer); }
    $("mode-chip").textContent = m.stopped ? "STOPPED" : m.auto ? "AUTO" : "MANUAL";
    $("mode-chip").className = "chip " + (m.stopped ? "bad" : m.auto ? "auto" : "ok");
    $("btn-auto").classList.toggle("on", m.auto);
    $("btn-manual").classList.toggle("on", !m.auto);
    $("mode-reason").textContent = m.reason;
    renderSpeed(m);
    renderGait(m);
    if ((m.auto || m.stopped) && state.held.size) { state.held.clear(); drive(); }
    $("drive-hint").textContent = state.readonly ? READONLY_BLOCKED : m.stopped ? "The Stop is engaged: the edge ignores every walk. Release it first."
      : m.auto ? "Auto mode: the brain drives; Space or Stop stops it." : "Hold W/S, A/D, Q/E (or a pad button) to walk; O turns the obstacle gait on or off; Space stops (latched).";
    renderStop();
    renderNodes();  // without the edge's token the mode is unknown, whatever its last message said
  },
  cmd_walk(m) { $("walk").textContent = `x ${fmt(m.x, 2)} y ${fmt(m.y, 2)} rotation ${fmt(m.rotation, 2)} from ${m.source}`; },
  brain_decision(m) {
    $("decision").textContent = m.decision.replace("_", " ");
    $("decision-none").hidden = true;
    const where = m.tile ? " at " + whereInMaze(m) : "";
    const open = m.openings ? " | open: " + ["left", "ahead", "right"].map((s) => `${s} ${fmt(m.openings[s])}`).join(", ") : "";
    $("decision-reason").textContent = m.reason + where + open;
    const t = runTime(m.stamp_ns);
    state.decisions.unshift(`${t === null ? "?" : t.toFixed(1)} s ${m.decision}: ${m.reason}`);
    state.decisions.length = Math.min(state.decisions.length, 20);
    $("decisions").innerHTML = state.decisions.map((d) => `<li>${escapeHtml(d)}</li>`).join("");
  },
  brain_regulation(m) {
    const t = (x) => `p ${fmt(x.p)} i ${fmt(x.i)} d ${fmt(x.d)} → ${fmt(x.out)}`;
    rows("regulation", [["offset", `${fmt(m.offset_m)} m`], ["heading", `${fmt(m.heading_rad)} rad`],
      ["offset PID", t(m.offset_terms)], ["heading PID", t(m.heading_terms)],
      ["command", `x ${fmt(m.command.x, 2)} y ${fmt(m.command.y, 2)} rot ${fmt(m.command.rotation, 2)}`]]);
  },
  motor_status(m) {
    const s = m.servo_status;
    const pairs = [["rotating", m.busy_rotating ? "yes (strict rotation)" : "no"]];
    if (s) {
      const missing = [];
      for (let id = 1; id <= 18; id++) if (!s.answering.includes(id)) missing.push(id);
      pairs.push(["servos", `${s.answering.length}/18 answering` + (missing.length ? `, missing ${missing.join(" ")}` : "")],
        ["duplicated", s.duplicated.join(" ") || "none"], ["in error", s.error.join(" ") || "none"],
        ["last error", s.last_error_id ? `id ${s.last_error_id} flags 0x${s.last_error_flags.toString(16)}` : "none"],
        ["hottest", `${s.max_temperature_c} °C`], ["lowest supply", `${fmt(s.min_voltage_v, 1)} V`],
        ["bus", `${s.rx_timeouts} timeouts, ${s.rx_bad_packets} bad packets`], ["steps", s.step_count]);
    } else pairs.push(["servos", "no status read yet"]);
    rows("motor", pairs);
  },
  motor_debug(m) {
    if (!m.text) return;
    state.debug.unshift(`#${m.unit_seq} ${m.text}`);
    state.debug.length = Math.min(state.debug.length, 30);
    $("debug").innerHTML = state.debug.map((d) => `<li>${escapeHtml(d)}</li>`).join("");
  },
  edge_stats(m) {
    const per = (o, f) => Object.entries(o).map(([u, v]) => `${u} ${f(v)}`).join(", ");
    const pairs = [["frames", m.frames], ["parity failures", m.parity_failures], ["FAIL / no ACK", m.fails],
      ["retries", m.retries], ["dropped commands", m.dropped_commands], ["poll rate", per(m.poll_hz, (v) => `${v.toFixed(1)} Hz`)],
      ["bus use", per(m.bus_use, (v) => `${(100 * v).toFixed(0)} %`)]];
    for (const [k, v] of Object.entries(m.errors || {})) pairs.push([k, v]);
    rows("stats", pairs);
  },
  sim_truth(m) {
    state.lastTruth = m;
    $("truth").textContent = `x ${m.x.toFixed(3)} m, y ${m.y.toFixed(3)} m, heading ${(m.heading * 180 / Math.PI).toFixed(1)}°, ` +
      `collisions ${m.collisions}${m.exited ? ", exited" : ""}`;
    $("bot").style.display = "";
    $("bot").setAttribute("transform", `translate(${m.x} ${m.y}) rotate(${m.heading * 180 / Math.PI})`);
    const last = state.trail[state.trail.length - 1];
    if (!last || Math.hypot(last[0] - m.x, last[1] - m.y) > 0.01) {
      state.trail.push([m.x, m.y]);
      if (state.trail.length > 3000) state.trail.shift();
      $("trail").setAttribute("points", state.trail.map((p) => p.join(",")).join(" "));
      if (!state.maze) fitView(state.trail);
    }
  },
};

// The servo speed the edge has in force (mode.servo_speed, when this edge says it): shown, put in
// the field unless the operator is editing it, and Set off where the edge would drop it (auto: the
// brain owns the speed), saying why.
function renderSpeed(m) {
  const known = typeof m.servo_speed === "number";
  $("speed-in-force").textContent = !known ? "not reported by this edge" : m.auto ? `${m.servo_speed} (auto: the brain's)` : `${m.servo_speed}`;
  if (known && !state.speedEdited && document.activeElement !== $("speed")) $("speed").value = m.servo_speed;
  const blocked = state.readonly ? READONLY_BLOCKED : m.auto ? "Auto: the brain owns the servo speed and the edge drops the console's; switch to Manual to set it." : "";
  $("btn-speed").disabled = Boolean(blocked);
  $("btn-speed").title = blocked || "send this servo speed to the motor unit (cmd/servo_speed)";
  if (blocked) $("speed-hint").textContent = blocked;
  else if (state.speedRange) $("speed-hint").textContent = state.speedRange;
}

// The brain's tile and facing in the maze's frame (frames.js). The anchor is the maze's start until
// the brain begins a new map after its first: then the simulator's truth pose of that moment, if
// fresh; without one the brain's own frame is all there is, and the page says so.
function whereInMaze(m) {
  if (/a new map/.test(m.reason) && state.decided) {
    const t = state.lastTruth, fresh = t && age("sim_truth") !== null && age("sim_truth") < 1;
    state.anchor = fresh && state.maze ? mazeAnchor(t.x, t.y, t.heading, state.maze.tile) : null;
  }
  state.decided = true;
  const own = `tile ${m.tile.join(",")} facing ${m.facing} in the brain's own map`;
  if (!state.anchor) return own + (state.maze ? " (the maze's frame is not known: the brain began a new map away from its start)" : "");
  const p = brainToMaze(m.tile, m.facing, state.anchor);
  return `maze tile ${p.tile.join(",")} (east, north from the south-west tile) facing ${p.facing} [${own}]`;
}

function fitView(points) {
  const xs = points.map((p) => p[0]), ys = points.map((p) => p[1]);
  frame(Math.min(...xs) - 0.5, Math.min(...ys) - 0.5, Math.max(...xs) + 0.5, Math.max(...ys) + 0.5);
}
function frame(x0, y0, x1, y1) {  // maze y points north; the SVG's y points down
  $("view").setAttribute("viewBox", `${x0} ${-y1} ${x1 - x0} ${y1 - y0}`);
  $("view-flip").setAttribute("transform", "scale(1 -1)");
}

function drawMaze(m) {
  state.maze = m;
  if (!state.decided && m.start) state.anchor = mazeAnchor(m.start[0], m.start[1], m.start_heading, m.tile);
  const pad = 0.1;
  frame(-pad, -pad, m.width + pad, m.height + pad);
  $("walls").innerHTML = m.segments.map(([x0, y0, x1, y1]) => `<line x1="${x0}" y1="${y0}" x2="${x1}" y2="${y1}"></line>`).join("");
  $("truth-age").textContent = `(simulator, maze ${m.name})`;
}

function onEvent(ev) {
  const e = JSON.parse(ev.data);
  state.server.lastEvent = Date.now();
  if (e.type === "link") { state.link = e; renderNodes(); return; }
  if (e.type === "new_run") { if (typeof newRun === "function") newRun(); return; }
  if (e.type === "gains") { if (typeof gainsInForce === "function") gainsInForce(e.gains); return; }
  if (e.type === "alive") {
    state.alive = e.alive;
    state.gone = {};
    for (const [role, s] of Object.entries(e.gone || {})) state.gone[role] = Date.now() - 1000 * s;
    renderNodes();
    return;
  }
  if (e.type === "origin") { state.origin = e.stamp_ns; return; }
  if (e.type === "msg" && show[e.name]) {
    state.seenAt[e.name] = Date.now();
    if (state.replay) return;  // the page shows the recording
    if (e.name === "sensor_ranges" || e.name === "edge_stats") state.lastStamp = e.msg.stamp_ns;
    show[e.name](e.msg);
    for (const f of telemetryListeners) f(e.name, e.msg);
  }
}

function age(name) {
  const t = state.seenAt[name];
  return t === undefined ? null : (Date.now() - t) / 1000;
}
// A node's chip is green while it holds a liveliness token, grey with "last seen N s ago" once its
// token has gone, grey "not seen" when it never had one. The mode is the edge's: unknown without it.
const ago = (t) => `${Math.max(0, Math.round((Date.now() - t) / 1000))} s ago`;
// Without the console server nothing on the page is known any more: every chip and the mode go grey
// at once. Without the robot's samples (the server's link health) the edge and the mode go grey.
const serverUp = () => state.server.up && Date.now() - state.server.lastEvent < SERVER_SILENT_MS;
function renderNodes() {
  // a robot whose run is over (hexwire run: out, restarting) has no link to lose: its edge was stopped
  const server = serverUp(), link = state.link, lost = server && link !== null && link.lost && link.ever && !state.runOver;
  const chips = ROLES.map((role) => {
    const up = server && (state.alive[role] || []).length > 0 && !(role === "edge" && lost);
    const label = !server ? `${role} ?` : role === "edge" && lost ? `edge: no sample for ${link.newest_age_s.toFixed(1)} s`
      : up ? role : state.gone[role] !== undefined ? `${role} last seen ${ago(state.gone[role])}` : `${role} not seen`;
    return `<span class="chip ${up ? "ok" : "gone"}" id="node-${role}"${server ? "" : ' title="the console server is unreachable: not known"'}>${label}</span>`;
  });
  const truth = age("sim_truth");
  const simUp = server && truth !== null && truth < 1;
  chips.push(`<span class="chip ${simUp ? "ok" : "gone"}" id="node-sim">` +
    `${!server ? "sim ?" : truth === null ? "sim not seen" : truth < 1 ? "sim" : `sim last seen ${truth.toFixed(0)} s ago`}</span>`);
  const html = chips.join(" ");
  if (html !== state.chipsHtml) { state.chipsHtml = html; $("nodes").innerHTML = html; }  // four times a second: only a change costs
  const edgeUp = (state.alive.edge || []).length > 0;
  // the edge's token gone says more than a silent link (which a stall past the lease turns into it)
  const unknown = !server ? "console server unreachable" : !edgeUp ? "edge gone" : lost ? "robot link lost" : "";
  if (unknown && (state.auto !== undefined || !server)) {
    $("mode-chip").textContent = `mode unknown (${unknown})`;
    $("gait-in-force").textContent = `unknown (${unknown})`;
    $("btn-obstacle").classList.remove("on");
    $("mode-chip").className = "chip gone";
    const silent = lost ? `no sample from the robot for ${link.newest_age_s.toFixed(1)} s` : "";
    $("mode-reason").textContent = !server ? "the console server does not answer: nothing on this page is live"
      : edgeUp ? silent
      : [state.gone.edge !== undefined ? `the edge was last seen ${ago(state.gone.edge)}` : "no edge seen", silent]
          .filter(Boolean).join("; ");
  } else if (!unknown && state.lastMode && $("mode-chip").classList.contains("gone")) show.mode(state.lastMode);
  renderLink(server, lost);
  const t = state.lastStamp === undefined ? null : runTime(state.lastStamp);
  $("runtime").textContent = t === null ? "run time —" : `run time ${t.toFixed(0)} s`;
  $("runtime").className = "chip " + (t === null || !edgeUp || unknown ? "gone" : "");
  const label = (id, name) => { if (state.replay) { $(id).textContent = "(replay)"; return; } const a = age(name); $(id).textContent = a === null ? "(none yet)" : a < 1 ? "" : `(${a.toFixed(0)} s old)`; };
  label("ranges-age", "sensor_ranges");
  label("stats-age", "edge_stats");
}
setInterval(renderNodes, 250);

// The two links: this page to the console server (the event stream, a ping every second) and the
// console server to the robot (the server's link health: newest sample, round trip, reconnects).
function renderLink(server, lost) {
  if (!server) {
    $("link").textContent = state.server.up ? "console server not answering" : "console server unreachable, retrying";
    $("link").className = "chip bad";
  } else {
    $("link").textContent = "connected";
    $("link").className = "chip ok";
    $("link").title = `this page's link to the console server: round trip ${state.server.rttMs === null ? "—" : state.server.rttMs.toFixed(0) + " ms"}`;
  }
  const l = state.link;
  const chip = $("robot-link");
  if (!server || !l) { chip.textContent = "robot link ?"; chip.className = "chip gone"; }
  else if (!l.ever) { chip.textContent = "robot link: no sample yet"; chip.className = "chip gone"; }
  else {
    const rtt = l.rtt_ms === null ? "rtt —" : `rtt ${l.rtt_ms.toFixed(1)} ms`;
    const back = l.since_back_s === null ? "" : `, back ${l.since_back_s.toFixed(0)} s`;
    chip.textContent = lost ? `robot link LOST (no sample for ${l.newest_age_s.toFixed(1)} s)`
      : `robot link ok: newest ${(1000 * l.newest_age_s).toFixed(0)} ms, ${rtt}, ${l.reconnects} reconnects${back}`;
    chip.className = "chip " + (lost ? "bad" : "ok");
    chip.title = `round trip to ${l.rtt_to || "the robot"}${l.rtt_error ? ": " + l.rtt_error : ""}; page to server ` +
      `${state.server.rttMs === null ? "—" : state.server.rttMs.toFixed(0) + " ms"}; lost after ${l.lost_after_s} s without a sample`;
  }
  $("link-lost").hidden = !(lost || (!server && state.server.lastEvent > 0));
  if (!server) {
    $("link-lost-title").textContent = "CONSOLE SERVER UNREACHABLE";
    $("link-lost-text").textContent = "this page shows nothing live: everything is grey until the server answers again";
  } else if (lost) {
    $("link-lost-title").textContent = "ROBOT LINK LOST";
    $("link-lost-text").textContent = `no sample from the robot for ${l.newest_age_s.toFixed(1)} s (the edge's deadman stops a driven robot after ${l.lost_after_s} s)`;
  }
}

async function ping() {
  const t0 = performance.now();
  try {
    const r = await fetch("api/ping", { cache: "no-store" });
    if (r.ok) state.server.rttMs = performance.now() - t0;
  } catch (err) { state.server.rttMs = null; }
}
setInterval(ping, PING_MS);

function connect() {
  const es = new EventSource(api("events"));
  es.onopen = () => { state.server.up = true; state.server.lastEvent = Date.now(); renderNodes(); };
  es.onerror = () => { state.server.up = false; renderNodes(); };
  es.onmessage = onEvent;
}

fetch(api("state")).then(async (r) => {
  const s = await r.json();
  if (!r.ok) throw new Error(s.error);
  $("robot").textContent = s.robot;
  if (s.servo_speed) {
    $("speed").min = s.servo_speed.min;
    $("speed").max = s.servo_speed.max;
    state.speedRange = `AX-12 units, ${s.servo_speed.min}..${s.servo_speed.max} (the motor unit's range)`;
    $("speed-hint").textContent = state.speedRange;
  }
  if (s.access === "viewer") {
    state.readonly = true;
    document.body.classList.add("read-only-page");
    $("readonly").hidden = false;
    for (const b of document.querySelectorAll("#drive button, #drive input, #btn-params-apply, #btn-release, #btn-new-run")) b.disabled = true;
    $("drive-hint").textContent = READONLY_BLOCKED;
  }
  state.runControl = Boolean(s.run_control);
  if (typeof s.lidar_no_return_m === "number") lidarNoReturnM = s.lidar_no_return_m;
  document.title = `hexwire ${s.robot} ops console`;
  if (s.maze) fetch(api("maze")).then((r) => r.json()).then(drawMaze);
}).catch((err) => showError("the console server did not answer: " + err));
connect();
renderNodes();

// ---- several robots: the ones the console sees by liveliness, and a switch between them ------------
// A robot whose edge, brain and simulator tokens have all gone is listed as gone, never as live.
async function renderRobots() {
  try {
    const r = await fetch("api/robots");
    const answer = await r.json();
    const current = ROBOT || answer.default;
    const pick = $("robot-pick");
    pick.innerHTML = answer.robots.map((b) => {
      const label = b.live ? b.robot : b.gone_s !== null ? `${b.robot} (gone, last seen ${Math.round(b.gone_s)} s ago)` : `${b.robot} (not live)`;
      return `<option value="${escapeHtml(b.robot)}"${b.robot === current ? " selected" : ""} class="${b.live ? "live" : "gone"}">${escapeHtml(label)}</option>`;
    }).join("");
    pick.title = `${answer.robots.filter((b) => b.live).length} robots live`;
  } catch (err) { /* the link chip says the server is unreachable */ }
}
$("robot-pick").onchange = () => {
  releaseAll();  // never leave the robot we drove walking
  location.search = `?robot=${encodeURIComponent($("robot-pick").value)}`;
};
renderRobots();
setInterval(renderRobots, 2000);
