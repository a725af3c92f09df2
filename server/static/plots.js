// Live plots of one robot over the last WINDOW_S seconds of telemetry, on one canvas: commanded vs
// measured vx and yaw rate, a foot-contact strip in the layout of the paper's Fig. 5 (one row per
// foot, dark while on the ground) with the detected gait, the mode as a coloured band, and the
// round-trip latency. Time runs on the robot's clock (telemetry `time`), 0 = the newest sample.
"use strict";

const WINDOW_S = 20;
const MODE_COLOURS = { policy: "#43a047", plan_buffer: "#fb8c00", safe: "#e53935", stand: "#1e88e5" };
const FEET = ["FR", "FL", "RR", "RL"];
const PLOT = { left: 58, right: 12, top: 8, gap: 14, axis: 22 };
const PANELS = [ // name, height px
  ["vx", 90], ["yaw", 90], ["contacts", 64], ["mode", 16], ["latency", 70],
];

class TelemetryPlots {
  constructor(canvas) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.samples = [];
    this.swaps = []; // [time, label] where the serving checkpoint changed
    this.pending = false;
  }

  /** One telemetry sample; `label` names its checkpoint (marked where it changes). */
  push(t, label = "") {
    const last = this.samples[this.samples.length - 1];
    if (last && t.time <= last.time) {
      if (t.time < last.time - 1) this.samples = []; // the robot restarted: its clock went back
      else return;
    }
    if (last && last.checkpoint_id && t.checkpoint_id && t.checkpoint_id !== last.checkpoint_id) {
      this.swaps.push([t.time, label || t.checkpoint_id]);
    }
    this.samples.push({
      time: t.time, goalVx: t.goal[0], vx: t.base_lin_vel[0], goalYaw: t.goal[1], yaw: t.base_ang_vel[2],
      contacts: t.contacts, mode: t.mode, latency: t.latency_ms, gait: t.gait || "", checkpoint_id: t.checkpoint_id,
    });
    const oldest = t.time - WINDOW_S;
    while (this.samples.length && this.samples[0].time < oldest) this.samples.shift();
    this.swaps = this.swaps.filter(([time]) => time >= oldest);
    this.canvas.dataset.samples = String(this.samples.length);
    this.canvas.dataset.swaps = String(this.swaps.length);
    if (!this.pending) {
      this.pending = true;
      requestAnimationFrame(() => { this.pending = false; this.draw(); });
    }
  }

  layout() {
    let y = PLOT.top;
    const out = {};
    for (const [name, h] of PANELS) { out[name] = [y, h]; y += h + PLOT.gap; }
    return out;
  }

  x(time) {
    const now = this.samples[this.samples.length - 1].time;
    const w = this.canvas.width - PLOT.left - PLOT.right;
    return PLOT.left + ((time - now + WINDOW_S) / WINDOW_S) * w;
  }

  // Two series against a y axis with ticks and a unit label.
  lines(top, h, title, series, floor) {
    const ctx = this.ctx;
    let lo = floor[0], hi = floor[1];
    for (const s of this.samples) for (const [key] of series) {
      const v = s[key];
      if (v >= 0 || key !== "latency") { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    }
    const y = (v) => top + h - ((v - lo) / (hi - lo || 1)) * h;
    ctx.strokeStyle = "#999"; ctx.lineWidth = 1;
    ctx.strokeRect(PLOT.left, top, this.canvas.width - PLOT.left - PLOT.right, h);
    ctx.fillStyle = "#444"; ctx.font = "11px system-ui, sans-serif"; ctx.textAlign = "right";
    for (const v of niceTicks(lo, hi, 3)) {
      ctx.fillText(v.toFixed(Math.abs(hi - lo) < 2 ? 1 : 0), PLOT.left - 4, y(v) + 4);
      ctx.strokeStyle = "#eee";
      ctx.beginPath(); ctx.moveTo(PLOT.left + 1, y(v)); ctx.lineTo(this.canvas.width - PLOT.right - 1, y(v)); ctx.stroke();
    }
    ctx.save();
    ctx.translate(12, top + h / 2); ctx.rotate(-Math.PI / 2); ctx.textAlign = "center";
    ctx.fillText(title, 0, 0);
    ctx.restore();
    ctx.textAlign = "left";
    let lx = PLOT.left + 6;
    for (const [key, colour, name, dash] of series) {
      ctx.strokeStyle = colour; ctx.lineWidth = 1.5; ctx.setLineDash(dash || []);
      ctx.beginPath();
      let started = false;
      for (const s of this.samples) {
        const v = s[key];
        if (key === "latency" && v < 0) { started = false; continue; }
        if (!started) { ctx.moveTo(this.x(s.time), y(v)); started = true; } else ctx.lineTo(this.x(s.time), y(v));
      }
      ctx.stroke();
      ctx.setLineDash([]);
      ctx.fillStyle = colour; ctx.fillText(name, lx, top + 12);
      lx += ctx.measureText(name).width + 14;
    }
  }

  // One row per foot, filled while the foot is on the ground (the paper's Fig. 5 layout).
  contacts(top, h) {
    const ctx = this.ctx, rowH = h / 4;
    ctx.font = "11px system-ui, sans-serif"; ctx.textAlign = "right"; ctx.fillStyle = "#444";
    FEET.forEach((foot, k) => ctx.fillText(foot, PLOT.left - 4, top + rowH * k + rowH / 2 + 4));
    ctx.fillStyle = "#263238";
    for (let i = 0; i + 1 < this.samples.length; i++) {
      const s = this.samples[i], x0 = this.x(s.time), x1 = this.x(this.samples[i + 1].time);
      for (let k = 0; k < 4; k++) if (s.contacts[k]) ctx.fillRect(x0, top + rowH * k + 1, Math.max(1, x1 - x0), rowH - 2);
    }
    ctx.strokeStyle = "#999"; ctx.strokeRect(PLOT.left, top, this.canvas.width - PLOT.left - PLOT.right, h);
    const gait = this.samples[this.samples.length - 1].gait;
    ctx.textAlign = "right"; ctx.fillStyle = "#1565c0"; ctx.font = "bold 12px system-ui, sans-serif";
    ctx.fillText(`gait: ${gait || "…"}`, this.canvas.width - PLOT.right - 4, top - 3);
    ctx.textAlign = "left";
  }

  modes(top, h) {
    const ctx = this.ctx;
    for (let i = 0; i + 1 < this.samples.length; i++) {
      const s = this.samples[i], x0 = this.x(s.time), x1 = this.x(this.samples[i + 1].time);
      ctx.fillStyle = MODE_COLOURS[s.mode] || "#999";
      ctx.fillRect(x0, top, Math.max(1, x1 - x0), h);
    }
    ctx.font = "11px system-ui, sans-serif"; ctx.textAlign = "right"; ctx.fillStyle = "#444";
    ctx.fillText("mode", PLOT.left - 4, top + h - 3);
    ctx.textAlign = "left";
    let lx = PLOT.left;
    for (const [mode, colour] of Object.entries(MODE_COLOURS)) {
      ctx.fillStyle = colour; ctx.fillRect(lx, top + h + 3, 10, 8);
      ctx.fillStyle = "#444"; ctx.fillText(mode.replace("_", " "), lx + 13, top + h + 11);
      lx += ctx.measureText(mode).width + 30;
    }
  }

  timeAxis(y) {
    const ctx = this.ctx;
    ctx.fillStyle = "#444"; ctx.font = "11px system-ui, sans-serif"; ctx.textAlign = "center";
    const now = this.samples[this.samples.length - 1].time;
    for (let s = -WINDOW_S; s <= 0; s += 5) ctx.fillText(String(s), this.x(now + s), y);
    ctx.fillText("time (s)", this.canvas.width / 2, y + 14);
    ctx.textAlign = "left";
  }

  draw() {
    if (!this.samples.length) return;
    const ctx = this.ctx;
    ctx.clearRect(0, 0, this.canvas.width, this.canvas.height);
    const at = this.layout();
    this.lines(...at.vx, "vx (m/s)", [["goalVx", "#1565c0", "commanded vx"], ["vx", "#e65100", "measured vx"]], [-0.1, 0.6]);
    this.lines(...at.yaw, "yaw rate (rad/s)", [["goalYaw", "#2e7d32", "commanded", [5, 3]], ["yaw", "#6a1b9a", "measured"]], [-0.3, 0.3]);
    this.contacts(...at.contacts);
    this.modes(...at.mode);
    this.lines(...at.latency, "latency (ms)", [["latency", "#37474f", "round trip"]], [0, 5]);
    const [lt, lh] = at.latency;
    this.timeAxis(lt + lh + 14);
    ctx.strokeStyle = "#5e35b1"; ctx.fillStyle = "#5e35b1"; ctx.setLineDash([3, 3]);
    for (const [time, label] of this.swaps) {
      const x = this.x(time);
      ctx.beginPath(); ctx.moveTo(x, PLOT.top); ctx.lineTo(x, lt + lh); ctx.stroke();
      ctx.fillText(label, x + 3, PLOT.top + 24);
    }
    ctx.setLineDash([]);
  }
}

// About `count` round tick values covering [lo, hi].
function niceTicks(lo, hi, count) {
  const span = hi - lo || 1;
  const raw = span / count, mag = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 5, 10].map((m) => m * mag).find((s) => s >= raw) || raw;
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + 1e-9; v += step) out.push(Math.abs(v) < 1e-12 ? 0 : v);
  return out;
}
