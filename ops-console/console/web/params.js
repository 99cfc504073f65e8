// hexwire ops console: the brain's parameters. GET api/params asks the brain's queryable
// (params/brain) for the parameters in force and gives the schema's fields with their ranges;
// Apply posts only the changed fields to api/params, which the console checks against the schema
// and the brain checks again (relations between fields too): a refusal is shown with its reason
// and who refused. Beside them, api/tune: the step response of the gains in force (hexwire tune
// analyse) and a warning naming each limit of `hexwire tune suggest` a loop misses (tune says which:
// the limits are defined there only). When the gains in force change elsewhere (a "gains" event:
// another console, `hexwire tune suggest --apply`, a restarted brain) they are analysed again.
// Loaded after console.js ($, escapeHtml, fmt).
"use strict";

const paramsState = { fields: [], inForce: null, gains: null };
const PID_GROUPS = ["offset_pid", "heading_pid"];
const gainsOf = (params) => Object.fromEntries(PID_GROUPS.map((g) => [g, params[g]]));
const sameGains = (a, b) => a !== null && b !== null &&
  PID_GROUPS.every((g) => Object.keys({ ...a[g], ...b[g] }).every((k) => a[g][k] === b[g][k]));

function bounds(f) {
  const lo = f.exclusive_minimum !== null ? `${f.exclusive_minimum} <` : f.minimum !== null ? `${f.minimum} ≤` : "";
  const hi = f.exclusive_maximum !== null ? `< ${f.exclusive_maximum}` : f.maximum !== null ? `≤ ${f.maximum}` : "";
  return `${lo} x ${hi}`.trim();
}
const inputId = (f) => `param-${f.group}-${f.field}`;

function renderParams() {
  const rowsHtml = [];
  let group = null;
  for (const f of paramsState.fields) {
    if (f.group !== group) { group = f.group; rowsHtml.push(`<tr><th colspan="3">${escapeHtml(group)}</th></tr>`); }
    const v = paramsState.inForce ? paramsState.inForce[f.group][f.field] : "";
    const min = f.minimum ?? f.exclusive_minimum, max = f.maximum ?? f.exclusive_maximum;
    const input = f.type === "boolean"
      ? `<input id="${inputId(f)}" type="checkbox"${v === true ? " checked" : ""}>`
      : `<input id="${inputId(f)}" type="number" step="${f.type === "integer" ? 1 : "any"}"` +
        `${min !== null && min !== undefined ? ` min="${min}"` : ""}${max !== null && max !== undefined ? ` max="${max}"` : ""} value="${v}">`;
    rowsHtml.push(`<tr title="${escapeHtml(f.description)}"><td class="name">${escapeHtml(f.field)}</td>` +
      `<td>${input}</td><td class="muted range">${escapeHtml(f.type === "boolean" ? "on / off" : bounds(f))}</td></tr>`);
  }
  $("params").innerHTML = rowsHtml.join("");
  for (const f of paramsState.fields) $(inputId(f)).addEventListener(f.type === "boolean" ? "change" : "input", markChanged);
}

// what the page's input for f holds: a boolean's checkbox, else the number typed (anything else as
// text: the server says why)
function inputValue(f) {
  const el = $(inputId(f));
  if (f.type === "boolean") return el.checked;
  const text = el.value.trim();
  return /^-?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$/.test(text) ? Number(text) : text;
}

function markChanged() {
  for (const f of paramsState.fields) {
    $(inputId(f)).classList.toggle("changed", paramsState.inForce !== null && inputValue(f) !== paramsState.inForce[f.group][f.field]);
  }
}

function paramsStatus(text, bad) {
  $("params-status").textContent = text;
  $("params-status").className = bad ? "refused" : "muted";
}

async function loadParams() {  // true when the brain answered
  paramsStatus("asking the brain…", false);
  try {
    const r = await fetch(api("params"));
    const answer = await r.json();
    paramsState.fields = answer.fields || paramsState.fields;
    if (!r.ok) { paramsState.inForce = null; renderParams(); paramsStatus(answer.error, true); return false; }
    paramsState.inForce = answer.params;
    paramsState.gains = gainsOf(answer.params);
    renderParams();
    paramsStatus("the parameters in force", false);
    loadTune();
    return true;
  } catch (err) {
    paramsStatus("the console server did not answer: " + err, true);
    return false;
  }
}

function change() {
  const out = {};
  for (const f of paramsState.fields) {
    const old = paramsState.inForce ? paramsState.inForce[f.group][f.field] : undefined;
    const v = inputValue(f);
    if (v === old) continue;
    (out[f.group] = out[f.group] || {})[f.field] = v;
  }
  return out;
}

async function applyParams() {
  const c = change();
  if (!Object.keys(c).length) { paramsStatus("nothing changed", false); return; }
  paramsStatus("sending to the brain…", false);
  try {
    const r = await fetch(api("params"), { method: "POST", headers: { "Content-Type": "application/json" },
                                          body: JSON.stringify({ change: c }) });
    const answer = await r.json();
    if (!r.ok) { paramsStatus(`refused by the ${answer.by || "console"}: ${answer.error}`, true); return; }
    paramsState.inForce = answer.params;
    paramsState.gains = gainsOf(answer.params);
    renderParams();
    paramsStatus(`applied: ${Object.entries(c).map(([g, o]) => Object.entries(o).map(([k, v]) => `${g}.${k} = ${v}`).join(", ")).join(", ")}`, false);
    loadTune();
  } catch (err) {
    paramsStatus("the console server did not answer: " + err, true);
  }
}

const FIGURES = [["stable", "stable", (v) => (v ? "yes" : "NO: unstable")], ["rise_time_s", "rise time", (v) => `${fmt(v, 2)} s`],
  ["overshoot_pct", "overshoot", (v) => `${fmt(v, 1)} %`], ["settling_time_s", "settling (2 %)", (v) => `${fmt(v, 2)} s`],
  ["steady_state_error", "steady-state error", (v) => fmt(v, 4)], ["gain_margin_db", "gain margin", (v) => `${fmt(v, 1)} dB`, "gain_margin"],
  ["phase_margin_deg", "phase margin", (v) => `${fmt(v, 1)}°`]];
const LOOPS = ["offset", "heading"];

function tuneWarning(misses) {
  const lines = LOOPS.filter((loop) => Object.keys(misses[loop]).length)
    .map((loop) => `${loop} loop: ${Object.values(misses[loop]).join("; ")}`);
  $("tune-warning").hidden = !lines.length;
  $("tune-warning").innerHTML = lines.length
    ? `<div>⚠ The gains in force miss the limits of hexwire tune suggest:</div>` +
      lines.map((l, i) => `<div id="tune-warning-${i}">${escapeHtml(l)}</div>`).join("")
    : "";
}

let tuneAsked = 0;
async function loadTune() {
  const asked = ++tuneAsked;  // a newer question (gains changed meanwhile) wins over an older answer
  $("tune").innerHTML = `<tr><td class="muted">analysing (hexwire tune analyse)…</td></tr>`;
  $("tune-warning").hidden = true;
  try {
    const r = await fetch(api("tune"));
    const answer = await r.json();
    if (asked !== tuneAsked) return;
    if (!r.ok) { $("tune").innerHTML = `<tr><td class="refused">${escapeHtml(answer.error)}</td></tr>`; return; }
    const g = answer.gains, t = answer.target;
    paramsState.gains = g;
    const gains = (p) => `kp ${p.kp} ki ${p.ki} kd ${p.kd}`;
    tuneWarning(Object.fromEntries(LOOPS.map((loop) => [loop, answer.figures[loop].misses])));
    $("tune-target").textContent = `limits (hexwire tune suggest's): overshoot ≤ ${t.max_overshoot_pct} %, ` +
      `phase margin ≥ ${t.min_phase_margin_deg}°, gain margin ≥ ${t.min_gain_margin} (${fmt(20 * Math.log10(t.min_gain_margin), 1)} dB)`;
    const cell = (loop, k, f, limit) => {
      const missed = (limit || k) in answer.figures[loop].misses;
      return `<td id="tune-${loop}-${k}"${missed ? ' class="missed"' : ""}>${escapeHtml(f(answer.figures[loop][k]))}</td>`;
    };
    $("tune").innerHTML = `<tr><th></th><th>offset loop</th><th>heading loop</th></tr>` +
      `<tr><td class="name">gains</td><td>${escapeHtml(gains(g.offset_pid))}</td><td>${escapeHtml(gains(g.heading_pid))}</td></tr>` +
      FIGURES.map(([k, label, f, limit]) => `<tr><td class="name">${label}</td>${cell("offset", k, f, limit)}${cell("heading", k, f, limit)}</tr>`).join("");
  } catch (err) {
    if (asked === tuneAsked) $("tune").innerHTML = `<tr><td class="refused">${escapeHtml(String(err))}</td></tr>`;
  }
}

// the console's prober saw other gains in force than the page knows: analyse them again; reload the
// fields too unless the operator is editing them (then say so)
function gainsInForce(gains) {
  if (paramsState.inForce === null || sameGains(gains, paramsState.gains)) return;
  paramsState.gains = gains;
  if (Object.keys(change()).length) {
    paramsStatus("the gains in force changed elsewhere: Reload from the brain to see them (your edits are kept until then)", true);
    loadTune();
  } else {
    loadParams().then((ok) => ok && paramsStatus("the gains in force changed elsewhere: reloaded", false));
  }
}

$("btn-params-load").onclick = loadParams;
$("btn-params-apply").onclick = applyParams;
loadParams();
