// The trial page's plots: stacked per-phase energy per stride, overlaid strides of knee
// angle and power, and the per-speed summary.  Every axis names its unit; the stride plots'
// labels and units are the API schema's (api/fields.ts).

import type { Chart, ChartDataset } from "chart.js";
import { ApiError, api, errorMessage } from "../api/client";
import { FIELDS } from "../api/fields";
import type { StrideRecord, TimeSeries, TrialAnalysisSummary } from "../api/types";
import { axis, chartIn, colorFor, PHASE_COLORS, withAlpha } from "../lib/charts";
import { el, errorBox } from "../lib/dom";
import { radToDeg } from "../lib/format";
import { controllers, percentOfStride, phaseStack, pickEvenly, speedSeries } from "../lib/strides";
import { fieldLabel, TRIAL_UNITS } from "../lib/units";

export const MAX_OVERLAID_STRIDES = 24;
export const POINTS_PER_STRIDE = 300;
const PARALLEL_REQUESTS = 4;
export const OVERLAY_FIELDS = ["knee_angle_rad", "joint_power_w", "electrical_power_w"] as const;

type Point = { x: number; y: number };

export function phaseBars(parent: HTMLElement, strides: readonly StrideRecord[], field: "electrical_j" | "joint_mech_j", title: string): Chart {
  const stack = phaseStack(strides, field);
  return chartIn(parent, `phase-bars-${field}`, {
    type: "bar",
    data: {
      labels: stack.stride_labels,
      datasets: stack.series.map((series, k) => ({ label: series.label, data: series.values_j, backgroundColor: colorFor(k, PHASE_COLORS), stack: "phases" })),
    },
    options: {
      plugins: { title: { display: true, text: title } },
      scales: {
        x: { stacked: true, ...axis(`${FIELDS.StrideRecord.index.label} ${FIELDS.StrideRecord.index.symbol}`) },
        y: { stacked: true, ...axis(fieldLabel(FIELDS.PhaseEnergyRecord[field], TRIAL_UNITS)) },
      },
    },
  });
}

async function inBatches<T, R>(items: readonly T[], size: number, work: (item: T) => Promise<R>): Promise<R[]> {
  const out: R[] = [];
  for (let k = 0; k < items.length; k += size) out.push(...(await Promise.all(items.slice(k, k + size).map(work))));
  return out;
}

function strideWindow(trial_id: string, stride: StrideRecord, fields: readonly string[]): Promise<TimeSeries> {
  return api.get("/api/trials/{trial_id}/timeseries", { path: { trial_id },
    query: { t0: stride.t_start_s, t1: stride.t_end_s, max_points: POINTS_PER_STRIDE, fields: fields.join(",") } });
}

interface StrideTrace {
  stride: StrideRecord;
  series: TimeSeries;
}

function overlayDatasets(traces: readonly StrideTrace[], signal: string, toDisplay: (v: number) => number, labels: string[]): ChartDataset<"line", Point[]>[] {
  const seen = new Set<string>();
  return traces.flatMap(({ stride, series }) => {
    const values = series.signals[signal];
    if (!values) return [];
    const x = percentOfStride(series.t_s, stride.t_start_s, stride.t_end_s);
    const color = colorFor(labels.indexOf(stride.controller));
    const first = !seen.has(stride.controller);
    seen.add(stride.controller);
    return [{
      label: first ? stride.controller : `${stride.controller} (stride ${stride.index})`,
      data: values.map((y, i) => ({ x: x[i] ?? Number.NaN, y: toDisplay(y) })),
      borderColor: withAlpha(color, 0.7), backgroundColor: color, borderWidth: 1.25, pointRadius: 0, parsing: false as const,
    }];
  });
}

function overlayChart(parent: HTMLElement, testid: string, title: string, yTitle: string, datasets: ChartDataset<"line", Point[]>[]): Chart {
  return chartIn(parent, testid, {
    type: "line",
    data: { datasets },
    options: {
      plugins: {
        title: { display: true, text: title },
        // One legend entry per controller: the first stride of each carries the bare label.
        legend: { labels: { filter: (item) => !item.text.includes("(stride ") } },
        tooltip: { enabled: false },
      },
      scales: { x: { type: "linear", min: 0, max: 100, ...axis("time in stride [% of stride]") }, y: axis(yTitle) },
    },
  });
}

async function fetchTraces(trial_id: string, picked: readonly StrideRecord[]): Promise<{ traces: StrideTrace[]; note: string | null }> {
  try {
    return { traces: await inBatches(picked, PARALLEL_REQUESTS, async (stride) => ({ stride, series: await strideWindow(trial_id, stride, OVERLAY_FIELDS) })), note: null };
  } catch (error) {
    if (!(error instanceof ApiError) || error.status !== 422) throw error;
    const traces = await inBatches(picked, PARALLEL_REQUESTS, async (stride) => ({ stride, series: await strideWindow(trial_id, stride, ["knee_angle_rad"]) }));
    return { traces, note: `power signals unavailable: ${errorMessage(error)}` };
  }
}

/** Overlaid strides (an even sample of at most MAX_OVERLAID_STRIDES); returns the charts made. */
export async function strideOverlays(parent: HTMLElement, trial_id: string, strides: readonly StrideRecord[]): Promise<Chart[]> {
  const picked = pickEvenly(strides.filter((stride) => stride.flags.length === 0), MAX_OVERLAID_STRIDES);
  if (picked.length === 0) {
    parent.appendChild(el("p", { class: "muted" }, "No unflagged strides to overlay."));
    return [];
  }
  const status = el("p", { class: "muted", "data-testid": "overlay-status" }, `loading ${picked.length} strides…`);
  parent.appendChild(status);
  let fetched: Awaited<ReturnType<typeof fetchTraces>>;
  try {
    fetched = await fetchTraces(trial_id, picked);
  } catch (error) {
    status.replaceWith(errorBox(errorMessage(error), "overlay-error"));
    return [];
  }
  status.textContent = `${picked.length} of ${strides.length} strides overlaid${fetched.note ? ` (${fetched.note})` : ""}`;
  status.dataset.state = "done";
  const labels = controllers(picked);
  const charts = [overlayChart(parent, "overlay-knee-angle", "Knee angle", "knee flexion [deg]", overlayDatasets(fetched.traces, "knee_angle_rad", radToDeg, labels))];
  if (!fetched.note) {
    charts.push(overlayChart(parent, "overlay-joint-power", "Joint mechanical power", "joint power [W]", overlayDatasets(fetched.traces, "joint_power_w", (v) => v, labels)));
    charts.push(overlayChart(parent, "overlay-electrical-power", "Motor electrical power", "electrical power [W]", overlayDatasets(fetched.traces, "electrical_power_w", (v) => v, labels)));
  }
  return charts;
}

export function speedSummaryChart(parent: HTMLElement, summary: TrialAnalysisSummary | null): Chart {
  const datasets: ChartDataset<"line", Point[]>[] = [];
  const fields = [["electrical_j", "electrical", []], ["joint_mech_j", "joint", [6, 4]]] as const;
  let k = 0;
  for (const [controller] of Object.entries(summary?.controllers ?? {})) {
    const color = colorFor(k);
    k += 1;
    for (const [field, name, dash] of fields) {
      const points = speedSeries(summary, field).get(controller) ?? [];
      datasets.push({
        label: `${controller} – ${name}`, data: points.map((p) => ({ x: p.speed_m_s, y: p.mean })),
        borderColor: color, backgroundColor: color, borderDash: [...dash], pointRadius: 4, parsing: false as const,
      });
    }
  }
  return chartIn(parent, "speed-summary", {
    type: "line",
    data: { datasets },
    options: {
      plugins: { title: { display: true, text: "Mean energy per stride by walking speed (solid: electrical, dashed: joint)" } },
      scales: {
        x: { type: "linear", ...axis(fieldLabel(FIELDS.StrideRecord.walking_speed_m_s, TRIAL_UNITS)) },
        y: axis(`energy per stride [${FIELDS.StrideRecord.electrical_j.unit}]`),
      },
    },
  });
}
