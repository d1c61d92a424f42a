// The actuator designer /actuator: the crank-slider paper's knee actuator.  Parameters in (model,
// gait input and every design variable of Table II as the API schema describes it), then
// POST /api/actuator/evaluate: the evaluation figures, the energy of every element over the
// stride (Figs 5–6), the tracking of the knee angle (W19), and a drawing of the mechanism of
// Fig 2 at the knee angle a slider picks, and the design in 3D on a leg walking the same stride
// (viewer-panel.ts, its cursor shared with the tracking plot's time axis).  Below, BBO runs
// (actuator-bbo.ts); "use this design" fills the form.  A 422 is shown beside the field it names.

import type { Chart } from "chart.js";
import { api, ApiError, errorMessage } from "../api/client";
import {
  ACTUATOR_MODELS,
  CADENCES,
  DESIGN_FIELDS,
  defaultDesign,
  ENERGY_ELEMENTS,
  poseAt,
  type ActuatorEvaluateIn,
  type ActuatorEvaluation,
  type ActuatorModelName,
  type Cadence,
  type CrankSliderDesign,
  type DesignField,
  type MechanismGeometry,
} from "../lib/actuator";
import { axis, chartIn, colorFor } from "../lib/charts";
import { clear, el, errorBox } from "../lib/dom";
import { exactValue, radToDeg } from "../lib/format";
import { BboPanel } from "./actuator-bbo";
import { ViewerPanel } from "./viewer-panel";

const SVG_NS = "http://www.w3.org/2000/svg";
const DRAWN_SEGMENT_M = 0.35; // thigh and shank as drawn (the paper gives no segment lengths)
const SVG_SIZE_PX = 360;

export interface DesignChoice {
  model: ActuatorModelName;
  cadence: Cadence;
  body_mass_kg: number;
  design: CrankSliderDesign;
}

export function renderActuator(root: HTMLElement): () => void {
  const page = new ActuatorPage(root);
  return () => page.stop();
}

class ActuatorPage {
  private readonly model = el("select", { name: "model", "data-testid": "actuator-model" },
    ...ACTUATOR_MODELS.map((model) => el("option", { value: model.id }, model.label)));
  private readonly cadence = el("select", { name: "cadence", "data-testid": "actuator-cadence" },
    ...CADENCES.map((cadence) => el("option", { value: cadence }, cadence)));
  private readonly bodyMass = el("input", { type: "number", step: "any", name: "body_mass_kg", min: 10, max: 400,
    value: 75, "data-testid": "actuator-body_mass_kg" });
  private readonly inputs = new Map<DesignField, HTMLInputElement>();
  private readonly fieldErrors = new Map<string, HTMLElement>();
  private readonly formError = el("div", { "data-testid": "actuator-form-error" });
  private readonly results = el("section", { class: "card", "data-testid": "actuator-results" });
  private readonly drawing = el("section", { class: "card", "data-testid": "actuator-drawing" });
  private readonly bbo: BboPanel;
  private readonly viewer = new ViewerPanel({ open: "Open 3D replay of the design",
    actuator: "The leg walking the stride as simulated under the design's u, and the crank-slider actuator placed by "
      + "(W1)–(W2): d up the thigh, a on the shank, the ballscrew between them (green while the capacitor charges, "
      + "orange while it gives charge back)",
    caption: " (Winter's cadence average; the leg sized for a 1 m hip height)" });
  private charts: Chart[] = [];
  private request = 0;

  constructor(root: HTMLElement) {
    this.model.value = "basic";
    this.cadence.value = "fast";
    const form = el("form", { class: "drive-form", "data-testid": "actuator-form", novalidate: true },
      el("label", {}, "Model", this.model), el("label", {}, "Gait input (Winter 1983 cadence)", this.cadence),
      this.labelled("body_mass_kg", el("span", {}, "body mass [kg]"), this.bodyMass),
      ...DESIGN_FIELDS.map(({ key, meta }) => {
        const input = el("input", { type: "number", step: "any", name: key, "data-testid": `design-${key}`,
          title: meta.description ?? "", ...(meta.minimum !== undefined ? { min: meta.minimum } : {}),
          ...(meta.maximum !== undefined ? { max: meta.maximum } : {}) });
        this.inputs.set(key, input);
        return this.labelled(`design.${key}`,
          el("span", {}, el("span", { class: "symbol" }, meta.symbol), ` ${meta.label} [${meta.unit}]`), input);
      }),
      el("div", { class: "buttons" }, el("button", { type: "submit", "data-testid": "actuator-evaluate" }, "Evaluate"),
        el("button", { type: "button", "data-testid": "actuator-table-iv" }, "Table IV")),
      this.formError);
    form.addEventListener("submit", (event) => {
      event.preventDefault();
      void this.evaluate();
    });
    form.querySelector("[data-testid=actuator-table-iv]")?.addEventListener("click", () => {
      this.fill({ ...this.choice(), design: defaultDesign() });
      void this.evaluate();
    });
    this.bbo = new BboPanel(() => this.choice(), (choice) => {
      this.fill(choice);
      void this.evaluate();
    });
    root.append(el("h1", {}, "Actuator designer"),
      el("p", { class: "muted" }, "The crank-slider ballscrew knee actuator with a supercapacitor (the crank-slider paper): "
        + "u-inversion (W13)–(W17) of the design on one stride, its simulation, the energy of every element and the tracking "
        + "(W19); BBO over Table II."),
      el("div", { class: "drive-layout" }, el("aside", { class: "drive-aside card" }, form),
        el("div", { class: "drive-results" }, this.results, this.drawing, this.viewer.root, this.bbo.root)));
    this.fill({ model: "basic", cadence: "fast", body_mass_kg: 75, design: defaultDesign() });
    void this.evaluate();
  }

  stop(): void {
    this.request += 1;
    this.bbo.stop();
    this.viewer.stop();
    for (const chart of this.charts) chart.destroy();
  }

  private labelled(field: string, caption: HTMLElement, input: HTMLInputElement): HTMLElement {
    const error = el("span", { class: "error small", "data-testid": `error-${field}`, hidden: true });
    this.fieldErrors.set(field, error);
    return el("label", { class: "field" }, caption, input, error);
  }

  private fill(choice: DesignChoice): void {
    this.model.value = choice.model;
    this.cadence.value = choice.cadence;
    this.bodyMass.value = String(choice.body_mass_kg);
    for (const [key, input] of this.inputs) input.value = String(choice.design[key]);
  }

  /** What the form says (fields left empty or not numbers are sent as null, for the API to name). */
  choice(): DesignChoice {
    const design: Record<string, number | null> = {};
    for (const [key, input] of this.inputs) design[key] = input.value.trim() === "" ? null : Number(input.value);
    return { model: this.model.value as ActuatorModelName, cadence: this.cadence.value as Cadence,
      body_mass_kg: Number(this.bodyMass.value), design: design as unknown as CrankSliderDesign };
  }

  private showErrors(error: unknown): void {
    for (const [, box] of this.fieldErrors) box.hidden = true;
    for (const input of [...this.inputs.values(), this.bodyMass]) input.removeAttribute("aria-invalid");
    clear(this.formError);
    if (error === null) return;
    const fields = error instanceof ApiError && Array.isArray(error.problem.errors)
      ? (error.problem.errors as { field: string; message: string }[]) : [];
    let placed = false;
    for (const { field, message } of fields) {
      const box = this.fieldErrors.get(field);
      if (!box) continue;
      box.hidden = false;
      box.textContent = message;
      box.previousElementSibling?.setAttribute("aria-invalid", "true");
      placed = true;
    }
    if (!placed) this.formError.append(errorBox(errorMessage(error), "actuator-error"));
  }

  private async evaluate(): Promise<void> {
    const request = ++this.request;
    const choice = this.choice();
    const body: ActuatorEvaluateIn = { model: choice.model, cadence: choice.cadence, body_mass_kg: choice.body_mass_kg,
      design: choice.design };
    this.results.dataset.state = "loading";
    try {
      const result = await api.post("/api/actuator/evaluate", { body });
      if (request !== this.request) return;
      this.showErrors(null);
      this.show(result);
      if (result.evaluation.feasible) this.viewer.replay({ actuator: body });
      else this.viewer.nothing(`This design is infeasible (${result.evaluation.reason}): nothing to replay.`);
    } catch (error) {
      if (request !== this.request) return;
      this.showErrors(error);
      this.results.dataset.state = "error";
    }
  }

  private show(result: ActuatorEvaluation): void {
    for (const chart of this.charts) chart.destroy();
    this.charts = [];
    clear(this.results);
    const evaluation = result.evaluation;
    this.results.dataset.state = "ready";
    this.results.dataset.feasible = String(evaluation.feasible);
    const figure = (label: string, key: string, value: number | null | undefined, digits: number): HTMLElement[] => [
      el("dt", {}, label),
      el("dd", { "data-testid": `figure-${key}`, "data-value": exactValue(value ?? null) },
        value === null || value === undefined ? "–" : value.toPrecision(digits)),
    ];
    this.results.append(el("h2", {}, `Evaluation: ${evaluation.model} model`),
      evaluation.feasible ? el("p", { class: "muted small", "data-testid": "actuator-feasible" }, "feasible design")
        : errorBox(`infeasible: ${evaluation.reason}`, "actuator-infeasible"),
      el("dl", { class: "figures" },
        ...figure("charge gained Δq_C [C]", "delta_charge_c", evaluation.delta_charge_c, 4),
        ...figure("capacitor energy gained [J]", "delta_energy_j", evaluation.delta_energy_j, 4),
        ...figure("human input [J]", "human_energy_j", evaluation.human_energy_j, 4),
        ...figure("RMS tracking (W19) [rad]", "rms_tracking_rad", evaluation.rms_tracking_rad, 3),
        ...figure("peak axial force (W20) [N]", "peak_axial_force_n", evaluation.peak_axial_force_n, 4),
        ...figure("max |u| [1]", "u_max", evaluation.u_max, 3),
        ...(evaluation.preload_n !== null ? figure("preload F_P [N]", "preload_n", evaluation.preload_n, 4) : [])));
    if (result.series) {
      this.charts.push(energyChart(this.results, evaluation.energy_j));
      const tracking = trackingChart(this.results, result.series);
      this.charts.push(tracking);
      this.viewer.follow([tracking], (time_s) => time_s);  // the tracking plot's x is time into the stride [s]
    }
    this.showDrawing(result.geometry);
  }

  private showDrawing(geometry: MechanismGeometry): void {
    clear(this.drawing);
    const samples = geometry.knee_angle_rad.length;
    const slider = el("input", { type: "range", min: 0, max: samples - 1, step: 1, value: 0,
      "data-testid": "knee-angle-slider", "aria-label": "knee angle" });
    const label = el("span", { "data-testid": "knee-angle-label" });
    const svg = document.createElementNS(SVG_NS, "svg");
    svg.setAttribute("width", String(SVG_SIZE_PX));
    svg.setAttribute("height", String(SVG_SIZE_PX));
    svg.setAttribute("data-testid", "mechanism-svg");
    svg.setAttribute("role", "img");
    const draw = (): void => {
      const pose = poseAt(geometry, Number(slider.value));
      label.textContent = `knee angle ϕ_k = ${radToDeg(pose.knee_angle_rad).toFixed(1)}°`;
      label.dataset.value = exactValue(pose.knee_angle_rad);
      drawMechanism(svg, pose);
    };
    slider.addEventListener("input", draw);
    this.drawing.append(el("h2", {}, "Mechanism (Fig 2)"),
      el("label", { class: "option" }, label, slider), svg,
      el("p", { class: "muted small" }, "Knee at the origin, thigh up, shank turning back with flexion; d on the thigh, "
        + "a on the shank turned from d by θ_2 of (W2), the ballscrew b (from c) between them. Grid: 5 cm."));
    draw();
  }
}

function energyChart(parent: HTMLElement, energy: Record<string, number | null>): Chart {
  const labels = ENERGY_ELEMENTS.map((element) => element.label);
  const values = ENERGY_ELEMENTS.map((element) => energy[element.key] ?? null);
  const box = el("div", { "data-testid": "energy-values", "data-values": JSON.stringify(values) });
  parent.append(box);
  return chartIn(parent, "energy-chart", {
    type: "bar",
    data: { labels, datasets: [{ label: "energy over the stride", data: values, backgroundColor: labels.map((_, i) => colorFor(i)) }] },
    options: { plugins: { title: { display: true, text: "Energy per element over one stride (positive: taken up; human: put in)" },
      legend: { display: false } }, scales: { x: axis("element"), y: axis("energy [J]") } },
  });
}

function trackingChart(parent: HTMLElement, series: NonNullable<ActuatorEvaluation["series"]>): Chart {
  const points = (values: (number | null)[], scale: number) =>
    series.t_s.map((t, i) => ({ x: t ?? Number.NaN, y: (values[i] ?? Number.NaN) * scale }));
  const error = series.t_s.map((t, i) => ({ x: t ?? Number.NaN,
    y: ((series.simulated_knee_angle_rad[i] ?? Number.NaN) - (series.reference_knee_angle_rad[i] ?? Number.NaN)) * 1e6 }));
  const degrees = 180 / Math.PI;
  return chartIn(parent, "tracking-chart", {
    type: "line",
    data: { datasets: [
      { label: "reference ϕ_k [°]", data: points(series.reference_knee_angle_rad, degrees), borderColor: colorFor(0), pointRadius: 0, yAxisID: "y" },
      { label: "simulated ϕ_k [°]", data: points(series.simulated_knee_angle_rad, degrees), borderColor: colorFor(1), borderDash: [6, 4], pointRadius: 0, yAxisID: "y" },
      { label: "tracking error [µrad]", data: error, borderColor: colorFor(2), pointRadius: 0, yAxisID: "error" },
    ] },
    options: { parsing: false, plugins: { title: { display: true, text: "Tracking of the knee angle (W19)" } },
      scales: { x: { type: "linear", ...axis("time [s]") }, y: { type: "linear", position: "left", ...axis("knee angle [°]") },
        error: { type: "linear", position: "right", grid: { drawOnChartArea: false }, ...axis("tracking error [µrad]") } } },
  });
}

function drawMechanism(svg: SVGSVGElement, pose: ReturnType<typeof poseAt>): void {
  while (svg.firstChild) svg.removeChild(svg.firstChild);
  const half = SVG_SIZE_PX / 2;
  const scale = half / (DRAWN_SEGMENT_M * 1.15); // px per m
  const px = (p: readonly [number, number]): [number, number] => [half + p[0] * scale, half - p[1] * scale];
  const line = (testid: string, from: readonly [number, number], to: readonly [number, number], color: string,
                width: number): void => {
    const [x1, y1] = px(from), [x2, y2] = px(to);
    const node = document.createElementNS(SVG_NS, "line");
    for (const [name, value] of Object.entries({ x1, y1, x2, y2 })) node.setAttribute(name, value.toFixed(2));
    node.setAttribute("stroke", color);
    node.setAttribute("stroke-width", String(width));
    node.setAttribute("stroke-linecap", "round");
    node.setAttribute("data-testid", testid);
    node.dataset.from = JSON.stringify(from);
    node.dataset.to = JSON.stringify(to);
    svg.appendChild(node);
  };
  for (let cm = -35; cm <= 35; cm += 5) {
    line("grid", [cm / 100, -0.4], [cm / 100, 0.4], "#eef0f4", 1);
    line("grid", [-0.4, cm / 100], [0.4, cm / 100], "#eef0f4", 1);
  }
  const [sx, sy] = pose.shank_direction;
  line("thigh", [0, 0], [0, DRAWN_SEGMENT_M], "#9aa5b8", 10);
  line("shank", [0, 0], [sx * DRAWN_SEGMENT_M, sy * DRAWN_SEGMENT_M], "#9aa5b8", 10);
  line("link-d", pose.knee, pose.thigh_mount, colorFor(0), 4);
  line("link-a", pose.knee, pose.crank_end, colorFor(1), 4);
  if (pose.offset_end) {
    line("link-c", pose.thigh_mount, pose.offset_end, colorFor(3), 4);
    line("screw-b", pose.offset_end, pose.crank_end, pose.feasible ? colorFor(2) : "#a4161a", 6);
  }
  svg.dataset.kneeAngleRad = exactValue(pose.knee_angle_rad);
}
