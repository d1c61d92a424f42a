// Pure transforms from the API's stride records and summary to table rows and plot series.
// Phase names and field labels are the API schema's (api/fields.ts).

import { FIELDS } from "../api/fields";
import type { StatGroup, StrideRecord, TrialAnalysisSummary } from "../api/types";
import { fieldLabel, TRIAL_UNITS } from "./units";

export type Phase = keyof typeof FIELDS.StridePhases;
/** The gait phases in the schema's order (Table 5.1). */
export const PHASES = Object.keys(FIELDS.StridePhases) as readonly Phase[];
export const PHASE_LABELS = Object.fromEntries(PHASES.map((phase) => [phase, FIELDS.StridePhases[phase].label])) as
  Record<Phase, string>;

export const ENERGY_COLUMNS = ["joint_mech_j", "motor_mech_j", "electrical_j", "battery_j"] as const;
export type EnergyColumn = (typeof ENERGY_COLUMNS)[number];
/** "joint energy [J]", …: each column's label and unit from the schema. */
export const ENERGY_LABELS = Object.fromEntries(
  ENERGY_COLUMNS.map((field) => [field, fieldLabel(FIELDS.StrideRecord[field], TRIAL_UNITS)])) as Record<EnergyColumn, string>;

export interface PhaseStack {
  stride_labels: string[];
  series: { phase: Phase; label: string; values_j: number[] }[];
}

/** Per-phase energy of every stride, one series per phase, for stacked bars [J]. */
export function phaseStack(strides: readonly StrideRecord[], field: "electrical_j" | "joint_mech_j"): PhaseStack {
  return {
    stride_labels: strides.map((stride) => String(stride.index)),
    series: PHASES.map((phase) => ({
      phase,
      label: PHASE_LABELS[phase],
      values_j: strides.map((stride) => stride.phases[phase]?.[field] ?? Number.NaN),
    })),
  };
}

/** Time since the stride's heel strike as a percentage of the stride [%]. */
export function percentOfStride(t_s: readonly number[], t_start_s: number, t_end_s: number): number[] {
  const duration_s = t_end_s - t_start_s;
  if (!(duration_s > 0)) return t_s.map(() => Number.NaN);
  return t_s.map((t) => ((t - t_start_s) / duration_s) * 100);
}

/** At most `max` strides spread evenly over the trial (first and last included). */
export function pickEvenly<T>(items: readonly T[], max: number): T[] {
  if (items.length <= max) return [...items];
  if (max <= 1) return items.slice(0, Math.max(0, max));
  const out: T[] = [];
  for (let k = 0; k < max; k += 1) {
    const item = items[Math.round((k * (items.length - 1)) / (max - 1))];
    if (item !== undefined) out.push(item);
  }
  return out;
}

export interface SummaryRow {
  controller: string;
  speed_bin: string;
  group: StatGroup;
}

/** One row per controller and speed bin (sorted by speed), then the controller's overall row. */
export function summaryRows(summary: TrialAnalysisSummary | null): SummaryRow[] {
  if (!summary) return [];
  const rows: SummaryRow[] = [];
  for (const [controller, groups] of Object.entries(summary.controllers)) {
    const bins = Object.entries(groups.speed_bins).sort(([a], [b]) => Number(a) - Number(b));
    for (const [speed_bin, group] of bins) rows.push({ controller, speed_bin, group });
    rows.push({ controller, speed_bin: "all", group: groups.overall });
  }
  return rows;
}

export interface SpeedPoint {
  speed_m_s: number;
  mean: number;
  sd: number | null;
  n: number;
}

/** Mean of `field` per speed bin, one series per controller (bins without a value skipped). */
export function speedSeries(summary: TrialAnalysisSummary | null, field: string): Map<string, SpeedPoint[]> {
  const out = new Map<string, SpeedPoint[]>();
  if (!summary) return out;
  for (const [controller, groups] of Object.entries(summary.controllers)) {
    const points: SpeedPoint[] = [];
    for (const [bin, group] of Object.entries(groups.speed_bins)) {
      const mean = group.mean[field];
      if (mean === null || mean === undefined || !Number.isFinite(mean)) continue;
      points.push({ speed_m_s: Number(bin), mean, sd: group.sd[field] ?? null, n: group.n });
    }
    out.set(controller, points.sort((a, b) => a.speed_m_s - b.speed_m_s));
  }
  return out;
}

export function controllers(strides: readonly StrideRecord[]): string[] {
  return [...new Set(strides.map((stride) => stride.controller))].sort();
}
