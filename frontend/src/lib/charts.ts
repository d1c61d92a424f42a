// Chart.js with only the parts used (keeps the bundle small); every axis carries its unit.

import {
  BarController,
  BarElement,
  CategoryScale,
  Chart,
  Legend,
  LinearScale,
  LineController,
  LineElement,
  PointElement,
  Title,
  Tooltip,
  type ChartConfiguration,
} from "chart.js";

/** A vertical line at `options.plugins.timeCursor.x` (the x value), on charts that set it. */
const timeCursor = {
  id: "timeCursor",
  afterDatasetsDraw(chart: Chart, _args: unknown, options: { x?: number }) {
    const { x } = options;
    if (typeof x !== "number" || !chart.scales.x) return;
    const px = chart.scales.x.getPixelForValue(x);
    const { top, bottom } = chart.chartArea;
    const context = chart.ctx;
    context.save();
    context.strokeStyle = "#222";
    context.lineWidth = 1.5;
    context.beginPath();
    context.moveTo(px, top);
    context.lineTo(px, bottom);
    context.stroke();
    context.restore();
  },
};

Chart.register(BarController, BarElement, CategoryScale, LinearScale, LineController, LineElement, PointElement, Legend, Title, Tooltip, timeCursor);
Chart.defaults.animation = false;
Chart.defaults.maintainAspectRatio = false;

export const PHASE_COLORS = ["#4e79a7", "#f28e2b", "#59a14f", "#e15759"];
export const CONTROLLER_COLORS = ["#4e79a7", "#e15759", "#59a14f", "#b07aa1", "#f28e2b", "#76b7b2"];

export function colorFor(index: number, palette: readonly string[] = CONTROLLER_COLORS): string {
  return palette[index % palette.length] ?? "#555";
}

export function withAlpha(hex: string, alpha: number): string {
  const value = Number.parseInt(hex.slice(1), 16);
  return `rgba(${(value >> 16) & 255}, ${(value >> 8) & 255}, ${value & 255}, ${alpha})`;
}

export function axis(title: string): { title: { display: true; text: string } } {
  return { title: { display: true, text: title } };
}

/** A chart in a fixed-height box appended to `parent` (attached first, so it sizes itself). */
export function chartIn(parent: HTMLElement, testid: string, config: ChartConfiguration): Chart {
  const canvas = document.createElement("canvas");
  const box = document.createElement("div");
  box.className = "chart";
  box.dataset.testid = testid;
  box.appendChild(canvas);
  parent.appendChild(box);
  return new Chart(canvas, config);
}

/** Draw (or move) the time cursor of a chart at `x` in its x-axis unit; null hides it. */
export function setTimeCursor(chart: Chart, x: number | null): void {
  (chart.options.plugins as Record<string, unknown>)["timeCursor"] = x === null ? {} : { x };
  chart.update("none");
}
