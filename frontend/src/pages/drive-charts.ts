// The drive designer's Chart.js plots: z-vs-u curves (Fig 3.4), the metric sweeps (Fig 3.5),
// the passive torque–velocity region (Fig 4.12), conventional vs passive damping emulation
// (Figs 4.4–4.5) and the root locus of (4.10) (Fig 4.3).  Every axis names its unit.

import {
  Chart,
  Filler,
  LogarithmicScale,
  ScatterController,
  type ChartDataset,
  type Plugin,
  type Scale,
} from "chart.js";
import { axis, chartIn, colorFor, withAlpha } from "../lib/charts";
import { curveRows, dutyLabel, locusPoints, logTickLabel, sig, torqueLimit, vline, xy, type Point } from "../lib/drive-data";
import type { DampingSurface, EmulationResult, MetricSweep, TorqueVelocity } from "../lib/drive-types";
import { niceCeil, niceTicks, type SiScale } from "../lib/plot-scale";

Chart.register(Filler, LogarithmicScale, ScatterController);

export const CONVENTIONAL_COLOR = "#e15759";
export const PASSIVE_COLOR = "#4e79a7";
const METRIC_COLORS = { range: "#59a14f", linearity: "#f28e2b", generation: "#4e79a7" };
const MARKER_COLOR = "#555";

type Line = ChartDataset<"line", Point[]>;

function line(label: string, data: Point[], color: string, extra: Partial<Line> = {}): Line {
  return { label, data, borderColor: color, backgroundColor: color, borderWidth: 1.6, pointRadius: 0, parsing: false, ...extra };
}

/** A vertical marker: the current design solid, reference values dotted. */
function marker(label: string, x: number, y0: number, y1: number, reference = false): Line {
  return line(label, vline(x, y0, y1), MARKER_COLOR, reference ? { borderDash: [2, 3], borderWidth: 1.2 } : { borderWidth: 1.6 });
}

const noTooltip = { tooltip: { enabled: false } };
/** Legend entries drawn as short lines with the dataset's dash pattern. */
const lineLegend = { labels: { usePointStyle: true, pointStyle: "line" as const, pointStyleWidth: 28, boxWidth: 28 } };

const LABEL_GAP_PX = 13;

/** Ticks at round values only, for an axis whose ends are set to the data (not to round numbers). */
function roundTicks(count = 8): { afterBuildTicks: (scale: Scale) => void; ticks: { callback: (value: number | string) => string } } {
  return {
    afterBuildTicks: (scale) => { scale.ticks = niceTicks(scale.min, scale.max, count).map((value) => ({ value })); },
    // Every tick to its own precision (Chart.js would round 0.25 to "0.3" for these custom ticks).
    ticks: { callback: (value) => Number(value).toLocaleString("en-US", { maximumFractionDigits: 6 }) },
  };
}

/** Writes each listed dataset's label (skipping labels too close to the one above) just inside the chart at its first point (duty contours). */
function startLabels(indices: readonly number[]): Plugin<"line"> {
  return {
    id: "startLabels",
    afterDatasetsDraw(chart) {
      const { ctx, chartArea: area } = chart;
      ctx.save();
      ctx.font = "11px system-ui, sans-serif";
      ctx.fillStyle = "#444";
      ctx.textBaseline = "middle";
      let lastY = -Infinity;
      const placed = indices
        .map((index) => ({ point: chart.getDatasetMeta(index).data[0], label: chart.data.datasets[index]?.label }))
        .sort((a, b) => (a.point?.y ?? 0) - (b.point?.y ?? 0));
      for (const { point, label } of placed) {
        if (!point || !label || point.y < area.top || point.y > area.bottom || point.y - lastY < LABEL_GAP_PX) continue;
        ctx.fillText(label, area.left + 4, point.y - 6);
        lastY = point.y;
      }
      ctx.restore();
    },
  };
}

// --- Fig 3.4 (b): z against u at several speeds -----------------------------------------

export function dampingCurves(parent: HTMLElement, surface: DampingSurface, z: SiScale): Chart {
  const rows = curveRows(surface.omega_rad_s, surface.max_speed_rad_s);
  const datasets: Line[] = rows.map((row, k) => {
    const omega = surface.omega_rad_s[row] ?? 0;
    return line(`ω = ${sig(omega, 4)} rad/s (${sig(omega / surface.max_speed_rad_s, 2)}·ω_MAX)`,
      xy(surface.duty, surface.damping_nms_rad[row] ?? [], z.factor), colorFor(k));
  });
  datasets.push(line("regime boundary t_N = t_R (3.10)", xy(surface.boundary_duty, surface.boundary_damping_nms_rad, z.factor),
    "#111", { borderDash: [6, 4], borderWidth: 2 }));
  return chartIn(parent, "drive-damping-curves", {
    type: "line",
    data: { datasets },
    options: {
      plugins: { title: { display: true, text: "Damping z(u) at fixed motor speeds (3.15); right of the boundary the current is continuous" }, legend: lineLegend },
      scales: {
        x: { type: "linear", min: 0, max: 1, ...axis("duty cycle u [–]") },
        y: { type: "linear", min: 0, ...axis(`damping |z| at the motor shaft [${z.prefix}N·m·s/rad]`) },
      },
    },
  });
}

// --- Fig 3.5: metric sweeps -------------------------------------------------------------

export interface SweepMarker {
  x: number;
  label: string;
  /** A reference value (dotted) rather than the current design (solid). */
  reference?: boolean;
}

export function metricChart(parent: HTMLElement, testid: string, sweep: MetricSweep, title: string, xTitle: string,
                            log: boolean, markers: readonly SweepMarker[]): Chart {
  const low = sweep.values[0] ?? 0;
  const high = sweep.values[sweep.values.length - 1] ?? 1;
  const datasets: Line[] = [
    line("S_R range (3.22)", xy(sweep.values, sweep.range_score), METRIC_COLORS.range, { borderWidth: 2.2 }),
    line("S_L linearity (3.23)", xy(sweep.values, sweep.linearity_score), METRIC_COLORS.linearity, { borderWidth: 2.2 }),
    line("S_P generation (3.25)", xy(sweep.values, sweep.generation_score), METRIC_COLORS.generation, { borderWidth: 2.2 }),
    ...markers.filter((m) => m.x >= low && m.x <= high).map((m) => marker(m.label, m.x, 0, 1.05, m.reference)),
  ];
  return chartIn(parent, testid, {
    type: "line",
    data: { datasets },
    options: {
      plugins: { title: { display: true, text: title }, legend: lineLegend },
      scales: {
        x: { type: log ? "logarithmic" : "linear", min: low, max: high, ...axis(xTitle),
          ticks: log ? { autoSkip: false, callback: (value) => logTickLabel(Number(value)) } : {} },
        y: { type: "linear", min: 0, max: 1.05, ...roundTicks(5), ...axis("score [–]") },
      },
    },
  });
}

// --- Fig 4.12: torque reachable passively -----------------------------------------------

export function torqueVelocityChart(parent: HTMLElement, region: TorqueVelocity, torqueConstant_nm_per_a: number): Chart {
  const speed = region.output_speed_rad_s;
  const limit = niceCeil(torqueLimit(region) * 1.02);
  const perAmp = region.gear_ratio * torqueConstant_nm_per_a;
  const datasets: Line[] = [
    line("u = 1: leads shorted, τ = −B·q̇ at short circuit", xy(speed, region.shorted_torque_nm), "#1b6b2c", { borderWidth: 2.2 }),
    line("u = 0: leads open (diodes clamp above ω_MAX)", xy(speed, region.open_torque_nm), "#1b6b2c",
      { borderWidth: 2.2, borderDash: [6, 3], fill: "-1", backgroundColor: "rgba(89,161,79,0.22)" }),
    ...region.contour_torque_nm.map((torque, j) => line(dutyLabel(region.duty_levels[j] ?? 0), xy(speed, torque), "rgba(40,40,40,0.45)",
      { borderWidth: 1 })),
  ];
  return chartIn(parent, "drive-torque-velocity", {
    type: "line",
    data: { datasets },
    options: {
      plugins: {
        title: { display: true, text: "Reachable passively (green): torque at the gear output against output speed; grey: duty contours" },
        legend: { labels: { ...lineLegend.labels, filter: (item) => (item.datasetIndex ?? 0) < 2 } },
      },
      scales: {
        x: { type: "linear", min: speed[0], max: speed[speed.length - 1], ...roundTicks(), ...axis("output speed q̇ [rad/s]") },
        y: { type: "linear", min: -limit, max: limit, ...axis("output torque τ [N·m]") },
        current: { type: "linear", position: "right", min: -limit / perAmp, max: limit / perAmp, grid: { drawOnChartArea: false }, ...roundTicks(),
          ...axis("motor current i = τ/(n·k) [A]") },
      },
    },
    plugins: [startLabels(region.contour_torque_nm.map((_, j) => j + 2))],
  });
}

// --- Figs 4.4–4.5: damping emulation ----------------------------------------------------

function runLines(result: EmulationResult, field: "motor_torque_nm" | "velocity_rad_s" | "duty"): Line[] {
  return [
    // A higher `order` is drawn first: the (usually smaller) passive trace stays visible on top.
    line("conventional (complementary switching)", xy(result.conventional.trace.time_s, result.conventional.trace[field]),
      CONVENTIONAL_COLOR, { order: 1 }),
    line("passive switching", xy(result.passive.trace.time_s, result.passive.trace[field]), PASSIVE_COLOR, { order: 0 }),
  ];
}

export function torqueTimeChart(parent: HTMLElement, result: EmulationResult): Chart {
  const ideal = (run: "conventional" | "passive", color: string): Line =>
    line(`ideal damper −B·q̇ (${run})`, xy(result[run].trace.time_s, result[run].trace.ideal_damper_torque_nm),
      withAlpha(color, 0.7), { borderDash: [4, 3], borderWidth: 1.2, order: 2 });
  return chartIn(parent, "drive-emulation-torque", {
    type: "line",
    data: { datasets: [...runLines(result, "motor_torque_nm"), ideal("conventional", CONVENTIONAL_COLOR), ideal("passive", PASSIVE_COLOR)] },
    options: {
      plugins: { title: { display: true, text: "Motor torque against the ideal damper's (Figs 4.4–4.5)" }, legend: lineLegend, ...noTooltip },
      scales: { x: { type: "linear", ...axis("time t [s]") }, y: axis("motor torque τ_M at the output [N·m]") },
    },
  });
}

/** Shades the active quadrants (τ·q̇ > 0: the motor delivers energy into the mechanism). */
const activeQuadrants: Plugin<"line"> = {
  id: "activeQuadrants",
  beforeDatasetsDraw(chart) {
    const { ctx, chartArea: area, scales } = chart;
    const x = scales.x;
    const y = scales.y;
    if (!x || !y) return;
    const x0 = Math.min(Math.max(x.getPixelForValue(0), area.left), area.right);
    const y0 = Math.min(Math.max(y.getPixelForValue(0), area.top), area.bottom);
    ctx.save();
    ctx.fillStyle = "rgba(225,87,89,0.08)";
    ctx.fillRect(x0, area.top, area.right - x0, y0 - area.top);
    ctx.fillRect(area.left, y0, x0 - area.left, area.bottom - y0);
    ctx.fillStyle = "rgba(164,22,26,0.75)";
    ctx.font = "12px system-ui, sans-serif";
    ctx.fillText("active: τ·q̇ > 0", area.right - 110, area.top + 16);
    ctx.fillText("active: τ·q̇ > 0", area.left + 8, area.bottom - 8);
    ctx.restore();
  },
};

export function powerPlaneChart(parent: HTMLElement, result: EmulationResult, dampings_nms_rad: readonly number[]): Chart {
  const conventional = result.conventional.trace;
  const passive = result.passive.trace;
  const speeds = [...conventional.velocity_rad_s, ...passive.velocity_rad_s].map(Math.abs).filter(Number.isFinite);
  const top = Math.max(1e-9, ...speeds);
  const ideal = [...new Set(dampings_nms_rad)].map((b) =>
    line(`ideal damper B = ${sig(b, 3)} N·m·s/rad`, [{ x: -top, y: b * top }, { x: top, y: -b * top }], "#111",
      { borderDash: [5, 4], borderWidth: 1 }));
  const loop = (label: string, trace: typeof passive, color: string): Line =>
    line(label, xy(trace.velocity_rad_s, trace.motor_torque_nm), withAlpha(color, 0.8), { borderWidth: 1.2, order: trace === passive ? 0 : 1 });
  return chartIn(parent, "drive-emulation-power-plane", {
    type: "line",
    data: { datasets: [loop("conventional", conventional, CONVENTIONAL_COLOR), loop("passive", passive, PASSIVE_COLOR), ...ideal] },
    options: {
      plugins: { title: { display: true, text: "Power plane: motor torque against velocity (passive stays in the passive quadrants)" }, legend: lineLegend, ...noTooltip },
      scales: { x: { type: "linear", min: -top, max: top, ...roundTicks(), ...axis("output velocity q̇ [rad/s]") }, y: axis("motor torque τ_M [N·m]") },
    },
    plugins: [activeQuadrants],
  });
}

export function velocityChart(parent: HTMLElement, result: EmulationResult): Chart {
  const trace = result.passive.trace;
  const damping = line("commanded B", xy(trace.time_s, trace.damping_nms_rad), "#111",
    { stepped: true, yAxisID: "damping", borderDash: [2, 2], borderWidth: 1.5 });
  return chartIn(parent, "drive-emulation-velocity", {
    type: "line",
    data: { datasets: [...runLines(result, "velocity_rad_s"), damping] },
    options: {
      plugins: { title: { display: true, text: "Velocity under the sinusoidal torque, with the damping command B" }, legend: lineLegend, ...noTooltip },
      scales: {
        x: { type: "linear", ...axis("time t [s]") },
        y: axis("output velocity q̇ [rad/s]"),
        damping: { type: "linear", position: "right", min: 0, grid: { drawOnChartArea: false }, ...axis("commanded B [N·m·s/rad]") },
      },
    },
  });
}

export function dutyChart(parent: HTMLElement, result: EmulationResult): Chart {
  return chartIn(parent, "drive-emulation-duty", {
    type: "line",
    data: { datasets: runLines(result, "duty") },
    options: {
      plugins: { title: { display: true, text: "Control signal to the bridge (conventional u ∈ [−1, 1], passive u ∈ [0, 1])" }, legend: lineLegend, ...noTooltip },
      scales: { x: { type: "linear", ...axis("time t [s]") }, y: { min: -1.05, max: 1.05, ...roundTicks(8), ...axis("duty cycle u [–]") } },
    },
  });
}

// --- Fig 4.3: root locus and stability margin -------------------------------------------

export function rootLocusChart(parent: HTMLElement, result: EmulationResult): Chart {
  const { stable, unstable } = locusPoints(result.root_locus, result.b_crit_nms_rad);
  const passive = result.passive_pole_real_per_s.map((x) => ({ x, y: 0 }));
  const scatter = (label: string, data: Point[], color: string, style: "circle" | "triangle" = "circle") =>
    ({ label, data, borderColor: color, backgroundColor: withAlpha(color, 0.6), pointRadius: 2.5, pointStyle: style, parsing: false as const });
  return chartIn(parent, "drive-root-locus", {
    type: "scatter",
    data: {
      datasets: [
        scatter("conventional (4.10), B < B_crit: stable", stable, PASSIVE_COLOR),
        scatter("conventional (4.10), B ≥ B_crit: unstable", unstable, CONVENTIONAL_COLOR),
        { ...scatter("passive (4.13), any B", passive, "#1b6b2c", "triangle"), pointRadius: 6 },
      ],
    },
    options: {
      plugins: {
        title: { display: true, text: `Root locus over B = 0 … ${sig(result.root_locus.damping_nms_rad.at(-1) ?? 0, 3)} N·m·s/rad (Fig 4.3)` },
        legend: { labels: { usePointStyle: true } },
      },
      scales: { x: { type: "linear", ...axis("real part [1/s]") }, y: { type: "linear", ...axis("imaginary part [1/s]") } },
    },
  });
}

export function stabilityChart(parent: HTMLElement, result: EmulationResult): Chart {
  const locus = result.root_locus;
  const values = locus.max_real_part_per_s.filter(Number.isFinite);
  const [low, high] = [Math.min(0, ...values), Math.max(0, ...values)];
  const span = Math.max(high - low, 1e-9);
  const datasets: Line[] = [
    line("largest real part of the (4.10) poles", xy(locus.damping_nms_rad, locus.max_real_part_per_s), CONVENTIONAL_COLOR, { borderWidth: 2 }),
    marker(`B_MAX = ${sig(result.b_max_nms_rad, 3)} N·m·s/rad (short circuit)`, result.b_max_nms_rad, low - 0.05 * span, high + 0.05 * span),
  ];
  if (result.b_crit_nms_rad !== null) {
    datasets.push(line(`B_crit = ${sig(result.b_crit_nms_rad, 3)} N·m·s/rad`,
      vline(result.b_crit_nms_rad, low - 0.05 * span, high + 0.05 * span), CONVENTIONAL_COLOR, { borderDash: [2, 3], borderWidth: 1.5 }));
  }
  return chartIn(parent, "drive-stability", {
    type: "line",
    data: { datasets },
    options: {
      plugins: { title: { display: true, text: "Conventional emulation is unstable where the largest real part is above zero" }, legend: lineLegend, ...noTooltip },
      scales: { x: { type: "linear", min: 0, ...axis("commanded damping B [N·m·s/rad]") }, y: axis("max Re λ [1/s]") },
    },
  });
}
