// Field labels from the API schema's own metadata (api/fields.ts: label, symbol, SI unit) and the
// unit a page shows for an SI unit.  Which unit that is stays a page preference, keyed by SI
// unit and never by field: the drive designer shows kHz, mN·m/A, µH and mΩ; the trial pages
// show angles in degrees.

import type { FieldMeta } from "../api/fields";

/** A shown unit: SI value × factor, the factor a power of ten (`exponent`, exact) or another scale. */
export interface DisplayUnit {
  readonly unit: string;
  /** The shown value is SI × 10^-exponent (an exact decimal shift, see drive-fields). */
  readonly exponent?: number;
  /** The shown value is SI × factor (for non-decimal scales such as rad → deg). */
  readonly factor?: number;
}

/** SI unit → the unit a page shows; an SI unit without an entry is shown as it is. */
export type DisplayUnits = Readonly<Record<string, DisplayUnit>>;

const DIMENSIONLESS: DisplayUnit = { unit: "–" };

/** The drive designer's inputs: small resistances, inductances and torque constants, PWM in kHz. */
export const DRIVE_UNITS: DisplayUnits = {
  Hz: { unit: "kHz", exponent: 3 },
  "N·m/A": { unit: "mN·m/A", exponent: -3 },
  H: { unit: "µH", exponent: -6 },
  "Ω": { unit: "mΩ", exponent: -3 },
  "1": DIMENSIONLESS,
};

/** The trial pages: angles in degrees (SI inside, degrees only for display). */
export const TRIAL_UNITS: DisplayUnits = {
  rad: { unit: "deg", factor: 180 / Math.PI },
  "1": DIMENSIONLESS,
};

export interface Shown {
  unit: string;
  /** Shown = SI × 10^-exponent × factor. */
  exponent: number;
  factor: number;
}

/** The unit a field is shown in under `preferences`, and how SI values convert to it. */
export function shownUnit(meta: Pick<FieldMeta, "unit">, preferences: DisplayUnits): Shown {
  const preferred = preferences[meta.unit];
  return { unit: preferred?.unit ?? meta.unit, exponent: preferred?.exponent ?? 0, factor: preferred?.factor ?? 1 };
}

/** An SI value in its shown unit (null and non-finite values stay as they are). */
export function toShown(value_si: number | null, shown: Shown): number | null {
  if (value_si === null || !Number.isFinite(value_si)) return value_si;
  return (value_si / 10 ** shown.exponent) * shown.factor;
}

/** "label [unit]", with the symbol first when asked: "k torque constant [mN·m/A]"; a count has no unit. */
export function fieldLabel(meta: Pick<FieldMeta, "label" | "symbol" | "unit" | "type">, preferences: DisplayUnits,
                           options: { symbol?: boolean } = {}): string {
  const symbol = options.symbol && meta.symbol ? `${meta.symbol} ` : "";
  const count = meta.type === "integer" && meta.unit === "1";
  return `${symbol}${meta.label}${count ? "" : ` [${shownUnit(meta, preferences).unit}]`}`;
}

/** An input's tooltip: the schema's description and the allowed range. */
export function fieldTitle(meta: FieldMeta, preferences: DisplayUnits): string {
  const range = rangeText(meta, preferences);
  return [meta.description ?? "", range ? `allowed: ${range}` : ""].filter(Boolean).join("; ");
}

/** The allowed range in the shown unit, "0.1–1000", with "(" for an open lower end; "" without one. */
export function rangeText(meta: FieldMeta, preferences: DisplayUnits): string {
  const shown = shownUnit(meta, preferences);
  const low = meta.minimum ?? meta.exclusiveMinimum;
  const high = meta.maximum ?? meta.exclusiveMaximum;
  if (low === undefined && high === undefined) return "";
  const text = (value: number | undefined) => (value === undefined ? "" : String(Number(toShown(value, shown)?.toPrecision(6))));
  const open = meta.exclusiveMinimum !== undefined ? "(" : "";
  return `${open}${text(low)}–${text(high)} ${shown.unit}`.trim();
}
