// The drive designer's parameter form: a preset selector and every PwmDriveParams field with the
// symbol, label and range the API schema gives it, in the drive designer's display unit.
// Unedited fields keep the preset's exact SI values; edits become overrides.

import { el } from "../lib/dom";
import {
  applyOverrides,
  DRIVE_FIELDS,
  effectiveOverrides,
  fromDisplay,
  toDisplay,
  type DriveField,
  type DriveQuery,
  type Overrides,
} from "../lib/drive-fields";
import type { DrivePreset, PwmDriveParams } from "../lib/drive-types";
import { DRIVE_UNITS, fieldTitle } from "../lib/units";

export class DriveForm {
  readonly root: HTMLElement;
  private readonly select: HTMLSelectElement;
  private readonly description = el("p", { class: "muted small", "data-testid": "preset-description" });
  private readonly inputs = new Map<DriveField, HTMLInputElement>();
  private readonly errors = el("div", { class: "form-errors", id: "drive-errors", "data-testid": "drive-error-box" });
  private readonly shownErrors = new Set<string>();
  private preset: string;
  private overrides: Overrides;

  constructor(private readonly presets: readonly DrivePreset[], start: DriveQuery,
              private readonly onChange: (query: DriveQuery) => void) {
    this.preset = start.preset;
    this.overrides = { ...start.overrides };
    this.select = el("select", { "data-testid": "drive-preset", name: "preset" },
      ...presets.map((preset) => el("option", { value: preset.id }, preset.id)));
    this.select.value = this.preset;
    this.select.addEventListener("change", () => this.choosePreset(this.select.value));
    const fields = DRIVE_FIELDS.map((field) => this.fieldRow(field.key));
    this.root = el("form", { class: "drive-form", "data-testid": "drive-form", novalidate: true },
      el("label", {}, "Parameter set", this.select), this.description, ...fields, this.errors);
    this.root.addEventListener("submit", (event) => event.preventDefault());
    this.fill();
  }

  private presetParams(): PwmDriveParams {
    const found = this.presets.find((preset) => preset.id === this.preset) ?? this.presets[0];
    if (!found) throw new Error("no drive presets");
    return found.params;
  }

  private fieldRow(key: DriveField): HTMLElement {
    const spec = DRIVE_FIELDS.find((field) => field.key === key);
    if (!spec) throw new Error(`unknown field ${key}`);
    const input = el("input", { type: "text", inputmode: "decimal", autocomplete: "off", name: key,
      "data-testid": `drive-${key}`, "aria-describedby": "drive-errors", title: fieldTitle(spec.meta, DRIVE_UNITS) });
    input.addEventListener("input", () => this.edit(key, input.value));
    this.inputs.set(key, input);
    return el("label", { class: "field" },
      el("span", {}, el("span", { class: "symbol" }, spec.symbol), ` ${spec.label} [${spec.unit}]`), input);
  }

  private fill(): void {
    const params = applyOverrides(this.presetParams(), this.preset, this.overrides);
    const description = this.presets.find((preset) => preset.id === this.preset)?.description ?? "";
    this.description.textContent = description;
    for (const spec of DRIVE_FIELDS) {
      const input = this.inputs.get(spec.key);
      const value = params[spec.key];
      if (input) input.value = typeof value === "number" ? toDisplay(value, spec.exponent) : "";
    }
  }

  private choosePreset(id: string): void {
    this.preset = id;
    this.overrides = {};
    this.fill();
    this.onChange(this.query());
  }

  private edit(key: DriveField, text: string): void {
    const spec = DRIVE_FIELDS.find((field) => field.key === key);
    if (!spec) return;
    this.overrides = effectiveOverrides(this.presetParams(), { ...this.overrides, [key]: fromDisplay(text, spec.exponent) });
    this.onChange(this.query());
  }

  query(): DriveQuery {
    return { preset: this.preset, overrides: { ...this.overrides } };
  }

  params(): PwmDriveParams {
    return applyOverrides(this.presetParams(), this.preset, this.overrides);
  }

  /** Forget the errors shown (a new round of requests is going out). */
  clearErrors(): void {
    this.shownErrors.clear();
    this.errors.replaceChildren();
    for (const input of this.inputs.values()) input.removeAttribute("aria-invalid");
  }

  /** Show a server message next to the form once, marking the `drive.*` inputs it names. */
  showError(message: string, fields: readonly string[]): void {
    for (const field of fields) {
      const input = this.inputs.get(field.replace(/^drive\./, "") as DriveField);
      if (field.startsWith("drive.") && input) input.setAttribute("aria-invalid", "true");
    }
    if (this.shownErrors.has(message)) return;
    this.shownErrors.add(message);
    this.errors.appendChild(el("p", { class: "error", role: "alert", "data-testid": "drive-error" }, message));
  }
}
