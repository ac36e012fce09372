// The audit report page: the clip table, a three.js player of the audited capsule bodies, the
// flagged frames on a timeline and the per-frame traces. Data: the JSON in #report-data
// (intergen_phys/page/html.py), per clip the payload of intergen_phys/page/payload.py.
// Positions arrive in millimetres in MuJoCo's Z-up world; three.js is Y-up: (x, y, z) -> (x, z, -y).
"use strict";

const DATA = JSON.parse(document.getElementById("report-data").textContent);
const PERSON_COLORS = ["#3f78d0", "#e0872f"];
const BAD = "#d7301f", TOUCH = "#e6b800", FOOT = "#2f9e44";
const $ = (id) => document.getElementById(id);
const SVG_NS = "http://www.w3.org/2000/svg";

// ---------- unpacking (the inverse of payload.pack) ----------
const decoded = new Map();

async function unpack(packed) {
  const bytes = Uint8Array.from(atob(packed.data), (c) => c.charCodeAt(0));
  const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("deflate"));
  const raw = new Uint8Array(await new Response(stream).arrayBuffer());
  const n = raw.length / 4;
  const out = new Int32Array(n);
  for (let i = 0; i < n; i++) out[i] = raw[i] | (raw[n + i] << 8) | (raw[2 * n + i] << 16) | (raw[3 * n + i] << 24);
  const rows = packed.shape.length ? packed.shape[0] : 1;
  const row = rows ? n / rows : 0;
  for (let t = 1; t < rows; t++) for (let k = 0; k < row; k++) out[t * row + k] += out[(t - 1) * row + k];
  return { shape: packed.shape, data: out, row };
}

async function decodeView(view) {
  if (decoded.has(view.name)) return decoded.get(view.name);
  const [ends, bearing, penetration, lowest, footSpeed, com] = await Promise.all([
    unpack(view.ends), unpack(view.bearing), unpack(view.traces.penetration_mm), unpack(view.traces.lowest_mm),
    unpack(view.traces.foot_speed_mms), unpack(view.traces.com_mm)]);
  const contacts = new Map();
  for (const c of view.contacts) {
    if (!contacts.has(c[0])) contacts.set(c[0], []);
    contacts.get(c[0]).push(c);
  }
  const out = { view, ends, bearing, penetration, lowest, footSpeed, com, contacts };
  decoded.set(view.name, out);
  return out;
}

// ---------- formatting ----------
function fmt(v) {
  if (v === null || v === undefined) return "-";
  if (typeof v !== "number") return String(v);
  if (Number.isInteger(v)) return String(v);
  const a = Math.abs(v);
  if (a !== 0 && (a < 1e-3 || a >= 1e5)) return v.toExponential(2);
  return String(Number(v.toPrecision(4)));
}

function el(tag, attrs = {}, text = "") {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  if (text) node.textContent = text;
  return node;
}

function svg(tag, attrs = {}, text = "") {
  const node = document.createElementNS(SVG_NS, tag);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  if (text) node.textContent = text;
  return node;
}

// ---------- header: summary and the gate ----------
function clipLink(name) {
  const a = el("a", { href: "#clip=" + encodeURIComponent(name), class: "clip-link" }, name);
  return a;
}

function buildHeader() {
  const names = Object.keys(DATA.clips);
  const flagged = names.filter((n) => DATA.clips[n].flags.length).length;
  const bad = Object.keys(DATA.bad).length;
  $("summary").textContent = `${names.length} clips, ${flagged} flagged, ${bad} bad item(s)` +
    (DATA.partial ? " - partial report (interrupted; finish with audit --resume)" : "");
  const gate = $("gate");
  if (!DATA.gate) return;
  if (!DATA.gate.failures.length) {
    gate.append(el("div", { class: "passed" }, `Gate against ${DATA.gate.baseline}: passed.`));
    return;
  }
  for (const failure of DATA.gate.failures) {
    const box = el("div", { class: "failure" });
    box.append(el("strong", {}, "gate failed: "), document.createTextNode(failure.text + "; flagged: "));
    const links = el("span", { class: "gate-clips" });
    for (const name of failure.clips) links.append(clipLink(name));
    box.append(links);
    gate.append(box);
  }
}

// ---------- the table ----------
const table = { sortKey: null, ascending: true };

function flaggedColumns(clip) {
  const out = new Set();
  for (const f of clip.flags) if (DATA.flagged_metric[f]) out.add(DATA.flagged_metric[f]);
  return out;
}

function sortValue(name, key) {
  if (key === "clip") return name;
  const clip = DATA.clips[name];
  if (key === "flags") return clip.flags.length;
  if (key === "verdict") return clip.verdict;
  return clip.values[key];
}

function buildTable() {
  const head = document.querySelector("#table thead");
  const columns = ["clip", "flags", ...DATA.columns, "verdict"];
  const row = el("tr");
  for (const key of columns) {
    const th = el("th", { "data-key": key, class: key === "clip" ? "name" : "" }, key);
    const threshold = DATA.thresholds[key];
    if (threshold !== undefined) th.title = `flag threshold ${fmt(threshold)}` +
      (DATA.lower_is_worse.includes(key) ? " (flagged below)" : "");
    th.addEventListener("click", () => {
      table.ascending = table.sortKey === key ? !table.ascending : true;
      table.sortKey = key;
      fillTable();
    });
    row.append(th);
  }
  head.append(row);
  for (const [label, field, cls] of [["real mean", "mean", "ref"], ["real p99", "p99", "ref ref2"]]) {
    const ref = el("tr", { class: cls });
    for (const key of columns) {
      const r = DATA.reference[key];
      ref.append(el("th", {}, key === "clip" ? label : r ? fmt(r[field]) : ""));
    }
    head.append(ref);
  }
  $("only-flagged").addEventListener("change", fillTable);
  fillTable();
}

function fillTable() {
  const body = document.querySelector("#table tbody");
  body.replaceChildren();
  let names = Object.keys(DATA.clips);
  if ($("only-flagged").checked) names = names.filter((n) => DATA.clips[n].flags.length);
  if (table.sortKey) {
    const key = table.sortKey, dir = table.ascending ? 1 : -1;
    names.sort((a, b) => {
      const va = sortValue(a, key), vb = sortValue(b, key);
      const na = va === null || va === undefined, nb = vb === null || vb === undefined;
      if (na || nb) return na === nb ? a.localeCompare(b) : na ? 1 : -1;  // missing values last
      if (typeof va === "string") return dir * va.localeCompare(vb);
      return dir * (va - vb) || a.localeCompare(b);
    });
  }
  for (const th of document.querySelectorAll("#table thead tr:first-child th")) {
    th.classList.toggle("sorted-asc", th.dataset.key === table.sortKey && table.ascending);
    th.classList.toggle("sorted-desc", th.dataset.key === table.sortKey && !table.ascending);
  }
  for (const name of names) {
    const clip = DATA.clips[name];
    const tr = el("tr", { id: "row-" + name, "data-clip": name });
    tr.append(el("td", { class: "name" }, name));
    const flags = el("td", { class: "flags" });
    for (const f of clip.flags) flags.append(el("span", { class: "flag" }, f));
    if (!clip.flags.length) flags.textContent = "-";
    tr.append(flags);
    const hot = flaggedColumns(clip);
    for (const key of DATA.columns) {
      const value = clip.values[key];
      const td = el("td", { class: hot.has(key) ? "flagged" : "" }, fmt(value));
      const ref = DATA.reference[key];
      if (ref && ref.mean && typeof value === "number") {
        td.append(el("span", { class: "ratio" }, "x" + fmt(value / ref.mean)));
        td.title = `${key}: ${fmt(value)}; real capture mean ${fmt(ref.mean)}, p99 ${fmt(ref.p99)}`;
      }
      tr.append(td);
    }
    tr.append(el("td", { class: "verdict", title: clip.verdict }, clip.verdict));
    tr.addEventListener("click", () => { location.hash = "clip=" + encodeURIComponent(name); });
    if (name === state.name) tr.classList.add("selected");
    body.append(tr);
  }
  $("table-count").textContent = `${names.length} of ${Object.keys(DATA.clips).length} clips`;
  const bad = Object.entries(DATA.bad);
  $("bad").textContent = bad.length ? "Bad items: " + bad.map(([n, r]) => `${n}: ${r}`).join("; ") : "";
}

// ---------- the 3D player ----------
const Y_AXIS = new THREE.Vector3(0, 1, 0);

function planBounds(clips) {  // [xmin, ymin, xmax, ymax] (mm, Z-up) of the capsule ends of all clips
  const b = [Infinity, Infinity, -Infinity, -Infinity];
  for (const clip of clips) {
    const ends = clip.ends.data;
    for (let k = 0; k < ends.length; k += 3) {
      b[0] = Math.min(b[0], ends[k]); b[2] = Math.max(b[2], ends[k]);
      b[1] = Math.min(b[1], ends[k + 1]); b[3] = Math.max(b[3], ends[k + 1]);
    }
  }
  return b;
}

function toThree(v, a, out) {  // Z-up millimetres at flat index a -> Y-up metres
  return out.set(v[a] / 1000, v[a + 2] / 1000, -v[a + 1] / 1000);
}

class Player {
  constructor(container, clip, tag) {
    this.clip = clip;
    const view = clip.view;
    this.frames = view.frames;
    const stage = el("div", { class: "stage" });
    this.canvas = el("canvas", { "data-clip": view.name });
    stage.append(this.canvas);
    if (tag) stage.append(el("span", { class: "tag" }, tag));
    container.append(stage);
    this.renderer = new THREE.WebGLRenderer({ canvas: this.canvas, antialias: true, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color("#eef0f3");
    this.scene.add(new THREE.HemisphereLight("#ffffff", "#8090a0", 1.6));
    const sun = new THREE.DirectionalLight("#ffffff", 1.6);
    sun.position.set(3, 6, 4);
    this.scene.add(sun);
    this.camera = new THREE.PerspectiveCamera(40, 1, 0.05, 200);
    this.controls = new THREE.OrbitControls(this.camera, this.canvas);
    this.controls.addEventListener("change", () => {
      this.render();
      if (this.syncing) return;
      for (const other of this.linked || []) { other.syncing = true; other.follow(this); other.syncing = false; }
    });
    this.buildBodies(view);
    this.resize();
  }

  buildBodies(view) {
    const g = view.geoms, ends = this.clip.ends.data, a = new THREE.Vector3(), b = new THREE.Vector3();
    this.meshes = [];
    for (let i = 0; i < g.names.length; i++) {
      toThree(ends, (i * 2) * 3, a);
      toThree(ends, (i * 2 + 1) * 3, b);
      const radius = g.radius_mm[i] / 1000, length = a.distanceTo(b);
      const geometry = length > 1e-4 ? new THREE.CapsuleGeometry(radius, length, 4, 12)
        : new THREE.SphereGeometry(radius, 16, 12);
      const material = new THREE.MeshStandardMaterial({ color: PERSON_COLORS[g.person[i]] || "#888", roughness: 0.7 });
      const mesh = new THREE.Mesh(geometry, material);
      mesh.userData = { index: i, person: g.person[i], role: g.role[i], capsule: length > 1e-4 };
      this.scene.add(mesh);
      this.meshes.push(mesh);
    }
    this.markers = [];
    const floor = new THREE.Mesh(new THREE.PlaneGeometry(40, 40), new THREE.MeshStandardMaterial({ color: "#d9dde3" }));
    floor.rotation.x = -Math.PI / 2;
    this.scene.add(floor);
    const grid = new THREE.GridHelper(40, 80, "#9aa3ad", "#b9c0c8");
    grid.position.y = 0.001;
    this.scene.add(grid);
  }

  frameCamera(bounds) {
    // bounds: [xmin, ymin, xmax, ymax] (mm, Z-up) of every clip on screen, so side-by-side views share one framing.
    const clamp = (v) => Math.max(-50, Math.min(50, v));
    const cx = clamp((bounds[0] + bounds[2]) / 2000), cy = clamp((bounds[1] + bounds[3]) / 2000);
    const extent = Math.min(30, Math.max(2.5, (bounds[2] - bounds[0]) / 1000, (bounds[3] - bounds[1]) / 1000));
    const target = new THREE.Vector3(cx, 0.8, -cy);
    const aspect = (this.canvas.clientWidth || 640) / (this.canvas.clientHeight || 360);
    const distance = extent * Math.max(1, 1.6 / aspect);  // a narrow view (side by side) steps back
    this.camera.position.set(cx + 0.3 * distance, 0.8 + 0.35 * distance, -cy + 1.2 * distance);
    this.controls.target.copy(target);
    this.controls.update();
  }

  follow(other) {  // turn and zoom with another view (side by side)
    this.camera.position.copy(other.camera.position);
    this.controls.target.copy(other.controls.target);
    this.controls.update();
  }

  resize() {
    const w = this.canvas.clientWidth || 640, h = this.canvas.clientHeight || 360;
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.render();
  }

  setFrame(t) {
    const clip = this.clip, view = clip.view;
    t = Math.max(0, Math.min(this.frames - 1, t));
    this.frame = t;
    const ends = clip.ends.data, row = clip.ends.row, a = new THREE.Vector3(), b = new THREE.Vector3();
    const here = clip.contacts.get(t) || [];
    const deep = new Set(), touching = new Set();
    for (const c of here) (c[4] > 0 ? deep : touching).add(c[5]).add(c[6]);
    const bearing = clip.bearing.data, brow = clip.bearing.row;
    for (const mesh of this.meshes) {
      const i = mesh.userData.index, base = t * row + i * 6;
      toThree(ends, base, a);
      toThree(ends, base + 3, b);
      mesh.position.copy(a).add(b).multiplyScalar(0.5);
      if (mesh.userData.capsule) {
        const dir = b.clone().sub(a);
        if (dir.lengthSq() > 1e-12) mesh.quaternion.setFromUnitVectors(Y_AXIS, dir.normalize());
      }
      let color = PERSON_COLORS[mesh.userData.person] || "#888";
      if (mesh.userData.role === "foot") {
        const side = view.geoms.names[i].includes("_L_") ? 0 : 1;
        if (bearing[t * brow + mesh.userData.person * 2 + side]) color = FOOT;
      }
      if (touching.has(i)) color = TOUCH;
      if (deep.has(i)) color = BAD;
      mesh.material.color.set(color);
    }
    for (const m of this.markers) m.visible = false;
    here.forEach((c, k) => {
      if (!this.markers[k]) {
        const marker = new THREE.Mesh(new THREE.SphereGeometry(0.022, 12, 8), new THREE.MeshBasicMaterial());
        this.scene.add(marker);
        this.markers.push(marker);
      }
      const marker = this.markers[k];
      marker.visible = true;
      marker.position.set(c[1] / 1000, c[3] / 1000, -c[2] / 1000);
      marker.material.color.set(c[4] > 0 ? BAD : TOUCH);
    });
    this.render();
  }

  render() { this.renderer.render(this.scene, this.camera); }

  dispose() {
    this.controls.dispose();
    this.renderer.dispose();
    this.renderer.forceContextLoss();
  }
}

// ---------- timeline and traces ----------
const TRACE_W = 700, LEFT = 150, PANEL_H = 62;

function xOf(t, frames) { return LEFT + (TRACE_W - LEFT - 8) * (frames > 1 ? t / (frames - 1) : 0); }

function buildTimeline(clips, frames) {
  const root = $("timeline");
  root.replaceChildren();
  const rows = [];
  clips.forEach((clip, c) => {
    const prefix = clips.length > 1 ? clip.view.kind || clip.view.name : "";
    const marks = Object.entries(clip.view.marks);
    if (!marks.length) rows.push([`${prefix} no flags`.trim(), []]);
    for (const [flag, spans] of marks) rows.push([`${prefix} ${flag}`.trim(), spans]);
  });
  const h = 14 * rows.length + 4;
  root.setAttribute("viewBox", `0 0 ${TRACE_W} ${h}`);
  root.style.height = h + "px";
  rows.forEach(([label, spans], r) => {
    const y = 2 + 14 * r;
    root.append(svg("text", { x: 4, y: y + 10 }, label));
    root.append(svg("line", { x1: LEFT, x2: TRACE_W - 8, y1: y + 6, y2: y + 6, class: "axis" }));
    for (const [a, b] of spans) {
      const x0 = xOf(a, frames) - 1, x1 = xOf(b, frames) + 1;
      const rect = svg("rect", { x: x0, y: y + 1, width: Math.max(2, x1 - x0), height: 10, class: "mark",
        "data-start": a, "data-stop": b });
      rect.append(svg("title", {}, `${label}: frames ${a}-${b}`));
      rect.addEventListener("click", () => setFrame(a));
      root.append(rect);
    }
  });
  root.append(svg("line", { class: "now", y1: 0, y2: h }));
}

function series(clip, which) {
  // Per trace panel: [{label, color, dash, values (per frame, null = gap)}] of one clip.
  const v = clip.view, out = [], frames = v.frames;
  const column = (packed, k, scale, skip) => {
    const values = new Array(frames);
    for (let t = 0; t < frames; t++) {
      const x = packed.data[t * packed.row + k];
      values[t] = skip !== undefined && x === skip ? null : x * scale;
    }
    return values;
  };
  if (which === 0 && v.persons === 2) out.push({ label: "penetration", color: BAD, values: column(clip.penetration, 0, 0.1) });
  for (let p = 0; p < v.persons; p++) {
    const color = PERSON_COLORS[p];
    if (which === 1) out.push({ label: `P${p + 1} lowest`, color, values: column(clip.lowest, p, 0.1) });
    if (which === 2) for (let s = 0; s < 2; s++)
      out.push({ label: `P${p + 1} ${s ? "R" : "L"}`, color, dash: s ? "3 2" : "", values: column(clip.footSpeed, p * 2 + s, 0.001, -1) });
    if (which === 3) out.push({ label: `P${p + 1} COM`, color, values: column(clip.com, p, 0.001) });
  }
  if (which === 3) for (const f of v.flights) {
    const values = new Array(frames).fill(null);
    f.mm.forEach((z, k) => { if (f.start + k < frames) values[f.start + k] = z / 1000; });
    out.push({ label: `P${f.person + 1} fit`, color: f.explained ? "#222" : BAD, dash: "2 2", values, fit: true });
  }
  return out;
}

const PANELS = [["penetration (cm)", true], ["lowest point (cm)", true], ["foot speed in stance (m/s)", false],
  ["COM height (m); fit in flights", false]];

function buildTraces(clips, frames) {
  const root = $("traces");
  root.replaceChildren();
  let y = 0;
  PANELS.forEach(([title, zeroLine], which) => {
    const all = clips.map((clip, c) => series(clip, which).map((s) => ({ ...s, clip: c })));
    const lines = all.flat();
    if (!lines.length) return;
    let lo = Infinity, hi = -Infinity;
    for (const s of lines) for (const x of s.values) if (x !== null) { lo = Math.min(lo, x); hi = Math.max(hi, x); }
    if (zeroLine) { lo = Math.min(lo, 0); hi = Math.max(hi, 0); }
    if (!isFinite(lo)) { lo = 0; hi = 1; }
    if (hi - lo < 1e-6) hi = lo + 1;
    const top = y + 4, bottom = y + PANEL_H - 6;
    const yOf = (x) => bottom - (bottom - top) * (x - lo) / (hi - lo);
    const g = svg("g", { class: "panel", "data-panel": which });
    g.append(svg("text", { x: 4, y: top + 9 }, title));
    g.append(svg("text", { x: LEFT + 3, y: top + 9, class: "tick" }, fmt(hi)));
    g.append(svg("text", { x: LEFT + 3, y: bottom - 2, class: "tick" }, fmt(lo)));
    g.append(svg("rect", { x: LEFT, y: top, width: TRACE_W - LEFT - 8, height: bottom - top, fill: "none", class: "axis" }));
    if (zeroLine && lo < 0 && hi > 0) g.append(svg("line", { x1: LEFT, x2: TRACE_W - 8, y1: yOf(0), y2: yOf(0), class: "axis" }));
    const names = [];
    for (const s of lines) {
      let d = "", pen = false;
      s.values.forEach((x, t) => {
        if (x === null) { pen = false; return; }
        d += `${pen ? "L" : "M"}${xOf(t, frames).toFixed(1)},${yOf(x).toFixed(1)}`;
        pen = true;
      });
      if (!d) continue;
      g.append(svg("path", { d, fill: "none", stroke: s.color, "stroke-width": s.fit ? 1.4 : 1.1,
        "stroke-dasharray": s.dash || (s.clip ? "5 3" : ""), opacity: s.clip ? 0.8 : 1 }));
      if (!s.fit) names.push(s);
    }
    g.append(svg("text", { x: 4, y: top + 22, fill: "#666" },
      names.slice(0, 4).map((s) => s.label).filter((v, i, a) => a.indexOf(v) === i).join(", ")));
    root.append(g);
    y += PANEL_H;
  });
  if (clips.length > 1) {
    root.append(svg("text", { x: 4, y: y + 10 }, `solid: ${clips[0].view.kind || clips[0].view.name}, dashed: ${clips[1].view.kind || clips[1].view.name}`));
    y += 14;
  }
  root.setAttribute("viewBox", `0 0 ${TRACE_W} ${Math.max(y, 10)}`);
  root.style.height = Math.max(y, 10) + "px";
  root.append(svg("line", { class: "now", y1: 0, y2: y }));
  root.onclick = (event) => {
    const box = root.getBoundingClientRect();
    const x = (event.clientX - box.left) * TRACE_W / box.width;
    if (x >= LEFT) setFrame(Math.round((x - LEFT) / (TRACE_W - LEFT - 8) * (frames - 1)));
  };
}

// ---------- state: the selected clip(s), the frame, playing ----------
const state = { name: null, players: [], frames: 1, frame: 0, playing: false, last: 0, carry: 0 };

function partnerOf(name) {
  // The other version (plain <-> projected) of the same prompt, seed and length, when the report holds one.
  const v = DATA.views[name];
  if (!v || (v.kind !== "plain" && v.kind !== "projected")) return null;
  const want = v.kind === "plain" ? "projected" : "plain";
  for (const [other, w] of Object.entries(DATA.views))
    if (other !== name && w.kind === want && w.text === v.text && w.seed === v.seed && w.frames === v.frames) return other;
  return null;
}

async function select(name) {
  if (!(name in DATA.clips)) return;
  state.name = name;
  for (const tr of document.querySelectorAll("#table tbody tr")) tr.classList.toggle("selected", tr.dataset.clip === name);
  const row = document.getElementById("row-" + name);
  if (row) row.scrollIntoView({ block: "nearest" });
  const clip = DATA.clips[name];
  $("clip-title").textContent = name + (DATA.views[name] && DATA.views[name].text ? ` - "${DATA.views[name].text}"` : "");
  $("clip-verdict").textContent = clip.verdict;
  $("clip-verdict").title = clip.verdict;
  for (const p of state.players) p.dispose();
  state.players = [];
  const stages = $("stages");
  stages.replaceChildren();
  const partner = partnerOf(name);
  $("pair-toggle").hidden = !partner;
  let names = [name];
  if (partner && $("side-by-side").checked) names = DATA.views[name].kind === "plain" ? [name, partner] : [partner, name];
  const clips = [];
  for (const n of names) if (DATA.views[n]) clips.push(await decodeView(DATA.views[n]));
  if (state.name !== name) return;  // another clip was chosen meanwhile
  if (!clips.length) {
    stages.append(el("div", { class: "stage" }, ""));
    stages.firstChild.append(el("div", { class: "nodata" },
      "no player data for this clip: the report was written without the page's data (audit it again)"));
    $("timeline").replaceChildren();
    $("traces").replaceChildren();
    return;
  }
  for (const c of clips) state.players.push(new Player(stages, c, clips.length > 1 ? `${c.view.kind}: ${c.view.name}` : ""));
  const bounds = planBounds(clips);
  for (const p of state.players) {  // sized once all views are on screen (a second view narrows the first)
    p.linked = state.players.filter((q) => q !== p);
    p.resize();
    p.frameCamera(bounds);
  }
  state.frames = Math.max(...clips.map((c) => c.view.frames));
  state.fps = clips[0].view.fps;
  $("slider").max = String(state.frames - 1);
  buildTimeline(clips, state.frames);
  buildTraces(clips, state.frames);
  const firstMark = Object.values(clips[0].view.marks).flat()[0];
  setFrame(firstMark ? firstMark[0] : 0);
}

function setFrame(t) {
  t = Math.max(0, Math.min(state.frames - 1, Math.round(t)));
  state.frame = t;
  for (const p of state.players) p.setFrame(t);
  $("slider").value = String(t);
  $("frame-label").textContent = `frame ${t} / ${state.frames - 1}  ${(t / (state.fps || 30)).toFixed(2)} s`;
  const x = xOf(t, state.frames);
  for (const line of document.querySelectorAll("svg .now")) { line.setAttribute("x1", x); line.setAttribute("x2", x); }
}

function tick(now) {
  if (!state.playing) return;
  const dt = (now - state.last) / 1000;
  state.last = now;
  state.carry += dt * (state.fps || 30) * Number($("speed").value);
  if (state.carry >= 1) {
    const step = Math.floor(state.carry);
    state.carry -= step;
    setFrame((state.frame + step) % state.frames);
  }
  requestAnimationFrame(tick);
}

function play(on) {
  state.playing = on;
  $("play").innerHTML = on ? "&#10074;&#10074; pause" : "&#9654; play";
  if (on) { state.last = performance.now(); state.carry = 0; requestAnimationFrame(tick); }
}

function fromHash() {
  const match = /clip=([^&]+)/.exec(location.hash);
  return match ? decodeURIComponent(match[1]) : null;
}

function start() {
  buildHeader();
  buildTable();
  $("legend").innerHTML = `<i style="background:${PERSON_COLORS[0]}"></i>person 1<i style="background:${PERSON_COLORS[1]}"></i>person 2` +
    `<i style="background:${FOOT}"></i>foot bearing weight<i style="background:${TOUCH}"></i>touching` +
    `<i style="background:${BAD}"></i>penetrating (and contact points); drag to turn the view, wheel to zoom`;
  $("slider").addEventListener("input", (e) => { play(false); setFrame(Number(e.target.value)); });
  $("play").addEventListener("click", () => play(!state.playing));
  $("side-by-side").addEventListener("change", () => select(state.name));
  document.addEventListener("keydown", (e) => {
    if (e.target.tagName === "INPUT" || e.target.tagName === "SELECT") return;
    if (e.code === "Space") { e.preventDefault(); play(!state.playing); }
    if (e.code === "ArrowRight") setFrame(state.frame + 1);
    if (e.code === "ArrowLeft") setFrame(state.frame - 1);
  });
  window.addEventListener("hashchange", () => { const n = fromHash(); if (n) select(n); });
  window.addEventListener("resize", () => { for (const p of state.players) p.resize(); });
  const names = Object.keys(DATA.clips);
  const first = fromHash() || names.find((n) => DATA.clips[n].flags.length && DATA.views[n]) ||
    names.find((n) => DATA.views[n]) || names[0];
  if (first) select(first).then(() => { document.body.dataset.ready = "1"; });
  else document.body.dataset.ready = "1";
}

start();
