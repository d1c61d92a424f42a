// Pure helpers of the comparison page: the URL that carries the two groups, field labels from
// the API schema (api/fields.ts), the strides each group holds, plot series and the CSV tables.
// Values stay SI as the API sent them; only shown values are converted (angles in degrees).

import { FIELDS } from "../api/fields";
import type { Comparison, ComparisonGroup, ComparisonRequest, StrideRecord, TimeBase } from "../api/types";
import { fieldLabel, shownUnit, toShown, TRIAL_UNITS, type Shown } from "./units";

export type GroupName = "a" | "b";
export const GROUP_NAMES: readonly GroupName[] = ["a", "b"];
export const GROUP_LABELS: Record<GroupName, string> = { a: "A", b: "B" };

export interface GroupChoice {
  trial_ids: string[];
  controller: string | null;
}

export interface ComparisonChoice {
  a: GroupChoice;
  b: GroupChoice;
  discard_after_switch: number;
  speed_bin_m_s: number;
  time_base: TimeBase;
}

export const DEFAULT_DISCARD = Number(FIELDS.ComparisonIn.discard_after_switch?.default ?? 3);
export const DEFAULT_SPEED_BIN_M_S = Number(FIELDS.ComparisonIn.speed_bin_m_s?.default ?? 0.1);

function ids(text: string | null): string[] {
  return (text ?? "").split(",").map((part) => part.trim()).filter(Boolean);
}

function numberOr(text: string | null, fallback: number): number {
  if (text === null || text.trim() === "") return fallback;
  const value = Number(text);
  return Number.isFinite(value) ? value : fallback;
}

/** The comparison a URL asks for (`?a=id,id&ac=label&b=…&bc=…&discard=3&bin=0.1&base=stride`);
 * null unless both groups name a trial. */
export function parseChoice(search: string): ComparisonChoice | null {
  const query = new URLSearchParams(search);
  const a = ids(query.get("a"));
  const b = ids(query.get("b"));
  if (a.length === 0 || b.length === 0) return null;
  return {
    a: { trial_ids: a, controller: query.get("ac") || null },
    b: { trial_ids: b, controller: query.get("bc") || null },
    discard_after_switch: numberOr(query.get("discard"), DEFAULT_DISCARD),
    speed_bin_m_s: numberOr(query.get("bin"), DEFAULT_SPEED_BIN_M_S),
    time_base: query.get("base") === "toe_off" ? "toe_off" : "stride",
  };
}

/** The URL search of a comparison (the inverse of parseChoice). */
export function choiceSearch(choice: ComparisonChoice): string {
  const query = new URLSearchParams();
  query.set("a", choice.a.trial_ids.join(","));
  if (choice.a.controller) query.set("ac", choice.a.controller);
  query.set("b", choice.b.trial_ids.join(","));
  if (choice.b.controller) query.set("bc", choice.b.controller);
  query.set("discard", String(choice.discard_after_switch));
  query.set("bin", String(choice.speed_bin_m_s));
  query.set("base", choice.time_base);
  return `?${query.toString()}`;
}

/** The body of `POST /api/comparisons` for a choice. */
export function requestBody(choice: ComparisonChoice): ComparisonRequest {
  return {
    a: { trial_ids: choice.a.trial_ids, controller: choice.a.controller },
    b: { trial_ids: choice.b.trial_ids, controller: choice.b.controller },
    discard_after_switch: choice.discard_after_switch,
    speed_bin_m_s: choice.speed_bin_m_s,
    time_base: choice.time_base,
  };
}

/** A speed-bin centre as text with the bin width's decimals (at least one): 1 → "1.0", 0.75 → "0.75". */
export function speedText(speed_m_s: number, width_m_s: number): string {
  const decimals = Math.max(1, (String(width_m_s).split(".")[1] ?? "").length);
  return speed_m_s.toFixed(decimals);
}

// --- fields ---------------------------------------------------------------------------

export interface FieldDisplay {
  /** "swing flexion electrical energy". */
  label: string;
  symbol: string;
  /** SI unit as the schema gives it. */
  unit: string;
  /** How the page shows it (angles in degrees). */
  shown: Shown;
  /** "swing flexion electrical energy [J]". */
  title: string;
}

type StrideField = keyof typeof FIELDS.StrideRecord;
type PhaseName = keyof typeof FIELDS.StridePhases;
type PhaseField = keyof typeof FIELDS.PhaseEnergyRecord;

/** Label, symbol and unit of a compared field (a stride field or "phase.field") from the schema. */
export function comparedField(name: string): FieldDisplay {
  const [phase, field] = name.includes(".") ? (name.split(".", 2) as [string, string]) : [null, name];
  const meta = phase === null
    ? FIELDS.StrideRecord[field as StrideField]
    : FIELDS.PhaseEnergyRecord[field as PhaseField];
  if (!meta) return { label: name, symbol: "", unit: "1", shown: { unit: "–", exponent: 0, factor: 1 }, title: name };
  const phaseLabel = phase === null ? "" : `${FIELDS.StridePhases[phase as PhaseName]?.label ?? phase} `;
  const label = `${phaseLabel}${meta.label}`;
  return { label, symbol: meta.symbol, unit: meta.unit, shown: shownUnit(meta, TRIAL_UNITS),
           title: fieldLabel({ ...meta, label }, TRIAL_UNITS) };
}

/** A stride record's value of a compared field (null where the stride has none). */
export function strideValue(stride: StrideRecord, name: string): number | null {
  if (!name.includes(".")) {
    const value = (stride as unknown as Record<string, unknown>)[name];
    return typeof value === "number" ? value : null;
  }
  const [phase, field] = name.split(".", 2) as [PhaseName, PhaseField];
  const value = stride.phases[phase]?.[field];
  return typeof value === "number" ? value : null;
}

// --- the strides a group holds ---------------------------------------------------------

/** Every trial id of both groups, once, in order. */
export function comparisonTrialIds(result: Comparison): string[] {
  const seen = new Set<string>();
  for (const name of GROUP_NAMES) for (const trial of result.groups[name].definition.trials) seen.add(trial.trial_id);
  return [...seen];
}

/** The group's compared strides, from each trial's stride records (by index). */
export function includedStrides(group: ComparisonGroup, strides: ReadonlyMap<string, readonly StrideRecord[]>): StrideRecord[] {
  return group.definition.trials.flatMap((trial) => {
    const byIndex = new Map((strides.get(trial.trial_id) ?? []).map((stride) => [stride.index, stride]));
    return trial.included.map((index) => byIndex.get(index)).filter((stride): stride is StrideRecord => stride !== undefined);
  });
}

export interface Point {
  x: number;
  y: number;
}

/** (walking speed [m/s], shown value) of each stride with both. */
export function speedPoints(strides: readonly StrideRecord[], field: string): Point[] {
  const shown = comparedField(field).shown;
  return strides.flatMap((stride) => {
    const y = toShown(strideValue(stride, field), shown);
    return y === null || !Number.isFinite(stride.walking_speed_m_s) ? [] : [{ x: stride.walking_speed_m_s, y }];
  });
}

/** The trend line of a field over the speeds of the points, in shown units; [] without a line. */
export function trendLine(group: ComparisonGroup, field: string, points: readonly Point[]): Point[] {
  const trend = group.trends[field];
  if (!trend || trend.slope === null || trend.intercept === null || points.length === 0) return [];
  const xs = points.map((point) => point.x);
  const shown = comparedField(field).shown;
  const at = (x: number): number => toShown((trend.intercept as number) + (trend.slope as number) * x, shown) as number;
  const low = Math.min(...xs);
  const high = Math.max(...xs);
  return [{ x: low, y: at(low) }, { x: high, y: at(high) }];
}

export interface SplitBar {
  label: string;
  group: GroupName;
  speed_bin_m_s: number | null;
  n: number;
  motor_j: number | null;
  clutch_j: number | null;
  embedded_j: number | null;
  battery_j: number | null;
}

/** Fig 5.13: mean battery energy per stride and its parts (motor electrical, clutches, embedded
 * system), per group over all speeds and per speed bin, bins of both groups side by side. */
export function batterySplit(result: Comparison): SplitBar[] {
  const width = result.settings.speed_bin_m_s;
  const bar = (name: GroupName, speed: number | null, stats: { n: number; fields: Comparison["groups"]["a"]["overall"]["fields"] }): SplitBar => ({
    label: `${GROUP_LABELS[name]} ${speed === null ? "all speeds" : `${speedText(speed, width)} m/s`}`, group: name, speed_bin_m_s: speed, n: stats.n,
    motor_j: stats.fields.electrical_j?.mean ?? null, clutch_j: stats.fields.clutch_j?.mean ?? null,
    embedded_j: stats.fields.embedded_j?.mean ?? null, battery_j: stats.fields.battery_j?.mean ?? null,
  });
  const bars: SplitBar[] = GROUP_NAMES.map((name) => bar(name, null, result.groups[name].overall));
  const speeds = [...new Set(GROUP_NAMES.flatMap((name) => result.groups[name].speed_bins.map((item) => item.speed_bin_m_s)))]
    .sort((x, y) => x - y);
  for (const speed of speeds) {
    for (const name of GROUP_NAMES) {
      const item = result.groups[name].speed_bins.find((entry) => entry.speed_bin_m_s === speed);
      if (item) bars.push(bar(name, speed, item));
    }
  }
  return bars;
}

// --- CSV -------------------------------------------------------------------------------

type Cell = string | number | null | undefined;

function csvCell(value: Cell): string {
  if (value === null || value === undefined) return "";
  const text = String(value);
  return /[",\n\r]/.test(text) ? `"${text.replace(/"/g, '""')}"` : text;
}

/** RFC 4180 CSV: a header row, then the rows (numbers exactly as JavaScript prints them). */
export function toCsv(header: readonly string[], rows: readonly (readonly Cell[])[]): string {
  return [header, ...rows].map((row) => row.map(csvCell).join(",")).join("\r\n") + "\r\n";
}

export const DIFFERENCE_COLUMNS = ["speed_bin_m_s", "field", "label", "unit", "mean_a", "mean_b", "mean_diff",
  "ci95_low", "ci95_high", "welch_p", "n_a", "n_b"] as const;

/** The differences table (SI values as the API sent them; b − a). */
export function differencesCsv(result: Comparison): string {
  return toCsv(DIFFERENCE_COLUMNS, result.differences.map((row) => {
    const field = comparedField(row.field);
    return [row.speed_bin_m_s, row.field, field.label, field.unit, row.mean_a, row.mean_b, row.mean_diff,
      row.ci95?.[0], row.ci95?.[1], row.welch_p, row.n_a, row.n_b];
  }));
}

export const GROUP_STATS_COLUMNS = ["group", "speed_bin_m_s", "field", "label", "unit", "n", "mean", "sd", "ci95_low",
  "ci95_high"] as const;

/** Every group's statistics, over all speeds (empty speed bin) and per speed bin (SI values). */
export function groupStatsCsv(result: Comparison): string {
  const rows: Cell[][] = [];
  for (const name of GROUP_NAMES) {
    const group = result.groups[name];
    for (const [speed, stats] of [[null, group.overall] as const, ...group.speed_bins.map((item) => [item.speed_bin_m_s, item] as const)]) {
      for (const [field, value] of Object.entries(stats.fields)) {
        const meta = comparedField(field);
        rows.push([GROUP_LABELS[name], speed, field, meta.label, meta.unit, value.n, value.mean, value.sd, value.ci95?.[0],
          value.ci95?.[1]]);
      }
    }
  }
  return toCsv(GROUP_STATS_COLUMNS, rows);
}

/** "1.2e-5" for small p-values, three significant digits otherwise; "–" for none. */
export function pValue(p: number | null | undefined): string {
  if (p === null || p === undefined || !Number.isFinite(p)) return "–";
  return p < 1e-4 ? p.toExponential(1) : p.toPrecision(3);
}

/** A file name part from free text: letters, digits, dot, dash, underscore. */
export function fileSafe(text: string): string {
  return text.replace(/[^A-Za-z0-9._-]+/g, "_").replace(/^_+|_+$/g, "") || "comparison";
}

/** What the comparison page replays in 3D: one trial's strides (a replay is of one trial) at all speeds or
 * in one walking-speed bin, group A's strides averaged, and group B's of the same trial (and bin) as the
 * translucent leg. */
export interface ComparisonReplay {
  trial_id: string;
  trial_name: string;
  strides: number[];
  comparison_strides: number[] | null;
  /** The walking-speed bin replayed (its centre [m/s]); null: all speeds. */
  speed_bin_m_s: number | null;
  /** Strides of the groups (in that bin) not replayed, in other trials, for the page to say so. */
  left_out: Record<GroupName, number>;
}

const MAX_REPLAYED_STRIDES = 1000;  // the viewer route's limit per list

interface TrialStrides {
  trial_id: string;
  included: number[];
}

/** A group's strides per trial: its definition's at all speeds, else the API's list of the bin's. */
function strideLists(group: ComparisonGroup, speedBin: number | null): TrialStrides[] {
  if (speedBin === null) return group.definition.trials;
  return group.speed_bins.find((item) => item.speed_bin_m_s === speedBin)?.trials ?? [];
}

/** At all speeds (`speedBin` null) or in the bin centred on `speedBin` [m/s]: the trial holding the most
 * strides of both groups (the fewer of the two), else the one with most of A's; null when A has none. */
export function comparisonReplay(result: Comparison, speedBin: number | null): ComparisonReplay | null {
  const [a, b] = GROUP_NAMES.map((name) => strideLists(result.groups[name], speedBin)) as [TrialStrides[], TrialStrides[]];
  const inB = new Map(b.map((trial) => [trial.trial_id, trial.included]));
  const score = (trial: TrialStrides) =>
    [Math.min(trial.included.length, inB.get(trial.trial_id)?.length ?? 0), trial.included.length] as const;
  let best: TrialStrides | null = null;
  for (const trial of a) {
    if (trial.included.length === 0) continue;
    const [both, alone] = score(trial);
    const [bestBoth, bestAlone] = best ? score(best) : [-1, -1];
    if (both > bestBoth || (both === bestBoth && alone > bestAlone)) best = trial;
  }
  if (!best) return null;
  const trial_id = best.trial_id;
  const trial_name = result.groups.a.definition.trials.find((trial) => trial.trial_id === trial_id)?.name ?? trial_id;
  const strides = best.included.slice(0, MAX_REPLAYED_STRIDES);
  const comparison = (inB.get(trial_id) ?? []).slice(0, MAX_REPLAYED_STRIDES);
  const count = (lists: TrialStrides[]) => lists.reduce((sum, trial) => sum + trial.included.length, 0);
  return {
    trial_id, trial_name, strides, comparison_strides: comparison.length ? comparison : null, speed_bin_m_s: speedBin,
    left_out: { a: count(a) - strides.length, b: count(b) - comparison.length },
  };
}

function speedPhrase(speedBin: number | null, width_m_s: number): string {
  return speedBin === null ? "all speeds" : `${speedText(speedBin, width_m_s)} m/s`;
}

/** The replay panel's caption of a replay (it follows "The leg, … drawing power)"). */
export function replayCaption(chosen: ComparisonReplay, width_m_s: number): string {
  const at = `at ${speedPhrase(chosen.speed_bin_m_s, width_m_s)}`;
  const left = (name: GroupName) => chosen.left_out[name]
    ? `, ${chosen.left_out[name]} of ${GROUP_LABELS[name]}'s strides ${at} (in other trials) left out` : "";
  const b = chosen.comparison_strides ? `B's ${chosen.comparison_strides.length} as the translucent leg`
    : `B has no strides ${chosen.speed_bin_m_s === null ? "" : `${at} `}in that trial, so no comparison leg`;
  return `: the average of A's ${chosen.strides.length} strides of ${chosen.trial_name} ${at}, ${b} (a replay is of ` +
    `one trial${left("a")}${left("b")})`;
}

/** What the replay panel says when group A has no strides to replay (at all, or in the bin). */
export function noReplayText(speedBin: number | null, width_m_s: number): string {
  return `Group A has no strides${speedBin === null ? "" : ` at ${speedPhrase(speedBin, width_m_s)}`} to replay.`;
}
