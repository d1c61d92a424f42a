// The comparison page's tables: the groups (definition and counts), every field's statistics
// per group, and the differences b − a with their 95 % intervals and Welch p-values.  Labels
// and units are the API schema's; cells show display units (angles in degrees) and carry the
// value exactly as the API sent it (SI) in data-value.

import { FIELDS } from "../api/fields";
import type { Comparison, ComparisonDifference, ComparisonFieldStats } from "../api/types";
import { comparedField, GROUP_LABELS, GROUP_NAMES, pValue, type GroupName } from "../lib/comparison";
import { el } from "../lib/dom";
import { exactValue, fixed } from "../lib/format";
import { fieldLabel, toShown, TRIAL_UNITS } from "../lib/units";

/** Decimals shown: angles in tenths of a degree, everything else to three. */
function decimals(field: string): number {
  return comparedField(field).shown.unit === "deg" ? 1 : 3;
}

function shownNumber(field: string, value: number | null | undefined, digits = decimals(field)): string {
  return fixed(toShown(value ?? null, comparedField(field).shown), digits);
}

function numberCell(testid: string, field: string, value: number | null | undefined): HTMLElement {
  return el("td", { class: "num", "data-testid": testid, "data-value": exactValue(value ?? null) }, shownNumber(field, value));
}

function interval(field: string, ci: readonly number[] | null | undefined): string {
  if (!ci || ci.length !== 2) return "–";
  return `[${shownNumber(field, ci[0])}, ${shownNumber(field, ci[1])}]`;
}

// --- groups ---------------------------------------------------------------------------

export interface TrialFacts {
  filename: string;
  /** "patient P-7, device ECT 2" or "no patient, the log's own device profile". */
  about: string;
}

function count(name: GroupName, key: "n" | "n_selected" | "n_discarded_after_switch" | "n_flagged", value: number): HTMLElement {
  return el("td", { class: "num", "data-testid": `group-${name}-${key}`, "data-value": String(value) }, value);
}

/** One row per group: what it is and how many strides it holds, kept and left out. */
export function groupsTable(result: Comparison, facts: ReadonlyMap<string, TrialFacts>): HTMLElement {
  const meta = FIELDS.ComparisonGroup;
  const head = el("tr", {}, el("th", {}, "group"), el("th", {}, "controller"), el("th", {}, "trials"),
    ...(["n_selected", "n_discarded_after_switch", "n_flagged", "n"] as const).map((key) =>
      el("th", { title: meta[key]?.description ?? "" }, meta[key]?.label ?? key)),
    el("th", {}, "flags"));
  const rows = GROUP_NAMES.map((name) => {
    const group = result.groups[name];
    const trials = group.definition.trials.map((trial) => {
      const known = facts.get(trial.trial_id);
      return `${trial.name}${known ? ` (${known.about})` : ""}`;
    }).join("; ");
    const flags = Object.entries(group.excluded_by_flag).map(([flag, n]) => `${flag} ${n}`).join(", ") || "–";
    return el("tr", { "data-testid": `group-${name}` }, el("th", { scope: "row" }, GROUP_LABELS[name]),
      el("td", {}, group.definition.controller ?? "every controller"), el("td", { class: "wrap" }, trials),
      count(name, "n_selected", group.n_selected), count(name, "n_discarded_after_switch", group.n_discarded_after_switch),
      count(name, "n_flagged", group.n_flagged), count(name, "n", group.n), el("td", {}, flags));
  });
  return el("div", { class: "scroll" }, el("table", { class: "data", "data-testid": "groups-table" },
    el("thead", {}, head), el("tbody", {}, ...rows)));
}

// --- statistics per group -------------------------------------------------------------

function statCells(name: GroupName, field: string, stats: ComparisonFieldStats | undefined): HTMLElement[] {
  const sd = stats?.sd === null || stats?.sd === undefined ? "" : ` ± ${shownNumber(field, stats.sd)}`;
  return [
    el("td", { class: "num", "data-testid": `stats-${field}-${name}-n`, "data-value": String(stats?.n ?? 0) }, stats?.n ?? 0),
    el("td", { class: "num", "data-testid": `stats-${field}-${name}-mean`, "data-value": exactValue(stats?.mean ?? null) },
      `${shownNumber(field, stats?.mean)}${sd}`),
    el("td", { class: "num" }, interval(field, stats?.ci95)),
  ];
}

/** Every compared field over all speeds: n, mean ± SD and the 95 % interval of the mean, per group. */
export function statsTable(result: Comparison): HTMLElement {
  const head = el("tr", {}, el("th", {}, "field"),
    ...GROUP_NAMES.flatMap((name) => [el("th", {}, `n ${GROUP_LABELS[name]}`), el("th", {}, `mean ± SD ${GROUP_LABELS[name]}`),
      el("th", {}, `95 % CI ${GROUP_LABELS[name]}`)]));
  const rows = Object.keys(result.fields).map((field) => el("tr", { "data-testid": `stats-${field}` },
    el("th", { scope: "row" }, comparedField(field).title),
    ...GROUP_NAMES.flatMap((name) => statCells(name, field, result.groups[name].overall.fields[field]))));
  return el("div", { class: "scroll tall" }, el("table", { class: "data", "data-testid": "stats-table" },
    el("caption", {}, "over all walking speeds; SD with n − 1, 95 % interval of the mean from Student's t"),
    el("thead", {}, head), el("tbody", {}, ...rows)));
}

// --- differences ----------------------------------------------------------------------

export function binKey(speed: number | null): string {
  return speed === null ? "all" : String(speed);
}

function differenceRow(row: ComparisonDifference): HTMLElement {
  const id = `diff-${binKey(row.speed_bin_m_s)}-${row.field}`;
  const significant = row.welch_p !== null && row.welch_p < 0.05;
  return el("tr", { "data-testid": id, class: significant ? "significant" : null },
    el("td", {}, row.speed_bin_m_s === null ? "all" : fixed(row.speed_bin_m_s, 2)),
    el("th", { scope: "row" }, comparedField(row.field).title),
    numberCell(`${id}-mean_a`, row.field, row.mean_a), numberCell(`${id}-mean_b`, row.field, row.mean_b),
    numberCell(`${id}-mean_diff`, row.field, row.mean_diff), el("td", { class: "num" }, interval(row.field, row.ci95)),
    el("td", { class: "num", "data-testid": `${id}-p`, "data-value": exactValue(row.welch_p) }, pValue(row.welch_p)),
    el("td", { class: "num" }, row.n_a), el("td", { class: "num" }, row.n_b));
}

export const DIFFERENCE_HEADINGS = [`speed bin [${FIELDS.SpeedBinStats.speed_bin_m_s?.unit ?? "m/s"}]`, "field", "mean A",
  "mean B", "B − A", "95 % CI of B − A", "Welch p", "n A", "n B"];

/** The differences b − a, all speeds first, then by speed bin (rows with p < 0.05 marked). */
export function differencesTable(rows: readonly ComparisonDifference[], testid = "differences-table"): HTMLElement {
  return el("div", { class: "scroll tall" }, el("table", { class: "data", "data-testid": testid },
    el("caption", {}, "B − A with its 95 % confidence interval (Welch–Satterthwaite) and the two-sided p-value of " +
      "Welch's t-test; bold: p < 0.05; units per field"),
    el("thead", {}, el("tr", {}, ...DIFFERENCE_HEADINGS.map((text) => el("th", {}, text)))),
    el("tbody", {}, ...rows.map(differenceRow))));
}

/** The label of the speed-bin width setting, from the schema. */
export function speedBinLabel(): string {
  const meta = FIELDS.ComparisonIn.speed_bin_m_s;
  return meta ? fieldLabel(meta, TRIAL_UNITS) : "speed bin width [m/s]";
}
