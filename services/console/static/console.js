// The console's page: a WebSocket to the console service, its updates drawn, the controls
// sent. Every timeline entry keeps when it was shown (data-shown-at, epoch ms, from the
// browser's clock), and window.tandemConsole keeps the changes of the main readouts, for
// tests and measurements.

import { drawCell, enableTurning, setView } from "./cell.js";
import { drawGraph, updateGraph } from "./graph.js";

const $ = (id) => document.getElementById(id);
const CONTROL_IDS = ["estop", "pause", "resume", "restart", "unblock", "inject"];
const TIMELINE_LENGTH = 300;
const trace = { changes: [], stopClickedAt: null, connections: 0, replies: [] };
window.tandemConsole = trace;

let socket = null;
let role = null;
let lastEvent = 0;
let requests = 0;

function epochMs() {
  return performance.timeOrigin + performance.now();
}

function setText(id, text) {
  const node = $(id);
  if (node.textContent === text) return;
  node.textContent = text;
  trace.changes.push({ id, text, at: epochMs() });
}

function setConnection(up, text) {
  const node = $("connection");
  node.textContent = text;
  node.className = up ? "up" : "down";
}

// --- updates from the console -------------------------------------------------------------

function onState(update) {
  setText("suggestion", update.suggestion);
  setText("waiting", update.waiting);
  if (update.mode === undefined) return;
  setText("mode", update.paused ? `${update.mode}, paused` : update.mode);
  $("mode").className = update.mode;
  const cost = update.remaining_cost;
  setText("remaining-cost", cost < 0 ? "none" : String(Math.round(cost * 100) / 100));
  $("elapsed").textContent = `${update.elapsed_s.toFixed(1)} s`;
  $("plan").textContent = update.plan.join(" → ") || "-";
  $("task").textContent = `task ${update.task}`;
  setText("run", update.run || "-");
  updateGraph($("graph"), update);
}

function onEvent(update) {
  if (update.seq <= lastEvent) return; // in the snapshot already
  lastEvent = update.seq;
  const item = document.createElement("li");
  item.className = update.kind;
  if (update.kind === "service") item.classList.add(update.text); // up or down
  item.dataset.seq = update.seq;
  item.dataset.shownAt = String(epochMs());
  for (const [name, text] of [["t", `${update.t.toFixed(2)} s`], ["who", update.who], ["text", update.text]]) {
    const cell = document.createElement("span");
    cell.className = name;
    cell.textContent = text;
    item.appendChild(cell);
  }
  const list = $("timeline");
  list.prepend(item);
  while (list.children.length > TIMELINE_LENGTH) list.lastElementChild.remove();
}

function onService(row) {
  const body = $("services").tBodies[0];
  let line = $(`service-${row.name}`);
  if (!line) {
    line = document.createElement("tr");
    line.id = `service-${row.name}`;
    for (const name of ["name", "alive", "uptime", "errors", "last-error", "health"]) {
      const cell = document.createElement("td");
      cell.className = name;
      line.appendChild(cell);
    }
    body.appendChild(line);
  }
  const cells = line.children;
  cells[0].textContent = row.name;
  cells[1].textContent = row.alive ? "up" : "down";
  cells[1].className = `alive ${row.alive ? "up" : "down"}`;
  line.dataset.alive = row.alive ? "up" : "down";
  cells[2].textContent = row.uptime_s === undefined ? "-" : `${row.uptime_s.toFixed(0)} s`;
  cells[3].textContent = String(row.errors);
  cells[4].textContent = row.last_error || "";
  const health = Object.entries(row.health || {}).slice(0, 6);
  cells[5].textContent = health.map(([key, value]) => `${key}: ${value}`).join(", ");
}

function apply(update) {
  switch (update.type) {
    case "state": onState(update); break;
    case "event": onEvent(update); break;
    case "service": onService(update.service); break;
    case "cell": drawCell($("cell"), update); break;
    case "graph": drawGraph($("graph"), update.layout); break;
  }
}

function onReply(reply) {
  trace.replies.push(reply);
  const result = $("control-result");
  result.textContent = reply.ok ? reply.done : `refused: ${reply.error}`;
  result.className = reply.ok ? "" : "error";
  if (reply.login) start();
}

// --- connection ---------------------------------------------------------------------------

function connect() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  socket = new WebSocket(`${scheme}://${location.host}/ws${location.search}`);
  socket.onopen = () => { trace.connections += 1; setConnection(true, "live"); };
  socket.onmessage = (message) => {
    const data = JSON.parse(message.data);
    if (data.hello) {
      role = data.hello.role;
      $("role").textContent = role;
      $("logout").hidden = !data.hello.login;
      for (const id of CONTROL_IDS) $(id).disabled = role !== "operator";
    } else if (data.updates) {
      data.updates.forEach(apply);
    } else if (data.reply) {
      onReply(data.reply);
    }
  };
  socket.onclose = () => {
    setConnection(false, "reconnecting…");
    socket = null;
    setTimeout(start, 500);
  };
}

async function start() {
  let answer;
  try {
    answer = await fetch(`/api/session${location.search}`);
  } catch {
    setConnection(false, "console unreachable, retrying…");
    setTimeout(start, 1000);
    return;
  }
  if (answer.status === 401) {
    setConnection(false, "log in");
    $("login").hidden = false;
    $("console").hidden = true;
    return;
  }
  $("login").hidden = true;
  $("console").hidden = false;
  const session = await answer.json();
  $("inject-controls").hidden = !session.test_cell;
  if (!socket) connect();
}

function send(control, fields = {}) {
  if (!socket || socket.readyState !== WebSocket.OPEN) {
    onReply({ ok: false, error: "not connected" });
    return;
  }
  requests += 1;
  socket.send(JSON.stringify({ control, request: String(requests), ...fields }));
}

enableTurning($("cell"));
for (const name of ["person", "above", "side"]) {
  $(`view-${name}`).addEventListener("click", () => setView($("cell"), name));
}
$("estop").addEventListener("click", () => {
  trace.stopClickedAt = epochMs();
  send("stop");
});
$("pause").addEventListener("click", () => send("pause"));
$("resume").addEventListener("click", () => send("resume"));
$("restart").addEventListener("click", () => {
  if (confirm("Start the task over? The planner's journal is set aside.")) send("restart");
});
$("unblock").addEventListener("click", () => send("unblock"));
$("inject").addEventListener("click", () => send("inject", { label: $("inject-label").value, confidence: 1.0 }));
$("login").addEventListener("submit", async (event) => {
  event.preventDefault();
  const answer = await fetch("/api/login", {
    method: "POST",
    headers: { "Content-Type": "application/json" },
    body: JSON.stringify({ user: $("login-user").value, password: $("login-password").value }),
  });
  if (answer.ok) {
    $("login-error").textContent = "";
    $("login-password").value = "";
    start();
  } else {
    $("login-error").textContent = (await answer.json()).error;
  }
});
$("logout").addEventListener("click", async () => {
  await fetch("/api/logout", { method: "POST" });
  if (socket) socket.close();
});

start();
