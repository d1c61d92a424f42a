// /patients/{id}/tuning: a patient's control-law parameters tuned on their own recorded strides
// (POST /api/trials/{id}/predict).  Every change re-requests the prediction at once; the request
// it supersedes is aborted (AbortController), so answers never queue up behind each other, and
// the status line carries the round trip of the last answer (change to drawn) in milliseconds.
// The 3D replay shows the first predicted stride as predicted beside it as recorded
// (translucent), re-opened on each new answer, its cursor shared with the swing plots.

import { ApiError, api, errorMessage, isAbort } from "../api/client";
import { FIELDS } from "../api/fields";
import type { components } from "../api/schema";
import type { TrialSummary } from "../api/types";
import { Latest } from "../lib/debounce";
import { suggestionsUrl } from "../lib/route";
import { el, errorBox } from "../lib/dom";
import { dateTime, exactValue, fixed, radToDeg } from "../lib/format";
import { parameterMessages, parameterSpecs, timeSinceToeOffS, type ParameterSpec, type Prediction } from "../lib/tuning";
import type { Cleanup } from "./page";
import { TuningCharts, type RecordedKnee, type RecordedPhases } from "./tuning-charts";
import { ParameterControl } from "./tuning-controls";
import { RevisionPanel } from "./tuning-revisions";
import { ViewerPanel } from "./viewer-panel";

type PredictionIn = components["schemas"]["PredictionIn"];
type Configuration = NonNullable<PredictionIn["configuration"]>;
type LimitName = keyof typeof FIELDS.PredictionLimits;
const CONFIGURATIONS: readonly Configuration[] = ["baseline", "optimized_swing", "optimized_stance_swing"];
const LIMITS = Object.keys(FIELDS.PredictionLimits) as LimitName[];

interface TrialData {
  id: string;
  recorded: RecordedKnee | null;
  phases: RecordedPhases;
  stride_start_s: ReadonlyMap<number, number>;
}

function figure(label: string, testid: string): { nodes: HTMLElement[]; set(value: number | null, shown: string): void } {
  const value = el("dd", { "data-testid": testid, "data-value": "" }, "…");
  return {
    nodes: [el("dt", {}, label), value],
    set(exact, shown) {
      value.dataset.value = exactValue(exact);
      value.textContent = shown;
    },
  };
}

class TuningPage {
  private readonly latest = new Latest();
  private inFlight: AbortController | null = null;
  private stopped = false;
  private controls: ParameterControl[] = [];
  private readonly limitInputs = new Map<LimitName, HTMLInputElement>();
  private readonly configuration = el("select", { "data-testid": "tuning-configuration" },
    el("option", { value: "" }, "as recorded (each stride's own controller)"),
    ...CONFIGURATIONS.map((name) => el("option", { value: name }, name)));
  private readonly trialPicker = el("select", { "data-testid": "tuning-trial" });
  private readonly status = el("p", { class: "status-line", role: "status", "data-testid": "tuning-status",
    "data-state": "idle", "data-generation": "0", "data-answered": "0", "data-aborted": "0" });
  private readonly error = el("div", { "data-testid": "tuning-error-box" });
  private readonly warnings = el("div", { "data-testid": "tuning-warnings-box" });
  private readonly figures = {
    n: figure("strides predicted on", "tuning-n-strides"),
    peak: figure("mean peak flexion, predicted", "tuning-mean-peak-flexion"),
    peakRecorded: figure("mean peak flexion, recorded", "tuning-recorded-mean-peak-flexion"),
    energy: figure("mean swing electrical energy, predicted", "tuning-mean-electrical"),
    energyRecorded: figure("mean swing electrical energy, recorded", "tuning-recorded-mean-electrical"),
    saturated: figure("strides with saturated damping", "tuning-saturated-strides"),
  };
  private charts: TuningCharts | null = null;
  private trial: TrialData | null = null;
  private aborted = 0;
  private revisions: RevisionPanel | null = null;
  private readonly viewer = new ViewerPanel({ open: "Open 3D replay of the predicted stride",
    caption: ": the first stride predicted on, its swing as predicted, beside it as recorded (translucent); it follows " +
      "every new prediction" });

  constructor(private readonly root: HTMLElement, private readonly patientId: string, private readonly search: string) {}

  async load(): Promise<void> {
    document.title = "Tuning – RegenLab";
    this.root.replaceChildren(el("h1", {}, "Tuning"), el("p", { class: "muted", "data-testid": "tuning-loading" }, "loading…"));
    try {
      const path = { patient_id: this.patientId };
      const [patient, schema, trials, me, history, clinic] = await Promise.all([
        api.get("/api/patients/{patient_id}", { path }), api.get("/api/parameter-schema"), api.get("/api/trials"),
        api.get("/api/auth/me"), api.get("/api/patients/{patient_id}/parameter-sets", { path }),
        api.get("/api/clinic/policy")]);
      if (this.stopped) return;
      const specs = parameterSpecs(schema);
      const analysed = trials.filter((trial) => trial.patient_id === this.patientId && trial.status === "analyzed")
        .sort((a, b) => b.uploaded_at.localeCompare(a.uploaded_at));
      const wanted = new URLSearchParams(this.search).get("revision");
      const start = history.find((row) => row.id === wanted) ?? history[0];
      this.revisions = new RevisionPanel(this.patientId, me.role, me.permissions.includes("save_revisions"), history, {
        parameters: () => this.parameters(),
        load: (values) => this.setParameters(values),
        showErrors: (messages) => this.showParameterErrors(messages),
      }, start ?? null);
      this.build(patient.code, specs, analysed, start?.parameters ?? null, clinic.policy.prediction_limits ?? {});
    } catch (error) {
      if (this.stopped) return;
      this.root.replaceChildren(el("h1", {}, "Tuning"), errorBox(errorMessage(error), "tuning-load-error"));
    }
  }

  /** The form: the newest revision's values (else the defaults) and the clinic's warning limits
   * (the ones approval checks against). */
  private build(code: string, specs: ParameterSpec[], trials: TrialSummary[], start: Record<string, number> | null,
                clinicLimits: Partial<Record<LimitName, number>>): void {
    const changed = () => this.predict(performance.now());
    this.controls = specs.map((spec) => new ParameterControl(spec, start?.[spec.name] ?? spec.default, changed));
    const wanted = new URLSearchParams(this.search).get("trial");
    this.trialPicker.replaceChildren(...trials.map((trial) =>
      el("option", { value: trial.id, selected: trial.id === wanted },
        `${trial.filename || `trial ${trial.id}`} — ${dateTime(trial.uploaded_at)} (${trial.n_strides ?? "?"} strides)`)));
    this.trialPicker.addEventListener("change", () => void this.pickTrial());
    this.configuration.addEventListener("change", changed);
    const limits = LIMITS.map((name) => {
      const meta = FIELDS.PredictionLimits[name];
      const input = el("input", { type: "number", step: "any", value: String(clinicLimits[name] ?? meta.default ?? ""),
        "data-testid": `limit-${name}`, title: meta.description ?? "" });
      input.addEventListener("input", changed);
      this.limitInputs.set(name, input);
      return el("label", { class: "field" }, el("span", {}, el("span", { class: "symbol" }, meta.symbol),
        ` ${meta.label} [${meta.unit}]`), input);
    });
    this.charts = new TuningCharts();
    const form = el("form", { class: "drive-form", "data-testid": "tuning-form", novalidate: true },
      el("label", { class: "field" }, el("span", {}, "trial to predict on"), this.trialPicker),
      el("label", { class: "field" }, el("span", {}, "controller"), this.configuration),
      el("h3", {}, "Control-law parameters (laws (5.5)–(5.9), Table 5.3)"),
      ...this.controls.map((control) => control.root),
      el("h3", {}, "Warning limits (the clinic's policy)"), ...limits);
    form.addEventListener("submit", (event) => event.preventDefault());
    const results = el("div", { class: "drive-results" },
      el("section", { class: "card" }, el("h2", {}, "Prediction on the recorded strides"), this.status, this.error,
        el("dl", { class: "figures", "data-testid": "tuning-figures" }, ...Object.values(this.figures).flatMap((f) => f.nodes)),
        el("h3", {}, "Warnings"), this.warnings),
      this.viewer.root, this.charts.root, ...(this.revisions ? [this.revisions.root] : []));
    this.root.replaceChildren(
      el("h1", {}, `Tuning: patient ${code}`),
      el("p", { class: "muted" }, "Move a parameter: every swing of the chosen trial is re-simulated under the new laws, " +
        "driven by the stride's own thigh motion and state at toe-off (swing model (5.4)), and drawn over what was recorded. ",
        el("a", { href: suggestionsUrl(this.patientId), "data-link": true, "data-testid": "tuning-suggestions-link" },
          "Suggest parameters from the optimal swing")),
      el("div", { class: "drive-layout" }, el("aside", { class: "card drive-aside" }, form), results));
    if (trials.length === 0) {
      this.setStatus("error", "this patient has no analysed trial: upload one for the patient to predict on");
      return;
    }
    void this.pickTrial();
  }

  private async pickTrial(): Promise<void> {
    const id = this.trialPicker.value;
    history.replaceState(null, "", `/patients/${encodeURIComponent(this.patientId)}/tuning?trial=${encodeURIComponent(id)}`);
    this.trial = null;
    this.setStatus("loading", "loading the recorded strides…");
    const path = { trial_id: id };
    const [strides, knee] = await Promise.all([
      api.get("/api/trials/{trial_id}/strides", { path }),
      api.get("/api/trials/{trial_id}/timeseries", { path, query: { fields: "knee_angle_rad", max_points: 200_000 } })
        .catch(() => null)]);
    if (this.stopped || this.trialPicker.value !== id) return;
    const angle = knee?.signals.knee_angle_rad;
    this.trial = {
      id, recorded: knee && angle ? { t_s: knee.t_s, knee_angle_rad: angle } : null,
      phases: new Map(strides.strides.map((stride) => [stride.index, stride.phases])),
      stride_start_s: new Map(strides.strides.map((stride) => [stride.index, stride.t_start_s])),
    };
    this.predict(performance.now());
  }

  /** Every control's value (a field without a number is left out: it takes its default). */
  parameters(): Record<string, number> {
    const out: Record<string, number> = {};
    for (const control of this.controls) {
      const value = control.value();
      if (value !== null) out[control.spec.name] = value;
    }
    return out;
  }

  private setParameters(values: Record<string, number>): void {
    for (const control of this.controls) control.set(values[control.spec.name] ?? control.spec.default);
    this.predict(performance.now());
  }

  private limits(): NonNullable<PredictionIn["limits"]> {
    const out: Record<string, number> = {};
    for (const [name, input] of this.limitInputs) {
      const value = Number(input.value);
      if (input.value.trim() !== "" && Number.isFinite(value)) out[name] = value;
    }
    return out as NonNullable<PredictionIn["limits"]>;
  }

  private setStatus(state: string, message: string): void {
    this.status.dataset.state = state;
    this.status.textContent = message;
  }

  /** Re-request the prediction now; the one in flight is aborted. */
  private predict(changed_at_ms: number): void {
    if (!this.trial) return;
    const ticket = this.latest.next();
    if (this.inFlight) {
      this.inFlight.abort();
      this.aborted += 1;
      this.status.dataset.aborted = String(this.aborted);
    }
    const controller = new AbortController();
    this.inFlight = controller;
    this.status.dataset.generation = String(ticket);
    this.setStatus("loading", "predicting…");
    const trial = this.trial;
    const body: PredictionIn = { parameters: this.parameters() as PredictionIn["parameters"],
      configuration: (this.configuration.value || null) as Configuration | null, limits: this.limits() };
    void api.post("/api/trials/{trial_id}/predict", { path: { trial_id: trial.id }, body, signal: controller.signal })
      .then((prediction) => {
        if (this.stopped || !this.latest.isCurrent(ticket)) return;
        this.inFlight = null;
        this.showParameterErrors(new Map());
        this.error.replaceChildren();
        this.render(prediction as Prediction, trial);
        this.replay(prediction as Prediction, trial, body);
        const round_trip_ms = performance.now() - changed_at_ms;
        this.status.dataset.roundTripMs = round_trip_ms.toFixed(1);
        this.status.dataset.answered = String(ticket);
        this.setStatus("done", `up to date (answered in ${round_trip_ms.toFixed(0)} ms)`);
      })
      .catch((error: unknown) => {
        if (isAbort(error) || this.stopped || !this.latest.isCurrent(ticket)) return;
        this.inFlight = null;
        const messages = error instanceof ApiError ? parameterMessages(error.problem) : new Map<string, string>();
        this.showParameterErrors(messages);
        this.error.replaceChildren(errorBox(errorMessage(error), "tuning-error"));
        this.status.dataset.answered = String(ticket);
        this.setStatus("error", errorMessage(error));
      });
  }

  private showParameterErrors(messages: ReadonlyMap<string, string>): void {
    for (const control of this.controls) control.showError(messages.get(control.spec.name) ?? null);
  }

  private render(prediction: Prediction, trial: TrialData): void {
    const { summary } = prediction;
    const deg = (rad: number | null) => (rad === null ? "–" : `${fixed(radToDeg(rad), 1)} °`);
    const joules = (j: number | null) => (j === null ? "–" : `${fixed(j, 3)} J`);
    this.figures.n.set(summary.n_strides, String(summary.n_strides));
    this.figures.peak.set(summary.mean_peak_flexion_rad, deg(summary.mean_peak_flexion_rad));
    this.figures.peakRecorded.set(summary.recorded_mean_peak_flexion_rad, deg(summary.recorded_mean_peak_flexion_rad));
    this.figures.energy.set(summary.mean_electrical_j, joules(summary.mean_electrical_j));
    this.figures.energyRecorded.set(summary.recorded_mean_electrical_j, joules(summary.recorded_mean_electrical_j));
    this.figures.saturated.set(summary.n_saturated_strides, String(summary.n_saturated_strides));
    this.warnings.replaceChildren(prediction.warnings.length === 0
      ? el("p", { class: "muted", "data-testid": "tuning-no-warnings" }, "no warnings")
      : el("ul", { class: "warnings", "data-testid": "tuning-warnings", "data-count": prediction.warnings.length },
        ...prediction.warnings.map((text) => el("li", {}, text))));
    this.charts?.render(prediction, trial.recorded, trial.phases);
  }

  /** The 3D replay of the first stride predicted on, its cursor at that swing's time since toe-off on the plots. */
  private replay(prediction: Prediction, trial: TrialData, body: PredictionIn): void {
    const stride = prediction.strides[0];
    const start_s = stride ? trial.stride_start_s.get(stride.index) : undefined;
    const toe_off_s = stride?.t_s[0];
    if (!stride || start_s === undefined || toe_off_s === undefined || !this.charts) return;
    this.viewer.follow(this.charts.swingCharts(), (time_s) => timeSinceToeOffS(start_s, toe_off_s, time_s));
    this.viewer.replay({ trial_id: trial.id, body: { strides: [stride.index], prediction: body } });
  }

  stop(): void {
    this.stopped = true;
    this.viewer.stop();
    this.latest.invalidate();
    this.inFlight?.abort();
    this.charts?.destroy();
  }
}

export function renderTuning(root: HTMLElement, patientId: string, search: string): Cleanup {
  const page = new TuningPage(root, patientId, search);
  void page.load();
  return () => page.stop();
}
