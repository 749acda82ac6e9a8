// The AND/OR graph as SVG: the console's layout (positions in [0, 1]) drawn once, then the
// planner's labels (solved/consumed nodes, active/done/blocked hyperarcs, the steps finished
// of each hyperarc under way, the plan's order and the actions under way) applied on every
// state.

const NS = "http://www.w3.org/2000/svg";
const WIDTH = 1000;
const HEIGHT = 560;
const MARGIN = 40;

function element(name, attributes, parent) {
  const node = document.createElementNS(NS, name);
  for (const [key, value] of Object.entries(attributes)) node.setAttribute(key, value);
  if (parent) parent.appendChild(node);
  return node;
}

function place(x, y) {
  return [MARGIN + x * (WIDTH - 2 * MARGIN), MARGIN + y * (HEIGHT - 2 * MARGIN)];
}

export function drawGraph(svg, layout) {
  svg.replaceChildren();
  if (!layout) {
    element("text", { x: 20, y: 40 }, svg).textContent = "no task file: the graph's labels only";
    return;
  }
  const nodes = new Map(layout.nodes.map((node) => [node.name, place(node.x, node.y)]));
  const edges = element("g", {}, svg);
  for (const arc of layout.hyperarcs) {
    const [ax, ay] = place(arc.x, arc.y);
    const [px, py] = nodes.get(arc.parent);
    const group = element("g", { "data-arc": arc.name }, edges);
    element("path", { class: "edge", d: `M${ax},${ay} L${px},${py + 14}` }, group);
    for (const child of arc.children) {
      const [cx, cy] = nodes.get(child);
      element("path", { class: "edge", d: `M${cx},${cy - 14} L${ax},${ay}` }, group);
    }
  }
  for (const arc of layout.hyperarcs) {
    const [ax, ay] = place(arc.x, arc.y);
    const group = element(
      "g", { class: "arc", id: `arc-${arc.name}`, "data-arc": arc.name, "data-steps": arc.actions.length }, svg,
    );
    element("title", {}, group).textContent =
      `${arc.name} (cost ${arc.cost}): ${arc.actions.join("; ")}`;
    element("circle", { cx: ax, cy: ay, r: 9 }, group);
    element("text", { x: ax + 24, y: ay + 4 }, group).textContent = `${arc.name} · ${arc.cost}`;
    element("text", { class: "progress", x: ax + 24, y: ay - 10 }, group);
    element("text", { class: "order", x: ax - 22, y: ay + 5 }, group);
    element("text", { class: "doing", x: ax, y: ay + 24 }, group);
  }
  for (const node of layout.nodes) {
    const [x, y] = place(node.x, node.y);
    const group = element("g", { class: "node", id: `node-${node.name}` }, svg);
    const label = node.name.replaceAll("_", " ");
    const width = Math.max(90, label.length * 7.2 + 16);
    element("rect", { x: x - width / 2, y: y - 14, width, height: 28, rx: 6 }, group);
    element("text", { x, y }, group).textContent = label;
  }
}

export function updateGraph(svg, state) {
  for (const [name, label] of Object.entries(state.nodes || {})) {
    const node = svg.querySelector(`#node-${CSS.escape(name)}`);
    if (node) node.setAttribute("class", `node ${label}`);
  }
  const order = new Map((state.plan || []).map((name, index) => [name, index + 1]));
  const doing = new Map();
  for (const action of state.next || []) {
    const text = `${action.started ? "▶ " : ""}${action.action} (${action.agent})`;
    doing.set(action.hyperarc, [...(doing.get(action.hyperarc) || []), text]);
  }
  for (const [name, label] of Object.entries(state.hyperarcs || {})) {
    const arc = svg.querySelector(`#arc-${CSS.escape(name)}`);
    if (!arc) continue;
    arc.setAttribute("class", `arc ${label}`);
    arc.querySelector(".order").textContent = order.has(name) ? String(order.get(name)) : "";
    arc.querySelector(".doing").textContent = (doing.get(name) || []).join(", ");
    const finished = (state.progress || {})[name];
    const steps = arc.dataset.steps;
    arc.querySelector(".progress").textContent =
      label === "done" ? `${steps}/${steps}` : finished === undefined ? "" : `${finished}/${steps}`;
    for (const edge of svg.querySelectorAll(`g[data-arc="${CSS.escape(name)}"] .edge`)) {
      edge.setAttribute("class", `edge ${label}`);
    }
  }
}
