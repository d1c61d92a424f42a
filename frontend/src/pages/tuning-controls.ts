// One control per control-law parameter: a slider over its clinical range and a number field
// (which may go outside it: the server then says why), with its symbol, label, unit and range
// from the parameter schema, and the server's message for it beside it.

import { el } from "../lib/dom";
import { outsideClinical, parseNumber, sliderStep, type ParameterSpec } from "../lib/tuning";

export class ParameterControl {
  readonly root: HTMLElement;
  readonly slider: HTMLInputElement;
  readonly field: HTMLInputElement;
  private readonly note = el("span", { class: "muted tuning-note" });
  private readonly message: HTMLElement;

  constructor(readonly spec: ParameterSpec, value: number, onChange: () => void) {
    const [low, high] = spec.clinical;
    const name = spec.name;
    this.slider = el("input", { type: "range", min: low, max: high, step: sliderStep(spec), value,
      "data-testid": `param-slider-${name}`, "aria-label": `${spec.label} [${spec.unit}]` });
    this.field = el("input", { type: "number", step: "any", value, autocomplete: "off", name,
      "data-testid": `param-${name}`, title: spec.description });
    this.message = el("p", { class: "error", role: "alert", hidden: true, "data-testid": `param-error-${name}` });
    this.slider.addEventListener("input", () => {
      this.field.value = this.slider.value;
      this.changed();
      onChange();
    });
    this.field.addEventListener("input", () => {
      const typed = parseNumber(this.field.value);
      if (typed !== null) this.slider.value = String(typed);
      this.changed();
      onChange();
    });
    const physical = `${spec.minimum ?? "−∞"} … ${spec.maximum ?? "∞"}`;
    this.root = el("div", { class: "field tuning-control", "data-testid": `param-row-${name}` },
      el("label", { for: `param-${name}` }, el("span", { class: "symbol" }, spec.symbol), ` ${spec.label} [${spec.unit}]`),
      el("div", { class: "tuning-inputs" }, this.slider, this.field),
      el("span", { class: "muted", "data-testid": `param-range-${name}` },
        `clinical range ${low} … ${high} ${spec.unit} (physical ${physical}); default ${spec.default}`),
      this.note, this.message);
    this.field.id = `param-${name}`;
    this.changed();
  }

  /** The typed value (null while the field holds no number). */
  value(): number | null {
    return parseNumber(this.field.value);
  }

  set(value: number): void {
    this.field.value = String(value);
    this.slider.value = String(value);
    this.changed();
  }

  /** The server's message for this parameter, or none. */
  showError(message: string | null): void {
    this.message.hidden = message === null;
    this.message.textContent = message ?? "";
    this.field.setAttribute("aria-invalid", String(message !== null));
  }

  private changed(): void {
    const value = this.value();
    this.note.textContent = value === null ? "not a number"
      : outsideClinical(this.spec, value) ? "outside the clinical range: a revision with it is refused" : "";
  }
}
