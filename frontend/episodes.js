// SMIL Studio: the episodes view. A filterable, sortable list; one episode with its frames
// (fetched one by one, so a long episode opens at once), a scrubber, playback at recorded
// speed, a uPlot chart of label and executed commands tied to the frame shown, and the
// non-destructive edits: trim handles, relabel, environment mark, delete / restore.
"use strict";

const review = { list: [], sortKey: "id", sortDir: -1, ep: null, series: null, idx: 0,
                 playing: false, chart: null, trimIn: 0, trimOut: 0, frameUrl: null,
                 loading: false, wanted: null };

META.then((meta) => {
  fillSelect($("f-task"), meta.tasks);
  fillSelect($("ep-task"), meta.tasks);
  fillSelect($("f-mode"), meta.modes);
  for (const id of ["ep-env-before", "ep-env-after"]) {
    $(id).add(new Option("as recorded", ""));
    fillSelect($(id), meta.environments);
  }
});

// ---- the list -----------------------------------------------------------------------------
// A thumbnail per row: the middle used frame, fetched with the token (an <img> cannot send
// it) once per episode and frame, and kept as an object URL.
const thumbs = new Map();
async function showThumb(img, id) {
  const key = `${id}/${img.dataset.frame}`;
  if (!thumbs.has(key)) {
    thumbs.set(key, fetch(`/api/episodes/${id}/frames/${img.dataset.frame}.jpg`,
                          { headers: { "Authorization": `Bearer ${token}` } })
      .then((r) => (r.ok ? r.blob() : null)).then((b) => (b ? URL.createObjectURL(b) : "")).catch(() => ""));
  }
  const url = await thumbs.get(key);
  if (url) img.src = url;
}

const askEpisodes = questions();

async function loadEpisodes() {
  const newest = askEpisodes();
  const q = new URLSearchParams();
  if ($("f-task").value) q.set("task", $("f-task").value);
  if ($("f-mode").value) q.set("mode", $("f-mode").value);
  if ($("f-iteration").value !== "") q.set("dart_iteration", $("f-iteration").value);
  if ($("f-interventions").value) q.set("interventions", $("f-interventions").value);
  if ($("f-deleted").checked) q.set("include_deleted", "true");
  const list = await api("GET", `/api/episodes?${q}`, undefined, { quiet: true }).catch(() => []);
  if (!newest()) return;  // a newer filter asked again
  review.list = list;
  drawEpisodes();
}

const flagsOf = (e) => [e.recovered ? "recovered" : "", e.deleted ? "deleted" : "",
                        e.trim_start || e.trim_end !== null ? "trimmed" : "",
                        e.relabels && e.relabels.length ? "relabelled" : "", e.env_change ? "env-marked" : "",
                        e.notes ? "notes" : ""].filter(Boolean).join(" ");

function drawEpisodes() {
  const outcome = $("f-outcome").value.trim().toLowerCase();
  const rows = review.list.filter((e) => !outcome || String(e.outcome || "").toLowerCase().includes(outcome));
  const key = review.sortKey;
  const val = (e) => key === "flags" ? flagsOf(e) : (e[key] ?? -1);
  rows.sort((a, b) => (val(a) > val(b) ? 1 : val(a) < val(b) ? -1 : 0) * review.sortDir);
  $("episode-count").textContent = `${rows.length} episodes`;
  $("episodes-table").tBodies[0].innerHTML = rows.map((e) => {
    const [s, t] = e.used_frames;
    const frames = t - s === e.frames ? `${e.frames}` : `${t - s} of ${e.frames}`;
    return `<tr data-id="${esc(e.id)}" class="${e.deleted ? "deleted" : ""}"><td><img class="thumb" alt="" data-frame="${Math.floor((s + t) / 2)}"> ${esc(e.id)}</td><td>${esc(e.task)}</td>` +
      `<td>${esc(e.mode)}</td><td>${e.dart_iteration}</td><td>${e.duration_s.toFixed(1)} s</td>` +
      `<td>${frames}</td><td>${esc(e.outcome || "")}</td>` +
      `<td>${e.autonomy === null ? "" : e.interventions}</td>` +
      `<td>${e.autonomy === null ? "" : `${Math.round(100 * e.autonomy)} %`}</td><td>${flagsOf(e)}</td></tr>`;
  }).join("");
  for (const tr of $("episodes-table").tBodies[0].rows) {
    tr.onclick = () => openEpisode(tr.dataset.id);
    showThumb(tr.querySelector("img.thumb"), tr.dataset.id);
  }
  for (const th of $("episodes-table").tHead.rows[0].cells) {
    th.classList.toggle("sorted", th.dataset.key === key);
    th.dataset.dir = th.dataset.key === key ? (review.sortDir > 0 ? "▲" : "▼") : "";
  }
}

for (const th of $("episodes-table").tHead.rows[0].cells) {
  th.onclick = () => {
    review.sortDir = review.sortKey === th.dataset.key ? -review.sortDir : 1;
    review.sortKey = th.dataset.key;
    drawEpisodes();
  };
}
for (const id of ["f-task", "f-mode", "f-iteration", "f-interventions", "f-deleted"]) $(id).onchange = loadEpisodes;
$("f-outcome").oninput = drawEpisodes;

// ---- one episode ----------------------------------------------------------------------------
async function openEpisode(id) {
  stopPlaying();
  const ep = await api("GET", `/api/episodes/${id}`);
  review.ep = ep; review.series = null; review.idx = ep.used_frames[0];
  if (review.chart) { review.chart.destroy(); review.chart = null; }
  $("episode-list").hidden = true;
  $("episode-view").hidden = false;
  $("ep-scrub").max = Math.max(0, ep.frames - 1);
  $("ep-frames").textContent = ep.frames;
  showEpisode(ep);
  seek(review.idx); // the first frame shows at once; the chart follows when its series arrives
  refreshSeries();
}

function showEpisode(ep) {
  review.ep = ep;
  [review.trimIn, review.trimOut] = ep.used_frames;
  $("ep-title").textContent = ep.id;
  $("ep-meta").textContent = `${ep.task} · ${ep.mode} · DART ${ep.dart_iteration} · ${ep.robot} on ${ep.map}` +
    ` · ${ep.outcome || "no outcome"}${ep.recovered ? " · recovered" : ""}${ep.deleted ? " · DELETED" : ""}` +
    (ep.autonomy === null ? "" : ` · ${ep.interventions} interventions, ${Math.round(100 * ep.autonomy)} % autonomous`);
  $("ep-task").value = ep.task;
  $("ep-delete").textContent = ep.deleted ? "Restore" : "Delete";
  const m = ep.env_change;
  $("ep-env").textContent = m ? `${m.after} from frame ${m.frame}` : "as recorded";
  $("ep-env").title = m ? `${m.before} before it` : "";
  if (document.activeElement !== $("ep-notes")) $("ep-notes").value = ep.notes || "";
  drawTimeline();
}

// Commands against time, with a lane for the task and one for the environment as training
// sees them (relabels and the mark applied), and the trimmed-out ends shaded.
function drawChart() {
  const s = review.series;
  const data = [s.t, s.label_steering, s.executed_steering, s.label_throttle, s.executed_throttle,
                s.environment, s.task_index];
  const shadeTrimmed = (u) => {
    const [first, end] = review.ep.used_frames;
    const ctx = u.ctx, top = u.bbox.top, height = u.bbox.height;
    ctx.save();
    ctx.fillStyle = "rgba(0, 0, 0, 0.45)";
    const x = (i) => u.valToPos(s.t[Math.max(0, Math.min(s.t.length - 1, i))], "x", true);
    if (first > 0) ctx.fillRect(u.bbox.left, top, x(first) - u.bbox.left, height);
    if (end < s.t.length) ctx.fillRect(x(end), top, u.bbox.left + u.bbox.width - x(end), height);
    ctx.fillStyle = INTERVENTION_FILL;  // where the person took over from the policy
    for (const [a, b] of review.ep.intervention_spans) ctx.fillRect(x(a), top, Math.max(1, x(b) - x(a)), height);
    ctx.restore();
  };
  if (review.chart) review.chart.destroy();
  review.chart = makeChart($("ep-chart"), [
    { label: "label steering", color: "#4fa3ff" },
    { label: "executed steering", color: "#4fa3ff", dash: [4, 3] },
    { label: "label throttle", color: "#ffb74d" },
    { label: "executed throttle", color: "#ffb74d", dash: [4, 3] },
    { label: "environment (classroom = 1)", color: "#81c784", scale: "env", stepped: true },
    { label: "task (index)", color: "#ba68c8", scale: "task", stepped: true }], data,
  { height: 260, xLabel: "t (s)",
    // the lanes: the environment in the top band, the task in the bottom one
    scales: { y: { range: [-1.05, 1.05] }, env: { range: [-4, 1.2] }, task: { range: [-0.3, 12] } },
    // a resize keeps the cursor's pixel, not its frame: put it back on the frame shown
    hooks: { draw: [shadeTrimmed], setSize: [() => requestAnimationFrame(placeCursor)] } });
  review.chart.over.addEventListener("click", () => {
    if (review.chart.cursor.idx !== null && review.chart.cursor.idx !== undefined) seek(review.chart.cursor.idx);
  });
}

function seek(i) {
  const n = review.ep.frames;
  review.idx = Math.max(0, Math.min(n - 1, i));
  $("ep-scrub").value = review.idx;
  $("ep-index").textContent = review.idx;
  if (review.series) $("ep-t").textContent = review.series.t[review.idx].toFixed(2);
  $("ep-playhead").style.left = `${(100 * review.idx) / n}%`;
  placeCursor();
  loadFrame(review.idx);
}

function placeCursor() {  // the chart's cursor on the frame shown
  const c = review.chart;
  if (c && review.series) c.setCursor({ left: c.valToPos(review.series.t[review.idx], "x"), top: c.valToPos(0, "y") });
}

// Frames are fetched one at a time, newest request wins (playback never queues up).
async function loadFrame(i) {
  review.wanted = i;
  if (review.loading) return;
  review.loading = true;
  try {
    while (review.wanted !== null) {
      const want = review.wanted;
      review.wanted = null;
      const res = await fetch(`/api/episodes/${review.ep.id}/frames/${want}.jpg`,
                              { headers: { "Authorization": `Bearer ${token}` } });
      if (!res.ok) continue;
      const url = URL.createObjectURL(await res.blob());
      if (review.frameUrl) URL.revokeObjectURL(review.frameUrl);
      review.frameUrl = url;
      $("ep-frame").src = url;
      $("ep-frame").dataset.index = want;
    }
  } finally { review.loading = false; }
}

// ---- playback at the recorded speed -----------------------------------------------------------
function play() {
  if (!review.series) return; // playback follows the recorded times
  if (review.idx >= review.ep.frames - 1) seek(review.trimIn);
  review.playing = true;
  $("ep-play").textContent = "Pause";
  const t0 = performance.now() / 1000 - review.series.t[review.idx];
  const tick = () => {
    if (!review.playing) return;
    const t = performance.now() / 1000 - t0;
    let i = review.idx;
    while (i < review.ep.frames - 1 && review.series.t[i + 1] <= t) i++;
    if (i !== review.idx) seek(i);
    if (i >= review.ep.frames - 1) { stopPlaying(); return; }
    requestAnimationFrame(tick);
  };
  requestAnimationFrame(tick);
}

function stopPlaying() { review.playing = false; $("ep-play").textContent = "Play"; }
$("ep-play").onclick = () => (review.playing ? stopPlaying() : play());
$("ep-scrub").oninput = () => { stopPlaying(); seek(parseInt($("ep-scrub").value, 10)); };

// ---- trim handles ---------------------------------------------------------------------------
const INTERVENTION_FILL = "rgba(230, 126, 34, 0.35)";
function drawTimeline() {
  const n = review.ep.frames;
  $("ep-interventions").innerHTML = review.ep.intervention_spans.map(([a, b]) =>
    `<span class="intervention" title="the person took over: frames ${a}–${b}" ` +
    `style="left:${(100 * a) / n}%;width:${(100 * (b - a)) / n}%"></span>`).join("");
  $("trim-in").style.left = `${(100 * review.trimIn) / n}%`;
  $("trim-out").style.left = `${(100 * review.trimOut) / n}%`;
  $("ep-used").style.left = `${(100 * review.trimIn) / n}%`;
  $("ep-used").style.width = `${(100 * (review.trimOut - review.trimIn)) / n}%`;
  $("ep-used-range").textContent = `${review.trimIn}–${review.trimOut} (${review.trimOut - review.trimIn} frames)`;
}

function frameAt(clientX) {
  const r = $("ep-timeline").getBoundingClientRect();
  return Math.round(((clientX - r.left) / r.width) * review.ep.frames);
}

function dragHandle(el, which) {
  el.onpointerdown = (e) => {
    e.preventDefault(); e.stopPropagation();
    el.setPointerCapture(e.pointerId);
    stopPlaying();
    el.onpointermove = (m) => {
      const f = frameAt(m.clientX);
      if (which === "in") review.trimIn = Math.max(0, Math.min(f, review.trimOut - 1));
      else review.trimOut = Math.min(review.ep.frames, Math.max(f, review.trimIn + 1));
      drawTimeline();
      seek(which === "in" ? review.trimIn : review.trimOut - 1);
    };
    el.onpointerup = () => { el.onpointermove = null; el.onpointerup = null; saveTrim(); };
  };
}

dragHandle($("trim-in"), "in");
dragHandle($("trim-out"), "out");
$("ep-timeline").onpointerdown = (e) => { if (e.target === $("ep-timeline") || e.target === $("ep-used")) seek(frameAt(e.clientX)); };

async function saveTrim() {
  const body = { trim_start: review.trimIn, trim_end: review.trimOut };
  const ep = await patchEpisode(body);
  if (ep) say(`trim saved: frames ${ep.used_frames[0]}–${ep.used_frames[1]} of ${ep.frames} are used`);
}

async function patchEpisode(body) {
  const ep = await api("PATCH", `/api/episodes/${review.ep.id}`, body).catch(() => null);
  if (ep) { showEpisode(ep); loadEpisodes(); }
  return ep;
}

// ---- the other edits ------------------------------------------------------------------------
// each edit is one operation of app/episode_ops.py, sent in the PATCH body's `ops`
const edit = (...ops) => patchEpisode({ ops });
$("ep-relabel").onclick = () => {
  const from = $("ep-relabel-from").checked ? review.idx : 0;
  edit({ op: "relabel", task: $("ep-task").value, from_frame: from }).then((ep) => {
    if (!ep) return;
    say(`relabelled: ${titled($("ep-task").value)} ${from ? `from frame ${from} on` : "for the whole episode"}`);
    refreshSeries();
  });
};
// The environment on each side of the mark: what the person picks, or else what the
// episode shows just before the frame, and the other one from the frame on (it changes
// here): marking an episode recorded wholly in a classroom keeps its start a classroom.
async function markEnvironment() {
  const envs = (await META).environments;
  const shown = review.series ? envs[review.series.environment[Math.max(0, review.idx - 1)]] : null;
  const before = $("ep-env-before").value || shown || envs[0];
  const after = $("ep-env-after").value || envs.find((e) => e !== before);
  const ep = await edit({ op: "mark-env", frame: review.idx, before, after });
  if (ep) { say(`environment: ${before} before frame ${review.idx}, ${after} from it on`); refreshSeries(); }
}
$("ep-env-mark").onclick = markEnvironment;
$("ep-env-clear").onclick = () => edit({ op: "mark-env", clear: true })
  .then((ep) => { if (ep) { say("environment mark cleared: as recorded"); refreshSeries(); } });
$("ep-delete").onclick = () => patchEpisode({ deleted: !review.ep.deleted })
  .then((ep) => ep && say(ep.deleted ? `${ep.id} deleted (restore it any time)` : `${ep.id} restored`));
$("ep-notes").onchange = () => edit({ op: "notes", text: $("ep-notes").value }).then((ep) => ep && say("notes saved"));
$("ep-back").onclick = () => { stopPlaying(); $("episode-view").hidden = true; $("episode-list").hidden = false; loadEpisodes(); };
$("ep-download").onclick = async () => {
  const res = await fetch(`/api/episodes/${review.ep.id}/file`, { headers: { "Authorization": `Bearer ${token}` } });
  if (!res.ok) { say(`download failed: ${res.status}`); return; }
  const a = document.createElement("a");
  a.href = URL.createObjectURL(await res.blob());
  a.download = `${review.ep.id}.mcap`;
  a.click();
  setTimeout(() => URL.revokeObjectURL(a.href), 10000);
};

// the floor from above with the path driven (fetched with the token, shown as an object URL)
async function showMap(id) {
  const res = await fetch(`/api/episodes/${id}/map.png`, { headers: { "Authorization": `Bearer ${token}` } })
    .catch(() => null);
  if (!res || !res.ok || !review.ep || review.ep.id !== id) return;
  if ($("ep-map").src.startsWith("blob:")) URL.revokeObjectURL($("ep-map").src);
  $("ep-map").src = URL.createObjectURL(await res.blob());
}

async function refreshSeries() {
  const id = review.ep.id;
  showMap(id);
  const series = await api("GET", `/api/episodes/${id}/series`).catch(() => null);
  if (!series || !review.ep || review.ep.id !== id) return;
  review.series = series;
  drawChart();
  seek(review.idx);
}

window.addEventListener("keydown", (e) => {
  if (currentView() !== "episodes" || !review.ep || $("episode-view").hidden) return;
  if (["INPUT", "SELECT", "TEXTAREA"].includes(e.target.tagName) && e.target.type !== "range") return;
  const actions = {
    ArrowLeft: () => { stopPlaying(); seek(review.idx - 1); },
    ArrowRight: () => { stopPlaying(); seek(review.idx + 1); },
    p: () => (review.playing ? stopPlaying() : play()),  // Space is the emergency stop
    "[": () => { review.trimIn = Math.min(review.idx, review.trimOut - 1); drawTimeline(); saveTrim(); },
    "]": () => { review.trimOut = Math.max(review.idx + 1, review.trimIn + 1); drawTimeline(); saveTrim(); },
  };
  if (actions[e.key]) { e.preventDefault(); actions[e.key](); }
});

window.addEventListener(VIEW_CHANGED, (e) => { if (e.detail === "episodes") loadEpisodes(); else stopPlaying(); });
