// Pure helpers for hand-drawn plots: tick values, an SI prefix for an axis, the viridis colour
// map and cell edges of a grid given by its sample centres.

/** About `count` round tick values (1, 2, 2.5 or 5 × 10^k apart, the step nearest range/count) within [min, max]. */
export function niceTicks(min: number, max: number, count = 5): number[] {
  if (!Number.isFinite(min) || !Number.isFinite(max)) return [];
  if (max === min) return [min];
  const [low, high] = min < max ? [min, max] : [max, min];
  const raw = (high - low) / Math.max(1, count);
  const power = 10 ** Math.floor(Math.log10(raw));
  const ratio = raw / power;
  const step = (ratio < 1.5 ? 1 : ratio < 2.25 ? 2 : ratio < 3.5 ? 2.5 : ratio < 7.5 ? 5 : 10) * power;
  const ticks: number[] = [];
  for (let k = Math.ceil(low / step - 1e-9); k * step <= high + step * 1e-9; k += 1) {
    ticks.push(Number((k * step).toPrecision(12)));
  }
  return ticks;
}

/** The smallest 1, 2, 2.5 or 5 × 10^k at or above a positive value (the value itself otherwise). */
export function niceCeil(value: number): number {
  if (!Number.isFinite(value) || value <= 0) return value;
  const power = 10 ** Math.floor(Math.log10(value));
  const step = [1, 2, 2.5, 5, 10].find((m) => m * power >= value * (1 - 1e-12)) ?? 10;
  return Number((step * power).toPrecision(12));
}

export interface SiScale {
  /** Multiply SI values by this to display them. */
  factor: number;
  prefix: string;
}

const PREFIXES: readonly [number, string][] = [[1e-9, "n"], [1e-6, "µ"], [1e-3, "m"], [1, ""], [1e3, "k"], [1e6, "M"]];

/** The SI prefix that shows values up to `maxAbs` as numbers between 1 and 1000. */
export function siScale(maxAbs: number): SiScale {
  if (!Number.isFinite(maxAbs) || maxAbs <= 0) return { factor: 1, prefix: "" };
  let chosen: readonly [number, string] = PREFIXES[0] ?? [1, ""];
  for (const entry of PREFIXES) if (maxAbs >= entry[0] * 0.9999) chosen = entry;
  return { factor: 1 / chosen[0], prefix: chosen[1] };
}

const VIRIDIS: readonly [number, number, number][] = [
  [68, 1, 84], [72, 40, 120], [62, 74, 137], [49, 104, 142], [38, 130, 142],
  [31, 158, 137], [53, 183, 121], [110, 206, 88], [181, 222, 43], [253, 231, 37],
];

/** Viridis colour for t in [0, 1] (clamped), as [r, g, b] in 0–255. */
export function viridis(t: number): [number, number, number] {
  const clamped = Number.isFinite(t) ? Math.min(1, Math.max(0, t)) : 0;
  const position = clamped * (VIRIDIS.length - 1);
  const index = Math.min(VIRIDIS.length - 2, Math.floor(position));
  const frac = position - index;
  const a = VIRIDIS[index] ?? [0, 0, 0];
  const b = VIRIDIS[index + 1] ?? a;
  return [0, 1, 2].map((c) => Math.round((a[c] ?? 0) + ((b[c] ?? 0) - (a[c] ?? 0)) * frac)) as [number, number, number];
}

/** n + 1 cell edges around n increasing sample centres: midpoints, the ends extended by half a step. */
export function cellEdges(centres: readonly number[]): number[] {
  const n = centres.length;
  if (n === 0) return [];
  if (n === 1) return [(centres[0] ?? 0) - 0.5, (centres[0] ?? 0) + 0.5];
  const at = (k: number): number => centres[k] ?? 0;
  const edges = [at(0) - (at(1) - at(0)) / 2];
  for (let k = 1; k < n; k += 1) edges.push((at(k - 1) + at(k)) / 2);
  edges.push(at(n - 1) + (at(n - 1) - at(n - 2)) / 2);
  return edges;
}

/** Maps [d0, d1] linearly onto [r0, r1]. */
export function linearMap(d0: number, d1: number, r0: number, r1: number): (value: number) => number {
  const slope = d1 === d0 ? 0 : (r1 - r0) / (d1 - d0);
  return (value) => r0 + (value - d0) * slope;
}

/** Min and max of the finite values in nested arrays ([0, 1] when there are none). */
export function extent(values: readonly (readonly number[])[]): [number, number] {
  let low = Infinity;
  let high = -Infinity;
  for (const row of values) {
    for (const value of row) {
      if (!Number.isFinite(value)) continue;
      if (value < low) low = value;
      if (value > high) high = value;
    }
  }
  return low <= high ? [low, high] : [0, 1];
}
