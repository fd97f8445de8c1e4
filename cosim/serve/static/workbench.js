// The cosim workbench page: choose, run, watch (uPlot plots, the mechanism), steer, keep.
// No build step, no CDN: plain script over the server's /api and one WebSocket per run.
"use strict";
const $ = (id) => document.getElementById(id);
const params = new URLSearchParams(location.search);
const state = { run: null, ws: null, names: [], meta: null, t: [], cols: {}, trail: [],
                extra: [], overlay: null, dirty: false, frames: 0 };
window.workbench = state;  // for the tests: what the page holds

function message(text, ok) {
  const m = $("message");
  m.textContent = text || "";
  m.className = ok ? "ok" : "";
}
async function api(path, opts) {
  const r = await fetch(path, opts);
  let body = null;
  try { body = await r.json(); } catch (e) { body = { error: `${path}: HTTP ${r.status}` }; }
  if (!r.ok) throw new Error(body.error || `${path}: HTTP ${r.status}`);
  return body;
}
const post = (path, body) => api(path, { method: "POST", headers: { "Content-Type": "application/json" },
                                         body: JSON.stringify(body || {}) });

// ------------------------------------------------------------------ choose
async function loadOptions() {
  const o = await api("api/options");
  const sel = $("scenario");
  sel.innerHTML = "";
  for (const [name, desc] of Object.entries(o.scenarios)) sel.add(new Option(`${name}: ${desc}`, name));
  for (const name of o.uploads) sel.add(new Option(name, name));
  for (const e of o.environments) $("environment").add(new Option(e, e));
  for (const c of o.controllers) $("controller").add(new Option(c, c));
  if (params.get("run")) sel.value = params.get("run");
}
async function loadParameters() {
  const q = new URLSearchParams({ scenario: $("scenario").value, environment: $("environment").value,
                                  controller: $("controller").value });
  const box = $("params");
  box.textContent = "loading the model descriptions...";
  try {
    const p = await api("api/parameters?" + q);
    box.innerHTML = "";
    for (const [inst, rows] of Object.entries(p)) {
      const table = document.createElement("table");
      table.innerHTML = `<caption>${inst}</caption>`;
      for (const r of rows) {
        const tr = table.insertRow();
        const range = (r.min != null || r.max != null) ? ` [${r.min ?? ""}, ${r.max ?? ""}]` : "";
        tr.title = `${r.description || ""}${range} (${r.variability})`;
        tr.insertCell().textContent = r.name;
        const input = document.createElement("input");
        input.dataset.key = `${inst}.${r.name}`;
        input.placeholder = r.value ?? r.start ?? "";
        tr.insertCell().appendChild(input);
        tr.insertCell().textContent = (r.unit || "") + range;
      }
      box.appendChild(table);
    }
  } catch (e) { box.textContent = ""; message(e.message); }
}
$("upload").addEventListener("change", async (ev) => {
  const f = ev.target.files[0];
  if (!f) return;
  try {
    const r = await api("api/upload?name=" + encodeURIComponent(f.name), { method: "POST", body: f });
    $("scenario").add(new Option(r.scenario, r.scenario));
    $("scenario").value = r.scenario;
    message(`loaded ${f.name}`, true);
    loadParameters();
  } catch (e) { message(e.message); }
});
for (const id of ["scenario", "environment", "controller"])
  $(id).addEventListener("change", () => { if ($("params-box").open) loadParameters(); });
$("params-box").addEventListener("toggle", () => { if ($("params-box").open) loadParameters(); });

// ------------------------------------------------------------------ plots
const plots = {};
window.workbenchPlots = plots;  // for the tests: the uPlot instances
function bandHook(key) {  // the [expect] bound as a band around zero error
  return (u) => {
    const b = state.meta && state.meta.bounds[key];
    if (!b || b.max == null) return;
    const scale = key === "max_position_error" ? 1e3 : 1;
    const ctx = u.ctx, yScale = key === "max_position_error" ? "mm" : "N";
    const y0 = u.valToPos(b.max * scale, yScale, true), y1 = u.valToPos(-b.max * scale, yScale, true);
    const w = state.meta.window || [u.scales.x.min, u.scales.x.max];
    const x0 = Math.max(u.bbox.left, u.valToPos(w[0], "x", true));
    const x1 = Math.min(u.bbox.left + u.bbox.width, u.valToPos(w[1], "x", true));
    ctx.save();
    ctx.fillStyle = key === "max_position_error" ? "rgba(30,120,200,0.12)" : "rgba(200,60,30,0.12)";
    ctx.fillRect(x0, Math.min(y0, y1), x1 - x0, Math.abs(y1 - y0));
    ctx.restore();
  };
}
function makePlot(el, title, series, extra) {
  const width = Math.max(520, $("plots").clientWidth - 10);
  const opts = Object.assign({ title, width, height: 170, scales: { x: { time: false } },
    series: [{ label: "t [s]" }].concat(series),
    axes: [{ label: "t [s]" }, { scale: series[0].scale || "y", label: series[0].scale || "" }] }, extra || {});
  return new uPlot(opts, [[]].concat(series.map(() => [])), $(el));
}
function resetPlots() {
  for (const p of Object.values(plots)) p.destroy();
  const o = state.overlay ? [{ label: `F (${state.overlay.id})`, stroke: "#999", dash: [5, 4], scale: "N" }] : [];
  const ox = state.overlay ? [{ label: `x (${state.overlay.id})`, stroke: "#999", dash: [5, 4], scale: "mm" }] : [];
  plots.force = makePlot("plot-force", "Normal force", [
    { label: "desired [N]", stroke: "#c33", scale: "N" }, { label: "actual [N]", stroke: "#236", scale: "N" }].concat(o));
  plots.position = makePlot("plot-position", "Tip position along the surface", [
    { label: "desired [mm]", stroke: "#c33", scale: "mm" }, { label: "actual [mm]", stroke: "#236", scale: "mm" }].concat(ox));
  plots.errors = makePlot("plot-errors", "Tracking errors (bands: the [expect] bounds)", [
    { label: "position error [mm]", stroke: "#17a", scale: "mm" }, { label: "force error [N]", stroke: "#a41", scale: "N" }],
    { axes: [{ label: "t [s]" }, { scale: "mm", label: "mm" }, { scale: "N", side: 1, label: "N", grid: { show: false } }],
      hooks: { drawClear: [bandHook("max_position_error"), bandHook("max_force_error")] } });
  plots.extra = makePlot("plot-extra", "Added variables", state.extra.length ?
    state.extra.map((n, i) => ({ label: n, stroke: ["#690", "#909", "#b60", "#077"][i % 4] })) : [{ label: "-" }]);
}
function col(name) { return state.cols[name] || []; }
function interp(t, xs, ys) {  // the overlay's record at the live run's times
  const out = new Array(t.length);
  let j = 0;
  for (let i = 0; i < t.length; i++) {
    while (j < xs.length - 2 && xs[j + 1] < t[i]) j++;
    const a = xs[j], b = xs[j + 1];
    out[i] = (b === undefined || t[i] > xs[xs.length - 1]) ? null :
      ys[j] + (ys[j + 1] - ys[j]) * Math.max(0, Math.min(1, (t[i] - a) / (b - a || 1)));
  }
  return out;
}
function redraw() {
  state.dirty = false;
  const m = state.meta;
  if (!m) return;
  const p = m.ports, t = state.t;
  const fd = col(p.force_desired), fa = col(p.force_actual);
  const xd = col(p.position_desired).map((v) => v * 1e3), xa = col(p.position_actual).map((v) => v * 1e3);
  const ef = fa.map((v, i) => v - fd[i]), ex = xa.map((v, i) => v - xd[i]);
  const ov = state.overlay;
  const of = ov ? [interp(t, ov.t, ov.cols[p.force_actual] || [])] : [];
  const ox = ov ? [interp(t, ov.t, (ov.cols[p.position_actual] || []).map((v) => v * 1e3))] : [];
  plots.force.setData([t, fd, fa].concat(of));
  plots.position.setData([t, xd, xa].concat(ox));
  plots.errors.setData([t, ex, ef]);
  plots.extra.setData([t].concat(state.extra.length ? state.extra.map(col) : [t.map(() => null)]));
  drawMechanism();
  state.frames++;
}
// redraws coalesced to one per 40 ms (a timer, not requestAnimationFrame, which a hidden
// tab never runs: its plots are current when it is shown again)
function schedule() { if (!state.dirty) { state.dirty = true; setTimeout(redraw, 40); } }
$("addvar").addEventListener("change", () => {
  const v = $("addvar").value;
  if (v && !state.extra.includes(v)) { state.extra.push(v); resetPlots(); schedule(); }
  $("addvar").value = "";
});

// ------------------------------------------------------------------ mechanism
function last(name) { const c = state.cols[name]; return c && c.length ? c[c.length - 1] : undefined; }
function drawMechanism() {
  const cv = $("mechanism"), ctx = cv.getContext("2d"), g = state.meta && state.meta.geometry;
  ctx.clearRect(0, 0, cv.width, cv.height);
  if (!g || last("plant.theta1") === undefined) return;
  const th = [1, 2, 3, 4].map((i) => last(`plant.theta${i}`));
  const A = [0.5 * g.L0, 0], Ap = [-0.5 * g.L0, 0];
  const B = [A[0] + g.L1 * Math.cos(th[0]), A[1] + g.L1 * Math.sin(th[0])];
  const N = [B[0] + g.L4 * Math.cos(th[1]), B[1] + g.L4 * Math.sin(th[1])];
  const Bp = [Ap[0] + g.L1 * Math.cos(th[2]), Ap[1] + g.L1 * Math.sin(th[2])];
  const M = [Bp[0] + g.L4 * Math.cos(th[3]), Bp[1] + g.L4 * Math.sin(th[3])];
  const P = [(M[0] + N[0]) / 2, (M[1] + N[1]) / 2];
  const zeta = Math.atan2(N[1] - M[1], N[0] - M[0]) + g.psi;
  const tip = [last("plant.tip_x"), last("plant.tip_y")];
  // the view: the base and the work area, fixed for the run (computed once)
  if (!state.view) {
    const xs = [A[0], Ap[0], B[0], Bp[0], N[0], M[0], tip[0]], ys = [0, B[1], Bp[1], N[1], M[1], tip[1]];
    const x0 = Math.min(...xs) - 0.08, x1 = Math.max(...xs) + 0.16,  // room for the stroke
      y0 = Math.min(...ys) - 0.08, y1 = Math.max(...ys) + 0.08;
    const s = Math.min(cv.width / (x1 - x0), cv.height / (y1 - y0));
    state.view = { s, x0, y1 };
  }
  const v = state.view, X = (p) => (p[0] - v.x0) * v.s, Y = (p) => (v.y1 - p[1]) * v.s;
  const line = (pts, color, w) => { ctx.beginPath(); ctx.strokeStyle = color; ctx.lineWidth = w;
    pts.forEach((p, i) => (i ? ctx.lineTo(X(p), Y(p)) : ctx.moveTo(X(p), Y(p)))); ctx.stroke(); };
  // the surface (the environment's line) and, for a body cut by the blade, the cut so far
  if (g.surface) {
    const s = g.surface, d = [Math.cos(s.surface_angle), Math.sin(s.surface_angle)], o = [s.surface_x, s.surface_y];
    // a slab of the body around the work area (0.3 m long, 30 mm deep), on the side the
    // surface normal (towards the tool) points away from
    const a = [o[0] - 0.12 * d[0], o[1] - 0.12 * d[1]], b = [o[0] + 0.18 * d[0], o[1] + 0.18 * d[1]];
    const n0 = [last("environment.normal_x") ?? -d[1], last("environment.normal_y") ?? d[0]];
    const n = [0.03 * n0[0], 0.03 * n0[1]];
    ctx.fillStyle = /Deformable|Nonuniform/.test(g.environment || "") ? "#e9dcc4" : "#ccc";
    ctx.beginPath(); ctx.moveTo(X(a), Y(a)); ctx.lineTo(X(b), Y(b));
    ctx.lineTo(X([b[0] - n[0], b[1] - n[1]]), Y([b[0] - n[0], b[1] - n[1]]));
    ctx.lineTo(X([a[0] - n[0], a[1] - n[1]]), Y([a[0] - n[0], a[1] - n[1]])); ctx.fill();
    line([a, b], "#555", 2);
    if (state.trail.length > 1) line(state.trail, "#b22", 3);
  }
  ctx.fillStyle = "#333";
  for (const p of [A, Ap]) { ctx.fillRect(X(p) - 6, Y(p) - 2, 12, 8); }
  line([A, B, N], "#24435f", 5); line([Ap, Bp, M], "#24435f", 5); line([M, N], "#3a6", 6);
  // the beam: clamped at P along zeta, its tip where the plant says (a cubic through both)
  const L = g.L10, c1 = [P[0] + L / 3 * Math.cos(zeta), P[1] + L / 3 * Math.sin(zeta)];
  const dirTip = [tip[0] - P[0], tip[1] - P[1]];
  const c2 = [P[0] + (2 / 3) * dirTip[0] + (c1[0] - P[0]) * 0.5, P[1] + (2 / 3) * dirTip[1] + (c1[1] - P[1]) * 0.5];
  ctx.beginPath(); ctx.strokeStyle = "#d80"; ctx.lineWidth = 3;
  ctx.moveTo(X(P), Y(P)); ctx.bezierCurveTo(X(c1), Y(c1), X(c2), Y(c2), X(tip), Y(tip)); ctx.stroke();
  line([P, [P[0] + L * Math.cos(zeta), P[1] + L * Math.sin(zeta)]], "rgba(0,0,0,0.2)", 1);
  for (const p of [B, N, Bp, M, P]) { ctx.beginPath(); ctx.fillStyle = "#fff"; ctx.strokeStyle = "#222";
    ctx.lineWidth = 1.5; ctx.arc(X(p), Y(p), 4, 0, 7); ctx.fill(); ctx.stroke(); }
  // the contact force on the tip, as an arrow (0.1 m per N)
  let fx = last("plant.contact_force_x"), fy = last("plant.contact_force_y");
  if (fx === undefined) { const fn = last("environment.force_normal") || 0;
    fx = fn * (last("environment.normal_x") || 0); fy = fn * (last("environment.normal_y") || 1); }
  const f = Math.hypot(fx, fy);
  if (f > 1e-4) {
    const k = 0.1, e = [tip[0] + k * fx, tip[1] + k * fy];
    line([tip, e], "#c00", 3);
    const ang = Math.atan2(Y(e) - Y(tip), X(e) - X(tip));
    ctx.beginPath(); ctx.fillStyle = "#c00"; ctx.moveTo(X(e), Y(e));
    ctx.lineTo(X(e) - 10 * Math.cos(ang - 0.4), Y(e) - 10 * Math.sin(ang - 0.4));
    ctx.lineTo(X(e) - 10 * Math.cos(ang + 0.4), Y(e) - 10 * Math.sin(ang + 0.4)); ctx.fill();
    ctx.fillText(`${f.toFixed(3)} N`, X(e) + 6, Y(e));
  }
  ctx.fillStyle = "#222";
  ctx.fillText(`t = ${state.t.length ? state.t[state.t.length - 1].toFixed(2) : 0} s`, 8, 14);
}

// ------------------------------------------------------------------ run
function setStatus(s) {
  $("status").textContent = s; $("status").dataset.status = s;
  const live = s === "running" || s === "paused" || s === "queued";
  $("pause").disabled = s !== "running"; $("resume").disabled = s !== "paused";
  $("stopbtn").disabled = !live; $("setforce").disabled = !live || !(state.meta && state.meta.targets.includes("controller.force_ref"));
  $("settarget").disabled = !live || !$("target").options.length;
  $("run").disabled = live;
}
function form() {
  const p = {};
  for (const input of document.querySelectorAll("#params input")) if (input.value !== "") p[input.dataset.key] = input.value;
  return { scenario: $("scenario").value, environment: $("environment").value || null,
           controller: $("controller").value || null, stop: $("stop").value || null,
           real_time: $("realtime").checked ? $("factor").value : null,
           steer_force: $("steerforce").checked, on_close: $("onclose").value, parameters: p };
}
async function startRun(f) {
  message("");
  try {
    const r = await post("api/runs", f || form());
    openRun(r.id);
    if (r.queued) message(`${r.id} is queued: every core is running a run`, true);
  } catch (e) { message(e.message); setStatus("idle"); }
}
function openRun(id) {
  if (state.ws) state.ws.close();
  Object.assign(state, { run: id, names: [], meta: null, t: [], cols: {}, trail: [], view: null });
  $("overrides").innerHTML = "";
  setStatus("queued");
  const url = new URL(`api/runs/${id}/stream`, location.href);
  url.protocol = location.protocol === "https:" ? "wss:" : "ws:";
  const ws = state.ws = new WebSocket(url);
  ws.onmessage = (ev) => {
    const msg = JSON.parse(ev.data);
    if (msg.type === "status") setStatus(msg.status);
    else if (msg.type === "meta") {
      state.meta = msg.meta; state.names = msg.names;
      for (const n of msg.names) state.cols[n] = [];
      $("target").innerHTML = "";
      for (const n of msg.meta.targets.filter((x) => x !== "controller.force_ref")) $("target").add(new Option(n, n));
      $("addvar").innerHTML = "<option value=''>-</option>";
      for (const n of msg.names) $("addvar").add(new Option(n, n));
      resetPlots(); setStatus("running");
    } else if (msg.type === "data") {
      state.t.push(...msg.t);
      msg.v.forEach((row) => row.forEach((x, j) => state.cols[state.names[j]].push(x)));
      const pen = state.cols["environment.penetration"];
      for (let i = state.t.length - msg.t.length; i < state.t.length; i++)
        if (pen && pen[i] > 1e-6) state.trail.push([state.cols["plant.tip_x"][i], state.cols["plant.tip_y"][i]]);
      $("clock").textContent = `t = ${state.t[state.t.length - 1].toFixed(2)} s`;
      $("overrides").innerHTML = msg.overrides.map((o) => `<li>t = ${o.t.toFixed(3)} s: ${o.name} = ${o.value}</li>`).join("");
      setStatus(msg.status); schedule();
    } else if (msg.type === "done") {
      setStatus(msg.run.status);
      if (msg.run.error) message(msg.run.error); else message(msg.run.summary.headline || "done", true);
      listRuns();
    } else if (msg.type === "error") message(msg.error);
  };
  ws.onclose = (ev) => { if (ev.code >= 4400) message(`the server refused the stream (${ev.code})`); };
}
$("run").addEventListener("click", () => startRun());
for (const [id, action] of [["pause", "pause"], ["resume", "resume"], ["stopbtn", "stop"]])
  $(id).addEventListener("click", async () => {
    try { const r = await post(`api/runs/${state.run}/${action}`); setStatus(r.status); } catch (e) { message(e.message); }
  });
async function steer(name, value) {
  try { await post(`api/runs/${state.run}/override`, { name, value }); message(`${name} = ${value} from the next step`, true); }
  catch (e) { message(e.message); }
}
$("setforce").addEventListener("click", () => steer("controller.force_ref", $("force").value));
$("settarget").addEventListener("click", () => steer($("target").value, $("targetvalue").value));

// ------------------------------------------------------------------ keep
async function listRuns() {
  const runs = await api("api/runs");
  $("runs").innerHTML = runs.map((r) => `<li>${r.id}: ${r.status} ` +
    r.files.map((f) => `<a href="runs/${r.id}/${f}" download>${f.split(".").pop()}</a>`).join(" ") + "</li>").join("");
  const sel = $("overlay"), keep = sel.value;
  sel.innerHTML = "<option value=''>none</option>";
  for (const r of runs) if (r.files.some((f) => f.endsWith(".csv"))) sel.add(new Option(r.id, r.id));
  sel.value = keep;
}
$("overlay").addEventListener("change", async () => {
  const id = $("overlay").value;
  state.overlay = null;
  if (id) {
    try {
      const s = await api(`api/runs/${id}/series`);
      const cols = {};
      s.names.forEach((n, i) => (cols[n] = s.data[i]));
      state.overlay = { id, t: cols.time || s.data[0], cols };
    } catch (e) { message(e.message); }
  }
  resetPlots(); schedule();
});

// ------------------------------------------------------------------ start
(async () => {
  try { await loadOptions(); } catch (e) { message(e.message); return; }
  resetPlots(); listRuns();
  if (params.get("run")) {  // a link such as ?run=rigid-15s opens and starts that scenario
    const f = form();
    if (params.get("stop")) f.stop = params.get("stop");
    if (params.get("real_time")) f.real_time = params.get("real_time");
    if (params.get("environment")) f.environment = params.get("environment");
    startRun(f);
  }
})();
