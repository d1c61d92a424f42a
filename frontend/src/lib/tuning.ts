// The tuning page's arithmetic: its controls from the parameter schema (GET
// /api/parameter-schema: unit, default, physical bounds and clinical range of every
// ControllerParams field), the values it sends, and what it plots of a prediction.

import type { components } from "../api/schema";

type Schemas = components["schemas"];
export type Prediction = Schemas["PredictionRecord"];
export type PredictedStride = Schemas["PredictedStride"];
export type Revision = Schemas["ParameterSetOut"];
export type RevisionDiff = Schemas["DiffOut"];
export type SwingPhase = keyof Schemas["PredictedSwingPhases"];
export const SWING_PHASES: readonly SwingPhase[] = ["swing_flexion", "swing_extension"];

/** One control-law parameter as the schema describes it (values in its unit, `unit`). */
export interface ParameterSpec {
  readonly name: string;
  readonly label: string;
  readonly symbol: string;
  readonly unit: string;
  readonly description: string;
  readonly default: number;
  /** Physical bounds (a value outside them is refused by every route). */
  readonly minimum: number | null;
  readonly maximum: number | null;
  /** The allowed range for clinical use, [low, high] (a revision outside it is refused). */
  readonly clinical: readonly [number, number];
}

function num(value: unknown): number | null {
  return typeof value === "number" && Number.isFinite(value) ? value : null;
}

function text(value: unknown): string {
  return typeof value === "string" ? value : "";
}

/** The parameters of the JSON Schema GET /api/parameter-schema answers, in field order; an
 * error names the first field without a numeric default or a clinical range. */
export function parameterSpecs(schema: unknown): ParameterSpec[] {
  const properties = (schema as { properties?: Record<string, Record<string, unknown>> } | null)?.properties;
  if (!properties || typeof properties !== "object") throw new Error("the parameter schema has no properties");
  return Object.entries(properties).map(([name, field]) => {
    const range = field["x-clinical-range"];
    const low = Array.isArray(range) ? num(range[0]) : null;
    const high = Array.isArray(range) ? num(range[1]) : null;
    const fallback = num(field.default);
    if (low === null || high === null || fallback === null) {
      throw new Error(`the parameter schema gives ${name} no numeric default or clinical range`);
    }
    return {
      name, label: text(field["x-label"]) || name, symbol: text(field["x-symbol"]), unit: text(field["x-unit"]),
      description: text(field.description), default: fallback,
      minimum: num(field.minimum) ?? num(field.exclusiveMinimum), maximum: num(field.maximum) ?? num(field.exclusiveMaximum),
      clinical: [low, high],
    };
  });
}

/** A slider step: the clinical range in 200 steps. */
export function sliderStep(spec: ParameterSpec): number {
  return (spec.clinical[1] - spec.clinical[0]) / 200;
}

/** A typed number, or null for text that is not one ("" included). */
export function parseNumber(typed: string): number | null {
  const trimmed = typed.trim();
  if (trimmed === "") return null;
  const value = Number(trimmed);
  return Number.isFinite(value) ? value : null;
}

export function outsideClinical(spec: ParameterSpec, value: number): boolean {
  return value < spec.clinical[0] || value > spec.clinical[1];
}

/** Largest value of a series (null when empty): what a plotted trace's peak is. */
export function seriesMax(values: readonly number[]): number | null {
  let best: number | null = null;
  for (const value of values) if (best === null || value > best) best = value;
  return best;
}

/** Mean as a left-to-right sum over n (null without values). */
export function mean(values: readonly number[]): number | null {
  if (values.length === 0) return null;
  let sum = 0;
  for (const value of values) sum += value;
  return sum / values.length;
}

/** A stride's samples relative to its first time (time since toe-off). */
export function sinceFirst(t_s: readonly number[]): number[] {
  const start = t_s[0] ?? 0;
  return t_s.map((t) => t - start);
}

/** A replayed stride's time `time_s` [s] after its heel strike at `stride_start_s` [s], as time since
 * its toe-off at `toe_off_s` [s] (the swing plots' x); null in stance, before the plots begin. */
export function timeSinceToeOffS(stride_start_s: number, toe_off_s: number, time_s: number): number | null {
  const since_s = stride_start_s + time_s - toe_off_s;
  return since_s < 0 ? null : since_s;
}

/** The recorded samples of `signal` inside [t0, t1] of a sorted time base, as time since t0. */
export function recordedWindow(t_s: readonly number[], signal: readonly number[], t0: number, t1: number): { x: number; y: number }[] {
  let lo = 0;
  let hi = t_s.length;
  while (lo < hi) {
    const mid = (lo + hi) >> 1;
    if ((t_s[mid] ?? 0) < t0) lo = mid + 1;
    else hi = mid;
  }
  const out: { x: number; y: number }[] = [];
  for (let k = lo; k < t_s.length && (t_s[k] ?? 0) <= t1; k += 1) out.push({ x: (t_s[k] ?? 0) - t0, y: signal[k] ?? 0 });
  return out;
}

/** Mean electrical energy of each swing phase, predicted and recorded over the same strides. */
export function phaseElectricalMeans(prediction: Prediction, recorded: ReadonlyMap<number, Partial<Record<SwingPhase, { electrical_j: number }>>>):
  Record<SwingPhase, { predicted: number | null; recorded: number | null }> {
  const out = {} as Record<SwingPhase, { predicted: number | null; recorded: number | null }>;
  for (const phase of SWING_PHASES) {
    const predicted = prediction.strides.map((stride) => stride.phases[phase].electrical_j);
    const measured = prediction.strides.flatMap((stride) => {
      const value = recorded.get(stride.index)?.[phase]?.electrical_j;
      return value === undefined ? [] : [value];
    });
    out[phase] = { predicted: mean(predicted), recorded: mean(measured) };
  }
  return out;
}

/** The parameter a problem's field points at (`parameters.<name>`), else null. */
export function parameterOfField(field: string): string | null {
  const match = /^(?:body\.)?parameters\.([A-Za-z0-9_]+)$/.exec(field);
  return match?.[1] ?? null;
}

/** The messages of a problem+json body by parameter (`errors[]` with `parameters.<name>` fields). */
export function parameterMessages(problem: Record<string, unknown>): Map<string, string> {
  const out = new Map<string, string>();
  const entries = Array.isArray(problem.errors) ? problem.errors : [];
  for (const entry of entries) {
    if (!entry || typeof entry !== "object") continue;
    const { field, message } = entry as Record<string, unknown>;
    const name = typeof field === "string" ? parameterOfField(field) : null;
    if (name && typeof message === "string") out.set(name, `${field as string}: ${message}`);
  }
  const single = typeof problem.field === "string" ? parameterOfField(problem.field) : null;
  if (single && !out.has(single) && typeof problem.detail === "string") out.set(single, problem.detail);
  return out;
}
