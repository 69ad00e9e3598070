// The cambio viewer page: draws what the viewer node sends over /ws and sends looks back.
"use strict";

const JOINT_COLORS = ["#58a6ff", "#f778ba", "#e3b341", "#7ee787", "#ff7b72"];
const EYE_COLORS = { left: "#58a6ff", right: "#ff7b72" };
const DEG = 180 / Math.PI;
const FRAME_IMAGES = {
  left: 'img[data-camera="left"]', right: 'img[data-camera="right"]',
  overview: 'img[data-camera="overview"]', left_depth: "#depth-left",
  right_depth: "#depth-right", fovea: "#fovea", saliency: "#saliency",
};

const viewer = {
  socket: null,
  historyS: 10,
  frames: {},          // channel -> frames drawn
  marks: {},           // camera -> {width, height, center, fixation}
  joints: [],          // [t, positions[]]
  jointNames: [],
  errors: [],          // [t, left, right]
  outcomes: {},        // request id -> last outcome
  errorCount: 0,       // errors shown so far
  lastClickAt: null,   // performance.now() of the last click on a camera view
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
  hello(msg) { viewer.historyS = msg.history_s; },
  gaze(msg) {
    showGaze(msg);
    const e = msg.eye_error || {};
    pushRolling(viewer.errors, [msg.t, e.left, e.right], msg.t);
  },
  joints(msg) {
    viewer.jointNames = msg.name;
    pushRolling(viewer.joints, [msg.t, msg.position], msg.t);
  },
  marks(msg) {
    viewer.marks = msg.cameras;
    document.querySelectorAll("img[data-camera]").forEach(drawMarks);
  },
  recognition(msg) {
    $("#recognition").textContent = `${msg.label} (activation ${fmt(msg.activation)}, ` +
      `${msg.learned ? "learned" : "recognized"}${msg.object ? `, looking at ${msg.object}` : ""})`;
  },
  scene(msg) { fillObjects(msg.objects.concat(msg.avatars || [])); },
  nodes(msg) {
    $("#nodes tbody").replaceChildren(...msg.nodes.map((n) => row([n.name, n.type, n.pid,
      n.heartbeat_age_s === null || n.heartbeat_age_s === undefined ? n.state
        : `${n.state} (${fmt(n.heartbeat_age_s, 1)} s)`])));
  },
  params(msg) { showParams(msg.params); },
  param(msg) { const el = $(`#param-${msg.name}`); if (el) el.value = msg.value; },
  outcome(msg) { showOutcome(msg); },
  error(msg) { showError(msg.message); },
};

function onMessage(msg) {
  const handler = handlers[msg.type];
  if (handler) handler(msg);
}

function pushRolling(list, sample, now) {
  list.push(sample);
  while (list.length && list[0][0] < now - viewer.historyS) list.shift();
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

function showGaze(g) {
  const point = (p) => (p ? `[${p.map((v) => fmt(v, 3)).join(", ")}] m` : "–");
  const e = g.eye_error || {};
  const rows = [
    ["phase", g.phase + (g.reason ? ` (${g.reason})` : "")],
    ["request", g.request_id],
    ["object", g.object || "–"],
    ["target", point(g.target)],
    ["fixation", point(g.fixation)],
    ["eye error", `left ${fmt(e.left * DEG)}°, right ${fmt(e.right * DEG)}°`],
    ["vergence", `${fmt(g.vergence * DEG)}°`],
    ["version", `${fmt(g.version * DEG)}°`],
    ["tilt", `${fmt(g.tilt * DEG)}°`],
  ];
  const body = $("#gaze tbody");
  body.replaceChildren(...rows.map(row));
  body.dataset.phase = g.phase;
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
      label.textContent = `${name.replace("_", " ")} `;
      select = document.createElement("select");
      select.id = `param-${name}`;
      select.onchange = () => send({ op: "set_param", name, value: select.value });
      label.appendChild(select);
      box.appendChild(label);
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
    li.innerHTML = '<span class="what"></span>: <span class="phase"></span> <span class="why"></span>';
    li.querySelector(".what").textContent = msg.text;
    list.prepend(li);
    while (list.children.length > 20) list.lastElementChild.remove();
  }
  li.dataset.phase = msg.phase;
  li.dataset.final = msg.final;
  li.querySelector(".phase").textContent = msg.phase.replace("_", " ");
  const where = msg.fixation ? ` at [${msg.fixation.map((v) => fmt(v, 3)).join(", ")}] m` : "";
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

function plot(canvas, samples, series, colors, range) {
  const ctx = canvas.getContext("2d");
  const w = canvas.width, h = canvas.height;
  ctx.clearRect(0, 0, w, h);
  if (!samples.length) return;
  const t1 = samples[samples.length - 1][0], t0 = t1 - viewer.historyS;
  let [lo, hi] = range;
  for (const s of samples) for (const v of series(s)) {
    if (v !== null && v !== undefined) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  }
  const x = (t) => ((t - t0) / (t1 - t0)) * w;
  const y = (v) => h - 4 - ((v - lo) / (hi - lo || 1)) * (h - 8);
  ctx.strokeStyle = "#30363d";
  ctx.beginPath(); ctx.moveTo(0, y(0)); ctx.lineTo(w, y(0)); ctx.stroke();
  ctx.fillStyle = "#7d8894";
  ctx.fillText(`${fmt(hi, 1)}`, 2, 10);
  ctx.fillText(`${fmt(lo, 1)}`, 2, h - 2);
  colors.forEach((color, k) => {
    ctx.strokeStyle = color;
    ctx.beginPath();
    let started = false;
    for (const s of samples) {
      const v = series(s)[k];
      if (v === null || v === undefined) { started = false; continue; }
      if (started) ctx.lineTo(x(s[0]), y(v)); else ctx.moveTo(x(s[0]), y(v));
      started = true;
    }
    ctx.stroke();
  });
  return { lo, hi };
}

function drawPlots() {
  plot($("#joints-plot"), viewer.joints, (s) => s[1].map((v) => v * DEG), JOINT_COLORS, [-5, 5]);
  const canvas = $("#joints-plot"), jctx = canvas.getContext("2d");
  viewer.jointNames.forEach((name, k) => {
    jctx.fillStyle = JOINT_COLORS[k % JOINT_COLORS.length];
    jctx.fillText(name, 36 + (k * (canvas.width - 36)) / viewer.jointNames.length, 10);
  });
  plot($("#error-plot"), viewer.errors,
    (s) => [s[1], s[2]].map((v) => (v === null || v === undefined ? v : v * DEG)),
    [EYE_COLORS.left, EYE_COLORS.right], [0, 1]);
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
setInterval(drawPlots, 100);
connect();
