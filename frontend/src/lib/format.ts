// Display formatting: SI inside, degrees and fixed decimals only here.

export const RAD_TO_DEG = 180 / Math.PI;

export function radToDeg(value_rad: number): number {
  return value_rad * RAD_TO_DEG;
}

/** Fixed decimals, an en dash for missing or non-finite values. */
export function fixed(value: number | null | undefined, decimals: number): string {
  if (value === null || value === undefined || !Number.isFinite(value)) return "–";
  const text = value.toFixed(decimals);
  return /^-0(\.0+)?$/.test(text) ? text.slice(1) : text;
}

/** Mean ± sd, or the mean alone when sd is undefined. */
export function meanSd(mean: number | null | undefined, sd: number | null | undefined, decimals: number): string {
  if (mean === null || mean === undefined || !Number.isFinite(mean)) return "–";
  if (sd === null || sd === undefined || !Number.isFinite(sd)) return fixed(mean, decimals);
  return `${fixed(mean, decimals)} ± ${fixed(sd, decimals)}`;
}

export function bytes(size_bytes: number): string {
  const units = ["B", "KiB", "MiB", "GiB"];
  let value = size_bytes;
  let unit = 0;
  while (value >= 1024 && unit < units.length - 1) {
    value /= 1024;
    unit += 1;
  }
  return `${unit === 0 ? value.toFixed(0) : value.toFixed(1)} ${units[unit]}`;
}

export function dateTime(iso: string | null | undefined): string {
  if (!iso) return "–";
  const date = new Date(iso);
  return Number.isNaN(date.getTime()) ? iso : date.toLocaleString();
}

/** The value exactly as JSON carried it, for data-value attributes (round-trips to the same double). */
export function exactValue(value: number | null): string {
  return value === null ? "" : String(value);
}

/** A stored error record as one line: its detail (or message), then its code. */
export function describeError(error: Record<string, unknown> | string | null | undefined, fallback = "no detail given"): string {
  if (error === null || error === undefined) return fallback;
  if (typeof error === "string") return error || fallback;
  const text = [error.detail, error.message, error.title].find((value) => typeof value === "string" && value !== "");
  const code = typeof error.code === "string" ? ` (${error.code})` : "";
  return typeof text === "string" ? `${text}${code}` : JSON.stringify(error);
}
