import { describe, expect, it } from "vitest";
import { parseRoute, tuningUrl } from "./route";
import {
  mean, outsideClinical, parameterMessages, parameterOfField, parameterSpecs, parseNumber, phaseElectricalMeans,
  recordedWindow, seriesMax, sinceFirst, sliderStep, timeSinceToeOffS, type Prediction,
} from "./tuning";

const SCHEMA = {
  type: "object",
  properties: {
    flexion_gamma1_nms_rad_per_m_s: { type: "number", default: 0.9, minimum: -100, maximum: 100, "x-unit": "(N·m·s/rad)/(m/s)",
      "x-label": "flexion damping speed gain", "x-symbol": "γ1", "x-clinical-range": [0.3, 1.8], description: "γ1 (5.7)" },
    baseline_extension_onset_knee_angle_rad: { type: "number", default: 0.436, exclusiveMinimum: 0, maximum: 3.14,
      "x-unit": "rad", "x-label": "onset", "x-symbol": "θ_on", "x-clinical-range": [0.17, 0.79] },
  },
};

describe("parameter controls from the schema", () => {
  it("reads unit, default, physical bounds and clinical range of every field, in order", () => {
    const specs = parameterSpecs(SCHEMA);
    expect(specs.map((spec) => spec.name)).toEqual(["flexion_gamma1_nms_rad_per_m_s", "baseline_extension_onset_knee_angle_rad"]);
    expect(specs[0]).toMatchObject({ label: "flexion damping speed gain", symbol: "γ1", unit: "(N·m·s/rad)/(m/s)",
      default: 0.9, minimum: -100, maximum: 100, clinical: [0.3, 1.8], description: "γ1 (5.7)" });
    expect(specs[1]).toMatchObject({ minimum: 0, maximum: 3.14, description: "" });
    expect(sliderStep(specs[0]!)).toBeCloseTo(0.0075, 12);
    expect(outsideClinical(specs[0]!, 1.81)).toBe(true);
    expect(outsideClinical(specs[0]!, 1.8)).toBe(false);
  });

  it("names a field without a clinical range", () => {
    expect(() => parameterSpecs({ properties: { x_s: { default: 1 } } })).toThrow(/x_s/);
    expect(() => parameterSpecs({})).toThrow(/no properties/);
  });

  it("parses typed numbers and nothing else", () => {
    expect(parseNumber(" 1.25 ")).toBe(1.25);
    expect(parseNumber("")).toBeNull();
    expect(parseNumber("1,5")).toBeNull();
    expect(parseNumber("-1e-3")).toBe(-0.001);
  });
});

describe("the server's messages by parameter", () => {
  it("maps parameters.<name> fields to their messages", () => {
    expect(parameterOfField("parameters.flexion_gamma1_nms_rad_per_m_s")).toBe("flexion_gamma1_nms_rad_per_m_s");
    expect(parameterOfField("limits.peak_flexion_min_rad")).toBeNull();
    const messages = parameterMessages({ errors: [
      { field: "parameters.flexion_gamma1_nms_rad_per_m_s", message: "Input should be less than or equal to 100" },
      { field: "label", message: "required" }] });
    expect([...messages]).toEqual([["flexion_gamma1_nms_rad_per_m_s",
      "parameters.flexion_gamma1_nms_rad_per_m_s: Input should be less than or equal to 100"]]);
    expect([...parameterMessages({ field: "parameters.x_s", detail: "parameters.x_s: 3 is outside" })])
      .toEqual([["x_s", "parameters.x_s: 3 is outside"]]);
  });
});

describe("what is plotted of a prediction", () => {
  it("peaks, means and time since toe-off", () => {
    expect(seriesMax([0.1, 0.9, 0.3])).toBe(0.9);
    expect(seriesMax([])).toBeNull();
    expect(mean([1, 2, 4])).toBeCloseTo(7 / 3, 15);
    expect(mean([])).toBeNull();
    expect(sinceFirst([10, 10.5, 11])).toEqual([0, 0.5, 1]);
  });

  it("places a replayed stride's time on the swing plots: time since toe-off, none in stance", () => {
    expect(timeSinceToeOffS(10.0, 10.7, 0.9)).toBeCloseTo(0.2, 12);
    expect(timeSinceToeOffS(10.0, 10.7, 0.7)).toBe(0);
    expect(timeSinceToeOffS(10.0, 10.7, 0.3)).toBeNull();
  });

  it("cuts the recorded swing from the log's time base", () => {
    const t = [0, 1, 2, 3, 4, 5];
    expect(recordedWindow(t, [0, 10, 20, 30, 40, 50], 1.5, 4)).toEqual([{ x: 0.5, y: 20 }, { x: 1.5, y: 30 }, { x: 2.5, y: 40 }]);
    expect(recordedWindow(t, [0, 10, 20, 30, 40, 50], 6, 7)).toEqual([]);
  });

  it("averages each swing phase over the predicted strides, recorded over the same strides", () => {
    const stride = (index: number, flexion: number, extension: number) => ({ index,
      phases: { swing_flexion: { electrical_j: flexion }, swing_extension: { electrical_j: extension } } });
    const prediction = { strides: [stride(2, -1, -3), stride(5, -2, -5)] } as unknown as Prediction;
    const recorded = new Map([[2, { swing_flexion: { electrical_j: -0.5 }, swing_extension: { electrical_j: -1 } }],
      [7, { swing_flexion: { electrical_j: -100 }, swing_extension: { electrical_j: -100 } }]]);
    expect(phaseElectricalMeans(prediction, recorded)).toEqual({
      swing_flexion: { predicted: -1.5, recorded: -0.5 }, swing_extension: { predicted: -4, recorded: -1 } });
  });
});

describe("the tuning route", () => {
  it("round-trips a patient's tuning URL", () => {
    expect(tuningUrl("p 1", "t2")).toBe("/patients/p%201/tuning?trial=t2");
    expect(parseRoute("/patients/p%201/tuning", "?trial=t2")).toEqual({ page: "tuning", patientId: "p 1", search: "?trial=t2" });
    expect(parseRoute("/patients/p1/tuning/")).toEqual({ page: "tuning", patientId: "p1", search: "" });
    expect(parseRoute("/patients/p1")).toEqual({ page: "not_found", path: "/patients/p1" });
  });
});
