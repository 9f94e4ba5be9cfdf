// auv-mpc replay: draws the data scripts/replay.py inlined in #replay-data. No library, no network.
"use strict";
(function () {
  const D = JSON.parse(document.getElementById("replay-data").textContent);
  const SVGNS = "http://www.w3.org/2000/svg";
  const PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf",
                   "#bcbd22", "#7f7f7f"];
  const VEHICLE_COLORS = ["#1f4fbf", "#c2185b", "#00897b", "#6a1b9a", "#ef6c00", "#37474f"];
  const CAUSE_COLORS = {
    initial: "#546e7a", hazard_departed: "#d62728", obstacle_set_changed: "#9467bd",
    kappa_switched_on: "#ff7f0e", sequence_exhausted: "#2ca02c", off_plan: "#8c564b",
    time_triggered: "#17becf", retry_after_failure: "#e377c2", "tracker fallback": "#000000",
    collision: "#b00020", no_feasible_plan: "#b00020",
  };
  const causeColor = (c) => {
    if (!(c in CAUSE_COLORS)) CAUSE_COLORS[c] = PALETTE[Object.keys(CAUSE_COLORS).length % PALETTE.length];
    return CAUSE_COLORS[c];
  };
  const $ = (id) => document.getElementById(id);

  function el(tag, attrs, parent) {
    const e = document.createElementNS(SVGNS, tag);
    for (const k in attrs || {}) e.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(e);
    return e;
  }
  function html(tag, attrs, parent, text) {
    const e = document.createElement(tag);
    for (const k in attrs || {}) e.setAttribute(k, attrs[k]);
    if (text !== undefined) e.textContent = text;
    if (parent) parent.appendChild(e);
    return e;
  }
  // Last index i with arr[i] <= t (-1 if none); arr sorted, nulls treated as -infinity.
  function bisect(arr, t) {
    let lo = 0, hi = arr.length - 1, ans = -1;
    while (lo <= hi) {
      const mid = (lo + hi) >> 1;
      if (arr[mid] === null || arr[mid] <= t) { ans = mid; lo = mid + 1; } else hi = mid - 1;
    }
    return ans;
  }
  function niceStep(span, n) {
    const raw = span / Math.max(1, n), p = Math.pow(10, Math.floor(Math.log10(raw)));
    for (const m of [1, 2, 2.5, 5, 10]) if (raw <= m * p) return m * p;
    return 10 * p;
  }
  const fmt = (v, d) => (v === null || v === undefined || !isFinite(v)) ? "–" : Number(v).toFixed(d);
  const fmtG = (v) => {
    if (v === null || v === undefined || !isFinite(v)) return "–";
    const a = Math.abs(v);
    return a !== 0 && (a < 0.01 || a >= 1e4) ? v.toExponential(2) : v.toFixed(a < 1 ? 3 : a < 100 ? 2 : 1);
  };

  // A tick label with as many decimals as the tick spacing needs (1e4 and beyond: exponent).
  const tickText = (v, spacing) => Math.abs(v) >= 1e4 ? v.toExponential(1)
    : v.toFixed(Math.max(0, Math.min(6, -Math.floor(Math.log10(spacing) + 1e-9))));
  const T_END = Math.max(D.t_end || 0, 1e-3);
  const DT = D.dt > 0 ? D.dt : T_END / 200;

  // ---------------------------------------------------------------- header, notes, topics
  const run = D.run || {};
  const runText = Object.keys(run).length
    ? `${run.scene || ""} ${run.mode || ""}: ${run.reason || ""}` +
      (run.min_clearance_m !== undefined ? `, min clearance ${fmt(run.min_clearance_m, 3)} m` : "") +
      (run.planner_solves !== undefined ? `, ${run.planner_solves} solves / ${run.steps} steps` : "") + " · "
    : "";
  $("meta").textContent = `${runText}${D.bag} · ${D.storage}, ${D.files} file(s), ${D.messages} messages · ` +
    `${D.vehicles.length} vehicle(s) · ${fmt(T_END, 1)} s on ${D.time_base}`;
  for (const n of D.notes || []) html("div", {}, $("notes"), n);
  for (const [topic, info] of Object.entries(D.topics || {})) {
    const tr = html("tr", {}, $("topic-table"));
    html("td", {}, tr, topic); html("td", {}, tr, info.type); html("td", {}, tr, String(info.count));
  }

  // ---------------------------------------------------------------- map geometry
  let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
  const grow = (x, y, r) => {
    if (x === null || y === null) return;
    r = r || 0;
    if (x - r < x0) x0 = x - r; if (x + r > x1) x1 = x + r;
    if (y - r < y0) y0 = y - r; if (y + r > y1) y1 = y + r;
  };
  for (const v of D.vehicles) {
    for (let i = 0; i < v.x.length; i++) grow(v.x[i], v.y[i], v.radius || 0);
    for (const p of v.plans) for (let i = 0; i < p.xy.length; i += 2) grow(p.xy[i], p.xy[i + 1]);
  }
  for (const layer of D.obstacles) for (const s of layer.snaps) for (const o of s) grow(o[1], o[2], o[3]);
  for (const g of D.goals) grow(g.x, g.y, g.tolerance || 0);
  if (!isFinite(x0)) { x0 = -1; x1 = 1; y0 = -1; y1 = 1; }
  const pad = 0.06 * Math.max(x1 - x0, y1 - y0, 1);
  x0 -= pad; x1 += pad; y0 -= pad; y1 += pad;
  const MAP_W = 600;
  const MAP_H = Math.round(Math.min(640, Math.max(360, MAP_W * (y1 - y0) / (x1 - x0))));
  const S = Math.min(MAP_W / (x1 - x0), MAP_H / (y1 - y0));
  const cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
  const X = (x) => MAP_W / 2 + (x - cx) * S;
  const Y = (y) => MAP_H / 2 - (y - cy) * S;
  const map = $("map");
  map.setAttribute("width", MAP_W); map.setAttribute("height", MAP_H);
  map.setAttribute("viewBox", `0 0 ${MAP_W} ${MAP_H}`);
  const defs = el("defs", {}, map);
  const mk = el("marker", { id: "arrowhead", viewBox: "0 0 10 10", refX: "9", refY: "5", markerWidth: "5",
                            markerHeight: "5", orient: "auto-start-reverse" }, defs);
  el("path", { d: "M0,0 L10,5 L0,10 z", fill: "#c62828" }, mk);
  const mkc = el("marker", { id: "arrowhead-current", viewBox: "0 0 10 10", refX: "9", refY: "5",
                             markerWidth: "6", markerHeight: "6", orient: "auto-start-reverse" }, defs);
  el("path", { d: "M0,0 L10,5 L0,10 z", fill: "#0277bd" }, mkc);

  const layer = (id) => el("g", { id: "layer-" + id }, map);
  const gGrid = layer("grid"), gTracks = layer("obstacle-tracks"), gFull = layer("trail-full");
  const gPlans = layer("plans"), gObst = layer("obstacles"), gVel = layer("velocities");
  const gSonar = layer("sonar"), gEvents = layer("resolves"), gTrail = layer("trail");
  const gGoals = layer("goals"), gVeh = layer("vehicles"), gCurrent = layer("current");

  // Grid, 1-2-5 spacing, labelled in metres.
  const step = niceStep(Math.max(x1 - x0, y1 - y0), 8);
  for (let gx = Math.ceil((cx - MAP_W / 2 / S) / step) * step; X(gx) <= MAP_W; gx += step) {
    el("line", { x1: X(gx), x2: X(gx), y1: 0, y2: MAP_H, class: "gridline" }, gGrid);
    el("text", { x: X(gx) + 2, y: MAP_H - 3, class: "gridlabel" }, gGrid).textContent = +gx.toFixed(6) + "";
  }
  for (let gy = Math.ceil((cy - MAP_H / 2 / S) / step) * step; Y(gy) >= 0; gy += step) {
    el("line", { x1: 0, x2: MAP_W, y1: Y(gy), y2: Y(gy), class: "gridline" }, gGrid);
    el("text", { x: 2, y: Y(gy) - 2, class: "gridlabel" }, gGrid).textContent = +gy.toFixed(6) + "";
  }
  el("text", { x: MAP_W - 4, y: 12, class: "gridlabel", "text-anchor": "end" }, gGrid).textContent =
    `x east, y north [m] (grid ${step} m)`;

  // Obstacle tracks over the whole run (faint), per true-obstacle layer.
  for (const L of D.obstacles) {
    if (L.kind !== "true") continue;
    const tracks = {};
    for (const s of L.snaps) for (const o of s) (tracks[o[0]] = tracks[o[0]] || []).push(`${X(o[1])},${Y(o[2])}`);
    for (const id in tracks) if (tracks[id].length > 1) {
      el("polyline", { points: tracks[id].join(" "), class: "obs-track" }, gTracks);
    }
  }

  // Goals.
  const goalEls = D.goals.map((g) => {
    const e = el("g", { class: "goal" }, gGoals);
    if (g.tolerance) el("circle", { cx: X(g.x), cy: Y(g.y), r: g.tolerance * S, fill: "none", stroke: "#2e7d32",
                                    "stroke-dasharray": "2 2" }, e);
    el("path", { d: star(X(g.x), Y(g.y), 9, 4), fill: "#ffd54f", stroke: "#8d6e00" }, e);
    el("title", {}, e).textContent = `goal (${g.x}, ${g.y})` + (g.vehicle ? ` of ${g.vehicle}` : "");
    return e;
  });
  function star(px, py, R, r) {
    let d = "";
    for (let i = 0; i < 10; i++) {
      const a = -Math.PI / 2 + i * Math.PI / 5, rr = i % 2 ? r : R;
      d += (i ? "L" : "M") + (px + rr * Math.cos(a)).toFixed(1) + "," + (py + rr * Math.sin(a)).toFixed(1);
    }
    return d + "Z";
  }

  // Vehicles: full trail (faint), past trail, plan in force, re-solve markers, marker.
  const V = D.vehicles.map((v, k) => {
    const color = VEHICLE_COLORS[k % VEHICLE_COLORS.length];
    const pts = v.x.map((x, i) => `${X(x).toFixed(1)},${Y(v.y[i]).toFixed(1)}`);
    el("polyline", { points: pts.join(" "), class: "trail-full", stroke: color }, gFull);
    el("path", { d: `M${X(v.x[0]) - 6},${Y(v.y[0]) + 5}l6,-10l6,10z`, fill: "none", stroke: color,
                 "stroke-width": 1.5 }, gTrail);
    const trail = el("polyline", { class: "trail", stroke: color, id: `trail-${k}` }, gTrail);
    const plan = el("polyline", { class: "plan", stroke: color, id: `plan-${k}` }, gPlans);
    const ref = el("circle", { r: 3.5, fill: "#fff", stroke: color, "stroke-width": 1.5, id: `ref-${k}` }, gPlans);
    const evEls = v.events.map((e) => {
      if (e.x === null) return null;
      const c = causeColor(e.cause);
      const g = el("rect", { x: X(e.x) - 4, y: Y(e.y) - 4, width: 8, height: 8, fill: c, stroke: "#fff",
                             "stroke-width": 0.8, transform: `rotate(45 ${X(e.x)} ${Y(e.y)})`,
                             class: "event future" }, gEvents);
      el("title", {}, g).textContent = `t = ${fmt(e.t, 2)} s: ${e.kind === "solve" ? "re-solve, " : ""}${e.cause}` +
        (e.ms !== undefined && e.ms !== null ? ` (${e.ms} ms)` : "") + (e.status ? ` → ${e.status}` : "");
      return g;
    });
    const evLabel = el("text", { class: "gridlabel", "font-size": 11, fill: "#333", id: `resolve-label-${k}` },
                       gEvents);
    const marker = el("g", { class: "vehicle", id: `vehicle-${k}`, "data-label": v.label }, gVeh);
    const rpx = (v.radius || 0) * S;
    if (v.planning_radius) {
      el("circle", { r: v.planning_radius * S, fill: "none", stroke: color, "stroke-dasharray": "2 2",
                     opacity: 0.6 }, marker);
    }
    if (rpx > 0) el("circle", { r: rpx, fill: color, "fill-opacity": 0.25, stroke: color }, marker);
    const h = Math.max(9, rpx * 1.4);
    el("path", { d: `M${h},0 L${-0.7 * h},${0.6 * h} L${-0.4 * h},0 L${-0.7 * h},${-0.6 * h} Z`, fill: color,
                 stroke: "#fff", "stroke-width": 1 }, marker);
    el("title", {}, marker).textContent = v.label;
    const tag = D.vehicles.length > 1 ? el("text", { class: "gridlabel", fill: color, "font-size": 11 }, gVeh) : null;
    if (tag) tag.textContent = v.label;
    const sonar = el("path", { class: "sonar", id: `sonar-${k}` }, gSonar);
    return { v, k, color, pts, trail, plan, ref, evEls, evLabel, marker, tag, sonar, planT: v.plans.map((p) => p.t),
             evT: v.events.map((e) => e.t), scanT: v.scans.map((s) => s.t), lastEv: -1 };
  });

  // Velocity arrows: w × ARROW_S, ARROW_S the smallest of 1, 2, 5, 10 ... s that makes the fastest
  // obstacle's arrow at least ~40 px long (the legend says which).
  let vmax = 0;
  for (const L of D.obstacles) for (const s of L.snaps) for (const o of s) vmax = Math.max(vmax, Math.hypot(o[4], o[5]));
  let ARROW_S = 1;
  for (const c of [1, 2, 5, 10, 20, 50, 100]) { ARROW_S = c; if (vmax * c * S >= 40) break; }

  // Obstacle layers: pools of circles, labels and velocity arrows, reused every frame.
  const O = D.obstacles.map((L) => ({ L, pool: [] }));
  function obstacleEls(entry, i) {
    while (entry.pool.length <= i) {
      const est = entry.L.kind !== "true";
      const c = el("circle", { class: "obstacle" + (est ? " estimated" : "") }, gObst);
      const label = est ? null : el("text", { class: "obs-label" }, gObst);
      const vel = el("line", { class: "velocity", "marker-end": "url(#arrowhead)" }, gVel);
      if (est) vel.setAttribute("stroke-dasharray", "3 2");
      entry.pool.push({ c, label, vel });
    }
    return entry.pool[i];
  }

  // Current (water) arrow, top-left corner.
  const currentG = el("g", { transform: "translate(34, 34)" }, gCurrent);
  const currentLine = el("line", { x1: 0, y1: 0, x2: 0, y2: 0, stroke: "#0277bd", "stroke-width": 2,
                                   "marker-end": "url(#arrowhead-current)" }, currentG);
  const currentText = el("text", { x: 0, y: -8, class: "gridlabel", fill: "#0277bd" }, currentG);
  if (!D.currents.length) gCurrent.style.display = "none";

  // ---------------------------------------------------------------- legend and layer switches
  const legend = $("legend");
  const swatch = (color, text, dashed) => {
    const s = html("span", {}, legend);
    html("span", { class: "sw", style: `background:${dashed ? "none" : color};` +
                   (dashed ? `border-top:2px dashed ${color};height:0` : "") }, s);
    s.appendChild(document.createTextNode(text));
  };
  V.forEach((e) => swatch(e.color, D.vehicles.length > 1 ? e.v.label : "vehicle (trail so far)"));
  if (V.some((e) => e.v.plans.length)) swatch("#555", "plan in force (○ = planned position now)", true);
  if (D.obstacles.some((L) => L.kind === "true")) swatch("#2ea043", `obstacles, → velocity × ${ARROW_S} s`);
  if (D.obstacles.some((L) => L.kind !== "true")) swatch("#e68a00", "estimated obstacles", true);
  if (V.some((e) => e.v.scans.length)) swatch("#00838f", "sonar returns");
  if (D.goals.length) swatch("#ffd54f", "goal ★");
  const counts = {};
  for (const v of D.vehicles) for (const e of v.events) counts[e.cause] = (counts[e.cause] || 0) + 1;
  for (const [c, n] of Object.entries(counts)) {
    const s = html("span", {}, legend);
    html("span", { class: "dia", style: `background:${causeColor(c)}` }, s);
    s.appendChild(document.createTextNode(`${c} ×${n}`));
  }
  const layers = $("layers");
  const toggle = (name, g, on) => {
    const l = html("label", {}, layers);
    const cb = html("input", { type: "checkbox" }, l);
    cb.checked = on !== false;
    g.style.display = cb.checked ? "" : "none";
    cb.addEventListener("change", () => { g.style.display = cb.checked ? "" : "none"; });
    l.appendChild(document.createTextNode(" " + name));
  };
  toggle("plans", gPlans); toggle("re-solves", gEvents); toggle("full path", gFull);
  toggle("obstacle tracks", gTracks); toggle("velocities", gVel);
  if (V.some((e) => e.v.scans.length)) toggle("sonar", gSonar);
  toggle("grid", gGrid);

  // ---------------------------------------------------------------- time plots
  const PW = 600, PH = 112, ML = 56, MR = 10, MT = 6, MB = 18;
  const PX = (t) => ML + (t / T_END) * (PW - ML - MR);
  const allEvents = [];
  for (const v of D.vehicles) for (const e of v.events) allEvents.push(e);
  const P = D.panels.map((panel) => {
    const box = html("div", { class: "panel", id: `panel-${panel.id}` }, $("plots"));
    const head = html("div", { class: "panel-head" }, box);
    html("b", {}, head, panel.title);
    const svg = el("svg", { width: PW, height: PH, viewBox: `0 0 ${PW} ${PH}` }, box);
    let lo = Infinity, hi = -Infinity;
    for (const s of panel.series) for (const y of s.y) if (y !== null) { if (y < lo) lo = y; if (y > hi) hi = y; }
    if (panel.id === "clearance" || panel.id === "solve") lo = Math.min(lo, 0);
    if (!isFinite(lo)) { lo = 0; hi = 1; }
    if (hi - lo < 1e-9) { lo -= 1; hi += 1; }
    const m = 0.06 * (hi - lo); lo -= m; hi += m;
    const PY = (y) => MT + (1 - (y - lo) / (hi - lo)) * (PH - MT - MB);
    const ys = niceStep(hi - lo, 4);
    for (let y = Math.ceil(lo / ys) * ys; y <= hi; y += ys) {
      el("line", { x1: ML, x2: PW - MR, y1: PY(y), y2: PY(y), class: "gridline" }, svg);
      el("text", { x: ML - 4, y: PY(y) + 3, class: "tick", "text-anchor": "end" }, svg).textContent =
        tickText(Math.abs(y) < ys * 1e-6 ? 0 : y, ys);
    }
    const ts = niceStep(T_END, 8);
    for (let t = 0; t <= T_END + 1e-9; t += ts) {
      el("line", { x1: PX(t), x2: PX(t), y1: PH - MB, y2: PH - MB + 3, class: "axis" }, svg);
      el("text", { x: PX(t), y: PH - 4, class: "tick", "text-anchor": "middle" }, svg).textContent =
        +t.toFixed(6) + (t === 0 ? " s" : "");
    }
    el("line", { x1: ML, x2: PW - MR, y1: PH - MB, y2: PH - MB, class: "axis" }, svg);
    el("line", { x1: ML, x2: ML, y1: MT, y2: PH - MB, class: "axis" }, svg);
    if (panel.id === "clearance" && lo < 0 && hi > 0) {
      el("line", { x1: ML, x2: PW - MR, y1: PY(0), y2: PY(0), stroke: "#b00020", "stroke-dasharray": "4 3" }, svg);
    }
    // Re-solves and other events: full-height lines when few, else short ticks along the top edge.
    const tickY2 = allEvents.length <= 80 ? PH - MB : MT + 5;
    for (const e of allEvents) {
      if (e.t === null) continue;
      el("line", { x1: PX(e.t), x2: PX(e.t), y1: MT, y2: tickY2, stroke: causeColor(e.cause), class: "evtick" },
         svg);
    }
    const vals = [];
    panel.series.forEach((s, i) => {
      const color = PALETTE[i % PALETTE.length];
      let d = "", pen = false, prevY = null;
      for (let j = 0; j < s.t.length; j++) {
        const t = s.t[j], y = s.y[j];
        if (t === null || y === null) { pen = false; continue; }
        const px = PX(t).toFixed(1), py = PY(y).toFixed(1);
        if (s.mode === "points") d += `M${px},${py}h0.01`;
        else if (!pen) d += `M${px},${py}`;
        else if (s.mode === "step") d += `H${px}V${py}`;
        else d += `L${px},${py}`;
        pen = true; prevY = py;
      }
      if (s.mode === "step" && pen && prevY !== null) d += `H${PX(T_END).toFixed(1)}`;
      el("path", { d, fill: "none", stroke: color, "stroke-width": s.mode === "points" ? 5 : 1.3,
                   "stroke-linecap": "round", "stroke-dasharray": /min so far/.test(s.name) ? "4 3" : "none" },
         svg);
      const item = html("span", {}, head);
      html("span", { class: "sw", style: `background:${color}` }, item);
      item.appendChild(document.createTextNode(s.name + " "));
      vals.push({ s, span: html("span", { class: "val" }, item, "–") });
    });
    const cursor = el("line", { x1: ML, x2: ML, y1: MT, y2: PH - MB, class: "cursor", id: `cursor-${panel.id}` }, svg);
    const seekAt = (ev) => {
      const r = svg.getBoundingClientRect();
      seek(((ev.clientX - r.left) * (PW / r.width) - ML) / (PW - ML - MR) * T_END);
    };
    svg.addEventListener("mousedown", (ev) => { pause(); seekAt(ev); });
    svg.addEventListener("mousemove", (ev) => { if (ev.buttons & 1) seekAt(ev); });
    return { cursor, vals };
  });

  // ---------------------------------------------------------------- info table
  const info = $("info");
  const infoRows = V.map((e) => {
    const tr = html("tr", {}, info);
    html("th", {}, tr, e.v.label);
    return html("td", {}, tr);
  });

  // ---------------------------------------------------------------- one frame
  const state = { t: 0, playing: false, speed: 1, last: null };
  function poseAt(v, t) {
    const n = v.t.length;
    let i = bisect(v.t, t);
    if (i < 0) i = 0;
    if (i >= n - 1) return { i: n - 1, x: v.x[n - 1], y: v.y[n - 1], psi: v.psi[n - 1], speed: v.speed[n - 1] };
    const ta = v.t[i], tb = v.t[i + 1], w = tb > ta ? Math.min(1, Math.max(0, (t - ta) / (tb - ta))) : 0;
    return { i, x: v.x[i] + w * (v.x[i + 1] - v.x[i]), y: v.y[i] + w * (v.y[i + 1] - v.y[i]),
             psi: w < 0.5 ? v.psi[i] : v.psi[i + 1], speed: w < 0.5 ? v.speed[i] : v.speed[i + 1] };
  }
  function seriesAt(s, t) {
    const j = bisect(s.t, t);
    return j < 0 ? null : s.y[j];
  }

  function render() {
    const t = state.t;
    for (const e of V) {
      const v = e.v, p = poseAt(v, t);
      const px = X(p.x), py = Y(p.y);
      e.marker.setAttribute("transform",
        `translate(${px.toFixed(2)},${py.toFixed(2)}) rotate(${(-(p.psi || 0) * 180 / Math.PI).toFixed(2)})`);
      if (e.tag) { e.tag.setAttribute("x", px + 10); e.tag.setAttribute("y", py - 10); }
      e.trail.setAttribute("points",
        e.pts.slice(0, p.i + 1).join(" ") + ` ${px.toFixed(1)},${py.toFixed(1)}`);
      // Plan in force: the latest plan published at or before t.
      const pi = bisect(e.planT, t);
      let planText = "none yet";
      if (pi >= 0) {
        const plan = v.plans[pi], xy = plan.xy;
        let pts = "";
        for (let j = 0; j < xy.length; j += 2) pts += `${X(xy[j]).toFixed(1)},${Y(xy[j + 1]).toFixed(1)} `;
        e.plan.setAttribute("points", pts);
        const ts = plan.ts, j = bisect(ts, t);
        if (j >= 0 && ts[j] !== null) {
          const k = Math.min(j, xy.length / 2 - 1), k2 = Math.min(k + 1, xy.length / 2 - 1);
          const w = k2 > k && ts[k2] > ts[k] ? Math.min(1, Math.max(0, (t - ts[k]) / (ts[k2] - ts[k]))) : 0;
          e.ref.setAttribute("cx", X(xy[2 * k] + w * (xy[2 * k2] - xy[2 * k])));
          e.ref.setAttribute("cy", Y(xy[2 * k + 1] + w * (xy[2 * k2 + 1] - xy[2 * k + 1])));
          e.ref.style.display = "";
        } else e.ref.style.display = "none";
        planText = `from t = ${fmt(plan.t, 2)} s (${xy.length / 2} poses)`;
      } else {
        e.plan.setAttribute("points", "");
        e.ref.style.display = "none";
      }
      // Re-solve markers: past ones opaque; the latest labelled with its cause.
      const ei = bisect(e.evT, t);
      if (ei !== e.lastEv) {
        const a = Math.min(ei, e.lastEv), b = Math.max(ei, e.lastEv);
        for (let j = Math.max(0, a + 1); j <= b; j++) {
          if (e.evEls[j]) e.evEls[j].setAttribute("class", "event" + (j <= ei ? "" : " future"));
        }
        e.lastEv = ei;
      }
      let evText = "none yet";
      const lastSolve = (() => { for (let j = ei; j >= 0; j--) if (v.events[j].kind === "solve") return j; return -1; })();
      if (lastSolve >= 0) {
        const ev = v.events[lastSolve];
        evText = `t = ${fmt(ev.t, 2)} s, ${ev.cause}` + (ev.status && ev.status !== "solved" ? ` → ${ev.status}` : "");
        if (ev.x !== null) {
          e.evLabel.setAttribute("x", X(ev.x) + 7); e.evLabel.setAttribute("y", Y(ev.y) + 14);
          e.evLabel.textContent = ev.cause;
        }
      } else e.evLabel.textContent = "";
      // Sonar: the latest scan not older than a few steps.
      const si = bisect(e.scanT, t);
      if (si >= 0 && t - e.scanT[si] <= Math.max(1.0, 3 * DT)) {
        const xy = v.scans[si].xy;
        let d = "";
        for (let j = 0; j < xy.length; j += 2) d += `M${X(xy[j]).toFixed(1)},${Y(xy[j + 1]).toFixed(1)}h0.01`;
        e.sonar.setAttribute("d", d);
      } else e.sonar.setAttribute("d", "");
      infoRows[e.k].textContent = `x ${fmt(p.x, 2)} m, y ${fmt(p.y, 2)} m, ψ ${fmt((p.psi || 0) * 180 / Math.PI, 0)}°, ` +
        `speed ${fmt(p.speed, 2)} m/s · plan ${planText} · last re-solve: ${evText}`;
    }
    for (const entry of O) {
      const j = bisect(entry.L.t, t), snap = j >= 0 ? entry.L.snaps[j] : [];
      for (let i = 0; i < Math.max(snap.length, entry.pool.length); i++) {
        const els = obstacleEls(entry, i);
        const o = snap[i];
        const show = o !== undefined;
        els.c.style.display = show ? "" : "none";
        els.vel.style.display = "none";
        if (els.label) els.label.style.display = show ? "" : "none";
        if (!show) continue;
        const ox = X(o[1]), oy = Y(o[2]);
        els.c.setAttribute("cx", ox); els.c.setAttribute("cy", oy); els.c.setAttribute("r", o[3] * S);
        els.c.setAttribute("data-id", o[0]);
        if (els.label) {  // the id, inside the circle near its top (the centre is the arrow's)
          els.label.setAttribute("x", ox);
          els.label.setAttribute("y", oy - Math.max(0, o[3] * S - 8));
          els.label.textContent = o[0];
        }
        if (Math.hypot(o[4], o[5]) > 1e-6) {
          els.vel.setAttribute("x1", ox); els.vel.setAttribute("y1", oy);
          els.vel.setAttribute("x2", X(o[1] + ARROW_S * o[4])); els.vel.setAttribute("y2", Y(o[2] + ARROW_S * o[5]));
          els.vel.style.display = "";
        }
      }
    }
    D.goals.forEach((g, i) => {
      // A goal topic: the latest goal at or before t is shown; a fixed goal (t = null) always.
      let show = g.t === null || g.t <= t;
      if (show && g.t !== null) {
        for (const h of D.goals) if (h !== g && h.vehicle === g.vehicle && h.t !== null && h.t > g.t && h.t <= t) show = false;
      }
      goalEls[i].style.display = show ? "" : "none";
    });
    let cur = null;
    for (const c of D.currents) { const j = bisect(c.t, t); if (j >= 0) cur = c.v[j]; }
    if (cur && cur[0] !== null) {
      // Direction at a fixed 24 px length; the speed is written beside it.
      const len = Math.hypot(cur[0], cur[1]), L = len > 1e-9 ? 24 / len : 0;
      currentLine.setAttribute("x2", (L * cur[0]).toFixed(1));
      currentLine.setAttribute("y2", (-L * cur[1]).toFixed(1));
      currentText.textContent = `current ${fmt(len, 2)} m/s`;
    }
    for (const p of P) {
      const x = PX(Math.min(Math.max(t, 0), T_END)).toFixed(2);
      p.cursor.setAttribute("x1", x); p.cursor.setAttribute("x2", x);
      for (const v of p.vals) v.span.textContent = fmtG(seriesAt(v.s, t));
    }
    $("time").textContent = `t = ${fmt(t, 2)} s`;
    const slider = $("slider");
    if (Math.abs(+slider.value - t) > 1e-9 && document.activeElement !== slider) slider.value = t;
  }

  // ---------------------------------------------------------------- controls
  function seek(t) {
    state.t = Math.min(Math.max(+t || 0, 0), T_END);
    render();
  }
  function frame(now) {
    if (!state.playing) return;
    if (state.last !== null) state.t += (now - state.last) / 1000 * state.speed;
    state.last = now;
    if (state.t >= T_END) { state.t = T_END; render(); pause(); return; }
    render();
    requestAnimationFrame(frame);
  }
  function play() {
    if (state.t >= T_END - 1e-9) state.t = 0;
    state.playing = true; state.last = null;
    $("play").innerHTML = "&#10074;&#10074; pause";
    requestAnimationFrame(frame);
  }
  function pause() {
    state.playing = false;
    $("play").innerHTML = "&#9654; play";
  }
  const slider = $("slider");
  slider.max = T_END;
  slider.step = Math.max(DT / 4, T_END / 5000).toPrecision(3);
  slider.addEventListener("input", () => { pause(); seek(+slider.value); });
  $("play").addEventListener("click", () => (state.playing ? pause() : play()));
  $("step-back").addEventListener("click", () => { pause(); seek(Math.round(state.t / DT - 1e-6) * DT - DT); });
  $("step-fwd").addEventListener("click", () => { pause(); seek(Math.round(state.t / DT + 1e-6) * DT + DT); });
  const speed = $("speed");
  for (const s of [0.25, 0.5, 1, 2, 5, 10, 20, 50]) {
    const o = html("option", { value: s }, speed, s + "×");
    if (s === 1) o.selected = true;
  }
  speed.addEventListener("change", () => { state.speed = +speed.value; });
  document.addEventListener("keydown", (ev) => {
    if (ev.target && (ev.target.tagName === "INPUT" || ev.target.tagName === "SELECT")) return;
    if (ev.key === " ") { ev.preventDefault(); state.playing ? pause() : play(); }
    else if (ev.key === "ArrowRight") { pause(); seek(state.t + DT); }
    else if (ev.key === "ArrowLeft") { pause(); seek(state.t - DT); }
  });

  const m = /(?:^|[#&])t=([0-9.eE+-]+)/.exec(location.hash);
  seek(m ? +m[1] : 0);
  if (m) slider.value = state.t;
  // For scripted use (tests, a console): the current time and a seek function.
  window.replay = { seek, play, pause, get t() { return state.t; }, data: D };
  document.body.setAttribute("data-ready", "1");
})();
