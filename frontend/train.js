// SMIL Studio: the train & deploy view. The training form (variant, preset, epochs, which
// episodes) with what the selection holds; jobs with live curves from their events, log
// and cancel; checkpoints with metrics, upload, deploy, evaluate, roll back.
"use strict";

const jobsView = { selected: null, abort: null, chart: null, points: 0, logTimer: null };

META.then((meta) => {
  for (const t of meta.tasks) {
    const label = document.createElement("label");
    label.innerHTML = `<input type="checkbox" value="${esc(t)}" checked> ${esc(t)} `;
    $("t-tasks").append(label);
  }
  fillSelect($("t-variant"), meta.variants);
  fillSelect($("t-preset"), meta.presets);
  fillSelect($("t-backbone"), meta.backbones);
  fillSelect($("t-recipe"), Object.keys(meta.train_recipes));
  $("t-runs-on").value = meta.jobs_run_on;  // where this server runs jobs unless told
});

// the floors episodes were recorded on, all ticked: untick one to train without it
async function refreshFloors() {
  const floors = await api("GET", "/api/training/floors", undefined, { quiet: true }).catch(() => []);
  const known = new Set([...$("t-floors").querySelectorAll("input")].map((i) => i.value));
  for (const f of floors) {
    if (known.has(f.name)) continue;
    const label = document.createElement("label");
    label.innerHTML = `<input type="checkbox" value="${esc(f.name)}" checked> ${esc(f.name)} (${f.episodes}) `;
    $("t-floors").append(label);
  }
}

function selectionQuery() {
  const tasks = [...$("t-tasks").querySelectorAll("input:checked")].map((i) => i.value);
  const its = $("t-iterations").value.trim();
  const iterations = its && its !== "all" ? its.split(",").map((v) => parseInt(v, 10)).filter((v) => !Number.isNaN(v)) : null;
  const boxes = [...$("t-floors").querySelectorAll("input")];
  const ticked = boxes.filter((i) => i.checked).map((i) => i.value);
  const maps = ticked.length === boxes.length ? null : ticked; // null: every floor
  const corrections = $("t-corrections").checked;
  const correctionWindow = parseInt($("t-window").value, 10) || 0;
  return { tasks, iterations, maps, corrections, correctionWindow };
}

const askSelection = questions();

async function refreshSelection() {
  const newest = askSelection();
  const { tasks, iterations, maps, corrections, correctionWindow } = selectionQuery();
  const show = (text, frames, problems = [], trainFrames = frames) => {
    $("t-selection").innerHTML = text;
    $("t-selection").dataset.frames = frames;  // all used frames; and those the training split has
    $("t-selection").dataset.trainFrames = trainFrames;
    $("t-problems").innerHTML = problems.map((p) => `<li>${esc(p)}</li>`).join("");
  };
  if (!tasks.length) { show("no task ticked: nothing will be used", "0", ["pick at least one task"]); return; }
  if (maps && !maps.length) { show("no floor ticked: nothing will be used", "0", ["pick at least one floor"]); return; }
  const q = new URLSearchParams({ tasks: tasks.join(","), variant: $("t-variant").value || "smil",
                                  preset: $("t-preset").value || "cpu-quick" });
  if (iterations) q.set("dart_iterations", iterations.join(","));
  if (maps) q.set("maps", maps.join(","));
  q.set("corrections", corrections);
  q.set("correction_window", correctionWindow);
  const s = await api("GET", `/api/training/selection?${q}`, undefined, { quiet: true }).catch(() => null);
  if (!newest()) return;  // a newer change asked again
  if (!s) { show("—", ""); return; }
  // frames per task in the training and the validation split, as the job will split them
  const rows = tasks.map((t) => {
    const part = s.split[t] || { train: 0, val: 0 };
    return `<tr><td>${esc(titled(t))}</td><td>${part.train}</td><td>${part.val}</td></tr>`;
  }).join("");
  const train = Object.values(s.split).reduce((n, p) => n + p.train, 0);
  show(`${s.episodes} episodes, ${s.frames} frames will be used` +
       (s.corrections ? `, <span id="t-correction-frames">${s.corrections}</span> of them corrections` : "") +
       `<table class="grid" id="t-split"><thead><tr><th>task</th><th>training frames</th>` +
       `<th>validation frames</th></tr></thead><tbody>${rows}</tbody></table>`, String(s.frames),
       s.problems, String(train));
}

$("train-form").onchange = refreshSelection;

async function startTraining(deploy) {
  const { tasks, iterations, maps, corrections, correctionWindow } = selectionQuery();
  if (!tasks.length) { say("pick at least one task"); return; }
  if (maps && !maps.length) { say("pick at least one floor"); return; }
  if ($("t-selection").dataset.trainFrames === "0") {
    say("nothing to train on: no training frames in the selected episodes"); return;
  }
  const size = $("t-input-size").value.trim();
  const wh = size.match(/^(\d+)\s*x\s*(\d+)$/i);
  if (size && !wh) { say(`input size: expected WIDTHxHEIGHT such as 160x120, got ${size}`); return; }
  const body = { kind: "train", variant: $("t-variant").value, preset: $("t-preset").value, tasks, deploy };
  if ($("t-epochs").value) body.epochs = parseInt($("t-epochs").value, 10);
  if ($("t-backbone").value) body.backbone = $("t-backbone").value;
  if (wh) body.input_size = [parseInt(wh[1], 10), parseInt(wh[2], 10)];
  if ($("t-steer").value) body.steer_weight = parseFloat($("t-steer").value);
  if ($("t-flip").value) body.flip_tasks = $("t-flip").value === "all" ? (await META).tasks : [];
  if ($("t-ema").value) body.ema = parseFloat($("t-ema").value);
  if (iterations) body.dart_iterations = iterations;
  if (maps) body.maps = maps;
  Object.assign(body, { corrections, correction_window: correctionWindow,
                        correction_weight: parseFloat($("t-weight").value) || 1,
                        runs_on: $("t-runs-on").value, nproc: parseInt($("t-nproc").value, 10) || 1,
                        members: parseInt($("t-members").value, 10) || 1 });
  const job = await api("POST", "/api/jobs", body).catch(() => null);
  if (job) { say(`job ${job.id} ${job.status}${deploy ? "; it deploys when it ends well" : ""}`); refreshJobs(); showJob(job.id); }
}

// a recipe's training fields, or the preset's when none is chosen
$("t-recipe").onchange = async () => {
  const meta = await META;
  const r = meta.train_recipes[$("t-recipe").value] || {};
  $("t-epochs").value = r.epochs ?? "";
  $("t-members").value = r.members ?? 1;
  $("t-steer").value = r.steer_weight ?? "";
  const flips = r.flip_tasks?.length;  // undefined: the preset's (the traverse tasks)
  $("t-flip").value = flips === 0 ? "none" : flips === meta.tasks.length ? "all" : "";
  $("t-ema").value = r.ema ?? "";
};

$("t-train").onclick = () => startTraining(false);
$("t-train-deploy").onclick = () => startTraining(true);

// ---- jobs -----------------------------------------------------------------------------------
function resultText(j) {
  if (!j.result) return esc(j.error || "");
  if (j.kind === "train") return `val ${fmt(j.result.metrics.val_loss, 4)} · env ${fmt(j.result.metrics.env_accuracy, 2)}`;
  if (j.kind === "eval") return Object.entries(j.result.tasks).map(([t, r]) => `${titled(t)} ${(100 * r.success_rate).toFixed(0)}%`).join(" · ");
  if (j.kind === "dart_estimate") return `next ${j.result.next_iteration}: tr Σα ${fmt(j.result.trace_alpha, 5)}`;
  return "";
}

// where a job runs: here, on another server sharing the catalog, on the worker that
// claimed it, or waiting for a worker to
function runsOnText(j, here) {
  if (j.runs_on === "local") return !j.server || j.server === here ? "this machine" : `server ${esc(j.server)}`;
  return j.worker ? `worker ${esc(j.worker)}` : "a worker (waiting)";
}

async function refreshJobs() {
  const jobs = await api("GET", "/api/jobs", undefined, { quiet: true }).catch(() => []);
  const here = (await META.catch(() => ({}))).server;  // this server's name on its jobs
  $("jobs-table").tBodies[0].innerHTML = jobs.slice(0, 30).map((j) =>
    `<tr data-id="${esc(j.id)}" class="${j.id === jobsView.selected ? "selected" : ""}"><td>${esc(j.id)}</td><td>${j.kind}</td>` +
    `<td class="runs-on">${runsOnText(j, here)}</td>` +
    `<td class="status-${j.status}">${j.status}</td><td>${resultText(j)}</td><td>${deployText(j)}</td></tr>`).join("");
  for (const tr of $("jobs-table").tBodies[0].rows) tr.onclick = () => showJob(tr.dataset.id);
}

async function showJob(id) {
  if (jobsView.abort) jobsView.abort.abort();
  jobsView.abort = new AbortController();
  jobsView.selected = id;
  $("job-view").hidden = false;
  $("job-id").textContent = id;
  const job = await api("GET", `/api/jobs/${id}`);
  showJobStatus(job);
  const series = { step: [], train: [], val: [], env: [] };
  const chartData = () => [series.step, series.train, series.val, series.env];
  if (jobsView.chart) jobsView.chart.destroy();
  jobsView.chart = makeChart($("job-chart"), [
    { label: "train loss", color: "#4fa3ff" },
    { label: "val loss", color: "#ffb74d", points: true },
    { label: "env accuracy", color: "#81c784", scale: "acc", points: true }], chartData(), {
    height: 220, xLabel: "step", scales: { acc: { range: [0, 1] } },
    axes: [{ stroke: "#aaa", grid: { stroke: "#333" } }, { stroke: "#aaa", grid: { stroke: "#333" } },
           { scale: "acc", side: 1, stroke: "#81c784", grid: { show: false } }],
  });
  jobsView.points = 0;
  jobsView.run = null;
  $("job-chart").dataset.points = 0;
  $("job-speed").textContent = "";
  refreshLog(id);
  clearInterval(jobsView.logTimer);
  jobsView.logTimer = setInterval(() => refreshLog(id), 2000);
  const add = (step, train, val, env) => {
    series.step.push(step); series.train.push(train); series.val.push(val); series.env.push(env);
    jobsView.chart.setData(chartData());
    jobsView.points += 1;
    $("job-chart").dataset.points = jobsView.points;
  };
  followEvents(`/api/jobs/${id}/events`, (kind, ev) => {
    if (kind === "end") { showJobStatus(ev); clearInterval(jobsView.logTimer); refreshLog(id); refreshJobs(); refreshCheckpoints(); return; }
    if (ev.type === "start") jobsView.run = { steps: ev.steps, epochs: ev.epochs, t0: performance.now(), step0: 0 };
    else if (ev.type === "trial") {  // an evaluation: each trial as it ends
      $("job-speed").textContent = `trial ${ev.done} of ${ev.total} · ${ev.floor} · ${titled(ev.task)}: ` +
        (ev.success ? "success" : (ev.failure || "failed").replaceAll("_", " "));
      $("job-speed").dataset.trials = ev.done;
    }
    else if (ev.type === "step") {
      if (jobsView.run && !jobsView.run.seen) { jobsView.run = { ...jobsView.run, seen: true, t0: performance.now(), step0: ev.step }; }
      add(ev.step, ev.train_loss, null, null); showSpeed(ev);
    }
    else if (ev.type === "epoch") add(ev.step, ev.train_loss, ev.val_loss ?? null, ev.env_accuracy ?? null);
  }, jobsView.abort.signal).catch(() => {});
}

// where a training job is (epoch x of y, the time left), how fast it runs and how much of
// its time goes to making batches
function showSpeed(ev) {
  const run = jobsView.run;
  const parts = [`step ${ev.step}`];
  if (run && run.steps) {
    const elapsed = (performance.now() - run.t0) / 1000;
    const left = ev.step > run.step0 ? (elapsed / (ev.step - run.step0)) * (run.steps - ev.step) : null;
    parts.unshift(`epoch ${ev.epoch + 1} of ${run.epochs ?? "?"}`);
    parts[1] = `step ${ev.step} of ${run.steps}`;
    if (left != null) parts.push(`about ${left >= 90 ? `${Math.round(left / 60)} min` : `${Math.round(left)} s`} left`);
  }
  parts.push(`${fmt(ev.images_per_s, 0)} images/s`);
  if (ev.data_share != null) parts.push(`${fmt(100 * ev.data_share, 0)} % of the time making batches`);
  if (ev.lr != null) parts.push(`lr ${ev.lr}`);
  $("job-speed").textContent = parts.join(" · ");
}

function deployText(j) {
  if (!j.params.deploy) return "";
  if (!j.result || j.result.deployed === undefined) return "deploys";
  return j.result.deployed ? "deployed" : "not deployed";
}

// failures by reason, in words, one reason a line with its count (a list, not a nested
// table: the rows of the results table stay its own)
const failuresText = (failures) => {
  const rows = Object.entries(failures || {});
  if (!rows.length) return "none";
  return `<ul class="mini">${rows.map(([why, n]) => `<li>${esc(why.replaceAll("_", " "))}: <b>${n}</b></li>`).join("")}</ul>`;
};

function showJobStatus(job) {
  const deployError = job.result && job.result.deploy_error;
  $("job-status").textContent = job.status + (job.error ? `: ${job.error}` : "") +
    (deployError ? `; not deployed: ${deployError}` : (job.result && job.result.deployed ? "; deployed" : ""));
  if (deployError) say(`job ${job.id} trained, but was not deployed: ${deployError}`);
  $("job-status").className = `status-${job.status}`;
  $("job-what").textContent = job.kind === "eval" || job.kind === "dart_estimate"
    ? `checkpoint ${job.params.checkpoint_id}${job.params.map ? ` on ${job.params.map}` : ""}` : "";
  $("job-chart").hidden = job.kind !== "train";  // only training has a loss curve
  $("job-cancel").hidden = !["queued", "running"].includes(job.status);
  $("job-eval").hidden = !(job.kind === "eval" && job.result);
  if (job.kind === "eval" && job.result) {
    // pooled first, then each floor when there are several
    const floors = Object.entries(job.result.floors || {});
    const tables = [["all floors", job.result.tasks], ...(floors.length > 1 ? floors : [])];
    $("job-eval").querySelector("tbody").innerHTML = tables.map(([floor, tasks]) =>
      Object.entries(tasks).map(([t, r]) =>
        `<tr><td>${esc(floor)}</td><td>${t}</td><td>${(100 * r.success_rate).toFixed(0)}%</td>` +
        `<td>${r.ci95 ? `${(100 * r.ci95[0]).toFixed(0)}–${(100 * r.ci95[1]).toFixed(0)}%` : ""}</td><td>${r.trials}</td>` +
        `<td>${fmt(r.mean_duration_s, 1)} ± ${fmt(r.std_duration_s, 1)}</td><td>${failuresText(r.failures)}</td></tr>`).join("")).join("");
  }
}

async function refreshLog(id) {
  const text = await api("GET", `/api/jobs/${id}/log`, undefined, { quiet: true }).catch(() => "");
  $("job-log").textContent = text;
  $("job-log").scrollTop = $("job-log").scrollHeight;
}

$("job-cancel").onclick = () => jobsView.selected &&
  api("DELETE", `/api/jobs/${jobsView.selected}`).then(refreshJobs).catch(() => {});

// ---- checkpoints ----------------------------------------------------------------------------
async function refreshCheckpoints() {
  const list = await api("GET", "/api/checkpoints", undefined, { quiet: true }).catch(() => []);
  $("checkpoints-table").tBodies[0].innerHTML = list.map((c) => {
    const m = c.metrics || {};
    const created = new Date(c.created_at).toLocaleString([], { dateStyle: "short", timeStyle: "short" });
    const data = [m.episodes != null ? `${m.episodes} episodes` : null,
      m.train_frames != null ? `${m.train_frames + (m.val_frames || 0)} frames` : null,
      m.tasks ? m.tasks.split(",").map(titled).join(", ") : null].filter(Boolean).join(" · ");
    return `<tr data-id="${esc(c.id)}" class="${c.deployed ? "deployed" : ""}"><td>${esc(c.id)}</td>` +
      `<td>${esc(created)}</td><td>${c.variant}</td><td>${c.preset}</td><td>${esc(data)}</td><td>${m.epoch ?? ""}</td>` +
      `<td>${fmt(m.val_loss, 4)}</td><td>${fmt(m.baseline_val_loss, 4)}</td>` +
      `<td>${fmt(m.env_accuracy, 2)}</td><td>${m.steps ?? ""}</td><td>${c.source}</td>` +
      `<td><button class="deploy" data-driver-only ${c.deployed ? "disabled" : ""}>${c.deployed ? "Driving" : "Deploy"}</button> <button class="evaluate">Evaluate</button></td></tr>`;
  }).join("");
  for (const tr of $("checkpoints-table").tBodies[0].rows) {
    tr.querySelector(".deploy").onclick = () => api("POST", "/api/deploy", { checkpoint_id: tr.dataset.id })
      .then((r) => { say(`${r.policy.checkpoint_id} drives (autonomous)`); refreshCheckpoints(); }).catch(() => {});
    tr.querySelector(".evaluate").onclick = () => api("POST", "/api/jobs", {
      kind: "eval", checkpoint_id: tr.dataset.id, map: $("c-eval-map").value || "floor1",
      trials: parseInt($("c-eval-trials").value, 10) || 10,
    }).then((j) => { refreshJobs(); showJob(j.id); }).catch(() => {});
  }
}

$("c-rollback").onclick = () => api("POST", "/api/deploy/rollback", {})
  .then((r) => { say(`rolled back: ${r.policy.checkpoint_id} drives`); refreshCheckpoints(); }).catch(() => {});

$("c-upload").onchange = async () => {
  const file = $("c-upload").files[0];
  if (!file) return;
  const row = await api("POST", `/api/checkpoints?name=${encodeURIComponent(file.name.replace(/\.[^.]*$/, ""))}`,
                        file, { raw: true }).catch(() => null);
  if (row) say(`uploaded ${row.id} (${row.variant}, ${row.preset})`);
  $("c-upload").value = "";
  refreshCheckpoints();
};

// the deployed policy, from the status the drive view receives ten times a second
setInterval(() => {
  const p = typeof lastStatus !== "undefined" && lastStatus ? lastStatus.policy : null;
  const text = p ? `${p.checkpoint_id} (${p.variant}, ${p.inference_ms.toFixed(1)} ms)` : "none";
  $("c-driving").textContent = text;
  $("policy-badge").textContent = p ? `policy: ${p.checkpoint_id}` : "no policy deployed";
  $("policy-badge").classList.toggle("ok", !!p && lastStatus.mode === "autonomous");
  $("c-rollback").disabled = !(p && p.previous_id);
}, 500);

let trainTimer = null;
window.addEventListener(VIEW_CHANGED, (e) => {
  clearInterval(trainTimer);
  if (e.detail !== "train") return;
  // after the task boxes exist (META's first callback builds them)
  META.then(refreshFloors).then(refreshSelection); refreshJobs(); refreshCheckpoints();
  trainTimer = setInterval(refreshJobs, 3000);
});
