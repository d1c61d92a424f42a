// Building blocks of the drive designer page: a card with a loading/done/error status line,
// a displayed number that carries its exact value in data-value, and small option inputs.

import type { Chart } from "chart.js";
import { el } from "../lib/dom";
import { sig } from "../lib/drive-data";
import { exactValue } from "../lib/format";

export type SectionState = "loading" | "done" | "error";

export class Section {
  readonly root: HTMLElement;
  readonly options = el("div", { class: "section-options" });
  readonly body = el("div", { class: "section-body" });
  private readonly status: HTMLElement;
  private charts: Chart[] = [];
  private stops: (() => void)[] = [];

  constructor(title: string, readonly testid: string, intro: string) {
    this.status = el("p", { class: "status-line", role: "status", "data-testid": `${testid}-status` });
    this.root = el("section", { class: "card", "data-testid": testid },
      el("h2", {}, title), el("p", { class: "muted small" }, intro), this.options, this.status, this.body);
    this.setState("loading", "computing…");
  }

  setState(state: SectionState, text: string): void {
    this.status.dataset.state = state;
    this.status.textContent = text;
    this.status.className = `status-line status-line-${state}`;
    this.root.setAttribute("aria-busy", state === "loading" ? "true" : "false");
  }

  /** Replace the body: old charts and drawings are released first. */
  replace(...nodes: Node[]): void {
    this.release();
    this.body.replaceChildren(...nodes);
  }

  keep(chart: Chart): Chart {
    this.charts.push(chart);
    return chart;
  }

  onRelease(stop: () => void): void {
    this.stops.push(stop);
  }

  release(): void {
    this.charts.forEach((chart) => chart.destroy());
    this.stops.forEach((stop) => stop());
    this.charts = [];
    this.stops = [];
  }
}

/** A labelled number (`dt`/`dd`), its exact value in data-value for tests and copy-paste. */
export class Figure {
  readonly value: HTMLElement;
  readonly nodes: HTMLElement[];

  constructor(label: string, private readonly unit: string, testid: string, title = "") {
    this.value = el("dd", { "data-testid": testid, "data-value": "" }, "…");
    this.nodes = [el("dt", { title }, label), this.value];
  }

  set(value: number | null | undefined, digits = 4): void {
    this.value.dataset.value = exactValue(value ?? null);
    this.value.textContent = value === null || value === undefined ? "–" : `${sig(value, digits)}${this.unit ? ` ${this.unit}` : ""}`;
  }

  /** A new value is being computed: the old one no longer stands (data-value empties). */
  pending(): void {
    this.value.dataset.value = "";
    this.value.textContent = "…";
  }
}

export function figureList(testid: string, figures: readonly Figure[]): HTMLElement {
  return el("dl", { class: "figures", "data-testid": testid }, ...figures.flatMap((figure) => figure.nodes));
}

/** A small number input for a section option; `onInput` gets the raw text. */
export function optionInput(testid: string, value: string, onInput: (text: string) => void): HTMLInputElement {
  const input = el("input", { type: "text", inputmode: "decimal", autocomplete: "off", value, "data-testid": testid });
  input.addEventListener("input", () => onInput(input.value));
  return input;
}

export function labelled(label: string, control: HTMLElement): HTMLElement {
  return el("label", { class: "option" }, label, control);
}

/** What an option input holds for the server: blank is null, a number a number, other text as typed
 * (the server's 422 then names the field). */
export function optionValue(text: string): number | string | null {
  const trimmed = text.trim();
  if (trimmed === "") return null;
  const value = Number(trimmed);
  return Number.isFinite(value) ? value : trimmed;
}
