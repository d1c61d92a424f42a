// The feedforward lookup-table section (section 4.4.2, (4.15)): resolution inputs, the error
// report against the averaged model, and the JSON / C header downloads.

import { errorMessage } from "../api/client";
import { FIELDS } from "../api/fields";
import { el, errorBox } from "../lib/dom";
import { sig } from "../lib/drive-data";
import type { ErrorReport, LookupFormat, LookupRequest, LookupTable, PwmDriveParams, TableResolution } from "../lib/drive-types";
import { exactValue } from "../lib/format";
import { fieldLabel, fieldTitle } from "../lib/units";
import { Figure, figureList, labelled, optionInput, optionValue, Section } from "./drive-section";

/** One input per table axis setting, labelled and filled from the API schema. */
const RESOLUTION_INPUTS = Object.keys(FIELDS.TableResolutionIn) as (keyof typeof FIELDS.TableResolutionIn)[];

type RegionKey = "table" | "plane";
const REPORT_COLUMNS: readonly [keyof ErrorReport["table"], string, number][] = [
  ["points", "test points", 1],
  ["max_abs_current_error_a", "max |Δi| [A]", 1],
  ["rms_current_error_a", "rms Δi [A]", 1],
  ["max_abs_damping_error_nms_rad", "max |Δz| [N·m·s/rad]", 1],
  ["rms_damping_error_nms_rad", "rms Δz [N·m·s/rad]", 1],
  ["max_damping_error_fraction_of_max", "max |Δz| / z(1, ω) [%]", 100],
];

function reportTable(report: ErrorReport): HTMLElement {
  const row = (region: RegionKey, label: string) => el("tr", {}, el("td", {}, label),
    ...REPORT_COLUMNS.map(([field, , scale]) => {
      const value = report[region][field] * scale;
      return el("td", { class: "num", "data-testid": `report-${region}-${field}`, "data-value": exactValue(value) }, sig(value, 3));
    }));
  return el("div", { class: "scroll" }, el("table", { class: "data", "data-testid": "lookup-report" },
    el("caption", {}, `Resulting current and damping against the averaged model, on a test grid ${report.density}× finer than the cells`),
    el("thead", {}, el("tr", {}, el("th", {}, "served by"), ...REPORT_COLUMNS.map(([, label]) => el("th", {}, label)))),
    el("tbody", {}, row("table", "table cells (discontinuous regime)"), row("plane", "plane (4.15) (continuous regime)"))));
}

export class LookupSection {
  readonly section = new Section("Feedforward lookup table (section 4.4.2)", "lookup",
    "Duty cycle for a desired current at a motor speed, for firmware: a table for the discontinuous regime and a " +
    "plane u = (i − α2·ω − α3)/α1 (4.15) for the continuous one.  Int16 cells, −1 = use the plane.");
  private readonly inputs = new Map<keyof TableResolution, HTMLInputElement>();
  private readonly dims = new Figure("table size", "cells", "table-dims");
  private readonly bytes = new Figure("as int16", "kB", "table-bytes");
  private readonly alpha1 = new Figure("α1", "A", "plane-alpha1");
  private readonly alpha2 = new Figure("α2", "A·s/rad", "plane-alpha2");
  private readonly alpha3 = new Figure("α3", "A", "plane-alpha3");
  private readonly downloadError = el("div");

  constructor(private readonly onChange: () => void, private readonly download: (format: LookupFormat) => Promise<void>) {
    const fields = RESOLUTION_INPUTS.map((key) => {
      const meta = FIELDS.TableResolutionIn[key];
      const input = optionInput(`resolution-${key}`, String(meta.default), () => this.onChange());
      input.title = fieldTitle(meta, {});
      this.inputs.set(key, input);
      return labelled(fieldLabel(meta, {}), input);
    });
    const json = this.button("Download JSON", "download-json", "json");
    const header = this.button("Download C header", "download-c", "c");
    this.section.options.append(...fields, el("div", { class: "buttons" }, json, header), this.downloadError);
  }

  private button(text: string, testid: string, format: LookupFormat): HTMLButtonElement {
    const button = el("button", { type: "button", "data-testid": testid }, text);
    button.addEventListener("click", () => {
      button.disabled = true;
      this.downloadError.replaceChildren();
      this.download(format)
        .catch((error: unknown) => this.downloadError.appendChild(errorBox(errorMessage(error), "download-error")))
        .finally(() => (button.disabled = false));
    });
    return button;
  }

  request(drive: PwmDriveParams): LookupRequest {
    const resolution: Record<string, unknown> = {};
    for (const key of RESOLUTION_INPUTS) resolution[key] = optionValue(this.inputs.get(key)?.value ?? "");
    return { drive, resolution: resolution as TableResolution };
  }

  markInvalid(fields: readonly string[]): void {
    for (const [key, input] of this.inputs) {
      if (fields.includes(`resolution.${key}`)) input.setAttribute("aria-invalid", "true");
      else input.removeAttribute("aria-invalid");
    }
  }

  render(table: LookupTable): void {
    const rows = table.current_axis.count;
    const columns = table.velocity_axis.count;
    this.dims.set(rows * columns, 6);
    this.dims.value.textContent = `${rows} × ${columns} (current rows × speed columns)`;
    this.dims.value.dataset.rows = String(rows);
    this.dims.value.dataset.columns = String(columns);
    this.bytes.set((rows * columns * 2) / 1000, 4);
    this.alpha1.set(table.plane.alpha1_a);
    this.alpha2.set(table.plane.alpha2_a_s_per_rad);
    this.alpha3.set(table.plane.alpha3_a);
    const figures = figureList("lookup-figures", [this.dims, this.bytes, this.alpha1, this.alpha2, this.alpha3]);
    const axes = el("p", { class: "muted small" },
      `Rows every ${sig(table.current_axis.step_a, 4)} A from ${sig(table.current_axis.min_a, 4)} A; columns every ` +
      `${sig(table.velocity_axis.step_rad_s, 4)} rad/s from ${sig(table.velocity_axis.min_rad_s, 4)} rad/s (motor speed).`);
    this.section.replace(figures, axes, table.report ? reportTable(table.report) : el("p", { class: "muted" }, "no error report"));
  }
}
