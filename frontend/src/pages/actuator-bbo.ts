// The actuator designer's BBO runs: "Run BBO" queues an actuator_optimize job with the form's
// model and gait input (POST /api/actuator/optimizations), a progress bar follows it (generation k
// of N and the best cost), and the finished run shows its convergence (best cost per generation)
// and its best designs, each with "use this design".  The clinic's earlier runs are listed.  The
// selection and mutation schemes default to Table I's reading; "greedy" / "per variable" is mealpy's.

import type { Chart } from "chart.js";
import { api, errorMessage } from "../api/client";
import type { Job } from "../api/types";
import type { ActuatorOptimization, ActuatorOptimizeParams } from "../lib/actuator";
import { DESIGN_FIELDS } from "../lib/actuator";
import { axis, chartIn, colorFor } from "../lib/charts";
import { clear, el, errorBox, progressBar } from "../lib/dom";
import { dateTime, describeError, exactValue } from "../lib/format";
import { followJob, progressPercent, type JobFollower } from "../lib/jobs";
import type { DesignChoice } from "./actuator";

type Selection = NonNullable<ActuatorOptimizeParams["selection"]>;
type Mutation = NonNullable<ActuatorOptimizeParams["mutation"]>;
const SELECTIONS: ReadonlyArray<readonly [Selection, string]> = [
  ["generational", "generational (Table I)"], ["greedy", "greedy (mealpy)"]];
const MUTATIONS: ReadonlyArray<readonly [Mutation, string]> = [
  ["per_habitat", "per habitat (Table I)"], ["per_variable", "per variable (mealpy)"]];

export class BboPanel {
  readonly root = el("section", { class: "card", "data-testid": "bbo-panel" });
  private readonly population = el("input", { type: "number", name: "population", value: 200, min: 4, max: 400,
    "data-testid": "bbo-population" });
  private readonly generations = el("input", { type: "number", name: "generations", value: 100, min: 1, max: 300,
    "data-testid": "bbo-generations" });
  private readonly seed = el("input", { type: "number", name: "seed", value: 0, min: 0, "data-testid": "bbo-seed" });
  private readonly selection = el("select", { name: "selection", "data-testid": "bbo-selection" },
    ...SELECTIONS.map(([value, text]) => el("option", { value }, text)));
  private readonly mutation = el("select", { name: "mutation", "data-testid": "bbo-mutation" },
    ...MUTATIONS.map(([value, text]) => el("option", { value }, text)));
  private readonly start = el("button", { type: "button", "data-testid": "bbo-run" }, "Run BBO");
  private readonly progress = progressBar("bbo-progress", "BBO");
  private readonly status = el("div", { "data-testid": "bbo-status" });
  private readonly result = el("div", { "data-testid": "bbo-result" });
  private readonly runs = el("div", { "data-testid": "bbo-runs" });
  private follower: JobFollower | null = null;
  private chart: Chart | null = null;
  private stopped = false;

  constructor(private readonly current: () => DesignChoice, private readonly use: (choice: DesignChoice) => void) {
    this.progress.root.hidden = true;
    this.start.addEventListener("click", () => void this.run());
    this.root.append(el("h2", {}, "BBO over Table II (Simon 2008, Table I)"),
      el("div", { class: "section-options" }, el("label", { class: "option" }, "population", this.population),
        el("label", { class: "option" }, "generations", this.generations), el("label", { class: "option" }, "seed", this.seed),
        el("label", { class: "option" }, "selection", this.selection), el("label", { class: "option" }, "mutation", this.mutation),
        this.start),
      el("p", { class: "muted small" }, "The form's model, cadence and body mass; cost (W18) = −Δq_C with penalties for "
        + "infeasible geometry, non-real u and |u| > 1."),
      this.progress.root, this.status, this.result, el("h2", {}, "Runs of the clinic"), this.runs);
    void this.listRuns();
  }

  stop(): void {
    this.stopped = true;
    this.follower?.stop();
    this.chart?.destroy();
  }

  private async run(): Promise<void> {
    const choice = this.current();
    const body: ActuatorOptimizeParams = { model: choice.model, cadence: choice.cadence, body_mass_kg: choice.body_mass_kg,
      population: Number(this.population.value), generations: Number(this.generations.value), seed: Number(this.seed.value),
      selection: this.selection.value as Selection, mutation: this.mutation.value as Mutation };
    clear(this.status);
    this.start.disabled = true;
    try {
      const queued = await api.post("/api/actuator/optimizations", { body });
      this.follow(queued.id);
    } catch (error) {
      this.status.append(errorBox(errorMessage(error), "bbo-error"));
      this.start.disabled = false;
    }
  }

  private follow(id: string): void {
    this.follower?.stop();
    this.progress.root.hidden = false;
    this.progress.set(0, "queued");
    this.follower = followJob(id, {
      onUpdate: (job: Job) => {
        this.progress.set(progressPercent(job), job.message);
        if (job.state === "succeeded") void this.open(id);
        else if (job.state === "failed" || job.state === "cancelled") {
          this.status.append(errorBox(`the run ${job.state}: ${describeError(job.error)}`, "bbo-error"));
          this.start.disabled = false;
        }
      },
      onError: (message) => {
        this.status.append(errorBox(message, "bbo-error"));
        this.start.disabled = false;
      },
    });
  }

  private async open(id: string): Promise<void> {
    try {
      const run = await api.get("/api/actuator/optimizations/{optimization_id}", { path: { optimization_id: id } });
      if (this.stopped) return;
      this.show(run);
    } catch (error) {
      this.status.append(errorBox(errorMessage(error), "bbo-error"));
    }
    this.start.disabled = false;
    void this.listRuns();
  }

  private show(run: ActuatorOptimization): void {
    this.chart?.destroy();
    this.chart = null;
    clear(this.result);
    const record = run.result;
    if (!record) return;
    this.result.dataset.runId = run.id;
    this.result.append(el("p", { "data-testid": "bbo-summary", "data-value": exactValue(record.best_cost_c ?? null) },
      `${record.model} model, ${record.evaluations} evaluations, seed ${run.params.seed ?? 0}, selection `
      + `${run.params.selection ?? "generational"}, mutation ${run.params.mutation ?? "per_habitat"}: best cost `
      + `${record.best_cost_c?.toPrecision(5) ?? "–"} C (charge gained ${record.evaluation.delta_charge_c?.toPrecision(5) ?? "–"} C)`));
    const history = record.cost_history_c;
    this.chart = chartIn(this.result, "bbo-convergence", {
      type: "line",
      data: { labels: history.map((_, k) => k), datasets: [{ label: "best cost", data: history, borderColor: colorFor(0), pointRadius: 0 }] },
      options: { plugins: { title: { display: true, text: "Convergence: best cost (W18) after each generation" }, legend: { display: false } },
        scales: { x: axis("generation [1]"), y: axis("best cost −Δq_C [C]") } },
    });
    this.result.dataset.history = JSON.stringify(history);
    const head = el("tr", {}, el("th", {}, "#"), el("th", {}, "cost [C]"),
      ...DESIGN_FIELDS.map(({ meta }) => el("th", {}, `${meta.symbol} [${meta.unit}]`)), el("th", {}, ""));
    const rows = record.top_designs.map((top, i) => {
      const button = el("button", { type: "button", "data-testid": `use-design-${i}` }, "use this design");
      button.addEventListener("click", () => this.use({ ...this.current(), model: record.model,
        cadence: record.cadence as DesignChoice["cadence"], body_mass_kg: record.body_mass_kg, design: top.design }));
      return el("tr", { "data-testid": `top-design-${i}` }, el("td", {}, i + 1),
        el("td", { class: "num", "data-value": exactValue(top.cost_c ?? null) }, top.cost_c?.toPrecision(5) ?? "–"),
        ...DESIGN_FIELDS.map(({ key }) => el("td", { class: "num", "data-value": exactValue(top.design[key]) },
          top.design[key].toPrecision(4))), el("td", {}, button));
    });
    this.result.append(el("h2", {}, "Best designs of the final population"),
      el("div", { class: "scroll" }, el("table", { class: "data", "data-testid": "bbo-top-designs" }, el("thead", {}, head),
        el("tbody", {}, ...rows))));
  }

  private async listRuns(): Promise<void> {
    try {
      const runs = await api.get("/api/actuator/optimizations");
      if (this.stopped) return;
      clear(this.runs);
      if (runs.length === 0) {
        this.runs.append(el("p", { class: "muted" }, "No runs yet."));
        return;
      }
      const rows = runs.map((run) => {
        const open = el("button", { type: "button", class: "small", "data-testid": `open-run-${run.id}` }, "show");
        open.addEventListener("click", () => void this.open(run.id));
        return el("tr", { "data-testid": "bbo-run-row" }, el("td", {}, dateTime(run.created_at)), el("td", {}, run.params.model ?? ""),
          el("td", { class: "num" }, `${run.params.population ?? ""} × ${run.params.generations ?? ""}`),
          el("td", { class: "num" }, run.params.seed ?? 0), el("td", {}, run.state),
          el("td", { class: "num", "data-value": exactValue(run.best_cost_c ?? null) }, run.best_cost_c?.toPrecision(5) ?? "–"),
          el("td", {}, run.state === "succeeded" ? open : ""));
      });
      this.runs.append(el("table", { class: "data" }, el("thead", {}, el("tr", {}, el("th", {}, "started"), el("th", {}, "model"),
        el("th", {}, "population × generations"), el("th", {}, "seed"), el("th", {}, "state"), el("th", {}, "best cost [C]"),
        el("th", {}, ""))), el("tbody", {}, ...rows)));
    } catch (error) {
      clear(this.runs);
      this.runs.append(errorBox(errorMessage(error), "bbo-runs-error"));
    }
  }
}
