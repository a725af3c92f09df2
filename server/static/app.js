// diffuseloco operator page: goals per robot, checkpoints, live telemetry over SSE: a 3D view
// (view3d.js) and plots (plots.js) per robot. No build step.
"use strict";

const GOAL_FIELDS = ["vx", "yaw_rate", "height"];
// model: GET /robot-model (the geoms the 3D view draws); names: checkpoint id -> name
const state = { checkpoint: null, robots: new Map(), model: null, names: new Map(), connectedOnce: false };

const $ = (sel, root = document) => root.querySelector(sel);

function say(text, ok = false) {
  const msg = $("#msg");
  msg.textContent = text;
  msg.className = ok ? "ok" : "";
}

function token() {
  return $("#token").value.trim();
}

async function api(method, path, body) {
  const headers = {};
  if (token()) headers["Authorization"] = "Bearer " + token();
  const init = { method, headers };
  if (body instanceof FormData) {
    init.body = body;
  } else if (body !== undefined) {
    headers["Content-Type"] = "application/json";
    init.body = JSON.stringify(body);
  }
  const resp = await fetch(path, init);
  let data = null;
  try { data = await resp.json(); } catch (_) { data = null; }
  if (!resp.ok) {
    const detail = data && data.detail ? JSON.stringify(data.detail) : resp.statusText;
    throw new Error(`${method} ${path}: ${resp.status} ${detail}`);
  }
  return data;
}

// Checkpoints -------------------------------------------------------------------------------

function setCheckpoint(cp) {
  state.checkpoint = cp && cp.name ? cp : null;
  $("#active-checkpoint").textContent = state.checkpoint
    ? `${cp.name} (${cp.checkpoint_id})` : "none";
  for (const robot of state.robots.values()) applyRanges(robot);
}

function trainedGaits(m) {
  if (Array.isArray(m.trained_gaits) && m.trained_gaits.length) return m.trained_gaits.join(", ");
  const experts = m.train_config && m.train_config.train && m.train_config.train.experts;
  return Array.isArray(experts) && experts.length ? experts.join(", ") : "not recorded";
}

async function loadCheckpoints() {
  const list = await api("GET", "/checkpoints");
  const body = $("#checkpoints tbody");
  body.replaceChildren();
  for (const cp of list) {
    state.names.set(cp.checkpoint_id, cp.name);
    const tr = document.createElement("tr");
    tr.dataset.name = cp.name;
    if (cp.active) tr.className = "active-row";
    const m = cp.metadata || {};
    const cells = m.invalid
      ? [[cp.name], [cp.checkpoint_id], [`invalid: ${m.invalid}`], [""], [""], [""], [""]]
      : [[cp.name], [cp.checkpoint_id], [m.sampler || ""], [String(m.sampling_steps ?? ""), "num"],
        [`${(cp.size_bytes / 1e6).toFixed(2)} MB`, "num"], [trainedGaits(m)], [`${m.history} / ${m.horizon}`, "num"]];
    for (const [text, cls] of cells) {
      const td = document.createElement("td");
      td.textContent = text;
      if (cls) td.className = cls;
      tr.appendChild(td);
    }
    const td = document.createElement("td");
    if (cp.active) {
      td.textContent = "active";
      td.className = "active";
    } else {
      const button = document.createElement("button");
      button.textContent = "activate";
      button.className = "activate";
      button.dataset.name = cp.name;
      button.addEventListener("click", () => activate(cp.name));
      td.appendChild(button);
    }
    tr.appendChild(td);
    body.appendChild(tr);
  }
}

async function activate(name) {
  try {
    const info = await api("POST", `/checkpoints/${encodeURIComponent(name)}/activate`);
    say(`activated ${info.name} (${info.checkpoint_id})`, true);
  } catch (err) {
    say(err.message);
  }
  await loadCheckpoints();
}

async function upload() {
  const file = $("#upload-file").files[0];
  if (!file) { say("choose a .onnx file first"); return; }
  const form = new FormData();
  form.append("file", file, file.name);
  try {
    const info = await api("POST", "/checkpoints", form);
    say(`uploaded ${info.name} (${info.checkpoint_id})`, true);
  } catch (err) {
    say(err.message);
  }
  await loadCheckpoints();
}

// Robots ------------------------------------------------------------------------------------

function ensureRobot(robotId) {
  let robot = state.robots.get(robotId);
  if (robot) return robot;
  const el = $("#robot-template").content.firstElementChild.cloneNode(true);
  el.dataset.robot = robotId;
  $(".robot-id", el).textContent = robotId;
  robot = {
    // editing: the fields moved here since they were last sent; a goal from elsewhere (another
    // tab, a reconnect) updates every other field, so the next send carries it along.
    id: robotId, el, sliders: {}, goal: null, timer: null, view: null, editing: new Set(),
    plots: new TelemetryPlots($("canvas.plots", el)),
  };
  for (const field of GOAL_FIELDS) {
    const row = document.createElement("div");
    const label = document.createElement("label");
    label.textContent = field;
    const input = document.createElement("input");
    input.type = "range";
    input.name = field;
    input.className = `goal-${field}`;
    const value = document.createElement("span");
    value.className = "value";
    input.addEventListener("input", () => {
      robot.editing.add(field);
      value.textContent = shown(input);
      scheduleGoal(robot);
    });
    input.addEventListener("change", () => sendGoal(robot));
    row.append(label, input, value);
    $(".sliders", el).appendChild(row);
    robot.sliders[field] = { input, value };
  }
  state.robots.set(robotId, robot);
  $("#robots").appendChild(el);
  applyRanges(robot);
  return robot;
}

// The slider's value with as many decimals as its step, so two values it can send never read alike.
function shown(input) {
  const step = parseFloat(input.step);
  const decimals = step > 0 ? Math.max(2, Math.ceil(-Math.log10(step) - 1e-9)) : 2;
  return (+input.value).toFixed(decimals);
}

function applyRanges(robot) {
  const cp = state.checkpoint;
  for (const field of GOAL_FIELDS) {
    const { input, value } = robot.sliders[field];
    const range = cp && cp.goal_ranges ? cp.goal_ranges[field] : [0, 0];
    input.min = range[0];
    input.max = range[1];
    const span = range[1] - range[0];
    // a power of ten, so round defaults such as 0.27 land exactly on the slider's grid
    input.step = span > 0 ? String(10 ** Math.floor(Math.log10(span / 100))) : "0.01";
    input.disabled = !cp;
    const current = robot.goal ? robot.goal[field] : cp && cp.default_goal ? cp.default_goal[field] : range[0];
    if (!robot.editing.has(field)) input.value = current;
    value.textContent = shown(input);
  }
}

function scheduleGoal(robot) {
  clearTimeout(robot.timer);
  robot.timer = setTimeout(() => sendGoal(robot), 150);
}

async function sendGoal(robot) {
  clearTimeout(robot.timer);
  const body = {};
  for (const field of GOAL_FIELDS) body[field] = parseFloat(robot.sliders[field].input.value);
  try {
    const goal = await api("PUT", `/robots/${encodeURIComponent(robot.id)}/goal`, body);
    robot.goal = goal;
    say(`goal #${goal.seq} sent to ${robot.id}`, true);
  } catch (err) {
    say(`${err.message} (not sent: the sliders show the last goal sent)`);
  } finally {
    // Fields moved again while the request was out stay as the operator left them.
    for (const field of GOAL_FIELDS) {
      if (parseFloat(robot.sliders[field].input.value) === body[field]) robot.editing.delete(field);
    }
    applyRanges(robot);
  }
}

function checkpointLabel(id) {
  if (!id) return "no checkpoint yet";
  return `checkpoint ${state.names.get(id) || "?"} (${id})`;
}

function onTelemetry(t) {
  const robot = ensureRobot(t.robot_id);
  const el = robot.el;
  const mode = $(".mode", el);
  mode.textContent = t.mode;
  mode.className = `mode mode-${t.mode}`;
  $(".latency", el).textContent = t.latency_ms < 0 ? "–" : t.latency_ms.toFixed(1);
  $(".measured-vx", el).textContent = t.base_lin_vel[0].toFixed(2);
  $(".measured-yaw", el).textContent = t.base_ang_vel[2].toFixed(2);
  $(".misses", el).textContent = t.deadline_misses;
  $(".tick", el).textContent = t.tick;
  $(".gait", el).textContent = t.gait || "–";
  // The goal the robot follows, which is not the last one sent when it restarted since (a robot
  // starts on its own default goal and the server never re-sends one unasked).
  const follows = $(".goal-in-force", el);
  follows.textContent = t.goal.map((v) => v.toFixed(2)).join(", ");
  const sent = robot.goal;
  follows.classList.toggle("differs", !!sent && GOAL_FIELDS.some((f, i) => Math.abs(sent[f] - t.goal[i]) > 1e-3));
  follows.title = follows.classList.contains("differs") ? "differs from the last goal sent" : "";
  const label = checkpointLabel(t.checkpoint_id);
  if (t.checkpoint_id && !state.names.has(t.checkpoint_id)) {
    state.names.set(t.checkpoint_id, "?");
    loadCheckpoints().catch((err) => say(err.message)); // a checkpoint this page has not listed
  }
  robot.plots.push(t, state.names.get(t.checkpoint_id) || t.checkpoint_id);
  if (!robot.view && state.model) robot.view = new RobotView($("canvas.view3d", el), state.model);
  if (robot.view) robot.view.update(t, label);
}

// Wiring ------------------------------------------------------------------------------------

async function loadStatus() {
  const status = await api("GET", "/status");
  $("#server-id").textContent = status.server_id;
  $("#ready").textContent = status.ready ? "ready" : `not ready: ${status.reasons.join(", ")}`;
  const active = status.active_checkpoint;
  setCheckpoint(active ? {
    name: active.name, checkpoint_id: active.checkpoint_id,
    goal_ranges: active.metadata.goal_ranges, default_goal: active.metadata.default_goal,
  } : null);
  for (const r of status.robots) {
    const robot = ensureRobot(r.robot_id);
    if (r.goal) { robot.goal = r.goal; applyRanges(robot); }
  }
}

function connectEvents() {
  const source = new EventSource("/events");
  source.addEventListener("hello", (e) => {
    const data = JSON.parse(e.data);
    $("#server-id").textContent = data.server_id;
    setCheckpoint(data.checkpoint);
    // A reconnect (server restart, network): goals and checkpoints may have changed meanwhile,
    // and events missed in the gap are not replayed, so read them again.
    if (state.connectedOnce) loadStatus().then(loadCheckpoints).catch((err) => say(err.message));
    state.connectedOnce = true;
    document.body.dataset.events = "connected";
  });
  source.addEventListener("telemetry", (e) => onTelemetry(JSON.parse(e.data)));
  source.addEventListener("goal", (e) => {
    const goal = JSON.parse(e.data);
    const robot = ensureRobot(goal.robot_id);
    robot.goal = goal;
    applyRanges(robot); // fields being moved here keep the operator's value
  });
  source.addEventListener("checkpoint", (e) => { setCheckpoint(JSON.parse(e.data)); loadCheckpoints(); });
  source.onerror = () => { document.body.dataset.events = "reconnecting"; };
}

function init() {
  const saved = sessionStorage.getItem("diffuseloco-token");
  if (saved) $("#token").value = saved;
  $("#token").addEventListener("change", () => sessionStorage.setItem("diffuseloco-token", token()));
  $("#upload").addEventListener("click", upload);
  $("#add-robot").addEventListener("click", () => {
    const id = $("#new-robot").value.trim();
    if (/^[A-Za-z0-9][A-Za-z0-9_.\-]{0,63}$/.test(id)) ensureRobot(id); else say("robot ids: letters, digits, _ . -");
  });
  const model = api("GET", "/robot-model").then((m) => { state.model = m; })
    .catch((err) => say(`no 3D view: ${err.message}`));
  loadStatus().then(loadCheckpoints).then(() => model)
    .catch((err) => say(err.message)).finally(connectEvents);
}

init();
