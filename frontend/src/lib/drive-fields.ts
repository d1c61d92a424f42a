// The drive parameter form's fields: symbol, label and display unit of every PwmDriveParams
// value, exact conversion between SI values and what the inputs show, and the page URL
// (`/drive?preset=table4.1&supply_voltage_v=20`, overrides in SI).

import type { PwmDriveParams } from "./drive-types";

export type DriveField = Exclude<keyof PwmDriveParams, "schema_version" | "name">;

export interface FieldSpec {
  key: DriveField;
  symbol: string;
  label: string;
  /** The unit the input shows; the value is SI × 10^-exponent. */
  unit: string;
  exponent: number;
}

export const DRIVE_FIELDS: readonly FieldSpec[] = [
  { key: "supply_voltage_v", symbol: "v_E", label: "supply voltage", unit: "V", exponent: 0 },
  { key: "pwm_frequency_hz", symbol: "f_PWM", label: "PWM frequency", unit: "kHz", exponent: 3 },
  { key: "winding_resistance_ohm", symbol: "R_W", label: "winding resistance", unit: "Ω", exponent: 0 },
  { key: "torque_constant_nm_per_a", symbol: "k", label: "torque constant", unit: "mN·m/A", exponent: -3 },
  { key: "inductance_h", symbol: "L", label: "winding inductance", unit: "µH", exponent: -6 },
  { key: "gear_ratio", symbol: "n", label: "gear ratio (motor/output)", unit: "–", exponent: 0 },
  { key: "supply_resistance_ohm", symbol: "R_E", label: "supply resistance", unit: "Ω", exponent: 0 },
  { key: "switch_on_resistance_ohm", symbol: "R_ON", label: "MOSFET on resistance", unit: "mΩ", exponent: -3 },
  { key: "diode_forward_voltage_v", symbol: "v_D", label: "diode forward voltage", unit: "V", exponent: 0 },
  { key: "diode_resistance_ohm", symbol: "R_D", label: "diode resistance", unit: "mΩ", exponent: -3 },
];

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
