// doduo viewer: click a source pixel, see its match, candidate set and matching probability.
// Server mode asks /api/point per click; a static page (embedded #doduo-data) computes the same
// answers locally with the arithmetic of doduo/viewer/query.py. Coordinates: (x, y) pixels,
// pixel centres at integers (doduo.conventions).
"use strict";
(() => {
  const $ = (id) => document.getElementById(id);
  const PALETTE = ["#e6194b", "#3cb44b", "#4363d8", "#f58231", "#911eb4", "#42d4f4", "#f032e6", "#bfef45",
    "#469990", "#dcbeff", "#9a6324", "#fffac8", "#800000", "#aaffc3", "#808000", "#ffd8b1"];
  const INFERNO = [[0, 0, 4], [87, 16, 110], [188, 55, 84], [249, 142, 9], [252, 255, 164]];
  const clamp = (v, lo, hi) => Math.min(Math.max(v, lo), hi);

  // ---------------------------------------------------------------- grid arithmetic
  // round half to even, as grid_sample's nearest mode (std::nearbyint)
  function rint(v) {
    const r = Math.round(v);
    return Math.abs(v % 1) === 0.5 && r % 2 !== 0 ? r - 1 : r;
  }
  // grid_sample(align_corners=False) at grid coordinates (qx, qy) of channel c of g [C, h, w]
  function bilinear(g, h, w, c, qx, qy, border) {
    if (border) { qx = clamp(qx, 0, w - 1); qy = clamp(qy, 0, h - 1); }
    const x0 = Math.floor(qx), y0 = Math.floor(qy), ax = qx - x0, ay = qy - y0;
    let v = 0;
    for (let dy = 0; dy <= 1; dy++) {
      for (let dx = 0; dx <= 1; dx++) {
        const xi = x0 + dx, yi = y0 + dy;
        if (xi < 0 || yi < 0 || xi >= w || yi >= h) continue;
        v += (dx ? ax : 1 - ax) * (dy ? ay : 1 - ay) * g[c * h * w + yi * w + xi];
      }
    }
    return v;
  }
  function nearest(g, h, w, qx, qy) {  // border padding
    return g[rint(clamp(qy, 0, h - 1)) * w + rint(clamp(qx, 0, w - 1))];
  }
  function decode(d) {
    const bin = atob(d.data), u8 = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) u8[i] = bin.charCodeAt(i);
    const T = { float32: Float32Array, uint32: Uint32Array, uint16: Uint16Array, uint8: Uint8Array }[d.dtype];
    return new T(u8.buffer);
  }

  // ---------------------------------------------------------------- data sources
  class EmbeddedSource {
    constructor(data) {
      this.meta = data.meta;
      const a = data.arrays;
      this.fwd = decode(a.grid_fwd); this.bwd = decode(a.grid_bwd); this.conf = decode(a.confidence);
      this.cand = null;
      if (a.candidates) {
        const counts = decode(a.candidates.counts), offsets = new Uint32Array(counts.length + 1);
        for (let i = 0; i < counts.length; i++) offsets[i + 1] = offsets[i] + counts[i];
        this.cand = { offsets, cells: decode(a.candidates.cells), q: decode(a.candidates.prob_q), rowMax: decode(a.candidates.row_max) };
      }
    }
    async init() { return this.meta; }
    async point(x, y) {
      const m = this.meta, [H, W] = m.size, [h, w] = m.grid, [sx, sy] = m.stride, border = m.padding === "border";
      if (!(x >= -0.5 && x <= W - 0.5 && y >= -0.5 && y <= H - 0.5)) throw new Error(`point (${x}, ${y}) is outside the source image`);
      const qx = (x + 0.5) / sx - 0.5, qy = (y + 0.5) / sy - 0.5;
      const fx = bilinear(this.fwd, h, w, 0, qx, qy, border), fy = bilinear(this.fwd, h, w, 1, qx, qy, border);
      const tx = x + fx, ty = y + fy;
      const rx = (tx + 0.5) / sx - 0.5, ry = (ty + 0.5) / sy - 0.5;
      const bx = bilinear(this.bwd, h, w, 0, rx, ry, border), by = bilinear(this.bwd, h, w, 1, rx, ry, border);
      const cx = rint(clamp(qx, 0, w - 1)), cy = rint(clamp(qy, 0, h - 1)), cell = cy * w + cx;
      let candidates = null;
      if (this.cand) {
        const c = this.cand, o0 = c.offsets[cell], o1 = c.offsets[cell + 1], s = c.rowMax[cell] / 255;
        candidates = { cells: Array.from(c.cells.subarray(o0, o1)), prob: Array.from(c.q.subarray(o0, o1), (v) => v * s) };
      }
      return {
        source: [x, y], target: [tx, ty], confidence: clamp(nearest(this.conf, H, W, x, y), 0, 1),
        fb_error: Math.hypot(fx + bx, fy + by), cell: [cx, cy], candidates,
      };
    }
  }

  class ServerSource {
    async init() {
      const r = await fetch("api/meta");
      if (!r.ok) throw new Error(`api/meta answered ${r.status}`);
      this.meta = await r.json();
      return this.meta;
    }
    async point(x, y) {
      const r = await fetch(`api/point?x=${x}&y=${y}`);
      const j = await r.json();
      if (!r.ok) throw new Error(j.error || `api/point answered ${r.status}`);
      return j;
    }
  }

  // ---------------------------------------------------------------- state
  const embedded = $("doduo-data");
  const source = embedded ? new EmbeddedSource(JSON.parse(embedded.textContent)) : new ServerSource();
  const state = { meta: null, points: [], active: -1, hover: null, nextColor: 0, latencies: [] };
  const api = { ready: false, state, latencies: state.latencies, exportData, mode: embedded ? "static" : "server" };
  window.doduoViewer = api;

  function setStatus(text, error = false) {
    const s = $("status");
    s.textContent = text;
    s.classList.toggle("error", error);
  }
  const fmt = (v, d = 1) => Number(v).toFixed(d);
  const pct = (x, n) => `${((x + 0.5) / n) * 100}%`;

  function pixelAt(ev, stage) {
    const r = stage.getBoundingClientRect(), [H, W] = state.meta.size;
    const x = clamp(((ev.clientX - r.left) / r.width) * W - 0.5, -0.5, W - 0.5);
    const y = clamp(((ev.clientY - r.top) / r.height) * H - 0.5, -0.5, H - 0.5);
    return [Math.round(x * 100) / 100, Math.round(y * 100) / 100];
  }

  // ---------------------------------------------------------------- drawing
  function colormap(v) {
    const t = clamp(v, 0, 1) * (INFERNO.length - 1), i = Math.min(Math.floor(t), INFERNO.length - 2), f = t - i;
    return INFERNO[i].map((c, k) => Math.round(c + f * (INFERNO[i + 1][k] - c)));
  }
  function fitCanvas(canvas) {
    const r = canvas.getBoundingClientRect(), dpr = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(r.width * dpr)), h = Math.max(1, Math.round(r.height * dpr));
    if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
    const ctx = canvas.getContext("2d");
    ctx.clearRect(0, 0, w, h);
    return ctx;
  }
  function cellRect(canvas, cell) {  // canvas rectangle of grid cell index `cell`
    const [H, W] = state.meta.size, [, gw] = state.meta.grid, [sx, sy] = state.meta.stride;
    const col = cell % gw, row = Math.floor(cell / gw), kx = canvas.width / W, ky = canvas.height / H;
    return [col * sx * kx, row * sy * ky, sx * kx, sy * ky];
  }
  function shown() {
    if (state.hover) return { answer: state.hover, color: "#ffffff" };
    const p = state.points[state.active];
    return p ? { answer: p.answer, color: p.color } : null;
  }
  function drawTarget() {
    const canvas = $("dst-canvas"), ctx = fitCanvas(canvas), s = shown(), legend = $("target-legend");
    if (!s || !s.answer.candidates) {
      legend.textContent = state.meta.has_candidates ? "" : "this model has no semantic candidate set (dense matching)";
      return;
    }
    const c = s.answer.candidates, n = state.meta.grid[0] * state.meta.grid[1];
    const pmax = Math.max(...c.prob, 1e-12);
    if ($("show-candidates").checked) {
      ctx.fillStyle = "rgba(0, 0, 0, 0.5)";
      ctx.fillRect(0, 0, canvas.width, canvas.height);
      for (const cell of c.cells) ctx.clearRect(...cellRect(canvas, cell));
    }
    if ($("show-heatmap").checked) {
      c.cells.forEach((cell, i) => {
        const v = c.prob[i] / pmax, [r, g, b] = colormap(v);
        ctx.fillStyle = `rgba(${r}, ${g}, ${b}, ${0.25 + 0.6 * v})`;
        ctx.fillRect(...cellRect(canvas, cell));
      });
    }
    if ($("show-candidates").checked) {
      ctx.strokeStyle = s.color;
      ctx.lineWidth = Math.max(1, (window.devicePixelRatio || 1));
      for (const cell of c.cells) ctx.strokeRect(...cellRect(canvas, cell));
    }
    legend.textContent = `${c.cells.length} of ${n} target cells kept (${fmt((100 * c.cells.length) / n, 2)} %); ` +
      `brightest cell: probability ${fmt(pmax, 3)}`;
  }
  function drawSource() {
    const canvas = $("src-canvas"), ctx = fitCanvas(canvas), s = shown();
    if (!s || state.meta.stride[0] <= 1) return;
    const [cx, cy] = s.answer.cell;
    ctx.strokeStyle = s.color;
    ctx.lineWidth = Math.max(1, (window.devicePixelRatio || 1));
    ctx.strokeRect(...cellRect(canvas, cy * state.meta.grid[1] + cx));
  }
  function marker(parent, xy, color, cls, title) {
    const [H, W] = state.meta.size, m = document.createElement("div");
    m.className = `marker ${cls}`;
    m.style.left = pct(xy[0], W);
    m.style.top = pct(xy[1], H);
    m.style.borderColor = color;
    if (cls.includes("source") && !cls.includes("hover")) m.style.background = color;
    m.dataset.x = xy[0];
    m.dataset.y = xy[1];
    m.title = title;
    parent.appendChild(m);
  }
  function drawMarkers() {
    const sm = $("src-markers"), dm = $("dst-markers");
    sm.replaceChildren(); dm.replaceChildren();
    state.points.forEach((p, i) => {
      const a = p.answer, act = i === state.active ? " active" : "", t = `#${i + 1}: confidence ${fmt(a.confidence, 3)}`;
      marker(sm, a.source, p.color, `source${act}`, t);
      marker(dm, a.target, p.color, `target${act}`, t);
      dm.lastChild.id = `target-marker-${i}`;
      sm.lastChild.id = `source-marker-${i}`;
    });
    if (state.hover) {
      marker(sm, state.hover.source, "#fff", "source hover", "hover");
      marker(dm, state.hover.target, "#fff", "target hover", "hover");
    }
  }
  function drawInfo() {
    const s = shown(), dl = $("point-info");
    dl.replaceChildren();
    if (!s) return;
    const a = s.answer, rows = [
      ["source", `(${fmt(a.source[0], 2)}, ${fmt(a.source[1], 2)})`],
      ["target", `(${fmt(a.target[0], 2)}, ${fmt(a.target[1], 2)})`],
      ["confidence", fmt(a.confidence, 3)],
      ["fwd-bwd error", `${fmt(a.fb_error, 2)} px`],
      ["grid cell", `(${a.cell[0]}, ${a.cell[1]})`],
      ["candidates", a.candidates ? String(a.candidates.cells.length) : "—"],
    ];
    for (const [k, v] of rows) {
      const dt = document.createElement("dt"), dd = document.createElement("dd");
      dt.textContent = k; dd.textContent = v;
      dl.append(dt, dd);
    }
  }
  function drawTable() {
    const tb = document.querySelector("#points tbody");
    tb.replaceChildren();
    state.points.forEach((p, i) => {
      const tr = document.createElement("tr"), a = p.answer;
      if (i === state.active) tr.className = "active";
      const cells = ["", `${fmt(a.source[0])}, ${fmt(a.source[1])}`, `${fmt(a.target[0])}, ${fmt(a.target[1])}`, fmt(a.confidence, 3), ""];
      cells.forEach((text, k) => {
        const td = document.createElement("td");
        td.textContent = text;
        tr.appendChild(td);
      });
      const sw = document.createElement("span");
      sw.className = "swatch"; sw.style.background = p.color;
      tr.firstChild.appendChild(sw);
      const del = document.createElement("button");
      del.textContent = "×"; del.title = "remove";
      del.addEventListener("click", (ev) => { ev.stopPropagation(); removePoint(i); });
      tr.lastChild.appendChild(del);
      tr.addEventListener("click", () => { state.active = i; render(); });
      tb.appendChild(tr);
    });
  }
  function drawLayer() {
    const v = document.querySelector('input[name="layer"]:checked').value, img = $("src-layer"), m = state.meta;
    img.hidden = v === "none";
    if (v !== "none" && img.dataset.layer !== v) { img.src = m.layers[v]; img.dataset.layer = v; }
    img.style.opacity = $("layer-opacity").value;
    $("layer-legend").textContent = {
      none: "",
      flow: `hue = direction, saturation = magnitude (full at ${fmt(m.flow_max)} px)`,
      warped: "the target warped into the source frame with the flow (black: outside the target)",
      fb: `|forward + backward| flow at each source pixel: black 0 px, white ${fmt(m.fb_max)} px or more`,
      confidence: "probability that the pixel is visible in the target and its flow within 2 px: red 0, yellow 0.5, green 1",
    }[v];
  }
  function render() {
    drawMarkers(); drawTarget(); drawSource(); drawInfo(); drawTable();
  }

  // ---------------------------------------------------------------- interaction
  function removePoint(i) {
    state.points.splice(i, 1);
    state.active = Math.min(state.active, state.points.length - 1);
    render();
  }
  async function addPoint(x, y) {
    const t0 = performance.now();
    try {
      const answer = await source.point(x, y);
      state.points.push({ answer, color: PALETTE[state.nextColor++ % PALETTE.length] });
      state.active = state.points.length - 1;
      state.hover = null;
      render();
      const ms = performance.now() - t0;
      state.latencies.push(ms);
      setStatus(`answered in ${fmt(ms, 1)} ms`);
    } catch (err) {
      setStatus(String(err.message || err), true);
    }
  }
  let hoverBusy = false, hoverNext = null, hoverInside = false;
  async function hoverAt(xy) {  // one request in flight; the latest position wins
    hoverNext = xy;
    if (hoverBusy) return;
    hoverBusy = true;
    while (hoverNext) {
      const [x, y] = hoverNext;
      hoverNext = null;
      let answer = null;
      try { answer = await source.point(x, y); } catch (err) { answer = null; }
      state.hover = hoverInside ? answer : null;
      drawMarkers(); drawTarget(); drawSource(); drawInfo();
    }
    hoverBusy = false;
  }
  function exportData() {
    const m = state.meta;
    return {
      model: m.model, source_image: m.names.src, target_image: m.names.dst, size: m.size,
      convention: "(x, y) pixels, pixel centres at integers",
      points: state.points.map((p) => ({ source: p.answer.source, target: p.answer.target, confidence: p.answer.confidence, fb_error: p.answer.fb_error })),
    };
  }
  function download() {
    const blob = new Blob([JSON.stringify(exportData(), null, 2)], { type: "application/json" });
    const a = document.createElement("a");
    a.href = URL.createObjectURL(blob);
    a.download = "doduo_points.json";
    document.body.appendChild(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(a.href), 1000);
  }

  async function main() {
    const m = (state.meta = await source.init());
    $("src-name").textContent = m.names.src;
    $("dst-name").textContent = m.names.dst;
    $("summary").textContent = `${m.model} · ${m.size[1]}×${m.size[0]} px, network at ${m.working_size[1]}×${m.working_size[0]}, ` +
      `grid ${m.grid[1]}×${m.grid[0]} · ${api.mode}`;
    if (!m.has_candidates) for (const id of ["show-candidates", "show-heatmap"]) $(id).disabled = true;
    const loaded = (img) => new Promise((res) => { if (img.complete && img.naturalWidth) res(); else img.onload = res; });
    $("src-img").src = m.images.src;
    $("dst-img").src = m.images.dst;
    await Promise.all([loaded($("src-img")), loaded($("dst-img"))]);
    const stage = $("src-stage");
    stage.addEventListener("click", (ev) => addPoint(...pixelAt(ev, stage)));
    stage.addEventListener("mousemove", (ev) => {
      hoverInside = $("hover-preview").checked;
      if (hoverInside) hoverAt(pixelAt(ev, stage));
    });
    stage.addEventListener("mouseleave", () => { hoverInside = false; hoverNext = null; state.hover = null; render(); });
    for (const el of document.querySelectorAll('input[name="layer"]')) el.addEventListener("change", drawLayer);
    $("layer-opacity").addEventListener("input", drawLayer);
    for (const id of ["show-candidates", "show-heatmap"]) $(id).addEventListener("change", drawTarget);
    $("export").addEventListener("click", download);
    $("clear").addEventListener("click", () => { state.points = []; state.active = -1; render(); });
    new ResizeObserver(() => { drawTarget(); drawSource(); }).observe($("dst-stage"));
    drawLayer();
    render();
    setStatus("ready: click the source image");
    api.ready = true;
  }
  main().catch((err) => setStatus(`failed to start: ${err.message || err}`, true));
})();
