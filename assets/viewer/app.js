// The gaitd viewer: a model's atlas as a bifurcation diagram, the selected
// orbit animated in the sagittal plane, its footfalls and ground forces,
// and links to take its trajectory away. Everything comes from the JSON
// API of the server that serves this page; nothing is fetched elsewhere.
// Plain ES module, hand-drawn SVG and canvas: no library.

const GAITS = ["PF", "BG", "BE", "HG", "HE", "FG", "FE", "GG", "GE"];
const GAIT_NAMES = {
  PF: "pronking", BG: "bounding, gathered", BE: "bounding, extended",
  HG: "half-bound (hind sync), gathered", HE: "half-bound (hind sync), extended",
  FG: "half-bound (front sync), gathered", FE: "half-bound (front sync), extended",
  GG: "galloping, gathered", GE: "galloping, extended",
};
// Okabe-Ito colours and two more, told apart with the usual colour blindness.
const COLOURS = {
  PF: "#000000", BG: "#E69F00", BE: "#56B4E9", HG: "#009E73", HE: "#A08C00",
  FG: "#0072B2", FE: "#D55E00", GG: "#CC79A7", GE: "#6A3D9A",
};
const LEGS = ["BL", "FL", "BR", "FR"];
const MODEL_FIELDS = ["leg_stiffness", "swing_stiffness", "pitch_inertia", "leg_length", "com_from_hind_hip", "stiffness_ratio"];
const ROBOT_FIELDS = ["mass_kg", "leg_length_m", "torso_length_m", "gravity", "leg_stiffness_n_per_m",
  "pitch_inertia_kg_m2", "com_from_hind_hip_m", "swing_frequency_hz", "robot_stiffness_ratio"];
const QUANTITIES = {
  dphi: { label: "dφ at apex [rad/√(l₀/g)]", si: "dφ at apex [rad/s]", of: (o) => o.dphi, point: (v) => v[4], rate: true },
  apex_height: { label: "apex height [l₀]", si: "apex height [m]", of: (o) => o.apex_height, point: (v) => v[1], length: true },
  period: { label: "period [√(l₀/g)]", si: "period [s]", of: (o) => o.period, point: (v) => v[21], time: true },
  mean_speed: { label: "mean speed [√(g l₀)]", si: "mean speed [m/s]", of: (o) => o.mean_speed, speed: true },
  spectral_radius: { label: "spectral radius (log₁₀)", si: "spectral radius (log₁₀)", of: (o) => o.spectral_radius, log: true },
};
const SVG_NS = "http://www.w3.org/2000/svg";
const POLL_MS = 300;
const ANIMATION_RATE = 120; // samples per model time unit for the animation
const ANIMATION_STRIDES = 3;

const $ = (sel) => document.querySelector(sel);

const state = {
  mode: "model",
  modelId: null,
  params: null,
  robot: null,
  scaling: null, // {mass_kg, leg_length_m, gravity} when a robot is given
  units: null, // SI units of the model when a robot is given
  branches: [],
  bifurcations: [],
  selected: null, // {branch, index}
  quantity: "dphi",
  trajectory: null,
  orbit: null,
  playing: false,
  time: 0,
  lastFrame: null,
  request: 0, // generation of the current atlas request
};

// ---------------------------------------------------------------- API

class Problem extends Error {
  constructor(status, problem) {
    super(problem.detail || problem.title || `HTTP ${status}`);
    this.status = status;
    this.problem = problem;
  }
}

async function api(path, options = {}) {
  const response = await fetch(path, {
    ...options,
    headers: { accept: "application/json", ...(options.body ? { "content-type": "application/json" } : {}), ...options.headers },
  });
  const type = response.headers.get("content-type") || "";
  const body = type.includes("json") ? await response.json() : await response.text();
  if (!response.ok) {
    throw new Problem(response.status, typeof body === "object" ? body : { detail: String(body) });
  }
  return { status: response.status, body, headers: response.headers };
}

/** Runs `tasks` (functions returning promises) at most `limit` at a time. */
async function pooled(tasks, limit) {
  const results = new Array(tasks.length);
  let next = 0;
  async function worker() {
    while (next < tasks.length) {
      const i = next++;
      results[i] = await tasks[i]();
    }
  }
  await Promise.all(Array.from({ length: Math.min(limit, tasks.length) }, worker));
  return results;
}

function scalingQuery(scaling) {
  if (!scaling) return "";
  return `mass_kg=${scaling.mass_kg}&leg_length_m=${scaling.leg_length_m}&gravity=${scaling.gravity}`;
}

// ---------------------------------------------------------------- status

function setState(name, message, fraction) {
  document.body.dataset.state = name;
  if (message !== undefined) $("#status").textContent = message;
  const bar = $("#progress");
  if (fraction === undefined || fraction === null) bar.removeAttribute("value");
  else bar.value = fraction;
}

function showProblem(error) {
  const p = $("#problem");
  if (!error) { p.hidden = true; p.textContent = ""; return; }
  const problem = error.problem || {};
  let text = error.message;
  if (problem.intervals) text += ` (exists at speeds ${problem.intervals.map(([a, b]) => `${a.toFixed(3)}–${b.toFixed(3)}`).join(", ")})`;
  if (Array.isArray(problem.problems) && problem.problems.length > 1) text += " " + problem.problems.map((q) => q.detail).join("; ");
  p.textContent = text;
  p.hidden = false;
}

// ---------------------------------------------------------------- model form

function readForm() {
  const form = $("#model-form");
  const mode = form.querySelector("input[name=mode]:checked").value;
  const number = (name) => {
    const input = form.querySelector(`input[name=${name}]`);
    return input.value.trim() === "" ? undefined : Number(input.value);
  };
  if (mode === "model") {
    const model = {};
    for (const f of MODEL_FIELDS) { const v = number(f); if (v !== undefined) model[f] = v; }
    return { mode, body: { model } };
  }
  const robot = {};
  for (const f of ROBOT_FIELDS) {
    const v = number(f);
    if (v !== undefined) robot[f === "robot_stiffness_ratio" ? "stiffness_ratio" : f] = v;
  }
  return { mode, body: { robot } };
}

function writeForm(mode, values) {
  const form = $("#model-form");
  form.querySelector(`input[name=mode][value=${mode}]`).checked = true;
  showMode(mode);
  for (const [k, v] of Object.entries(values || {})) {
    const name = mode === "robot" && k === "stiffness_ratio" ? "robot_stiffness_ratio" : k;
    const input = form.querySelector(`input[name=${name}]`);
    if (input) input.value = v;
  }
}

function showMode(mode) {
  $("#model-fields").hidden = mode !== "model";
  $("#robot-fields").hidden = mode !== "robot";
}

/** Submits the model, follows its atlas job, and shows the atlas. */
async function computeAtlas(request) {
  const generation = ++state.request;
  const current = () => generation === state.request;
  showProblem(null);
  setState("computing", "Submitting the model…", null);
  $("#compute").disabled = true;
  try {
    const scaling = request.body.robot
      ? { mass_kg: request.body.robot.mass_kg, leg_length_m: request.body.robot.leg_length_m, gravity: request.body.robot.gravity ?? 9.81 }
      : null;
    let answer = await api("/v1/models", { method: "POST", body: JSON.stringify(request.body) });
    let modelId = answer.body.id;
    if (answer.status === 202) {
      const job = answer.body;
      modelId = job.model_id;
      const jobPath = answer.headers.get("location") || job.links.self;
      for (;;) {
        if (!current()) return;
        const { body } = await api(jobPath);
        const progress = body.progress || {};
        setState("computing", `Atlas: ${progress.current || body.status}${progress.orbits ? ` (${progress.orbits} orbits)` : ""}`, progress.fraction ?? null);
        if (body.status === "succeeded") break;
        if (body.status === "failed" || body.status === "cancelled") {
          throw new Problem(422, body.error || { detail: `the atlas job ${body.status}` });
        }
        await new Promise((r) => setTimeout(r, POLL_MS));
      }
    }
    if (!current()) return;
    await showAtlas(modelId, scaling, request, current);
  } catch (error) {
    if (!current()) return;
    setState("failed", `Failed: ${error.message}`, 0);
    showProblem(error);
  } finally {
    if (current()) $("#compute").disabled = false;
  }
}

async function showAtlas(modelId, scaling, request, current) {
  setState("computing", "Loading the atlas…", null);
  const query = scalingQuery(scaling);
  const [{ body: model }, { body: list }, { body: points }] = await Promise.all([
    api(`/v1/models/${modelId}${query ? "?" + query : ""}`),
    api(`/v1/models/${modelId}/branches`),
    api(`/v1/models/${modelId}/bifurcations`),
  ]);
  const details = await pooled(list.branches.map((b) => () => api(b.links.self).then((r) => r.body)), 6);
  if (!current()) return;
  state.modelId = modelId;
  state.params = model.parameters;
  state.robot = request.body.robot || null;
  state.mode = request.mode;
  state.scaling = scaling;
  state.units = model.si ? model.si.units : null;
  state.branches = details;
  state.bifurcations = points.bifurcations;
  clearSelection();
  if (scaling) {
    $("#scale-mass").value = scaling.mass_kg;
    $("#scale-length").value = scaling.leg_length_m;
  }
  renderGaits(model);
  renderDiagram();
  const orbitCount = details.reduce((n, b) => n + b.orbits.length, 0);
  document.body.dataset.modelId = modelId;
  setState("ready", `Atlas of model ${modelId}: ${details.length} branches, ${orbitCount} orbits, ${state.bifurcations.length} bifurcation points.`, 1);
  const wanted = request.orbit ? Number(request.orbit) : null;
  if (wanted) {
    const found = findOrbit(wanted);
    if (found) await select(found.branch, found.index);
    const t = Number(request.time);
    if (found && state.trajectory && request.time !== null && Number.isFinite(t)) {
      setPlaying(false);
      state.time = Math.min(Math.max(t, 0), state.trajectory.duration);
      drawFrame();
    }
  }
  updateLinks();
}

function renderGaits(model) {
  const box = $("#gaits-table");
  box.textContent = "";
  const gaits = model.atlas && model.atlas.gaits;
  if (!gaits) return;
  const table = document.createElement("table");
  table.innerHTML = `<caption>Where each gait exists (apex speed${state.units ? ", m/s" : ""})</caption><thead><tr><th scope="col">gait</th><th scope="col">speeds</th></tr></thead>`;
  const tbody = document.createElement("tbody");
  for (const g of GAITS) {
    const tr = document.createElement("tr");
    const intervals = (model.si && model.si.gaits_m_per_s ? model.si.gaits_m_per_s[g] : gaits[g]) || [];
    tr.innerHTML = `<th scope="row"><span class="swatch" style="background:${COLOURS[g]}"></span>${g}</th><td>${intervals.length ? intervals.map(([a, b]) => `${a.toFixed(2)}–${b.toFixed(2)}`).join(", ") : "absent"}</td>`;
    tr.title = GAIT_NAMES[g];
    tbody.append(tr);
  }
  table.append(tbody);
  box.append(table);
}

// ---------------------------------------------------------------- diagram

const PLOT = { left: 64, right: 16, top: 16, bottom: 44, width: 800, height: 480 };

function speedOf(v) { return state.units ? v * state.units.speed : v; }

function valueOf(q, v) {
  if (v === undefined || v === null || !Number.isFinite(v)) return null;
  const u = state.units;
  if (q.log) return v > 0 ? Math.log10(v) : null;
  if (!u) return v;
  if (q.rate) return v * u.angular_rate;
  if (q.length) return v * u.length;
  if (q.time) return v * u.time;
  if (q.speed) return v * u.speed;
  return v;
}

function el(name, attrs = {}, parent = null) {
  const node = document.createElementNS(SVG_NS, name);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  if (parent) parent.append(node);
  return node;
}

function ticks(lo, hi, count) {
  const span = hi - lo || 1;
  const step0 = span / count;
  const mag = 10 ** Math.floor(Math.log10(step0));
  const step = [1, 2, 5, 10].map((m) => m * mag).find((s) => s >= step0) || step0;
  const out = [];
  for (let t = Math.ceil(lo / step) * step; t <= hi + step * 1e-9; t += step) out.push(Math.abs(t) < step * 1e-9 ? 0 : t);
  return out;
}

function axes(svg, xs, ys, xLabel, yLabel, box) {
  const [x0, x1] = xs; const [y0, y1] = ys;
  const sx = (x) => box.left + ((x - x0) / (x1 - x0 || 1)) * (box.width - box.left - box.right);
  const sy = (y) => box.height - box.bottom - ((y - y0) / (y1 - y0 || 1)) * (box.height - box.top - box.bottom);
  const g = el("g", { class: "axes" }, svg);
  el("line", { x1: box.left, x2: box.width - box.right, y1: box.height - box.bottom, y2: box.height - box.bottom }, g);
  el("line", { x1: box.left, x2: box.left, y1: box.top, y2: box.height - box.bottom }, g);
  for (const t of ticks(x0, x1, 8)) {
    el("line", { x1: sx(t), x2: sx(t), y1: box.height - box.bottom, y2: box.height - box.bottom + 5 }, g);
    el("line", { class: "grid", x1: sx(t), x2: sx(t), y1: box.top, y2: box.height - box.bottom }, g);
    el("text", { x: sx(t), y: box.height - box.bottom + 18, "text-anchor": "middle" }, g).textContent = +t.toPrecision(6);
  }
  for (const t of ticks(y0, y1, 6)) {
    el("line", { x1: box.left - 5, x2: box.left, y1: sy(t), y2: sy(t) }, g);
    el("line", { class: "grid", x1: box.left, x2: box.width - box.right, y1: sy(t), y2: sy(t) }, g);
    el("text", { x: box.left - 8, y: sy(t) + 4, "text-anchor": "end" }, g).textContent = +t.toPrecision(6);
  }
  el("text", { class: "label", x: (box.left + box.width - box.right) / 2, y: box.height - 6, "text-anchor": "middle" }, g).textContent = xLabel;
  el("text", { class: "label", x: 14, y: (box.top + box.height - box.bottom) / 2, transform: `rotate(-90 14 ${(box.top + box.height - box.bottom) / 2})`, "text-anchor": "middle" }, g).textContent = yLabel;
  return { sx, sy };
}

function renderDiagram() {
  const svg = $("#diagram");
  svg.textContent = "";
  const q = QUANTITIES[state.quantity];
  const points = [];
  for (const b of state.branches) for (const o of b.orbits) {
    const y = valueOf(q, q.of(o));
    if (y !== null) points.push([speedOf(o.speed), y]);
  }
  if (!points.length) {
    el("text", { x: 400, y: 240, "text-anchor": "middle" }, svg).textContent = "No orbit to show.";
    return;
  }
  const pad = (lo, hi) => { const d = (hi - lo) * 0.04 || 0.5; return [lo - d, hi + d]; };
  const xs = pad(Math.min(...points.map((p) => p[0])), Math.max(...points.map((p) => p[0])));
  const ys = pad(Math.min(...points.map((p) => p[1])), Math.max(...points.map((p) => p[1])));
  const { sx, sy } = axes(svg, xs, ys, state.units ? "apex speed [m/s]" : "apex speed [√(g l₀)]", state.units ? q.si : q.label, PLOT);
  const curves = el("g", { class: "curves" }, svg);
  const markers = el("g", { class: "markers" }, svg);
  state.branches.forEach((b, bi) => {
    const g = el("g", { "data-branch": b.index, "data-branch-id": b.id, class: "branch" }, curves);
    const pts = b.orbits.map((o) => ({ o, x: speedOf(o.speed), y: valueOf(q, q.of(o)) }));
    // One path per run of orbits of the same gait and stability; a run
    // ends on the first orbit of the next so the curve stays connected.
    let start = 0;
    for (let i = 1; i <= pts.length; i++) {
      const a = pts[start].o;
      if (i < pts.length && pts[i].o.gait === a.gait && pts[i].o.stable === a.stable) continue;
      const run = pts.slice(start, Math.min(i + 1, pts.length)).filter((p) => p.y !== null);
      if (run.length > 1) {
        el("path", {
          d: run.map((p, k) => `${k ? "L" : "M"}${sx(p.x).toFixed(2)},${sy(p.y).toFixed(2)}`).join(""),
          "data-gait": a.gait,
          class: a.stable ? "stable" : "unstable",
          stroke: COLOURS[a.gait] || "#888",
        }, g);
      }
      start = i;
    }
    const mg = el("g", { "data-branch": b.index }, markers);
    pts.forEach((p, oi) => {
      if (p.y === null) return;
      const c = el("circle", {
        cx: sx(p.x).toFixed(2), cy: sy(p.y).toFixed(2), r: 3.2,
        // Stable orbits filled, unstable ones open: stability shows even
        // where the dots hide the dashes of the curve.
        fill: p.o.stable ? COLOURS[p.o.gait] || "#888" : "#fff", stroke: COLOURS[p.o.gait] || "#888",
        class: p.o.stable ? "stable" : "unstable",
        "data-orbit-id": p.o.id, "data-gait": p.o.gait,
        tabindex: "-1", role: "button",
        "aria-label": `${p.o.gait} orbit at apex speed ${speedOf(p.o.speed).toFixed(3)}`,
      }, mg);
      c.addEventListener("click", () => select(bi, oi));
      c.addEventListener("keydown", (e) => { if (e.key === "Enter" || e.key === " ") { e.preventDefault(); select(bi, oi); } });
      c.addEventListener("mouseenter", (e) => showTooltip(e, p.o));
      c.addEventListener("mouseleave", hideTooltip);
      c.addEventListener("focus", (e) => showTooltip(e, p.o));
      c.addEventListener("blur", hideTooltip);
    });
  });
  // Bifurcation points, one label per point (a label can repeat on images).
  const labels = el("g", { class: "points" }, svg);
  for (const p of state.bifurcations) {
    const branch = state.branches.find((b) => b.id === p.on_branch);
    let y = q.point ? valueOf(q, q.point(p.orbit)) : null;
    if (y === null && branch) y = interpolate(branch, p.speed, q);
    if (y === null) continue;
    const x = sx(speedOf(p.speed)); const yy = sy(y);
    const g = el("g", { "data-point": p.label, class: "point" }, labels);
    el("path", { d: `M${x},${yy - 6}L${x + 6},${yy}L${x},${yy + 6}L${x - 6},${yy}Z` }, g);
    el("text", { x: x + 8, y: yy - 8 }, g).textContent = p.label;
    const title = el("title", {}, g);
    title.textContent = `${p.label}: bifurcation into the ${p.into} subspace at apex speed ${speedOf(p.speed).toFixed(4)}`;
  }
  el("g", { id: "selection" }, svg);
  markSelection();
  renderLegend();
}

function interpolate(branch, speed, q) {
  const os = branch.orbits;
  for (let i = 1; i < os.length; i++) {
    const a = os[i - 1]; const b = os[i];
    if ((a.speed - speed) * (b.speed - speed) <= 0) {
      const va = valueOf(q, q.of(a)); const vb = valueOf(q, q.of(b));
      if (va === null || vb === null) return null;
      const t = b.speed === a.speed ? 0 : (speed - a.speed) / (b.speed - a.speed);
      return va + t * (vb - va);
    }
  }
  return null;
}

function renderLegend() {
  const present = new Set(state.branches.flatMap((b) => b.orbits.map((o) => o.gait)));
  const legend = $("#legend");
  legend.textContent = "";
  for (const g of GAITS) {
    const item = document.createElement("span");
    item.className = present.has(g) ? "item" : "item absent";
    item.innerHTML = `<span class="swatch" style="background:${COLOURS[g]}"></span>${g}`;
    item.title = GAIT_NAMES[g] + (present.has(g) ? "" : " (absent in this atlas)");
    legend.append(item);
  }
  const styles = document.createElement("span");
  styles.className = "item";
  styles.innerHTML = `<svg width="84" height="12" aria-hidden="true"><line x1="0" y1="6" x2="30" y2="6" class="stable" stroke="#444"/><circle cx="15" cy="6" r="3.2" fill="#444"/><line x1="46" y1="6" x2="84" y2="6" class="unstable" stroke="#444"/><circle cx="65" cy="6" r="3.2" fill="#fff" stroke="#444" stroke-width="1.2"/></svg> stable / unstable`;
  legend.append(styles);
}

function showTooltip(event, o) {
  const tip = $("#tooltip");
  const speed = state.units ? `${speedOf(o.speed).toFixed(3)} m/s` : o.speed.toFixed(4);
  const period = state.units ? `${(o.period * state.units.time).toFixed(4)} s` : o.period.toFixed(4);
  tip.textContent = `${o.gait} (${GAIT_NAMES[o.gait] || ""}) · speed ${speed} · period ${period} · ${o.stable ? "stable" : "unstable"}`;
  const wrap = tip.parentElement.getBoundingClientRect();
  const r = event.target.getBoundingClientRect();
  tip.style.left = `${Math.min(r.left - wrap.left + 10, wrap.width - 260)}px`;
  tip.style.top = `${r.top - wrap.top - 34}px`;
  tip.hidden = false;
}

function hideTooltip() { $("#tooltip").hidden = true; }

function markSelection() {
  const g = $("#selection");
  if (!g) return;
  g.textContent = "";
  if (!state.selected) return;
  const o = state.branches[state.selected.branch].orbits[state.selected.index];
  const c = $(`#diagram circle[data-orbit-id="${o.id}"]`);
  if (!c) return;
  el("circle", { cx: c.getAttribute("cx"), cy: c.getAttribute("cy"), r: 8, class: "selected-ring" }, g);
}

function findOrbit(id) {
  for (let b = 0; b < state.branches.length; b++) {
    const i = state.branches[b].orbits.findIndex((o) => o.id === id);
    if (i >= 0) return { branch: b, index: i };
  }
  return null;
}

// Arrow keys on the diagram: along the branch, and to the nearest orbit of
// the next or previous branch.
function onDiagramKey(e) {
  if (!state.branches.length) return;
  let { branch, index } = state.selected || { branch: 0, index: 0 };
  const orbit = state.branches[branch].orbits[index];
  if (e.key === "ArrowRight") index = Math.min(index + 1, state.branches[branch].orbits.length - 1);
  else if (e.key === "ArrowLeft") index = Math.max(index - 1, 0);
  else if (e.key === "ArrowUp" || e.key === "ArrowDown") {
    const n = state.branches.length;
    branch = (branch + (e.key === "ArrowUp" ? 1 : n - 1)) % n;
    const os = state.branches[branch].orbits;
    index = os.reduce((best, o, i) => (Math.abs(o.speed - orbit.speed) < Math.abs(os[best].speed - orbit.speed) ? i : best), 0);
  } else if (e.key === "Enter" && !state.selected) {
    // first Enter selects the first orbit
  } else return;
  e.preventDefault();
  select(branch, index);
}

// ---------------------------------------------------------------- selection

/** No orbit selected: the animation, footfall and force panels empty. */
function clearSelection() {
  state.selected = null;
  state.orbit = null;
  state.trajectory = null;
  setPlaying(false);
  state.time = 0;
  delete $("#animation").dataset.orbit;
  for (const id of ["#play", "#prev-key", "#next-key", "#scrubber"]) $(id).disabled = true;
  $("#orbit-info").textContent = "Select an orbit in the diagram.";
  $("#keyframe").textContent = "";
  $("#clock").textContent = "";
  $("#footfall").textContent = "";
  $("#forces").textContent = "";
  drawFrame();
}

async function select(branchIndex, orbitIndex) {
  const summary = state.branches[branchIndex].orbits[orbitIndex];
  state.selected = { branch: branchIndex, index: orbitIndex };
  markSelection();
  $("#orbit-info").textContent = `Loading orbit ${summary.id}…`;
  try {
    const [{ body: orbit }, { body: trajectory }] = await Promise.all([
      api(`/v1/orbits/${summary.id}`),
      api(`/v1/orbits/${summary.id}/trajectory?rate_hz=${ANIMATION_RATE}&strides=${ANIMATION_STRIDES}`),
    ]);
    if (!state.selected || state.branches[state.selected.branch].orbits[state.selected.index].id !== summary.id) return;
    state.orbit = orbit;
    state.trajectory = prepare(trajectory);
    state.time = 0;
    $("#animation").dataset.orbit = String(summary.id);
    for (const id of ["#play", "#prev-key", "#next-key", "#scrubber"]) $(id).disabled = false;
    describeOrbit(orbit);
    renderFootfall();
    renderForces();
    drawFrame();
    updateLinks();
    if (!state.playing) setPlaying(true);
  } catch (error) {
    $("#orbit-info").textContent = `Could not load orbit ${summary.id}: ${error.message}`;
  }
}

function describeOrbit(o) {
  const u = state.units;
  const speed = u ? `${(o.speed * u.speed).toFixed(3)} m/s` : o.speed.toFixed(4);
  const period = u ? `${(o.period * u.time).toFixed(4)} s` : o.period.toFixed(4);
  $("#orbit-info").textContent = `${o.gait} (${GAIT_NAMES[o.gait]}), orbit ${o.id}: apex speed ${speed}, period ${period}, ` +
    `${o.stable ? "stable" : "unstable"} (spectral radius ${o.spectral_radius === null || o.spectral_radius === undefined ? "n/a" : o.spectral_radius.toFixed(3)}), footfalls ${o.footfalls.join("-")}, suspension ${o.suspension}.`;
}

/** Columns by name, and the keyframes (apex, touchdowns, liftoffs). */
function prepare(t) {
  const index = Object.fromEntries(t.columns.map((c, i) => [c.name, i]));
  const col = (name) => t.rows.map((r) => r[index[name]]);
  const time = col("t");
  const duration = time[time.length - 1];
  const keys = [];
  for (let k = 0; k * t.period <= duration + 1e-9; k++) keys.push({ time: k * t.period, label: `apex, stride ${k + 1}` });
  for (const e of t.events) if (e.time <= duration + 1e-9) keys.push({ time: e.time, label: `${e.kind} ${e.leg}, stride ${e.stride + 1}` });
  keys.sort((a, b) => a.time - b.time);
  return { raw: t, index, time, duration, keys, col };
}

// ---------------------------------------------------------------- animation

function sampleAt(tr, time) {
  const ts = tr.time;
  let lo = 0; let hi = ts.length - 1;
  while (hi - lo > 1) { const mid = (lo + hi) >> 1; if (ts[mid] <= time) lo = mid; else hi = mid; }
  const a = tr.raw.rows[lo]; const b = tr.raw.rows[hi];
  const w = ts[hi] === ts[lo] ? 0 : Math.min(1, Math.max(0, (time - ts[lo]) / (ts[hi] - ts[lo])));
  const get = (name) => { const i = tr.index[name]; return a[i] + w * (b[i] - a[i]); };
  const contact = (leg) => (w < 0.5 ? a : b)[tr.index[`contact_${leg}`]] > 0.5;
  return { get, contact };
}

function spring(ctx, x0, y0, x1, y1, coils, width) {
  const dx = x1 - x0; const dy = y1 - y0;
  const len = Math.hypot(dx, dy) || 1;
  const ux = dx / len; const uy = dy / len;
  const nx = -uy; const ny = ux;
  const lead = 0.18;
  ctx.beginPath();
  ctx.moveTo(x0, y0);
  ctx.lineTo(x0 + dx * lead, y0 + dy * lead);
  const n = coils * 2;
  for (let i = 1; i < n; i++) {
    const f = lead + (1 - 2 * lead) * (i / n);
    const side = i % 2 ? 1 : -1;
    ctx.lineTo(x0 + dx * f + nx * width * side, y0 + dy * f + ny * width * side);
  }
  ctx.lineTo(x0 + dx * (1 - lead), y0 + dy * (1 - lead));
  ctx.lineTo(x1, y1);
  ctx.stroke();
}

function drawFrame() {
  const canvas = $("#animation");
  const ctx = canvas.getContext("2d");
  const W = canvas.width; const H = canvas.height;
  ctx.clearRect(0, 0, W, H);
  ctx.fillStyle = "#ffffff";
  ctx.fillRect(0, 0, W, H);
  const tr = state.trajectory;
  if (!tr) return;
  const s = sampleAt(tr, state.time);
  const lb = state.params ? state.params.com_from_hind_hip : 0.5;
  const legLength = state.params ? state.params.leg_length : 1;
  const scale = H / (2.2 * Math.max(1, legLength));
  const groundY = H - 24;
  const cx = s.get("x");
  const X = (x) => W / 2 + (x - cx) * scale;
  const Y = (y) => groundY - y * scale;
  // Ground, with marks that move so the forward motion shows.
  ctx.strokeStyle = "#555"; ctx.lineWidth = 2;
  ctx.beginPath(); ctx.moveTo(0, groundY); ctx.lineTo(W, groundY); ctx.stroke();
  ctx.lineWidth = 1; ctx.strokeStyle = "#999";
  const step = 0.25;
  for (let gx = Math.floor((cx - W / 2 / scale) / step) * step; X(gx) < W; gx += step) {
    ctx.beginPath(); ctx.moveTo(X(gx), groundY); ctx.lineTo(X(gx) - 8, groundY + 10); ctx.stroke();
  }
  const y = s.get("y"); const phi = s.get("phi");
  const hip = (d) => [cx + d * Math.cos(phi), y + d * Math.sin(phi)];
  const hips = { B: hip(-lb), F: hip(1 - lb) };
  // Right legs behind (lighter), left legs in front.
  for (const leg of ["BR", "FR", "BL", "FL"]) {
    const [hx, hy] = hips[leg[0]];
    const fx = s.get(`foot_x_${leg}`); const fy = s.get(`foot_y_${leg}`);
    const stance = s.contact(leg);
    const right = leg[1] === "R";
    ctx.strokeStyle = stance ? (right ? "#555" : "#000") : (right ? "#b5b5b5" : "#7a7a7a");
    ctx.lineWidth = stance ? 2.6 : 1.6;
    spring(ctx, X(hx), Y(hy), X(fx), Y(fy), 5, 5);
    ctx.beginPath();
    ctx.arc(X(fx), Y(fy), stance ? 5 : 3.5, 0, 2 * Math.PI);
    if (stance) { ctx.fillStyle = right ? "#555" : "#000"; ctx.fill(); } else { ctx.fillStyle = "#fff"; ctx.fill(); ctx.stroke(); }
  }
  // Torso and hips.
  ctx.strokeStyle = COLOURS[state.orbit ? state.orbit.gait : "PF"] || "#333";
  ctx.lineWidth = 9; ctx.lineCap = "round";
  ctx.beginPath(); ctx.moveTo(X(hips.B[0]), Y(hips.B[1])); ctx.lineTo(X(hips.F[0]), Y(hips.F[1])); ctx.stroke();
  ctx.lineCap = "butt";
  ctx.fillStyle = "#222";
  for (const h of [hips.B, hips.F]) { ctx.beginPath(); ctx.arc(X(h[0]), Y(h[1]), 4, 0, 2 * Math.PI); ctx.fill(); }
  ctx.fillStyle = "#fff"; ctx.beginPath(); ctx.arc(X(cx), Y(y), 3, 0, 2 * Math.PI); ctx.fill();
  // Clock.
  const period = tr.raw.period;
  const u = state.units;
  const shown = u ? `${(state.time * u.time).toFixed(3)} s` : state.time.toFixed(3);
  $("#clock").textContent = `t = ${shown} · phase ${((state.time % period) / period).toFixed(2)}`;
  $("#scrubber").value = String(Math.round((state.time / tr.duration) * 1000));
  moveCursors();
}

/** Seconds of real time per model time unit: the robot's, else l0 = 1 m. */
function secondsPerUnit() {
  return state.units ? state.units.time : Math.sqrt(1 / 9.81);
}

function tick(now) {
  if (!state.playing || !state.trajectory) { state.lastFrame = null; return; }
  if (state.lastFrame !== null) {
    const rate = Number($("#playback-rate").value);
    state.time += ((now - state.lastFrame) / 1000) * rate / secondsPerUnit();
    if (state.time > state.trajectory.duration) state.time %= state.trajectory.duration;
  }
  state.lastFrame = now;
  drawFrame();
  requestAnimationFrame(tick);
}

function setPlaying(on) {
  state.playing = on && !!state.trajectory;
  const b = $("#play");
  b.setAttribute("aria-pressed", String(state.playing));
  b.textContent = state.playing ? "Pause" : "Play";
  if (state.playing) { state.lastFrame = null; requestAnimationFrame(tick); }
  updateLinks();
}

function stepKey(direction) {
  const tr = state.trajectory;
  if (!tr) return;
  setPlaying(false);
  const eps = 1e-9;
  const keys = tr.keys;
  let key = direction > 0 ? keys.find((k) => k.time > state.time + eps) : [...keys].reverse().find((k) => k.time < state.time - eps);
  if (!key) key = direction > 0 ? keys[0] : keys[keys.length - 1];
  state.time = Math.min(key.time, tr.duration);
  $("#keyframe").textContent = `Keyframe: ${key.label}`;
  drawFrame();
  updateLinks();
}

// ---------------------------------------------------------------- footfall and forces

const FOOT = { left: 40, right: 70, top: 10, bottom: 26, width: 520, height: 150 };

function stanceIntervals(o) {
  // Orbit layout: t_BL_TD, t_BL_LO, t_FL_TD, t_FL_LO, t_BR_TD, ..., T.
  const T = o.orbit[21];
  const out = {};
  LEGS.forEach((leg, i) => {
    let td = o.orbit[13 + 2 * i]; let lo = o.orbit[14 + 2 * i];
    td = ((td % T) + T) % T; lo = ((lo % T) + T) % T;
    const duty = (((lo - td) % T) + T) % T / T;
    out[leg] = { td, lo, duty, T };
  });
  return out;
}

function renderFootfall() {
  const svg = $("#footfall");
  svg.textContent = "";
  const o = state.orbit;
  if (!o) return;
  const stance = stanceIntervals(o);
  const T = o.orbit[21];
  const span = 2 * T;
  const inner = FOOT.width - FOOT.left - FOOT.right;
  const sx = (t) => FOOT.left + (t / span) * inner;
  const rowH = (FOOT.height - FOOT.top - FOOT.bottom) / 4;
  LEGS.forEach((leg, i) => {
    const y = FOOT.top + i * rowH;
    el("text", { x: FOOT.left - 8, y: y + rowH * 0.65, "text-anchor": "end", class: "axis-text" }, svg).textContent = leg;
    const { td, lo, duty } = stance[leg];
    for (let k = -1; k < 2; k++) {
      let a = td + k * T; let b = (lo >= td ? lo : lo + T) + k * T;
      a = Math.max(a, 0); b = Math.min(b, span);
      if (b > a) el("rect", { x: sx(a), y: y + 3, width: sx(b) - sx(a), height: rowH - 6, "data-leg": leg, class: `stance ${leg[1] === "L" ? "left" : "right"}` }, svg);
    }
    el("text", { x: FOOT.width - FOOT.right + 8, y: y + rowH * 0.65, class: "axis-text" }, svg).textContent = `duty ${duty.toFixed(2)}`;
  });
  const axisY = FOOT.height - FOOT.bottom;
  el("line", { x1: FOOT.left, x2: FOOT.width - FOOT.right, y1: axisY, y2: axisY, class: "axis-line" }, svg);
  for (const f of [0, 0.5, 1, 1.5, 2]) {
    el("line", { x1: sx(f * T), x2: sx(f * T), y1: FOOT.top, y2: axisY + 4, class: "grid" }, svg);
    el("text", { x: sx(f * T), y: axisY + 16, "text-anchor": "middle", class: "axis-text" }, svg).textContent = `${f}T`;
  }
  el("line", { id: "footfall-cursor", x1: sx(0), x2: sx(0), y1: FOOT.top, y2: axisY, class: "cursor" }, svg);
  svg.dataset.span = String(span);
}

const FORCE = { left: 56, right: 12, top: 10, bottom: 36, width: 520, height: 300 };

function renderForces() {
  const svg = $("#forces");
  svg.textContent = "";
  const tr = state.trajectory;
  if (!tr) return;
  const u = state.units;
  const force = u ? u.force : 1;
  const time = u ? u.time : 1;
  const t = tr.time.map((v) => v * time);
  const grf = Object.fromEntries(LEGS.map((leg) => [leg, tr.col(`grf_y_${leg}`).map((v) => v * force)]));
  const phi = tr.col("phi");
  const top = { ...FORCE, height: 190, bottom: 22 };
  const maxF = Math.max(1e-9, ...LEGS.flatMap((l) => grf[l]));
  const a = axes(svg, [0, t[t.length - 1]], [0, maxF * 1.05], "", u ? "vertical GRF [N]" : "vertical GRF [M g]", top);
  const dashes = { BL: "", FL: "", BR: "5 3", FR: "5 3" };
  const colours = { BL: "#0072B2", FL: "#D55E00", BR: "#56B4E9", FR: "#E69F00" };
  for (const leg of LEGS) {
    el("path", { d: t.map((v, i) => `${i ? "L" : "M"}${a.sx(v).toFixed(1)},${a.sy(grf[leg][i]).toFixed(1)}`).join(""), class: "series", stroke: colours[leg], "stroke-dasharray": dashes[leg], "data-series": `grf_y_${leg}` }, svg);
  }
  LEGS.forEach((leg, i) => {
    const x = top.width - top.right - 180 + i * 45;
    el("line", { x1: x, x2: x + 16, y1: top.top + 8, y2: top.top + 8, stroke: colours[leg], "stroke-dasharray": dashes[leg], class: "series" }, svg);
    el("text", { x: x + 19, y: top.top + 12, class: "axis-text" }, svg).textContent = leg;
  });
  const bottom = { ...FORCE, top: 202 };
  const lo = Math.min(...phi); const hi = Math.max(...phi);
  const d = (hi - lo) * 0.1 || 0.01;
  const b = axes(svg, [0, t[t.length - 1]], [lo - d, hi + d], u ? "time [s]" : "time [√(l₀/g)]", "pitch φ [rad]", bottom);
  el("path", { d: t.map((v, i) => `${i ? "L" : "M"}${b.sx(v).toFixed(1)},${b.sy(phi[i]).toFixed(1)}`).join(""), class: "series", stroke: "#333", "data-series": "phi" }, svg);
  el("line", { id: "forces-cursor", x1: a.sx(0), x2: a.sx(0), y1: top.top, y2: FORCE.height - FORCE.bottom, class: "cursor" }, svg);
  svg.dataset.duration = String(tr.duration);
  state.forceScale = a.sx;
}

function moveCursors() {
  const o = state.orbit;
  if (!o) return;
  const f = $("#footfall-cursor");
  if (f) {
    const span = 2 * o.orbit[21];
    const t = state.time % span;
    const x = FOOT.left + (t / span) * (FOOT.width - FOOT.left - FOOT.right);
    f.setAttribute("x1", x); f.setAttribute("x2", x);
  }
  const c = $("#forces-cursor");
  if (c && state.forceScale) {
    const x = state.forceScale(state.time * (state.units ? state.units.time : 1));
    c.setAttribute("x1", x); c.setAttribute("x2", x);
  }
}

// ---------------------------------------------------------------- links

function downloadScaling() {
  const mass = Number($("#scale-mass").value); const length = Number($("#scale-length").value);
  if ($("#scale-mass").value.trim() === "" || $("#scale-length").value.trim() === "") return null;
  if (!(mass > 0) || !(length > 0)) return null;
  return { mass_kg: mass, leg_length_m: length, gravity: state.scaling ? state.scaling.gravity : 9.81 };
}

function updateLinks() {
  const orbit = state.selected ? state.branches[state.selected.branch]?.orbits[state.selected.index] ?? null : null;
  const rate = Number($("#rate").value) || 500;
  const strides = Math.max(1, Math.min(100, Math.round(Number($("#strides").value) || 2)));
  const scaling = downloadScaling();
  for (const [id, format] of [["#download-csv", "csv"], ["#download-json", "json"]]) {
    const a = $(id);
    if (!orbit) { a.setAttribute("href", "#"); a.setAttribute("aria-disabled", "true"); continue; }
    const q = `rate_hz=${rate}&strides=${strides}&format=${format}${scaling ? "&" + scalingQuery(scaling) : ""}`;
    a.setAttribute("href", `/v1/orbits/${orbit.id}/trajectory?${q}`);
    a.setAttribute("download", `gaitd-${orbit.gait}-orbit-${orbit.id}.${format}`);
    a.removeAttribute("aria-disabled");
  }
  const params = new URLSearchParams();
  params.set("mode", state.mode);
  if (state.mode === "robot" && state.robot) for (const [k, v] of Object.entries(state.robot)) params.set(k, v);
  else if (state.params) for (const f of MODEL_FIELDS) params.set(f, state.params[f]);
  if (orbit) params.set("orbit", orbit.id);
  // A paused animation keeps its moment.
  if (orbit && state.trajectory && !state.playing) params.set("t", state.time.toFixed(4));
  params.set("y", state.quantity);
  $("#permalink").setAttribute("href", `${location.pathname}#${params}`);
}

function fromPermalink() {
  const params = new URLSearchParams(location.hash.slice(1));
  const mode = params.get("mode") === "robot" ? "robot" : "model";
  const values = {};
  const fields = mode === "robot" ? ROBOT_FIELDS.map((f) => (f === "robot_stiffness_ratio" ? "stiffness_ratio" : f)) : MODEL_FIELDS;
  for (const f of fields) if (params.has(f)) values[f] = params.get(f);
  const y = params.get("y");
  if (y && QUANTITIES[y]) { state.quantity = y; $("#quantity").value = y; }
  return { mode, values, orbit: params.get("orbit"), time: params.get("t") };
}

// ---------------------------------------------------------------- existence map

// The unit of each axis a map may have: the model's parameters (as the
// form gives them), and the robot's SI fields (their names end in it).
const AXIS_UNITS = {
  leg_stiffness: "M g/l₀", k: "M g/l₀", swing_stiffness: "M g l₀/rad", ks: "M g l₀/rad",
  pitch_inertia: "M l₀²", J: "M l₀²", leg_length: "torso lengths", l: "torso lengths",
  com_from_hind_hip: "torso lengths", lb: "torso lengths", stiffness_ratio: "hind/front", kr: "hind/front",
  leg_stiffness_n_per_m: "N/m", pitch_inertia_kg_m2: "kg m²", com_from_hind_hip_m: "m",
  swing_frequency_hz: "Hz", mass_kg: "kg", leg_length_m: "m", torso_length_m: "m",
};
const MAP_CHART = { left: 64, right: 16, top: 16, bottom: 44, width: 1000, height: 360 };
const MAP_SMALL = { left: 56, right: 12, top: 12, bottom: 44, width: 480, height: 300 };

let mapRequest = 0; // generation of the current map request

function axisLabel(axis) {
  const unit = AXIS_UNITS[axis.name];
  return unit ? `${axis.name} [${unit}]` : axis.name;
}

function speedUnit(map) {
  return String(map.speed_unit || "").replace(/sqrt\((.*)\)/, "√($1)");
}

function setMapState(name, message) {
  $("#map-panel").dataset.mapState = name;
  if (message !== undefined) $("#map-status").textContent = message;
}

/** Fetches map `id` and draws it; `scroll` brings the panel into view. */
async function showMap(id, scroll) {
  const generation = ++mapRequest;
  const problem = $("#map-problem");
  problem.hidden = true; problem.textContent = "";
  $("#map-id").value = id;
  setMapState("loading", `Loading map ${id}…`);
  try {
    if (!/^[0-9]+$/.test(String(id))) throw new Problem(400, { detail: `"${id}" is not a map id (a positive integer)` });
    const { body } = await api(`/v1/maps/${id}`);
    if (generation !== mapRequest) return;
    renderMap(body);
    const m = body.map;
    const failed = m.points.filter((p) => p.error).length;
    const over = m.axes.map((a) => `${a.name} (${a.values.length} samples)`).join(" × ");
    $("#map-panel").dataset.mapId = String(body.id);
    document.body.dataset.view = "map";
    setMapState("ready", `Map ${body.id} of model ${body.model_id} over ${over}${m.gait ? `, ${m.gait} only` : ""}: ${m.points.length} models${failed ? `, ${failed} without an atlas (marked in red)` : ""}.`);
  } catch (error) {
    if (generation !== mapRequest) return;
    $("#map-charts").textContent = "";
    $("#map-legend").textContent = "";
    setMapState("failed", `Map ${id}: failed.`);
    problem.textContent = error.message;
    problem.hidden = false;
  }
  if (scroll) $("#map-panel").scrollIntoView({ block: "start" });
}

/** One chart per value of the second axis (one chart for a 1-axis map). */
function renderMap(answer) {
  const m = answer.map;
  const box = $("#map-charts");
  box.textContent = "";
  const [first, second] = m.axes;
  const n1 = second ? second.values.length : 1;
  const series = (j) => first.values.map((v, i) => ({ x: v, point: m.points[i * n1 + j] }));
  // One speed scale for all the charts, so that they compare.
  let top = 0;
  for (const p of m.points) for (const g of p.gaits || []) for (const iv of g.intervals) top = Math.max(top, iv.lower.speed, iv.upper.speed);
  const ys = [0, (top || m.max_speed || 1) * 1.04];
  const xs0 = [Math.min(...first.values), Math.max(...first.values)];
  const d = (xs0[1] - xs0[0]) * 0.04 || 0.5;
  const xs = [xs0[0] - d, xs0[1] + d];
  box.classList.toggle("single", !second);
  const present = new Set();
  for (let j = 0; j < n1; j++) {
    const figure = document.createElement("figure");
    const frame = second ? MAP_SMALL : MAP_CHART;
    if (second) {
      const caption = document.createElement("figcaption");
      caption.textContent = `${axisLabel(second).replace(/ \[.*\]$/, "")} = ${+second.values[j].toPrecision(6)}${AXIS_UNITS[second.name] ? " " + AXIS_UNITS[second.name] : ""}`;
      figure.append(caption);
    }
    const svg = el("svg", {
      class: "map-chart", viewBox: `0 0 ${frame.width} ${frame.height}`, role: "img", "data-chart": j,
      "aria-label": `apex speed intervals of each gait against ${first.name}${second ? `, at ${second.name} = ${second.values[j]}` : ""}`,
    });
    if (second) svg.dataset.secondValue = String(second.values[j]);
    figure.append(svg);
    box.append(figure);
    for (const g of drawMapChart(svg, frame, series(j), xs, ys, first, m)) present.add(g);
  }
  const legend = $("#map-legend");
  legend.textContent = "";
  for (const g of GAITS) {
    if (!present.has(g)) continue;
    const item = document.createElement("span");
    item.className = "item";
    item.dataset.gait = g;
    item.innerHTML = `<span class="swatch" style="background:${COLOURS[g]}"></span>${g}`;
    item.title = GAIT_NAMES[g];
    legend.append(item);
  }
  if (!present.size) legend.textContent = m.gait ? `${m.gait} exists at none of the samples.` : "No gait exists at any of the samples.";
}

/** Draws one (parameter, speed) chart; returns the gaits it shows. */
function drawMapChart(svg, frame, samples, xs, ys, axis, m) {
  const unit = speedUnit(m);
  const { sx, sy } = axes(svg, xs, ys, axisLabel(axis), `apex speed [${unit}]`, frame);
  const [xLabel, yLabel] = svg.querySelectorAll(".axes text.label");
  xLabel.dataset.axis = "x"; yLabel.dataset.axis = "y";
  const fmt = (v) => +Number(v).toPrecision(4);
  // Samples without an atlas: a red dashed line, with the reason.
  const errors = el("g", { class: "map-error" }, svg);
  for (const s of samples) {
    if (!s.point || !s.point.error) continue;
    const line = el("line", { x1: sx(s.x), x2: sx(s.x), y1: frame.top, y2: frame.height - frame.bottom, "data-error": "" }, errors);
    el("title", {}, line).textContent = `${axis.name} = ${s.x}: ${s.point.error}`;
  }
  const shown = [];
  // The spacing of the samples, for the width of a lone sample's bar.
  const gap = samples.length > 1 ? Math.abs(sx(samples[1].x) - sx(samples[0].x)) : 40;
  const barWidth = Math.max(3, Math.min(14, gap * 0.3));
  for (const gait of GAITS) {
    const per = samples.map((s) => {
      const entry = s.point && !s.point.error ? (s.point.gaits || []).find((g) => g.gait === gait) : null;
      return { x: s.x, intervals: entry ? entry.intervals : [] };
    });
    if (!per.some((s) => s.intervals.length)) continue;
    shown.push(gait);
    const colour = COLOURS[gait] || "#888";
    const g = el("g", { class: "map-gait", "data-gait": gait, fill: colour, stroke: colour }, svg);
    el("title", {}, g).textContent = `${gait}: ${GAIT_NAMES[gait] || ""}`;
    // Runs of consecutive samples with the same number of intervals: a
    // polygon per interval (the lower ends out, the upper ends back);
    // a lone sample, a bar per interval.
    let start = 0;
    for (let i = 1; i <= per.length; i++) {
      if (i < per.length && per[i].intervals.length === per[start].intervals.length) continue;
      const run = per.slice(start, i);
      const count = run[0].intervals.length;
      for (let k = 0; k < count && run.length > 1; k++) {
        const lower = run.map((s) => `${sx(s.x).toFixed(2)},${sy(s.intervals[k].lower.speed).toFixed(2)}`);
        const upper = run.map((s) => `${sx(s.x).toFixed(2)},${sy(s.intervals[k].upper.speed).toFixed(2)}`).reverse();
        const polygon = el("polygon", { points: [...lower, ...upper].join(" "), "data-interval": k, "data-from": run[0].x, "data-to": run[run.length - 1].x }, g);
        el("title", {}, polygon).textContent = `${gait}, interval ${k + 1}, ${axis.name} ${run[0].x} to ${run[run.length - 1].x}`;
      }
      if (run.length === 1) {
        for (const [k, iv] of count ? run[0].intervals.entries() : []) {
          const y0 = sy(iv.upper.speed); const y1 = sy(iv.lower.speed);
          const bar = el("rect", { class: "map-bar", x: (sx(run[0].x) - barWidth / 2).toFixed(2), y: y0.toFixed(2), width: barWidth.toFixed(2), height: Math.max(1, y1 - y0).toFixed(2), "data-interval": k, "data-at": run[0].x }, g);
          el("title", {}, bar).textContent = `${gait} at ${axis.name} = ${run[0].x}: speeds ${fmt(iv.lower.speed)}–${fmt(iv.upper.speed)} ${unit}`;
        }
      }
      start = i;
    }
    // Each interval's ends, with what ends it (a fold: open dots).
    for (const s of per) for (const iv of s.intervals) for (const [side, end] of [["lower", iv.lower], ["upper", iv.upper]]) {
      const kind = end.kind && end.kind.kind ? end.kind.kind : "?";
      const dot = el("circle", { cx: sx(s.x).toFixed(2), cy: sy(end.speed).toFixed(2), r: 2.6, class: kind, "data-end": side }, g);
      const detail = end.kind ? Object.entries(end.kind).filter(([key]) => key !== "kind").map(([key, v]) => `${key} ${typeof v === "object" ? JSON.stringify(v) : v}`).join(", ") : "";
      el("title", {}, dot).textContent = `${gait} ${side} end at ${axis.name} = ${s.x}: speed ${fmt(end.speed)} ${unit} (${kind.replace(/_/g, " ")}${detail ? ": " + detail : ""})`;
    }
  }
  if (!shown.length) el("text", { x: frame.width / 2, y: frame.height / 2, "text-anchor": "middle" }, svg).textContent = "No gait here.";
  return shown;
}

// ---------------------------------------------------------------- start

function start() {
  const form = $("#model-form");
  form.addEventListener("change", (e) => { if (e.target.name === "mode") showMode(e.target.value); });
  form.addEventListener("submit", (e) => { e.preventDefault(); computeAtlas(readForm()); });
  $("#reset").addEventListener("click", () => {
    writeForm("model", { leg_stiffness: 10, swing_stiffness: 20, pitch_inertia: 2, leg_length: 1, com_from_hind_hip: 0.5, stiffness_ratio: 1 });
    computeAtlas(readForm());
  });
  $("#quantity").addEventListener("change", (e) => { state.quantity = e.target.value; renderDiagram(); updateLinks(); });
  $("#diagram").addEventListener("keydown", onDiagramKey);
  $("#play").addEventListener("click", () => setPlaying(!state.playing));
  $("#prev-key").addEventListener("click", () => stepKey(-1));
  $("#next-key").addEventListener("click", () => stepKey(1));
  $("#scrubber").addEventListener("input", (e) => {
    if (!state.trajectory) return;
    setPlaying(false);
    state.time = (Number(e.target.value) / 1000) * state.trajectory.duration;
    drawFrame();
    updateLinks();
  });
  for (const id of ["#rate", "#strides", "#scale-mass", "#scale-length"]) $(id).addEventListener("input", updateLinks);
  window.addEventListener("hashchange", () => {
    const link = fromPermalink();
    writeForm(link.mode, link.values);
    computeAtlas({ ...readForm(), orbit: link.orbit, time: link.time });
  });
  $("#map-form").addEventListener("submit", (e) => {
    e.preventDefault();
    const id = $("#map-id").value.trim();
    if (!id) return;
    const url = new URL(location.href);
    url.searchParams.set("map", id);
    history.replaceState(null, "", url);
    showMap(id, true);
  });
  const link = fromPermalink();
  writeForm(link.mode, link.values);
  drawFrame();
  // `?map=ID` shows that existence map; the atlas is then computed only
  // from a permalink's model (or from the form), not the reference one.
  const mapId = new URLSearchParams(location.search).get("map");
  if (mapId !== null) showMap(mapId.trim(), false);
  if (mapId === null || location.hash.length > 1) computeAtlas({ ...readForm(), orbit: link.orbit, time: link.time });
  else setState("idle", "Showing an existence map: compute an atlas from the form to see the gaits' orbits.", 0);
}

start();
