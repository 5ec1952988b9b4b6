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
// One distinct colour per gain (matplotlib's tab20, dark then light of each hue: 20 gains).
const COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
                "#e377c2", "#7f7f7f", "#bcbd22", "#17becf", "#aec7e8", "#ffbb78",
                "#98df8a", "#ff9896", "#c5b0d5", "#c49c94", "#f7b6d2", "#c7c7c7",
                "#dbdb8d", "#9edae5"];
// The labels' own colours (worst to best), never a gain's: red, grey, green.
const LEVEL_COLORS = {2: ["#b3261e", "#1e7d32"], 3: ["#b3261e", "#8a8f98", "#1e7d32"]};
function levelColor(level, n) {
  const fixed = LEVEL_COLORS[n];
  if (fixed) return fixed[level - 1];
  const t = n > 1 ? (level - 1) / (n - 1) : 1;  // red -> green
  return `hsl(${(120 * t).toFixed(0)}, 60%, 38%)`;
}
// What a roboticist judges first: falls, tracking, chatter, speed, saturation.
// [metric, label, unit, how to show it]
const KEY_METRICS = [
  ["fell", "fell", "", "yesno"],
  ["walked_time", "walked for", "s", ""],
  ["tracking_rms", "tracking error (RMS)", "rad", ""],
  ["torque_chatter", "torque chatter", "N m", ""],
  ["speed", "speed", "m/s", ""],
  ["speed_error", "speed error", "m/s", ""],
  ["saturation_fraction", "torque at its limit", "%", "percent"],
  ["peak_torque", "peak torque", "N m", ""],
  ["steps", "steps", "", ""],
  ["cost_of_transport", "cost of transport", "", ""],
];
const $ = (selector) => document.querySelector(selector);
// The headings and texts of a pairwise question as index.html has them: a k-way question
// (q.asks_choice) replaces them with one column per episode, the next pairwise one restores them.
const PAIRWISE = Object.fromEntries(["#robot-gains thead", "#robot-metrics thead", "#episode-metrics thead",
  "#episode-gains thead", "#compare-title", "#episode-gains-title", "#first-note"].map((s) => [s, $(s).innerHTML]));
function restorePairwise() {
  for (const [selector, html] of Object.entries(PAIRWISE)) $(selector).innerHTML = html;
}

let state = null;
let shownQuery = null;      // query_id whose episodes and form are on screen
let answeredQuery = null;   // query_id this page has had accepted
let lastPosterior = null;
let lastPosteriorAnswers = null; // how many answers the shown posterior has learned from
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

function metricCell(value, how) {
  if (value === null || value === undefined) return "–";
  if (typeof value !== "number") return String(value);
  if (how === "yesno") return value > 0.5 ? "yes" : "no";
  if (how === "percent") return fmt(100 * value);
  return fmt(value);
}

function metricRow(key, label, unit, how, metrics, pm, hasPrevious) {
  const v = metrics[key], w = key in pm ? pm[key] : null;
  let change = "–";
  if (hasPrevious && typeof v === "number" && typeof w === "number") {
    const d = how === "percent" ? 100 * (v - w) : v - w;
    change = how === "yesno" ? (v === w ? "=" : (v > w ? "now fell" : "no fall now"))
      : Math.abs(d) <= 1e-12 * Math.max(1, Math.abs(v)) ? "=" : signed(d);
  }
  const name = unit ? `${label} [${unit}]` : label;
  return el("tr", {"data-metric": key}, [el("th", {scope: "row", text: name}),
    el("td", {class: "v cur", text: metricCell(v, how)}),
    el("td", {class: "v prev", text: hasPrevious ? metricCell(w, how) : "–"}),
    el("td", {class: "v diff", text: change})]);
}

// What this episode is compared with: the previous one (the paper's protocol), or the best
// guess's episode when the tuner compares with its incumbent (compare_with=best).
function reference(q) {
  const best = q.compared_with === "best";
  const known = q.reference_iteration !== null && q.reference_iteration !== undefined;
  return {
    name: best ? "best so far" : "previous",
    title: best ? "Best episode so far" : "Previous episode",
    question: best ? "the best so far" : "the last",
    episode: best ? "best so far" : "last episode",
    number: (known ? q.reference_iteration : q.iteration - 1) + 1,
  };
}

// This episode's metrics beside the reference's: the key ones first, all in a fold.
function showComparison(q) {
  const i = q.iteration, has = !!q.previous, ref = reference(q);
  const metrics = q.metrics || {}, pm = q.previous_metrics || {};
  for (const th of document.querySelectorAll("#compare th.cur")) th.textContent = `this episode (${i + 1})`;
  for (const th of document.querySelectorAll("#compare th.prev")) th.textContent = has ? `${ref.name} (${ref.number})` : ref.name;
  const body = $("#episode-metrics tbody");
  body.replaceChildren();
  const known = KEY_METRICS.filter(([k]) => k in metrics);
  const shown = new Set(known.map(([k]) => k));
  for (const [k, label, unit, how] of known) body.append(metricRow(k, label, unit, how, metrics, pm, has));
  const rest = Object.keys(metrics).filter((k) => !shown.has(k));
  const more = $("#more-metrics tbody");
  more.replaceChildren();
  if (!known.length) {  // a problem with metrics of its own: all of them in the table
    for (const k of rest) body.append(metricRow(k, k, "", "", metrics, pm, has));
  } else {
    for (const k of rest) more.append(metricRow(k, k, "", "", metrics, pm, has));
  }
  $("#more-metrics").hidden = !known.length || !rest.length;
  if (!Object.keys(metrics).length) {
    body.append(el("tr", {}, [el("td", {colspan: "4", class: "muted", text: "No metrics for this episode."})]));
  }
  const gains = q.gains || [], prev = q.previous;
  const labels = names(gains.length), unit = units(gains.length);
  const gbody = $("#episode-gains tbody");
  gbody.replaceChildren();
  gains.forEach((v, k) => {
    const changed = prev && Math.abs(prev[k] - v) > 1e-12;
    gbody.append(el("tr", {class: changed ? "changed" : ""}, [el("th", {scope: "row", text: labels[k]}),
      el("td", {class: "v" + (changed ? " changed" : ""), text: fmt(v)}),
      el("td", {class: "v", text: prev ? fmt(prev[k]) : "–"}),
      el("td", {class: "unit", text: unit[k] || ""})]));
  });
}

// A k-way question (q.asks_choice): this episode first, then the earlier ones shown with it
// (q.shown, in the order of the answer's positions), each named by its episode number.
function choiceEpisodes(q) {
  const out = [{name: `episode ${q.iteration + 1} (this one)`, gains: q.gains || [],
                metrics: q.metrics || {}, video: q.video || null}];
  for (const s of q.shown || []) {
    const known = s.iteration !== null && s.iteration !== undefined;
    out.push({name: known ? `episode ${s.iteration + 1}` : "an earlier episode", gains: s.gains || [],
              metrics: s.metrics || {}, video: s.video || null});
  }
  return out;
}

function capital(text) {
  return text.charAt(0).toUpperCase() + text.slice(1);
}

// "episode 7 (this one), episode 6 or episode 5"
function listed(eps) {
  const all = eps.map((e) => e.name);
  return all.length > 1 ? `${all.slice(0, -1).join(", ")} or ${all[all.length - 1]}` : all.join("");
}

// A heading row: `first`, one column per episode (data-episode: its position), then `last`.
function choiceHead(first, eps, last) {
  const cells = [el("th", {scope: "col", text: first})];
  eps.forEach((e, j) => cells.push(el("th", {scope: "col", class: j ? "v prev" : "v cur",
                                             "data-episode": String(j), text: e.name})));
  if (last) cells.push(el("th", {scope: "col", text: last}));
  return el("tr", {}, cells);
}

function choiceMetricRow(key, label, unit, how, eps) {
  const name = unit ? `${label} [${unit}]` : label;
  return el("tr", {"data-metric": key}, [el("th", {scope: "row", text: name}),
    ...eps.map((e, j) => el("td", {class: j ? "v prev" : "v cur", "data-episode": String(j),
                                   text: metricCell(e.metrics[key], how)}))]);
}

// Every metric any of the episodes has, this episode's first.
function metricKeys(eps) {
  const keys = [];
  for (const e of eps) for (const k of Object.keys(e.metrics)) if (!keys.includes(k)) keys.push(k);
  return keys;
}

// The gains of every episode, one column each; a row is highlighted where they differ.
function choiceGainRows(body, eps, nowClass, otherClass) {
  const gains = eps[0].gains, labels = names(gains.length), unit = units(gains.length);
  let differ = 0;
  body.replaceChildren();
  gains.forEach((v, k) => {
    const moved = eps.some((e) => Math.abs(e.gains[k] - v) > 1e-12 * Math.max(1, Math.abs(v)));
    if (moved) differ += 1;
    body.append(el("tr", {class: moved ? "changed" : "", "data-gain": labels[k]}, [
      el("th", {scope: "row", text: labels[k]}),
      ...eps.map((e, j) => el("td", {class: (j ? otherClass : nowClass) + (moved && !j ? " changed" : ""),
                                     "data-episode": String(j), text: fmt(e.gains[k])})),
      el("td", {class: "unit", text: unit[k] || ""})]));
  });
  return differ;
}

// A k-way question with video or drawings: every episode side by side, their metrics and
// gains in one table each.
function showChoiceEpisodes(q) {
  const eps = choiceEpisodes(q);
  const boxes = [];
  eps.slice(1).forEach((e, j) => {
    const article = j === 0 ? $("#previous") : el("article", {class: "episode extra", id: `shown-${j}`}, [
      el("h2", {}, [el("span", {class: "title"}), " ", el("span", {class: "num"})]), el("div", {class: "media"})]);
    if (j) $("#episodes").append(article);
    article.dataset.episode = String(j + 1);
    article.querySelector(".title").textContent = capital(e.name);
    article.querySelector(".num").textContent = "";
    media(article.querySelector(".media"), e.video, null, "no video");
    boxes.push(article.querySelector(".media"));
  });
  $("#episodes").classList.add("choice");
  $("#episodes").style.setProperty("--episodes", String(eps.length));
  if (window.GainsViewer) {
    if (q.poses) GainsViewer.show(q, $("#current .media"), ...boxes);
    else GainsViewer.hide();
  }
  $("#compare-title").textContent = `Metrics and gains of the ${eps.length} episodes`;
  $("#episode-gains-title").textContent = `Gains of the ${eps.length} episodes`;
  $("#episode-metrics thead").replaceChildren(choiceHead("metric", eps));
  $("#episode-gains thead").replaceChildren(choiceHead("gain", eps, "unit"));
  const keys = metricKeys(eps);
  const known = KEY_METRICS.filter(([k]) => keys.includes(k));
  const shown = new Set(known.map(([k]) => k));
  const body = $("#episode-metrics tbody"), more = $("#more-metrics tbody");
  body.replaceChildren();
  more.replaceChildren();
  for (const [k, label, unit, how] of known) body.append(choiceMetricRow(k, label, unit, how, eps));
  const rest = keys.filter((k) => !shown.has(k));
  for (const k of rest) (known.length ? more : body).append(choiceMetricRow(k, k, "", "", eps));
  $("#more-metrics").hidden = !known.length || !rest.length;
  if (!keys.length) {
    body.append(el("tr", {}, [el("td", {colspan: String(eps.length + 1), class: "muted",
                                        text: "No metrics for these episodes."})]));
  }
  choiceGainRows($("#episode-gains tbody"), eps, "v", "v");
}

function showEpisodes(q) {
  const i = q.iteration;
  for (const extra of document.querySelectorAll("#episodes article.extra")) extra.remove();
  $("#episodes").classList.remove("choice");
  delete $("#previous").dataset.episode;
  $("#current .num").textContent = `(${i + 1})`;
  media($("#current .media"), q.video, null, "no video");
  if (q.asks_choice) return showChoiceEpisodes(q);
  const ref = reference(q);
  $("#previous .title").textContent = ref.title;
  $("#previous .num").textContent = q.previous ? `(${ref.number})` : "";
  media($("#previous .media"), q.previous_video, null, "This is the first episode.");
  if (window.GainsViewer) {  // the recorded poses first, the MP4 when it is ready
    if (q.poses) GainsViewer.show(q, $("#current .media"), $("#previous .media"));
    else GainsViewer.hide();
  }
  showComparison(q);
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
  const ref = reference(q);
  for (const th of document.querySelectorAll("#robot th.ref")) th.textContent = ref.episode;
  $("#changed-summary").textContent = prev
    ? (q.compared_with === "best"
      ? `${changed} of ${gains.length} gains differ from the best so far, episode ${ref.number} (highlighted: best \u2192 this).`
      : `${changed} of ${gains.length} gains changed since the last episode (highlighted: last \u2192 this).`)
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
  showFailures();
  $("#robot-metrics").hidden = keys.length === 0;
  $("#no-metrics").hidden = keys.length !== 0;
  tick();
}

// Episodes since the last answered one that were refused (safety) or failed (the robot).
function showFailures() {
  const failed = [];
  for (let k = state.history.length - 1; k >= 0 && state.history[k].failure; k--) failed.unshift(state.history[k]);
  $("#robot-alert").textContent = failed.map((r) =>
    `Episode ${r.iteration + 1} was ${r.failure.kind === "refused" ? "refused (nothing was sent)" : "not run: the robot failed"}: ${r.failure.message}`).join("\n");
  $("#robot-alert").hidden = failed.length === 0;
}

// No video, a k-way question: the gains and metrics of every episode shown, one column each.
function showRobotChoice(q) {
  const i = q.iteration, eps = choiceEpisodes(q);
  const total = state.experiment.iterations;
  $("#robot .num").textContent = total ? `${i + 1} of ${total}` : `${i + 1}`;
  $("#robot-gains thead").replaceChildren(choiceHead("gain", eps, "unit"));
  const differ = choiceGainRows($("#robot-gains tbody"), eps, "v now", "v old");
  const n = eps[0].gains.length;
  $("#changed-summary").textContent = `Which is best: ${listed(eps)}? ` +
    `${differ} of ${n} gains differ between them (highlighted).`;
  const keys = metricKeys(eps);
  $("#robot-metrics thead").replaceChildren(choiceHead("metric", eps));
  const mbody = $("#robot-metrics tbody");
  mbody.replaceChildren();
  for (const k of keys) mbody.append(choiceMetricRow(k, k, "", "", eps));
  showFailures();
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
  const asks = !!q.asks_preference, choice = !!q.asks_choice;
  $("#q-preference").hidden = !asks;
  $("#pref-reference").textContent = reference(q).question;
  $("#first-note").hidden = asks || choice;
  if (!choice && q.question_rounds && q.iteration > 0) {  // k-way rounds: asked at the round's end
    $("#first-note").textContent = `The best of each round of ${q.question_size} episodes is asked ` +
      "after the round's last episode; for this one, only how it was.";
  }
  $("#q-choice").hidden = !choice;
  const choices = $("#choices");
  choices.replaceChildren();
  if (choice) {
    const eps = choiceEpisodes(q);
    $("#choice-legend").textContent = `Which of these ${eps.length} episodes is best?`;
    eps.forEach((e, j) => choices.append(el("label", {}, [
      el("input", {type: "radio", name: "choice", value: String(j), id: `choice-${j}`}), " " + capital(e.name)])));
    choices.append(el("label", {}, [
      el("input", {type: "radio", name: "choice", value: "none", id: "choice-none"}), " No preference"]));
  }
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
  const compared = q && q.asks_choice ? chosen("choice") : !asks || chosen("preference");
  $("#submit").disabled = !(chosen("level") && compared);
}

async function submitAnswer(event) {
  event.preventDefault();
  const q = state && state.query;
  if (!q || q.state !== "waiting") return;
  const answer = q.asks_choice ? {
    query_id: q.query_id,
    iteration: q.iteration,
    choice: chosen("choice") === "none" ? null : Number(chosen("choice")),  // 0: this episode
    level: Number(chosen("level")),
  } : {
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
    const reply = await fetch("api/answer", {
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

// "Simulating" for the simulated problems, "Preparing" for a robot (the external problem, or
// one whose episodes have no video), "Running" when the page cannot tell yet.
function busyVerb() {
  const e = state.experiment || {};
  const simulated = typeof e.simulated === "boolean" ? e.simulated
    : /^(amber|cassie|check)/.test(String(e.problem || "")) ? true
    : e.problem === "external" || robotMode ? false : null;
  return simulated === null ? "Running" : simulated ? "Simulating" : "Preparing";
}

// What happens now, truthfully: "Answer saved" only after an answer was saved, a time only
// when one is known, a progress bar only when the time an episode takes is known.
function showBusy(q) {
  const total = state.experiment.iterations;
  const next = q ? q.iteration + 1 : state.completed + 1;
  const saved = answeredQuery !== null || (!!q && q.state !== "waiting" && q.iteration > 0);
  const since = q && typeof q.since === "number" ? q.since : null;
  const elapsed = since === null ? null : Math.max(0, Date.now() / 1000 + clockOffset - since);
  const expected = state.expected_seconds;
  const verb = busyVerb();
  const prefix = saved ? "Answer saved. " : "";
  let text;
  if (q && q.state === "finishing") text = `${prefix}Finishing the experiment…`;
  else if (robotMode && lastRobotAnswer === "unsafe")
    text = `Stopped as unsafe: sending the safe gains, then episode ${next} of ${total}…`;
  else text = `${prefix}${verb} episode ${next} of ${total}…`;
  if (elapsed !== null) text += ` ${elapsed.toFixed(0)} s`;
  if (expected && !(q && q.state === "finishing")) text += ` (about ${expected.toFixed(0)} s per episode)`;
  $("#busy-text").textContent = text;
  const bar = expected && elapsed !== null;
  $("#busy-progress").hidden = !bar;
  if (bar) $("#busy-bar").style.width = `${(100 * Math.min(0.95, elapsed / expected)).toFixed(0)}%`;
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
      $("#answer-area").classList.toggle("video", !robotMode);
      if (!q.asks_choice) restorePairwise();
      if (robotMode) (q.asks_choice ? showRobotChoice : showRobot)(q); else showEpisodes(q);
      resetForm(q);
    }
    $("#media-column").hidden = robotMode;
    $("#robot").hidden = !robotMode;
    $("#questions").hidden = false;
    $("#busy").hidden = true;
  } else {
    $("#questions").hidden = true;
    $("#robot").hidden = true;
    $("#media-column").hidden = true;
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
  // The newest posterior the server has: the state's own (after the latest answer, where the
  // server sends one), else the waiting query's (after every answer before that query).
  const fresh = state.posterior || (q && q.posterior);
  if (fresh) {
    lastPosterior = fresh;
    lastPosteriorAnswers = typeof fresh.answers === "number" ? fresh.answers
      : answeredCount(q && q.state === "waiting" ? q.iteration : state.history.length);
  }
  const key = `${state.history.length}`;
  if (key !== historyKey) {
    historyKey = key;
    drawHistory();
    drawBestTable();
  }
  drawPosterior();
}

// Answers the tuner learned from among the first `iterations` episodes (refused or failed
// episodes are not answers).
function answeredCount(iterations) {
  return state.history.filter((r) => r.iteration < iterations && !r.failure).length;
}

function text(svg, x, y, content, attrs = {}) {
  const t = svgEl("text", {x, y, ...attrs});
  t.textContent = content;
  svg.append(t);
  return t;
}

function levelNames(n) {
  if (state.query && state.query.level_names) return state.query.level_names;
  return n === 3 ? ["very bad", "neutral", "very good"] : Array.from({length: n}, (_, k) => `level ${k + 1}`);
}

function drawHistory() {
  const box = $("#history-chart");
  box.replaceChildren();
  const h = state.history;
  if (!h.length || !state.space) { box.append(el("p", {class: "muted", text: "No episode answered yet."})); return; }
  const nLevels = Math.max(3, ...h.map((r) => r.level || 0),
                           (state.query && state.query.n_levels) || 0);
  const levels = levelNames(nLevels);
  const W = 800, L = 58, R = 190, T = 10, bandGap = 16, row = 14;
  const top = 200, bandTop = top + 34, bandBottom = bandTop + (nLevels - 1) * row, H = bandBottom + 44;
  const svg = svgEl("svg", {viewBox: `0 0 ${W} ${H}`, role: "img", "aria-label": "best guess and labels per episode"});
  const n = h.length, xs = (i) => L + (n === 1 ? 0.5 : i / (n - 1)) * (W - L - R);
  const ys = (u) => T + (1 - u) * (top - T);
  const low = state.space.low, high = state.space.high;
  // Axes: y from the lower (0) to the upper (1) bound, x the episodes (integer ticks).
  svg.append(svgEl("line", {x1: L, y1: T, x2: L, y2: top, stroke: "#999"}));
  svg.append(svgEl("line", {x1: L, y1: top, x2: W - R, y2: top, stroke: "#999"}));
  for (const u of [0, 0.25, 0.5, 0.75, 1]) {
    svg.append(svgEl("line", {x1: L, y1: ys(u), x2: W - R, y2: ys(u), stroke: "#eee"}));
    text(svg, L - 6, ys(u) + 4, String(u), {"text-anchor": "end"});
  }
  const yl = text(svg, 14, (T + top) / 2, "best guess (0 low, 1 high bound)", {"text-anchor": "middle",
    transform: `rotate(-90 14 ${(T + top) / 2})`, class: "axis-label"});
  yl.setAttribute("font-size", "10");
  const step = Math.max(1, Math.ceil(n / 12));
  for (let i = 0; i < n; i += step) {
    svg.append(svgEl("line", {x1: xs(i), y1: top, x2: xs(i), y2: top + 4, stroke: "#999"}));
    text(svg, xs(i), top + 15, String(h[i].iteration + 1), {"text-anchor": "middle", class: "tick"});
  }
  const legend = svgEl("g", {class: "legend gains-legend"});
  state.space.names.forEach((name, k) => {
    const pts = [];
    h.forEach((r, i) => {
      if (r.best) pts.push(`${xs(i).toFixed(1)},${ys((r.best[k] - low[k]) / (high[k] - low[k])).toFixed(1)}`);
    });
    const color = COLORS[k % COLORS.length];
    svg.append(svgEl("polyline", {points: pts.join(" "), fill: "none", stroke: color, "stroke-width": 1.8}));
    if (n <= 40) {
      for (const pt of pts) {
        const [cx, cy] = pt.split(",");
        svg.append(svgEl("circle", {cx, cy, r: 2.5, fill: color}));
      }
    }
    const y = T + 8 + 14 * k;
    legend.append(svgEl("line", {x1: W - R + 24, y1: y - 4, x2: W - R + 40, y2: y - 4, stroke: color, "stroke-width": 2.5}));
    const t = svgEl("text", {x: W - R + 44, y}); t.textContent = name; t.style.fill = color; legend.append(t);
  });
  svg.append(legend);
  // Labels: one dot per episode in its level's row below (higher is better), in the
  // levels' own colours, with a legend.
  const band = (level) => bandBottom - (level - 1) * row;
  svg.append(svgEl("line", {x1: L, y1: bandTop - 8, x2: L, y2: bandBottom + 8, stroke: "#999"}));
  for (let k = 1; k <= nLevels; k++) {
    svg.append(svgEl("line", {x1: L, y1: band(k), x2: W - R, y2: band(k), stroke: "#f0f0f0"}));
    text(svg, L - 6, band(k) + 4, levels[k - 1], {"text-anchor": "end", class: "tick"});
  }
  h.forEach((r, i) => {
    if (r.level) {
      const c = svgEl("circle", {cx: xs(i), cy: band(r.level), r: 4, fill: levelColor(r.level, nLevels), class: "label-dot"});
      c.append(svgEl("title")); c.firstChild.textContent = `episode ${r.iteration + 1}: ${levels[r.level - 1]}`;
      svg.append(c);
    } else if (r.failure) {
      text(svg, xs(i), band(Math.ceil(nLevels / 2)) + 4, "×", {"text-anchor": "middle", fill: "#b3261e"});
    }
  });
  const levelLegend = svgEl("g", {class: "legend level-legend"});
  text(levelLegend, W - R + 24, bandTop - 10, "your label", {"font-weight": "600"});
  for (let k = nLevels; k >= 1; k--) {
    const y = bandTop + 4 + (nLevels - k) * row;
    levelLegend.append(svgEl("circle", {cx: W - R + 30, cy: y - 4, r: 4, fill: levelColor(k, nLevels)}));
    text(levelLegend, W - R + 40, y, levels[k - 1]);
  }
  svg.append(levelLegend);
  text(svg, (W - R + L) / 2, H - 6, "episode", {"text-anchor": "middle", class: "axis-label"});
  box.append(svg);
}

function drawBestTable() {
  const h = state.history;
  const last = h.length ? h[h.length - 1] : null;
  const body = $("#best-table tbody");
  body.replaceChildren();
  if (!last || !last.best || !state.space) return;
  const labels = names(last.best.length), unit = units(last.best.length);
  last.best.forEach((v, k) => {
    body.append(el("tr", {}, [el("th", {scope: "row", text: labels[k]}), el("td", {class: "v", text: fmt(v)}),
      el("td", {class: "unit", text: unit[k] || ""}),
      el("td", {class: "v muted", text: `${fmt(state.space.low[k])} … ${fmt(state.space.high[k])}`})]));
  });
}

function drawPosterior() {
  const box = $("#posterior");
  const p = lastPosterior;
  const key = p ? JSON.stringify(p.best) + p.gains.map((g) => g.mean.join()).join() + lastPosteriorAnswers : "none";
  if (box.dataset.key === key) return;
  box.dataset.key = key;
  box.replaceChildren();
  if (!p) {
    $("#posterior-note").textContent = "This tuner has no utility posterior to show (or no episode is answered yet).";
    return;
  }
  const after = lastPosteriorAnswers === null ? "" : ` It has learned from ${lastPosteriorAnswers} answer${lastPosteriorAnswers === 1 ? "" : "s"}.`;
  $("#posterior-note").textContent = "The tuner's posterior mean of the utility (one y scale for all gains), " +
    "moving one gain with the others at the best guess (dot)." + after;
  const all = p.gains.flatMap((g) => g.mean).filter((v) => v !== null && Number.isFinite(v));
  const lo = Math.min(...all), hi = Math.max(...all), span = hi - lo || 1;
  const unit = units(p.gains.length);
  p.gains.forEach((g, k) => {
    const W = 200, H = 124, L = 40, R = 8, T = 8, B = 26;
    const svg = svgEl("svg", {viewBox: `0 0 ${W} ${H}`, width: W, height: H, class: "strip"});
    const n = g.values.length, xs = (i) => L + (n === 1 ? 0.5 : i / (n - 1)) * (W - L - R);
    const ys = (v) => T + (1 - (v - lo) / span) * (H - T - B);
    // y axis: the utility's posterior mean, the same scale in every strip.
    const yaxis = svgEl("g", {class: "y-axis"});
    yaxis.append(svgEl("line", {x1: L, y1: T, x2: L, y2: H - B, stroke: "#999"}));
    for (const v of [lo, (lo + hi) / 2, hi]) {
      yaxis.append(svgEl("line", {x1: L - 3, y1: ys(v), x2: L, y2: ys(v), stroke: "#999"}));
      text(yaxis, L - 5, ys(v) + 3, fmt(+v.toPrecision(2)), {"text-anchor": "end", class: "tick"});
    }
    svg.append(yaxis);
    svg.append(svgEl("line", {x1: L, y1: H - B, x2: W - R, y2: H - B, stroke: "#999"}));
    svg.append(svgEl("polyline", {points: g.mean.map((v, i) => `${xs(i)},${ys(v)}`).join(" "),
                                  fill: "none", stroke: COLORS[k % COLORS.length], "stroke-width": 2}));
    const b = g.values.reduce((best, v, i) => Math.abs(v - p.best[k]) < Math.abs(g.values[best] - p.best[k]) ? i : best, 0);
    svg.append(svgEl("circle", {cx: xs(b), cy: ys(g.mean[b]), r: 4, fill: "#222"}));
    text(svg, L, H - B + 12, fmt(g.values[0]), {class: "tick"});
    text(svg, W - R, H - B + 12, fmt(g.values[n - 1]), {"text-anchor": "end", class: "tick"});
    const caption = unit[k] ? `${g.name} [${unit[k]}]` : g.name;
    box.append(el("figure", {}, [svg, el("figcaption", {text: caption})]));
  });
  box.prepend(el("div", {class: "y-label muted", text: "posterior mean utility"}));
}

async function poll() {
  try {
    const reply = await fetch("api/state", {cache: "no-store"});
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
