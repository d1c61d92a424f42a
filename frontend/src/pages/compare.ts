// /compare: two groups of strides (trials and controller each), compared as dissertation section
// 5.4 does: the groups and their counts, every field's statistics, the differences with 95 %
// intervals and Welch p-values, Figs 5.8–5.11 and 5.13, CSV/PNG/SVG downloads and a printable
// one-page report, and a 3D replay of A's average stride beside B's (translucent) sharing the
// average strides' time cursor and their walking-speed bin.  The URL carries the two groups (see lib/comparison), so a comparison can be
// linked and reloaded; the numbers are the API's (`POST /api/comparisons`).

import { api, errorMessage } from "../api/client";
import type { Comparison, StrideRecord, TrialDetail, TrialSummary } from "../api/types";
import { saveFile } from "../lib/chart-export";
import {
  choiceSearch, comparisonReplay, comparisonTrialIds, DEFAULT_DISCARD, DEFAULT_SPEED_BIN_M_S, differencesCsv, fileSafe, GROUP_NAMES, groupStatsCsv, includedStrides, noReplayText, parseChoice, replayCaption, requestBody, speedText, type ComparisonChoice, type GroupName,
} from "../lib/comparison";
import { el, errorBox } from "../lib/dom";
import { dateTime } from "../lib/format";
import {
  AVERAGE_CHANNELS, batteryChart, drawAverageStrides, ENERGIES, FigureCard, KINEMATICS, speedChart, type Drawn,
} from "./compare-figures";
import { renderReport } from "./compare-report";
import { differencesTable, groupsTable, speedBinLabel, statsTable, type TrialFacts } from "./compare-tables";
import type { Cleanup } from "./page";
import { percentOfStrideX, ViewerPanel } from "./viewer-panel";

const EVERY = "";

function card(title: string, testid: string, ...children: (Node | string)[]): HTMLElement {
  return el("section", { class: "card", "data-testid": testid }, el("h2", {}, title), ...children);
}

/** One group's inputs: its trials (several of one patient) and its controller. */
class GroupPicker {
  readonly trials: HTMLSelectElement;
  readonly controller: HTMLSelectElement;
  readonly root: HTMLElement;

  constructor(readonly name: GroupName, analysed: readonly TrialSummary[], patients: ReadonlyMap<string, string>,
              private readonly details: (id: string) => Promise<TrialDetail>) {
    this.trials = el("select", { multiple: true, size: Math.min(6, Math.max(3, analysed.length)), "data-testid": `group-${name}-trials` },
      ...analysed.map((trial) => el("option", { value: trial.id },
        `${trial.filename} — ${dateTime(trial.uploaded_at)}${trial.patient_id ? ` (patient ${patients.get(trial.patient_id) ?? "?"})` : ""}`)));
    this.controller = el("select", { "data-testid": `group-${name}-controller` });
    this.trials.addEventListener("change", () => void this.refreshControllers(this.controller.value));
    const title = name === "a" ? "Group A (the reference)" : "Group B (compared with A)";
    this.root = el("fieldset", { class: "group-picker" }, el("legend", {}, title),
      el("label", {}, "Trials (of one patient; Ctrl/Shift for several)", this.trials),
      el("label", {}, "Controller", this.controller));
  }

  selected(): string[] {
    return [...this.trials.selectedOptions].map((option) => option.value);
  }

  async set(trial_ids: readonly string[], controller: string | null): Promise<void> {
    for (const option of this.trials.options) option.selected = trial_ids.includes(option.value);
    await this.refreshControllers(controller ?? EVERY);
  }

  /** The controller labels the selected trials' analyses found, keeping `keep` if it is one. */
  async refreshControllers(keep: string): Promise<string[]> {
    const labels = new Set<string>();
    for (const id of this.selected()) {
      const detail = await this.details(id);
      Object.keys(detail.summary?.controllers ?? {}).forEach((label) => labels.add(label));
    }
    const sorted = [...labels].sort();
    this.controller.replaceChildren(el("option", { value: EVERY }, "every stride"),
      ...sorted.map((label) => el("option", { value: label }, label)));
    this.controller.value = sorted.includes(keep) ? keep : EVERY;
    return sorted;
  }

  choice(): { trial_ids: string[]; controller: string | null } {
    return { trial_ids: this.selected(), controller: this.controller.value || null };
  }
}

class ComparePage {
  private stopped = false;
  private readonly status = el("p", { class: "status-line", role: "status", "data-testid": "compare-status" });
  private readonly results = el("div", { class: "compare-results" });
  private readonly report = el("section", { class: "report", "data-testid": "report", "aria-label": "printable report" });
  private readonly detailCache = new Map<string, Promise<TrialDetail>>();
  private figures: FigureCard[] = [];
  private facts = new Map<string, TrialFacts>();
  private viewer: ViewerPanel | null = null;

  constructor(private readonly root: HTMLElement, private readonly search: string,
              private readonly navigate: (path: string) => void) {}

  private details(id: string): Promise<TrialDetail> {
    let found = this.detailCache.get(id);
    if (!found) {
      found = api.get("/api/trials/{trial_id}", { path: { trial_id: id } });
      this.detailCache.set(id, found);
    }
    return found;
  }

  private setStatus(state: "loading" | "done" | "error" | "idle", text: string): void {
    this.status.dataset.state = state;
    this.status.className = `status-line status-line-${state}`;
    this.status.textContent = text;
  }

  async load(): Promise<void> {
    document.title = "Compare strides – RegenLab";
    this.root.append(el("div", { class: "compare-page" }, el("h1", {}, "Compare two groups of strides"),
      el("p", { class: "muted" }, "Baseline against optimised controllers as in section 5.4 of the dissertation: the first " +
        "strides after each controller switch are discarded and flagged strides left out (both counted); B is compared " +
        "with A, field by field and by walking speed."), this.status, this.results, this.report));
    this.setStatus("loading", "loading the trials…");
    try {
      const [trials, patients, devices] = await Promise.all([api.get("/api/trials"), api.get("/api/patients"),
        api.get("/api/devices")]);
      if (this.stopped) return;
      const codes = new Map(patients.map((patient) => [String(patient.id), patient.code]));
      const names = new Map(devices.map((device) => [String(device.id), device.name]));
      for (const trial of trials) {
        const patient = trial.patient_id ? `patient ${codes.get(trial.patient_id) ?? trial.patient_id}` : "no patient";
        const device = trial.device_id ? `device ${names.get(trial.device_id) ?? trial.device_id}` : "the log's own device profile";
        this.facts.set(trial.id, { filename: trial.filename, about: `${patient}, ${device}` });
      }
      const analysed = trials.filter((trial) => trial.status === "analyzed");
      await this.form(analysed, codes);
    } catch (error) {
      if (!this.stopped) this.fail(error);
    }
  }

  private fail(error: unknown): void {
    this.setStatus("error", "the comparison could not be made");
    this.results.replaceChildren(errorBox(errorMessage(error), "compare-error"));
  }

  private async form(analysed: readonly TrialSummary[], patients: ReadonlyMap<string, string>): Promise<void> {
    const pickers = GROUP_NAMES.map((name) => new GroupPicker(name, analysed, patients, (id) => this.details(id)));
    const chosen = parseChoice(this.search);
    const discard = el("input", { type: "number", min: 0, step: 1, value: String(chosen?.discard_after_switch ?? DEFAULT_DISCARD),
      "data-testid": "discard-after-switch" });
    const bin = el("input", { type: "number", min: 0.01, max: 2, step: 0.01, value: String(chosen?.speed_bin_m_s ?? DEFAULT_SPEED_BIN_M_S),
      "data-testid": "speed-bin" });
    const base = el("select", { "data-testid": "time-base" }, el("option", { value: "stride" }, "percent of stride"),
      el("option", { value: "toe_off" }, "aligned at toe-off"));
    base.value = chosen?.time_base ?? "stride";
    const submit = el("button", { type: "submit", "data-testid": "compare-submit" }, "Compare");
    const form = el("form", { class: "compare-form card" }, ...pickers.map((picker) => picker.root),
      el("fieldset", { class: "group-picker" }, el("legend", {}, "Protocol"),
        el("label", {}, "Strides discarded after each controller switch", discard), el("label", {}, speedBinLabel(), bin),
        el("label", {}, "Average strides", base)),
      el("div", { class: "buttons" }, submit));
    this.status.before(form);
    form.addEventListener("submit", (event) => {
      event.preventDefault();
      const [a, b] = pickers.map((picker) => picker.choice()) as [ComparisonChoice["a"], ComparisonChoice["b"]];
      const choice: ComparisonChoice = { a, b, discard_after_switch: Number(discard.value), speed_bin_m_s: Number(bin.value),
        time_base: base.value === "toe_off" ? "toe_off" : "stride" };
      this.navigate(`/compare${choiceSearch(choice)}`);
    });
    if (chosen) {
      await Promise.all(pickers.map((picker) => picker.set(chosen[picker.name].trial_ids, chosen[picker.name].controller)));
      await this.run(chosen);
      return;
    }
    const latest = analysed[0];
    if (!latest) {
      this.setStatus("idle", "No analysed trials yet: upload a log on the Trials page first.");
      return;
    }
    const [first, second] = pickers as [GroupPicker, GroupPicker];
    await first.set([latest.id], null);
    const labels = await first.refreshControllers(EVERY);
    first.controller.value = labels[0] ?? EVERY;
    await second.set([latest.id], labels[1] ?? null);
    this.setStatus("idle", "Choose the two groups and compare.");
  }

  private async run(choice: ComparisonChoice): Promise<void> {
    this.setStatus("loading", "comparing…");
    try {
      const result = await api.post("/api/comparisons", { body: requestBody(choice) });
      const ids = comparisonTrialIds(result);
      const fetched = await Promise.all(ids.map(async (trial_id) =>
        [trial_id, (await api.get("/api/trials/{trial_id}/strides", { path: { trial_id } })).strides] as const));
      if (this.stopped) return;
      this.show(result, new Map(fetched));
      this.setStatus("done", `${result.groups.a.n} strides in A, ${result.groups.b.n} in B`);
    } catch (error) {
      if (!this.stopped) this.fail(error);
    }
  }

  private fileBase(result: Comparison): string {
    const name = (group: GroupName) => result.groups[group].definition.controller ?? result.groups[group].definition.trials
      .map((trial) => trial.name).join("+");
    return `comparison-${fileSafe(name("a"))}-vs-${fileSafe(name("b"))}`;
  }

  private show(result: Comparison, strides: ReadonlyMap<string, StrideRecord[]>): void {
    this.figures.forEach((figure) => figure.clear());
    const base = () => this.fileBase(result);
    const groups = { a: includedStrides(result.groups.a, strides), b: includedStrides(result.groups.b, strides) };
    const download = (testid: string, text: string, name: string, csv: () => string) => {
      const button = el("button", { type: "button", "data-testid": testid }, text);
      button.addEventListener("click", () => saveFile(`${base()}-${name}.csv`, new Blob([csv()], { type: "text/csv" })));
      return button;
    };
    const print = el("button", { type: "button", "data-testid": "print-report" }, "Print the report (one page)");
    print.addEventListener("click", () => window.print());

    const average = new FigureCard("Average strides (Fig 5.8)", "fig-average", "Each group's mean stride with ± 1 SD band, " +
      "knee angle, commanded damping at the knee, and the electrical and mechanical powers (negative: regeneration, " +
      "power absorbed from the user); dashed lines mark the groups' toe-off.", base);
    const kinematics = new FigureCard("Kinematics against walking speed (Fig 5.9)", "fig-kinematics",
      "Per stride: peak swing flexion, stride and swing duration.", base);
    const energies = new FigureCard("Energy per stride and per phase against walking speed (Fig 5.10)", "fig-energies",
      "Per stride, with each group's least-squares trend line (dashed): joint and motor mechanical energy, motor " +
      "electrical energy, and regeneration per phase (negative: regenerated).", base);
    const efficiency = new FigureCard("Regeneration efficiency per stride (Fig 5.11)", "fig-efficiency",
      "E_E/E_K, from mechanical energy at the joint to electrical energy at the motor leads.", base);
    const battery = new FigureCard("Battery energy and its parts (Fig 5.13)", "fig-battery", "Group means per stride, over all " +
      "speeds and per speed bin: motor electrical energy, clutches and embedded system, and the battery's total.", base);
    this.figures = [average, kinematics, energies, efficiency, battery];

    const speeds = [...new Set(GROUP_NAMES.flatMap((name) => result.average_strides.groups[name].speed_bins
      .map((item) => item.speed_bin_m_s)))].sort((x, y) => x - y);
    const bin = el("select", { "data-testid": "avg-speed-bin" }, el("option", { value: "" }, "all speeds"),
      ...speeds.map((speed) => el("option", { value: String(speed) }, `${speedText(speed, result.settings.speed_bin_m_s)} m/s`)));
    average.options.append(el("label", { class: "option" }, "walking speed", bin));

    this.results.replaceChildren(
      el("div", { class: "buttons actions" }, print, download("download-differences-csv", "Differences (CSV)", "differences",
        () => differencesCsv(result)), download("download-stats-csv", "Group statistics (CSV)", "group-statistics",
        () => groupStatsCsv(result))),
      card("Groups", "groups", groupsTable(result, this.facts)),
      card("Statistics per group", "statistics", statsTable(result)),
      card("Differences B − A", "differences", differencesTable(result.differences)),
      average.root, this.replayCard(result), ...this.figures.slice(1).map((figure) => figure.root));

    const redraw = () => {
      const speedBin = bin.value === "" ? null : Number(bin.value);
      drawAverageStrides(average, result, speedBin);
      this.replayAt(result, speedBin);
      // The replay's time base is % of each stride; toe-off-aligned plots have another, so no cursor there.
      this.viewer?.follow(average.drawn.map((item) => item.chart),
        result.average_strides.time_base === "stride" ? percentOfStrideX : () => null);
      this.refreshReport(result);
    };
    bin.addEventListener("change", redraw);
    for (const [field, title] of KINEMATICS) speedChart(kinematics, result, groups, field, title, false);
    for (const [field, title] of ENERGIES) speedChart(energies, result, groups, field, title, true);
    speedChart(efficiency, result, groups, "regen_efficiency", "Regeneration efficiency η_R = E_E/E_K", false);
    batteryChart(battery, result);
    redraw();
    this.root.dataset.loaded = "true";
  }

  /** The 3D replay of one trial's strides (the viewer replays one trial) at the figure's walking speed
   * (`replayAt`, as the speed bin changes): see `comparisonReplay`. */
  private replayCard(result: Comparison): HTMLElement {
    this.viewer?.stop();
    this.viewer = null;
    if (!comparisonReplay(result, null)) {
      return card("3D replay", "viewer", el("p", { class: "muted" }, noReplayText(null, result.settings.speed_bin_m_s)));
    }
    this.viewer = new ViewerPanel({ open: "Open 3D replay of A's average stride beside B's", caption: "" });
    return this.viewer.root;
  }

  /** Replay the strides of the speed bin centred on `speedBin` [m/s] (null: all speeds); an open replay follows. */
  private replayAt(result: Comparison, speedBin: number | null): void {
    if (!this.viewer) return;
    const chosen = comparisonReplay(result, speedBin);
    if (!chosen) {
      this.viewer.caption("");
      this.viewer.nothing(noReplayText(speedBin, result.settings.speed_bin_m_s));
      return;
    }
    this.viewer.caption(replayCaption(chosen, result.settings.speed_bin_m_s));
    this.viewer.replay({ trial_id: chosen.trial_id, body: { strides: chosen.strides,
      comparison_strides: chosen.comparison_strides } });
  }

  private reportFigures(): Drawn[] {
    const all = this.figures.flatMap((figure) => figure.drawn);
    const wanted = [`avg-${AVERAGE_CHANNELS[0]?.channel}`, "avg-electrical_power_w", "speed-peak_flexion_rad",
      "speed-electrical_j", "speed-regen_efficiency", "battery-split"];
    return wanted.flatMap((testid) => all.filter((item) => item.testid === testid));
  }

  private refreshReport(result: Comparison): void {
    renderReport(this.report, result, this.facts, this.reportFigures(), new Date());
    this.report.dataset.ready = "true";
  }

  stop(): void {
    this.stopped = true;
    this.viewer?.stop();
    this.figures.forEach((figure) => figure.clear());
  }
}

export function renderCompare(root: HTMLElement, search: string, navigate: (path: string) => void): Cleanup {
  const page = new ComparePage(root, search, navigate);
  void page.load();
  return () => page.stop();
}
