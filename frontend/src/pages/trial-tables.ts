// The trial page's tables: summary per controller and speed bin, and one row per stride.
// Column labels and units are the API schema's (api/fields.ts), angles shown in degrees.
// Value cells carry the value exactly as the API sent it (SI) in data-value.

import { FIELDS } from "../api/fields";
import type { StatGroup, StrideRecord, TrialAnalysisSummary } from "../api/types";
import { el } from "../lib/dom";
import { exactValue, fixed, meanSd } from "../lib/format";
import { ENERGY_COLUMNS, ENERGY_LABELS, summaryRows } from "../lib/strides";
import { fieldLabel, shownUnit, toShown, TRIAL_UNITS } from "../lib/units";

type StrideField = keyof typeof FIELDS.StrideRecord;
type NumberField = { [K in StrideField]: StrideRecord[K] extends number | null ? K : never }[StrideField];

interface Column {
  field: NumberField;
  decimals: number;
}

function label(field: StrideField): string {
  return fieldLabel(FIELDS.StrideRecord[field], TRIAL_UNITS);
}

function shown(field: StrideField, value_si: number | null | undefined): number | null {
  return toShown(value_si ?? null, shownUnit(FIELDS.StrideRecord[field], TRIAL_UNITS));
}

const SUMMARY_COLUMNS: readonly Column[] = [
  { field: "walking_speed_m_s", decimals: 2 },
  { field: "duration_s", decimals: 3 },
  { field: "peak_flexion_rad", decimals: 1 },
  { field: "joint_mech_j", decimals: 2 },
  { field: "electrical_j", decimals: 2 },
  { field: "battery_j", decimals: 2 },
  { field: "regen_efficiency", decimals: 3 },
];

function statCell(group: StatGroup, column: Column): HTMLElement {
  return el("td", { class: "num" },
    meanSd(shown(column.field, group.mean[column.field]), shown(column.field, group.sd[column.field]), column.decimals));
}

export function summaryTable(summary: TrialAnalysisSummary | null): HTMLElement {
  const rows = summaryRows(summary);
  if (rows.length === 0) return el("p", { class: "muted" }, "No unflagged strides to summarise.");
  const bin = FIELDS.AnalysisSummary.bin_width_m_s.unit;
  const head = el("tr", {}, el("th", {}, "controller"), el("th", {}, `speed bin [${bin}]`), el("th", {}, "n"),
    ...SUMMARY_COLUMNS.map((column) => el("th", {}, label(column.field))));
  const body = rows.map((row) =>
    el("tr", { class: row.speed_bin === "all" ? "total" : null, "data-testid": `summary-${row.controller}-${row.speed_bin}` },
      el("td", {}, row.controller), el("td", {}, row.speed_bin), el("td", { class: "num" }, row.group.n),
      ...SUMMARY_COLUMNS.map((column) => statCell(row.group, column))),
  );
  return el("div", { class: "scroll" },
    el("table", { class: "data", "data-testid": "summary-table" }, el("caption", {}, "mean ± sd over unflagged strides"),
      el("thead", {}, head), el("tbody", {}, ...body)));
}

function valueCell(stride: StrideRecord, column: Column): HTMLElement {
  const value = stride[column.field];
  return el("td", { class: "num", "data-testid": `stride-${stride.index}-${column.field}`, "data-value": exactValue(value) },
    fixed(shown(column.field, value), column.decimals));
}

const STRIDE_COLUMNS: readonly Column[] = [
  { field: "t_start_s", decimals: 3 },
  { field: "duration_s", decimals: 3 },
  { field: "walking_speed_m_s", decimals: 2 },
  { field: "peak_flexion_rad", decimals: 1 },
];
const ENERGY_CELLS: readonly Column[] = [...ENERGY_COLUMNS.map((field) => ({ field, decimals: 3 })),
  { field: "regen_efficiency", decimals: 3 }];

function strideRow(stride: StrideRecord): HTMLElement {
  return el(
    "tr",
    { "data-testid": `stride-row-${stride.index}`, class: stride.flags.length ? "flagged" : null },
    el("td", { class: "num" }, stride.index),
    ...STRIDE_COLUMNS.map((column) => valueCell(stride, column)),
    el("td", {}, stride.controller),
    ...ENERGY_CELLS.map((column) => valueCell(stride, column)),
    el("td", { "data-testid": `stride-${stride.index}-flags` }, stride.flags.join(", ")),
  );
}

export function strideTable(strides: readonly StrideRecord[]): HTMLElement {
  const labels = [FIELDS.StrideRecord.index.symbol, ...STRIDE_COLUMNS.map((column) => label(column.field)), "controller",
    ...ENERGY_COLUMNS.map((field) => ENERGY_LABELS[field]), label("regen_efficiency"), "flags"];
  return el("div", { class: "scroll tall" },
    el("table", { class: "data", "data-testid": "stride-table" },
      el("thead", {}, el("tr", {}, ...labels.map((label) => el("th", {}, label)))),
      el("tbody", {}, ...strides.map(strideRow))));
}
