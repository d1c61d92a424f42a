// The trial page's drive identification: "Identify the drive" queues an identification job
// (POST /api/trials/{id}/identifications), a progress bar follows it, and its result is shown:
// the identified values against the profile's with 95 % intervals, R², residual RMS, the strides
// used and rejected, modelled vs implied friction torque at the knee with the identity line, and
// "Adopt as device profile".  Labels and units are the API schema's (api/fields.ts); value cells
// carry the value exactly as the API sent it (SI) in data-value.

import { Chart, ScatterController } from "chart.js";
import { api, errorMessage } from "../api/client";
import { FIELDS, type FieldMeta } from "../api/fields";
import type { Identification, IdentificationRecord } from "../api/types";
import { axis, chartIn, colorFor, withAlpha } from "../lib/charts";
import { clear, el, errorBox, progressBar } from "../lib/dom";
import { describeError, exactValue } from "../lib/format";
import { followJob, progressPercent, type JobFollower } from "../lib/jobs";
import { fieldLabel, TRIAL_UNITS } from "../lib/units";

Chart.register(ScatterController);

type Profile = IdentificationRecord["profile"];

interface Row {
  field: string;
  meta: Pick<FieldMeta, "label" | "symbol" | "unit">;
  profile_value: number;
}

/** The estimated parameters in the record's order, with their labels and the profile's values. */
export function identifiedRows(record: IdentificationRecord): Row[] {
  const profile: Profile = record.profile;
  const drive = FIELDS.DriveParams as Record<string, FieldMeta | undefined>;
  const leg = FIELDS.LegParams;
  return Object.keys(record.estimates).map((field): Row => {
    if (field === "mass_com_distance_kg_m") {
      const mass = leg.shank_foot_mass_kg!, distance = leg.com_distance_m!;
      return { field, meta: { label: `${mass.label} × ${distance.label}`, symbol: `${mass.symbol}·${distance.symbol}`, unit: `${mass.unit}·${distance.unit}` },
        profile_value: profile.leg.shank_foot_mass_kg * profile.leg.com_distance_m };
    }
    if (field === "inertia_about_knee_kg_m2") return { field, meta: leg.inertia_about_knee_kg_m2!, profile_value: profile.leg.inertia_about_knee_kg_m2 };
    const meta = drive[field];
    const value = (profile.drive as unknown as Record<string, number>)[field];
    return { field, meta: meta ?? { label: field, symbol: "", unit: "1" }, profile_value: value ?? Number.NaN };
  });
}

function num(value: number | null, testid?: string): HTMLElement {
  return el("td", { class: "num", "data-value": exactValue(value), ...(testid ? { "data-testid": testid } : {}) },
    value === null ? "–" : value.toPrecision(4));
}

function valuesTable(record: IdentificationRecord): HTMLElement {
  const head = el("tr", {}, el("th", {}, "parameter"), el("th", {}, "profile"), el("th", {}, "identified"),
    el("th", {}, "95 % interval"), el("th", {}, "change"));
  const rows = identifiedRows(record).map((row) => {
    const estimate = record.estimates[row.field] ?? Number.NaN;
    const [lo, hi] = record.ci95[row.field] ?? [Number.NaN, Number.NaN];
    const change = row.profile_value !== 0 ? (estimate / row.profile_value - 1) * 100 : Number.NaN;
    return el("tr", { "data-testid": `identified-${row.field}` },
      el("th", { scope: "row" }, fieldLabel({ ...row.meta, type: "number" }, TRIAL_UNITS, { symbol: true })),
      num(row.profile_value, `profile-value-${row.field}`), num(estimate, `identified-value-${row.field}`),
      el("td", { class: "num", "data-lo": exactValue(lo), "data-hi": exactValue(hi), "data-testid": `ci95-${row.field}` },
        `${lo.toPrecision(4)} – ${hi.toPrecision(4)}`),
      el("td", { class: "num" }, Number.isFinite(change) ? `${change >= 0 ? "+" : ""}${change.toFixed(1)} %` : "–"));
  });
  return el("table", { class: "data compact", "data-testid": "identification-values" },
    el("caption", {}, `friction in the ${record.friction_frame.replace("_", "-")} frame (section 5.2.1); a negative friction estimate is held at 0 in the profile`),
    el("thead", {}, head), el("tbody", {}, ...rows));
}

function qualityList(record: IdentificationRecord): HTMLElement {
  const meta = FIELDS.IdentificationRecord;
  const facts: [string, string, string][] = [
    [fieldLabel({ ...meta.r2!, type: "number" }, TRIAL_UNITS, { symbol: true }), exactValue(record.r2), record.r2 === null ? "–" : record.r2.toFixed(4)],
    [fieldLabel(meta.rms_residual_nm!, TRIAL_UNITS, { symbol: true }), exactValue(record.rms_residual_nm), record.rms_residual_nm.toPrecision(3)],
    [fieldLabel(meta.strides_used!, TRIAL_UNITS), String(record.strides_used), String(record.strides_used)],
    ["strides rejected", String(record.strides_rejected.length), String(record.strides_rejected.length)],
    [fieldLabel(meta.samples_used!, TRIAL_UNITS), String(record.samples_used), String(record.samples_used)],
  ];
  return el("dl", { class: "facts", "data-testid": "identification-quality" },
    ...facts.flatMap(([name, value, shown], k) => [el("dt", {}, name),
      el("dd", { "data-value": value, "data-testid": `quality-${["r2", "rms", "strides-used", "strides-rejected", "samples-used"][k]}` }, shown)]));
}

function rejectedList(record: IdentificationRecord): HTMLElement {
  if (record.strides_rejected.length === 0) return el("p", { class: "muted", "data-testid": "identification-rejected" }, "No stride was rejected.");
  return el("ul", { class: "warnings", "data-testid": "identification-rejected" },
    ...record.strides_rejected.map((stride) => el("li", {}, `stride ${stride.index} (t = ${stride.t_start_s.toFixed(2)} s): ${stride.reason}`)));
}

/** Modelled against implied friction torque at the knee [N·m], with the identity line. */
export function torqueScatter(parent: HTMLElement, record: IdentificationRecord): Chart {
  const meta = FIELDS.IdentifiedTorque;
  const { implied_friction_torque_nm: implied, modelled_friction_torque_nm: modelled } = record.torque;
  const points = implied.map((x, k) => ({ x, y: modelled[k] ?? Number.NaN }));
  const all = [...implied, ...modelled];
  const lo = Math.min(...all), hi = Math.max(...all);
  const xTitle = fieldLabel(meta.implied_friction_torque_nm!, TRIAL_UNITS, { symbol: true });
  const yTitle = fieldLabel(meta.modelled_friction_torque_nm!, TRIAL_UNITS, { symbol: true });
  const chart = chartIn(parent, "identification-scatter", {
    type: "scatter",
    data: {
      datasets: [
        { label: `swing samples (${points.length} of ${record.torque.n_samples})`, data: points, pointRadius: 1.5,
          backgroundColor: withAlpha(colorFor(0), 0.45), borderColor: withAlpha(colorFor(0), 0.45) },
        { label: "identity (modelled = implied)", data: [{ x: lo, y: lo }, { x: hi, y: hi }], type: "line", showLine: true,
          pointRadius: 0, borderColor: colorFor(1), borderWidth: 1.5, borderDash: [6, 4] },
      ],
    },
    options: {
      animation: false,
      plugins: { title: { display: true, text: "Friction torque at the knee: modelled (5.1) vs implied by the shank's motion (5.4)" } },
      scales: {
        x: { type: "linear", ...axis(xTitle) },
        y: { type: "linear", ...axis(yTitle) },
      },
    },
  });
  const box = chart.canvas.parentElement;  // what was drawn, for the browser test and assistive text
  if (box) Object.assign(box.dataset, { points: String(points.length), xTitle, yTitle });
  return chart;
}

/** The "Drive identification" card of one trial; `stop()` ends its job follower and chart. */
export class IdentificationPanel {
  readonly root: HTMLElement;
  private readonly body: HTMLElement;
  private follower: JobFollower | null = null;
  private chart: Chart | null = null;
  private stopped = false;

  constructor(private readonly trialId: string) {
    const leg = el("input", { type: "checkbox", "data-testid": "identify-leg" }) as HTMLInputElement;
    const button = el("button", { type: "button", "data-testid": "identify-drive" }, "Identify the drive") as HTMLButtonElement;
    button.addEventListener("click", () => void this.start(leg.checked, button));
    this.body = el("div", { "data-testid": "identification" });
    this.root = el("section", { class: "card", "data-testid": "identification-section" },
      el("h2", {}, "Drive identification"),
      el("p", { class: "muted" }, "The drive friction τ_C, b and β of (5.1), identified from this trial's swings by inverse dynamics of (5.4), with the profile its analysis applies."),
      el("p", {}, button, " ", el("label", {}, leg, " also the leg (I, m·l; needs swings with motoring current)")),
      this.body);
  }

  private async start(leg: boolean, button: HTMLButtonElement): Promise<void> {
    button.disabled = true;
    this.reset();
    try {
      const queued = await api.post("/api/trials/{trial_id}/identifications", { path: { trial_id: this.trialId }, body: { leg } });
      if (!this.stopped) this.follow(queued, button);
    } catch (error) {
      button.disabled = false;
      this.body.appendChild(errorBox(errorMessage(error), "identification-error"));
    }
  }

  private follow(queued: Identification, button: HTMLButtonElement): void {
    const bar = progressBar("identification-progress", "Identification");
    this.body.appendChild(bar.root);
    bar.set(0, queued.state);
    this.follower = followJob(queued.id, {
      onUpdate: (job) => {
        bar.root.dataset.state = job.state;
        bar.set(progressPercent(job), `${job.state}${job.message ? `: ${job.message}` : ""}`);
        if (job.state === "succeeded" || job.state === "failed" || job.state === "cancelled") {
          button.disabled = false;
          void this.show(queued.id);
        }
      },
      onError: (message) => {
        button.disabled = false;
        this.body.appendChild(errorBox(message, "identification-error"));
      },
    });
  }

  private async show(id: string): Promise<void> {
    let found: Identification;
    try {
      found = await api.get("/api/identifications/{identification_id}", { path: { identification_id: id } });
    } catch (error) {
      this.body.appendChild(errorBox(errorMessage(error), "identification-error"));
      return;
    }
    if (this.stopped) return;
    this.reset();
    if (found.result === null || found.result === undefined) {
      this.body.appendChild(errorBox(`identification ${found.state}: ${describeError(found.error)}`, "identification-error"));
      return;
    }
    const record = found.result;
    const plot = el("div", { class: "identification-plot" });
    this.body.append(valuesTable(record), qualityList(record), rejectedList(record), plot, this.adoptControl(found));
    this.body.dataset.identificationId = found.id;
    this.chart = torqueScatter(plot, record);
    this.body.dataset.loaded = "true";
  }

  private adoptControl(found: Identification): HTMLElement {
    const status = el("span", { "data-testid": "adopt-status" }, found.adopted_device_id ? `adopted as device ${found.adopted_device_id}` : "");
    const button = el("button", { type: "button", "data-testid": "adopt-identification" }, "Adopt as device profile") as HTMLButtonElement;
    button.disabled = Boolean(found.adopted_device_id);
    button.addEventListener("click", () => void (async () => {
      button.disabled = true;
      try {
        const device = await api.post("/api/identifications/{identification_id}/adopt", { path: { identification_id: found.id } });
        status.textContent = `adopted as device "${device.name}"`;
        status.dataset.deviceId = device.id;
      } catch (error) {
        button.disabled = false;
        status.textContent = errorMessage(error);
      }
    })());
    return el("p", {}, button, " ", status);
  }

  private reset(): void {
    this.follower?.stop();
    this.chart?.destroy();
    this.chart = null;
    clear(this.body);
  }

  stop(): void {
    this.stopped = true;
    this.reset();
  }
}
