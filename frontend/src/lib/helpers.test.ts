import { describe, expect, it } from "vitest";
import { api, toProblem, isUnsafe } from "../api/client";
import type { StrideRecord, TrialAnalysisSummary } from "../api/types";
import { needsRefresh } from "../pages/trials";
import { bytes, describeError, exactValue, fixed, meanSd, radToDeg } from "./format";
import { isTerminal, progressPercent } from "./jobs";
import { loginUrl, parseRoute, safeNext } from "./route";
import { percentOfStride, phaseStack, pickEvenly, speedSeries, summaryRows } from "./strides";
import { uploadFraction } from "./upload";

const phase = (e: number, j: number) => ({ duration_s: 0.1, joint_mech_j: j, motor_mech_j: 0, electrical_j: e, battery_j: 0 });

function stride(index: number, electrical: number[]): StrideRecord {
  return {
    index, t_start_s: index, t_end_s: index + 1.2, duration_s: 1.2, swing_duration_s: 0.45, walking_speed_m_s: 1,
    peak_flexion_rad: 1, terminal_swing_velocity_rad_s: 0, controller: "baseline", joint_mech_j: -5, motor_mech_j: -4,
    electrical_j: electrical.reduce((a, b) => a + b, 0), battery_j: 1, clutch_j: 0.5, embedded_j: 1.4,
    regen_efficiency: 0.3, reverse_drive_efficiency: 0.8, motor_efficiency: 0.4, flags: [],
    phases: {
      stance_support: phase(electrical[0] ?? 0, -0),
      stance_flexion: phase(electrical[1] ?? 0, -1),
      swing_flexion: phase(electrical[2] ?? 0, -2),
      swing_extension: phase(electrical[3] ?? 0, -3),
    },
  };
}

const group = (n: number, e: number | null, sd: number | null) => ({ n, mean: { electrical_j: e }, sd: { electrical_j: sd } });
const summary: TrialAnalysisSummary = {
  bin_width_m_s: 0.1, n_strides: 10, n_included: 9, n_excluded: 1, excluded_by_flag: { partial: 1 },
  controllers: {
    baseline: { overall: group(6, -2, 0.1), speed_bins: { "1.2": group(3, -3, 0.1), "0.8": group(3, -1, null) } },
    optimized_swing: { overall: group(3, -4, 0.2), speed_bins: { "1.0": group(3, null, null) } },
  },
};

describe("format", () => {
  it("converts radians to degrees", () => expect(radToDeg(Math.PI / 2)).toBeCloseTo(90, 12));
  it("formats fixed decimals and missing values", () => {
    expect(fixed(1.23456, 2)).toBe("1.23");
    expect(fixed(-0.0001, 2)).toBe("0.00");
    expect(fixed(null, 2)).toBe("–");
    expect(fixed(Number.NaN, 2)).toBe("–");
  });
  it("formats mean ± sd", () => {
    expect(meanSd(2, 0.25, 2)).toBe("2.00 ± 0.25");
    expect(meanSd(2, null, 1)).toBe("2.0");
    expect(meanSd(null, 1, 1)).toBe("–");
  });
  it("keeps the exact JSON value for data attributes", () => {
    const value = 0.1 + 0.2;
    expect(Number(exactValue(value))).toBe(value);
    expect(exactValue(null)).toBe("");
  });
  it("describes stored error records", () => {
    expect(describeError({ code: "no_state_channel", detail: "no /prosthesis/state channel" })).toBe("no /prosthesis/state channel (no_state_channel)");
    expect(describeError(null, "cancelled")).toBe("cancelled");
    expect(describeError({ reason: 3 })).toBe('{"reason":3}');
  });
  it("formats sizes", () => {
    expect(bytes(512)).toBe("512 B");
    expect(bytes(1536)).toBe("1.5 KiB");
    expect(bytes(3 * 1024 ** 3)).toBe("3.0 GiB");
  });
});

describe("routes", () => {
  it("maps URLs to pages", () => {
    expect(parseRoute("/")).toEqual({ page: "trials" });
    expect(parseRoute("/trials/")).toEqual({ page: "trials" });
    expect(parseRoute("/trials/42")).toEqual({ page: "trial", id: "42" });
    expect(parseRoute("/login", "?next=%2Ftrials%2F7")).toEqual({ page: "login", next: "/trials/7" });
    expect(parseRoute("/fidelity/")).toEqual({ page: "fidelity" });
    expect(parseRoute("/optimal", "?horizon_s=2")).toEqual({ page: "optimal", search: "?horizon_s=2" });
    expect(parseRoute("/nope")).toEqual({ page: "not_found", path: "/nope" });
  });
  it("never redirects off site after login", () => {
    expect(safeNext("//evil.example/x")).toBe("/trials");
    expect(safeNext("https://evil.example")).toBe("/trials");
    expect(safeNext("/login?next=/x")).toBe("/trials");
    expect(safeNext("/trials/3")).toBe("/trials/3");
    expect(loginUrl("/trials/3")).toBe("/login?next=%2Ftrials%2F3");
    expect(loginUrl("/trials")).toBe("/login");
  });
});

describe("strides", () => {
  it("stacks per-phase energies per stride", () => {
    const stack = phaseStack([stride(0, [1, 2, -3, -4]), stride(1, [0.5, 0, 0, -1])], "electrical_j");
    expect(stack.stride_labels).toEqual(["0", "1"]);
    expect(stack.series.map((s) => s.phase)).toEqual(["stance_support", "stance_flexion", "swing_flexion", "swing_extension"]);
    expect(stack.series[2]?.values_j).toEqual([-3, 0]);
    expect(phaseStack([stride(0, [1, 2, 3, 4])], "joint_mech_j").series[3]?.values_j).toEqual([-3]);
  });
  it("maps time to percent of stride", () => {
    expect(percentOfStride([2, 2.6, 3.2], 2, 3.2)).toEqual([0, 50, 100]);
    expect(percentOfStride([1], 1, 1).every(Number.isNaN)).toBe(true);
  });
  it("picks strides evenly with both ends", () => {
    expect(pickEvenly([0, 1, 2, 3, 4, 5, 6, 7, 8], 3)).toEqual([0, 4, 8]);
    expect(pickEvenly([1, 2], 5)).toEqual([1, 2]);
  });
  it("flattens the summary into sorted rows", () => {
    const rows = summaryRows(summary).map((r) => `${r.controller}/${r.speed_bin}/${r.group.n}`);
    expect(rows).toEqual(["baseline/0.8/3", "baseline/1.2/3", "baseline/all/6", "optimized_swing/1.0/3", "optimized_swing/all/3"]);
    expect(summaryRows(null)).toEqual([]);
  });
  it("builds per-speed series, skipping bins without a value", () => {
    const series = speedSeries(summary, "electrical_j");
    expect(series.get("baseline")?.map((p) => [p.speed_m_s, p.mean, p.sd])).toEqual([[0.8, -1, null], [1.2, -3, 0.1]]);
    expect(series.get("optimized_swing")).toEqual([]);
  });
});

describe("jobs, uploads, client", () => {
  it("clamps progress and knows terminal states", () => {
    expect(progressPercent({ state: "running", progress: 140 })).toBe(100);
    expect(progressPercent({ state: "running", progress: -3 })).toBe(0);
    expect(progressPercent({ state: "succeeded", progress: 20 })).toBe(100);
    expect(isTerminal({ state: "cancelled" })).toBe(true);
    expect(isTerminal({ state: "running" })).toBe(false);
  });
  it("computes the upload fraction", () => {
    expect(uploadFraction(50, 200, true)).toBe(0.25);
    expect(uploadFraction(50, 0, false)).toBeNull();
    expect(uploadFraction(300, 200, true)).toBe(1);
  });
  it("reads problem bodies of every kind", () => {
    const problem = toProblem(422, "Unprocessable", JSON.stringify({ type: "about:blank", title: "Unreadable trial log", status: 422, detail: "truncated at byte 9", code: "truncated" }));
    expect(problem.detail).toBe("truncated at byte 9");
    expect(problem.code).toBe("truncated");
    expect(toProblem(401, "Unauthorized", JSON.stringify({ detail: "Not authenticated" })).title).toBe("Unauthorized");
    expect(toProblem(502, "Bad Gateway", "upstream down").detail).toBe("upstream down");
    expect(toProblem(500, "Internal Server Error", "").detail).toBe("HTTP 500 Internal Server Error");
  });
  it("sends the CSRF header only on unsafe methods", () => {
    expect(isUnsafe("post")).toBe(true);
    expect(isUnsafe("GET")).toBe(false);
  });
  it("builds the timeseries query", () => {
    const query = { t0: 1.5, t1: 2.75, max_points: 300, fields: ["a", "b"].join(",") };
    expect(api.url("/api/trials/{trial_id}/timeseries", { path: { trial_id: "5" }, query })).toBe(
      "/api/trials/5/timeseries?t0=1.5&t1=2.75&max_points=300&fields=a%2Cb");
  });
  it("refreshes the list while anything is being analysed", () => {
    const base = { id: "1", filename: "a", uploaded_at: "", patient_id: null, device_id: null, n_strides: null, job_id: "1" };
    expect(needsRefresh([{ ...base, status: "analyzed" }, { ...base, status: "queued" }])).toBe(true);
    expect(needsRefresh([{ ...base, status: "analyzed" }, { ...base, status: "failed" }])).toBe(false);
  });
});
