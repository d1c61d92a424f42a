// /trials/{id}: status, warnings, summary, strides (table, stacked phase energies,
// overlays), the 3D replay sharing the overlays' time cursor, and the CSV download.  A trial still being analysed is followed live.

import type { Chart } from "chart.js";
import { api, errorMessage } from "../api/client";
import type { StrideRecord, TrialDetail } from "../api/types";
import { clear, el, errorBox, progressBar } from "../lib/dom";
import { bytes, dateTime, describeError } from "../lib/format";
import { followJob, progressPercent, type JobFollower } from "../lib/jobs";
import { tuningUrl } from "../lib/route";
import type { Cleanup } from "./page";
import { phaseBars, speedSummaryChart, strideOverlays } from "./trial-charts";
import { IdentificationPanel } from "./trial-identify";
import { strideTable, summaryTable } from "./trial-tables";
import { ViewerPanel } from "./viewer-panel";

function section(title: string, testid: string, ...children: (Node | string)[]): HTMLElement {
  return el("section", { class: "card", "data-testid": testid }, el("h2", {}, title), ...children);
}

function header(trial: TrialDetail): HTMLElement {
  const facts: [string, string][] = [
    ["uploaded", dateTime(trial.uploaded_at)],
    ["size", bytes(trial.size_bytes)],
    ["strides", String(trial.n_strides ?? "–")],
    ["patient", String(trial.patient_id ?? "–")],
    ["device", String(trial.device_id ?? "–")],
    ["sha256", trial.blob_sha256.slice(0, 12)],
  ];
  return el("div", { class: "trial-header" },
    el("h1", {}, trial.filename || `Trial ${trial.id}`, " ",
      el("span", { class: `status status-${trial.status}`, "data-testid": "trial-status", "data-status": trial.status }, trial.status)),
    el("dl", { class: "facts" }, ...facts.flatMap(([name, value]) => [el("dt", {}, name), el("dd", {}, value)])),
    trial.patient_id === null ? null : el("p", {}, el("a", { href: tuningUrl(trial.patient_id, trial.id), "data-link": true,
      "data-testid": "tuning-link" }, "Tune this patient's parameters on this trial")));
}

function warnings(trial: TrialDetail): HTMLElement | null {
  if (!trial.warnings || trial.warnings.length === 0) return null;
  return el("ul", { class: "warnings", "data-testid": "trial-warnings" }, ...trial.warnings.map((text) => el("li", {}, text)));
}

class TrialPage {
  private charts: Chart[] = [];
  private follower: JobFollower | null = null;
  private identification: IdentificationPanel | null = null;
  private viewer: ViewerPanel | null = null;
  private stopped = false;

  constructor(private readonly root: HTMLElement, private readonly id: string) {}

  async load(): Promise<void> {
    clear(this.root);
    this.root.appendChild(el("p", { class: "muted" }, "loading…"));
    try {
      const trial = await api.get("/api/trials/{trial_id}", { path: { trial_id: this.id } });
      if (this.stopped) return;
      document.title = `${trial.filename || `Trial ${trial.id}`} – RegenLab`;
      if (trial.status === "analyzed") await this.showAnalysed(trial);
      else this.showPending(trial);
    } catch (error) {
      if (this.stopped) return;
      clear(this.root);
      this.root.appendChild(errorBox(errorMessage(error), "trial-error"));
    }
  }

  private showPending(trial: TrialDetail): void {
    clear(this.root);
    this.root.append(header(trial));
    if (trial.status === "failed") {
      this.root.appendChild(errorBox(`analysis failed: ${describeError(trial.error)}`, "trial-error"));
      return;
    }
    const bar = progressBar("job-progress", "Analysis");
    this.root.appendChild(bar.root);
    bar.set(0, trial.status);
    if (trial.job_id === null) return;
    this.follower = followJob(trial.job_id, {
      onUpdate: (job) => {
        bar.root.dataset.state = job.state;
        bar.set(progressPercent(job), `${job.state}${job.message ? `: ${job.message}` : ""}`);
        if (job.state === "succeeded" || job.state === "failed" || job.state === "cancelled") void this.load();
      },
      onError: (message) => this.root.appendChild(errorBox(message, "job-error")),
    });
  }

  private async showAnalysed(trial: TrialDetail): Promise<void> {
    const { strides } = await api.get("/api/trials/{trial_id}/strides", { path: { trial_id: this.id } });
    if (this.stopped) return;
    clear(this.root);
    const download = el("a", { href: api.url("/api/trials/{trial_id}/strides", { path: { trial_id: this.id }, query: { format: "csv" } }), download: `trial-${this.id}-strides.csv`, "data-testid": "strides-csv" }, "Download strides (CSV)");
    const overlays = section("Overlaid strides", "overlays");
    const bars = section("Energy per stride and gait phase", "phase-bars");
    const speed = section("Per-speed summary", "speed-summary-section");
    this.identification?.stop();
    this.identification = new IdentificationPanel(this.id);
    this.viewer?.stop();
    this.viewer = new ViewerPanel({ open: "Open 3D replay of the average stride",
      caption: ", replaying the average of the trial's unflagged strides" });
    this.viewer.replay({ trial_id: this.id, body: {} });
    this.root.append(
      header(trial),
      ...[warnings(trial)].filter((node): node is HTMLElement => node !== null),
      section("Summary by controller and walking speed", "summary", summaryTable(trial.summary)),
      speed,
      bars,
      this.viewer.root,
      overlays,
      section("Strides", "strides", el("p", {}, download), strideTable(strides)),
      this.identification.root,
    );
    this.root.dataset.loaded = "true";
    this.drawCharts(trial, strides, { speed, bars, overlays });
  }

  private drawCharts(trial: TrialDetail, strides: StrideRecord[], at: Record<"speed" | "bars" | "overlays", HTMLElement>): void {
    this.charts.push(speedSummaryChart(at.speed, trial.summary));
    this.charts.push(phaseBars(at.bars, strides, "electrical_j", "Electrical energy per phase (negative = regenerated)"));
    this.charts.push(phaseBars(at.bars, strides, "joint_mech_j", "Joint mechanical energy per phase (negative = absorbed from the user)"));
    void strideOverlays(at.overlays, this.id, strides).then((charts) => {
      if (this.stopped) charts.forEach((chart) => chart.destroy());
      else {
        this.charts.push(...charts);
        this.viewer?.follow(charts);
      }
    });
  }

  stop(): void {
    this.stopped = true;
    this.follower?.stop();
    this.identification?.stop();
    this.viewer?.stop();
    this.charts.forEach((chart) => chart.destroy());
  }
}

export function renderTrial(root: HTMLElement, id: string): Cleanup {
  const page = new TrialPage(root, id);
  void page.load();
  return () => page.stop();
}
