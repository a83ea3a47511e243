// carebridge teleoperation page: opens /v1/teleop/ROBOT (the session cookie authenticates),
// shows the robot's camera (binary frames: 17-byte header + JPEG), who holds the lease, the
// round-trip time and the pose, and drives with held buttons or the keyboard at 20 Hz. With
// nothing pressed it sends heartbeats; the relay stops the robot if they stop for 500 ms.
"use strict";

const $ = (id) => document.getElementById(id);
const robot = new URLSearchParams(location.search).get("robot") || "";
const HEADER = 17;
const TICK_MS = 50;
const HEARTBEAT_MS = 200;

const st = {
  ws: null, state: null, seq: 0, lastSent: 0, wasMoving: false,
  held: new Set(), pointer: null, frameUrl: null, rtt: null, lastEcho: null,
};

function wsUrl() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  return `${scheme}://${location.host}/v1/teleop/${encodeURIComponent(robot)}`;
}

function connect() {
  const ws = new WebSocket(wsUrl());
  ws.binaryType = "arraybuffer";
  st.ws = ws;
  ws.onmessage = (ev) => (typeof ev.data === "string" ? onText(ev.data) : onFrame(ev.data));
  ws.onclose = (ev) => {
    st.state = null;
    render();
    if (ev.code === 4003 || ev.code === 1008) {
      $("error").textContent = "Your session ended; log in again.";
      return;
    }
    $("error").textContent = "Disconnected from the relay; reconnecting…";
    setTimeout(connect, 1000);
  };
  ws.onopen = () => { $("error").textContent = ""; };
}

function send(msg) {
  if (st.ws && st.ws.readyState === WebSocket.OPEN) st.ws.send(JSON.stringify(msg));
}

function onText(text) {
  let m;
  try { m = JSON.parse(text); } catch (_) { return; }
  if (m.type === "state") {
    st.state = m;
    // Only a new echo is a round trip; other state changes repeat the last one.
    if (typeof m.echo_t === "number" && m.echo_t !== st.lastEcho) {
      st.lastEcho = m.echo_t;
      st.rtt = performance.now() - m.echo_t;
    }
    render();
  } else if (m.type === "odom") {
    $("odom").textContent = `x ${m.x.toFixed(2)} m, y ${m.y.toFixed(2)} m, heading ${(m.theta * 180 / Math.PI).toFixed(0)}°`;
    $("odom").dataset.x = String(m.x);
  } else if (m.type === "error") {
    $("error").textContent = m.message;
  }
}

function onFrame(buf) {
  if (buf.byteLength <= HEADER) return;
  const view = new DataView(buf);
  if (view.getUint8(0) !== 1) return;
  const seq = Number(view.getBigUint64(1));
  const captured = Number(view.getBigUint64(9));
  const url = URL.createObjectURL(new Blob([buf.slice(HEADER)], { type: "image/jpeg" }));
  const img = $("video");
  const old = st.frameUrl;
  st.frameUrl = url;
  img.onload = () => { if (old) URL.revokeObjectURL(old); };
  img.src = url;
  img.dataset.seq = String(seq);
  $("frame-info").textContent = `frame ${seq}, ${Math.max(0, Date.now() - captured)} ms old`;
}

function render() {
  const s = st.state;
  const online = !!(s && s.robot_online);
  $("online").textContent = s ? (online ? "robot online" : "robot offline") : "relay offline";
  $("online").className = online ? "live on" : "live";
  $("online").dataset.online = String(online);
  if (s && st.rtt !== null) {
    const total = st.rtt + (s.robot_rtt_ms || 0);
    $("rtt").textContent = `RTT ${total.toFixed(0)} ms`;
    $("rtt").dataset.ms = total.toFixed(1);
  }
  const lease = $("lease");
  const button = $("lease-button");
  if (!s) {
    lease.textContent = "Connecting…";
  } else if (s.you_hold) {
    lease.textContent = "You are driving.";
  } else if (s.holder) {
    lease.textContent = s.queued ? `${s.holder} is driving; you are number ${s.queued} in line.` : `${s.holder} is driving.`;
  } else {
    lease.textContent = "Nobody is driving.";
  }
  lease.dataset.you = String(!!(s && s.you_hold));
  button.textContent = s && s.you_hold ? "Release control" : "Take control";
  $("viewers").textContent = s ? String(s.viewers) : "0";
  if (s) $("velocity").textContent = `${s.linear_x.toFixed(2)} m/s, ${s.angular_z.toFixed(2)} rad/s`;
  document.body.classList.toggle("driving", !!(s && s.you_hold));
}

// The direction asked for now: held keys and the pressed button, each [forward, turn-left].
function direction() {
  let lin = 0, ang = 0;
  const add = ([l, a]) => { lin += l; ang += a; };
  if (st.pointer) add(st.pointer);
  for (const k of st.held) add(KEYS[k]);
  return [Math.max(-1, Math.min(1, lin)), Math.max(-1, Math.min(1, ang))];
}

const KEYS = {
  ArrowUp: [1, 0], KeyW: [1, 0], ArrowDown: [-1, 0], KeyS: [-1, 0],
  ArrowLeft: [0, 1], KeyA: [0, 1], ArrowRight: [0, -1], KeyD: [0, -1],
};

function tick() {
  const s = st.state;
  const now = performance.now();
  if (!s) return;
  if (s.you_hold) {
    const [lin, ang] = direction();
    const moving = lin !== 0 || ang !== 0;
    if (moving || st.wasMoving) {
      const k = Number($("speed").value) / 100;
      st.seq += 1;
      send({
        type: "cmd", seq: st.seq, t: now,
        linear_x: lin * k * s.speed_limits.linear_mps,
        angular_z: ang * k * s.speed_limits.angular_rps,
      });
      st.lastSent = now;
      st.wasMoving = moving;
      return;
    }
  }
  if (now - st.lastSent >= HEARTBEAT_MS) {
    send({ type: "heartbeat", t: now });
    st.lastSent = now;
  }
}

function stopAll() {
  st.held.clear();
  st.pointer = null;
}

function setup() {
  $("robot-name").textContent = robot || "(no robot named)";
  $("lease-button").addEventListener("click", () => {
    const action = st.state && st.state.you_hold ? "release" : "take";
    send({ type: "lease", action });
  });
  for (const b of document.querySelectorAll(".pad button")) {
    const dir = b.dataset.dir.split(",").map(Number);
    b.addEventListener("pointerdown", (e) => { e.preventDefault(); st.pointer = dir; b.setPointerCapture(e.pointerId); });
    for (const ev of ["pointerup", "pointercancel", "lostpointercapture"]) {
      b.addEventListener(ev, () => { st.pointer = null; });
    }
  }
  document.addEventListener("keydown", (e) => {
    if (KEYS[e.code] && !(e.target instanceof HTMLInputElement)) { st.held.add(e.code); e.preventDefault(); }
  });
  document.addEventListener("keyup", (e) => { st.held.delete(e.code); });
  // A hidden or unfocused page must not keep the robot moving.
  window.addEventListener("blur", stopAll);
  document.addEventListener("visibilitychange", () => { if (document.hidden) stopAll(); });
  setInterval(tick, TICK_MS);
  connect();
  render();
}

setup();
