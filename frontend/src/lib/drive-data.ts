// Pure shaping of the drive designer's API results into plot series and displayed numbers.

import type { DampingSurface, RootLocus, TorqueVelocity } from "./drive-types";

export interface Point {
  x: number;
  y: number;
}

/** (x, y) pairs, skipping pairs where either value is missing or not finite. */
export function xy(x: readonly (number | null)[], y: readonly (number | null)[], scaleY = 1): Point[] {
  const out: Point[] = [];
  const n = Math.min(x.length, y.length);
  for (let k = 0; k < n; k += 1) {
    const a = x[k];
    const b = y[k];
    if (typeof a === "number" && typeof b === "number" && Number.isFinite(a) && Number.isFinite(b)) out.push({ x: a, y: b * scaleY });
  }
  return out;
}

/** A vertical segment at x from y0 to y1 (a marker line on a Chart.js linear axis). */
export function vline(x: number, y0: number, y1: number): Point[] {
  return [{ x, y: y0 }, { x, y: y1 }];
}

export function nearestIndex(values: readonly number[], target: number): number {
  let best = 0;
  values.forEach((value, k) => {
    if (Math.abs(value - target) < Math.abs((values[best] ?? Infinity) - target)) best = k;
  });
  return best;
}

export const CURVE_FRACTIONS = [0.2, 0.4, 0.6, 0.8, 1.0, 1.2] as const;

/** Rows of the z grid for the z-vs-u curves: speeds nearest to fractions of ω_MAX, inside the grid. */
export function curveRows(omega_rad_s: readonly number[], omega_max_rad_s: number): number[] {
  const top = omega_rad_s[omega_rad_s.length - 1] ?? 0;
  const rows: number[] = [];
  for (const fraction of CURVE_FRACTIONS) {
    const target = fraction * omega_max_rad_s;
    if (target > top * 1.0001) continue;
    const row = nearestIndex(omega_rad_s, target);
    if (row > 0 && !rows.includes(row)) rows.push(row);
  }
  return rows;
}

/** Where to write the regime names on Fig 3.4: left and right of the boundary, at 30 % of ω_MAX. */
export function regimeLabelPositions(surface: DampingSurface): { discontinuous: Point; continuous: Point } | null {
  const speeds = surface.boundary_omega_rad_s;
  if (speeds.length === 0) return null;
  const at = nearestIndex(speeds, 0.3 * surface.max_speed_rad_s);
  const duty = surface.boundary_duty[at] ?? 0.5;
  const omega = speeds[at] ?? 0;
  return { discontinuous: { x: duty / 2, y: omega }, continuous: { x: (duty + 1) / 2, y: omega } };
}

/** Largest |torque| over the band and its contours [N·m] (at least a tiny positive number). */
export function torqueLimit(region: TorqueVelocity): number {
  const all = [region.open_torque_nm, region.shorted_torque_nm, ...region.contour_torque_nm];
  let top = 0;
  for (const series of all) for (const value of series) if (Number.isFinite(value)) top = Math.max(top, Math.abs(value));
  return top > 0 ? top : 1e-9;
}

export interface LocusPoints {
  stable: Point[];
  unstable: Point[];
}

/** Every pole of the root locus, split by whether its B lies below the stability limit. */
export function locusPoints(locus: RootLocus, bCrit: number | null): LocusPoints {
  const out: LocusPoints = { stable: [], unstable: [] };
  locus.damping_nms_rad.forEach((damping, k) => {
    const real = locus.pole_real_per_s[k] ?? [];
    const imag = locus.pole_imag_rad_s[k] ?? [];
    const target = bCrit !== null && damping >= bCrit ? out.unstable : out.stable;
    target.push(...xy(real, imag));
  });
  return out;
}

/** A number to `digits` significant digits for display ("–" when missing or not finite). */
export function sig(value: number | null | undefined, digits = 4): string {
  if (value === null || value === undefined || !Number.isFinite(value)) return "–";
  if (value === 0) return "0";
  const magnitude = Math.abs(value);
  if (magnitude >= 1e-3 && magnitude < 1e6) return String(Number(value.toPrecision(digits)));
  return value.toExponential(digits - 1).replace("e+", "e");
}

/** A duty-cycle contour's label. */
export function dutyLabel(duty: number): string {
  return `u = ${sig(duty, 3)}`;
}

/** Log-axis tick text: 1, 2 and 5 × 10^k only, thousands as "k" (50, 100, 200, 500, 1k, 2k, …). */
export function logTickLabel(value: number): string {
  if (!Number.isFinite(value) || value <= 0) return "";
  const power = 10 ** Math.floor(Math.log10(value) + 1e-9);
  const mantissa = Math.round(value / power);
  if (![1, 2, 5].includes(mantissa) || Math.abs(value / power - mantissa) > 1e-6) return "";
  if (value >= 1e6) return `${value / 1e6}M`;
  return value >= 1e3 ? `${value / 1e3}k` : String(value);
}
