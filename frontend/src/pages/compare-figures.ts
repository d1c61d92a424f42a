// The comparison page's figures, after dissertation section 5.4: Fig 5.8 (average strides with
// their SD bands), Fig 5.9 (kinematics against walking speed), Fig 5.10 (energies per stride
// and per phase against speed, with trend lines), Fig 5.11 (regeneration efficiency per
// stride) and Fig 5.13 (battery energy split into motor, clutches and embedded system).
// Every axis names its unit; field labels and units are the API schema's (api/fields.ts).
// Every chart has PNG and SVG downloads.

import { Chart, Filler, type ChartConfiguration, type ChartDataset } from "chart.js";
import type { AverageStride, Comparison, StrideRecord } from "../api/types";
import { chartPng, chartSvg, markersPlugin, saveFile, type Marker } from "../lib/chart-export";
import { axis, chartIn, colorFor, withAlpha } from "../lib/charts";
import {
  batterySplit, comparedField, GROUP_LABELS, GROUP_NAMES, speedPoints, speedText, trendLine, type GroupName, type Point,
} from "../lib/comparison";
import { el } from "../lib/dom";
import { radToDeg } from "../lib/format";

Chart.register(Filler);

export const GROUP_COLORS: Record<GroupName, string> = { a: colorFor(0), b: colorFor(1) };

/** One chart of a figure: what the report and the downloads need of it. */
export interface Drawn {
  chart: Chart;
  config: ChartConfiguration;
  testid: string;
  title: string;
}

/** A figure card: a title, what it shows, a grid of charts each with PNG and SVG downloads. */
export class FigureCard {
  readonly root: HTMLElement;
  readonly grid = el("div", { class: "chart-grid" });
  readonly options = el("div", { class: "section-options" });
  drawn: Drawn[] = [];

  constructor(title: string, readonly testid: string, caption: string, private readonly fileBase: () => string) {
    this.root = el("section", { class: "card figure", "data-testid": testid }, el("h2", {}, title),
      el("p", { class: "muted small" }, caption), this.options, this.grid);
  }

  add(testid: string, title: string, config: ChartConfiguration): Drawn {
    const cell = el("div", { class: "figure-chart" });
    this.grid.appendChild(cell);
    const full = { ...config, plugins: [...(config.plugins ?? []), markersPlugin] } as ChartConfiguration;
    const chart = chartIn(cell, testid, full);
    const png = el("button", { type: "button", class: "small-button", "data-testid": `${testid}-png` }, "PNG");
    const svg = el("button", { type: "button", class: "small-button", "data-testid": `${testid}-svg` }, "SVG");
    const name = `${this.fileBase()}-${testid}`;
    png.addEventListener("click", () => void chartPng(chart).then((blob) => saveFile(`${name}.png`, blob)));
    svg.addEventListener("click", () => saveFile(`${name}.svg`, new Blob([chartSvg(chart)], { type: "image/svg+xml" })));
    cell.appendChild(el("div", { class: "buttons downloads" }, el("span", { class: "muted small" }, "download"), png, svg));
    const drawn = { chart, config: full, testid, title };
    this.drawn.push(drawn);
    return drawn;
  }

  clear(): void {
    this.drawn.forEach((item) => item.chart.destroy());
    this.drawn = [];
    this.grid.replaceChildren();
  }
}

type Line = ChartDataset<"line", Point[]>;

function legendWithout(marker: string): { labels: { filter: (item: { text: string }) => boolean } } {
  return { labels: { filter: (item) => !item.text.includes(marker) } };
}

function lineConfig(title: string, xTitle: string, yTitle: string, datasets: Line[], markers: Marker[] = [],
                    x: { min?: number; max?: number } = {}): ChartConfiguration {
  return {
    type: "line",
    data: { datasets: datasets as ChartDataset[] },
    options: {
      plugins: { title: { display: true, text: title }, legend: legendWithout("\u2009"), markers: { lines: markers } },
      scales: { x: { type: "linear", ...x, ...axis(xTitle) }, y: axis(yTitle) },
    },
  } as ChartConfiguration;
}

// --- Fig 5.8: average strides -----------------------------------------------------------

export interface ChannelPlot {
  channel: string;
  title: string;
  axis: string;
  toShown: (value: number) => number;
}

/** The channels of Fig 5.8, as the page shows them. */
export const AVERAGE_CHANNELS: readonly ChannelPlot[] = [
  { channel: "knee_angle_rad", title: "Knee angle", axis: "knee flexion θ_K [deg]", toShown: radToDeg },
  { channel: "commanded_damping_nms_rad", title: "Commanded damping at the knee", axis: "damping b [N·m·s/rad]",
    toShown: (v) => v },
  { channel: "electrical_power_w", title: "Motor electrical power P_E (5.3)", axis: "electrical power P_E [W]",
    toShown: (v) => v },
  { channel: "joint_power_w", title: "Joint mechanical power P_K (5.1)", axis: "mechanical power P_K [W]",
    toShown: (v) => v },
];

function bandDatasets(name: GroupName, average: AverageStride, plot: ChannelPlot, x: readonly number[]): Line[] {
  const channel = average.channels[plot.channel];
  if (!channel) return [];
  const color = GROUP_COLORS[name];
  const at = (values: readonly (number | null)[], sign: number): Point[] => x.flatMap((percent, i) => {
    const mean = channel.mean[i];
    const sd = sign === 0 ? 0 : values[i];
    return mean === null || mean === undefined || sd === null || sd === undefined ? [] :
      [{ x: percent, y: plot.toShown(mean + sign * sd) }];
  });
  const label = `${GROUP_LABELS[name]} (n = ${average.n})`;
  const band: Line[] = channel.sd ? [
    { label: `${label}\u2009−SD`, data: at(channel.sd, -1), borderWidth: 0, pointRadius: 0, fill: false, parsing: false },
    { label: `${label}\u2009+SD`, data: at(channel.sd, 1), borderWidth: 0, pointRadius: 0, fill: "-1",
      backgroundColor: withAlpha(color, 0.18), parsing: false },
  ] : [];
  return [...band, { label, data: at(channel.mean, 0), borderColor: color, backgroundColor: color, borderWidth: 2,
    pointRadius: 0, fill: false, parsing: false }];
}

/** Which average stride of each group a speed bin stands for (null: all speeds). */
export function averageOf(result: Comparison, name: GroupName, speed: number | null): AverageStride | null {
  const groups = result.average_strides.groups[name];
  if (speed === null) return groups.overall;
  return groups.speed_bins.find((item) => item.speed_bin_m_s === speed) ?? null;
}

export function drawAverageStrides(card: FigureCard, result: Comparison, speed: number | null): void {
  card.clear();
  const x = result.average_strides.stride_percent;
  const base = result.average_strides.time_base === "toe_off" ? "time in stride, aligned at toe-off [%]" : "time in stride [%]";
  const where = speed === null ? "all speeds" : `${speedText(speed, result.settings.speed_bin_m_s)} m/s`;
  for (const plot of AVERAGE_CHANNELS) {
    const datasets: Line[] = [];
    const markers: Marker[] = [];
    for (const name of GROUP_NAMES) {
      const average = averageOf(result, name, speed);
      if (!average || average.n === 0) continue;
      datasets.push(...bandDatasets(name, average, plot, x));
      if (average.toe_off_percent !== null) {
        markers.push({ x: average.toe_off_percent, color: GROUP_COLORS[name], label: `toe-off ${GROUP_LABELS[name]}` });
      }
    }
    if (datasets.length === 0) continue;
    const title = `${plot.title}, mean ± SD (${where})`;
    card.add(`avg-${plot.channel}`, title, lineConfig(title, base, plot.axis, datasets, markers, { min: 0, max: 100 }));
  }
  if (card.drawn.length === 0) card.grid.appendChild(el("p", { class: "muted" }, "No average strides: the groups have no strides here."));
}

// --- Figs 5.9, 5.10, 5.11: per stride against walking speed ----------------------------

function scatter(name: GroupName, points: Point[]): Line {
  const color = GROUP_COLORS[name];
  return { label: `${GROUP_LABELS[name]} (n = ${points.length})`, data: points, showLine: false, pointRadius: 2.5,
    borderColor: color, backgroundColor: withAlpha(color, 0.7), parsing: false };
}

function trend(name: GroupName, points: Point[]): Line {
  return { label: `${GROUP_LABELS[name]} trend line`, data: points, borderColor: GROUP_COLORS[name], borderWidth: 2,
    borderDash: [6, 4], pointRadius: 0, fill: false, parsing: false };
}

const SPEED_AXIS = () => comparedField("walking_speed_m_s").title;

/** Per-stride values of one field against walking speed, each group's trend line if asked. */
export function speedChart(card: FigureCard, result: Comparison, strides: Record<GroupName, StrideRecord[]>, field: string,
                           title: string, withTrend: boolean): Drawn {
  const datasets: Line[] = [];
  for (const name of GROUP_NAMES) {
    const points = speedPoints(strides[name], field);
    datasets.push(scatter(name, points));
    if (withTrend) {
      const line = trendLine(result.groups[name], field, points);
      if (line.length) datasets.push(trend(name, line));
    }
  }
  const meta = comparedField(field);
  return card.add(`speed-${field.replace(".", "-")}`, title, lineConfig(title, SPEED_AXIS(), meta.title, datasets));
}

export const KINEMATICS = [["peak_flexion_rad", "Peak swing flexion"], ["duration_s", "Stride duration"],
  ["swing_duration_s", "Swing duration"]] as const;
export const ENERGIES = [["joint_mech_j", "Joint mechanical energy E_K per stride"],
  ["motor_mech_j", "Motor mechanical energy E_M per stride"], ["electrical_j", "Motor electrical energy E_E per stride"],
  ["stance_flexion.electrical_j", "Regeneration in stance flexion"], ["swing_flexion.electrical_j", "Regeneration in swing flexion"],
  ["swing_extension.electrical_j", "Regeneration in swing extension"]] as const;

// --- Fig 5.13: the battery energy split ---------------------------------------------------

export function batteryChart(card: FigureCard, result: Comparison): Drawn {
  const bars = batterySplit(result);
  const parts = [["motor_j", "motor electrical E_E", "#4e79a7"], ["clutch_j", "clutches E_C", "#f28e2b"],
    ["embedded_j", "embedded system E_ES", "#76b7b2"]] as const;
  const title = "Battery energy per stride and its parts, group means";
  const config = {
    type: "bar",
    data: {
      labels: bars.map((bar) => `${bar.label} (n = ${bar.n})`),
      datasets: [
        ...parts.map(([key, label, color]) => ({ type: "bar", label, data: bars.map((bar) => bar[key]), backgroundColor: color,
          stack: "parts" })),
        { type: "line", label: "battery E_B", data: bars.map((bar) => bar.battery_j), showLine: false, pointRadius: 5,
          pointStyle: "rectRot", borderColor: "#1d2330", backgroundColor: "#1d2330", stack: "battery", order: -1 },
      ],
    },
    options: {
      plugins: { title: { display: true, text: title } },
      scales: { x: { stacked: true, ...axis("group and walking-speed bin [m/s]") },
        y: { stacked: true, ...axis(`energy per stride [${comparedField("battery_j").unit}]`) } },
    },
  } as unknown as ChartConfiguration;
  return card.add("battery-split", title, config);
}
