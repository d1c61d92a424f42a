// /trials: the clinic's trials (refreshed while any is being analysed) and the upload form,
// which then follows the analysis job live.

import { api, errorMessage } from "../api/client";
import type { Job, Patient, TrialSummary } from "../api/types";
import { clear, el, errorBox, progressBar } from "../lib/dom";
import { dateTime, describeError } from "../lib/format";
import { followJob, isTerminal, progressPercent, type JobFollower } from "../lib/jobs";
import { trialUrl, tuningUrl } from "../lib/route";
import { uploadTrial } from "../lib/upload";
import type { Cleanup } from "./page";

export const LIST_REFRESH_MS = 2000;
const BUSY: readonly string[] = ["queued", "analyzing"];

export function needsRefresh(trials: readonly TrialSummary[]): boolean {
  return trials.some((trial) => BUSY.includes(trial.status));
}

function statusBadge(status: string): HTMLElement {
  return el("span", { class: `status status-${status}`, "data-testid": "trial-status" }, status);
}

type PatientCodes = ReadonlyMap<string, string>;

function trialRow(trial: TrialSummary, patients: PatientCodes): HTMLElement {
  const patient = trial.patient_id === null ? "–" : (patients.get(String(trial.patient_id)) ?? String(trial.patient_id));
  return el(
    "tr",
    { "data-testid": `trial-row-${trial.id}`, "data-status": trial.status },
    el("td", {}, el("a", { href: trialUrl(trial.id), "data-link": true }, trial.filename || `trial ${trial.id}`)),
    el("td", {}, statusBadge(trial.status)),
    el("td", { class: "num" }, trial.n_strides ?? "–"),
    el("td", {}, trial.patient_id === null ? patient
      : el("a", { href: tuningUrl(trial.patient_id), "data-link": true, "data-testid": `tuning-link-${trial.id}`,
        title: "tune this patient's parameters" }, patient)),
    el("td", {}, dateTime(trial.uploaded_at)),
  );
}

function trialTable(trials: readonly TrialSummary[], patients: PatientCodes): HTMLElement {
  if (trials.length === 0) return el("p", { class: "muted", "data-testid": "trials-empty" }, "No trials yet: upload a log below.");
  const head = el("tr", {}, ...["file", "status", "strides", "patient", "uploaded"].map((name) => el("th", {}, name)));
  return el("table", { class: "data", "data-testid": "trials-table" }, el("thead", {}, head), el("tbody", {}, ...trials.map((trial) => trialRow(trial, patients))));
}

class TrialList {
  readonly root = el("section", { class: "card" }, el("h2", {}, "Trials"));
  private readonly body = el("div");
  private timer: number | undefined;
  private stopped = false;
  private readonly patients: Promise<PatientCodes> = api.get("/api/patients")
    .then((all) => new Map(all.map((patient) => [String(patient.id), patient.code])))
    .catch(() => new Map());

  constructor() {
    this.root.appendChild(this.body);
  }

  async refresh(): Promise<void> {
    window.clearTimeout(this.timer);
    try {
      const [trials, patients] = await Promise.all([api.get("/api/trials"), this.patients]);
      if (this.stopped) return;
      clear(this.body);
      this.body.appendChild(trialTable(trials, patients));
      if (needsRefresh(trials)) this.timer = window.setTimeout(() => void this.refresh(), LIST_REFRESH_MS);
    } catch (error) {
      if (this.stopped) return;
      clear(this.body);
      this.body.appendChild(errorBox(errorMessage(error), "trials-error"));
    }
  }

  stop(): void {
    this.stopped = true;
    window.clearTimeout(this.timer);
  }
}

function patientSelect(): HTMLSelectElement {
  const select = el("select", { name: "patient_id", "data-testid": "upload-patient" }, el("option", { value: "" }, "none"));
  api.get("/api/patients")
    .then((patients: Patient[]) => {
      for (const patient of patients) select.appendChild(el("option", { value: String(patient.id) }, `${patient.code} (${patient.side})`));
    })
    .catch(() => undefined);
  return select;
}

class UploadPanel {
  readonly root = el("section", { class: "card" }, el("h2", {}, "Upload a trial log"));
  private readonly status = el("div", { class: "upload-status", "data-testid": "upload-status" });
  private follower: JobFollower | null = null;

  constructor(private readonly onChange: () => void) {
    const file = el("input", { type: "file", name: "file", accept: ".mcap,.csv", required: true, "data-testid": "upload-file" });
    const patient = patientSelect();
    const submit = el("button", { type: "submit", "data-testid": "upload-submit" }, "Upload");
    const form = el("form", { class: "upload" }, el("label", {}, "Log file (MCAP or CSV)", file), el("label", {}, "Patient", patient), submit);
    form.addEventListener("submit", (event) => {
      event.preventDefault();
      const chosen = file.files?.[0];
      if (!chosen) return;
      submit.disabled = true;
      this.start(chosen, patient.value).finally(() => {
        submit.disabled = false;
      });
    });
    this.root.append(form, this.status);
  }

  private async start(file: File, patient_id: string): Promise<void> {
    this.follower?.stop();
    clear(this.status);
    const upload = progressBar("upload-progress", "Upload");
    this.status.appendChild(upload.root);
    upload.set(0);
    try {
      const accepted = await uploadTrial({ file, patient_id }, (fraction) => upload.set(fraction === null ? null : fraction * 100));
      upload.set(100, accepted.duplicate ? "100 % (same file as an earlier upload: stored once)" : "100 %");
      this.onChange();
      this.follow(accepted.job_id, accepted.trial_id);
    } catch (error) {
      this.status.appendChild(errorBox(errorMessage(error), "upload-error"));
    }
  }

  private follow(job_id: string, trial_id: string): void {
    const analysis = progressBar("job-progress", "Analysis");
    analysis.root.dataset.state = "queued";
    analysis.set(0, "queued");
    this.status.appendChild(analysis.root);
    this.follower = followJob(job_id, {
      onUpdate: (job: Job) => {
        analysis.root.dataset.state = job.state;
        analysis.set(progressPercent(job), `${job.state}${job.message ? `: ${job.message}` : ""}`);
        if (isTerminal(job)) this.finished(job, trial_id);
      },
      onError: (message) => this.status.appendChild(errorBox(message, "job-error")),
    });
  }

  private finished(job: Job, trial_id: string): void {
    this.onChange();
    if (job.state === "succeeded") {
      this.status.appendChild(
        el("p", {}, el("a", { href: trialUrl(trial_id), "data-link": true, "data-testid": "job-trial-link" }, "Open the analysed trial")),
      );
    } else {
      this.status.appendChild(errorBox(`analysis ${job.state}: ${describeError(job.error, job.message || undefined)}`, "job-error"));
    }
  }

  stop(): void {
    this.follower?.stop();
  }
}

export function renderTrials(root: HTMLElement): Cleanup {
  document.title = "Trials – RegenLab";
  const list = new TrialList();
  const upload = new UploadPanel(() => void list.refresh());
  root.append(el("h1", {}, "Trials"), upload.root, list.root);
  void list.refresh();
  return () => {
    list.stop();
    upload.stop();
  };
}
