// The trial page's tables: summary per controller and speed bin, and one row per stride.
// Energy cells carry the value exactly as the API sent it in data-value.

import type { StatGroup, StrideRecord, TrialAnalysisSummary } from "../api/types";
import { el } from "../lib/dom";
import { exactValue, fixed, meanSd, RAD_TO_DEG } from "../lib/format";
import { ENERGY_COLUMNS, ENERGY_LABELS, summaryRows } from "../lib/strides";

interface SummaryColumn {
  field: string;
  label: string;
  decimals: number;
  scale?: number;
}

const SUMMARY_COLUMNS: readonly SummaryColumn[] = [
  { field: "walking_speed_m_s", label: "speed [m/s]", decimals: 2 },
  { field: "duration_s", label: "duration [s]", decimals: 3 },
  { field: "peak_flexion_rad", label: "peak flexion [deg]", decimals: 1, scale: RAD_TO_DEG },
  { field: "joint_mech_j", label: "joint [J]", decimals: 2 },
  { field: "electrical_j", label: "electrical [J]", decimals: 2 },
  { field: "battery_j", label: "battery [J]", decimals: 2 },
  { field: "regen_efficiency", label: "regen. efficiency [–]", decimals: 3 },
];

function statCell(group: StatGroup, column: SummaryColumn): HTMLElement {
  const scale = column.scale ?? 1;
  const mean = group.mean[column.field];
  const sd = group.sd[column.field];
  return el("td", { class: "num" }, meanSd(mean == null ? mean : mean * scale, sd == null ? sd : sd * scale, column.decimals));
}

export function summaryTable(summary: TrialAnalysisSummary | null): HTMLElement {
  const rows = summaryRows(summary);
  if (rows.length === 0) return el("p", { class: "muted" }, "No unflagged strides to summarise.");
  const head = el("tr", {}, el("th", {}, "controller"), el("th", {}, "speed bin [m/s]"), el("th", {}, "n"),
    ...SUMMARY_COLUMNS.map((column) => el("th", {}, column.label)));
  const body = rows.map((row) =>
    el("tr", { class: row.speed_bin === "all" ? "total" : null, "data-testid": `summary-${row.controller}-${row.speed_bin}` },
      el("td", {}, row.controller), el("td", {}, row.speed_bin), el("td", { class: "num" }, row.group.n),
      ...SUMMARY_COLUMNS.map((column) => statCell(row.group, column))),
  );
  return el("div", { class: "scroll" },
    el("table", { class: "data", "data-testid": "summary-table" }, el("caption", {}, "mean ± sd over unflagged strides"),
      el("thead", {}, head), el("tbody", {}, ...body)));
}

function valueCell(stride: StrideRecord, field: string, value: number | null, decimals: number): HTMLElement {
  return el("td", { class: "num", "data-testid": `stride-${stride.index}-${field}`, "data-value": exactValue(value) }, fixed(value, decimals));
}

function strideRow(stride: StrideRecord): HTMLElement {
  return el(
    "tr",
    { "data-testid": `stride-row-${stride.index}`, class: stride.flags.length ? "flagged" : null },
    el("td", { class: "num" }, stride.index),
    valueCell(stride, "t_start_s", stride.t_start_s, 3),
    valueCell(stride, "duration_s", stride.duration_s, 3),
    valueCell(stride, "walking_speed_m_s", stride.walking_speed_m_s, 2),
    valueCell(stride, "peak_flexion_deg", stride.peak_flexion_rad * RAD_TO_DEG, 1),
    el("td", {}, stride.controller),
    ...ENERGY_COLUMNS.map((field) => valueCell(stride, field, stride[field], 3)),
    valueCell(stride, "regen_efficiency", stride.regen_efficiency, 3),
    el("td", { "data-testid": `stride-${stride.index}-flags` }, stride.flags.join(", ")),
  );
}

export function strideTable(strides: readonly StrideRecord[]): HTMLElement {
  const labels = ["#", "start [s]", "duration [s]", "speed [m/s]", "peak flexion [deg]", "controller",
    ...ENERGY_COLUMNS.map((field) => ENERGY_LABELS[field]), "regen. efficiency [–]", "flags"];
  return el("div", { class: "scroll tall" },
    el("table", { class: "data", "data-testid": "stride-table" },
      el("thead", {}, el("tr", {}, ...labels.map((label) => el("th", {}, label)))),
      el("tbody", {}, ...strides.map(strideRow))));
}
