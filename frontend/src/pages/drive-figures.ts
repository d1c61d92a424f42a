// The model figures of the drive designer: Fig 3.4 (z(u, ω) heatmap with the regime boundary,
// z-vs-u curves), Fig 4.12 (torque reachable passively) and Fig 3.5 (metric sweeps), plus the
// key numbers they carry.

import { FIELDS } from "../api/fields";
import { el } from "../lib/dom";
import { regimeLabelPositions, sig } from "../lib/drive-data";
import type { MetricsResult, PwmDriveParams, SurfaceResult } from "../lib/drive-types";
import { heatmapIn } from "../lib/heatmap";
import { extent, siScale } from "../lib/plot-scale";
import { fieldLabel, fieldTitle } from "../lib/units";
import { dampingCurves, metricChart, torqueVelocityChart } from "./drive-charts";
import { Figure, figureList, labelled, optionInput, optionValue, Section } from "./drive-section";

export class SurfaceSections {
  readonly damping = new Section("Achievable damping z(u, ω) (Fig 3.4)", "surface",
    "Damping at the motor shaft for every duty cycle and speed, averaged model (3.7)–(3.15).  Left of the boundary " +
    "the current returns to zero in each PWM period; right of it, it builds up (continuous).  Above ω_MAX the " +
    "diodes conduct even with the switches open, so little damping can be removed.");
  readonly region = new Section("Torque reachable passively (Fig 4.12)", "torque-velocity",
    "At the gear output, between leads open (u = 0) and shorted (u = 1).  Torque always opposes velocity; a " +
    "constant torque at low speed is out of reach.");
  readonly omegaMax = new Figure("ω_MAX at the motor (3.16)", "rad/s", "omega-max", "(v_E + 2v_D)/k");
  readonly outputOmegaMax = new Figure("ω_MAX at the output", "rad/s", "output-omega-max");
  readonly shortCircuit = new Figure("short-circuit damping at the motor", "N·m·s/rad", "short-circuit-damping",
    "k²/(R_W + 2R_ON), z(1, ω)");
  readonly outputShortCircuit = new Figure("short-circuit damping at the output", "N·m·s/rad", "output-short-circuit-damping",
    "n²k²/(R_W + 2R_ON)");

  keyFigures(): HTMLElement {
    return figureList("key-figures", [this.omegaMax, this.outputOmegaMax, this.shortCircuit, this.outputShortCircuit]);
  }

  sections(): Section[] {
    return [this.damping, this.region];
  }

  pending(): void {
    for (const figure of [this.omegaMax, this.outputOmegaMax, this.shortCircuit, this.outputShortCircuit]) figure.pending();
  }

  render(result: SurfaceResult, drive: PwmDriveParams): void {
    const { surface, torque_velocity: region } = result;
    this.omegaMax.set(surface.max_speed_rad_s);
    this.outputOmegaMax.set(region.output_max_speed_rad_s);
    this.shortCircuit.set(surface.short_circuit_damping_nms_rad);
    this.outputShortCircuit.set(region.output_short_circuit_damping_nms_rad);
    const z = siScale(extent(surface.damping_nms_rad)[1]);
    const grid = el("div", { class: "chart-grid" });
    this.damping.replace(grid);
    const labels = regimeLabelPositions(surface);
    const top = surface.omega_rad_s.at(-1) ?? 0;
    this.damping.onRelease(heatmapIn(grid, "drive-heatmap", {
      title: `|z(u, ω)| of ${drive.name} (Fig 3.4 a)`,
      xTitle: "duty cycle u [–]",
      yTitle: "motor speed ω [rad/s]",
      zTitle: `damping |z| [${z.prefix}N·m·s/rad]`,
      x: surface.duty,
      y: surface.omega_rad_s,
      z: surface.damping_nms_rad.map((row) => row.map((value) => value * z.factor)),
      lines: [
        { x: surface.boundary_duty, y: surface.boundary_omega_rad_s, color: "#fff", label: "regime boundary t_N = t_R" },
        ...(surface.max_speed_rad_s <= top
          ? [{ x: [0, 1], y: [surface.max_speed_rad_s, surface.max_speed_rad_s], color: "#ff8c42", dash: [6, 4],
               label: `ω_MAX = ${sig(surface.max_speed_rad_s, 4)} rad/s` }]
          : []),
      ],
      texts: labels ? [{ ...labels.discontinuous, text: "discontinuous" }, { ...labels.continuous, text: "continuous" }] : [],
    }));
    this.damping.keep(dampingCurves(grid, surface, z));
    this.region.replace();
    this.region.keep(torqueVelocityChart(this.region.body, region, drive.torque_constant_nm_per_a));
  }
}

export class MetricsSection {
  readonly section = new Section("Controllability and generation (Fig 3.5)", "metrics",
    "S_R: share of the short-circuit damping that can be removed at ω_D; S_L: linearity of z in u (1 = linear); " +
    "S_P: best power into the supply over the maximum-power-transfer bound.  Lower voltage or PWM frequency buys " +
    "linearity at the cost of range and generation.");
  readonly range = new Figure("S_R range (3.22)", "", "metric-range");
  readonly linearity = new Figure("S_L linearity (3.23)", "", "metric-linearity");
  readonly generation = new Figure("S_P generation (3.25)", "", "metric-generation");
  readonly bestDuty = new Figure("duty of maximum supply power", "", "metric-best-duty");
  readonly power = new Figure("maximum supply power at ω_D", "W", "metric-max-power");
  private readonly speed: HTMLInputElement;

  constructor(onChange: () => void) {
    const meta = FIELDS.MetricsIn.omega_design_rad_s;
    this.speed = optionInput("omega-design", String(meta.default), onChange);
    this.speed.title = fieldTitle(meta, {});
    this.section.options.append(labelled(`${fieldLabel(meta, {}, { symbol: true })} (motor)`, this.speed),
      figureList("metric-figures", [this.range, this.linearity, this.generation, this.bestDuty, this.power]));
  }

  omegaDesign(): number {
    return optionValue(this.speed.value) as number;
  }

  markInvalid(fields: readonly string[]): void {
    if (fields.includes("omega_design_rad_s")) this.speed.setAttribute("aria-invalid", "true");
    else this.speed.removeAttribute("aria-invalid");
  }

  pending(): void {
    for (const figure of [this.range, this.linearity, this.generation, this.bestDuty, this.power]) figure.pending();
  }

  render(result: MetricsResult, drive: PwmDriveParams): void {
    const { design, supply_voltage: voltage, pwm_frequency: frequency } = result;
    this.range.set(design.range_score);
    this.linearity.set(design.linearity_score);
    this.generation.set(design.generation_score);
    this.bestDuty.set(design.best_duty);
    this.power.set(design.max_supply_power_w);
    const grid = el("div", { class: "chart-grid" });
    this.section.replace(grid);
    const speed = `ω_D = ${sig(design.omega_design_rad_s, 4)} rad/s`;
    this.section.keep(metricChart(grid, "drive-metrics-voltage", voltage, `Metrics against supply voltage at ${sig(drive.pwm_frequency_hz / 1e3, 4)} kHz, ${speed}`,
      "supply voltage v_E [V]", false, [
        { x: drive.supply_voltage_v, label: `this design: ${sig(drive.supply_voltage_v, 4)} V` },
        { x: voltage.full_range_voltage_v, label: `S_R = 1 from ${sig(voltage.full_range_voltage_v, 3)} V (ω_MAX = ω_D)`, reference: true },
      ]));
    this.section.keep(metricChart(grid, "drive-metrics-frequency", frequency, `Metrics against PWM frequency at ${sig(drive.supply_voltage_v, 4)} V, ${speed}`,
      "PWM frequency f_PWM [Hz]", true, [
        { x: drive.pwm_frequency_hz, label: `this design: ${sig(drive.pwm_frequency_hz / 1e3, 4)} kHz` },
        { x: 1 / frequency.time_constant_s, label: `1/λ_P = ${sig(1 / frequency.time_constant_s, 3)} Hz (electrical time constant)`, reference: true },
      ]));
  }
}
