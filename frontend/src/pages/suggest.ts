// /patients/{id}/suggestions: control-law parameters suggested from the optimal swing of the
// dissertation's Appendix II.  "Suggest parameters" starts a suggestion on the patient's chosen
// analysed trials (or the reference gait at chosen speeds) with POST
// /api/patients/{id}/suggestions; a progress bar follows its job (the phase, stride or speed and
// shooting residual being solved); then the parameter and figure tables, the cases left out,
// Figs 5.4–5.5-style plots of a chosen case, and a link to the draft revision on the tuning page.
// The patient's earlier suggestions are listed newest first and can be shown again.

import type { Chart } from "chart.js";
import { api, errorMessage } from "../api/client";
import type { Suggestion, TrialSummary } from "../api/types";
import { clear, el, errorBox, progressBar } from "../lib/dom";
import { dateTime, describeError } from "../lib/format";
import { followJob, isTerminal, progressPercent, type JobFollower } from "../lib/jobs";
import { tuningUrl } from "../lib/route";
import { DEFAULT_SPEEDS, parseSpeeds } from "../lib/suggest";
import type { Cleanup } from "./page";
import { failedList, figuresTable, optimumCharts, parameterTable } from "./suggest-figures";

class SuggestPage {
  private stopped = false;
  private follower: JobFollower | null = null;
  private charts: Chart[] = [];
  private readonly trialBoxes = new Map<string, HTMLInputElement>();
  private readonly speeds = el("input", { type: "text", value: DEFAULT_SPEEDS, "data-testid": "suggest-speeds", name: "speeds" });
  private readonly useTrials = el("input", { type: "radio", name: "source", value: "trials", "data-testid": "suggest-source-trials" });
  private readonly useSpeeds = el("input", { type: "radio", name: "source", value: "speeds", "data-testid": "suggest-source-speeds" });
  private readonly start = el("button", { type: "button", "data-testid": "suggest-start" }, "Suggest parameters");
  private readonly progress = el("div", { "data-testid": "suggestion-progress-box" });
  private readonly error = el("div", { "data-testid": "suggest-error-box" });
  private readonly history = el("ol", { class: "revision-history", "data-testid": "suggestion-history", reversed: true });
  private readonly result = el("div", { "data-testid": "suggestion-result" });

  constructor(private readonly root: HTMLElement, private readonly patientId: string) {}

  async load(): Promise<void> {
    document.title = "Suggested parameters – RegenLab";
    this.root.replaceChildren(el("h1", {}, "Suggested parameters"), el("p", { class: "muted" }, "loading…"));
    try {
      const path = { patient_id: this.patientId };
      const [patient, trials, me, listed] = await Promise.all([
        api.get("/api/patients/{patient_id}", { path }), api.get("/api/trials"), api.get("/api/auth/me"),
        api.get("/api/patients/{patient_id}/suggestions", { path })]);
      if (this.stopped) return;
      const analysed = trials.filter((trial) => trial.patient_id === this.patientId && trial.status === "analyzed")
        .sort((a, b) => b.uploaded_at.localeCompare(a.uploaded_at));
      this.build(patient.code, analysed, me.permissions.includes("save_revisions"), me.role);
      this.showHistory(listed);
      const newest = listed[0];
      if (newest && !isTerminal(newest)) this.follow(newest);
      else if (newest) this.show(newest);
    } catch (error) {
      if (!this.stopped) this.root.replaceChildren(el("h1", {}, "Suggested parameters"), errorBox(errorMessage(error), "suggest-load-error"));
    }
  }

  private build(code: string, trials: TrialSummary[], canStart: boolean, role: string): void {
    const trialList = trials.length === 0
      ? el("p", { class: "muted", "data-testid": "suggest-no-trials" }, "This patient has no analysed trial yet.")
      : el("div", {}, ...trials.map((trial, k) => {
        const box = el("input", { type: "checkbox", value: trial.id, checked: k === 0, "data-testid": `suggest-trial-${trial.id}` });
        this.trialBoxes.set(trial.id, box);
        return el("label", { class: "choice" }, box, ` ${trial.filename || trial.id} — ${dateTime(trial.uploaded_at)} (${trial.n_strides ?? "?"} strides)`);
      }));
    (trials.length > 0 ? this.useTrials : this.useSpeeds).checked = true;
    this.useTrials.disabled = trials.length === 0;
    this.start.disabled = !canStart;
    this.start.addEventListener("click", () => void this.begin());
    const form = el("form", { class: "drive-form", "data-testid": "suggest-form", novalidate: true },
      el("label", { class: "choice" }, this.useTrials, " the recorded strides of these trials"), trialList,
      el("label", { class: "choice" }, this.useSpeeds, " the reference gait at walking speeds [m/s]"), this.speeds,
      el("p", {}, this.start), canStart ? null : el("p", { class: "muted", "data-testid": "suggest-start-reason" },
        `A suggestion makes a draft revision, which needs the clinician role: you are signed in as a ${role}.`),
      this.error);
    form.addEventListener("submit", (event) => event.preventDefault());
    this.root.replaceChildren(
      el("h1", {}, `Suggested parameters — patient ${code}`),
      el("p", { class: "muted" }, "The dissertation's Appendix II: each swing phase's optimal current (5.30) found by shooting, " +
        "the real-time laws (5.7)/(5.8) and (5.9) fitted to the damping it emulates, and the fitted laws set beside the " +
        "current parameters and the baseline laws. The suggestion is saved as a draft revision, to be checked and " +
        "approved on the tuning page. ", el("a", { href: tuningUrl(this.patientId), "data-link": true, "data-testid": "suggest-tuning-link" }, "Tuning page")),
      el("div", { class: "drive-layout" },
        el("aside", { class: "card drive-aside" }, form, el("h3", {}, "Earlier suggestions"), this.history),
        el("div", {}, this.progress, this.result)));
  }

  private async begin(): Promise<void> {
    this.start.disabled = true;
    clear(this.error);
    const body = this.useTrials.checked
      ? { trial_ids: [...this.trialBoxes.values()].filter((box) => box.checked).map((box) => box.value) }
      : { speeds_m_s: parseSpeeds(this.speeds.value) };
    try {
      const queued = await api.post("/api/patients/{patient_id}/suggestions", { path: { patient_id: this.patientId }, body });
      if (!this.stopped) this.follow(queued);
    } catch (error) {
      this.start.disabled = false;
      this.error.replaceChildren(errorBox(errorMessage(error), "suggest-error"));
    }
  }

  private follow(queued: Suggestion): void {
    this.reset();
    const bar = progressBar("suggestion-progress", "Suggestion");
    this.progress.replaceChildren(bar.root);
    bar.root.dataset.state = queued.state;
    bar.set(progressPercent(queued), queued.state);
    this.follower = followJob(queued.id, {
      onUpdate: (job) => {
        bar.root.dataset.state = job.state;
        bar.set(progressPercent(job), `${job.state}${job.message ? `: ${job.message}` : ""}`);
        if (isTerminal(job)) void this.finished(job.id);
      },
      onError: (message) => this.error.replaceChildren(errorBox(message, "suggest-error")),
    });
  }

  private async finished(id: string): Promise<void> {
    this.start.disabled = false;
    try {
      const [found, listed] = await Promise.all([
        api.get("/api/suggestions/{suggestion_id}", { path: { suggestion_id: id } }),
        api.get("/api/patients/{patient_id}/suggestions", { path: { patient_id: this.patientId } })]);
      if (this.stopped) return;
      this.showHistory(listed);
      this.show(found);
    } catch (error) {
      this.error.replaceChildren(errorBox(errorMessage(error), "suggest-error"));
    }
  }

  private showHistory(listed: Suggestion[]): void {
    if (listed.length === 0) {
      this.history.replaceChildren(el("li", { class: "muted", "data-testid": "suggestion-none" }, "none yet"));
      return;
    }
    this.history.replaceChildren(...listed.map((item) => {
      const open = el("button", { type: "button", class: "small-button", "data-testid": `suggestion-show-${item.id}` }, "show");
      open.addEventListener("click", () => (isTerminal(item) ? this.show(item) : this.follow(item)));
      const source = item.trial_ids.length ? `${item.trial_ids.length} trial(s)` : `${item.speeds_m_s.join(", ")} m/s`;
      return el("li", { "data-testid": `suggestion-${item.id}`, "data-state": item.state },
        `${dateTime(item.created_at)}: ${source}, ${item.state} `, open);
    }));
  }

  private show(found: Suggestion): void {
    this.reset();
    if (!found.result) {
      this.result.replaceChildren(errorBox(`suggestion ${found.state}: ${describeError(found.error)}`, "suggestion-error"));
      return;
    }
    const record = found.result;
    const revision = record.revision_id
      ? el("p", {}, el("a", { href: `${tuningUrl(this.patientId)}?revision=${encodeURIComponent(record.revision_id)}`,
        "data-link": true, "data-testid": "suggestion-revision-link", "data-id": record.revision_id },
      "Open the draft revision on the tuning page"))
      : el("p", { class: "muted" }, "No draft revision was made.");
    const picker = el("select", { "data-testid": "optimum-case" },
      ...record.optima.map((item, k) => el("option", { value: String(k) }, item.case)));
    const plots = el("div", { class: "drive-results", "data-testid": "optimum-plots" });
    picker.addEventListener("change", () => this.plot(plots, record, Number(picker.value)));
    this.result.replaceChildren(
      el("section", { class: "card", "data-testid": "suggestion-summary", "data-id": found.id },
        el("h2", {}, `Suggestion of ${dateTime(found.created_at)} (${record.source === "trials" ? "recorded strides" : "reference gait"})`),
        revision, parameterTable(record), el("h3", {}, "Predicted figures per phase"), figuresTable(record),
        el("h3", {}, "Cases left out"), failedList(record)),
      el("section", { class: "card" }, el("h2", {}, "The optimal swing (Figs 5.4–5.5)"),
        el("label", { class: "field" }, el("span", {}, "case"), picker), plots));
    this.plot(plots, record, 0);
    this.result.dataset.loaded = found.id;
  }

  private plot(parent: HTMLElement, record: NonNullable<Suggestion["result"]>, index: number): void {
    this.charts.forEach((chart) => chart.destroy());
    clear(parent);
    this.charts = optimumCharts(parent, record, index);
  }

  private reset(): void {
    this.follower?.stop();
    this.follower = null;
    this.charts.forEach((chart) => chart.destroy());
    this.charts = [];
    clear(this.progress);
    clear(this.result);
    delete this.result.dataset.loaded;
  }

  stop(): void {
    this.stopped = true;
    this.reset();
  }
}

export function renderSuggest(root: HTMLElement, patientId: string): Cleanup {
  const page = new SuggestPage(root, patientId);
  void page.load();
  return () => page.stop();
}
