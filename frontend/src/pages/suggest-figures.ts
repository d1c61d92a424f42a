// What a suggestion shows once it succeeded: the parameter table (current, fitted, suggested,
// and the clinical range where the unconstrained fit left it), the figures per phase (baseline, current and suggested laws), the
// cases left out, and plots of one case's optimal swing in the style of Figs 5.4–5.5: knee
// angle and velocity under the optimum beside the nominal ones, the optimal current (5.30), and
// the motor damping B*/n² with the regenerating band 0 < B < B_E shaded.  Value cells carry the
// API's SI value in data-value; angles are shown in degrees.

import { Chart, Filler } from "chart.js";
import { FIELDS, type FieldMeta } from "../api/fields";
import type { OptimalPhaseTrace, SuggestionRecord, SwingFigures } from "../api/types";
import { axis, chartIn, colorFor, withAlpha } from "../lib/charts";
import { el } from "../lib/dom";
import { exactValue } from "../lib/format";

Chart.register(Filler);

const DEG = 180 / Math.PI;

function cell(value: number | null, shown: string, testid?: string): HTMLElement {
  return el("td", { class: "num", "data-value": exactValue(value), ...(testid ? { "data-testid": testid } : {}) }, shown);
}

/** Current, fitted and suggested value of every control-law parameter, with its clinical range. */
export function parameterTable(record: SuggestionRecord): HTMLElement {
  const meta = FIELDS.ControllerParams as Record<string, FieldMeta | undefined>;
  const constrained = new Map(record.constrained.map((item) => [item.name, item]));
  const { current, fitted, suggested } = record.parameters as unknown as Record<string, Record<string, number>>;
  const rows = Object.keys(suggested ?? {}).map((name) => {
    const field = meta[name];
    const now = current?.[name] ?? Number.NaN, fit = fitted?.[name] ?? Number.NaN, next = suggested?.[name] ?? Number.NaN;
    const moved = constrained.get(name);
    const label = field ? `${field.symbol} ${field.label} [${field.unit}]` : name;
    return el("tr", { "data-testid": `suggested-${name}`, class: moved ? "flagged" : null, "data-changed": String(next !== now) },
      el("th", { scope: "row" }, label), cell(now, now.toPrecision(4)), cell(fit, fit.toPrecision(4)),
      cell(next, next.toPrecision(4), `suggested-value-${name}`),
      el("td", { "data-testid": `constrained-${name}` }, moved
        ? `fit outside [${moved.clinical_range[0].toPrecision(3)}, ${moved.clinical_range[1].toPrecision(3)}]: fitted within it` : ""));
  });
  return el("table", { class: "data compact", "data-testid": "suggestion-parameters" },
    el("caption", {}, "laws (5.7)/(5.8) and (5.9) fitted to the optimal swing; where the unconstrained fit leaves a " +
      "clinical range (flagged) the suggestion is the fit within the ranges; the suggested column is the draft revision"),
    el("thead", {}, el("tr", {}, el("th", {}, "parameter"), el("th", {}, "current"), el("th", {}, "fitted"),
      el("th", {}, "suggested"), el("th", {}, "clinical range"))),
    el("tbody", {}, ...rows));
}

const FIGURE_ROWS: { key: keyof SwingFigures; label: string; unit: string; scale: number }[] = [
  { key: "swing_flexion_electrical_j", label: "swing flexion electrical energy E_E (5.3)", unit: "J", scale: 1 },
  { key: "swing_extension_electrical_j", label: "swing extension electrical energy E_E (5.3)", unit: "J", scale: 1 },
  { key: "swing_electrical_j", label: "swing electrical energy, both phases", unit: "J", scale: 1 },
  { key: "peak_flexion_rad", label: "peak flexion θ_K", unit: "°", scale: DEG },
  { key: "terminal_knee_velocity_rad_s", label: "terminal knee velocity θ̇_K", unit: "°/s", scale: DEG },
];

/** Per case: each figure under the baseline laws, the current parameters and the suggestion. */
export function figuresTable(record: SuggestionRecord): HTMLElement {
  const body = record.figures.flatMap((row, k) => [
    el("tr", { class: "total" }, el("td", { colspan: 5 }, `${row.case} (${row.walking_speed_m_s.toFixed(2)} m/s)`)),
    ...FIGURE_ROWS.map((figure) => {
      const [b, c, s] = [row.baseline[figure.key], row.current[figure.key], row.suggested[figure.key]];
      const change = figure.unit === "J" && c !== 0 ? `${((s / c - 1) * 100).toFixed(0)} %` : `${((s - c) * figure.scale).toFixed(1)} ${figure.unit}`;
      return el("tr", { "data-testid": `figure-${k}-${figure.key}` },
        el("th", { scope: "row" }, `${figure.label} [${figure.unit}]`),
        cell(b, (b * figure.scale).toFixed(3)), cell(c, (c * figure.scale).toFixed(3)),
        cell(s, (s * figure.scale).toFixed(3), `figure-${k}-${figure.key}-suggested`), el("td", { class: "num" }, change));
    }),
  ]);
  return el("table", { class: "data compact", "data-testid": "suggestion-figures" },
    el("caption", {}, "electrical energy negative = regenerated; change of the suggestion against the current parameters"),
    el("thead", {}, el("tr", {}, el("th", {}, "figure"), el("th", {}, "baseline laws"), el("th", {}, "current"),
      el("th", {}, "suggested"), el("th", {}, "change"))),
    el("tbody", {}, ...body));
}

export function failedList(record: SuggestionRecord): HTMLElement {
  if (record.cases_failed.length === 0) {
    return el("p", { class: "muted", "data-testid": "suggestion-failed" }, `All ${record.cases_solved} cases converged.`);
  }
  return el("ul", { class: "warnings", "data-testid": "suggestion-failed" },
    ...record.cases_failed.map((item) => el("li", {}, `${item.case}${item.phase ? `, ${item.phase.replace("_", " ")}` : ""}: ${item.error}`)));
}

type Point = { x: number; y: number | null };

/** The case's two phases on one time axis from toe-off (extension starts where flexion ends). */
function joined(phases: readonly OptimalPhaseTrace[], pick: (phase: OptimalPhaseTrace) => readonly (number | null)[] | null | undefined,
                scale = 1): Point[] {
  const out: Point[] = [];
  let offset = 0;
  for (const phase of phases) {
    const values = pick(phase) ?? [];
    phase.t_s.forEach((t, i) => {
      const value = values[i];
      out.push({ x: offset + t, y: value === null || value === undefined ? null : value * scale });
    });
    offset += phase.t_s[phase.t_s.length - 1] ?? 0;
  }
  return out;
}

const line = (label: string, data: Point[], color: number, dashed = false) =>
  ({ label, data, borderColor: colorFor(color), pointRadius: 0, parsing: false as const, spanGaps: false,
     ...(dashed ? { borderDash: [6, 4] } : {}) });

type Dataset = ReturnType<typeof line> | Record<string, unknown>;

/** One plot of the case: time since toe-off against `yTitle`; its box names both axes (data-x-title, data-y-title). */
function plot(parent: HTMLElement, testid: string, title: string, yTitle: string, datasets: Dataset[]): Chart {
  const xTitle = "time since toe-off t [s]";
  const chart = chartIn(parent, testid, { type: "line", data: { datasets: datasets as never },
    options: { plugins: { title: { display: true, text: title } },
      scales: { x: { type: "linear", ...axis(xTitle) }, y: axis(yTitle) } } });
  const box = chart.canvas.parentElement;
  if (box) Object.assign(box.dataset, { xTitle, yTitle, series: String(datasets.length) });
  return chart;
}

/** Four plots of one case's optimal swing (Figs 5.4–5.5); returns the charts to destroy later. */
export function optimumCharts(parent: HTMLElement, record: SuggestionRecord, caseIndex: number): Chart[] {
  const found = record.optima[caseIndex];
  if (!found) return [];
  const phases = found.phases;
  const end = joined(phases, (p) => p.t_s.map(() => 0)).at(-1)?.x ?? 0;
  parent.dataset.case = found.case;
  parent.dataset.points = String(phases.reduce((n, phase) => n + phase.t_s.length, 0));
  return [
    plot(parent, "optimum-angle", `Knee angle, ${found.case} (Fig 5.4)`, "knee angle θ_K [°]", [
      line("θ_K under i* (5.30)", joined(phases, (p) => p.knee_angle_rad, DEG), 0),
      line("θ_K nominal", joined(phases, (p) => p.nominal_knee_angle_rad, DEG), 1, true)]),
    plot(parent, "optimum-velocity", `Knee velocity, ${found.case} (Fig 5.4)`, "knee velocity θ̇_K [°/s]", [
      line("θ̇_K under i* (5.30)", joined(phases, (p) => p.knee_velocity_rad_s, DEG), 0),
      line("θ̇_K nominal", joined(phases, (p) => p.nominal_knee_velocity_rad_s, DEG), 1, true)]),
    plot(parent, "optimum-current", `Optimal current, ${found.case} (Fig 5.5)`, "motor current i* [A]", [
      line("i* (5.30)", joined(phases, (p) => p.current_a), 2)]),
    plot(parent, "optimum-impedance", `Motor impedance, ${found.case} (Fig 5.5)`, "motor damping B [N·m·s/rad]", [
      line("B*/n² at the motor", joined(phases, (p) => p.motor_damping_nms_rad), 0),
      { label: "0 < B < B_E = k²/R: regenerating", data: [{ x: 0, y: record.b_e_nms_rad }, { x: end, y: record.b_e_nms_rad }],
        borderWidth: 0, pointRadius: 0, backgroundColor: withAlpha(colorFor(2), 0.15), fill: "origin" }]),
  ];
}
