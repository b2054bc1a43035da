// SMIL Studio: the DART panel (beside the drive view). Noise on/off and α, the Σ in use as
// numbers and 1σ/2σ ellipses, every iteration's Σ_α and Σ̂ together, tr Σ̂ against tr Σ_α
// over iterations, and "estimate Σ for the next iteration" as a job, shown before applying.
"use strict";

const DART_SCALE = 0.5; // the ellipse canvas spans ±DART_SCALE in steering and throttle
let dartChart = null;
let dartProposalJob = null;

function ellipse(ctx, sigma, k, color, dash = []) {
  const [a, b, c] = [sigma[0][0], sigma[0][1], sigma[1][1]];
  const tr = a + c, det = a * c - b * b;
  const disc = Math.sqrt(Math.max(0, tr * tr / 4 - det));
  const l1 = tr / 2 + disc, l2 = Math.max(0, tr / 2 - disc);
  const angle = Math.abs(b) < 1e-12 ? (a >= c ? 0 : Math.PI / 2) : Math.atan2(l1 - a, b);
  const px = ctx.canvas.width / (2 * DART_SCALE);
  ctx.strokeStyle = color;
  ctx.setLineDash(dash);
  ctx.beginPath();
  ctx.ellipse(ctx.canvas.width / 2, ctx.canvas.height / 2, k * Math.sqrt(l1) * px,
              k * Math.sqrt(l2) * px, -angle, 0, 2 * Math.PI);
  ctx.stroke();
  ctx.setLineDash([]);
}

const trace = (m) => m[0][0] + m[1][1];
const matrix = (m, d = 6) => JSON.stringify(m.map((r) => r.map((v) => +v.toFixed(d))));

function drawDart(d) {
  $("dart-enabled").checked = d.enabled;
  if (document.activeElement !== $("dart-alpha")) $("dart-alpha").value = d.alpha;
  $("dart-iteration").textContent = d.iteration;
  $("dart-sigma").textContent = matrix(d.sigma, 5);
  $("dart-trace").textContent = trace(d.sigma).toFixed(5);
  const ctx = $("dart-ellipses").getContext("2d");
  const { width: w, height: h } = ctx.canvas;
  ctx.clearRect(0, 0, w, h);
  ctx.strokeStyle = "#555";
  ctx.beginPath(); ctx.moveTo(0, h / 2); ctx.lineTo(w, h / 2); ctx.moveTo(w / 2, 0); ctx.lineTo(w / 2, h); ctx.stroke();
  d.history.forEach((it, i) => {
    const fade = 0.3 + 0.7 * (i + 1) / d.history.length;
    ellipse(ctx, it.sigma_hat, 1, `rgba(129,199,132,${fade})`, [4, 3]);
    ellipse(ctx, it.sigma_alpha, 1, `rgba(79,163,255,${fade})`);
  });
  ellipse(ctx, d.sigma, 1, "#ffb74d");
  ellipse(ctx, d.sigma, 2, "rgba(255,183,77,0.5)");
  // axes: steering across, throttle up, in command units (±1 is full)
  ctx.fillStyle = "#aaa"; ctx.font = "11px system-ui, sans-serif";
  ctx.fillText(`steering +${DART_SCALE}`, w - 78, h / 2 - 4); ctx.fillText(`−${DART_SCALE}`, 2, h / 2 - 4);
  ctx.fillText(`throttle +${DART_SCALE}`, w / 2 + 4, 12); ctx.fillText(`−${DART_SCALE}`, w / 2 + 4, h - 4);
  // noise switched on with nothing to add: say so, not silence
  $("dart-hint").hidden = !(d.enabled && trace(d.sigma) === 0);
  $("dart-history").tBodies[0].innerHTML = d.history.map((it) =>
    `<tr><td>${it.iteration}</td><td>${fmt(it.alpha, 2)}</td><td>${it.horizon.toFixed(0)}</td><td>${trace(it.sigma_hat).toFixed(5)}</td>` +
    `<td>${trace(it.sigma_alpha).toFixed(6)}</td><td>${it.samples}</td></tr>`).join("");
  const data = [d.history.map((it) => it.iteration), d.history.map((it) => trace(it.sigma_hat)),
                d.history.map((it) => trace(it.sigma_alpha))];
  if (!dartChart) {
    dartChart = makeChart($("dart-trace-chart"), [
      { label: "tr Σ̂ (estimated)", color: "#81c784", points: true },
      { label: "tr Σα (collected with)", color: "#4fa3ff", points: true }], data, {
      height: 160, xLabel: "iteration",
      // iterations are whole numbers: one tick each, never 0.5
      axes: [{ stroke: "#aaa", grid: { stroke: "#333" }, label: "iteration", incrs: [1, 2, 5, 10, 20, 50], values: (_u, ticks) => ticks.map((v) => (Number.isInteger(v) ? v : "")) },
             { stroke: "#aaa", grid: { stroke: "#333" }, label: "trace (command units²)" }],
    });
  } else dartChart.setData(data);
  drawDagger(d.dagger);
}

// The corrections loop (smil dagger): interventions per minute should fall over iterations.
let daggerChart = null;
function drawDagger(rows) {
  $("dagger").hidden = !rows.length;
  if (!rows.length) return;
  const pct = (v) => (v === null ? "–" : `${Math.round(100 * v)} %`);
  $("dagger-history").tBodies[0].innerHTML = rows.map((it) =>
    `<tr><td>${it.iteration}</td><td>${it.episodes}</td><td>${it.interventions}</td>` +
    `<td>${it.interventions_per_minute === null ? "–" : it.interventions_per_minute.toFixed(2)}</td>` +
    `<td>${pct(it.autonomy)}</td><td>${pct(it.success_rate)}</td></tr>`).join("");
  const driven = rows.filter((it) => it.interventions_per_minute !== null);
  const data = [driven.map((it) => it.iteration), driven.map((it) => it.interventions_per_minute)];
  if (!daggerChart) {
    daggerChart = makeChart($("dagger-chart"), [{ label: "interventions per minute", color: "#e67e22", points: true }],
                            data, { height: 140, xLabel: "iteration" });
  } else daggerChart.setData(data);
}

const refreshDart = () => api("GET", "/api/dart", undefined, { quiet: true }).then(drawDart).catch(() => {});
$("dart-enabled").onchange = () => api("PUT", "/api/dart", { enabled: $("dart-enabled").checked }).then(drawDart).catch(() => {});
$("dart-alpha").onchange = () => api("PUT", "/api/dart", { alpha: parseFloat($("dart-alpha").value) }).then(drawDart).catch(() => {});

$("dart-estimate").onclick = async () => {
  $("dart-proposal").hidden = true;
  const job = await api("POST", "/api/dart/estimate", {}).catch(() => null);
  if (!job) return;
  $("dart-estimate-status").textContent = `job ${job.id} running…`;
  let end = null;
  await followEvents(`/api/jobs/${job.id}/events`, (kind, data) => { if (kind === "end") end = data; });
  if (!end || end.status !== "done") {
    $("dart-estimate-status").textContent = `estimate ${end ? end.status : "lost"}: ${end && end.error ? end.error : ""}`;
    return;
  }
  const r = end.result;
  dartProposalJob = end.id;
  $("dart-estimate-status").textContent = "";
  $("dart-next").textContent = r.next_iteration;
  $("dart-from").textContent = `${end.checkpoint_id}, ${r.samples} held-out samples in ${r.trajectories} episodes`;
  $("dart-T").textContent = r.horizon.toFixed(1);
  $("dart-trhat").textContent = r.trace_hat.toFixed(5);
  $("dart-tralpha").textContent = r.trace_alpha.toFixed(6);
  $("dart-prop-hat").textContent = matrix(r.sigma_hat);
  $("dart-prop-alpha").textContent = matrix(r.sigma_alpha);
  $("dart-proposal").hidden = false;
};

$("dart-apply").onclick = () => api("POST", "/api/dart/apply", { job_id: dartProposalJob })
  .then((d) => { drawDart(d); $("dart-proposal").hidden = true; say(`DART iteration ${d.iteration} applied`); })
  .catch(() => {});

setInterval(refreshDart, 2000);
refreshDart();
