/* gnc live view: the basin, the vessel, its references and thrust, drawn on canvases.
 *
 * Data: GET /api/scene (the scene: basin, hull, thrusters, goals, columns, metrics, status),
 * GET /api/rows (frame rows so far, float64 row-major), then, while the source is live, the
 * WebSocket /ws?from=N (new rows as binary messages, status / metrics as JSON).
 * Frames: NED (x north, y east) [m], heading psi from north toward east [rad]; drawn north up,
 * east right. Thrust vectors are body-frame (x forward, y starboard) forces [N].
 * URL parameters: t=SECONDS|end (start time), speed=X, play=0|1.
 */
"use strict";

const S = {
  scene: null, col: {}, ncols: 0, data: new Float64Array(0), n: 0,
  t: 0, playing: false, speed: 1, follow: false, live: false, done: false,
  dropped: 0, bbox: null, lastWall: null, dirty: true, metricsShown: null,
};
const COLORS = ["#4cc3ff", "#ffb547", "#b48cff", "#39d98a", "#ff7aa8", "#ffe066", "#7ee0d0"];
const $ = (id) => document.getElementById(id);
const params = new URLSearchParams(location.search);

/* ---------- data ---------- */
function setScene(scene) {
  S.scene = scene;
  S.col = {};
  scene.columns.forEach((c, i) => { S.col[c] = i; });
  S.ncols = scene.columns.length;
  S.data = new Float64Array(0); S.n = 0; S.bbox = null;
  $("title").textContent = scene.title || "gnc live view";
  document.title = (scene.title || "gnc") + " · live view";
  showMetrics(scene.metrics);
  showSources(scene.channels || {});
}

/* the log channels the page draws from, with their frame and description (run-log metadata) */
function showSources(ch) {
  const used = [["x", "pose"], ["pose", "pose"], ["eta_d", "reference"], ["eta_ref", "reference"],
    ["goal", "goal"], ["f", "thrust commanded"], ["f_act", "thrust actual"], ["thrust_N", "thrust actual"]];
  const seen = new Set(), lines = [];
  for (const [name, role] of used) {
    const c = ch[name];
    if (!c || seen.has(role)) continue;
    seen.add(role);
    const what = c.description || c.unit || "";
    lines.push(`<b>${esc(role)}</b> ${esc(name)}${c.frame ? ` [${esc(c.frame)}]` : ""}: ${esc(what)}`);
  }
  $("sources").innerHTML = lines.join("<br>");
}

function appendRows(buf) {
  if (!S.ncols) return;
  const rows = new Float64Array(buf);
  const k = Math.floor(rows.length / S.ncols);
  if (!k) return;
  const need = (S.n + k) * S.ncols;
  if (need > S.data.length) {
    const grown = new Float64Array(Math.max(need, 2 * S.data.length));
    grown.set(S.data.subarray(0, S.n * S.ncols));
    S.data = grown;
  }
  S.data.set(rows.subarray(0, k * S.ncols), S.n * S.ncols);
  growBox(S.n, S.n + k);
  S.n += k;
  S.dirty = true;
}

function v(i, name) { return S.data[i * S.ncols + S.col[name]]; }
function tAt(i) { return S.data[i * S.ncols]; }
function tEnd() { return S.n ? tAt(S.n - 1) : 0; }
function tStart() { return S.n ? tAt(0) : 0; }
function indexAt(t) { /* last row with time <= t */
  let lo = 0, hi = S.n - 1;
  if (hi < 0) return -1;
  if (t <= tAt(0)) return 0;
  while (lo < hi) { const mid = (lo + hi + 1) >> 1; if (tAt(mid) <= t) lo = mid; else hi = mid - 1; }
  return lo;
}

function growBox(from, to) {
  let b = S.bbox;
  if (!b) {
    b = { x0: Infinity, x1: -Infinity, y0: Infinity, y1: -Infinity };
    for (const g of S.scene.goals) addPt(b, g.eta[0], g.eta[1], g.pos_tol_m);
    for (const p of S.scene.paths) for (const w of p) addPt(b, w[0], w[1], 0.3);
    addPt(b, 0, 0, 0.5); /* the mocap origin stays in view */
  }
  for (let i = from; i < to; i++) addPt(b, v(i, "x"), v(i, "y"), 0);
  S.bbox = b;
}
function addPt(b, x, y, r) {
  if (!isFinite(x) || !isFinite(y)) return;
  b.x0 = Math.min(b.x0, x - r); b.x1 = Math.max(b.x1, x + r);
  b.y0 = Math.min(b.y0, y - r); b.y1 = Math.max(b.y1, y + r);
}

async function load() {
  let scene;
  for (;;) {
    try {
      const r = await fetch("/api/scene", { cache: "no-store" });
      scene = await r.json();
      if (scene.columns && scene.columns.length) break;
    } catch (e) { /* server not up yet */ }
    await new Promise((res) => setTimeout(res, 500));
  }
  setScene(scene);
  status(scene.status || {});
  const r = await fetch("/api/rows", { cache: "no-store" });
  appendRows(await r.arrayBuffer());
  const t0 = params.get("t");
  S.speed = parseFloat(params.get("speed") || "1") || 1;
  $("speed").value = String(S.speed);
  if (S.live) { S.follow = true; }
  else if (t0 === "end") S.t = tEnd();
  else if (t0 !== null) S.t = Math.min(tEnd(), Math.max(tStart(), parseFloat(t0) || 0));
  else S.t = tStart();
  S.playing = S.live ? false : params.get("play") !== "0";
  if (!S.done || S.live) connect();
  window.gncView.ready = true;
  requestAnimationFrame(frame);
}

function connect() {
  const ws = new WebSocket(`ws://${location.host}/ws?from=${S.n}`);
  ws.binaryType = "arraybuffer";
  ws.onmessage = (ev) => {
    if (typeof ev.data !== "string") { appendRows(ev.data); return; }
    const m = JSON.parse(ev.data);
    if (m.type === "scene") { if (!S.scene || m.title !== S.scene.title || S.n === 0) setScene(m); }
    else if (m.type === "status") status(m);
    else if (m.type === "metrics") { S.scene.metrics = m.metrics; showMetrics(m.metrics); }
  };
  ws.onclose = () => { if (!S.done) setTimeout(connect, 1000); };
}

function status(m) {
  S.live = !!m.live; S.done = !!m.done; S.dropped = m.dropped || 0;
  if (!S.live) S.follow = false;
  const b = $("badge");
  const src = S.scene ? S.scene.source : "";
  if (S.live) { b.textContent = `live · ${src}`; b.className = "badge live"; }
  else if (src === "replay") { b.textContent = "replay"; b.className = "badge replay"; }
  else { b.textContent = S.done ? `${src} · complete` : src; b.className = "badge done"; }
  $("dropped").textContent = String(S.dropped);
  $("live").style.display = S.live ? "" : "none";
  S.dirty = true;
}

/* ---------- metrics panel ---------- */
function showMetrics(m) {
  const box = $("metrics");
  S.metricsShown = m;
  const res = $("result");
  if (!m) { res.textContent = ""; res.className = "result"; return; }
  let html = "<table><tr>" + m.header.map((h) => `<th>${esc(h)}</th>`).join("") + "</tr>";
  for (const row of m.rows) {
    html += "<tr>" + row.map((c, j) => `<td class="${j >= 3 ? "paper" : ""}">${esc(c)}</td>`).join("") + "</tr>";
  }
  html += "</table>";
  if (m.legs && m.legs.length) {
    html += '<div class="legs">' + m.legs.map((l) =>
      `<span class="chip ${l.passed ? "pass" : "fail"}" title="${esc(l.label)}">` +
      `leg ${l.index + 1} ${l.passed ? "PASS" : "FAIL"}${l.settle_s != null ? ` · ${l.settle_s.toFixed(1)} s` : ""}</span>`
    ).join("") + "</div>";
  }
  if (m.note) html += `<p class="note">${esc(m.note)}</p>`;
  box.innerHTML = html;
  if (m.passed === true || m.passed === false) {
    res.textContent = m.passed ? "PASS" : "FAIL"; res.className = "result " + (m.passed ? "pass" : "fail");
  }
}
function esc(s) { return String(s).replace(/[&<>"]/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" }[c])); }

/* ---------- canvases ---------- */
function fit(canvas) {
  const r = canvas.getBoundingClientRect(), d = window.devicePixelRatio || 1;
  const w = Math.max(1, Math.round(r.width * d)), h = Math.max(1, Math.round(r.height * d));
  if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
  const ctx = canvas.getContext("2d");
  ctx.setTransform(d, 0, 0, d, 0, 0);
  return { ctx, w: r.width, h: r.height };
}

/* NED metres -> screen pixels, north up, east right. */
function mapper(box, w, h, pad) {
  const sx = (w - 2 * pad) / (box.y1 - box.y0), sy = (h - 2 * pad) / (box.x1 - box.x0);
  const s = Math.min(sx, sy);
  const cy = (box.y0 + box.y1) / 2, cx = (box.x0 + box.x1) / 2;
  return { s, X: (e) => w / 2 + (e - cy) * s, Y: (n) => h / 2 - (n - cx) * s,
    e0: cy - w / 2 / s, e1: cy + w / 2 / s, n0: cx - h / 2 / s, n1: cx + h / 2 / s };
}
/* body (forward, starboard) at pose (x, y, psi) -> NED */
function body(x, y, psi, bx, by) {
  const c = Math.cos(psi), s = Math.sin(psi);
  return [x + bx * c - by * s, y + bx * s + by * c];
}
function hullPoints(L, B) {
  if (L / B < 1.3) { /* a round hull (C/S Saucer) */
    const pts = [];
    for (let k = 0; k < 32; k++) { const a = (2 * Math.PI * k) / 32; pts.push([0.5 * L * Math.cos(a), 0.5 * B * Math.sin(a)]); }
    return pts;
  }
  const l = L / 2, b = B / 2, pts = [[-l, -b * 0.9], [-l * 0.96, -b], [l * 0.35, -b]];
  for (let k = 1; k < 10; k++) { /* the bow: a parabola to the stem */
    const u = k / 10; pts.push([l * 0.35 + u * l * 0.65, -b * (1 - u * u)]);
  }
  pts.push([l, 0]);
  for (let k = 9; k >= 1; k--) { const u = k / 10; pts.push([l * 0.35 + u * l * 0.65, b * (1 - u * u)]); }
  pts.push([l * 0.35, b], [-l * 0.96, b], [-l, b * 0.9]);
  return pts;
}
function poly(ctx, m, pts, x, y, psi) {
  ctx.beginPath();
  pts.forEach((p, k) => { const q = body(x, y, psi, p[0], p[1]); if (k) ctx.lineTo(m.X(q[1]), m.Y(q[0])); else ctx.moveTo(m.X(q[1]), m.Y(q[0])); });
  ctx.closePath();
}
function arrow(ctx, x0, y0, x1, y1, color, width, filled) {
  const dx = x1 - x0, dy = y1 - y0, len = Math.hypot(dx, dy);
  if (len < 2) return;
  const ux = dx / len, uy = dy / len, hl = Math.min(12, 0.4 * len + 4), hw = hl * 0.55;
  ctx.strokeStyle = color; ctx.fillStyle = color; ctx.lineWidth = width;
  ctx.beginPath(); ctx.moveTo(x0, y0); ctx.lineTo(x1 - ux * hl * 0.8, y1 - uy * hl * 0.8); ctx.stroke();
  ctx.beginPath(); ctx.moveTo(x1, y1);
  ctx.lineTo(x1 - ux * hl - uy * hw, y1 - uy * hl + ux * hw);
  ctx.lineTo(x1 - ux * hl + uy * hw, y1 - uy * hl - ux * hw); ctx.closePath();
  if (filled) ctx.fill(); else { ctx.lineWidth = 1.5; ctx.stroke(); }
}

function drawBasin(ctx, m, w, h, detailed) {
  const b = S.scene.basin;
  ctx.fillStyle = "#1c242d"; ctx.fillRect(0, 0, w, h); /* beyond the walls */
  const X0 = m.X(b.y_min), X1 = m.X(b.y_max), Y0 = m.Y(b.x_max), Y1 = m.Y(b.x_min);
  const grad = ctx.createLinearGradient(0, Y0, 0, Y1);
  grad.addColorStop(0, "#0d2a3d"); grad.addColorStop(1, "#0a2233");
  ctx.fillStyle = grad; ctx.fillRect(X0, Y0, X1 - X0, Y1 - Y0);
  if (detailed) { /* a grid of 0.5, 1, 2, 5 or 10 m (lines >= 40 px apart), labelled at the edges */
    const step = [0.5, 1, 2, 5, 10].find((d) => d * m.s >= 40) || 10;
    const major = step < 1 ? 1 : step, lab = (v) => `${v >= 0 ? "+" : ""}${v.toFixed(step < 1 ? 1 : 0)}`;
    const isMajor = (v) => Math.abs(v / major - Math.round(v / major)) < 1e-9;
    ctx.lineWidth = 1; ctx.font = "11px DejaVu Sans, sans-serif"; ctx.fillStyle = "#5f7487";
    for (let e = Math.ceil(m.e0 / step) * step; e <= m.e1; e += step) {
      ctx.strokeStyle = isMajor(e) ? "#1d3a50" : "#16303f";
      ctx.beginPath(); ctx.moveTo(m.X(e), 0); ctx.lineTo(m.X(e), h); ctx.stroke();
      if (isMajor(e)) ctx.fillText(`E ${lab(e)} m`, m.X(e) + 3, 14);
    }
    for (let n = Math.ceil(m.n0 / step) * step; n <= m.n1; n += step) {
      ctx.strokeStyle = isMajor(n) ? "#1d3a50" : "#16303f";
      ctx.beginPath(); ctx.moveTo(0, m.Y(n)); ctx.lineTo(w, m.Y(n)); ctx.stroke();
      if (isMajor(n)) ctx.fillText(`N ${lab(n)} m`, 4, m.Y(n) - 3);
    }
  }
  ctx.strokeStyle = "#9fb3c6"; ctx.lineWidth = detailed ? 4 : 2; /* the walls */
  ctx.strokeRect(X0, Y0, X1 - X0, Y1 - Y0);
  /* the motion-capture origin: N and E axes */
  const ox = m.X(0), oy = m.Y(0), a = detailed ? Math.max(30, 0.5 * m.s) : 10;
  arrow(ctx, ox, oy, ox, oy - a, "#ff5c6c", 2, true);
  arrow(ctx, ox, oy, ox + a, oy, "#39d98a", 2, true);
  if (detailed) {
    ctx.fillStyle = "#c7d3df"; ctx.font = "12px DejaVu Sans, sans-serif";
    ctx.fillText("N", ox + 4, oy - a + 4); ctx.fillText("E", ox + a - 6, oy + 14);
    ctx.fillStyle = "#7d8fa1"; ctx.fillText("mocap origin", ox + 6, oy + 28);
  }
}

function drawGoals(ctx, m, leg, small) {
  const goals = S.scene.goals, labels = {};
  goals.forEach((g, k) => { /* one label per position: "1, 6" where goals coincide */
    const key = `${g.eta[0].toFixed(2)},${g.eta[1].toFixed(2)}`;
    labels[key] = labels[key] ? `${labels[key]}, ${k + 1}` : String(k + 1);
  });
  goals.forEach((g, k) => {
    const [gx, gy, gp] = g.eta, X = m.X(gy), Y = m.Y(gx);
    const gl = g.leg == null ? k : g.leg, active = gl === leg, past = isFinite(leg) && gl < leg;
    const col = active ? "#ffb547" : past ? "#8a7650" : "#d0a060";
    ctx.strokeStyle = col; ctx.lineWidth = active ? 2.5 : 1.5;
    const r = Math.max(small ? 2 : 4, g.pos_tol_m * m.s);
    ctx.beginPath(); ctx.arc(X, Y, r, 0, 2 * Math.PI); ctx.stroke();
    if (small) return;
    /* heading and its tolerance wedge (screen angle of NED heading psi: psi - pi/2) */
    const L = r * 1.6, a = gp - Math.PI / 2;
    ctx.fillStyle = active ? "rgba(255,181,71,0.22)" : "rgba(168,132,74,0.12)";
    ctx.beginPath(); ctx.moveTo(X, Y); ctx.arc(X, Y, L, a - g.yaw_tol_rad, a + g.yaw_tol_rad); ctx.closePath(); ctx.fill();
    ctx.beginPath(); ctx.moveTo(X, Y); ctx.lineTo(X + L * Math.cos(a), Y + L * Math.sin(a)); ctx.stroke();
    ctx.fillStyle = col; ctx.font = "bold 13px DejaVu Sans, sans-serif";
    const key = `${g.eta[0].toFixed(2)},${g.eta[1].toFixed(2)}`;
    if (labels[key]) { /* drawn once, by the first goal at this position */
      const text = labels[key]; delete labels[key];
      ctx.fillText(text, X - r * 0.75 - ctx.measureText(text).width - 2, Y - r * 0.75 - 3);
    }
  });
  for (const p of S.scene.paths) {
    ctx.setLineDash([8, 6]); ctx.strokeStyle = "#ffb547"; ctx.lineWidth = 1.5;
    ctx.beginPath(); p.forEach((w, k) => { if (k) ctx.lineTo(m.X(w[1]), m.Y(w[0])); else ctx.moveTo(m.X(w[1]), m.Y(w[0])); }); ctx.stroke();
    ctx.setLineDash([]);
    for (const w of p) { ctx.fillStyle = "#ffb547"; ctx.beginPath(); ctx.arc(m.X(w[1]), m.Y(w[0]), 3, 0, 2 * Math.PI); ctx.fill(); }
  }
}

function drawTrail(ctx, m, i, width) {
  if (i < 1) return;
  ctx.lineWidth = width; ctx.strokeStyle = "rgba(76,195,255,0.85)"; ctx.lineJoin = "round";
  ctx.beginPath();
  let px = null, py = null, started = false;
  for (let k = 0; k <= i; k++) {
    const x = v(k, "x"), y = v(k, "y");
    if (!isFinite(x) || !isFinite(y)) { started = false; continue; }
    const X = m.X(y), Y = m.Y(x);
    if (started && Math.abs(X - px) + Math.abs(Y - py) < 1.5 && k !== i) continue;
    if (started) ctx.lineTo(X, Y); else ctx.moveTo(X, Y);
    started = true; px = X; py = Y;
  }
  ctx.stroke();
}

function drawVessel(ctx, m, i) {
  const ves = S.scene.vessel, pts = hullPoints(ves.L, ves.B);
  const xr = v(i, "x_ref"), yr = v(i, "y_ref"), pr = v(i, "psi_ref");
  if (isFinite(xr)) { /* reference pose: a dashed ghost hull */
    ctx.setLineDash([6, 4]); ctx.strokeStyle = "#b48cff"; ctx.lineWidth = 1.5;
    poly(ctx, m, pts, xr, yr, pr); ctx.stroke(); ctx.setLineDash([]);
  }
  const xh = v(i, "x_hat"), yh = v(i, "y_hat");
  if (isFinite(xh)) { ctx.fillStyle = "#ffe066"; ctx.beginPath(); ctx.arc(m.X(yh), m.Y(xh), 3, 0, 2 * Math.PI); ctx.fill(); }
  const x = v(i, "x"), y = v(i, "y"), psi = v(i, "psi");
  if (!isFinite(x)) return;
  poly(ctx, m, pts, x, y, psi);
  const armed = v(i, "armed");
  ctx.fillStyle = armed === 0 ? "rgba(255,92,108,0.35)" : "rgba(232,238,245,0.88)"; ctx.fill();
  ctx.strokeStyle = "#ffffff"; ctx.lineWidth = 1.5; ctx.stroke();
  const bow = body(x, y, psi, ves.L * 0.5 + 0.15, 0); /* heading line */
  ctx.strokeStyle = "#ffffff"; ctx.lineWidth = 1.5; ctx.beginPath(); ctx.moveTo(m.X(y), m.Y(x)); ctx.lineTo(m.X(bow[1]), m.Y(bow[0])); ctx.stroke();
  const full = Math.max(1.0 * ves.L, 40 / m.s); /* metres of arrow at full thrust */
  for (const th of ves.thrusters) {
    const p = body(x, y, psi, th.x, th.y), X = m.X(p[1]), Y = m.Y(p[0]);
    for (const kind of ["cmd", "act"]) {
      const fx = v(i, `${th.name}.fx_${kind}`), fy = v(i, `${th.name}.fy_${kind}`);
      if (!isFinite(fx) || !isFinite(fy)) continue;
      const mag = Math.hypot(fx, fy); /* length grows as sqrt(|F|): small forces stay visible */
      const k = mag > 0 ? (full * Math.sqrt(Math.min(1, mag / th.max_force_N))) / mag : 0;
      const q = body(p[0], p[1], psi, fx * k, fy * k); /* force direction rotated to NED */
      arrow(ctx, X, Y, m.X(q[1]), m.Y(q[0]), kind === "cmd" ? "#ff7a45" : "#39d98a", kind === "cmd" ? 2 : 3.5, kind !== "cmd");
    }
    ctx.fillStyle = "#0b1118"; ctx.strokeStyle = "#9fb3c6"; ctx.lineWidth = 1;
    ctx.beginPath(); ctx.arc(X, Y, 3.5, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
  }
}

function drawScene(i) {
  const { ctx, w, h } = fit($("scene"));
  const b = S.bbox || { x0: -2, x1: 2, y0: -2, y1: 2 };
  const L = S.scene.vessel.L, pad = Math.max(0.8, L);
  let box = { x0: b.x0 - pad, x1: b.x1 + pad, y0: b.y0 - pad, y1: b.y1 + pad };
  const minSpan = 4;
  if (box.x1 - box.x0 < minSpan) { const c = (box.x0 + box.x1) / 2; box.x0 = c - minSpan / 2; box.x1 = c + minSpan / 2; }
  if (box.y1 - box.y0 < minSpan) { const c = (box.y0 + box.y1) / 2; box.y0 = c - minSpan / 2; box.y1 = c + minSpan / 2; }
  const m = mapper(box, w, h, 24);
  S.view = box;
  drawBasin(ctx, m, w, h, true);
  if (i < 0) return;
  drawGoals(ctx, m, v(i, "leg"), false);
  drawTrail(ctx, m, i, 2.5);
  drawVessel(ctx, m, i);
  /* scale bar and north arrow */
  const bar = m.s >= 60 ? 1 : 5;
  ctx.fillStyle = "#c7d3df"; ctx.fillRect(w - 30 - bar * m.s, h - 24, bar * m.s, 4);
  ctx.font = "12px DejaVu Sans, sans-serif"; ctx.fillText(`${bar} m`, w - 30 - bar * m.s, h - 30);
  arrow(ctx, w - 34, 64, w - 34, 22, "#c7d3df", 2, true);
  ctx.fillText("N", w - 38, 80);
}

function drawOverview(i) {
  const { ctx, w, h } = fit($("overview"));
  const b = S.scene.basin;
  const m = mapper({ x0: b.x_min, x1: b.x_max, y0: b.y_min, y1: b.y_max }, w, h, 10);
  drawBasin(ctx, m, w, h, false);
  if (i < 0) return;
  drawGoals(ctx, m, v(i, "leg"), true);
  drawTrail(ctx, m, i, 1.5);
  if (S.view) { /* the main view's window */
    const V = S.view; ctx.strokeStyle = "rgba(255,255,255,0.5)"; ctx.lineWidth = 1;
    ctx.strokeRect(m.X(V.y0), m.Y(V.x1), (V.y1 - V.y0) * m.s, (V.x1 - V.x0) * m.s);
  }
  const x = v(i, "x"), y = v(i, "y"), psi = v(i, "psi");
  if (isFinite(x)) {
    const pts = [[6, 0], [-4, -4], [-4, 4]].map((p) => body(0, 0, psi, p[0], p[1]));
    ctx.fillStyle = "#ffffff"; ctx.beginPath();
    pts.forEach((p, k) => { const X = m.X(y) + p[1], Y = m.Y(x) - p[0]; if (k) ctx.lineTo(X, Y); else ctx.moveTo(X, Y); });
    ctx.closePath(); ctx.fill();
  }
}

/* three strips: position error, yaw error, thrust per thruster; the last WINDOW seconds */
const WINDOW = 60;
function drawPlots(i) {
  const { ctx, w, h } = fit($("plots"));
  ctx.fillStyle = "#121b25"; ctx.fillRect(0, 0, w, h);
  if (i < 0) return;
  const t1 = Math.max(tAt(i), tStart() + Math.min(WINDOW, tEnd() - tStart())), t0 = t1 - WINDOW;
  const k0 = Math.max(0, indexAt(t0));
  const ths = S.scene.vessel.thrusters;
  const strips = [
    { title: `position error (to ${isFinite(v(i, "x_goal")) ? "goal" : "reference"})`, unit: "m",
      series: [{ f: (k) => v(k, "e_pos"), c: COLORS[0] }], min: 0.05, zero: true },
    { title: "yaw error", unit: "deg", series: [{ f: (k) => v(k, "e_yaw"), c: COLORS[2] }], min: 2, sym: true },
    { title: "thrust", unit: "N", min: 0.2, zero: true, series: ths.flatMap((th, j) => [
      { f: (k) => Math.hypot(v(k, `${th.name}.fx_cmd`), v(k, `${th.name}.fy_cmd`)), c: COLORS[(j + 1) % COLORS.length], label: th.name },
      { f: (k) => Math.hypot(v(k, `${th.name}.fx_act`), v(k, `${th.name}.fy_act`)), c: COLORS[(j + 1) % COLORS.length], dash: true },
    ]) },
  ];
  const left = 56, right = 14, gap = 26, sh = (h - gap * strips.length - 18) / strips.length;
  strips.forEach((st, si) => {
    const top = 18 + si * (sh + gap), X = (t) => left + ((t - t0) / WINDOW) * (w - left - right);
    let lo = Infinity, hi = -Infinity;
    for (const s of st.series) for (let k = k0; k <= i; k++) { const y = s.f(k); if (isFinite(y)) { lo = Math.min(lo, y); hi = Math.max(hi, y); } }
    if (!isFinite(lo)) { lo = 0; hi = st.min; }
    if (st.zero) lo = 0;
    if (st.sym) { const a = Math.max(Math.abs(lo), Math.abs(hi)); lo = -a; hi = a; }
    if (hi - lo < st.min) { const c = st.sym ? 0 : lo; hi = st.zero ? st.min : c + st.min / 2; lo = st.zero ? 0 : c - st.min / 2; }
    const padY = 0.05 * (hi - lo); hi += padY; if (!st.zero) lo -= padY;
    const Y = (y) => top + sh - ((y - lo) / (hi - lo)) * sh;
    ctx.strokeStyle = "#22303e"; ctx.lineWidth = 1; ctx.strokeRect(left, top, w - left - right, sh);
    ctx.fillStyle = "#7d8fa1"; ctx.font = "11px DejaVu Sans, sans-serif";
    for (const y of [lo, (lo + hi) / 2, hi]) { ctx.fillText(y.toFixed(Math.abs(hi - lo) < 1 ? 2 : 1), 6, Y(y) + 4); }
    if (st.sym) { ctx.strokeStyle = "#2c3d4e"; ctx.beginPath(); ctx.moveTo(left, Y(0)); ctx.lineTo(w - right, Y(0)); ctx.stroke(); }
    ctx.fillStyle = "#c7d3df"; ctx.font = "12px DejaVu Sans, sans-serif";
    let label = `${st.title} [${st.unit}]`;
    if (st.series.length === 1) { const y = st.series[0].f(i); if (isFinite(y)) label += `   ${y.toFixed(3)}`; }
    ctx.fillText(label, left, top - 5);
    let lx = left + 190;
    for (const s of st.series) {
      ctx.strokeStyle = s.c; ctx.lineWidth = s.dash ? 1.2 : 1.8; ctx.setLineDash(s.dash ? [4, 3] : []);
      ctx.beginPath(); let on = false, lastX = -1;
      for (let k = k0; k <= i; k++) {
        const y = s.f(k); if (!isFinite(y)) { on = false; continue; }
        const px = X(tAt(k)); if (on && px - lastX < 0.7 && k !== i) continue;
        if (on) ctx.lineTo(px, Y(y)); else ctx.moveTo(px, Y(y)); on = true; lastX = px;
      }
      ctx.stroke(); ctx.setLineDash([]);
      if (s.label) { ctx.fillStyle = s.c; ctx.fillText(s.label, lx, top - 5); lx += ctx.measureText(s.label).width + 14; }
    }
  });
  ctx.fillStyle = "#7d8fa1"; ctx.font = "11px DejaVu Sans, sans-serif";
  ctx.fillText(`last ${WINDOW} s · dashed: actual`, w - 170, h - 2);
}

/* ---------- the frame loop ---------- */
function frame(wall) {
  const dt = S.lastWall == null ? 0 : (wall - S.lastWall) / 1000;
  S.lastWall = wall;
  if (S.follow) S.t = tEnd();
  else if (S.playing && S.n) {
    S.t += dt * S.speed;
    if (S.t >= tEnd()) { S.t = tEnd(); if (!S.live) S.playing = false; }
  }
  const i = indexAt(S.t);
  if (S.dirty || S.playing || S.follow || i !== S.lastI) {
    S.dirty = false; S.lastI = i;
    drawScene(i); drawOverview(i); drawPlots(i); readouts(i);
  }
  window.gncView.t = S.t; window.gncView.index = i; window.gncView.rows = S.n;
  requestAnimationFrame(frame);
}

function readouts(i) {
  $("play").textContent = S.playing ? "❚❚" : "▶";
  $("live").className = S.follow ? "on" : "";
  if (i < 0) return;
  $("time").textContent = tAt(i).toFixed(2);
  const leg = v(i, "leg"), n = S.scene.n_legs || S.scene.goals.length;
  $("leg").textContent = isFinite(leg) ? (n ? (leg >= n ? "done" : `${leg + 1} / ${n}`) : String(leg + 1)) : "–";
  const ep = v(i, "e_pos"), ey = v(i, "e_yaw");
  $("epos").textContent = isFinite(ep) ? ep.toFixed(3) : "–";
  $("eyaw").textContent = isFinite(ey) ? ey.toFixed(2) : "–";
  const span = tEnd() - tStart();
  const sl = $("slider");
  if (document.activeElement !== sl) sl.value = String(span > 0 ? Math.round(((tAt(i) - tStart()) / span) * 1000) : 0);
  $("span").textContent = `${tAt(i).toFixed(1)} / ${tEnd().toFixed(1)} s`;
}

/* ---------- controls ---------- */
$("play").onclick = () => {
  S.follow = false;
  if (!S.playing && S.t >= tEnd()) S.t = tStart();
  S.playing = !S.playing; S.dirty = true;
};
$("speed").onchange = (e) => { S.speed = parseFloat(e.target.value); };
$("slider").oninput = (e) => {
  S.follow = false;
  S.t = tStart() + (parseFloat(e.target.value) / 1000) * (tEnd() - tStart()); S.dirty = true;
};
$("live").onclick = () => { S.follow = !S.follow; S.playing = false; S.dirty = true; };
window.addEventListener("keydown", (e) => { if (e.code === "Space") { e.preventDefault(); $("play").click(); } });
window.addEventListener("resize", () => { S.dirty = true; });
window.gncView = { ready: false, t: 0, index: -1, rows: 0,
  seek: (t) => { S.follow = false; S.playing = false; S.t = t; S.dirty = true; },
  play: (speed) => { S.follow = false; S.speed = speed || S.speed; S.playing = true; } };
load();
