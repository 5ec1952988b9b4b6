// The episode viewer: draws an episode's recorded poses (gains_gym/web/poses.py) on a
// canvas as soon as its simulation ends, this and the previous episode side by side on one
// clock (in a k-way question, q.asks_choice: this one and every episode in q.shown), with
// play/pause, slow motion (0.25x, 0.5x, 1x) and a scrub bar. The MP4 (made in the
// background) is offered when it is ready.
//
//   GainsViewer.show(q, currentBox, previousBox)   on a new query (q from /api/state)
//   GainsViewer.show(q, currentBox, ...shownBoxes) a k-way question: one box per q.shown
//   GainsViewer.update(q)                           on every poll (MP4s that became ready)
//
// AMBER is planar: a side view. Cassie: a side view (x, z) and a front view (y, z).
// Left leg orange, right leg blue (as in the MJCF models and their videos), the trunk grey;
// a foot on the ground is a filled dot.
"use strict";

(function () {
  const LEG_COLORS = {left: "#d97333", right: "#4080cc"};
  const TRUNK = "#4a4f57";
  const SPEEDS = [0.25, 0.5, 1];
  const CONTACT = 0.01;  // a foot within 1 cm of the ground is drawn as standing

  // The viewer's own compact controls (the page's buttons are made for answers).
  const style = document.createElement("style");
  style.textContent = `.gains-viewer .viewer-controls button { padding: 0.15rem 0.5rem; font-size: 0.8rem; margin: 0 0.1rem; }
.gains-viewer .viewer-speeds button[aria-pressed="false"] { opacity: 0.55; }
.gains-viewer .viewer-controls { display: flex; flex-wrap: wrap; align-items: center; gap: 0.2rem; margin-top: 0.2rem; }
.gains-viewer #viewer-scrub { flex: 1 1 8rem; }
.gains-viewer .viewer-clock { font-variant-numeric: tabular-nums; font-size: 0.8rem; }
.gains-viewer .viewer-legend, .viewer-mp4 { font-size: 0.8rem; }
.viewer-mp4 button { padding: 0.1rem 0.4rem; font-size: 0.8rem; }`;
  document.head.append(style);

  let viewer = null;  // the shown viewer: {q, episodes: [...], t, playing, speed, ...}

  // DOM elements are made with app.js's el(tag, attrs, children): the viewer runs only when
  // app.js calls it, after both scripts have loaded.

  function artifact(q, key, iteration, name) {
    // The state gives the URL (with the page's token); else the page's own path.
    if (q && q[key]) return q[key];
    return iteration >= 0 ? `/artifacts/${iteration}/${name}` : null;
  }

  async function load(url) {
    if (!url) return null;
    try {
      const reply = await fetch(url, {cache: "no-store"});
      if (!reply.ok) return null;
      const poses = await reply.json();
      return poses && poses.format === "gains-gym-poses" && poses.frames && poses.frames.length ? poses : null;
    } catch (err) {
      return null;
    }
  }

  function duration() {
    let d = 0;
    for (const e of viewer.episodes) if (e.poses) d = Math.max(d, e.poses.t[e.poses.t.length - 1] || 0);
    return d;
  }

  function frameAt(poses, t) {
    const ts = poses.t;
    if (t >= ts[ts.length - 1]) return ts.length - 1;
    let lo = 0, hi = ts.length - 1;  // the last frame at or before t
    while (hi - lo > 1) {
      const mid = (lo + hi) >> 1;
      if (ts[mid] <= t) lo = mid; else hi = mid;
    }
    return lo;
  }

  // One scale (pixels per metre) for all episodes, so that they compare at a glance.
  function scaleFor(canvas, poses, views) {
    let zlo = Infinity, zhi = -Infinity, span = 0;
    for (const e of viewer.episodes) {
      if (!e.poses) continue;
      const b = e.poses.bounds;
      zlo = Math.min(zlo, b.z[0]); zhi = Math.max(zhi, b.z[1]);
      span = Math.max(span, b.y[1] - b.y[0]);
    }
    const height = Math.max(0.5, zhi - zlo) * 1.25;
    const width = canvas.width / views;
    return Math.min(canvas.height / height, width / Math.max(1.0, height * 0.9, span * 1.5));
  }

  function drawView(ctx, poses, k, view, x0, w, h, scale) {
    // view "side": horizontal = world x, tracking the base; "front": horizontal = world y.
    const frame = poses.frames[k];
    const hz = view === "side" ? 0 : 1;
    const centre = frame.base[hz];
    const floor = frame.floor;
    const groundY = h - 0.12 * h;
    const X = (p) => x0 + w / 2 + (p - centre) * scale;
    const Y = (z) => groundY - (z - floor) * scale;
    ctx.save();
    ctx.beginPath(); ctx.rect(x0, 0, w, h); ctx.clip();
    const sky = ctx.createLinearGradient(0, 0, 0, h);
    sky.addColorStop(0, "#cfe3f7"); sky.addColorStop(1, "#f4f8fc");
    ctx.fillStyle = sky; ctx.fillRect(x0, 0, w, h);
    // The ground: its profile along x (side view), level under the robot (front view).
    ctx.fillStyle = "#b9a27c"; ctx.strokeStyle = "#6d5a3a"; ctx.lineWidth = 2;
    ctx.beginPath();
    if (view === "side" && poses.ground && poses.ground.length > 1) {
      ctx.moveTo(X(poses.ground[0][0]), h);
      for (const [gx, gz] of poses.ground) ctx.lineTo(X(gx), Y(gz));
      ctx.lineTo(X(poses.ground[poses.ground.length - 1][0]), h);
    } else {
      ctx.moveTo(x0, h); ctx.lineTo(x0, Y(floor)); ctx.lineTo(x0 + w, Y(floor)); ctx.lineTo(x0 + w, h);
    }
    ctx.closePath(); ctx.fill();
    ctx.beginPath();
    if (view === "side" && poses.ground && poses.ground.length > 1) {
      poses.ground.forEach(([gx, gz], i) => (i ? ctx.lineTo(X(gx), Y(gz)) : ctx.moveTo(X(gx), Y(gz))));
    } else { ctx.moveTo(x0, Y(floor)); ctx.lineTo(x0 + w, Y(floor)); }
    ctx.stroke();
    // Ticks every 0.5 m along the ground, so that motion shows against it.
    if (view === "side") {
      ctx.fillStyle = "#6d5a3a";
      const step = 0.5, first = Math.ceil((centre - w / 2 / scale) / step) * step;
      for (let gx = first; gx <= centre + w / 2 / scale; gx += step) ctx.fillRect(X(gx) - 1, Y(floor), 2, 6);
    }
    // Limbs: the far leg first (side view: the right leg is behind; front: either).
    const s = frame.s;
    const order = [];
    poses.segments.forEach((seg, i) => order.push(i));
    const rank = (seg) => (seg.leg === "right" ? 0 : seg.leg === null ? 1 : 2);
    order.sort((a, b) => rank(poses.segments[a]) - rank(poses.segments[b]) ||
                         (poses.segments[a].kind === "link" ? -1 : 1));
    ctx.lineCap = "round";
    for (const i of order) {
      const seg = poses.segments[i];
      const a = 6 * i;
      ctx.strokeStyle = seg.leg ? LEG_COLORS[seg.leg] : TRUNK;
      ctx.globalAlpha = seg.kind === "link" ? 0.55 : 1;
      ctx.lineWidth = Math.max(seg.kind === "link" ? 2 : 3, seg.width * scale);
      ctx.beginPath();
      ctx.moveTo(X(s[a + hz]), Y(s[a + 2]));
      ctx.lineTo(X(s[a + 3 + hz]), Y(s[a + 5]));
      ctx.stroke();
    }
    ctx.globalAlpha = 1;
    // Feet: filled on the ground (stance), hollow in the air (swing).
    poses.feet.forEach((foot, j) => {
      const f = frame.f, px = f[3 * j + hz], pz = f[3 * j + 2];
      const standing = pz - foot.radius - floor < CONTACT;
      ctx.beginPath();
      ctx.arc(X(px), Y(pz), Math.max(4, foot.radius * scale), 0, 2 * Math.PI);
      ctx.lineWidth = 2;
      ctx.strokeStyle = LEG_COLORS[foot.leg] || TRUNK;
      ctx.fillStyle = standing ? LEG_COLORS[foot.leg] || TRUNK : "#ffffff";
      ctx.fill(); ctx.stroke();
    });
    ctx.fillStyle = "#333"; ctx.font = "12px system-ui, sans-serif";
    ctx.fillText(view === "side" ? "side" : "front", x0 + 6, 14);
    ctx.restore();
    ctx.strokeStyle = "#c9d2de"; ctx.lineWidth = 1; ctx.strokeRect(x0 + 0.5, 0.5, w - 1, h - 1);
  }

  function draw() {
    if (!viewer) return;
    let index = 0;
    for (const e of viewer.episodes) {
      if (!e.poses || !e.canvas) continue;
      const k = frameAt(e.poses, viewer.t);
      e.frame = k;
      e.canvas.dataset.frame = String(k);
      const ctx = e.canvas.getContext("2d");
      const views = e.poses.planar ? ["side"] : ["side", "front"];
      const scale = scaleFor(e.canvas, e.poses, views.length);
      const w = e.canvas.width / views.length;
      views.forEach((v, j) => drawView(ctx, e.poses, k, v, j * w, w, e.canvas.height, scale));
      if (index === 0) viewer.root.dataset.frame = String(k);
      index += 1;
    }
    const total = duration();
    viewer.scrub.max = String(Math.max(1, Math.round(total * 1000)));
    viewer.scrub.value = String(Math.round(viewer.t * 1000));
    viewer.clock.textContent = `${viewer.t.toFixed(2)} s / ${total.toFixed(2)} s`;
    viewer.play.textContent = viewer.playing ? "\u275a\u275a Pause" : "\u25b6 Play";
    viewer.play.setAttribute("aria-pressed", viewer.playing ? "true" : "false");
    viewer.root.dataset.playing = viewer.playing ? "true" : "false";
  }

  function tick(now) {
    if (!viewer) return;
    const v = viewer;
    if (v.playing && v.last !== null) {
      const total = duration();
      v.t += ((now - v.last) / 1000) * v.speed;
      if (total > 0 && v.t > total) v.t = v.t % total;  // loop: a person watches it again
      draw();
    }
    v.last = now;
    v.raf = requestAnimationFrame(tick);
  }

  function mp4(e) {
    // The MP4 of an episode: "preparing" until it is ready, then a link and a toggle.
    const box = e.mp4;
    box.replaceChildren();
    if (!e.video) {
      box.append(el("span", {class: "muted", text: "MP4 video: being made…"}));
      return;
    }
    const link = el("a", {href: e.video, target: "_blank", rel: "noopener", text: "MP4 video"});
    const toggle = el("button", {type: "button", class: "viewer-video-toggle",
                                 text: e.showingVideo ? "Show the drawing" : "Show the video"});
    toggle.addEventListener("click", () => {
      e.showingVideo = !e.showingVideo;
      if (e.showingVideo) {
        e.videoEl = el("video", {src: e.video, controls: "", autoplay: "", muted: "", loop: "", playsinline: ""});
        e.videoEl.muted = true;
        e.canvas.hidden = true;
        e.canvas.after(e.videoEl);
        e.videoEl.play().catch(() => {});
      } else {
        if (e.videoEl) e.videoEl.remove();
        e.videoEl = null;
        e.canvas.hidden = false;
      }
      mp4(e);
    });
    box.append(link, " ", toggle);
  }

  function controls() {
    const play = el("button", {type: "button", id: "viewer-play", class: "viewer-play"});
    play.addEventListener("click", () => { viewer.playing = !viewer.playing; viewer.last = null; draw(); });
    const speeds = el("span", {class: "viewer-speeds", role: "group", "aria-label": "speed"});
    for (const s of SPEEDS) {
      const b = el("button", {type: "button", "data-speed": String(s), text: `${s}\u00d7`,
                              "aria-pressed": s === viewer.speed ? "true" : "false"});
      b.addEventListener("click", () => {
        viewer.speed = s;
        for (const o of speeds.querySelectorAll("button")) o.setAttribute("aria-pressed", o === b ? "true" : "false");
        viewer.root.dataset.speed = String(s);
      });
      speeds.append(b);
    }
    const scrub = el("input", {type: "range", id: "viewer-scrub", min: "0", max: "1000", step: "1",
                               value: "0", "aria-label": "time in the episode"});
    scrub.addEventListener("input", () => {
      viewer.playing = false;
      viewer.t = Number(scrub.value) / 1000;
      draw();
    });
    const clock = el("span", {class: "viewer-clock"});
    viewer.play = play; viewer.scrub = scrub; viewer.clock = clock;
    return el("div", {class: "viewer-controls"}, [play, " ", speeds, " ", scrub, " ", clock]);
  }

  function canvasFor(box, poses) {
    const wide = poses && !poses.planar;
    const c = el("canvas", {class: "viewer-canvas", width: wide ? "640" : "420", height: "300"});
    c.style.width = "100%"; c.style.maxHeight = "300px"; c.style.background = "#f4f8fc";
    return c;
  }

  // The episodes a query shows after this one: the one compared with, or every episode of
  // a k-way question (each with its own poses and video URLs, from the state).
  function others(q, boxes) {
    const i = q.iteration;
    if (q.asks_choice) {
      return (q.shown || []).map((s, j) => ({name: `shown-${j}`, box: boxes[j], poses: s.poses || null,
                                             video: s.video}));
    }
    // the episode compared with: the previous one, or the best guess's (compare_with=best)
    return [{name: "previous", box: boxes[0],
             poses: i > 0 ? artifact(q, "previous_poses", q.reference_iteration ?? i - 1, "poses") : null,
             video: q.previous_video}];
  }

  function videos(q) {
    return [q.video || null, ...(q.asks_choice ? (q.shown || []).map((s) => s.video || null)
                                                : [q.previous_video || null])];
  }

  async function show(q, currentBox, ...otherBoxes) {
    if (viewer && viewer.raf) cancelAnimationFrame(viewer.raf);
    const i = q.iteration;
    const root = el("div", {class: "gains-viewer", "data-frame": "0", "data-speed": "1"});
    viewer = {q, root, t: 0, playing: true, speed: 1, last: null, raf: null, episodes: []};
    const specs = [
      {name: "current", box: currentBox, poses: artifact(q, "poses", i, "poses"), video: q.video},
      ...others(q, otherBoxes),
    ].filter((s) => s.box);
    const mine = viewer;
    const loaded = await Promise.all(specs.map((s) => load(s.poses)));
    if (viewer !== mine) return;  // another query came meanwhile
    specs.forEach((s, j) => {
      const e = {name: s.name, poses: loaded[j], video: s.video || null, canvas: null, frame: 0,
                 mp4: el("div", {class: "viewer-mp4"}), showingVideo: false, videoEl: null};
      viewer.episodes.push(e);
      s.box.replaceChildren();
      if (!e.poses) {
        if (e.video) {  // no poses (an older episode): its video
          const v = el("video", {src: e.video, controls: "", autoplay: "", muted: "", loop: "", playsinline: ""});
          v.muted = true; s.box.append(v); v.play().catch(() => {});
        } else {
          s.box.append(el("div", {class: "none", text: s.name === "previous" && i === 0
            ? "This is the first episode." : "No drawing of this episode."}));
        }
        return;
      }
      e.canvas = canvasFor(s.box, e.poses);
      e.canvas.dataset.episode = s.name;
      s.box.append(e.canvas, e.mp4);
      mp4(e);
    });
    currentBox.append(root);  // under the drawing: both drawings start at the same height
    root.append(controls());
    const clock = specs.length > 2 ? `All ${specs.length} episodes play on one clock.` : "Both episodes play on one clock.";
    root.append(el("div", {class: "viewer-legend muted", text:
      `Left leg orange, right leg blue; a filled foot is on the ground. ${clock}`}));
    draw();
    viewer.raf = requestAnimationFrame(tick);
  }

  function update(q) {
    if (!viewer || !q || viewer.q.query_id !== q.query_id) return;
    const ready = videos(q);
    viewer.episodes.forEach((e, j) => {
      if (e.poses && ready[j] && e.video !== ready[j]) { e.video = ready[j]; mp4(e); }
    });
  }

  function hide() {
    if (viewer && viewer.raf) cancelAnimationFrame(viewer.raf);
    viewer = null;
  }

  window.GainsViewer = {show, update, hide, get state() { return viewer; }};
})();
