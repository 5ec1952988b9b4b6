// The operator's page: polls /api/state, shows the episodes, sends answers to /api/answer.
"use strict";
// The page lives at /TOKEN/ (the address gains-gym printed): every request to this server
// goes under it, so each API call and video carries the experiment's token (web/server.py).
const PAGE_BASE = location.pathname.replace(/[^/]*$/, "");
const serverFetch = window.fetch.bind(window);
window.fetch = (url, options) => serverFetch(
  typeof url === "string" && url.startsWith("/") && !url.startsWith(PAGE_BASE)
    ? PAGE_BASE + url.slice(1) : url, options);

const POLL_MS = 600;
const COLORS = ["#2f6fd6", "#d6542f", "#2fa86b", "#9b4fd6", "#d6a62f", "#2fb8d6",
                "#d62f8a", "#6b7d2f", "#7d4a2f", "#4a4a4a", "#8fa0ff", "#ff8f8f"];
const $ = (selector) => document.querySelector(selector);

let state = null;
let shownQuery = null;      // query_id whose episodes and form are on screen
let answeredQuery = null;   // query_id this page has had accepted
let lastPosterior = null;
let historyKey = null;
let failures = 0;
let robotMode = false;      // the shown query has no video: a person watches the robot itself
let lastRobotAnswer = null; // "unsafe" or "answer": what this page last sent in that mode
let clockOffset = 0;        // server time minus this browser's time (seconds)
let unsafeArmed = 0;        // Date.now() of the first click on "Unsafe, stop" (0: not armed)
const UNSAFE_CONFIRM_MS = 3000;
const MAX_NOTES = 2000;

function fmt(x) {
  if (x === null || x === undefined) return "–";
  if (typeof x !== "number") return String(x);
  return Math.abs(x) >= 1e4 || (Math.abs(x) < 1e-3 && x !== 0) ? x.toExponential(3) : +x.toPrecision(4) + "";
}

function el(tag, attrs = {}, children = []) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "text") node.textContent = v; else node.setAttribute(k, v);
  }
  for (const c of children) node.append(c);
  return node;
}

function svgEl(tag, attrs = {}) {
  const node = document.createElementNS("http://www.w3.org/2000/svg", tag);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  return node;
}

function names(n) {
  return state && state.space ? state.space.names : Array.from({length: n}, (_, k) => `a${k + 1}`);
}

function gainsTable(table, gains, other) {
  table.replaceChildren();
  if (!gains) return;
  const labels = names(gains.length);
  gains.forEach((v, k) => {
    const changed = other && Math.abs(other[k] - v) > 1e-12;
    table.append(el("tr", {}, [el("td", {text: labels[k]}),
      el("td", {class: "v" + (changed ? " changed" : ""), text: fmt(v)})]));
  });
}

function metricsTable(metrics) {
  const table = el("table", {class: "metrics"});
  for (const [k, v] of Object.entries(metrics || {})) {
    table.append(el("tr", {}, [el("td", {text: k}), el("td", {class: "v", text: fmt(v)})]));
  }
  return table;
}

function media(container, video, metrics, emptyText) {
  container.replaceChildren();
  if (video) {
    container.append(el("video", {src: video, controls: "", autoplay: "", muted: "", loop: "",
                                  playsinline: "", preload: "auto"}));
  } else if (metrics) {
    container.append(el("p", {class: "muted", text: "No video for this problem; the episode's metrics:"}),
                     metricsTable(metrics));
  } else {
    container.append(el("div", {class: "none", text: emptyText}));
  }
  const v = container.querySelector("video");
  if (v) { v.muted = true; v.play().catch(() => {}); }
}

function showEpisodes(q) {
  const i = q.iteration;
  $("#current .num").textContent = `(${i + 1})`;
  media($("#current .media"), q.video, q.metrics, "no episode");
  gainsTable($("#current .gains"), q.gains, q.previous);
  $("#previous .num").textContent = q.previous ? `(${i})` : "";
  media($("#previous .media"), q.previous_video, q.previous_metrics,
        "This is the first episode.");
  if (window.GainsViewer) {  // the recorded poses first, the MP4 when it is ready
    if (q.poses) GainsViewer.show(q, $("#current .media"), $("#previous .media"));
    else GainsViewer.hide();
  }
  gainsTable($("#previous .gains"), q.previous, null);
}

function units(n) {
  return state && state.space && state.space.units ? state.space.units : Array(n).fill("");
}

function signed(d) {
  return (d > 0 ? "+" : d < 0 ? "\u2212" : "") + fmt(Math.abs(d));
}

// No video: the gains in physical units (last -> this, the change), the metrics, a timer.
function showRobot(q) {
  const i = q.iteration;
  const total = state.experiment.iterations;
  $("#robot .num").textContent = total ? `${i + 1} of ${total}` : `${i + 1}`;
  const body = $("#robot-gains tbody");
  body.replaceChildren();
  const gains = q.gains || [], prev = q.previous;
  const labels = names(gains.length), unit = units(gains.length);
  let changed = 0;
  gains.forEach((v, k) => {
    const old = prev ? prev[k] : null;
    const diff = old === null || old === undefined ? null : v - old;
    const moved = diff !== null && Math.abs(diff) > 1e-12 * Math.max(1, Math.abs(v));
    if (moved) changed += 1;
    const now = el("td", {class: "v now" + (moved ? " changed" : ""), text: fmt(v)});
    const change = el("td", {class: "v diff" + (moved ? " changed" : ""),
                             text: moved ? `${diff > 0 ? "\u25b2" : "\u25bc"} ${signed(diff)}` : (prev ? "=" : "–")});
    if (moved) change.setAttribute("aria-label", `changed by ${signed(diff)}`);
    body.append(el("tr", {class: moved ? "changed" : "", "data-gain": labels[k]}, [
      el("th", {scope: "row", text: labels[k]}),
      el("td", {class: "v old", text: prev ? fmt(old) : "–"}),
      now, change,
      el("td", {class: "unit", text: unit[k] || ""})]));
  });
  $("#changed-summary").textContent = prev
    ? `${changed} of ${gains.length} gains changed since the last episode (highlighted: last \u2192 this).`
    : "First episode: nothing to compare with yet.";
  const metrics = q.metrics || {}, pm = q.previous_metrics || {};
  const keys = Object.keys(metrics);
  const mbody = $("#robot-metrics tbody");
  mbody.replaceChildren();
  for (const k of keys) {
    mbody.append(el("tr", {}, [el("th", {scope: "row", text: k}),
      el("td", {class: "v", text: fmt(metrics[k])}),
      el("td", {class: "v", text: k in pm ? fmt(pm[k]) : "–"})]));
  }
  // Episodes since the last answered one that were refused (safety) or failed (the robot).
  const failed = [];
  for (let k = state.history.length - 1; k >= 0 && state.history[k].failure; k--) failed.unshift(state.history[k]);
  $("#robot-alert").textContent = failed.map((r) =>
    `Episode ${r.iteration + 1} was ${r.failure.kind === "refused" ? "refused (nothing was sent)" : "not run: the robot failed"}: ${r.failure.message}`).join("\n");
  $("#robot-alert").hidden = failed.length === 0;
  $("#robot-metrics").hidden = keys.length === 0;
  $("#no-metrics").hidden = keys.length !== 0;
  tick();
}

function sentAt(q) {
  if (!q) return null;
  return typeof q.sent_at === "number" ? q.sent_at : q.since;
}

function clock(seconds) {
  const s = Math.max(0, Math.floor(seconds));
  const h = Math.floor(s / 3600), m = Math.floor((s % 3600) / 60), r = s % 60;
  const mm = h ? String(m).padStart(2, "0") : String(m);
  return (h ? `${h}:` : "") + `${mm}:${String(r).padStart(2, "0")}`;
}

function tick() {
  const q = state && state.query;
  if (!robotMode || !q || q.state !== "waiting") return;
  const t = sentAt(q);
  if (typeof t !== "number") return;
  $("#timer-value").textContent = clock(Date.now() / 1000 + clockOffset - t);
  if (unsafeArmed && Date.now() - unsafeArmed > UNSAFE_CONFIRM_MS) disarmUnsafe();
}

function disarmUnsafe() {
  unsafeArmed = 0;
  const b = $("#unsafe");
  b.textContent = "Unsafe, stop";
  b.classList.remove("armed");
}

function updateNotesCount() {
  const n = $("#notes").value.length;
  $("#notes-count").textContent = `${n} / ${MAX_NOTES}`;
}

function resetForm(q) {
  const form = $("#questions");
  form.reset();
  form.dataset.queryId = q.query_id;
  form.dataset.iteration = q.iteration;
  const asks = !!q.asks_preference;
  $("#q-preference").hidden = !asks;
  $("#first-note").hidden = asks;
  const levels = $("#levels");
  levels.replaceChildren();
  const labels = q.level_names || [];
  for (let k = 1; k <= labels.length; k++) {  // worst first, as the question reads
    levels.append(el("label", {}, [
      el("input", {type: "radio", name: "level", value: String(k), id: `level-${k}`}),
      " " + labels[k - 1].charAt(0).toUpperCase() + labels[k - 1].slice(1)]));
  }
  $("#message").textContent = "";
  $("#message").className = "";
  $("#notes-field").hidden = !robotMode;
  $("#unsafe").hidden = !robotMode;
  $("#unsafe-hint").hidden = !robotMode;
  $("#unsafe").disabled = false;
  disarmUnsafe();
  updateNotesCount();
  updateSubmit();
}

function chosen(name) {
  const input = document.querySelector(`input[name="${name}"]:checked`);
  return input ? input.value : null;
}

function updateSubmit() {
  const q = state && state.query;
  const asks = q && q.asks_preference;
  $("#submit").disabled = !(chosen("level") && (!asks || chosen("preference")));
}

async function submitAnswer(event) {
  event.preventDefault();
  const q = state && state.query;
  if (!q || q.state !== "waiting") return;
  const answer = {
    query_id: q.query_id,
    iteration: q.iteration,
    preference: q.asks_preference ? chosen("preference") : null,
    level: Number(chosen("level")),
  };
  if (robotMode) answer.notes = $("#notes").value;
  await sendAnswer(q, answer, "Answer saved.");
}

async function sendAnswer(q, answer, savedText) {
  $("#submit").disabled = true;
  $("#unsafe").disabled = true;
  const message = $("#message");
  message.className = "";
  message.textContent = answer.unsafe ? "Stopping…" : "Sending…";
  const restore = () => { updateSubmit(); $("#unsafe").disabled = false; disarmUnsafe(); };
  try {
    const reply = await fetch("/api/answer", {
      method: "POST", headers: {"Content-Type": "application/json"}, body: JSON.stringify(answer),
    });
    const body = await reply.json().catch(() => ({}));
    if (reply.ok && body.accepted) {
      answeredQuery = q.query_id;
      if (robotMode) lastRobotAnswer = answer.unsafe ? "unsafe" : "answer";
      message.className = "ok";
      message.textContent = savedText;
      render();
    } else {
      message.className = "error";
      message.textContent = body.error || `The server refused the answer (${reply.status}).`;
      restore();
    }
  } catch (err) {
    message.className = "error";
    message.textContent = "The server cannot be reached; your answer was not saved. Try again.";
    restore();
  }
}

// "Unsafe, stop": a first click arms it, a second within 3 s sends it (no preference or
// level needed). The experiment sends the safe gains and never asks these again.
async function unsafeClicked() {
  const q = state && state.query;
  if (!robotMode || !q || q.state !== "waiting" || q.query_id === answeredQuery) return;
  if (!unsafeArmed || Date.now() - unsafeArmed > UNSAFE_CONFIRM_MS) {
    unsafeArmed = Date.now();
    const b = $("#unsafe");
    b.textContent = "Click again to stop";
    b.classList.add("armed");
    $("#message").className = "error";
    $("#message").textContent = "Click \u201cUnsafe, stop\u201d again within 3 s to stop and send the safe gains.";
    return;
  }
  unsafeArmed = 0;
  const answer = {query_id: q.query_id, iteration: q.iteration, unsafe: true,
                  notes: $("#notes").value};
  await sendAnswer(q, answer, "Stopped as unsafe: recorded as very bad; the safe gains are being sent.");
}

function showBusy(q) {
  const total = state.experiment.iterations;
  const next = q ? q.iteration + 1 : state.completed + 1;
  const elapsed = q && q.since ? Math.max(0, Date.now() / 1000 - q.since) : 0;
  const expected = state.expected_seconds;
  let text;
  if (q && q.state === "finishing") text = "Answer saved. Finishing the experiment…";
  else if (robotMode && lastRobotAnswer === "unsafe")
    text = `Stopped as unsafe: sending the safe gains, then episode ${next} of ${total}… ${elapsed.toFixed(0)} s`;
  else if (robotMode) text = `Answer saved. Preparing episode ${next} of ${total}… ${elapsed.toFixed(0)} s`;
  else text = `Answer saved. Simulating episode ${next} of ${total}… ${elapsed.toFixed(0)} s`;
  if (expected && !(q && q.state === "finishing")) text += ` (about ${expected.toFixed(0)} s per episode)`;
  $("#busy-text").textContent = text;
  const fraction = expected ? Math.min(0.95, elapsed / expected) : 0.5;
  $("#busy-bar").style.width = `${(100 * fraction).toFixed(0)}%`;
}

function notice(text) {
  const box = $("#notice");
  box.textContent = text;
  box.hidden = !text;
}

function render() {
  if (!state) return;
  const e = state.experiment;
  $("#experiment").textContent =
    `${e.problem} · tuner ${e.tuner} · operator ${e.operator} · seed ${e.seed}`;
  const total = e.iterations || 1;
  $("#iter-bar").style.width = `${(100 * state.completed / total).toFixed(1)}%`;
  $("#iter-text").textContent = `${state.completed} / ${e.iterations} episodes answered`;

  const q = state.query;
  const waiting = q && q.state === "waiting" && q.query_id !== answeredQuery;
  if (window.GainsViewer) GainsViewer.update(waiting ? q : null);  // MP4s now ready
  if (waiting) {
    notice("");
    if (shownQuery !== q.query_id) {
      shownQuery = q.query_id;
      robotMode = !q.video && !q.poses;  // poses: viewer.js draws the episode
      $("#answer-area").classList.toggle("robot", robotMode);
      if (robotMode) showRobot(q); else showEpisodes(q);
      resetForm(q);
    }
    $("#episodes").hidden = robotMode;
    $("#robot").hidden = !robotMode;
    $("#questions").hidden = false;
    $("#busy").hidden = true;
  } else {
    $("#questions").hidden = true;
    $("#robot").hidden = true;
    if (state.finished) {
      $("#busy").hidden = true;
      notice(`The experiment is finished: ${state.completed} episodes. Its results are in ${state.path}.`);
    } else if (!state.running && !(q && q.state === "waiting")) {
      $("#busy").hidden = true;
      notice(`No process runs this experiment now. Continue it with: gains-gym resume ${state.path}`);
    } else if (e.operator !== "web") {
      $("#busy").hidden = true;
      notice(`This experiment is answered by the ${e.operator} operator; the page only shows its progress.`);
    } else {
      notice("");
      $("#busy").hidden = false;
      showBusy(q);
    }
  }
  if (q && q.posterior) lastPosterior = q.posterior;
  const key = `${state.history.length}`;
  if (key !== historyKey) {
    historyKey = key;
    drawHistory();
    drawBestTable();
  }
  drawPosterior();
}

function drawHistory() {
  const box = $("#history-chart");
  box.replaceChildren();
  const h = state.history;
  if (!h.length || !state.space) { box.append(el("p", {class: "muted", text: "No episode answered yet."})); return; }
  const W = 760, H = 260, L = 40, R = 150, T = 10, B = 70;
  const svg = svgEl("svg", {viewBox: `0 0 ${W} ${H}`, role: "img", "aria-label": "best guess per iteration"});
  const n = h.length, xs = (i) => L + (n === 1 ? 0.5 : i / (n - 1)) * (W - L - R);
  const top = H - B, ys = (u) => T + (1 - u) * (top - T);
  const low = state.space.low, high = state.space.high;
  svg.append(svgEl("line", {x1: L, y1: top, x2: W - R, y2: top, stroke: "#ccc"}));
  for (const u of [0, 0.5, 1]) {
    const t = svgEl("text", {x: L - 6, y: ys(u) + 4, "text-anchor": "end"}); t.textContent = u; svg.append(t);
  }
  state.space.names.forEach((name, k) => {
    const pts = h.filter((r) => r.best).map((r, i) =>
      `${xs(i).toFixed(1)},${ys((r.best[k] - low[k]) / (high[k] - low[k])).toFixed(1)}`);
    const color = COLORS[k % COLORS.length];
    svg.append(svgEl("polyline", {points: pts.join(" "), fill: "none", stroke: color, "stroke-width": 1.8}));
    if (n <= 40) {
      for (const pt of pts) {
        const [cx, cy] = pt.split(",");
        svg.append(svgEl("circle", {cx, cy, r: 2.5, fill: color}));
      }
    }
    const t = svgEl("text", {x: W - R + 8, y: T + 12 + 14 * k, fill: COLORS[k % COLORS.length]});
    t.textContent = name; t.style.fill = COLORS[k % COLORS.length]; svg.append(t);
  });
  // Labels: one dot per episode in a band below (higher is better).
  const band = (level) => top + 12 + (3 - level) * 14;
  h.forEach((r, i) => {
    if (r.level) svg.append(svgEl("circle", {cx: xs(i), cy: band(r.level), r: 3.5, fill: "#9b4fd6"}));
  });
  const lab = svgEl("text", {x: L - 6, y: band(2) + 4, "text-anchor": "end"}); lab.textContent = "label"; svg.append(lab);
  const ax = svgEl("text", {x: (W - R + L) / 2, y: H - 4, "text-anchor": "middle"});
  ax.textContent = `episode (1 … ${n})`; svg.append(ax);
  box.append(svg);
}

function drawBestTable() {
  const h = state.history;
  const last = h.length ? h[h.length - 1] : null;
  gainsTable($("#best-table"), last && last.best, null);
}

function drawPosterior() {
  const box = $("#posterior");
  const p = lastPosterior;
  const key = p ? JSON.stringify(p.best) + p.gains.map((g) => g.mean.join()).join() : "none";
  if (box.dataset.key === key) return;
  box.dataset.key = key;
  box.replaceChildren();
  if (!p) {
    $("#posterior-note").textContent = "This tuner has no utility posterior to show (or no episode is answered yet).";
    return;
  }
  $("#posterior-note").textContent = "The tuner's posterior mean, moving one gain with the others at the best guess (dot).";
  const all = p.gains.flatMap((g) => g.mean).filter((v) => v !== null);
  const lo = Math.min(...all), hi = Math.max(...all), span = hi - lo || 1;
  p.gains.forEach((g, k) => {
    const W = 180, H = 110, M = 12;
    const svg = svgEl("svg", {viewBox: `0 0 ${W} ${H}`, width: W, height: H});
    const n = g.values.length, xs = (i) => M + (n === 1 ? 0.5 : i / (n - 1)) * (W - 2 * M);
    const ys = (v) => M + (1 - (v - lo) / span) * (H - 2 * M - 10);
    svg.append(svgEl("polyline", {points: g.mean.map((v, i) => `${xs(i)},${ys(v)}`).join(" "),
                                  fill: "none", stroke: COLORS[k % COLORS.length], "stroke-width": 2}));
    const b = g.values.reduce((best, v, i) => Math.abs(v - p.best[k]) < Math.abs(g.values[best] - p.best[k]) ? i : best, 0);
    svg.append(svgEl("circle", {cx: xs(b), cy: ys(g.mean[b]), r: 4, fill: "#d62f2f"}));
    const t0 = svgEl("text", {x: M, y: H - 2}); t0.textContent = fmt(g.values[0]); svg.append(t0);
    const t1 = svgEl("text", {x: W - M, y: H - 2, "text-anchor": "end"}); t1.textContent = fmt(g.values[n - 1]); svg.append(t1);
    box.append(el("figure", {}, [svg, el("figcaption", {text: g.name})]));
  });
}

async function poll() {
  try {
    const reply = await fetch("/api/state", {cache: "no-store"});
    if (!reply.ok) throw new Error(`state ${reply.status}`);
    state = await reply.json();
    if (typeof state.now === "number") clockOffset = state.now - Date.now() / 1000;
    failures = 0;
    render();
  } catch (err) {
    failures += 1;
    if (failures >= 3) {
      $("#questions").hidden = true;
      $("#busy").hidden = true;
      notice("The server does not answer. If the experiment finished, its results are in its folder; " +
             "otherwise continue it with gains-gym resume.");
    }
  } finally {
    setTimeout(poll, POLL_MS);
  }
}

document.addEventListener("change", updateSubmit);
$("#questions").addEventListener("submit", submitAnswer);
$("#unsafe").addEventListener("click", unsafeClicked);
$("#notes").addEventListener("input", updateNotesCount);
setInterval(tick, 250);
poll();
