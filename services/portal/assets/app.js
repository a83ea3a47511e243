// carebridge dashboard: logs in, lists my persons, shows open alerts live (SSE) with
// acknowledge and resolve, draws a person's day as an SVG timeline with the daily summary,
// and shows robot status. Plain browser JavaScript; data goes into the page as text only.
"use strict";

const $ = (id) => document.getElementById(id);
const state = { me: null, persons: new Map(), alerts: new Map(), source: null, person: null };

async function api(method, path, body) {
  const init = { method, headers: {}, credentials: "same-origin" };
  if (body !== undefined) {
    init.headers["Content-Type"] = "application/json";
    init.body = JSON.stringify(body);
  }
  const res = await fetch(path, init);
  if (res.status === 401 && path !== "/v1/login") {
    showLogin();
    throw new Error("logged out");
  }
  if (!res.ok) {
    let message = res.statusText;
    try { message = (await res.json()).message; } catch (_) { /* not JSON */ }
    throw new Error(message);
  }
  return res.status === 204 ? null : res.json();
}

function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "class") e.className = v;
    else if (k.startsWith("on")) e.addEventListener(k.slice(2), v);
    else e.setAttribute(k, v);
  }
  for (const c of children) e.append(c instanceof Node ? c : document.createTextNode(String(c)));
  return e;
}

function fmtTime(ms) {
  return new Date(ms).toLocaleString([], { dateStyle: "short", timeStyle: "medium" });
}

function showLogin() {
  if (state.source) { state.source.close(); state.source = null; }
  $("app-view").hidden = true;
  $("logout").hidden = true;
  $("login-view").hidden = false;
  $("whoami").textContent = "";
  setLive(false);
}

function setLive(on) {
  $("live").textContent = on ? "live" : "offline";
  $("live").classList.toggle("on", on);
}

async function start() {
  try {
    state.me = await api("GET", "/v1/me");
  } catch (_) {
    return;
  }
  $("login-view").hidden = true;
  $("app-view").hidden = false;
  $("logout").hidden = false;
  $("whoami").textContent = state.me.display_name;
  await loadPersons();
  connectLive();
  await loadAlerts();
  await loadRobots();
  setInterval(loadRobots, 15000);
}

async function loadPersons() {
  const persons = await api("GET", "/v1/persons");
  state.persons = new Map(persons.map((p) => [p.id, p]));
  const list = $("persons");
  list.replaceChildren();
  for (const p of persons) {
    list.append(el("li", {}, el("button", { "data-person": p.id, onclick: () => openDay(p) }, p.name)));
  }
  if (persons.length === 0) list.append(el("li", { class: "muted" }, "No persons assigned to you."));
}

async function loadAlerts() {
  for (const [s, limit] of [["open", 100], ["acknowledged", 100], ["resolved", 10]]) {
    const page = await api("GET", `/v1/alerts?state=${s}&limit=${limit}`);
    for (const a of page.items) state.alerts.set(a.id, a);
  }
  renderAlerts();
}

function connectLive() {
  if (state.source) state.source.close();
  // EventSource reconnects by itself and sends Last-Event-ID, so nothing is missed.
  const source = new EventSource("/v1/alerts/stream");
  source.addEventListener("open", () => setLive(true));
  source.addEventListener("error", () => setLive(false));
  source.addEventListener("alert", (ev) => {
    const change = JSON.parse(ev.data);
    state.alerts.set(change.alert.id, change.alert);
    renderAlerts();
  });
  state.source = source;
}

// why the warning was raised, as the fall detector saw it (proto FallCause)
const CAUSES = {
  sudden_descent: "seen falling",
  slow_descent: "seen collapsing to the floor",
  lost_from_view: "lost from view as they fell",
  still_down: "on the floor a minute, no fall seen",
  lying_after_standing: "lying soon after standing",
};

function why(a) {
  return a.cause && CAUSES[a.cause] ? [" · ", el("span", { class: "why" }, CAUSES[a.cause])] : [];
}

function renderAlerts() {
  const list = $("alerts");
  list.replaceChildren();
  const open = [...state.alerts.values()]
    .filter((a) => a.state !== "resolved")
    .sort((a, b) => b.raised_at - a.raised_at);
  $("no-alerts").hidden = open.length > 0;
  for (const a of open) {
    const person = state.persons.get(a.person_id);
    const note = el("input", { class: "note", placeholder: "What happened?", "aria-label": "resolution note" });
    const item = el("li", { class: `alert ${a.level}`, "data-alert": a.id, "data-state": a.state },
      el("span", { class: "what" },
        el("span", { class: "level" }, a.level === "emergency" ? "EMERGENCY" : "Fall warning"), ...why(a), " · ",
        person ? person.name : `person ${a.person_id}`, " · ", fmtTime(a.raised_at), " · ",
        el("span", { class: "state" }, a.state === "acknowledged" ? `acknowledged by ${a.acknowledged_by}` : "open")));
    // what the person answered the robot's "are you OK?" (help, or no answer)
    if (a.note) item.append(el("span", { class: "answer" }, a.note));
    if (a.state === "open") {
      item.append(el("button", { class: "primary ack", onclick: () => act(a.id, "acknowledge") }, "Acknowledge"));
    }
    item.append(note, el("button", { class: "resolve", onclick: () => act(a.id, "resolve", note.value) }, "Resolve"));
    list.append(item);
  }
  // the latest resolved alerts, with who resolved them (a caregiver, or the person who
  // answered the robot "ok") and the note
  const done = $("resolved");
  done.replaceChildren();
  const resolved = [...state.alerts.values()]
    .filter((a) => a.state === "resolved")
    .sort((a, b) => (b.resolved_at || 0) - (a.resolved_at || 0))
    .slice(0, 10);
  $("no-resolved").hidden = resolved.length > 0;
  for (const a of resolved) {
    const person = state.persons.get(a.person_id);
    done.append(el("li", { class: `alert ${a.level}`, "data-alert": a.id, "data-state": a.state },
      el("span", { class: "what" },
        el("span", { class: "level" }, a.level === "emergency" ? "Emergency" : "Fall warning"), ...why(a), " · ",
        person ? person.name : `person ${a.person_id}`, " · ", fmtTime(a.raised_at), " · ",
        el("span", { class: "state" }, `resolved by ${a.resolved_by}`)),
      a.note ? el("span", { class: "answer" }, a.note) : ""));
  }
}

async function act(id, action, note) {
  try {
    const body = action === "resolve" ? { note: note || "" } : undefined;
    const alert = await api("POST", `/v1/alerts/${id}/${action}`, body);
    state.alerts.set(alert.id, alert);
    renderAlerts();
  } catch (e) {
    window.alert(`Could not ${action}: ${e.message}`);
  }
}

async function loadRobots() {
  try {
    const robots = await api("GET", "/v1/robots");
    const list = $("robots");
    list.replaceChildren();
    for (const r of robots) {
      const person = state.persons.get(r.person_id);
      // a camera the recognizer turns level: the robot should be set up to send level frames
      const camera = r.camera && r.camera.turned
        ? [el("span", { class: "muted", "data-testid": "camera",
            title: "The service found this robot's camera off level, from people standing in view, and levels its frames. Set the robot up to send gravity-aligned frames." },
          ` · camera ${Math.round(r.camera.tilt_deg)}° off level, levelled by the service`)]
        : [];
      list.append(el("li", { "data-robot": r.name, "data-online": String(r.online) },
        el("span", { class: r.online ? "dot online" : "dot" }), r.name,
        el("span", { class: "muted" }, ` · ${person ? person.name : ""} · ${r.online ? "online" : "offline"}`),
        ...camera,
        el("a", { class: "drive", href: `/teleop.html?robot=${encodeURIComponent(r.name)}`, "data-testid": "drive" }, "Drive")));
    }
    if (robots.length === 0) list.append(el("li", { class: "muted" }, "No robots."));
  } catch (_) { /* shown as stale until the next poll */ }
}

function localDay(d) {
  const p = (n) => String(n).padStart(2, "0");
  return `${d.getFullYear()}-${p(d.getMonth() + 1)}-${p(d.getDate())}`;
}

async function openDay(person) {
  state.person = person;
  $("day-view").hidden = false;
  $("day-title").textContent = `${person.name}'s day`;
  if (!$("day").value) $("day").value = localDay(new Date());
  await loadDay();
}

async function fetchAll(path) {
  let items = [];
  let cursor = null;
  do {
    const page = await api("GET", path + (cursor ? `&cursor=${encodeURIComponent(cursor)}` : ""));
    items = items.concat(page.items);
    cursor = page.next_cursor;
  } while (cursor);
  return items;
}

async function loadDay() {
  const person = state.person;
  const day = $("day").value;
  const start = new Date(`${day}T00:00:00`).getTime();
  const end = start + 86400000;
  const offset = -new Date(start).getTimezoneOffset();
  const range = `from=${start}&to=${end}&limit=1000`;
  const [postures, activities, interactions, summary] = await Promise.all([
    fetchAll(`/v1/persons/${person.id}/postures?${range}`),
    fetchAll(`/v1/persons/${person.id}/activities?${range}`),
    fetchAll(`/v1/persons/${person.id}/interactions?${range}`),
    api("GET", `/v1/persons/${person.id}/summary?day=${day}&utc_offset_minutes=${offset}`),
  ]);
  // a visitor's episodes are not the person's day; those that may be either are drawn apart
  const theirs = (e) => e.who !== "visitor";
  drawTimeline(start, end, [
    ["Posture", postures.filter(theirs).map((e) => ({ label: e.posture, start: e.start_at, end: e.end_at, who: e.who }))],
    ["Activity", activities.filter(theirs).map((e) => ({ label: e.label, start: e.start_at, end: e.end_at, from: e.modalities, room: e.room, confidence: e.confidence, who: e.who }))],
    ["Together", interactions.map((e) => ({ label: e.label, start: e.start_at, end: e.end_at, confidence: e.confidence }))],
  ]);
  fillTable($("activity-minutes"), summary.activity_minutes);
  fillTable($("posture-minutes"), summary.posture_minutes);
  // what the activity minutes leave out: a few seconds of it still say so
  const others = [];
  const mins = (m) => (m < 0.05 ? "under 0.1" : m.toFixed(1));
  if (summary.unidentified_minutes > 0) others.push(`${mins(summary.unidentified_minutes)} minutes with several people in view`);
  if (summary.visitor_minutes > 0) others.push(`${mins(summary.visitor_minutes)} minutes of a visitor`);
  $("not-counted").textContent = others.length ? `Not counted above: ${others.join(", ")}.` : "";
  $("with-someone").textContent = summary.minutes_with_someone.toFixed(1);
  fillTable($("interaction-minutes"), summary.interaction_minutes.map((r) => ({ ...r, label: together(r.label) })));
  $("falls").textContent = String(summary.falls);
}

function fillTable(table, rows) {
  table.replaceChildren();
  for (const r of rows) table.append(el("tr", {}, el("td", {}, r.label), el("td", {}, r.minutes.toFixed(1))));
  if (rows.length === 0) table.append(el("tr", {}, el("td", { class: "muted" }, "nothing recorded")));
}

// How the Together lane names an interaction label: the two answers that are not an interaction
// say what they mean to a caregiver (someone was there; what they did was not recognised).
function together(label) {
  if (label === "no interaction") return "someone there, no interaction";
  if (label === "unknown") return "someone there, not recognised";
  return label;
}

const COLOURS = ["#4e79a7", "#f28e2b", "#59a14f", "#e15759", "#76b7b2", "#edc948", "#b07aa1", "#ff9da7", "#9c755f", "#bab0ac"];
function colour(label) {
  let h = 0;
  for (const c of label) h = (h * 31 + c.charCodeAt(0)) >>> 0;
  return COLOURS[h % COLOURS.length];
}

function svg(tag, attrs = {}, text) {
  const e = document.createElementNS("http://www.w3.org/2000/svg", tag);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (text !== undefined) e.textContent = text;
  return e;
}

// Lanes over 24 hours (postures, activities, interactions with another person), one bar per
// episode; `lanes` is a list of [name, episodes].
function drawTimeline(start, end, lanes) {
  const W = 960, left = 80, lane = 34, top = 10;
  const bottom = top + lanes.length * lane;
  const x = (t) => left + ((Math.min(Math.max(t, start), end) - start) / (end - start)) * (W - left - 10);
  const root = svg("svg", { viewBox: `0 0 ${W} ${bottom + 30}`, role: "img", "aria-label": "timeline of the day" });
  lanes.forEach(([name, eps], i) => {
    const y = top + i * lane;
    root.append(svg("text", { x: 4, y: y + 20, "font-size": 13 }, name));
    for (const e of eps) {
      // an unsure answer (below one chance in two) is drawn faint, and every activity says how sure
      const unsure = e.confidence !== undefined && e.confidence < 0.5;
      // someone there but no interaction is drawn grey: company, not an event
      const fill = e.label === "no interaction" ? "#c8c8c8" : colour(e.label);
      const r = svg("rect", { x: x(e.start), y, width: Math.max(1, x(e.end) - x(e.start)), height: lane - 6, fill, class: "episode", "data-lane": name.toLowerCase(), "fill-opacity": unsure ? 0.35 : 1 });
      // an activity answered with the wearable says so (skeleton+inertial, or inertial alone)
      const from = e.from && e.from !== "skeleton" ? ` (from ${e.from})` : "";
      // and the room the robot said the person was in, when it said
      const room = e.room ? ` in ${e.room}` : "";
      const sure = e.confidence !== undefined && e.label !== "unknown" ? `, ${Math.round(e.confidence * 100)} % sure` : "";
      const label = name === "Together" ? together(e.label) : e.label;
      // several people were in view and none was identified: it may be someone else's
      let whose = "";
      if (e.who === "unknown") {
        r.setAttribute("data-who", "unknown");
        r.setAttribute("stroke", "#333");
        r.setAttribute("stroke-dasharray", "4 2");
        whose = `, someone else in view: perhaps not ${state.person.name}`;
      }
      r.append(svg("title", {}, `${label} ${fmtTime(e.start)} – ${fmtTime(e.end)}${room}${from}${sure}${whose}`));
      root.append(r);
    }
  });
  for (let h = 0; h <= 24; h += 3) {
    const tx = x(start + h * 3600000);
    root.append(svg("line", { x1: tx, x2: tx, y1: top, y2: bottom, stroke: "#ccc" }));
    root.append(svg("text", { x: tx - 8, y: bottom + 18, "font-size": 12 }, `${String(h).padStart(2, "0")}h`));
  }
  $("timeline").replaceChildren(root);
}

document.addEventListener("DOMContentLoaded", () => {
  $("login-form").addEventListener("submit", async (ev) => {
    ev.preventDefault();
    $("login-error").textContent = "";
    try {
      await api("POST", "/v1/login", { username: $("username").value, password: $("password").value });
      $("password").value = "";
      await start();
    } catch (e) {
      $("login-error").textContent = e.message;
    }
  });
  $("logout").addEventListener("click", async () => {
    try { await api("POST", "/v1/logout"); } catch (_) { /* already out */ }
    showLogin();
  });
  $("day").addEventListener("change", () => state.person && loadDay());
  api("GET", "/v1/me").then(() => start(), () => showLogin());
});
