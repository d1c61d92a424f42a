// The fidelity report's numbers in the units a page shows (angles in degrees), its bands as
// text, and where a value and its band sit on a small horizontal scale.

import type { FidelityFigure, FidelityTarget } from "../api/types";
import { fixed } from "./format";
import type { DisplayUnits, Shown } from "./units";
import { shownUnit, toShown } from "./units";

/** SI unit of a figure → the unit the fidelity page shows. */
export const FIDELITY_UNITS: DisplayUnits = {
  rad: { unit: "deg", factor: 180 / Math.PI },
  "rad/s": { unit: "deg/s", factor: 180 / Math.PI },
  "1": { unit: "–" },
};

export function figureUnit(figure: Pick<FidelityFigure, "unit">): Shown {
  return shownUnit({ unit: figure.unit }, FIDELITY_UNITS);
}

function decimals(shown: Shown): number {
  return shown.unit.startsWith("deg") ? 1 : 3;
}

/** A value of the figure in its shown unit with the figure's decimals ("–" when missing). */
export function shownValue(value: number | null, shown: Shown): string {
  return fixed(toShown(value, shown), decimals(shown));
}

/** "1.930 ± 0.005", "0.280–0.420", "≥ 0.040" or "≤ 5.0", in the shown unit. */
export function targetText(target: FidelityTarget, shown: Shown): string {
  const text = (value: number | null) => shownValue(value, shown);
  if (target.value !== null && target.tolerance !== null) {
    const tolerance = toShown(target.tolerance, shown) ?? 0;
    return `${text(target.value)} ± ${Number(tolerance.toPrecision(3))}`;
  }
  if (target.low !== null && target.high !== null) return `${text(target.low)}–${text(target.high)}`;
  return target.low !== null ? `≥ ${text(target.low)}` : `≤ ${text(target.high)}`;
}

export interface ScalePositions {
  /** Band ends on [0, 1]; an unbounded end sits at the scale's edge. */
  bandStart: number;
  bandEnd: number;
  /** The value on [0, 1], or null when it is missing. */
  value: number | null;
}

/** The band and the value on one linear scale that holds both, with a margin either side. */
export function scalePositions(figure: Pick<FidelityFigure, "dissertation" | "regenlab">): ScalePositions {
  const { low, high } = figure.dissertation;
  const known = [low, high, figure.regenlab].filter((v): v is number => v !== null && Number.isFinite(v));
  let min = Math.min(...known);
  let max = Math.max(...known);
  const span = max - min || Math.abs(max) || 1;
  min -= 0.25 * span;
  max += 0.25 * span;
  const at = (v: number) => (v - min) / (max - min);
  return {
    bandStart: low === null ? 0 : at(low),
    bandEnd: high === null ? 1 : at(high),
    value: figure.regenlab === null ? null : at(figure.regenlab),
  };
}
