// The damping-emulation section (Figs 4.3–4.5): case, gains and scenario inputs; conventional
// vs passive traces, the power plane, the root locus, B_crit and B_MAX, and a summary table.

import { FIELDS } from "../api/fields";
import { el } from "../lib/dom";
import { sig } from "../lib/drive-data";
import type { DrivePresets, EmulationRequest, EmulationResult, EmulationSummary, PwmDriveParams, Scenario } from "../lib/drive-types";
import { exactValue } from "../lib/format";
import { fieldLabel, fieldTitle } from "../lib/units";
import { dutyChart, powerPlaneChart, rootLocusChart, stabilityChart, torqueTimeChart, velocityChart } from "./drive-charts";
import { Figure, figureList, labelled, optionInput, optionValue, Section } from "./drive-section";

type ScenarioNumber = keyof typeof FIELDS.ScenarioIn;

/** One input per number of the scenario, labelled from the API schema (blank: null where allowed). */
const SCENARIO_INPUTS: readonly ScenarioNumber[] = Object.keys(FIELDS.ScenarioIn) as ScenarioNumber[];

function scenarioLabel(key: ScenarioNumber): string {
  const meta = FIELDS.ScenarioIn[key];
  const blank = "nullable" in meta && meta.nullable ? " (blank: none)" : "";
  return `${fieldLabel(meta, {}, { symbol: true })}${blank}`;
}
const CUSTOM = "custom";

interface SummaryColumn {
  field: keyof EmulationSummary;
  label: string;
  digits: number;
  scale?: number;
}

const SUMMARY_COLUMNS: readonly SummaryColumn[] = [
  { field: "peak_velocity_final_rad_s", label: "peak |q̇|, last period [rad/s]", digits: 4 },
  { field: "ideal_peak_velocity_final_rad_s", label: "ideal damper (4.9) [rad/s]", digits: 4 },
  { field: "final_amplitude_ratio", label: "ratio [–]", digits: 3 },
  { field: "active_energy_j", label: "energy into the mechanism [J]", digits: 3 },
  { field: "active_time_fraction", label: "time in active quadrants [%]", digits: 3, scale: 100 },
  { field: "net_motor_energy_j", label: "net motor energy [J] (− absorbed)", digits: 3 },
  { field: "supply_energy_j", label: "supply energy [J] (− regenerated)", digits: 3 },
  { field: "saturated_fraction", label: "duty saturated [% of time]", digits: 3, scale: 100 },
  { field: "diverged_at_s", label: "diverged at [s] (– : did not)", digits: 3 },
];

const SCHEMES = ["conventional", "passive"] as const;

function summaryCell(result: EmulationResult, scheme: (typeof SCHEMES)[number], column: SummaryColumn): HTMLElement {
  const raw = result[scheme].summary[column.field];
  const value = typeof raw === "number" ? raw * (column.scale ?? 1) : null;
  return el("td", { class: "num", "data-testid": `emulation-${scheme}-${column.field}`, "data-value": exactValue(value) },
    sig(value, column.digits));
}

/** One row per figure, one column per scheme. */
function summaryTable(result: EmulationResult): HTMLElement {
  const rows = SUMMARY_COLUMNS.map((column) =>
    el("tr", {}, el("th", { scope: "row" }, column.label), ...SCHEMES.map((scheme) => summaryCell(result, scheme, column))));
  return el("div", { class: "scroll" }, el("table", { class: "data compact", "data-testid": "emulation-summary" },
    el("caption", {}, "Last forcing period against the ideal damper (4.9); energies over the whole run"),
    el("thead", {}, el("tr", {}, el("th", {}, ""), ...SCHEMES.map((scheme) => el("th", { class: "num" }, scheme)))),
    el("tbody", {}, ...rows)));
}

export class EmulationSection {
  readonly section = new Section("Conventional vs passive damping emulation (Figs 4.3–4.5)", "emulation",
    "A motor emulates a damper τ = −B·q̂ on the rig of Table 4.1 (I_0 = 0.002 kg·m², B_0 = 0.013 N·m·s/rad) under " +
    "a sinusoidal torque.  Conventional switching can feed energy into the mechanism and go unstable above B_crit; " +
    "passive switching cannot, but saturates at the short-circuit damping B_MAX.");
  readonly bMax = new Figure("B_MAX = (k·n)²/R (section 4.6)", "N·m·s/rad", "b-max", "largest damping passive switching reaches");
  readonly bCrit = new Figure("B_crit, conventional (4.10)", "N·m·s/rad", "b-crit", "stability limit of conventional emulation");
  private readonly caseSelect: HTMLSelectElement;
  private readonly gainSelect: HTMLSelectElement;
  private readonly inputs = new Map<ScenarioNumber, HTMLInputElement>();
  private readonly friction = el("input", { type: "checkbox", "data-testid": "scenario-include_coulomb_friction" });
  private readonly note = el("p", { class: "muted small", "data-testid": "emulation-note" });

  constructor(private readonly presets: DrivePresets, private readonly onChange: () => void) {
    const cases = presets.emulation_cases;
    this.caseSelect = el("select", { "data-testid": "emulation-case" },
      ...cases.map((item) => el("option", { value: item.id }, item.description)), el("option", { value: CUSTOM }, "custom"));
    this.gainSelect = el("select", { "data-testid": "emulation-gains" },
      ...Object.keys(presets.controllers).map((name) => el("option", { value: name }, name)));
    this.caseSelect.addEventListener("change", () => this.chooseCase(this.caseSelect.value));
    this.gainSelect.addEventListener("change", () => this.edited());
    this.friction.addEventListener("change", () => this.edited());
    const fields = SCENARIO_INPUTS.map((key) => {
      const input = optionInput(`scenario-${key}`, "", () => this.edited());
      input.title = fieldTitle(FIELDS.ScenarioIn[key], {});
      this.inputs.set(key, input);
      return labelled(scenarioLabel(key), input);
    });
    this.section.options.append(labelled("case", this.caseSelect), labelled("PI gains", this.gainSelect), ...fields,
      el("label", { class: "option checkbox" }, this.friction, "Coulomb friction τ_0"),
      figureList("emulation-figures", [this.bMax, this.bCrit]));
    this.chooseCase(cases.at(-1)?.id ?? CUSTOM, false);
  }

  private chooseCase(id: string, notify = true): void {
    const found = this.presets.emulation_cases.find((item) => item.id === id);
    this.caseSelect.value = found ? id : CUSTOM;
    if (found) {
      this.gainSelect.value = found.controller_preset;
      for (const key of SCENARIO_INPUTS) {
        const input = this.inputs.get(key);
        const value = found.scenario[key];
        if (input) input.value = value === null || value === undefined ? "" : String(value);
      }
      this.friction.checked = found.scenario.include_coulomb_friction;
    }
    if (notify) this.onChange();
  }

  private edited(): void {
    this.caseSelect.value = CUSTOM;
    this.onChange();
  }

  request(drive: PwmDriveParams): EmulationRequest {
    const scenario: Record<string, unknown> = { include_coulomb_friction: this.friction.checked };
    for (const key of SCENARIO_INPUTS) scenario[key] = optionValue(this.inputs.get(key)?.value ?? "");
    return {
      drive, rig: this.presets.rig, controller_preset: this.gainSelect.value as EmulationRequest["controller_preset"],
      scenario: scenario as Scenario, max_points: 2000, locus_points: 400,
    };
  }

  markInvalid(fields: readonly string[]): void {
    for (const [key, input] of this.inputs) {
      if (fields.includes(`scenario.${key}`)) input.setAttribute("aria-invalid", "true");
      else input.removeAttribute("aria-invalid");
    }
  }

  render(result: EmulationResult, request: EmulationRequest): void {
    this.bMax.set(result.b_max_nms_rad);
    this.bCrit.set(result.b_crit_nms_rad);
    const commanded = [request.scenario?.damping_nms_rad ?? 0, request.scenario?.damping_after_nms_rad ?? 0];
    const beyond = commanded.filter((b) => b > result.b_max_nms_rad);
    this.note.textContent = [
      result.b_crit_nms_rad === null ? "The conventional loop is stable up to 10·B_MAX with these gains." : "",
      result.b_crit_nms_rad === 0 ? "With these gains the conventional loop is unstable already at B = 0." : "",
      beyond.length ? `B = ${beyond.map((b) => sig(b, 3)).join(", ")} N·m·s/rad exceeds B_MAX: passive switching saturates at short circuit there.` : "",
      result.conventional.trace.diverged ? `The conventional run diverged at t = ${sig(result.conventional.trace.diverged_at_s, 3)} s.` : "",
    ].filter(Boolean).join(" ");
    const grid = el("div", { class: "chart-grid" });
    this.section.replace(this.note, summaryTable(result), grid);
    const s = this.section;
    s.keep(torqueTimeChart(grid, result));
    s.keep(powerPlaneChart(grid, result, commanded));
    s.keep(velocityChart(grid, result));
    s.keep(dutyChart(grid, result));
    s.keep(rootLocusChart(grid, result));
    s.keep(stabilityChart(grid, result));
  }

  pending(): void {
    this.bMax.pending();
    this.bCrit.pending();
  }
}
