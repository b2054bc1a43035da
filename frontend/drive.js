// SMIL Studio: the drive view. Camera stream, teleop (gamepad, on-screen stick, keyboard),
// task buttons, recording, HUD. Shared helpers (api, say, $) are in common.js.
"use strict";

const SEND_HZ = 30;
const HEADER_BYTES = 24;

// ---- camera -------------------------------------------------------------------------
const camera = { frames: 0, lastSeq: 0, fps: 0, latencyMs: null, windowStart: performance.now() };

function connectCamera() {
  const ws = new WebSocket(wsUrl("/ws/camera"));
  ws.binaryType = "arraybuffer";
  const canvas = $("video");
  const ctx = canvas.getContext("2d");
  let busy = false;
  ws.onmessage = async (ev) => {
    const view = new DataView(ev.data);
    const seq = Number(view.getBigUint64(0, true));
    const captureNs = view.getBigUint64(8, true);
    camera.latencyMs = Date.now() - Number(captureNs / 1000000n);
    camera.lastSeq = seq;
    camera.frames += 1;
    if (busy) return; // still drawing the previous frame: skip this one
    busy = true;
    try {
      const bitmap = await createImageBitmap(new Blob([ev.data.slice(HEADER_BYTES)], { type: "image/jpeg" }));
      if (canvas.width !== bitmap.width) { canvas.width = bitmap.width; canvas.height = bitmap.height; }
      ctx.drawImage(bitmap, 0, 0);
      bitmap.close();
    } finally { busy = false; }
  };
  ws.onclose = () => setTimeout(connectCamera, 1000);
}

setInterval(() => {
  const now = performance.now();
  camera.fps = (camera.frames * 1000) / (now - camera.windowStart);
  camera.frames = 0;
  camera.windowStart = now;
  $("hud-fps").textContent = camera.fps.toFixed(1);
  $("hud-lat").textContent = camera.latencyMs === null ? "–" : camera.latencyMs.toFixed(0);
}, 1000);

// ---- inputs -------------------------------------------------------------------------
const keys = new Set();
const stick = { steering: 0, throttle: 0, active: false };

function keyboardCommand() {
  const limit = parseFloat($("kbd-throttle").value) || 0.6;
  let s = 0, t = 0;
  if (keys.has("ArrowUp") || keys.has("w")) t += limit;
  if (keys.has("ArrowDown") || keys.has("s")) t -= limit;
  if (keys.has("ArrowLeft") || keys.has("a")) s += 0.5; // steering > 0 turns left
  if (keys.has("ArrowRight") || keys.has("d")) s -= 0.5;
  return { steering: s, throttle: t, active: s !== 0 || t !== 0 };
}

function gamepadCommand() {
  const pads = navigator.getGamepads ? navigator.getGamepads() : [];
  const pad = Array.from(pads).find((p) => p && p.connected);
  $("gp-name").textContent = pad ? pad.id : "no gamepad";
  if (!pad) return { steering: 0, throttle: 0, active: false };
  const dead = parseFloat($("gp-dead").value) || 0;
  const axis = (i) => {
    const v = pad.axes[parseInt(i, 10)] || 0;
    return Math.abs(v) < dead ? 0 : (v - Math.sign(v) * dead) / (1 - dead);
  };
  const s = -axis($("gp-steer").value); // stick right is +x on the pad, a right turn here
  const t = -axis($("gp-throttle").value); // stick up is -y on the pad
  return { steering: s, throttle: t, active: s !== 0 || t !== 0 };
}

function currentCommand() {
  for (const c of [gamepadCommand(), stick, keyboardCommand()]) {
    if (c.active) return { steering: clamp(c.steering), throttle: clamp(c.throttle) };
  }
  return { steering: 0, throttle: 0 };
}

const clamp = (v) => Math.max(-1, Math.min(1, v));

function setupJoystick() {
  if (!window.nipplejs) return;
  const manager = nipplejs.create({ zone: $("joystick"), mode: "static",
                                    position: { left: "50%", top: "50%" }, color: "#4fa3ff" });
  // nipplejs 1.x calls a handler with one event, {type, target, data}
  manager.on("move", (evt) => {
    const data = evt && evt.data;
    if (!data || !data.vector) return;
    stick.steering = -data.vector.x * Math.min(1, data.force);
    stick.throttle = data.vector.y * Math.min(1, data.force);
    stick.active = true;
  });
  manager.on("end", () => { stick.steering = 0; stick.throttle = 0; stick.active = false; });
}

// ---- teleop socket ----------------------------------------------------------------------
let teleop = null;
let youDrive = false;

function connectTeleop(takeOver = false) {
  teleop = new WebSocket(wsUrl("/ws/teleop", takeOver ? "&take_over=true" : ""));
  teleop.onopen = () => { $("conn").textContent = "online"; $("conn").classList.add("ok"); };
  teleop.onmessage = (ev) => {
    const msg = JSON.parse(ev.data);
    if (msg.type === "status") showStatus(msg);
    else if (msg.type === "error") say(msg.detail);
  };
  teleop.onclose = () => {
    $("conn").textContent = "offline"; $("conn").classList.remove("ok");
    setTimeout(() => connectTeleop(false), 1000);
  };
}

setInterval(() => {
  if (teleop && teleop.readyState === WebSocket.OPEN && youDrive) {
    teleop.send(JSON.stringify(currentCommand()));
  }
}, 1000 / SEND_HZ);

$("takeover").onclick = () => {
  if (teleop && teleop.readyState === WebSocket.OPEN) teleop.send(JSON.stringify({ take_over: true }));
};

// ---- status -----------------------------------------------------------------------------
let lastStatus = null;

function showStatus(s) {
  const driving = s.policy ? s.policy.checkpoint_id : null;  // a deploy from anywhere (a
  if (lastStatus && driving !== (lastStatus.policy ? lastStatus.policy.checkpoint_id : null) &&
      typeof refreshCheckpoints === "function") refreshCheckpoints();  // job, another page)
  lastStatus = s;
  youDrive = s.you_drive;
  clientId = s.client_id;
  setWatching(!youDrive);
  $("robot").textContent = `${s.robot.kind} robot on ${s.robot.map || s.robot.details?.port || "?"}`;
  $("driver").textContent = youDrive ? "you drive" : (s.driver ? "someone else drives" : "nobody drives");
  $("driver").classList.toggle("ok", youDrive);
  $("takeover").hidden = youDrive;
  $("hud-hz").textContent = s.loop.hz.toFixed(1);
  $("hud-p99").textContent = s.loop.period_p99_ms.toFixed(1);
  // behind: under 90 % of the target rate, or a p99 period half as long again as the target
  const slow = s.loop.hz < 0.9 * s.loop.target_hz;
  const jittery = s.loop.period_p99_ms > 1.5 * 1000 / s.loop.target_hz;
  $("hud-hz").classList.toggle("behind", slow);
  $("hud-p99").classList.toggle("behind", jittery);
  $("hud-hz").title = slow || jittery
    ? `the control loop is behind: ${s.loop.hz.toFixed(1)} of ${s.loop.target_hz} Hz, p99 period ${s.loop.period_p99_ms.toFixed(0)} ms` : "";
  $("loop-behind").hidden = !(slow || jittery);
  $("loop-behind").textContent = $("hud-hz").title;
  $("max-throttle").textContent = s.teleop.max_throttle;
  for (const b of document.querySelectorAll("#tasks button")) {
    b.classList.toggle("active", b.dataset.task === s.task);
    // a policy drives only the tasks it was trained on (the server refuses the others)
    const untrained = s.mode === "autonomous" && s.policy && !s.policy.tasks.includes(b.dataset.task);
    if (b.classList.contains("untrained") !== untrained && youDrive) {
      b.title = untrained ? `the policy ${s.policy.checkpoint_id} was not trained on this task` : "";
    }
    b.classList.toggle("untrained", !!untrained);
  }
  for (const b of document.querySelectorAll("#modes button")) b.classList.toggle("active", b.dataset.mode === s.mode);
  const rec = s.recording;
  $("record").classList.toggle("active", !!rec);
  $("record").textContent = rec ? "Stop recording (R)" : "Record (R)";
  $("rec-badge").hidden = !rec;
  $("estop").classList.toggle("active", !!s.estop);
  $("estop").innerHTML = s.estop ? "Release emergency stop" : "Emergency stop <kbd>Space</kbd>";
  showTakeover(s.takeover, s.teleop.takeover_hold_s);
  const failed = s.recording_error;
  const low = s.storage && s.storage.low;
  $("recording-error").hidden = !failed && !low;
  $("recording-error").textContent = failed ? `recording stopped: ${failed}` :
    (low ? `disk space low: ${((s.storage.free_bytes || 0) / 1e6).toFixed(0)} MB free` : "");
  const timer = rec && rec.time_limit_s ? ` · task time ${rec.task_time_s.toFixed(1)} / ${rec.time_limit_s.toFixed(0)} s` : "";
  $("recording").textContent = rec
    ? `recording ${rec.episode_id}: ${rec.frames} frames, ${rec.duration_s.toFixed(1)} s, ${rec.dropped} dropped${timer}`
    : "not recording";
  showLastEpisode(s.last_episode);
  const [x, y, yaw] = s.robot.pose;
  const rows = [
    ["task", `${s.task} (${s.task_index})`], ["mode", s.mode],
    ["pose", `${x.toFixed(2)}, ${y.toFixed(2)}, ${yaw.toFixed(2)}`],
    ["environment", s.robot.environment ?? "–"], ["collisions", s.robot.collisions],
    ...Object.entries(s.robot.details || {}),
    ["command", `${s.command.steering.toFixed(2)}, ${s.command.throttle.toFixed(2)}`],
    ["viewers", s.camera.viewers], ["stale frames", s.camera.stale_frames ?? 0],
    ["refused msgs", s.teleop.refused],
  ];
  for (const [name, sec] of Object.entries(s.loop.sections)) rows.push([name, `${sec.mean_ms.toFixed(2)} ms (p99 ${sec.p99_ms.toFixed(2)})`]);
  $("state").tBodies[0].innerHTML = rows.map(([k, v]) => `<tr><td>${esc(k)}</td><td>${esc(v)}</td></tr>`).join("");
  if (s.viser_url && !$("viser").src) { // through the app, with the token; never its own port
    const url = `${s.viser_url}?token=${encodeURIComponent(token)}&websocket=${encodeURIComponent(wsUrl("/viser/ws"))}`;
    $("viser").src = url; $("viser-link").href = url;
  }
}

// Autonomous mode: who drives this instant (the policy, or the driver who took over) and
// both commands side by side.
const commandText = (c) => (c ? `${c.steering.toFixed(2)}, ${c.throttle.toFixed(2)}` : "–");
function showTakeover(t, holdS) {
  $("who-drives").hidden = !t;
  if (document.activeElement !== $("takeover-hold")) $("takeover-hold").value = holdS;
  if (!t) return;
  $("who-drives").dataset.driver = t.driver;
  $("who-drives-name").textContent = t.driver === "person" ? "you drive (took over)" : "policy drives";
  $("interventions").textContent = t.interventions;
  $("hud-policy").textContent = commandText(t.policy);
  $("hud-person").textContent = commandText(t.person);
}
$("takeover-hold").onchange = (e) => {
  const v = parseFloat(e.target.value);
  api("PUT", "/api/teleop", { takeover_hold_s: v })
    .then((r) => say(`the policy takes back ${r.takeover_hold_s} s after you let go`)).catch(() => {});
};

// The recording that ended last: how (the task's own rule, or a person) and its outcome.
let lastEpisodeShown = null;
function showLastEpisode(last) {
  $("discard").disabled = !last || last.discarded;
  if (!last) return;
  const how = last.ended_by === "task" ? `ended by its task: ${last.outcome}${last.why ? ` (${last.why})` : ""}`
    : `stopped (${last.outcome})`;
  const text = `last episode ${last.episode_id}: ${how}, ${last.frames} frames, ${last.duration_s.toFixed(1)} s` +
    (last.discarded ? " · set aside" : "");
  $("last-episode").textContent = text;
  $("last-episode").dataset.outcome = last.outcome || "";
  if (lastEpisodeShown !== null && lastEpisodeShown !== last.episode_id + last.discarded) say(text);
  lastEpisodeShown = last.episode_id + last.discarded;
}

const discardLast = () => {
  const last = lastStatus && lastStatus.last_episode;
  if (!last || last.discarded) { say("no episode to discard"); return; }
  api("PATCH", `/api/episodes/${last.episode_id}`, { ops: [{ op: "delete" }] })
    .then(() => say(`${last.episode_id} set aside (restore it in Episodes)`)).catch(() => {});
};

// ---- buttons and keys ---------------------------------------------------------------------
const setTask = (task) => api("POST", "/api/task", { task }).catch(() => {});
const toggleRecord = () => {
  const recording = lastStatus && lastStatus.recording;
  api("POST", recording ? "/api/recording/stop" : "/api/recording/start", recording ? undefined : {})
    .then((r) => say(!recording ? `recording ${r.episode_id}`
      : r.discarded ? `${r.episode_id} set aside: shorter than the minimum (${r.frames} frames)`
        : `saved ${r.episode_id}: ${r.frames} frames`))
    .catch(() => {});
};

META.then((meta) => {  // a button per task (key 1 is the first) and per mode
  meta.tasks.forEach((task, i) => {
    const b = Object.assign(document.createElement("button"), { textContent: `${i + 1} ${titled(task)}` });
    b.dataset.task = task;
    b.dataset.driverOnly = "";
    b.onclick = () => setTask(task);
    $("tasks").append(b);
  });
  for (const mode of meta.modes) {
    const b = Object.assign(document.createElement("button"), { textContent: titled(mode) });
    b.dataset.mode = mode;
    b.dataset.driverOnly = "";
    b.onclick = () => api("POST", "/api/mode", { mode }).catch(() => {});
    $("modes").append(b);
  }
});
$("record").onclick = toggleRecord;
$("reset").onclick = () => api("POST", "/api/robot/reset", {}).catch(() => {});
$("discard").onclick = discardLast;
// a clicked button gives the keys back: Space is the emergency stop, never "press the
// button that has focus" (Record, after a recording was started with it)
document.addEventListener("click", (e) => { const b = e.target.closest && e.target.closest("button"); if (b) b.blur(); });
const setEstop = (engaged) => api("PUT", "/api/estop", { engaged }).catch(() => {});
$("estop").onclick = () => setEstop(!(lastStatus && lastStatus.estop));

const DRIVE_KEYS = new Set(["ArrowUp", "ArrowDown", "ArrowLeft", "ArrowRight", "w", "a", "s", "d"]);
window.addEventListener("keydown", (e) => {
  if (["INPUT", "SELECT", "TEXTAREA"].includes(e.target.tagName) && e.target.type !== "range") return;
  // Space stops the robot in every view, and only engages: release it by clicking
  if (e.key === " ") { if (!e.repeat) setEstop(true); e.preventDefault(); return; }
  if (currentView() !== "drive") return;
  const k = e.key.length === 1 ? e.key.toLowerCase() : e.key;
  if (DRIVE_KEYS.has(k)) { keys.add(k); e.preventDefault(); return; }
  if (e.repeat) return;
  if ((/^[1-9]$/.test(k) || k === "r" || k === "x") && lastStatus && !youDrive) { say(WATCHING_WHY); return; }
  if (/^[1-9]$/.test(k)) { // key N is the N-th task; a key pressed before the lists arrive waits for them
    META.then((meta) => { if (meta.tasks[Number(k) - 1]) setTask(meta.tasks[Number(k) - 1]); });
  }
  else if (k === "r") toggleRecord();
  else if (k === "x") discardLast();
});
window.addEventListener("keyup", (e) => keys.delete(e.key.length === 1 ? e.key.toLowerCase() : e.key));
window.addEventListener("blur", () => keys.clear());

setupJoystick();
connectCamera();
connectTeleop(false);
