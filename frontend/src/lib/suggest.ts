// The suggestion page's input: walking speeds as typed.

export const DEFAULT_SPEEDS = "0.8, 1.0, 1.2";

/** "0.8, 1.0 1.2" -> [0.8, 1, 1.2]; anything not a number stays NaN, for the server to name. */
export function parseSpeeds(text: string): number[] {
  return text.split(/[\s,;]+/).filter((part) => part !== "").map(Number);
}
