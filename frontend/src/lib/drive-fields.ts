// The drive parameter form's fields: every PwmDriveParams number with the label, symbol and unit
// the API schema gives it (api/fields.ts) in the drive designer's display units, exact
// conversion between SI values and what the inputs show, and the page URL
// (`/drive?preset=table4.1&supply_voltage_v=20`, overrides in SI).

import { FIELDS, type FieldMeta } from "../api/fields";
import type { PwmDriveParams } from "./drive-types";
import { DRIVE_UNITS, shownUnit } from "./units";

type DriveMeta = typeof FIELDS.PwmDriveParams;
/** Every labelled number of a parameter set but its layout version. */
export type DriveField = Exclude<keyof DriveMeta, "schema_version">;

export interface FieldSpec {
  key: DriveField;
  symbol: string;
  label: string;
  /** The unit the input shows; the value is SI × 10^-exponent. */
  unit: string;
  exponent: number;
  meta: FieldMeta;
}

/** The two design choices Fig 3.5 sweeps come first; then the schema's order. */
const FIRST: readonly DriveField[] = ["supply_voltage_v", "pwm_frequency_hz"];

function spec(key: DriveField): FieldSpec {
  const meta: FieldMeta = FIELDS.PwmDriveParams[key];
  const shown = shownUnit(meta, DRIVE_UNITS);
  return { key, symbol: meta.symbol, label: meta.label, unit: shown.unit, exponent: shown.exponent, meta };
}

const SCHEMA_ORDER = (Object.keys(FIELDS.PwmDriveParams) as (keyof DriveMeta)[])
  .filter((key): key is DriveField => key !== "schema_version");
export const DRIVE_FIELDS: readonly FieldSpec[] = [...FIRST, ...SCHEMA_ORDER.filter((key) => !FIRST.includes(key))]
  .map(spec);

export const DEFAULT_PRESET = "table3.2";
const PLAIN_DECIMAL = /^[+-]?(\d+\.?\d*|\.\d+)$/;

/** An SI value in the field's display unit, to 12 significant digits without trailing zeros. */
export function toDisplay(value_si: number, exponent: number): string {
  if (!Number.isFinite(value_si)) return "";
  return String(Number((value_si / 10 ** exponent).toPrecision(12)));
}

/** The SI value of what the user typed (the decimal shifted exactly), or null when it is not a number. */
export function fromDisplay(text: string, exponent: number): number | null {
  const trimmed = text.trim();
  if (trimmed === "" || !Number.isFinite(Number(trimmed))) return null;
  if (PLAIN_DECIMAL.test(trimmed)) return Number(`${trimmed}e${exponent}`);
  return Number(trimmed) * 10 ** exponent;
}

export type Overrides = Partial<Record<DriveField, number | null>>;

export interface DriveQuery {
  preset: string;
  overrides: Overrides;
}

const FIELD_KEYS = new Set<string>(DRIVE_FIELDS.map((field) => field.key));

export function isDriveField(name: string): name is DriveField {
  return FIELD_KEYS.has(name);
}

/** The preset and SI overrides a /drive URL carries; an unknown preset falls back to the default. */
export function parseDriveQuery(search: string, presetIds: readonly string[]): DriveQuery {
  const params = new URLSearchParams(search);
  const asked = params.get("preset") ?? DEFAULT_PRESET;
  const preset = presetIds.includes(asked) ? asked : (presetIds[0] ?? DEFAULT_PRESET);
  const overrides: Overrides = {};
  for (const [name, text] of params) {
    if (!isDriveField(name)) continue;
    const value = Number(text);
    if (text.trim() !== "" && Number.isFinite(value)) overrides[name] = value;
  }
  return { preset, overrides };
}

/** `?preset=…` plus the overrides in form order (exact: String(x) round-trips a double). */
export function driveQuery(query: DriveQuery): string {
  const params = new URLSearchParams({ preset: query.preset });
  for (const field of DRIVE_FIELDS) {
    const value = query.overrides[field.key];
    if (typeof value === "number" && Number.isFinite(value)) params.set(field.key, String(value));
  }
  return `?${params.toString()}`;
}

/** The parameter set to send: the preset with the overrides applied (null stays null for the server to name). */
export function applyOverrides(preset: PwmDriveParams, presetId: string, overrides: Overrides): PwmDriveParams {
  const changed = DRIVE_FIELDS.filter((field) => field.key in overrides && overrides[field.key] !== preset[field.key]);
  const values = { ...preset } as Record<string, unknown>;
  for (const field of changed) values[field.key] = overrides[field.key];
  values.name = changed.length === 0 ? presetId : `${presetId}-custom`;
  return values as PwmDriveParams;
}

/** Overrides that still differ from the preset (a value typed back to the preset's drops out). */
export function effectiveOverrides(preset: PwmDriveParams, overrides: Overrides): Overrides {
  const out: Overrides = {};
  for (const field of DRIVE_FIELDS) {
    const value = overrides[field.key];
    if (value !== undefined && value !== preset[field.key]) out[field.key] = value;
  }
  return out;
}

/** Field names a problem+json body points at (`errors[].field`, else `field`). */
export function problemFields(problem: Record<string, unknown>): string[] {
  const errors = problem.errors;
  if (Array.isArray(errors)) {
    const fields = errors
      .map((error) => (error && typeof error === "object" ? (error as Record<string, unknown>).field : undefined))
      .filter((field): field is string => typeof field === "string" && field !== "");
    if (fields.length > 0) return fields;
  }
  return typeof problem.field === "string" && problem.field !== "" ? [problem.field] : [];
}

/** The filename of a `Content-Disposition: attachment; filename="…"` header. */
export function dispositionFilename(header: string | null, fallback: string): string {
  const match = header ? /filename="([^"]+)"/.exec(header) ?? /filename=([^;\s]+)/.exec(header) : null;
  return match?.[1] ?? fallback;
}
