// geoloop console: plain JavaScript, no build step, nothing fetched but from geoloop itself.
"use strict";

const token = (window.crypto && crypto.randomUUID)
  ? crypto.randomUUID()
  : String(Math.random()).slice(2) + String(Date.now());
let state = null;
let images = [];
let drafts = {};        // camera -> [[x, y], ...] points of a region being drawn
let dragging = null;    // {camera, index} of a region vertex being moved
let framesVersion = -1;

const $ = (id) => document.getElementById(id);

function show(text, kind) {
  const box = $("message");
  box.textContent = text;
  box.className = kind || "";
}

async function api(path, body) {
  let response;
  try {
    response = await fetch(path, {
      method: "POST",
      headers: { "Content-Type": "application/json", "X-Console-Token": token },
      body: JSON.stringify(body || {}),
    });
  } catch (e) {
    show("the console does not answer: " + e, "error");
    return null;
  }
  const answer = await response.json().catch(() => ({ error: "an answer that is not JSON" }));
  if (!response.ok) {
    show(answer.error || ("refused: HTTP " + response.status), "error");
    return null;
  }
  return answer;
}

async function refreshState() {
  try {
    const response = await fetch("/api/state", { headers: { "X-Console-Token": token } });
    state = await response.json();
  } catch (e) {
    show("the console does not answer: " + e, "error");
    return;
  }
  render();
}

function fmt(value, digits) {
  if (value === null || value === undefined) return "-";
  if (typeof value === "number") return value.toFixed(digits === undefined ? 4 : digits);
  if (Array.isArray(value)) return value.map((v) => fmt(v, digits)).join(", ");
  return String(value);
}

function render() {
  if (!state) return;
  const cell = state.cell;
  $("cell").textContent = (cell.kind === "twin" ? "" : "real cell: ") + cell.name
    + (cell.robot ? " (" + cell.robot + ", speed override " + cell.speed_override + ")" : "")
    + (cell.error ? " - " + cell.error : "");
  const commander = $("commander");
  commander.textContent = {
    you: "you command this cell",
    another: "another browser commands: you watch",
    nobody: "nobody commands",
  }[state.commander];
  commander.className = state.commander;
  $("claim").hidden = state.commander === "you";
  document.querySelectorAll("button.stage").forEach((b) => { b.disabled = !!state.busy; });
  fillSelect($("path"), state.files, state.path);
  fillSelect($("strategy"), state.strategies, state.strategy);
  $("clicks").textContent = "start (" + fmt(state.start_px, 2) + ") px, direction ("
    + fmt(state.direction_px, 2) + ") px on camera 0; job " + state.job
    + "; done: " + (state.done || "nothing yet");
  buildCameras();
  if (state.frames_version !== framesVersion) loadFrames(state.frames_version);
  state.cameras.forEach((_, i) => draw(i));
  renderReport();
  if (state.last_stage && !state.busy) {
    const s = state.last_stage;
    $("stage-status").textContent = s.stage + (s.ok ? ": done" : ": failed: " + s.error);
    $("stage-status").dataset.stage = s.stage;
    $("stage-status").dataset.ok = s.ok;
  } else if (state.busy) {
    $("stage-status").textContent = state.busy + ": running";
  }
}

function fillSelect(select, values, current) {
  const wanted = values.join("\n");
  if (select.dataset.values !== wanted) {
    select.innerHTML = "";
    values.forEach((v) => {
      const option = document.createElement("option");
      option.value = v;
      option.textContent = v;
      select.appendChild(option);
    });
    select.dataset.values = wanted;
  }
  if (document.activeElement !== select) select.value = current;
}

function buildCameras() {
  const box = $("cameras");
  if (box.children.length === state.cameras.length) return;
  box.innerHTML = "";
  images = [];
  state.cameras.forEach((camera, i) => {
    const figure = document.createElement("figure");
    const canvas = document.createElement("canvas");
    canvas.id = "camera-" + i;
    canvas.width = camera.width_px;
    canvas.height = camera.height_px;
    canvas.addEventListener("pointerdown", (e) => pointerDown(i, e));
    canvas.addEventListener("pointermove", (e) => pointerMove(i, e));
    canvas.addEventListener("pointerup", (e) => pointerUp(i, e));
    const caption = document.createElement("figcaption");
    caption.innerHTML = "camera " + i
      + ' <button type="button" id="finish-region-' + i + '">Finish region</button>'
      + ' <button type="button" id="delete-region-' + i + '">Delete region</button>'
      + ' <span id="region-text-' + i + '"></span>';
    figure.appendChild(canvas);
    figure.appendChild(caption);
    box.appendChild(figure);
    images.push(new Image());
    $("finish-region-" + i).addEventListener("click", () => finishRegion(i));
    $("delete-region-" + i).addEventListener("click", () => deleteRegion(i));
  });
}

function loadFrames(version) {
  framesVersion = version;
  images.forEach((image, i) => {
    const next = new Image();
    next.onload = () => { images[i] = next; draw(i); };
    next.src = "/api/frame/" + i + ".png?v=" + version;
  });
}

// The ok messages are shown after the page's state is fetched again: what the page shows then
// is what the console holds (a click right after a message acts on the new state).

// Image pixels (u right, v down, the top-left pixel covering [0, 1) x [0, 1)) of an event.
function pixelOf(camera, e) {
  const canvas = $("camera-" + camera);
  const rect = canvas.getBoundingClientRect();
  return [
    (e.clientX - rect.left) * canvas.width / rect.width,
    (e.clientY - rect.top) * canvas.height / rect.height,
  ];
}

function mode() {
  return document.querySelector('input[name="mode"]:checked').value;
}

function regionOf(camera) {
  return state && state.cameras[camera] ? state.cameras[camera].region : null;
}

async function pointerDown(camera, e) {
  const [x, y] = pixelOf(camera, e);
  const m = mode();
  if (m === "start" || m === "direction") {
    if (await api("/api/click", { what: m, camera: camera, x: x, y: y })) {
      await refreshState();
      show(m + " set at (" + x.toFixed(2) + ", " + y.toFixed(2) + ") px", "ok");
    }
    return;
  }
  const region = regionOf(camera);
  if (region) {
    const index = region.findIndex((p) => Math.hypot(p[0] - x, p[1] - y) < 6);
    if (index >= 0) {
      dragging = { camera: camera, index: index, polygon: region.map((p) => p.slice()) };
      return;
    }
  }
  (drafts[camera] = drafts[camera] || []).push([x, y]);
  draw(camera);
}

function pointerMove(camera, e) {
  if (!dragging || dragging.camera !== camera) return;
  dragging.polygon[dragging.index] = pixelOf(camera, e);
  draw(camera);
}

async function pointerUp(camera, e) {
  if (!dragging || dragging.camera !== camera) return;
  const moved = dragging;
  dragging = null;
  moved.polygon[moved.index] = pixelOf(camera, e);
  const ok = await api("/api/region", { camera: camera, polygon: moved.polygon });
  await refreshState();
  if (ok) show("region of camera " + camera + " moved", "ok");
}

async function finishRegion(camera) {
  const points = drafts[camera] || [];
  const ok = await api("/api/region", { camera: camera, polygon: points });
  if (ok) drafts[camera] = [];
  await refreshState();
  if (ok) show("region of camera " + camera + " set (" + points.length + " points)", "ok");
}

async function deleteRegion(camera) {
  drafts[camera] = [];
  const ok = await api("/api/region", { camera: camera, polygon: null });
  await refreshState();
  if (ok) show("region of camera " + camera + " deleted", "ok");
}

function polyline(ctx, points, close) {
  if (!points || points.length === 0) return;
  ctx.beginPath();
  ctx.moveTo(points[0][0], points[0][1]);
  points.slice(1).forEach((p) => ctx.lineTo(p[0], p[1]));
  if (close) ctx.closePath();
  ctx.stroke();
}

function cross(ctx, p, size) {
  ctx.beginPath();
  ctx.moveTo(p[0] - size, p[1]); ctx.lineTo(p[0] + size, p[1]);
  ctx.moveTo(p[0], p[1] - size); ctx.lineTo(p[0], p[1] + size);
  ctx.stroke();
}

function draw(camera) {
  const canvas = $("camera-" + camera);
  if (!canvas || !state) return;
  const ctx = canvas.getContext("2d");
  const image = images[camera];
  ctx.fillStyle = "#333";
  ctx.fillRect(0, 0, canvas.width, canvas.height);
  if (image && image.complete && image.naturalWidth > 0) ctx.drawImage(image, 0, 0);
  const info = state.cameras[camera];
  const overlay = info.overlay || {};
  ctx.lineWidth = 1.5;
  (overlay.spots || []).forEach((s) => {
    ctx.strokeStyle = s[2] ? "#2e2" : "#888";
    ctx.beginPath(); ctx.arc(s[0], s[1], 4, 0, 2 * Math.PI); ctx.stroke();
  });
  ctx.strokeStyle = "#0cf";
  polyline(ctx, overlay.footprint, true);
  ctx.strokeStyle = "#f0f";
  polyline(ctx, overlay.path, true);
  // The stretches the self-check finds beyond the tolerance, over the path.
  ctx.strokeStyle = "#f22";
  ctx.lineWidth = 4;
  (overlay.unsupported || []).forEach((span) => polyline(ctx, span, false));
  ctx.lineWidth = 1.5;
  const region = dragging && dragging.camera === camera ? dragging.polygon : info.region;
  ctx.strokeStyle = "#fc0";
  polyline(ctx, region, true);
  (region || []).forEach((p) => ctx.strokeRect(p[0] - 3, p[1] - 3, 6, 6));
  ctx.setLineDash([4, 3]);
  polyline(ctx, drafts[camera], false);
  ctx.setLineDash([]);
  (drafts[camera] || []).forEach((p) => ctx.strokeRect(p[0] - 2, p[1] - 2, 4, 4));
  if (camera === 0) {
    ctx.strokeStyle = "#f33";
    cross(ctx, state.start_px, 7);
    ctx.strokeStyle = "#f90";
    cross(ctx, state.direction_px, 5);
  }
  if (overlay.start) {
    ctx.strokeStyle = "#fff";
    ctx.beginPath(); ctx.arc(overlay.start[0], overlay.start[1], 6, 0, 2 * Math.PI); ctx.stroke();
    if (overlay.direction) polyline(ctx, [overlay.start, overlay.direction], false);
  }
  const text = $("region-text-" + camera);
  if (text) {
    text.textContent = info.region ? "region: " + info.region.length + " points" : "no region";
    if (drafts[camera] && drafts[camera].length) text.textContent += ", drawing " + drafts[camera].length;
  }
}

function row(table, cells, id, value) {
  const tr = document.createElement("tr");
  if (id) tr.id = id;
  cells.forEach((c, i) => {
    const td = document.createElement(i === 0 ? "th" : "td");
    td.textContent = c;
    if (i > 0) td.className = "num";
    tr.appendChild(td);
  });
  if (value !== undefined) tr.dataset.value = JSON.stringify(value);
  table.appendChild(tr);
}

function renderReport() {
  const report = state.report;
  const table = $("report-table");
  table.innerHTML = "";
  row(table, ["step", "wall ms", "robot s"]);
  report.steps.forEach((s) => row(table, [s.step, fmt(s.wall_ms, 1), fmt(s.robot_s, 2)], "step-" + s.step, s));
  row(table, ["cycle time s", "", fmt(report.cycle_s, 2)], "report-cycle_s", report.cycle_s);
  row(table, ["view rms px", fmt(report.view_rms_px, 3)], "report-view_rms_px", report.view_rms_px);
  row(table, ["spots in regions", fmt(report.region_blobs, 0)], "report-region_blobs", report.region_blobs);
  row(table, ["spots used", fmt(report.spots_used, 0)], "report-spots_used", report.spots_used);
  row(table, ["fit", fmt(report.fit) + ", rms " + fmt(report.fit_rms_mm) + " mm"], "report-fit_rms_mm", report.fit_rms_mm);
  row(table, ["mapped closure gap mm", fmt(report.mapped_closure_gap_mm)], "report-mapped_closure_gap_mm", report.mapped_closure_gap_mm);
  row(table, ["trajectory waypoints", fmt(report.trajectory_waypoints, 0)], "report-trajectory_waypoints", report.trajectory_waypoints);
  row(table, ["predicted error", fmt(report.predicted)], "report-predicted", report.predicted);
  const metrics = $("metrics-table");
  metrics.innerHTML = "";
  if (!state.metrics) {
    row(metrics, [state.cell.kind === "twin" ? "run Execute to measure" : "a real cell has no ground truth"]);
    return;
  }
  const names = [
    ["closure_gap_mm", "closure gap mm"],
    ["trace_error_mm", "trace error mm"],
    ["start_error_mm", "start error mm"],
    ["placement_error_mm", "placement error mm"],
    ["placement_rms_mm", "placement rms mm"],
    ["heading_error_deg", "heading error deg"],
    ["max_height_error_mm", "max height error mm"],
    ["max_orientation_error_deg", "max orientation error deg"],
    ["side_errors_mm", "side errors mm"],
    ["turn_errors_deg", "turn errors deg"],
  ];
  names.forEach(([key, label]) => row(metrics, [label, fmt(state.metrics[key])], "metric-" + key, state.metrics[key]));
}

function logLine(text) {
  const item = document.createElement("li");
  item.textContent = text;
  const log = $("log");
  log.appendChild(item);
  while (log.children.length > 200) log.removeChild(log.firstChild);
  log.scrollTop = log.scrollHeight;
}

function onEvent(message) {
  let event;
  try { event = JSON.parse(message.data); } catch (e) { return; }
  const bar = $("bar");
  switch (event.kind) {
    case "stage":
      if (event.state === "started") {
        logLine(event.stage + ": started");
        $("stage-status").textContent = event.stage + ": running";
      } else {
        logLine(event.stage + (event.ok ? ": done" : ": failed: " + event.error));
        if (!event.ok) show(event.stage + " failed: " + event.error, "error");
        else show(event.stage + " done", "ok");
        refreshState();
      }
      break;
    case "step":
      if (event.state === "started") { bar.value = 0; logLine("  " + event.step); }
      else logLine("  " + event.step + " " + event.wall_ms.toFixed(0) + " ms");
      break;
    case "progress":
      bar.max = event.total; bar.value = event.done;
      break;
    case "frames":
    case "idle":
    case "cell":
      refreshState();
      break;
    case "message":
      if (event.error) show(event.error, "error");
      break;
  }
}

async function runStage(stage) {
  if (stage === "execute" && state && state.cell.kind === "real") {
    $("confirm-speed").textContent = state.cell.speed_override;
    $("confirm").hidden = false;
    return;
  }
  if (await api("/api/stage", { stage: stage })) await refreshState();
}

function wire() {
  $("claim").addEventListener("click", async () => {
    if (await api("/api/claim")) show("you command this cell", "ok");
    await refreshState();
  });
  document.querySelectorAll("button.stage").forEach((b) =>
    b.addEventListener("click", () => runStage(b.dataset.stage)));
  $("confirm-yes").addEventListener("click", async () => {
    $("confirm").hidden = true;
    if (await api("/api/stage", { stage: "execute", confirm: true })) await refreshState();
  });
  $("confirm-no").addEventListener("click", () => {
    $("confirm").hidden = true;
    show("execute cancelled: nothing moved", "ok");
  });
  $("refresh").addEventListener("click", () => api("/api/frames", { laser: $("laser").checked }));
  $("laser").addEventListener("change", () => api("/api/frames", { laser: $("laser").checked }));
  $("path").addEventListener("change", async (e) => {
    if (await api("/api/path", { file: e.target.value })) show("CAD path " + e.target.value, "ok");
    await refreshState();
  });
  $("strategy").addEventListener("change", async (e) => {
    if (await api("/api/strategy", { name: e.target.value })) show("strategy " + e.target.value, "ok");
    await refreshState();
  });
  $("save-job").addEventListener("click", async () => {
    const answer = await api("/api/job/save", { file: $("job-file").value });
    if (answer) show("written: " + answer.written.join(", "), "ok");
    await refreshState();
  });
  $("load-job").addEventListener("click", async () => {
    if (await api("/api/job/load", { file: $("job-file").value })) show("job " + $("job-file").value + " loaded", "ok");
    await refreshState();
  });
}

async function start() {
  wire();
  await api("/api/claim");
  await refreshState();
  const events = new EventSource("/api/events");
  events.onmessage = onEvent;
  setInterval(refreshState, 5000);
  document.body.dataset.ready = "true";
}

start();
