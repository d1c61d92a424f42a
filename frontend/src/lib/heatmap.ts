// A heatmap on a canvas (Chart.js has none): cells coloured with viridis, axes with ticks and
// titles, a colour bar with its unit, and lines and labels drawn over the cells.

import { cellEdges, extent, linearMap, niceTicks, viridis } from "./plot-scale";

export interface HeatmapLine {
  x: readonly number[];
  y: readonly number[];
  color: string;
  label: string;
  dash?: number[];
}

export interface HeatmapText {
  x: number;
  y: number;
  text: string;
}

export interface HeatmapSpec {
  title: string;
  xTitle: string;
  yTitle: string;
  zTitle: string;
  x: readonly number[];
  y: readonly number[];
  /** Values indexed [y][x], already in display units. */
  z: readonly (readonly number[])[];
  lines: readonly HeatmapLine[];
  texts: readonly HeatmapText[];
}

const MARGIN = { left: 64, right: 96, top: 48, bottom: 46 };
const BAR_WIDTH = 16;
const FONT = "12px system-ui, sans-serif";
const TITLE_FONT = "bold 13px system-ui, sans-serif";

interface Frame {
  ctx: CanvasRenderingContext2D;
  width: number;
  height: number;
  px: (x: number) => number;
  py: (y: number) => number;
}

function frame(canvas: HTMLCanvasElement, spec: HeatmapSpec): Frame | null {
  const ctx = canvas.getContext("2d");
  const width = canvas.clientWidth;
  const height = canvas.clientHeight;
  if (!ctx || width === 0 || height === 0) return null;
  const ratio = window.devicePixelRatio || 1;
  canvas.width = Math.round(width * ratio);
  canvas.height = Math.round(height * ratio);
  ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
  ctx.clearRect(0, 0, width, height);
  const xs = cellEdges(spec.x);
  const ys = cellEdges(spec.y);
  const px = linearMap(xs[0] ?? 0, xs[xs.length - 1] ?? 1, MARGIN.left, width - MARGIN.right);
  const py = linearMap(ys[0] ?? 0, ys[ys.length - 1] ?? 1, height - MARGIN.bottom, MARGIN.top);
  return { ctx, width, height, px, py };
}

function drawCells(f: Frame, spec: HeatmapSpec, zMin: number, zMax: number): void {
  const xs = cellEdges(spec.x);
  const ys = cellEdges(spec.y);
  const scale = linearMap(zMin, zMax, 0, 1);
  spec.z.forEach((row, j) => {
    const top = f.py(ys[j + 1] ?? 0);
    const bottom = f.py(ys[j] ?? 0);
    row.forEach((value, i) => {
      const [r, g, b] = viridis(scale(value));
      f.ctx.fillStyle = Number.isFinite(value) ? `rgb(${r},${g},${b})` : "#ccc";
      const left = f.px(xs[i] ?? 0);
      f.ctx.fillRect(left, top, f.px(xs[i + 1] ?? 0) - left + 0.5, bottom - top + 0.5);
    });
  });
}

function drawAxes(f: Frame, spec: HeatmapSpec): void {
  const { ctx } = f;
  const [x0, x1] = [spec.x[0] ?? 0, spec.x[spec.x.length - 1] ?? 1];
  const [y0, y1] = [spec.y[0] ?? 0, spec.y[spec.y.length - 1] ?? 1];
  ctx.fillStyle = ctx.strokeStyle = "#333";
  ctx.font = FONT;
  ctx.textAlign = "center";
  ctx.textBaseline = "top";
  for (const tick of niceTicks(x0, x1, 6)) {
    ctx.fillRect(f.px(tick), f.height - MARGIN.bottom, 1, 4);
    ctx.fillText(String(tick), f.px(tick), f.height - MARGIN.bottom + 6);
  }
  ctx.fillText(spec.xTitle, (MARGIN.left + f.width - MARGIN.right) / 2, f.height - 18);
  ctx.textAlign = "right";
  ctx.textBaseline = "middle";
  for (const tick of niceTicks(y0, y1, 6)) {
    ctx.fillRect(MARGIN.left - 4, f.py(tick), 4, 1);
    ctx.fillText(String(tick), MARGIN.left - 6, f.py(tick));
  }
  verticalText(ctx, spec.yTitle, 14, (MARGIN.top + f.height - MARGIN.bottom) / 2);
  ctx.strokeRect(MARGIN.left, MARGIN.top, f.width - MARGIN.left - MARGIN.right, f.height - MARGIN.top - MARGIN.bottom);
  ctx.font = TITLE_FONT;
  ctx.textAlign = "center";
  ctx.textBaseline = "top";
  ctx.fillText(spec.title, f.width / 2, 6);
}

function verticalText(ctx: CanvasRenderingContext2D, text: string, x: number, y: number): void {
  ctx.save();
  ctx.translate(x, y);
  ctx.rotate(-Math.PI / 2);
  ctx.textAlign = "center";
  ctx.textBaseline = "middle";
  ctx.fillText(text, 0, 0);
  ctx.restore();
}

function drawColourBar(f: Frame, spec: HeatmapSpec, zMin: number, zMax: number): void {
  const { ctx } = f;
  const left = f.width - MARGIN.right + 14;
  const top = MARGIN.top;
  const bottom = f.height - MARGIN.bottom;
  for (let y = top; y < bottom; y += 1) {
    const [r, g, b] = viridis((bottom - y) / (bottom - top));
    ctx.fillStyle = `rgb(${r},${g},${b})`;
    ctx.fillRect(left, y, BAR_WIDTH, 1.5);
  }
  ctx.strokeStyle = ctx.fillStyle = "#333";
  ctx.strokeRect(left, top, BAR_WIDTH, bottom - top);
  const at = linearMap(zMin, zMax, bottom, top);
  ctx.font = FONT;
  ctx.textAlign = "left";
  ctx.textBaseline = "middle";
  for (const tick of niceTicks(zMin, zMax, 6)) {
    if (tick < zMin || tick > zMax) continue;
    ctx.fillRect(left + BAR_WIDTH, at(tick), 4, 1);
    ctx.fillText(String(tick), left + BAR_WIDTH + 6, at(tick));
  }
  verticalText(ctx, spec.zTitle, f.width - 12, (top + bottom) / 2);
}

function drawOverlays(f: Frame, spec: HeatmapSpec): void {
  const { ctx } = f;
  ctx.save();
  ctx.beginPath();
  ctx.rect(MARGIN.left, MARGIN.top, f.width - MARGIN.left - MARGIN.right, f.height - MARGIN.top - MARGIN.bottom);
  ctx.clip();
  for (const line of spec.lines) {
    ctx.strokeStyle = line.color;
    ctx.lineWidth = 2;
    ctx.setLineDash(line.dash ?? []);
    ctx.beginPath();
    line.x.forEach((x, k) => (k === 0 ? ctx.moveTo(f.px(x), f.py(line.y[k] ?? 0)) : ctx.lineTo(f.px(x), f.py(line.y[k] ?? 0))));
    ctx.stroke();
  }
  ctx.setLineDash([]);
  ctx.font = "bold 12px system-ui, sans-serif";
  ctx.textAlign = "center";
  ctx.textBaseline = "middle";
  ctx.lineWidth = 3;
  ctx.strokeStyle = "rgba(255,255,255,0.85)";
  ctx.fillStyle = "#111";
  for (const label of spec.texts) {
    ctx.strokeText(label.text, f.px(label.x), f.py(label.y));
    ctx.fillText(label.text, f.px(label.x), f.py(label.y));
  }
  ctx.restore();
}

function drawLegend(f: Frame, spec: HeatmapSpec): void {
  const { ctx } = f;
  ctx.font = FONT;
  ctx.textBaseline = "middle";
  ctx.textAlign = "left";
  let x = MARGIN.left;
  for (const line of spec.lines) {
    ctx.strokeStyle = line.color === "#fff" || line.color === "white" ? "#333" : line.color;
    ctx.lineWidth = 2;
    ctx.setLineDash(line.dash ?? []);
    ctx.beginPath();
    ctx.moveTo(x, 32);
    ctx.lineTo(x + 24, 32);
    ctx.stroke();
    ctx.setLineDash([]);
    ctx.fillStyle = "#333";
    ctx.fillText(line.label, x + 30, 32);
    x += 40 + ctx.measureText(line.label).width;
  }
}

/** Draws the heatmap into `canvas` at its current CSS size. */
export function drawHeatmap(canvas: HTMLCanvasElement, spec: HeatmapSpec): void {
  const f = frame(canvas, spec);
  if (!f) return;
  const [zMin, zMax] = extent(spec.z);
  drawCells(f, spec, zMin, zMax);
  drawAxes(f, spec);
  drawColourBar(f, spec, zMin, zMax);
  drawOverlays(f, spec);
  drawLegend(f, spec);
}

/** A heatmap in a box appended to `parent`, redrawn when the box changes size; returns a stop function. */
export function heatmapIn(parent: HTMLElement, testid: string, spec: HeatmapSpec): () => void {
  const canvas = document.createElement("canvas");
  canvas.className = "heatmap";
  canvas.setAttribute("role", "img");
  canvas.setAttribute("aria-label", `${spec.title}: ${spec.zTitle} over ${spec.xTitle} and ${spec.yTitle}`);
  const box = document.createElement("div");
  box.className = "chart tall";
  box.dataset.testid = testid;
  box.appendChild(canvas);
  parent.appendChild(box);
  const observer = new ResizeObserver(() => drawHeatmap(canvas, spec));
  observer.observe(box);
  drawHeatmap(canvas, spec);
  return () => observer.disconnect();
}
