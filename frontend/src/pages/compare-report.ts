// The printable one-page report of a comparison: what was compared (trials, patients, devices,
// controllers, parameter revisions, settings, date), the key differences over all speeds, and
// six of the figures as images.  Hidden on screen; the print stylesheet shows it alone, on one
// A4 page (style.css, @media print).

import type { Comparison } from "../api/types";
import { chartImage } from "../lib/chart-export";
import { comparedField, GROUP_LABELS, GROUP_NAMES, pValue } from "../lib/comparison";
import { el } from "../lib/dom";
import { fixed } from "../lib/format";
import { toShown } from "../lib/units";
import type { Drawn } from "./compare-figures";
import type { TrialFacts } from "./compare-tables";

/** The size the report's figures are drawn at [CSS px]; shown a third of an A4 page wide, so
 * that their 12 px labels print at about 5 pt. */
export const REPORT_IMAGE_PX = { width: 420, height: 260 };

/** The fields of the report's table, in the order of the dissertation's figures. */
export const REPORT_FIELDS = ["walking_speed_m_s", "peak_flexion_rad", "duration_s", "swing_duration_s", "joint_mech_j",
  "motor_mech_j", "electrical_j", "stance_flexion.electrical_j", "swing_flexion.electrical_j",
  "swing_extension.electrical_j", "battery_j", "clutch_j", "regen_efficiency"] as const;

function shown(field: string, value: number | null | undefined): string {
  const meta = comparedField(field);
  return fixed(toShown(value ?? null, meta.shown), meta.shown.unit === "deg" ? 1 : 3);
}

function groupLine(result: Comparison, name: "a" | "b", facts: ReadonlyMap<string, TrialFacts>): HTMLElement {
  const group = result.groups[name];
  const trials = group.definition.trials.map((trial) => {
    const known = facts.get(trial.trial_id);
    return known ? `${trial.name} (${known.about})` : trial.name;
  }).join("; ");
  const flags = Object.entries(group.excluded_by_flag).map(([flag, n]) => `${flag} ${n}`).join(", ");
  return el("p", { "data-testid": `report-group-${name}` }, el("strong", {}, `Group ${GROUP_LABELS[name]}: `),
    `${group.definition.controller ?? "every controller"} in ${trials}. ${group.n} strides compared of ${group.n_selected} ` +
    `(${group.n_discarded_after_switch} discarded after a controller switch, ${group.n_flagged} flagged` +
    `${flags ? `: ${flags}` : ""}).`);
}

function revisionsLine(result: Comparison): HTMLElement {
  const labels = GROUP_NAMES.map((name) => `${GROUP_LABELS[name]}: ${result.groups[name].controllers.join(", ") || "none"}`);
  return el("p", { "data-testid": "report-revisions" }, el("strong", {}, "Parameter revisions: "),
    `none recorded with these trials; the controller configurations are those the logs label (${labels.join("; ")}), ` +
    "the drive parameters those of each trial's device profile.");
}

function keyTable(result: Comparison): HTMLElement {
  const overall = new Map(result.differences.filter((row) => row.speed_bin_m_s === null).map((row) => [row.field, row]));
  const rows = REPORT_FIELDS.flatMap((field) => {
    const row = overall.get(field);
    if (!row) return [];
    const ci = row.ci95 ? `[${shown(field, row.ci95[0])}, ${shown(field, row.ci95[1])}]` : "–";
    return [el("tr", {}, el("th", { scope: "row" }, comparedField(field).title), el("td", { class: "num" }, shown(field, row.mean_a)),
      el("td", { class: "num" }, shown(field, row.mean_b)), el("td", { class: "num" }, shown(field, row.mean_diff)),
      el("td", { class: "num" }, ci), el("td", { class: "num" }, pValue(row.welch_p)), el("td", { class: "num" }, `${row.n_a} / ${row.n_b}`))];
  });
  return el("table", { class: "data report-table" },
    el("thead", {}, el("tr", {}, ...["all speeds", "mean A", "mean B", "B − A", "95 % CI", "Welch p", "n A / n B"]
      .map((text) => el("th", {}, text)))),
    el("tbody", {}, ...rows));
}

/** Fills `root` with the report of `result`; `figures` are the charts it shows as images. */
export function renderReport(root: HTMLElement, result: Comparison, facts: ReadonlyMap<string, TrialFacts>,
                             figures: readonly Drawn[], printedAt: Date): void {
  const settings = result.settings;
  const base = settings.time_base === "toe_off" ? "aligned at toe-off" : "over percent of stride";
  root.replaceChildren(
    el("header", { class: "report-head" },
      el("h1", {}, "RegenLab: comparison of two groups of strides"),
      el("p", { class: "report-date", "data-testid": "report-date" }, `Report of ${printedAt.toISOString().slice(0, 10)} ` +
        `${printedAt.toTimeString().slice(0, 5)}; B is compared with A (dissertation section 5.4).`)),
    groupLine(result, "a", new Map(facts)),
    groupLine(result, "b", new Map(facts)),
    revisionsLine(result),
    el("p", {}, el("strong", {}, "Settings: "), `the first ${settings.discard_after_switch} strides after each controller ` +
      `switch discarded; walking-speed bins ${settings.speed_bin_m_s} m/s wide; average strides ${base}; means with SD ` +
      "(n − 1); differences with 95 % intervals and two-sided Welch p-values."),
    keyTable(result),
    el("div", { class: "report-figures" }, ...figures.map((figure) => el("figure", {},
      el("img", { src: chartImage(figure.config, REPORT_IMAGE_PX.width, REPORT_IMAGE_PX.height), alt: figure.title }),
      el("figcaption", {}, figure.title)))),
  );
}
