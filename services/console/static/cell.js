// The cell in 3D, drawn in an SVG: Baxter's arms from its joint states, the table, the
// objects and the person's hand and forearm, in the world frame (x forward from the robot,
// y to its left, z up) [m], seen by an orthographic camera that a drag turns.

const TABLE = { x: [0.4, 1.2], y: [-0.8, 0.8] }; // the shipped cells' table [m, world frame]
const CENTRE = [0.55, 0.0, 0.0]; // the point the camera looks at [m]
const SCALE = 190; // [px/m]
const VIEW = { width: 400, height: 400 };
export const VIEWS = {
  person: { azimuth: 0.0, elevation: 0.55 }, // from behind the person, above the table [rad]
  above: { azimuth: 0.0, elevation: Math.PI / 2 - 1e-3 },
  side: { azimuth: -Math.PI / 2, elevation: 0.2 },
};

export const camera = { ...VIEWS.person };
let last = null; // the last cell update, redrawn when the camera turns

function project([x, y, z]) {
  // screen right r = (-sin a, cos a, 0); screen up u = (-sin e cos a, -sin e sin a, cos e);
  // depth along the direction to the camera d = (cos e cos a, cos e sin a, sin e)
  const [a, e] = [camera.azimuth, camera.elevation];
  const [px, py, pz] = [x - CENTRE[0], y - CENTRE[1], z - CENTRE[2]];
  const right = -Math.sin(a) * px + Math.cos(a) * py;
  const up = -Math.sin(e) * Math.cos(a) * px - Math.sin(e) * Math.sin(a) * py + Math.cos(e) * pz;
  const depth = Math.cos(e) * Math.cos(a) * px + Math.cos(e) * Math.sin(a) * py + Math.sin(e) * pz;
  return [VIEW.width / 2 + SCALE * right, VIEW.height * 0.55 - SCALE * up, depth];
}

function element(name, attributes, parent) {
  const node = document.createElementNS("http://www.w3.org/2000/svg", name);
  for (const [key, value] of Object.entries(attributes)) node.setAttribute(key, value);
  parent.appendChild(node);
  return node;
}

function points(line) {
  return line.map((point) => project(point).slice(0, 2).map((v) => v.toFixed(1)).join(",")).join(" ");
}

function meanDepth(line) {
  return line.reduce((sum, point) => sum + project(point)[2], 0) / line.length;
}

// Everything drawn, nearest the camera last.
export function drawCell(svg, cell) {
  last = cell;
  svg.replaceChildren();
  const height = cell.table_height ?? -0.2;
  const corners = [
    [TABLE.x[0], TABLE.y[0], height], [TABLE.x[1], TABLE.y[0], height],
    [TABLE.x[1], TABLE.y[1], height], [TABLE.x[0], TABLE.y[1], height],
  ];
  element("polygon", { class: "table", points: points(corners) }, svg);
  const shapes = []; // [depth, draw]
  const robot = cell.robot;
  if (robot) {
    shapes.push([meanDepth(robot.head), () => element("polyline", { class: "torso", points: points(robot.head) }, svg)]);
    for (const arm of ["left", "right"]) {
      shapes.push([meanDepth(robot[arm]), () => {
        element("polyline", { class: `arm ${arm}`, id: `arm-${arm}`, points: points(robot[arm]) }, svg);
        for (const finger of robot[`${arm}_fingers`]) {
          element("polyline", { class: `finger ${arm}`, points: points(finger) }, svg);
        }
      }]);
    }
  }
  for (const object of cell.objects) {
    const at = [object.x, object.y, object.z];
    shapes.push([project(at)[2], () => {
      const [sx, sy] = project(at);
      element("circle", { cx: sx, cy: sy, r: 6, class: object.held_by ? "object held" : "object" }, svg);
      const label = element("text", { x: sx + 8, y: sy + 4 }, svg);
      label.textContent = object.name + (object.held_by ? ` (${object.held_by})` : "");
    }]);
  }
  const hand = cell.hand;
  if (hand) {
    const wrist = [hand.x, hand.y, hand.z];
    const elbow = [hand.elbow_x, hand.elbow_y, hand.elbow_z];
    shapes.push([meanDepth([wrist, elbow]), () => {
      element("polyline", { class: "forearm", points: points([elbow, wrist]) }, svg);
      const [hx, hy] = project(wrist);
      element("circle", { class: `hand ${hand.grip}`, id: "hand", cx: hx, cy: hy, r: 9 }, svg);
      const label = element("text", { x: hx + 11, y: hy + 14 }, svg);
      label.textContent = `hand, ${hand.grip}` + (hand.action ? `: ${hand.action}` : "");
    }]);
  }
  shapes.sort((first, second) => first[0] - second[0]).forEach(([, draw]) => draw());
  if (!robot) {
    element("text", { x: 12, y: 20 }, svg).textContent = "no joint state yet";
  }
}

// A drag turns the camera about the vertical (left-right) and tilts it (up-down).
export function enableTurning(svg) {
  let from = null;
  svg.addEventListener("pointerdown", (event) => {
    from = [event.clientX, event.clientY];
    svg.setPointerCapture(event.pointerId);
  });
  svg.addEventListener("pointermove", (event) => {
    if (!from) return;
    camera.azimuth -= (event.clientX - from[0]) * 0.01;
    camera.elevation = Math.min(Math.PI / 2 - 1e-3, Math.max(-0.2, camera.elevation + (event.clientY - from[1]) * 0.01));
    from = [event.clientX, event.clientY];
    if (last) drawCell(svg, last);
  });
  svg.addEventListener("pointerup", () => { from = null; });
}

export function setView(svg, name) {
  Object.assign(camera, VIEWS[name]);
  if (last) drawCell(svg, last);
}
