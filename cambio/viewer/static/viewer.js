// The cambio viewer page: draws what the viewer node sends over /ws and sends looks back.
"use strict";

const JOINT_COLORS = ["#58a6ff", "#f778ba", "#e3b341", "#7ee787", "#bc8cff", "#ff9e64"];
const EYE_SERIES = [  // the eye-error plot's lines: distinct colours, the right eye dashed too
  { name: "left eye", color: "#4cc9f0", dash: [] },
  { name: "right eye", color: "#ff9e3d", dash: [6, 4] },
];
const DEG = 180 / Math.PI;
const FRAME_IMAGES = {
  left: 'img[data-camera="left"]', right: 'img[data-camera="right"]',
  overview: 'img[data-camera="overview"]', left_depth: "#depth-left",
  right_depth: "#depth-right", fovea: "#fovea", saliency: "#saliency",
};

const viewer = {
  socket: null,
  historyS: 30,
  frames: {},          // channel -> frames drawn
  marks: {},           // camera -> {width, height, center, fixation}
  joints: [],          // [t, positions[]]
  jointNames: [],
  errors: [],          // [t, left, right]
  outcomes: {},        // request id -> last outcome
  plots: {},           // canvas id -> {area, labels}: where the traces and the labels are (CSS px)
  errorCount: 0,       // errors shown so far
  lastClickAt: null,   // performance.now() of the last click on a camera view
  agent: "",           // the agent shown ("": the main one), as the viewer node last said
};
window.cambioViewer = viewer;

function $(selector) { return document.querySelector(selector); }

function fmt(value, digits = 2) {
  return value === null || value === undefined ? "–" : Number(value).toFixed(digits);
}

function connect() {
  const socket = new WebSocket(`ws://${location.host}/ws`);
  socket.binaryType = "arraybuffer";
  viewer.socket = socket;
  socket.onopen = () => setConnection("open", "live");
  socket.onclose = () => {
    setConnection("closed", "disconnected: retrying…");
    setTimeout(connect, 1000);
  };
  socket.onmessage = (event) => {
    if (typeof event.data === "string") onMessage(JSON.parse(event.data));
    else onFrame(event.data);
  };
}

function setConnection(state, text) {
  const el = $("#connection");
  el.dataset.state = state;
  el.textContent = text;
}

function send(command) {
  if (!viewer.socket || viewer.socket.readyState !== WebSocket.OPEN) {
    showError("not connected to the viewer");
    return;
  }
  viewer.socket.send(JSON.stringify(command));
}

// A frame that arrives while its image is still decoding the previous one waits (only the
// newest is kept) instead of replacing it: replacing cancels the pending load, and a busy page
// that is always one frame behind would never finish drawing any.
const pendingFrames = {};  // channel -> the newest PNG not yet handed to its image

function onFrame(buffer) {
  const bytes = new Uint8Array(buffer);
  const n = bytes[0];
  const channel = String.fromCharCode(...bytes.subarray(1, 1 + n));
  const img = FRAME_IMAGES[channel] && $(FRAME_IMAGES[channel]);
  if (!img) return;
  const png = new Blob([bytes.subarray(1 + n)], { type: "image/png" });
  if (img.dataset.loading === "1") pendingFrames[channel] = png;
  else showFrame(img, channel, png);
}

function showFrame(img, channel, png) {
  const url = URL.createObjectURL(png);
  const old = img.dataset.url;
  const done = (drawn) => {
    if (old) URL.revokeObjectURL(old);
    img.dataset.loading = "0";
    if (drawn) {
      // the camera's pixels; naturalWidth reads 0 while the next frame loads
      img.dataset.width = img.naturalWidth;
      img.dataset.height = img.naturalHeight;
      viewer.frames[channel] = (viewer.frames[channel] || 0) + 1;
      img.dataset.frames = viewer.frames[channel];
      drawMarks(img);
    }
    const next = pendingFrames[channel];
    if (next) {
      delete pendingFrames[channel];
      showFrame(img, channel, next);
    }
  };
  img.onload = () => done(true);
  img.onerror = () => done(false);
  img.dataset.loading = "1";
  img.dataset.url = url;
  img.src = url;
}

const handlers = {
  hello(msg) {  // the first message: the plots' history, kept by the viewer node
    viewer.historyS = msg.history_s;
    viewer.joints = msg.joints || [];
    viewer.errors = msg.eye_errors || [];
    setJointNames(msg.joint_names || []);
    $("#requests").replaceChildren();  // the node's list, also after a reconnection
    (msg.requests || []).forEach(showOutcome);
  },
  gaze(msg) {
    showGaze(msg);
    const e = msg.eye_error || {};
    pushRolling(viewer.errors, [msg.t, e.left, e.right]);
  },
  joints(msg) {
    setJointNames(msg.name);
    pushRolling(viewer.joints, [msg.t, msg.position]);
  },
  marks(msg) {
    viewer.marks = msg.cameras;
    document.querySelectorAll("img[data-camera]").forEach(drawMarks);
  },
  recognition(msg) {
    $("#recognition").textContent = `${msg.label} (activation ${fmt(msg.activation)}, ` +
      `${msg.learned ? "learned" : "recognized"}${msg.object ? `, looking at ${msg.object}` : ""})`;
  },
  scene(msg) { fillObjects(msg.objects); },
  nodes(msg) {
    $("#nodes tbody").replaceChildren(...msg.nodes.map((n) => row([n.name, n.type, n.pid,
      n.heartbeat_age_s === null || n.heartbeat_age_s === undefined ? n.state
        : `${n.state} (${fmt(n.heartbeat_age_s, 1)} s)`])));
  },
  params(msg) { showParams(msg.params); },
  agents(msg) { fillAgents(msg.agents); },
  agent(msg) {
    viewer.agent = msg.name;
    $("#agent").value = msg.name;
  },
  param(msg) { const el = $(`#param-${msg.name}`); if (el) el.value = msg.value; },
  outcome(msg) { showOutcome(msg); },
  error(msg) { showError(msg.message); },
};

function onMessage(msg) {
  const handler = handlers[msg.type];
  if (handler) handler(msg);
}

function pushRolling(list, sample) {
  const now = sample[0];
  if (list.length && now <= list[list.length - 1][0]) return;  // already in the history
  list.push(sample);
  while (list.length && list[0][0] < now - viewer.historyS) list.shift();
}

function setJointNames(names) {
  if (names.join() === viewer.jointNames.join()) return;
  viewer.jointNames = names;
  showLegend($("#joints-legend"), names.map((name, k) => (
    { name, color: JOINT_COLORS[k % JOINT_COLORS.length], dash: [] })));
}

function showLegend(box, series) {
  box.replaceChildren(...series.map((s) => {
    const item = document.createElement("span");
    item.className = "item";
    const line = document.createElement("span");
    line.className = s.dash.length ? "line dashed" : "line";
    line.style.borderColor = s.color;
    item.append(line, s.name);
    return item;
  }));
}

function row(cells) {
  const tr = document.createElement("tr");
  for (const cell of cells) {
    const td = document.createElement("td");
    td.textContent = cell === null || cell === undefined ? "" : String(cell);
    tr.appendChild(td);
  }
  return tr;
}

function point(p) { return p ? `[${p.map((v) => fmt(v, 3)).join(", ")}] m` : "–"; }

function degrees(value) { return value === null || value === undefined ? "–" : `${fmt(value * DEG)}°`; }

function showGaze(g) {
  const e = g.eye_error || {};
  const asked = viewer.outcomes[g.request_id];
  const off = g.fixation_error_m;
  const cells = {
    phase: g.phase + (g.reason ? ` (${g.reason})` : ""),
    request: g.request_id ? `${g.request_id}${asked ? `: ${asked.text}` : ""}` : "none yet",
    object: g.object || "–",
    target: point(g.target),
    fixation: off === null || off === undefined ? "the eyes' axes do not meet"
      : `${fmt(off * 1000, 1)} mm from the target`,
    eye_error: `left ${degrees(e.left)}, right ${degrees(e.right)}`,
    vergence: degrees(g.vergence),
    version: degrees(g.version),
    tilt: degrees(g.tilt),
  };
  for (const [name, text] of Object.entries(cells)) {
    const td = $(`#gaze td[data-row="${name}"]`);
    td.textContent = text;
    td.title = text;
  }
  $("#gaze tbody").dataset.phase = g.phase;
}

function drawMarks(img) {
  const camera = img.dataset.camera;
  const mark = camera && viewer.marks[camera];
  if (!mark) return;
  const frame = img.parentElement;
  for (const kind of ["center", "fixation"]) {
    let el = frame.querySelector(`.mark.${kind}`);
    if (!el) {
      el = document.createElement("div");
      el.className = `mark ${kind}`;
      frame.appendChild(el);
    }
    const p = mark[kind];
    el.hidden = !p;
    if (p) {
      el.style.left = `${(100 * p[0]) / mark.width}%`;
      el.style.top = `${(100 * p[1]) / mark.height}%`;
    }
  }
  if (mark.sight) drawSight(frame, mark);
}

// each agent of a group's line of sight (overview): from its face to where it looks
function drawSight(frame, mark) {
  const ns = "http://www.w3.org/2000/svg";
  let svg = frame.querySelector("svg.sight");
  if (!svg) {
    svg = document.createElementNS(ns, "svg");
    svg.classList.add("sight");
    frame.appendChild(svg);
  }
  svg.setAttribute("viewBox", `0 0 ${mark.width} ${mark.height}`);
  svg.setAttribute("preserveAspectRatio", "none");
  svg.dataset.sceneStamp = mark.scene_stamp ?? "";
  const lines = mark.sight.map((s) => {
    const g = document.createElementNS(ns, "g");
    g.dataset.agent = s.name;
    const line = document.createElementNS(ns, "line");
    line.setAttribute("x1", s.from[0]);
    line.setAttribute("y1", s.from[1]);
    line.setAttribute("x2", s.to[0]);
    line.setAttribute("y2", s.to[1]);
    const end = document.createElementNS(ns, "circle");
    end.setAttribute("cx", s.to[0]);
    end.setAttribute("cy", s.to[1]);
    end.setAttribute("r", 4);
    const title = document.createElementNS(ns, "title");
    title.textContent = `${s.name} looks here`;
    g.append(line, end, title);
    return g;
  });
  svg.replaceChildren(...lines);
}

function onCameraClick(event) {
  const img = event.currentTarget;
  const rect = img.getBoundingClientRect();
  const width = Number(img.dataset.width), height = Number(img.dataset.height);
  if (!width || !height || !rect.width || !rect.height) {
    showError(`no image from the ${img.dataset.camera} camera yet`);
    return;
  }
  viewer.lastClickAt = performance.now();
  // the drawn box maps linearly onto the camera's pixels
  const u = ((event.clientX - rect.left) / rect.width) * width;
  const v = ((event.clientY - rect.top) / rect.height) * height;
  send({ op: "look", pixel: [u, v], camera: img.dataset.camera });
}

// a group's agents (cambio launch meeting agents:=true): the page shows one at a time
function fillAgents(names) {
  const select = $("#agent");
  const values = ["", ...names];
  if ([...select.options].map((o) => o.value).join() !== values.join()) {
    select.replaceChildren(new Option("agent (main)", ""), ...names.map((n) => new Option(n, n)));
  }
  select.value = viewer.agent;
  $("#agent-choice").hidden = names.length === 0;
}

function fillObjects(names) {
  const select = $("#object");
  const current = select.value;
  if ([...select.options].map((o) => o.value).join() === names.join()) return;
  select.replaceChildren(...names.map((name) => new Option(name, name)));
  if (names.includes(current)) select.value = current;
}

function showParams(params) {
  const box = $("#params");
  for (const [name, p] of Object.entries(params)) {
    let select = $(`#param-${name}`);
    if (!select) {
      const label = document.createElement("label");
      label.textContent = name.replace("_", " ");
      label.htmlFor = `param-${name}`;
      select = document.createElement("select");
      select.id = `param-${name}`;
      select.onchange = () => send({ op: "set_param", name, value: select.value });
      box.append(label, select);
    }
    if (select.options.length !== p.choices.length) {
      select.replaceChildren(...p.choices.map((c) => new Option(c, c)));
    }
    if (document.activeElement !== select) select.value = p.value;
  }
}

function showOutcome(msg) {
  const list = $("#requests");
  let li = list.querySelector(`li[data-request-id="${msg.request_id}"]`);
  if (!li) {
    li = document.createElement("li");
    li.dataset.requestId = msg.request_id;
    li.dataset.source = msg.source;
    li.innerHTML = '<span class="source"></span><span class="what"></span>: ' +
      '<span class="phase"></span> <span class="why"></span>';
    li.querySelector(".source").textContent = msg.source;
    li.querySelector(".what").textContent = msg.text;
    list.prepend(li);
    while (list.children.length > 20) list.lastElementChild.remove();
  }
  li.dataset.phase = msg.phase;
  li.dataset.final = msg.final;
  li.querySelector(".phase").textContent = msg.phase.replace("_", " ");
  const where = msg.target ? ` at ${point(msg.target)}` : "";
  li.querySelector(".why").textContent =
    (msg.object ? `on ${msg.object}` : "") + where + (msg.reason ? ` (${msg.reason})` : "");
  viewer.outcomes[msg.request_id] = { ...msg, at: performance.now() };
}

function showError(text) {
  const list = $("#errors");
  const li = document.createElement("li");
  li.className = "error";
  li.dataset.seq = ++viewer.errorCount;
  li.textContent = text;
  list.prepend(li);
  while (list.children.length > 5) list.lastElementChild.remove();
}

// Plots: traces inside an area with the value labels to its left and the time labels under
// it (seconds before the newest sample), so no label lies on a trace.
const PLOT_MARGIN = { left: 44, right: 8, top: 8, bottom: 20 };

function niceStep(span, count) {
  const raw = span / count, mag = 10 ** Math.floor(Math.log10(raw));
  return [1, 2, 5, 10].map((k) => k * mag).find((s) => s >= raw);
}

function sizeCanvas(canvas) {
  const w = canvas.clientWidth, h = canvas.clientHeight, dpr = window.devicePixelRatio || 1;
  if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
    canvas.width = Math.round(w * dpr);
    canvas.height = Math.round(h * dpr);
  }
  const ctx = canvas.getContext("2d");
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  return { ctx, w, h };
}

function plot(canvas, samples, series, styles, range) {
  const { ctx, w, h } = sizeCanvas(canvas);
  ctx.clearRect(0, 0, w, h);
  const area = { x: PLOT_MARGIN.left, y: PLOT_MARGIN.top,
    w: w - PLOT_MARGIN.left - PLOT_MARGIN.right, h: h - PLOT_MARGIN.top - PLOT_MARGIN.bottom };
  const labels = [];
  const t1 = samples.length ? samples[samples.length - 1][0] : 0, t0 = t1 - viewer.historyS;
  let [lo, hi] = range;
  for (const s of samples) for (const v of series(s)) {
    if (v !== null && v !== undefined) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  }
  const step = niceStep(hi - lo || 1, 4);
  lo = Math.floor(lo / step) * step;
  hi = Math.ceil(hi / step) * step;
  const x = (t) => area.x + ((t - t0) / (t1 - t0)) * area.w;
  const y = (v) => area.y + area.h - ((v - lo) / (hi - lo || 1)) * area.h;
  ctx.font = "11px system-ui, sans-serif";
  ctx.lineWidth = 1;
  const label = (text, lx, ly, align, baseline) => {
    ctx.fillStyle = "#8b96a2";
    ctx.textAlign = align;
    ctx.textBaseline = baseline;
    ctx.fillText(text, lx, ly);
    const width = ctx.measureText(text).width;
    const left = align === "right" ? lx - width : align === "center" ? lx - width / 2 : lx;
    const top = baseline === "middle" ? ly - 6 : ly;
    labels.push({ text, x: left, y: top, w: width, h: 12 });
  };
  for (let v = lo; v <= hi + step / 2; v += step) {
    ctx.strokeStyle = Math.abs(v) < step / 2 ? "#3d4550" : "#22282f";
    ctx.beginPath(); ctx.moveTo(area.x, y(v)); ctx.lineTo(area.x + area.w, y(v)); ctx.stroke();
    label(fmt(v, step < 1 ? 1 : 0), area.x - 5, y(v), "right", "middle");
  }
  const tStep = niceStep(viewer.historyS, 6);
  for (let ago = 0; ago <= viewer.historyS + 1e-9; ago += tStep) {
    const tx = x(t1 - ago);
    ctx.strokeStyle = "#22282f";
    ctx.beginPath(); ctx.moveTo(tx, area.y); ctx.lineTo(tx, area.y + area.h); ctx.stroke();
    const text = ago === 0 ? "0 s" : `−${fmt(ago, 0)}`;
    const align = ago === 0 ? "right" : tx - area.x < 12 ? "left" : "center";
    label(text, tx, area.y + area.h + 4, align, "top");
  }
  ctx.save();
  ctx.beginPath(); ctx.rect(area.x, area.y, area.w, area.h); ctx.clip();
  ctx.lineWidth = 1.5;
  styles.forEach((style, k) => {
    ctx.strokeStyle = style.color;
    ctx.setLineDash(style.dash);
    ctx.beginPath();
    let started = false;
    for (const s of samples) {
      const v = series(s)[k];
      if (v === null || v === undefined || s[0] < t0) { started = false; continue; }
      if (started) ctx.lineTo(x(s[0]), y(v)); else ctx.moveTo(x(s[0]), y(v));
      started = true;
    }
    ctx.stroke();
  });
  ctx.restore();
  viewer.plots[canvas.id] = { area, labels, lo, hi, span_s: viewer.historyS };
}

function drawPlots() {
  const styles = viewer.jointNames.map((name, k) => (
    { color: JOINT_COLORS[k % JOINT_COLORS.length], dash: [] }));
  plot($("#joints-plot"), viewer.joints, (s) => s[1].map((v) => v * DEG), styles, [-5, 5]);
  plot($("#error-plot"), viewer.errors,
    (s) => [s[1], s[2]].map((v) => (v === null || v === undefined ? v : v * DEG)),
    EYE_SERIES, [0, 1]);
}

document.querySelectorAll("img[data-camera]").forEach((img) => {
  img.addEventListener("click", onCameraClick);
});
$("#object-form").addEventListener("submit", (event) => {
  event.preventDefault();
  send({ op: "look", object: $("#object").value });
});
$("#world-form").addEventListener("submit", (event) => {
  event.preventDefault();
  const values = ["x", "y", "z"].map((k) => $(`#world-${k}`).value.trim());
  const numbers = values.map(Number);
  if (values.some((v) => v === "") || numbers.some((v) => !Number.isFinite(v))) {
    showError(`world point needs three numbers (m), got [${values.join(", ")}]`);
    return;
  }
  send({ op: "look", world: numbers });
});
$("#agent").addEventListener("change", (event) => {
  send({ op: "agent", name: event.target.value });
});
showLegend($("#error-legend"), EYE_SERIES);
setInterval(drawPlots, 100);
connect();
