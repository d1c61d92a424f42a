// Figures as files: a Chart.js chart as PNG (its canvas on white) and as SVG, drawn from the
// chart's own layout (plot area, scales and ticks, legend, every element's position and
// resolved colour), so both files show what the page shows, axis titles and units included.
// Also the `markers` plugin (labelled vertical lines, e.g. toe-off), drawn in both.

import { Chart, type ChartConfiguration, type ChartType, type Plugin } from "chart.js";
import { el } from "./dom";

export interface Marker {
  x: number;
  color: string;
  label?: string;
  dash?: number[];
}

export interface MarkerOptions {
  lines?: Marker[];
}

declare module "chart.js" {
  interface PluginOptionsByType<TType extends ChartType> {
    /** Vertical lines at data x positions (see chart-export.ts). */
    markers?: MarkerOptions;
  }
}

/** Where the k-th marker's label goes: one line below the previous one's, so close lines stay legible. */
function labelY(top: number, k: number): number {
  return top + 11 + 12 * k;
}

function markerLines(chart: Chart): Marker[] {
  const options = chart.options.plugins as { markers?: MarkerOptions } | undefined;
  return options?.markers?.lines ?? [];
}

/** Draws `options.plugins.markers.lines` across the plot area, labelled at the top. */
export const markersPlugin: Plugin = {
  id: "markers",
  afterDatasetsDraw(chart) {
    const scale = chart.scales.x;
    if (!scale) return;
    const { ctx, chartArea: area } = chart;
    ctx.save();
    for (const [k, line] of markerLines(chart).entries()) {
      const px = scale.getPixelForValue(line.x);
      if (!Number.isFinite(px) || px < area.left || px > area.right) continue;
      ctx.strokeStyle = line.color;
      ctx.fillStyle = line.color;
      ctx.lineWidth = 1;
      ctx.setLineDash(line.dash ?? [4, 3]);
      ctx.beginPath();
      ctx.moveTo(px, area.top);
      ctx.lineTo(px, area.bottom);
      ctx.stroke();
      if (line.label) {
        ctx.font = "11px sans-serif";
        ctx.fillText(line.label, px + 3, labelY(area.top, k));
      }
    }
    ctx.restore();
  },
};

// --- PNG ------------------------------------------------------------------------------

function onWhite(chart: Chart): HTMLCanvasElement {
  const canvas = document.createElement("canvas");
  canvas.width = chart.canvas.width;
  canvas.height = chart.canvas.height;
  const ctx = canvas.getContext("2d");
  if (ctx) {
    ctx.fillStyle = "#ffffff";
    ctx.fillRect(0, 0, canvas.width, canvas.height);
    ctx.drawImage(chart.canvas, 0, 0);
  }
  return canvas;
}

/** The chart as a PNG image on a white background. */
export function chartPng(chart: Chart): Promise<Blob> {
  return new Promise((resolve, reject) => {
    onWhite(chart).toBlob((blob) => (blob ? resolve(blob) : reject(new Error("the browser made no PNG"))), "image/png");
  });
}

/** A chart of `config` drawn at a fixed size (CSS pixels, at twice the resolution) as a PNG
 * data URL, whatever size the page's copy has: the printed report's images are all alike. */
export function chartImage(config: ChartConfiguration, width: number, height: number): string {
  const holder = el("div", { class: "offscreen" });
  const canvas = document.createElement("canvas");
  canvas.width = width;
  canvas.height = height;
  holder.appendChild(canvas);
  document.body.appendChild(holder);
  const copy = new Chart(canvas, {
    ...config,
    data: structuredClone(config.data),
    options: { ...config.options, responsive: false, animation: false, devicePixelRatio: 2 },
  } as ChartConfiguration);
  try {
    return onWhite(copy).toDataURL("image/png");
  } finally {
    copy.destroy();
    holder.remove();
  }
}

// --- SVG ------------------------------------------------------------------------------

function esc(text: string): string {
  return text.replace(/&/g, "&amp;").replace(/</g, "&lt;").replace(/>/g, "&gt;").replace(/"/g, "&quot;");
}

function paint(value: unknown, fallback = "none"): string {
  return typeof value === "string" && value !== "" ? esc(value) : fallback;
}

const num = (value: number): string => (Number.isFinite(value) ? String(Math.round(value * 100) / 100) : "0");

function text(x: number, y: number, content: string, extra = ""): string {
  return `<text x="${num(x)}" y="${num(y)}"${extra}>${esc(content)}</text>`;
}

function label(value: unknown): string {
  return Array.isArray(value) ? value.map(String).join(" ") : String(value ?? "");
}

function dashArray(dash: unknown): string {
  return Array.isArray(dash) && dash.length > 0 ? ` stroke-dasharray="${dash.map(Number).join(" ")}"` : "";
}

interface Options {
  [key: string]: unknown;
}

function scalesSvg(chart: Chart): string[] {
  const area = chart.chartArea;
  const out: string[] = [];
  for (const scale of Object.values(chart.scales)) {
    const options = scale.options as unknown as { display?: boolean; title?: { display?: boolean; text?: unknown } };
    if (options.display === false) continue;
    const horizontal = scale.isHorizontal();
    scale.ticks.forEach((tick, i) => {
      const at = scale.getPixelForTick(i);
      if (horizontal) {
        out.push(`<line x1="${num(at)}" y1="${num(area.top)}" x2="${num(at)}" y2="${num(area.bottom)}" stroke="#e6e6e6"/>`);
        out.push(text(at, scale.top + 14, label(tick.label), ' text-anchor="middle"'));
      } else {
        out.push(`<line x1="${num(area.left)}" y1="${num(at)}" x2="${num(area.right)}" y2="${num(at)}" stroke="#e6e6e6"/>`);
        out.push(text(scale.right - 6, at + 4, label(tick.label), ' text-anchor="end"'));
      }
    });
    const title = options.title;
    if (title?.display && title.text) {
      if (horizontal) {
        out.push(text((area.left + area.right) / 2, scale.bottom - 4, label(title.text), ' text-anchor="middle"'));
      } else {
        const x = scale.left + 12;
        const y = (area.top + area.bottom) / 2;
        out.push(text(x, y, label(title.text), ` text-anchor="middle" transform="rotate(-90 ${num(x)} ${num(y)})"`));
      }
    }
  }
  out.push(`<rect x="${num(area.left)}" y="${num(area.top)}" width="${num(area.right - area.left)}" ` +
    `height="${num(area.bottom - area.top)}" fill="none" stroke="#999"/>`);
  return out;
}

interface XY {
  x: number;
  y: number;
}

function elementPoints(chart: Chart, index: number): XY[] {
  return chart.getDatasetMeta(index).data.map((element) => ({ x: element.x, y: element.y }))
    .filter((point) => Number.isFinite(point.x) && Number.isFinite(point.y));
}

function datasetSvg(chart: Chart, index: number): string[] {
  const meta = chart.getDatasetMeta(index);
  const dataset = chart.data.datasets[index] as unknown as Options;
  const out: string[] = [];
  if (meta.type === "bar") {
    for (const element of meta.data) {
      const bar = element.getProps(["x", "y", "base", "width"], true) as unknown as { x: number; y: number; base: number; width: number };
      const top = Math.min(bar.y, bar.base);
      out.push(`<rect x="${num(bar.x - bar.width / 2)}" y="${num(top)}" width="${num(bar.width)}" ` +
        `height="${num(Math.abs(bar.base - bar.y))}" fill="${paint((element.options as Options).backgroundColor, "#888")}"/>`);
    }
    return out;
  }
  const points = elementPoints(chart, index);
  const line = (meta.dataset?.options ?? {}) as Options;
  if (dataset.fill === "-1" && index > 0) {
    const below = elementPoints(chart, index - 1).reverse();
    const outline = [...points, ...below].map((point) => `${num(point.x)},${num(point.y)}`).join(" ");
    out.push(`<polygon points="${outline}" fill="${paint(line.backgroundColor ?? dataset.backgroundColor, "#ccc")}" stroke="none"/>`);
  }
  const width = Number(line.borderWidth ?? dataset.borderWidth ?? 0);
  if (dataset.showLine !== false && width > 0 && points.length > 1) {
    out.push(`<polyline points="${points.map((point) => `${num(point.x)},${num(point.y)}`).join(" ")}" fill="none" ` +
      `stroke="${paint(line.borderColor ?? dataset.borderColor, "#333")}" stroke-width="${num(width)}"${dashArray(line.borderDash ?? dataset.borderDash)}/>`);
  }
  for (const element of meta.data) {
    const options = element.options as Options;
    const radius = Number(options.radius ?? 0);
    if (radius > 0 && Number.isFinite(element.x) && Number.isFinite(element.y)) {
      out.push(`<circle cx="${num(element.x)}" cy="${num(element.y)}" r="${num(radius)}" ` +
        `fill="${paint(options.backgroundColor, "#333")}" stroke="${paint(options.borderColor, "none")}"/>`);
    }
  }
  return out;
}

function markersSvg(chart: Chart): string[] {
  const scale = chart.scales.x;
  const area = chart.chartArea;
  if (!scale) return [];
  return markerLines(chart).flatMap((line, k) => {
    const px = scale.getPixelForValue(line.x);
    if (!Number.isFinite(px) || px < area.left || px > area.right) return [];
    return [`<line x1="${num(px)}" y1="${num(area.top)}" x2="${num(px)}" y2="${num(area.bottom)}" stroke="${paint(line.color)}"` +
      `${dashArray(line.dash ?? [4, 3])}/>`,
      ...(line.label ? [text(px + 3, labelY(area.top, k), line.label, ` fill="${paint(line.color)}" font-size="11"`)] : [])];
  });
}

function legendSvg(chart: Chart): string[] {
  const legend = chart.legend as unknown as { legendItems?: Options[]; legendHitBoxes?: { left: number; top: number; height: number }[] } | undefined;
  const items = legend?.legendItems ?? [];
  const boxes = legend?.legendHitBoxes ?? [];
  return items.flatMap((item, i) => {
    const box = boxes[i];
    if (!box || item.hidden) return [];
    const middle = box.top + box.height / 2;
    return [`<rect x="${num(box.left)}" y="${num(middle - 6)}" width="24" height="12" fill="${paint(item.fillStyle, "#fff")}" ` +
      `stroke="${paint(item.strokeStyle, "none")}"/>`, text(box.left + 30, middle + 4, label(item.text))];
  });
}

function titleSvg(chart: Chart): string[] {
  const title = chart.options.plugins?.title;
  if (!title?.display || !title.text) return [];
  const block = (chart as unknown as { titleBlock?: { top: number; bottom: number } }).titleBlock;
  const y = block ? (block.top + block.bottom) / 2 + 5 : 16;
  return [text(chart.width / 2, y, label(title.text), ' text-anchor="middle" font-weight="bold" font-size="13"')];
}

/** The chart as a standalone SVG document (its size in CSS pixels). */
export function chartSvg(chart: Chart): string {
  const area = chart.chartArea;
  const datasets = chart.data.datasets.flatMap((_, index) => (chart.isDatasetVisible(index) ? datasetSvg(chart, index) : []));
  return [
    `<?xml version="1.0" encoding="UTF-8"?>`,
    `<svg xmlns="http://www.w3.org/2000/svg" width="${chart.width}" height="${chart.height}" viewBox="0 0 ${chart.width} ${chart.height}" ` +
      `font-family="sans-serif" font-size="12" fill="#333">`,
    `<rect width="${chart.width}" height="${chart.height}" fill="#ffffff"/>`,
    `<defs><clipPath id="plot-area"><rect x="${num(area.left)}" y="${num(area.top)}" width="${num(area.right - area.left)}" ` +
      `height="${num(area.bottom - area.top)}"/></clipPath></defs>`,
    ...titleSvg(chart),
    ...scalesSvg(chart),
    `<g clip-path="url(#plot-area)">`,
    ...datasets,
    ...markersSvg(chart),
    `</g>`,
    ...legendSvg(chart),
    `</svg>`,
  ].join("\n") + "\n";
}

// --- saving ---------------------------------------------------------------------------

/** Hands a file to the browser's downloads. */
export function saveFile(filename: string, blob: Blob): void {
  const url = URL.createObjectURL(blob);
  const link = el("a", { href: url, download: filename, hidden: true });
  document.body.appendChild(link);
  link.click();
  link.remove();
  setTimeout(() => URL.revokeObjectURL(url), 60_000);
}
