// spectropol scene viewer: layers on a canvas, a pixel's spectra and Stokes values.
// Plain JavaScript and canvas, no library, no network. Reads the JSON of #viewer-data.
// Query string (for links and tests): ?layer=<name>&click=<row>,<col>&click2=<row>,<col>
// (full-resolution product pixels; click2 is a shift-click: the comparison pixel B).
"use strict";

(function () {
  const payload = JSON.parse(document.getElementById("viewer-data").textContent);
  const meta = payload.meta;
  const H = meta.shape[0];
  const W = meta.shape[1];
  const [row0, step, nRows] = meta.data_rows;
  const [col0, , nCols] = meta.data_cols;
  const nBands = meta.wavelengths_nm.length;
  const nChan = meta.channels.length;
  const CURVE_COLOURS = { I: "#1f4fbf", U: "#d9730d", D: "#2a9d3a" };

  // float16 -> float32 through a 65536-entry table
  const F16 = new Float32Array(65536);
  for (let h = 0; h < 65536; h++) {
    const s = h & 0x8000 ? -1 : 1;
    const e = (h >> 10) & 0x1f;
    const f = h & 0x3ff;
    if (e === 0) F16[h] = s * Math.pow(2, -14) * (f / 1024);
    else if (e === 31) F16[h] = f ? NaN : s * Infinity;
    else F16[h] = s * Math.pow(2, e - 15) * (1 + f / 1024);
  }

  function decode(entry) {
    const bin = atob(entry.b64);
    const bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    const view = new DataView(bytes.buffer);
    const n = entry.dtype === "uint8" ? bytes.length : bytes.length / 2;
    const out = new Float32Array(n);
    if (entry.dtype === "uint8") {
      for (let i = 0; i < n; i++) out[i] = bytes[i];
    } else {
      for (let i = 0; i < n; i++) out[i] = F16[view.getUint16(2 * i, true)];
    }
    return out;
  }

  const arrays = {};
  for (const [name, entry] of Object.entries(payload.arrays)) arrays[name] = decode(entry);

  // --- layers ---------------------------------------------------------------------------
  const image = document.getElementById("image");
  const ctx = image.getContext("2d");
  // the canvas is at least 760 px wide so that markers stay sharp on small layers
  const zoom = Math.max(1, Math.ceil(760 / meta.display_shape[1]));
  image.width = meta.display_shape[1] * zoom;
  image.height = meta.display_shape[0] * zoom;
  const layers = {};
  const layerBox = document.getElementById("layers");
  let current = null;
  let loaded = 0;
  const params = new URLSearchParams(window.location.search);

  for (const layer of payload.layers) {
    const img = new Image();
    layers[layer.name] = img;
    const label = document.createElement("label");
    const radio = document.createElement("input");
    radio.type = "radio";
    radio.name = "layer";
    radio.value = layer.name;
    radio.id = "layer-" + layer.name;
    radio.addEventListener("change", () => showLayer(layer.name));
    label.appendChild(radio);
    label.appendChild(document.createTextNode(" " + layer.label));
    layerBox.appendChild(label);
    img.onload = () => {
      loaded += 1;
      if (loaded === payload.layers.length) start();
    };
    img.src = layer.src;
  }

  function showLayer(name) {
    if (!(name in layers)) name = "srgb";
    current = name;
    document.getElementById("layer-" + name).checked = true;
    drawImage();
  }

  // --- pixels ---------------------------------------------------------------------------
  const picks = { A: null, B: null };
  let hover = null;

  function sampleIndex(row, col) {
    const i = Math.min(nRows - 1, Math.max(0, Math.round((row - row0) / step)));
    const j = Math.min(nCols - 1, Math.max(0, Math.round((col - col0) / step)));
    return { i: i, j: j, row: row0 + i * step, col: col0 + j * step };
  }

  function pixelInfo(row, col) {
    const s = sampleIndex(row, col);
    const k = s.i * nCols + s.j;
    const curves = {};
    const bands = {};
    for (const src of meta.sources) {
      curves[src.label] = Array.from(arrays["refl_" + src.key].subarray(k * nBands, (k + 1) * nBands));
      const unc = meta.uncertainty && meta.uncertainty.curves[src.key];
      if (unc && meta.uncertainty.per_band) {
        bands[src.label] = Array.from(arrays[unc].subarray(k * nBands, (k + 1) * nBands));
      } else if (unc) {
        bands[src.label] = new Array(nBands).fill(arrays[unc][k]); // one value for every band
      }
    }
    const stokes = {};
    for (const name of ["S0", "S1", "S2"]) {
      stokes[name] = Array.from(arrays[name].subarray(k * nChan, (k + 1) * nChan));
    }
    stokes.DoLP = [];
    stokes.AoLP = [];
    for (let c = 0; c < nChan; c++) {
      const s0 = stokes.S0[c];
      const s1 = stokes.S1[c];
      const s2 = stokes.S2[c];
      const ok = Number.isFinite(s0) && s0 > meta.min_s0;
      stokes.DoLP.push(ok ? Math.hypot(s1, s2) / s0 : NaN);
      let a = (0.5 * Math.atan2(s2, s1) * 180) / Math.PI;
      if (a >= meta.aolp_range_deg[1]) a -= 180;
      stokes.AoLP.push(ok ? a : NaN);
    }
    const info = { row: s.row, col: s.col, curves: curves, bands: bands, stokes: stokes };
    if (arrays.fusion) {
      const f = arrays.fusion[k];
      info.fusion = meta.fusion_flags ? meta.fusion_flags[f] || String(f) : String(f);
    }
    if (arrays.confidence) info.confidence = arrays.confidence[k];
    return info;
  }

  function eventPixel(ev) {
    const rect = image.getBoundingClientRect();
    const col = Math.floor(((ev.clientX - rect.left) / rect.width) * W);
    const row = Math.floor(((ev.clientY - rect.top) / rect.height) * H);
    return [Math.min(H - 1, Math.max(0, row)), Math.min(W - 1, Math.max(0, col))];
  }

  image.addEventListener("mousemove", (ev) => {
    const [r, c] = eventPixel(ev);
    hover = pixelInfo(r, c);
    update();
  });
  image.addEventListener("mouseleave", () => {
    hover = null;
    update();
  });
  image.addEventListener("click", (ev) => {
    const [r, c] = eventPixel(ev);
    picks[ev.shiftKey ? "B" : "A"] = pixelInfo(r, c);
    update();
  });
  document.getElementById("clear").addEventListener("click", () => {
    picks.A = null;
    picks.B = null;
    update();
  });

  function clickAt(row, col, shift) {
    const rect = image.getBoundingClientRect();
    const ev = new MouseEvent("click", {
      bubbles: true,
      clientX: rect.left + ((col + 0.5) / W) * rect.width,
      clientY: rect.top + ((row + 0.5) / H) * rect.height,
      shiftKey: shift,
    });
    image.dispatchEvent(ev);
  }

  // --- drawing --------------------------------------------------------------------------
  function drawImage() {
    ctx.imageSmoothingEnabled = false;
    ctx.drawImage(layers[current], 0, 0, image.width, image.height);
    const sx = image.width / W;
    const sy = image.height / H;
    // marker sizes in canvas pixels that look the same whatever the canvas is scaled to
    const css = image.getBoundingClientRect().width || image.width;
    const u = image.width / css;
    for (const [name, p] of Object.entries(picks)) {
      if (!p) continue;
      const x = (p.col + 0.5) * sx;
      const y = (p.row + 0.5) * sy;
      ctx.strokeStyle = name === "A" ? "#ff2d2d" : "#2dd4ff";
      ctx.lineWidth = 2 * u;
      ctx.beginPath();
      ctx.arc(x, y, 7 * u, 0, 2 * Math.PI);
      ctx.moveTo(x - 12 * u, y);
      ctx.lineTo(x + 12 * u, y);
      ctx.moveTo(x, y - 12 * u);
      ctx.lineTo(x, y + 12 * u);
      ctx.stroke();
      ctx.fillStyle = ctx.strokeStyle;
      ctx.font = "bold " + Math.round(15 * u) + "px sans-serif";
      ctx.fillText(name, x + 9 * u, y - 9 * u);
    }
  }

  const plot = document.getElementById("plot");
  const pctx = plot.getContext("2d");

  function drawPlot() {
    const w = plot.width;
    const h = plot.height;
    const m = { l: 52, r: 12, t: 12, b: 40 };
    pctx.clearRect(0, 0, w, h);
    pctx.fillStyle = "#fff";
    pctx.fillRect(0, 0, w, h);
    const shown = [];
    if (hover) shown.push(["hover", hover]);
    if (picks.A) shown.push(["A", picks.A]);
    if (picks.B) shown.push(["B", picks.B]);
    let lo = 0;
    let hi = 0.2;
    for (const [, p] of shown) {
      for (const [label, c] of Object.entries(p.curves)) {
        const band = p.bands[label];
        c.forEach((v, k) => {
          if (!Number.isFinite(v)) return;
          const e = band && Number.isFinite(band[k]) ? band[k] : 0;
          hi = Math.max(hi, v + e);
          lo = Math.min(lo, v - e);
        });
      }
    }
    hi *= 1.08;
    const wl = meta.wavelengths_nm;
    const x = (nm) => m.l + ((nm - wl[0]) / (wl[wl.length - 1] - wl[0])) * (w - m.l - m.r);
    const y = (v) => h - m.b - ((v - lo) / (hi - lo)) * (h - m.t - m.b);
    pctx.strokeStyle = "#888";
    pctx.fillStyle = "#222";
    pctx.lineWidth = 1;
    pctx.font = "12px sans-serif";
    pctx.beginPath();
    pctx.moveTo(m.l, m.t);
    pctx.lineTo(m.l, h - m.b);
    pctx.lineTo(w - m.r, h - m.b);
    pctx.stroke();
    for (let nm = 400; nm <= wl[wl.length - 1]; nm += 50) {
      pctx.fillText(String(nm), x(nm) - 12, h - m.b + 16);
    }
    pctx.fillText("wavelength (nm)", w / 2 - 45, h - 6);
    const ticks = 5;
    for (let t = 0; t <= ticks; t++) {
      const v = lo + ((hi - lo) * t) / ticks;
      pctx.fillText(v.toFixed(2), 6, y(v) + 4);
      pctx.strokeStyle = "#eee";
      pctx.beginPath();
      pctx.moveTo(m.l + 1, y(v));
      pctx.lineTo(w - m.r, y(v));
      pctx.stroke();
    }
    for (const [who, p] of shown) {
      for (const src of meta.sources) {
        const c = p.curves[src.label];
        const band = p.bands[src.label];
        const colour = CURVE_COLOURS[src.key] || "#555";
        if (band) {
          pctx.globalAlpha = 0.18;
          pctx.fillStyle = colour;
          pctx.beginPath();
          wl.forEach((nm, k) => pctx.lineTo(x(nm), y(c[k] + band[k])));
          for (let k = wl.length - 1; k >= 0; k--) pctx.lineTo(x(wl[k]), y(c[k] - band[k]));
          pctx.closePath();
          pctx.fill();
          pctx.globalAlpha = 1;
        }
        pctx.strokeStyle = who === "hover" ? "#999" : colour;
        pctx.lineWidth = who === "hover" ? 1 : 2;
        pctx.setLineDash(who === "B" ? [6, 4] : []);
        pctx.beginPath();
        let pen = false;
        wl.forEach((nm, k) => {
          if (!Number.isFinite(c[k])) {
            pen = false;
            return;
          }
          if (pen) pctx.lineTo(x(nm), y(c[k]));
          else pctx.moveTo(x(nm), y(c[k]));
          pen = true;
        });
        pctx.stroke();
        pctx.setLineDash([]);
      }
    }
  }

  function fmt(v, digits) {
    return Number.isFinite(v) ? v.toFixed(digits) : "NaN";
  }

  function describe(name, p) {
    const box = document.getElementById("pixel-" + name);
    if (!p) {
      box.textContent = name === "A" ? "click a pixel" : "shift-click a second pixel to compare";
      return;
    }
    let html = "<b>" + name + "</b>: row " + p.row + ", col " + p.col;
    if (p.fusion !== undefined) html += ", fusion " + p.fusion;
    if (p.confidence !== undefined) html += ", confidence " + fmt(p.confidence, 2);
    html += '<table class="stokes" id="stokes-' + name + '"><tr><th></th>';
    for (const ch of meta.channels) html += "<th>" + ch + "</th>";
    html += "</tr>";
    for (const q of ["S0", "S1", "S2", "DoLP", "AoLP"]) {
      html += "<tr><th>" + q + (q === "AoLP" ? " (deg)" : "") + "</th>";
      p.stokes[q].forEach((v) => (html += "<td>" + fmt(v, q === "AoLP" ? 1 : 4) + "</td>"));
      html += "</tr>";
    }
    html += "</table>";
    box.innerHTML = html;
  }

  function legend() {
    const parts = meta.sources.map(
      (s) => '<span style="color:' + (CURVE_COLOURS[s.key] || "#555") + '">&#9644; ' + s.label + "</span>"
    );
    let text = parts.join(" &nbsp; ") + " &nbsp; A solid, B dashed, hover grey";
    if (meta.uncertainty) text += "; shaded: &plusmn; " + meta.uncertainty.variable;
    document.getElementById("legend").innerHTML = text;
  }

  function update() {
    drawImage();
    drawPlot();
    describe("A", picks.A);
    describe("B", picks.B);
    const sel = {};
    for (const [k, p] of Object.entries(picks)) if (p) sel[k] = p;
    document.getElementById("selection-json").textContent = JSON.stringify(sel);
  }

  function start() {
    legend();
    showLayer(params.get("layer") || "srgb");
    for (const [key, shift] of [["click", false], ["click2", true]]) {
      const v = params.get(key);
      if (!v) continue;
      const [r, c] = v.split(",").map(Number);
      if (Number.isFinite(r) && Number.isFinite(c)) clickAt(r, c, shift);
    }
    update();
    document.body.dataset.ready = "1";
  }
})();
