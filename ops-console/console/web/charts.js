// hexwire ops console: rolling charts (uPlot, vendored in web/ with its licence) of the ranges, the
// ground ahead, the regulation, the bus use and the poll rates. The x axis is run time (s, from each message's
// stamp_ns); the window is the last WINDOW_S, redrawn at most every REDRAW_MS; BUFFER_S are kept,
// so Pause freezes the window and the slider scrolls back through them. A null reading is a gap,
// never a zero. Loaded after console.js (telemetryListeners, runTime, $).
"use strict";

const WINDOW_S = 30;
const BUFFER_S = 300;
const REDRAW_MS = 100;
const COLOURS = ["#2456c7", "#c62828", "#1a7f37", "#b26a00", "#7b3fb3", "#0f8a8a", "#555b66", "#d4489a", "#6d8a00"];
const PID_TERMS = ["p", "i", "d"];

function series(labels) {
  return [{ label: "t (s)", value: (u, v) => (v === null ? "—" : v.toFixed(2)) },
    ...labels.map((label, k) => ({ label, stroke: COLOURS[k % COLOURS.length], width: 1.5, spanGaps: false,
                                   value: (u, v) => (v === null || v === undefined ? "—" : v.toFixed(3)) }))];
}

// The y range of the values in view, padded, never narrower than MIN_SPAN (uPlot's default
// for values that are all 0 is 0..100, which would flatten a regulator holding the centre).
const MIN_SPAN = 0.02;
function yRange(u, lo, hi) {
  if (lo === null || hi === null || !Number.isFinite(lo) || !Number.isFinite(hi)) return [0, 1];
  const pad = Math.max((hi - lo) * 0.08, (MIN_SPAN - (hi - lo)) / 2, 0);
  return [lo - pad, hi + pad];
}

class Rolling {
  // One chart: its columns (x, then one per series) and its uPlot.
  constructor(el, labels, extract) {
    this.labels = labels;
    this.extract = extract;     // message -> [values] in the labels' order (null: no reading)
    this.cols = [[], ...labels.map(() => [])];
    this.dirty = false;
    this.plot = new uPlot({ width: Math.max(300, el.clientWidth), height: 170, series: series(labels),
                            scales: { x: { time: false }, y: { range: yRange } }, legend: { live: true }, cursor: { drag: { x: true, y: false } } },
                          this.cols, el);
  }
  add(t, values) {
    const xs = this.cols[0];
    if (t === null || (xs.length && t < xs[xs.length - 1])) return;  // out of order (or no clock yet)
    xs.push(t);
    values.forEach((v, k) => this.cols[k + 1].push(typeof v === "number" && Number.isFinite(v) ? v : null));
    this.dirty = true;
  }
  trim(now) {
    const xs = this.cols[0];
    let cut = 0;
    while (cut < xs.length && xs[cut] < now - BUFFER_S) cut++;
    if (cut) for (const c of this.cols) c.splice(0, cut);
  }
  draw(lo, hi) {
    this.plot.batch(() => {
      if (this.dirty) this.plot.setData(this.cols, false);
      this.plot.setScale("x", { min: lo, max: hi });
    });
    this.dirty = false;
  }
}

const charts = {};
const chartState = { replay: null, paused: false, pausedAt: null, latest: null, redraws: 0, since: performance.now(), rate: 0 };

function makeCharts() {
  charts.ranges = new Rolling($("chart-ranges"), RANGES.map(([, label]) => label), (m) => RANGES.map(([name]) => rangeOf(name, m[name])));
  charts.ground = new Rolling($("chart-ground"), ["height (m)"], (m) => [m.height_m]);
  charts.errors = new Rolling($("chart-errors"), ["offset (m)", "heading (rad)"], (m) => [m.offset_m, m.heading_rad]);
  charts.terms = new Rolling($("chart-terms"),
    [...PID_TERMS.map((t) => `offset ${t}`), ...PID_TERMS.map((t) => `heading ${t}`)],
    (m) => [...PID_TERMS.map((t) => m.offset_terms && m.offset_terms[t]), ...PID_TERMS.map((t) => m.heading_terms && m.heading_terms[t])]);
  charts.commands = new Rolling($("chart-commands"), ["offset out", "heading out", "walk x", "walk y", "walk rotation"],
    (m) => [m.offset_terms && m.offset_terms.out, m.heading_terms && m.heading_terms.out,
            m.command && m.command.x, m.command && m.command.y, m.command && m.command.rotation]);
  charts.bus = new Rolling($("chart-bus"), ["motor", "sensor"], (m) => ["motor", "sensor"].map((u) => (m.bus_use && typeof m.bus_use[u] === "number" ? 100 * m.bus_use[u] : null)));
  charts.poll = new Rolling($("chart-poll"), ["motor", "sensor"], (m) => ["motor", "sensor"].map((u) => m.poll_hz && m.poll_hz[u]));
}

const FEEDS = { sensor_ranges: ["ranges"], sensor_ground: ["ground"], brain_regulation: ["errors", "terms", "commands"], edge_stats: ["bus", "poll"] };
telemetryListeners.push((name, msg) => {
  const targets = FEEDS[name];
  if (chartState.replay) return;
  if (!targets || !charts.ranges) return;
  const t = runTime(msg.stamp_ns);
  if (t === null) return;
  for (const c of targets) charts[c].add(t, charts[c].extract(msg));
  if (chartState.latest === null || t > chartState.latest) chartState.latest = t;
});

function windowEnd() {
  if (chartState.replay) return chartState.replay.clock;  // replay.js: the replay clock
  if (!chartState.paused) return chartState.latest;
  return chartState.pausedAt - Number($("scroll").value);
}

function redraw() {
  if (chartState.latest === null) return;
  const hi = windowEnd();
  for (const c of Object.values(charts)) {
    if (!chartState.paused && !chartState.replay) c.trim(chartState.latest);
    if (c.dirty || chartState.paused || c.lastHi !== hi) { c.draw(hi - WINDOW_S, hi); c.lastHi = hi; }
  }
  chartState.redraws++;
  const now = performance.now();
  if (now - chartState.since >= 1000) {
    chartState.rate = (1000 * chartState.redraws) / (now - chartState.since);
    chartState.redraws = 0;
    chartState.since = now;
    $("charts-rate").textContent = chartState.paused ? "paused" : `${chartState.rate.toFixed(0)} redraws/s`;
  }
}

$("btn-pause").onclick = () => {
  chartState.paused = !chartState.paused;
  $("btn-pause").textContent = chartState.paused ? "Resume" : "Pause";
  $("btn-pause").classList.toggle("on", chartState.paused);
  $("scroll-label").hidden = !chartState.paused;
  if (chartState.paused) {
    chartState.pausedAt = chartState.latest;
    const first = Math.min(...Object.values(charts).map((c) => (c.cols[0].length ? c.cols[0][0] : Infinity)));
    $("scroll").max = Math.max(0, Math.floor((chartState.pausedAt ?? 0) - first - WINDOW_S));
    $("scroll").value = 0;
    $("scroll-out").textContent = "0 s";
  }
};
$("scroll").oninput = () => { $("scroll-out").textContent = `${$("scroll").value} s`; };

window.addEventListener("resize", () => {
  for (const c of Object.values(charts)) c.plot.setSize({ width: Math.max(300, c.plot.root.parentElement.clientWidth), height: 170 });
});

makeCharts();
setInterval(redraw, REDRAW_MS);
// For the browser tests: the charts' columns and redraw rate (read only).
window.hexwireCharts = { charts, state: chartState };
