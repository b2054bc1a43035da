// SMIL Studio: what every view shares. The token from the page's URL, the API helper,
// messages, the event-stream reader, tabs and a uPlot helper.
"use strict";

const token = new URLSearchParams(location.search).get("token") || "";
const $ = (id) => document.getElementById(id);
// This page's teleop client id (from the socket's status): the server lets only the page
// that drives change the robot, and tells a watching page so.
let clientId = null;
// The enumerations the selectors are built from (GET /api/meta: tasks, modes, variants,
// presets, ...), defined once in Python; every view builds its own once they arrive.
const META = api("GET", "/api/meta", undefined, { quiet: true });
const titled = (name) => name.charAt(0).toUpperCase() + name.slice(1).replaceAll("_", " ");
const fillSelect = (select, values) => { for (const v of values) select.add(new Option(v, v)); };
const VIEW_CHANGED = "smil:view";
// A view that asks the server again before the last answer came (two quick changes of a
// form) can get the answers in either order. questions() makes an asker; each ask() returns
// a check that stays true only while no newer question was asked: draw an answer only then.
function questions() {
  let asked = 0;
  return () => { const mine = ++asked; return () => mine === asked; };
}

// An error's detail as a person reads it: our routes send a sentence; anything else (a
// list of {loc, msg}, an object) is turned into one, never "[object Object]".
function detailText(detail) {
  if (detail == null || typeof detail === "string") return detail;
  if (Array.isArray(detail)) {
    return detail.map((d) => (d && d.msg ? `${(d.loc || []).filter((x) => x !== "body").join(".")}: ${d.msg}` : String(d))).join("; ");
  }
  return typeof detail === "object" ? Object.entries(detail).map(([k, v]) => `${k}: ${v}`).join("; ") : String(detail);
}

async function api(method, path, body, { raw = false, quiet = false } = {}) {
  const headers = { "Authorization": `Bearer ${token}`,
                    "Content-Type": raw ? "application/octet-stream" : "application/json" };
  if (clientId) headers["X-Smil-Client"] = clientId;
  const res = await fetch(path, {
    method, headers,
    body: body === undefined ? undefined : (raw ? body : JSON.stringify(body)),
  });
  const type = res.headers.get("content-type") || "";
  const data = type.includes("json") ? await res.json().catch(() => ({})) : await res.text();
  if (!res.ok) {
    const detail = detailText(data && data.detail) || `${method} ${path}: ${res.status}`;
    if (!quiet) say(detail);
    throw new Error(detail);
  }
  return data;
}

function say(text) {
  for (const el of document.querySelectorAll(".message")) el.textContent = text;
  if (text) setTimeout(() => {
    for (const el of document.querySelectorAll(".message")) if (el.textContent === text) el.textContent = "";
  }, 6000);
}

function wsUrl(path, extra = "") {
  const proto = location.protocol === "https:" ? "wss" : "ws";
  return `${proto}://${location.host}${path}?token=${encodeURIComponent(token)}${extra}`;
}

// Server-sent events read with fetch, so the token travels in a header (EventSource cannot
// set one). onEvent(kind, data) per event; resolves when the stream ends.
async function followEvents(path, onEvent, signal) {
  const res = await fetch(path, { headers: { "Authorization": `Bearer ${token}` }, signal });
  if (!res.ok) throw new Error(`${path}: ${res.status}`);
  const reader = res.body.getReader();
  const decoder = new TextDecoder();
  let buffer = "";
  for (;;) {
    const { value, done } = await reader.read();
    if (done) return;
    buffer += decoder.decode(value, { stream: true });
    let cut;
    while ((cut = buffer.indexOf("\n\n")) >= 0) {
      const block = buffer.slice(0, cut);
      buffer = buffer.slice(cut + 2);
      let kind = "message", data = "";
      for (const line of block.split("\n")) {
        if (line.startsWith("event: ")) kind = line.slice(7);
        else if (line.startsWith("data: ")) data += line.slice(6);
      }
      if (data) onEvent(kind, JSON.parse(data));
    }
  }
}

// ---- tabs ------------------------------------------------------------------------------
function currentView() { return document.body.dataset.view || "drive"; }

// The URL's hash names the view (#drive, #episodes, #train): a tab click is a history
// entry, so back and forward move between views; an unknown hash shows Drive.
function viewFromHash() {
  const name = location.hash.slice(1);
  const known = [...document.querySelectorAll("#tabs button")].map((b) => b.dataset.view);
  return known.includes(name) ? name : "drive";
}

function showView(name, { push = false } = {}) {
  document.body.dataset.view = name;
  for (const s of document.querySelectorAll(".view")) s.hidden = s.dataset.view !== name;
  for (const b of document.querySelectorAll("#tabs button")) b.classList.toggle("active", b.dataset.view === name);
  if (location.hash !== `#${name}`) {
    const url = `${location.search}#${name}`;
    if (push) history.pushState(null, "", url); else history.replaceState(null, "", url);
  }
  window.dispatchEvent(new CustomEvent(VIEW_CHANGED, { detail: name }));
}

for (const b of document.querySelectorAll("#tabs button")) b.onclick = () => showView(b.dataset.view, { push: true });
window.addEventListener("popstate", () => showView(viewFromHash()));
window.addEventListener("DOMContentLoaded", () => showView(viewFromHash()));

// ---- charts ----------------------------------------------------------------------------
const COLORS = ["#4fa3ff", "#ffb74d", "#81c784", "#e57373", "#ba68c8", "#cccccc"];

// A uPlot chart filling `el`'s width. series: [{label, scale?, dash?}], data: [x, ...ys].
function makeChart(el, series, data, { height = 220, xLabel = "", scales = {}, axes = null, hooks = {} } = {}) {
  const opts = {
    width: Math.max(300, el.clientWidth || 600), height,
    scales: { x: { time: false }, ...scales },
    series: [{ label: xLabel }, ...series.map((s, i) => ({
      label: s.label, stroke: s.color || COLORS[i % COLORS.length], width: 1.5,
      scale: s.scale || "y", dash: s.dash, points: { show: s.points || false },
      spanGaps: true, ...(s.stepped ? { paths: uPlot.paths.stepped({ align: 1 }) } : {}),
    }))],
    hooks,
    axes: axes || [{ stroke: "#aaa", grid: { stroke: "#333" } }, { stroke: "#aaa", grid: { stroke: "#333" } }],
    legend: { live: true },
  };
  const chart = new uPlot(opts, data, el);
  new ResizeObserver(() => chart.setSize({ width: Math.max(300, el.clientWidth), height })).observe(el);
  return chart;
}

const fmt = (v, d = 3) => (v === null || v === undefined || Number.isNaN(v)) ? "–" : Number(v).toFixed(d);
const esc = (s) => String(s ?? "").replace(/[&<>"]/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" }[c]));

// ---- controls that belong to the driver ------------------------------------------------------
// Elements marked data-driver-only (mode, task, recording, reset, deploy, DART) are shown
// disabled, with the reason, while this page only watches; a click on one says why.
const WATCHING_WHY = "someone else is driving: press Take over to change the robot";

function setWatching(watching) {  // called with every status; touches only what changes
  document.body.classList.toggle("watching", watching);
  for (const el of document.querySelectorAll("[data-driver-only]")) {
    if (el.getAttribute("aria-disabled") === String(watching)) continue;
    if (watching) { el.dataset.title = el.title || ""; el.title = WATCHING_WHY; }
    else el.title = el.dataset.title || "";
    el.setAttribute("aria-disabled", watching ? "true" : "false");
    if (el.tagName === "INPUT") el.disabled = watching;
  }
}

document.addEventListener("click", (e) => {
  const el = e.target.closest && e.target.closest("[data-driver-only]");
  if (el && document.body.classList.contains("watching")) {
    e.preventDefault(); e.stopImmediatePropagation(); say(WATCHING_WHY);
  }
}, true);

// ---- the shortcuts overlay: ? shows it, ? or Escape hides it --------------------------------
window.addEventListener("keydown", (e) => {
  if (["INPUT", "SELECT", "TEXTAREA"].includes(e.target.tagName)) return;
  if (e.key === "?") $("shortcuts").hidden = !$("shortcuts").hidden;
  else if (e.key === "Escape") $("shortcuts").hidden = true;
});
