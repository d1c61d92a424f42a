// /optimal: the servo problem of the dissertation's Appendix I (GET /api/optimal/servo).  One
// input per ServoProblem field with the label, symbol and unit the API schema gives it; every
// edit re-queries after a pause (an answer to an older query is dropped) and the URL carries
// the values.  Plots: B*(t) counted down to the end of the horizon with B_MPT, B_EFF and the
// regenerating band 0 < B < B_E (Figs 5.15–5.16), and the velocity and current under it.

import { Chart, Filler } from "chart.js";
import { ApiError, api, errorMessage } from "../api/client";
import { FIELDS } from "../api/fields";
import { axis, chartIn, colorFor, withAlpha } from "../lib/charts";
import { debounce, Latest } from "../lib/debounce";
import { el, errorBox } from "../lib/dom";
import { problemFields } from "../lib/drive-fields";
import { exactValue } from "../lib/format";
import type { Cleanup } from "./page";

Chart.register(Filler);

type ServoMeta = typeof FIELDS.ServoProblem;
type ServoField = keyof ServoMeta;
type ServoSolution = Awaited<ReturnType<typeof solve>>;

export const SERVO_REQUERY_MS = 250;
/** A geared motor like the ECT's (Table 5.2's k and R) on a shaft of modest inertia. */
export const SERVO_START: Readonly<Partial<Record<ServoField, number>>> = {
  inertia_kg_m2: 2e-4, friction_nms_rad: 1e-4, torque_constant_nm_per_a: 0.0105, resistance_ohm: 0.61,
  horizon_s: 3, velocity0_rad_s: 300,
};
const FIELD_KEYS = Object.keys(FIELDS.ServoProblem) as ServoField[];

function solve(query: Record<string, string>) {
  return api.get("/api/optimal/servo", { query: query as never });
}

/** The form's text by field: the URL's values, else the start values, else the schema default. */
export function startValues(search: string): Record<ServoField, string> {
  const params = new URLSearchParams(search);
  const out = {} as Record<ServoField, string>;
  for (const key of FIELD_KEYS) {
    const meta = FIELDS.ServoProblem[key] as { default?: unknown };
    const fallback = SERVO_START[key] ?? (typeof meta.default === "number" ? meta.default : "");
    out[key] = params.get(key) ?? String(fallback);
  }
  return out;
}

function figure(label: string, unit: string, testid: string): { nodes: HTMLElement[]; set(value: number | null): void } {
  const value = el("dd", { "data-testid": testid, "data-value": "" }, "…");
  return {
    nodes: [el("dt", {}, label), value],
    set(shown) {
      value.dataset.value = exactValue(shown);
      value.textContent = shown === null ? "–" : `${Number(shown.toPrecision(5))} ${unit}`;
    },
  };
}

class OptimalPage {
  private readonly latest = new Latest();
  private readonly inputs = new Map<ServoField, HTMLInputElement>();
  private readonly status = el("p", { class: "status-line", role: "status", "data-testid": "servo-status" });
  private readonly error = el("div", { "data-testid": "servo-error-box" });
  private readonly plots = el("div", { class: "drive-results" });
  private readonly figures = {
    b_mpt: figure("B_MPT, maximum power transfer (5.12)", "N·m·s/rad", "servo-b-mpt"),
    b_eff: figure("B_EFF, peak efficiency (5.13)", "N·m·s/rad", "servo-b-eff"),
    b_e: figure("B_E, short-circuit damping", "N·m·s/rad", "servo-b-e"),
    start: figure("B*(0)", "N·m·s/rad", "servo-b-start"),
    end: figure("B*(T)", "N·m·s/rad", "servo-b-end"),
    lambda: figure("|λ| (5.20)", "1/s", "servo-lambda"),
    energy: figure("E (5.15), negative = regenerated", "J", "servo-energy"),
    cost: figure("J (5.21), with the goals", "J", "servo-cost"),
  };
  private charts: Chart[] = [];
  private readonly requery = debounce(() => void this.refresh(), SERVO_REQUERY_MS);

  constructor(root: HTMLElement, search: string) {
    document.title = "Optimal regeneration – RegenLab";
    const values = startValues(search);
    const form = el("form", { class: "drive-form", "data-testid": "servo-form", novalidate: true },
      ...FIELD_KEYS.map((key) => this.fieldRow(key, values[key])), this.error);
    form.addEventListener("submit", (event) => event.preventDefault());
    root.replaceChildren(
      el("h1", {}, "Optimal regeneration"),
      el("p", { class: "muted" }, "The dissertation's Appendix I: a mass-damper on a DC motor (Fig 5.14) regenerating " +
        "over a fixed horizon T. Pontryagin's principle gives the optimal damping B*(t) (5.19): it starts near " +
        "B_EFF on a long horizon and ends at B_MPT unless a terminal velocity goal says otherwise."),
      el("div", { class: "drive-layout" }, el("aside", { class: "card drive-aside" }, form),
        el("div", {}, el("section", { class: "card" }, el("h2", {}, "Key figures"), this.status,
          el("dl", { class: "figures", "data-testid": "servo-figures" },
            ...Object.values(this.figures).flatMap((shown) => shown.nodes))), this.plots)));
    void this.refresh();
  }

  private fieldRow(key: ServoField, value: string): HTMLElement {
    const meta = FIELDS.ServoProblem[key];
    const input = el("input", { type: "text", inputmode: "decimal", autocomplete: "off", name: key, value,
      "data-testid": `servo-${key}`, title: meta.description ?? "" });
    input.addEventListener("input", () => {
      this.latest.invalidate();
      this.status.dataset.state = "loading";
      this.status.textContent = "waiting for the inputs to settle…";
      this.requery();
    });
    this.inputs.set(key, input);
    return el("label", { class: "field" },
      el("span", {}, el("span", { class: "symbol" }, meta.symbol), ` ${meta.label} [${meta.unit}]`), input);
  }

  private query(): Record<string, string> {
    const out: Record<string, string> = {};
    for (const [key, input] of this.inputs) if (input.value.trim() !== "") out[key] = input.value.trim();
    return out;
  }

  private async refresh(): Promise<void> {
    const ticket = this.latest.next();
    const query = this.query();
    history.replaceState(null, "", `/optimal?${new URLSearchParams(query).toString()}`);
    this.status.dataset.state = "loading";
    this.status.textContent = "solving…";
    try {
      const solution = await solve(query);
      if (!this.latest.isCurrent(ticket)) return;
      this.showErrors([], "");
      this.render(solution);
      this.status.dataset.state = "done";
      this.status.textContent = "up to date";
    } catch (error) {
      if (!this.latest.isCurrent(ticket)) return;
      const fields = error instanceof ApiError ? problemFields(error.problem) : [];
      this.showErrors(fields.map((field) => field.replace(/^query\./, "")), errorMessage(error));
      this.status.dataset.state = "error";
      this.status.textContent = errorMessage(error);
    }
  }

  private showErrors(fields: readonly string[], message: string): void {
    for (const [key, input] of this.inputs) input.setAttribute("aria-invalid", String(fields.includes(key)));
    this.error.replaceChildren(...(message ? [errorBox(message, "servo-error")] : []));
  }

  private render(solution: ServoSolution): void {
    const damping = solution.damping_nms_rad;
    this.figures.b_mpt.set(solution.b_mpt);
    this.figures.b_eff.set(solution.b_eff);
    this.figures.b_e.set(solution.b_e);
    this.figures.start.set(damping[0] ?? null);
    this.figures.end.set(damping[damping.length - 1] ?? null);
    this.figures.lambda.set(solution.eigenvalues[1] ?? null);
    this.figures.energy.set(solution.energy_j);
    this.figures.cost.set(solution.cost_j);
    this.charts.forEach((chart) => chart.destroy());
    this.plots.replaceChildren();
    const horizon = solution.t_s[solution.t_s.length - 1] ?? 0;
    const countdown = solution.t_s.map((t) => horizon - t);
    const line = (values: readonly (number | null)[], at: readonly number[] = countdown) =>
      values.map((y, i) => ({ x: at[i] ?? 0, y }));
    const level = (value: number) => [{ x: 0, y: value }, { x: horizon, y: value }];
    const damping_card = el("section", { class: "card" }, el("h2", {}, "Optimal damping, counted down (Figs 5.15–5.16)"));
    const motion_card = el("section", { class: "card" }, el("h2", {}, "Velocity and current under B*"));
    this.plots.append(damping_card, motion_card);
    this.charts = [
      chartIn(damping_card, "servo-damping", {
        type: "line",
        data: { datasets: [
          { label: "B* (5.19)", data: line(damping), borderColor: colorFor(0), pointRadius: 0, parsing: false },
          { label: "B_MPT", data: level(solution.b_mpt), borderColor: colorFor(1), borderDash: [6, 4], pointRadius: 0 },
          { label: "B_EFF", data: level(solution.b_eff), borderColor: colorFor(2), borderDash: [2, 3], pointRadius: 0 },
          { label: "0 < B < B_E: regenerating", data: level(solution.b_e), borderWidth: 0, pointRadius: 0,
            backgroundColor: withAlpha(colorFor(2), 0.1), fill: "origin" },
        ] },
        options: { scales: { x: { type: "linear", reverse: true, ...axis("time remaining T − t [s]") },
          y: { min: 0, ...axis("damping B [N·m·s/rad]") } } },
      }),
      chartIn(motion_card, "servo-motion", {
        type: "line",
        data: { datasets: [
          { label: "q̇ [rad/s]", data: line(solution.velocity_rad_s, solution.t_s), borderColor: colorFor(0),
            pointRadius: 0, yAxisID: "y", parsing: false },
          { label: "i* (5.18) [A]", data: line(solution.current_a, solution.t_s), borderColor: colorFor(1),
            pointRadius: 0, yAxisID: "current", parsing: false },
        ] },
        options: { scales: { x: { type: "linear", ...axis("time t [s]") }, y: axis("velocity q̇ [rad/s]"),
          current: { position: "right", ...axis("current i* [A]") } } },
      }),
    ];
    this.plots.dataset.points = String(solution.t_s.length);
  }

  stop(): void {
    this.requery.cancel();
    this.latest.invalidate();
    this.charts.forEach((chart) => chart.destroy());
  }
}

export function renderOptimal(root: HTMLElement, search: string): Cleanup {
  const page = new OptimalPage(root, search);
  return () => page.stop();
}
