// The playground page: one websocket session, the arm and three plots drawn on canvases.
// No library and no build step; nothing is fetched but this server's /ws and /download.
"use strict";

const WINDOW = 10;        // seconds shown by the plots
const MAX_DELAY = 0.45;   // s: playback further behind the newest frame than this jumps ahead
const PLAY_DELAY = 0.15;  // s: where playback restarts behind the newest frame

const $ = (id) => document.getElementById(id);
const stats = { framesDrawn: 0, framesReceived: 0, fps: 0, t: 0, q1: 0, q2: 0, tau: 0, y_ref: 0,
                pushes: [], errors: [], session: null, running: false, status: "-", controller: null };
window.pendubotStats = stats;  // read by the browser test
const hist = { t: [], q1: [], q2: [], tau: [], y_ref: [] };
window.pendubotHistory = hist;
let queue = [];            // frames received and not yet shown
let playT = null, lastNow = null, geometry = { l1: 0.2032, l2: 0.327 };
let ws = null, controllers = [], fpsCount = 0, fpsSince = performance.now();
let dirty = true;          // redraw only when something new is to be shown

function send(msg) { if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(msg)); }
function setting(name, value) { send({ type: "set", settings: { [name]: value } }); }

function showMessage(text, isError) {
  const m = $("message");
  m.textContent = text;
  m.className = isError ? "error" : "";
}

// -- controls ----------------------------------------------------------------------------
function fillControls(s) {
  for (const el of document.querySelectorAll("[data-setting]")) {
    const v = s[el.dataset.setting];
    if (document.activeElement === el) continue;
    el.value = v === null || v === undefined ? "" : v;
  }
  for (const el of document.querySelectorAll(".pair-input")) {
    if (document.activeElement !== el) el.value = s[el.dataset.pair][Number(el.id.slice(-1))];
  }
  s.x0.forEach((v, i) => { const el = $("x0-" + i); if (document.activeElement !== el) el.value = v; });
  $("custom-x0").classList.toggle("shown", s.initial === "custom");
  const c = controllers.find((c) => c.name === s.controller);
  $("controller-summary").textContent = c ? c.summary : "";
  stats.controller = s.controller;
}

function readNumber(el) {
  if (el.value.trim() === "") return el.dataset.nullable ? null : NaN;
  return Number(el.value);
}

function wireControls() {
  for (const el of document.querySelectorAll("[data-setting]")) {
    el.addEventListener("change", () => {
      const name = el.dataset.setting;
      if (el.tagName === "SELECT") {
        if (name === "initial" && el.value === "custom") {
          send({ type: "set", settings: { initial: "custom",
                 x0: [0, 1, 2, 3].map((i) => Number($("x0-" + i).value)) } });
        } else setting(name, el.value);
      } else {
        const v = readNumber(el);
        if (Number.isNaN(v)) { showMessage(name + " needs a number", true); return; }
        setting(name, v);
      }
    });
  }
  for (const el of document.querySelectorAll(".pair-input")) {
    el.addEventListener("change", () => {
      const name = el.dataset.pair;
      setting(name, [0, 1].map((i) => Number($(name + "-" + i).value) || 0));
    });
  }
  for (const el of document.querySelectorAll(".x0")) {
    el.addEventListener("change", () => {
      send({ type: "set", settings: { initial: "custom",
             x0: [0, 1, 2, 3].map((i) => Number($("x0-" + i).value) || 0) } });
    });
  }
  $("start").addEventListener("click", () => send({ type: "start" }));
  $("pause").addEventListener("click", () => send({ type: "pause" }));
  $("reset").addEventListener("click", () => send({ type: "reset" }));
  $("push").addEventListener("click", () => send({ type: "push",
    amplitude: Number($("push-amplitude").value), duration: Number($("push-duration").value) }));
}

// -- connection --------------------------------------------------------------------------
function clearRun() {
  queue = []; playT = null; dirty = true;
  for (const k in hist) hist[k].length = 0;
  stats.pushes.length = 0;
}

function connect() {
  ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws");
  ws.onopen = () => { $("conn").textContent = "connected"; $("conn").className = "badge ok"; };
  ws.onclose = () => { $("conn").textContent = "disconnected"; $("conn").className = "badge bad"; };
  ws.onmessage = (ev) => {
    const msg = JSON.parse(ev.data);
    if (msg.type === "hello") {
      stats.session = msg.session;
      controllers = msg.controllers;
      geometry = msg.geometry || geometry;
      $("controller").replaceChildren(...controllers.map((c) => new Option(c.name, c.name)));
      $("mismatch_param").replaceChildren(...msg.params.map((p) => new Option(p, p)));
      $("dl-csv").href = msg.downloads.csv;
      $("dl-json").href = msg.downloads.json;
      fillControls(msg.settings);
    } else if (msg.type === "state") {
      if (msg.t === 0 && (stats.t > 0 || queue.length)) clearRun();
      stats.running = msg.running; stats.status = msg.status;
      fillControls(msg.settings);
      const st = $("status");
      st.textContent = msg.status === "ok" ? (msg.running ? "running" : "paused")
        : msg.status === "diverged" ? "diverged at t = " + msg.diverged_at.toFixed(2) + " s (reset)"
        : "run limit reached (reset)";
      st.className = "badge " + (msg.status === "ok" ? "ok" : "bad");
      if (!stats.errorShown) showMessage("", false);
      stats.errorShown = false;
    } else if (msg.type === "frames") {
      for (let i = 0; i < msg.t.length; i++) {
        queue.push({ t: msg.t[i], q1: msg.q1[i], q2: msg.q2[i], tau: msg.tau[i], y_ref: msg.y_ref[i] });
      }
      stats.framesReceived += msg.t.length;
    } else if (msg.type === "pushed") {
      stats.pushes.push({ t: msg.t, amplitude: msg.amplitude, duration: msg.duration });
    } else if (msg.type === "busy") {
      showMessage("working...", false);
    } else if (msg.type === "error") {
      stats.errors.push(msg.message);
      stats.errorShown = true;
      showMessage(msg.message, true);
    }
  };
}

// -- drawing -----------------------------------------------------------------------------
function fitCanvas(c) {
  const r = window.devicePixelRatio || 1;
  const w = c.clientWidth, h = c.clientHeight;
  if (c.width !== Math.round(w * r) || c.height !== Math.round(h * r)) {
    c.width = Math.round(w * r); c.height = Math.round(h * r);
  }
  const ctx = c.getContext("2d");
  ctx.setTransform(r, 0, 0, r, 0, 0);
  return [ctx, w, h];
}

function drawArm(f) {
  const [ctx, w, h] = fitCanvas($("arm"));
  ctx.clearRect(0, 0, w, h);
  const s = Math.min(w, h) / (2.3 * (geometry.l1 + geometry.l2));
  const ox = w / 2, oy = h / 2;
  // q1 from the horizontal, q2 relative to link 1 (the paper's Fig. 1); y up.
  const x1 = ox + s * geometry.l1 * Math.cos(f.q1), y1 = oy - s * geometry.l1 * Math.sin(f.q1);
  const x2 = x1 + s * geometry.l2 * Math.cos(f.q1 + f.q2), y2 = y1 - s * geometry.l2 * Math.sin(f.q1 + f.q2);
  const yr = f.q1 + f.y_ref;  // where link 2 would point with q2 = y_ref
  ctx.strokeStyle = "#e0e4ea"; ctx.lineWidth = 1;
  ctx.beginPath(); ctx.moveTo(0, oy); ctx.lineTo(w, oy); ctx.moveTo(ox, 0); ctx.lineTo(ox, h); ctx.stroke();
  ctx.setLineDash([6, 5]); ctx.strokeStyle = "#e8912d"; ctx.lineWidth = 2;
  ctx.beginPath(); ctx.moveTo(x1, y1);
  ctx.lineTo(x1 + s * geometry.l2 * Math.cos(yr), y1 - s * geometry.l2 * Math.sin(yr)); ctx.stroke();
  ctx.setLineDash([]); ctx.lineCap = "round";
  ctx.strokeStyle = "#33415c"; ctx.lineWidth = 12;
  ctx.beginPath(); ctx.moveTo(ox, oy); ctx.lineTo(x1, y1); ctx.stroke();
  ctx.strokeStyle = "#1f5fbf"; ctx.lineWidth = 9;
  ctx.beginPath(); ctx.moveTo(x1, y1); ctx.lineTo(x2, y2); ctx.stroke();
  for (const [x, y, r] of [[ox, oy, 8], [x1, y1, 6]]) {
    ctx.fillStyle = "#111"; ctx.beginPath(); ctx.arc(x, y, r, 0, 2 * Math.PI); ctx.fill();
  }
  ctx.fillStyle = "#667085"; ctx.font = "12px system-ui, sans-serif";
  ctx.fillText("tau = " + f.tau.toFixed(2) + " N m", 10, h - 10);
  ctx.fillText("dashed: q2 = y_ref", w - 120, h - 10);
}

function drawPlot(id, series, label, minSpan) {
  const [ctx, w, h] = fitCanvas($(id));
  ctx.clearRect(0, 0, w, h);
  const L = 46, R = 8, T = 16, B = 18;
  const t = hist.t, n = t.length;
  const tEnd = n ? t[n - 1] : 0, tStart = Math.max(0, tEnd - WINDOW);
  let lo = Infinity, hi = -Infinity;
  for (const s of series) for (let i = 0; i < n; i++) { const v = hist[s.key][i]; if (v < lo) lo = v; if (v > hi) hi = v; }
  if (!Number.isFinite(lo)) { lo = -1; hi = 1; }
  const mid = (lo + hi) / 2, half = Math.max((hi - lo) / 2 * 1.1, minSpan / 2);
  lo = mid - half; hi = mid + half;
  const X = (v) => L + (w - L - R) * (v - tStart) / Math.max(WINDOW, 1e-9);
  const Y = (v) => T + (h - T - B) * (hi - v) / (hi - lo);
  ctx.strokeStyle = "#d0d5dd"; ctx.lineWidth = 1; ctx.strokeRect(L, T, w - L - R, h - T - B);
  ctx.fillStyle = "#667085"; ctx.font = "11px system-ui, sans-serif";
  ctx.fillText(hi.toFixed(2), 2, T + 8); ctx.fillText(lo.toFixed(2), 2, h - B);
  ctx.fillText(tStart.toFixed(1) + " s", L, h - 4); ctx.fillText((tStart + WINDOW).toFixed(1) + " s", w - R - 40, h - 4);
  ctx.fillStyle = "#1d2330"; ctx.fillText(label, L + 4, 12);
  ctx.strokeStyle = "#c0392b"; ctx.setLineDash([3, 3]);
  for (const p of stats.pushes) {
    if (p.t < tStart || p.t > tEnd) continue;
    ctx.beginPath(); ctx.moveTo(X(p.t), T); ctx.lineTo(X(p.t), h - B); ctx.stroke();
  }
  for (const s of series) {
    ctx.strokeStyle = s.color; ctx.lineWidth = 1.6; ctx.setLineDash(s.dash || []);
    ctx.beginPath();
    let started = false;
    for (let i = 0; i < n; i++) {
      if (t[i] < tStart) continue;
      const x = X(t[i]), y = Y(hist[s.key][i]);
      if (started) ctx.lineTo(x, y); else { ctx.moveTo(x, y); started = true; }
    }
    ctx.stroke();
  }
  ctx.setLineDash([]);
}

function frame(now) {
  if (queue.length) {
    const newest = queue[queue.length - 1].t;
    if (playT === null || newest - playT > MAX_DELAY) playT = newest - PLAY_DELAY;
    else if (lastNow !== null) playT += (now - lastNow) / 1000;
    let shown = null;
    while (queue.length && queue[0].t <= playT) {
      shown = queue.shift();
      for (const k in hist) hist[k].push(shown[k]);
    }
    if (shown) {
      Object.assign(stats, { t: shown.t, q1: shown.q1, q2: shown.q2, tau: shown.tau, y_ref: shown.y_ref });
      stats.framesDrawn += 1; fpsCount += 1; dirty = true;
      while (hist.t.length && hist.t[0] < shown.t - WINDOW - 1) for (const k in hist) hist[k].shift();
    }
  } else if (playT !== null && lastNow !== null && !stats.running) {
    playT = stats.t;
  }
  lastNow = now;
  if (now - fpsSince >= 1000) {
    stats.fps = fpsCount * 1000 / (now - fpsSince);
    fpsCount = 0; fpsSince = now;
    $("fps").textContent = stats.fps.toFixed(0) + " fps";
  }
  if (!dirty) { requestAnimationFrame(frame); return; }
  dirty = false;
  $("clock").textContent = "t = " + stats.t.toFixed(2) + " s";
  drawArm(stats);
  drawPlot("plot-q2", [{ key: "q2", color: "#1f5fbf" }, { key: "y_ref", color: "#e8912d", dash: [6, 4] }],
           "q2 (blue) and y_ref (dashed) [rad]", 0.2);
  drawPlot("plot-q1", [{ key: "q1", color: "#33415c" }], "q1 [rad]", 0.2);
  drawPlot("plot-tau", [{ key: "tau", color: "#2f855a" }], "tau [N m]", 1.0);
  requestAnimationFrame(frame);
}

wireControls();
connect();
requestAnimationFrame(frame);
