// The tuning page's figures, drawn once and updated in place on every answer: the predicted knee
// angle of every stride over the recorded one, the damping at the knee and at the motor, and
// the swing phases' regeneration, predicted against recorded.  Each figure's box carries the
// exact values it plots (SI, as the API sent them) in data attributes.

import type { Chart, ChartDataset, LegendItem } from "chart.js";
import { axis, chartIn, colorFor, withAlpha } from "../lib/charts";
import { radToDeg } from "../lib/format";
import { phaseElectricalMeans, recordedWindow, seriesMax, sinceFirst, SWING_PHASES, type Prediction, type SwingPhase }
  from "../lib/tuning";

type Point = { x: number; y: number };
type LineSet = ChartDataset<"line", Point[]>;
export type RecordedPhases = ReadonlyMap<number, Partial<Record<SwingPhase, { electrical_j: number }>>>;

/** The log's knee angle, to cut each predicted stride's recorded swing from. */
export interface RecordedKnee {
  t_s: readonly number[];
  knee_angle_rad: readonly number[];
}

const RECORDED = "#888888";
const PHASE_LABELS: Record<SwingPhase, string> = { swing_flexion: "swing flexion", swing_extension: "swing extension" };

function oncePerLabel(item: LegendItem, data: { datasets: { label?: string }[] }): boolean {
  const first = data.datasets.findIndex((set) => set.label === item.text);
  return first === item.datasetIndex;
}

function line(label: string, data: Point[], color: string, extra: Partial<LineSet> = {}): LineSet {
  return { label, data, borderColor: color, backgroundColor: color, borderWidth: 1, pointRadius: 0, parsing: false,
    normalized: true, ...extra } as LineSet;
}

function lineOptions(x: string, y: string, extraScales: Record<string, unknown> = {}) {
  return {
    plugins: { legend: { labels: { filter: oncePerLabel } }, tooltip: { enabled: false } },
    scales: { x: { type: "linear" as const, ...axis(x) }, y: axis(y), ...extraScales },
  };
}

export class TuningCharts {
  readonly root = document.createElement("div");
  private readonly knee: Chart<"line", Point[]>;
  private readonly damping: Chart<"line", Point[]>;
  private readonly regeneration: Chart<"bar", (number | null)[]>;

  constructor() {
    this.root.className = "tuning-charts";
    const card = (title: string) => {
      const section = document.createElement("section");
      section.className = "card";
      const heading = document.createElement("h2");
      heading.textContent = title;
      section.appendChild(heading);
      this.root.appendChild(section);
      return section;
    };
    this.knee = chartIn(card("Knee angle in swing, predicted over recorded"), "tuning-knee", {
      type: "line", data: { datasets: [] },
      options: lineOptions("time since toe-off t [s]", "knee angle θ_K [°]"),
    }) as Chart<"line", Point[]>;
    this.damping = chartIn(card("Damping: applied at the knee and at the motor, b_M = b_K / n(θ_K)²"), "tuning-damping", {
      type: "line", data: { datasets: [] },
      options: lineOptions("time since toe-off t [s]", "knee damping b_K [N·m·s/rad]",
        { motor: { position: "right", grid: { drawOnChartArea: false }, ...axis("motor damping b_M [N·m·s/rad]") } }),
    }) as Chart<"line", Point[]>;
    this.regeneration = chartIn(card("Electrical energy per swing phase, mean over the strides (negative = regenerated)"),
      "tuning-regeneration", {
        type: "bar",
        data: { labels: SWING_PHASES.map((phase) => PHASE_LABELS[phase]), datasets: [
          { label: "predicted", data: [], backgroundColor: colorFor(0) },
          { label: "recorded", data: [], backgroundColor: withAlpha(RECORDED, 0.7) },
        ] },
        options: { plugins: { tooltip: { enabled: false } },
          scales: { x: axis("swing phase [–]"), y: axis("electrical energy E_E [J]") } },
      }) as Chart<"bar", (number | null)[]>;
  }

  render(prediction: Prediction, recorded: RecordedKnee | null, phases: RecordedPhases): void {
    this.drawKnee(prediction, recorded);
    this.drawDamping(prediction);
    this.drawRegeneration(prediction, phases);
  }

  /** The charts whose x axis is the time since toe-off [s] (they draw the 3D replay's cursor). */
  swingCharts(): Chart[] {
    return [this.knee, this.damping];
  }

  private box(chart: Chart): HTMLElement {
    return chart.canvas.parentElement as HTMLElement;
  }

  private drawKnee(prediction: Prediction, recorded: RecordedKnee | null): void {
    const sets: LineSet[] = [];
    for (const stride of prediction.strides) {
      const t0 = stride.t_s[0] ?? 0;
      const t1 = stride.t_s[stride.t_s.length - 1] ?? t0;
      if (recorded) {
        const trace = recordedWindow(recorded.t_s, recorded.knee_angle_rad, t0, t1);
        sets.push(line("recorded", trace.map(({ x, y }) => ({ x, y: radToDeg(y) })), RECORDED, { borderDash: [4, 3] }));
      }
      const since = sinceFirst(stride.t_s);
      sets.push(line("predicted", stride.knee_angle_rad.map((y, k) => ({ x: since[k] ?? 0, y: radToDeg(y) })), colorFor(0)));
    }
    this.knee.data.datasets = sets;
    this.knee.update("none");
    const box = this.box(this.knee);
    box.dataset.strides = String(prediction.strides.length);
    box.dataset.peakKneeAngleRad = JSON.stringify(prediction.strides.map((stride) => seriesMax(stride.knee_angle_rad)));
  }

  private drawDamping(prediction: Prediction): void {
    const sets: LineSet[] = [];
    for (const stride of prediction.strides) {
      const since = sinceFirst(stride.t_s);
      sets.push(line("knee b_K", stride.damping_knee_nms_rad.map((y, k) => ({ x: since[k] ?? 0, y })), colorFor(0)));
      sets.push(line("motor b_M", stride.damping_motor_nms_rad.map((y, k) => ({ x: since[k] ?? 0, y })), colorFor(1),
        { yAxisID: "motor", borderDash: [3, 2] }));
    }
    this.damping.data.datasets = sets;
    this.damping.update("none");
    const box = this.box(this.damping);
    box.dataset.peakKneeDampingNmsRad = JSON.stringify(prediction.strides.map((s) => seriesMax(s.damping_knee_nms_rad)));
    box.dataset.peakMotorDampingNmsRad = JSON.stringify(prediction.strides.map((s) => seriesMax(s.damping_motor_nms_rad)));
  }

  private drawRegeneration(prediction: Prediction, phases: RecordedPhases): void {
    const means = phaseElectricalMeans(prediction, phases);
    const [predicted, recorded] = this.regeneration.data.datasets;
    if (predicted) predicted.data = SWING_PHASES.map((phase) => means[phase].predicted);
    if (recorded) recorded.data = SWING_PHASES.map((phase) => means[phase].recorded);
    this.regeneration.update("none");
    const box = this.box(this.regeneration);
    for (const phase of SWING_PHASES) {
      box.setAttribute(`data-${phase.replace("_", "-")}-predicted-j`, String(means[phase].predicted));
      box.setAttribute(`data-${phase.replace("_", "-")}-recorded-j`, String(means[phase].recorded));
    }
  }

  destroy(): void {
    this.knee.destroy();
    this.damping.destroy();
    this.regeneration.destroy();
  }
}
