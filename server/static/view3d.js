// Live 3D view of one robot on a 2D canvas: the Go1's own primitive geoms (GET /robot-model, read
// from its MJCF), posed from telemetry (base position and quaternion, joint angles), flat-shaded and
// depth-sorted. Plain canvas, no WebGL: it draws in any browser, headless ones included, and needs
// no library. World frame as in MuJoCo: z up, metres.
"use strict";

const VIEW = {
  fovY: 0.75, // rad
  distance: 1.6, // m, camera to the followed point
  elevation: 0.42, // rad above the horizon
  azimuthOffset: 2.4, // rad from the robot's heading: behind and to its left
  follow: 0.25, // low-pass gain per frame of the camera target and azimuth
  grid: 0.25, // m between grid lines
  gridHalf: 3.0, // m, grid extent around the robot
  light: [0.35, 0.3, 0.89], // unit vector towards the light
  contact: [0.1, 0.85, 0.25], // colour of a foot on the ground
  arrowScale: 1.0, // m of arrow per m/s
};

// Rotations: quaternions wxyz (MuJoCo's convention), matrices row-major [9].

function quatMat([w, x, y, z]) {
  const n = Math.hypot(w, x, y, z) || 1;
  w /= n; x /= n; y /= n; z /= n;
  return [
    1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
    2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
    2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
  ];
}

function axisAngleMat([x, y, z], a) {
  const c = Math.cos(a), s = Math.sin(a), t = 1 - c;
  return [
    t * x * x + c, t * x * y - s * z, t * x * z + s * y,
    t * x * y + s * z, t * y * y + c, t * y * z - s * x,
    t * x * z - s * y, t * y * z + s * x, t * z * z + c,
  ];
}

function matMul(a, b) {
  const out = new Array(9);
  for (let i = 0; i < 3; i++) for (let j = 0; j < 3; j++) {
    out[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
  }
  return out;
}

function matVec(m, [x, y, z]) {
  return [m[0] * x + m[1] * y + m[2] * z, m[3] * x + m[4] * y + m[5] * z, m[6] * x + m[7] * y + m[8] * z];
}

const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const unit = (a) => { const n = Math.hypot(...a) || 1; return [a[0] / n, a[1] / n, a[2] / n]; };

function yawOf([w, x, y, z]) {
  return Math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z));
}

// Meshes in the geom's own frame, with MuJoCo's size conventions (half-sizes; cylinder and capsule
// along z). A face is a list of vertex indices, counter-clockwise seen from outside.

function boxMesh([sx, sy, sz]) {
  const v = [];
  for (const x of [-sx, sx]) for (const y of [-sy, sy]) for (const z of [-sz, sz]) v.push([x, y, z]);
  const faces = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]];
  return { v, faces };
}

// A sphere of radius r whose two hemispheres sit at z = -h and z = +h: a capsule, or a sphere when
// h = 0. Built as a profile of (radius, z) rings from pole to pole, revolved about z.
function roundMesh(r, h, rings = 6, segs = 12) {
  const profile = [];
  for (let i = 1; i < rings; i++) {
    const phi = -Math.PI / 2 + (Math.PI * i) / rings;
    const rho = r * Math.cos(phi), z = r * Math.sin(phi);
    if (Math.abs(phi) < 1e-9 && h > 0) profile.push([rho, -h], [rho, h]); // the cylinder's two rims
    else profile.push([rho, z + (phi < 0 ? -h : h)]);
  }
  const v = [[0, 0, -h - r]];
  for (const [rho, z] of profile) {
    for (let j = 0; j < segs; j++) {
      const th = (2 * Math.PI * j) / segs;
      v.push([rho * Math.cos(th), rho * Math.sin(th), z]);
    }
  }
  const top = v.length;
  v.push([0, 0, h + r]);
  const ring = (i, j) => 1 + i * segs + (j % segs);
  const last = profile.length - 1;
  const faces = [];
  for (let j = 0; j < segs; j++) faces.push([0, ring(0, j + 1), ring(0, j)]);
  for (let i = 0; i < last; i++) {
    for (let j = 0; j < segs; j++) faces.push([ring(i, j), ring(i, j + 1), ring(i + 1, j + 1), ring(i + 1, j)]);
  }
  for (let j = 0; j < segs; j++) faces.push([top, ring(last, j), ring(last, j + 1)]);
  return { v, faces };
}

function cylinderMesh(r, h, segs = 14) {
  const v = [];
  for (let j = 0; j < segs; j++) {
    const th = (2 * Math.PI * j) / segs;
    v.push([r * Math.cos(th), r * Math.sin(th), -h], [r * Math.cos(th), r * Math.sin(th), h]);
  }
  const faces = [];
  for (let j = 0; j < segs; j++) {
    const k = (j + 1) % segs;
    faces.push([2 * j, 2 * k, 2 * k + 1, 2 * j + 1]);
  }
  faces.push([...Array(segs).keys()].map((j) => 2 * (segs - 1 - j)));
  faces.push([...Array(segs).keys()].map((j) => 2 * j + 1));
  return { v, faces };
}

function geomMesh(geom) {
  const [a, b, c] = geom.size;
  switch (geom.type) {
    case "box": return boxMesh([a, b, c]);
    case "sphere": return roundMesh(a, 0);
    case "capsule": return roundMesh(a, b, 6, 10);
    case "cylinder": return cylinderMesh(a, b);
    default: return roundMesh(Math.max(a, b, c), 0); // ellipsoid: not in the Go1
  }
}

class RobotView {
  /** canvas: the <canvas> to draw on; model: GET /robot-model's JSON. */
  constructor(canvas, model) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.model = model;
    this.meshes = model.geoms.map(geomMesh);
    this.geomRot = model.geoms.map((g) => quatMat(g.quat));
    this.bodyRot = model.bodies.map((b) => quatMat(b.quat));
    this.t = null;
    this.target = null; // followed point, m
    this.azimuth = null;
    this.label = "";
    this.frames = 0;
    this.pending = false;
  }

  /** One telemetry sample (the /events JSON); draws on the next animation frame. */
  update(t, label = "") {
    this.t = t;
    this.label = label;
    if (!this.pending) {
      this.pending = true;
      requestAnimationFrame(() => { this.pending = false; this.draw(); });
    }
  }

  // World (position, rotation) of every geom for this pose.
  pose(t) {
    const frames = [];
    for (const [i, body] of this.model.bodies.entries()) {
      let p, r;
      if (body.parent < 0) {
        p = t.base_pos; r = quatMat(t.base_quat);
      } else {
        const [pp, pr] = frames[body.parent];
        p = add(pp, matVec(pr, body.pos)); r = matMul(pr, this.bodyRot[i]);
      }
      if (body.joint !== null) r = matMul(r, axisAngleMat(body.axis, t.joint_pos[body.joint]));
      frames.push([p, r]);
    }
    return this.model.geoms.map((g, i) => {
      const [bp, br] = frames[g.body];
      return [add(bp, matVec(br, g.pos)), matMul(br, this.geomRot[i])];
    });
  }

  camera(t) {
    const base = t.base_pos;
    const heading = yawOf(t.base_quat);
    const want = [base[0], base[1], Math.max(0.15, base[2] * 0.7)];
    if (this.target === null) { this.target = want; this.azimuth = heading + VIEW.azimuthOffset; }
    const k = VIEW.follow;
    this.target = add(this.target, sub(want, this.target).map((d) => d * k));
    let da = heading + VIEW.azimuthOffset - this.azimuth;
    da = Math.atan2(Math.sin(da), Math.cos(da));
    this.azimuth += da * k;
    const ce = Math.cos(VIEW.elevation), se = Math.sin(VIEW.elevation);
    const eye = add(this.target, [VIEW.distance * ce * Math.cos(this.azimuth), VIEW.distance * ce * Math.sin(this.azimuth), VIEW.distance * se]);
    const f = unit(sub(this.target, eye));
    const r = unit(cross(f, [0, 0, 1]));
    const u = cross(r, f);
    const focal = (this.canvas.height / 2) / Math.tan(VIEW.fovY / 2);
    return { eye, f, r, u, focal };
  }

  toCamera(cam, p) {
    const d = sub(p, cam.eye);
    return [dot(d, cam.r), dot(d, cam.u), dot(d, cam.f)];
  }

  toScreen(cam, c) {
    return [this.canvas.width / 2 + (cam.focal * c[0]) / c[2], this.canvas.height / 2 - (cam.focal * c[1]) / c[2]];
  }

  // A world segment, clipped to the near plane; false when wholly behind the camera.
  segment(cam, a, b) {
    let ca = this.toCamera(cam, a), cb = this.toCamera(cam, b);
    const near = 0.05;
    if (ca[2] < near && cb[2] < near) return false;
    if (ca[2] < near || cb[2] < near) {
      const s = (near - ca[2]) / (cb[2] - ca[2]);
      const cut = ca.map((v, i) => v + (cb[i] - v) * s);
      if (ca[2] < near) ca = cut; else cb = cut;
    }
    return [this.toScreen(cam, ca), this.toScreen(cam, cb)];
  }

  line(cam, a, b, color, width = 1) {
    const seg = this.segment(cam, a, b);
    if (!seg) return;
    const ctx = this.ctx;
    ctx.strokeStyle = color;
    ctx.lineWidth = width;
    ctx.beginPath(); ctx.moveTo(...seg[0]); ctx.lineTo(...seg[1]); ctx.stroke();
  }

  drawGrid(cam) {
    const step = VIEW.grid, half = VIEW.gridHalf;
    const cx = Math.round(this.target[0] / step) * step, cy = Math.round(this.target[1] / step) * step;
    for (let k = -half; k <= half + 1e-9; k += step) {
      const major = Math.abs(Math.round((cx + k) / step) % 4) === 0;
      this.line(cam, [cx + k, cy - half, 0], [cx + k, cy + half, 0], major ? "#c8c8c8" : "#e6e6e6");
      const majorY = Math.abs(Math.round((cy + k) / step) % 4) === 0;
      this.line(cam, [cx - half, cy + k, 0], [cx + half, cy + k, 0], majorY ? "#c8c8c8" : "#e6e6e6");
    }
  }

  // The commanded velocity as the path it asks for over the next second (vx along the heading,
  // turning at the commanded yaw rate), with a head; the measured velocity as a thin straight arrow.
  drawVelocities(cam, t) {
    const p0 = [t.base_pos[0], t.base_pos[1], 0.005];
    let heading = yawOf(t.base_quat);
    const [vx, yawRate] = t.goal;
    const path = [p0];
    for (let i = 1; i <= 20; i++) {
      const dt = 0.05 * VIEW.arrowScale;
      const last = path[path.length - 1];
      path.push([last[0] + vx * dt * Math.cos(heading), last[1] + vx * dt * Math.sin(heading), 0.005]);
      heading += yawRate * 0.05;
    }
    for (let i = 1; i < path.length; i++) this.line(cam, path[i - 1], path[i], "#1565c0", 3);
    const tip = path[path.length - 1], back = path[path.length - 3];
    const dir = unit(sub(tip, back)), side = [-dir[1], dir[0], 0];
    if (Math.hypot(vx, yawRate) > 1e-3) {
      for (const s of [1, -1]) this.line(cam, tip, add(tip, add(dir.map((d) => -0.08 * d), side.map((d) => 0.05 * s * d))), "#1565c0", 3);
    }
    const rot = quatMat(t.base_quat);
    const v = matVec(rot, t.base_lin_vel);
    this.line(cam, p0, [p0[0] + v[0] * VIEW.arrowScale, p0[1] + v[1] * VIEW.arrowScale, 0.005], "#e65100", 2);
  }

  drawContacts(cam, t, posed) {
    const ctx = this.ctx;
    for (const [i, g] of this.model.geoms.entries()) {
      if (g.foot === null || !t.contacts[g.foot]) continue;
      const c = posed[i][0];
      ctx.fillStyle = "rgba(30, 180, 60, 0.35)";
      ctx.beginPath();
      for (let k = 0; k <= 16; k++) {
        const a = (2 * Math.PI * k) / 16;
        const cc = this.toCamera(cam, [c[0] + 0.05 * Math.cos(a), c[1] + 0.05 * Math.sin(a), 0.002]);
        if (cc[2] < 0.05) return;
        const [x, y] = this.toScreen(cam, cc);
        if (k === 0) ctx.moveTo(x, y); else ctx.lineTo(x, y);
      }
      ctx.fill();
    }
  }

  drawRobot(cam, t, posed) {
    const faces = [];
    for (const [i, g] of this.model.geoms.entries()) {
      const [gp, gr] = posed[i];
      const mesh = this.meshes[i];
      const world = mesh.v.map((v) => add(gp, matVec(gr, v)));
      const cam3 = world.map((w) => this.toCamera(cam, w));
      const onGround = g.foot !== null && t.contacts[g.foot];
      const rgb = onGround ? VIEW.contact : g.rgba;
      for (const face of mesh.faces) {
        if (face.some((k) => cam3[k][2] < 0.05)) continue;
        const a = world[face[0]], b = world[face[1]], c = world[face[2]];
        let n = cross(sub(b, a), sub(c, a));
        if (Math.hypot(...n) < 1e-12) continue;
        n = unit(n);
        const centre = face.reduce((s, k) => add(s, world[k]), [0, 0, 0]).map((x) => x / face.length);
        if (dot(n, sub(cam.eye, centre)) <= 0) continue; // faces away
        const depth = face.reduce((s, k) => s + cam3[k][2], 0) / face.length;
        const shade = 0.35 + 0.65 * Math.max(0, dot(n, VIEW.light));
        faces.push([depth, face.map((k) => this.toScreen(cam, cam3[k])), rgb.slice(0, 3).map((x) => Math.round(255 * Math.min(1, x * shade + 0.04)))]);
      }
    }
    faces.sort((x, y) => y[0] - x[0]);
    const ctx = this.ctx;
    for (const [, pts, [r, g, b]] of faces) {
      ctx.fillStyle = `rgb(${r},${g},${b})`;
      ctx.strokeStyle = ctx.fillStyle;
      ctx.lineWidth = 0.6;
      ctx.beginPath();
      pts.forEach(([x, y], k) => (k === 0 ? ctx.moveTo(x, y) : ctx.lineTo(x, y)));
      ctx.closePath();
      ctx.fill();
      ctx.stroke(); // closes the hairline gaps between neighbouring faces
    }
  }

  draw() {
    const t = this.t;
    if (!t || !t.base_pos || !t.joint_pos) return;
    const ctx = this.ctx, w = this.canvas.width, h = this.canvas.height;
    ctx.fillStyle = "#f7f9fc";
    ctx.fillRect(0, 0, w, h);
    const cam = this.camera(t);
    const posed = this.pose(t);
    this.drawGrid(cam);
    this.drawContacts(cam, t, posed);
    this.drawVelocities(cam, t);
    this.drawRobot(cam, t, posed);
    ctx.fillStyle = "#333";
    ctx.font = "12px system-ui, sans-serif";
    ctx.fillText(`${t.robot_id} · ${t.mode}${t.gait ? " · " + t.gait : ""}${t.fallen ? " · FALLEN" : ""}`, 8, 16);
    ctx.fillText(this.label, 8, 32);
    ctx.fillStyle = "#1565c0"; ctx.fillText("— commanded", 8, h - 10);
    ctx.fillStyle = "#e65100"; ctx.fillText("— measured velocity", 104, h - 10);
    this.frames += 1;
    this.canvas.dataset.frames = String(this.frames); // what was drawn, for tests and tooling
    this.canvas.dataset.checkpoint = t.checkpoint_id || "";
  }
}
