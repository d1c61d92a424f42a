import { describe, expect, it } from "vitest";
import type { Comparison, ComparisonGroup, StrideRecord } from "../api/types";
import {
  batterySplit, choiceSearch, comparedField, comparisonReplay, differencesCsv, fileSafe, groupStatsCsv, includedStrides, noReplayText,
  parseChoice, pValue, replayCaption, requestBody, speedPoints, speedText, strideValue, toCsv, trendLine, type ComparisonChoice,
} from "./comparison";

const phase = (e: number) => ({ duration_s: 0.1, joint_mech_j: -1, motor_mech_j: -0.5, electrical_j: e, battery_j: 0 });

function stride(index: number, speed: number, electrical: number, efficiency: number | null = 0.3): StrideRecord {
  return {
    index, t_start_s: index, t_end_s: index + 1.2, duration_s: 1.2, swing_duration_s: 0.45, walking_speed_m_s: speed,
    peak_flexion_rad: Math.PI / 3, terminal_swing_velocity_rad_s: -2, controller: "baseline", joint_mech_j: -5,
    motor_mech_j: -4, electrical_j: electrical, battery_j: 7, clutch_j: 7.5, embedded_j: 1.5, regen_efficiency: efficiency,
    reverse_drive_efficiency: 0.8, motor_efficiency: 0.4, flags: [],
    phases: { stance_support: phase(0), stance_flexion: phase(-1), swing_flexion: phase(-0.2), swing_extension: phase(electrical + 1.2) },
  };
}

const stats = (mean: number | null, n = 2) => ({ n, mean, sd: n > 1 ? 0.1 : null, ci95: n > 1 ? [mean ?? 0, (mean ?? 0) + 1] : null });

/** A group of trial t1's strides `included`, in the speed bins `bins` (centre [m/s] → t1's strides there). */
function group(included: number[], slope: number | null, bins: [number, number[]][]): ComparisonGroup {
  const fields = { electrical_j: stats(-2), clutch_j: stats(7.5), embedded_j: stats(1.5), battery_j: stats(7) };
  return {
    definition: { controller: "baseline", trials: [{ trial_id: "t1", name: "walk.mcap", included, discarded_after_switch: [3], flagged: [] }] },
    n_selected: included.length + 1, n_discarded_after_switch: 1, n_flagged: 0, excluded_by_flag: {}, n: included.length,
    controllers: ["baseline"], overall: { n: included.length, fields },
    speed_bins: bins.map(([speed_bin_m_s, strides]) => ({ speed_bin_m_s, n: strides.length, fields,
      trials: [{ trial_id: "t1", included: strides }] })),
    trends: { electrical_j: { n: 2, slope, intercept: slope === null ? null : 1, slope_ci95: null } },
  } as ComparisonGroup;
}

const result = {
  groups: { a: group([0, 1], -3, [[0.8, [0]], [1.2, [1]]]), b: group([2], null, [[1, [2]]]) },
  differences: [
    { speed_bin_m_s: null, field: "electrical_j", mean_a: -2, mean_b: -3, mean_diff: -1, ci95: [-1.5, -0.5], welch_p: 0.001, n_a: 2, n_b: 2 },
    { speed_bin_m_s: 0.8, field: "swing_extension.electrical_j", mean_a: -0.5, mean_b: null, mean_diff: null, ci95: null, welch_p: null, n_a: 1, n_b: 0 },
  ],
  average_strides: { time_base: "stride", stride_percent: [0, 50, 100], groups: {} },
  settings: { discard_after_switch: 3, speed_bin_m_s: 0.1, time_base: "stride" },
  fields: {},
} as unknown as Comparison;

describe("the comparison URL", () => {
  const choice: ComparisonChoice = {
    a: { trial_ids: ["t1", "t2"], controller: "baseline" }, b: { trial_ids: ["t1"], controller: null },
    discard_after_switch: 5, speed_bin_m_s: 0.25, time_base: "toe_off",
  };
  it("round-trips through the search string", () => expect(parseChoice(choiceSearch(choice))).toEqual(choice));
  it("needs both groups and falls back to the schema's defaults", () => {
    expect(parseChoice("?a=t1")).toBeNull();
    expect(parseChoice("?a=t1&b=t2&bin=x&base=other")).toEqual({
      a: { trial_ids: ["t1"], controller: null }, b: { trial_ids: ["t2"], controller: null },
      discard_after_switch: 3, speed_bin_m_s: 0.1, time_base: "stride" });
  });
  it("makes the request body", () => expect(requestBody(choice)).toEqual({ a: choice.a, b: choice.b, discard_after_switch: 5,
    speed_bin_m_s: 0.25, time_base: "toe_off" }));
});

describe("fields", () => {
  it("labels stride and phase fields from the schema, angles in degrees", () => {
    expect(comparedField("electrical_j")).toMatchObject({ label: "electrical energy", symbol: "E_E", unit: "J", title: "electrical energy [J]" });
    expect(comparedField("swing_flexion.electrical_j").title).toBe("swing flexion electrical energy [J]");
    expect(comparedField("peak_flexion_rad")).toMatchObject({ unit: "rad", title: "peak flexion [deg]" });
    expect(comparedField("regen_efficiency").title).toBe("regeneration efficiency [–]");
  });
  it("reads stride values, null where undefined", () => {
    expect(strideValue(stride(0, 1, -2), "swing_flexion.electrical_j")).toBe(-0.2);
    expect(strideValue(stride(0, 1, -2, null), "regen_efficiency")).toBeNull();
  });
});

describe("series", () => {
  const strides = new Map([["t1", [stride(0, 0.8, -1.5), stride(1, 1.2, -2.7), stride(2, 1.0, -3), stride(3, 1.0, -9)]]]);
  it("replays one trial in 3D: A's strides there, B's of the same trial as the comparison leg", () => {
    expect(comparisonReplay(result, null)).toEqual({ trial_id: "t1", trial_name: "walk.mcap", strides: [0, 1],
      comparison_strides: [2], speed_bin_m_s: null, left_out: { a: 0, b: 0 } });
    const trial = (trial_id: string, included: number[]) => ({ trial_id, name: `${trial_id}.mcap`, included,
      discarded_after_switch: [], flagged: [] });
    const spread = { ...result, groups: {
      a: { ...result.groups.a, n: 5, definition: { controller: null, trials: [trial("t1", [0, 1, 2]), trial("t2", [4, 5])] } },
      b: { ...result.groups.b, n: 1, definition: { controller: null, trials: [trial("t2", [7])] } },
    } } as Comparison;
    expect(comparisonReplay(spread, null)).toEqual({ trial_id: "t2", trial_name: "t2.mcap", strides: [4, 5],
      comparison_strides: [7], speed_bin_m_s: null, left_out: { a: 3, b: 0 } });
    const apart = { ...spread, groups: { ...spread.groups,
      b: { ...spread.groups.b, definition: { controller: null, trials: [trial("t3", [7])] } } } } as Comparison;
    expect(comparisonReplay(apart, null)).toMatchObject({ trial_id: "t1", strides: [0, 1, 2], comparison_strides: null,
      left_out: { a: 2, b: 1 } });
  });

  it("replays one speed bin: the bin's strides of each group, as the API lists them", () => {
    expect(comparisonReplay(result, 1.2)).toEqual({ trial_id: "t1", trial_name: "walk.mcap", strides: [1],
      comparison_strides: null, speed_bin_m_s: 1.2, left_out: { a: 0, b: 0 } });
    expect(comparisonReplay(result, 1)).toBeNull();  // B's bin only: A has nothing to replay there
    const bin = (speed_bin_m_s: number, trials: [string, number[]][]) => ({ speed_bin_m_s, n: 0, fields: {},
      trials: trials.map(([trial_id, included]) => ({ trial_id, included })) });
    const trial = (trial_id: string, included: number[]) => ({ trial_id, name: `${trial_id}.mcap`, included,
      discarded_after_switch: [], flagged: [] });
    const spread = { ...result, groups: {
      a: { ...result.groups.a, n: 5, definition: { controller: null, trials: [trial("t1", [0, 1, 2]), trial("t2", [4, 5])] },
        speed_bins: [bin(1, [["t1", [0, 1]], ["t2", [4, 5]]]), bin(1.2, [["t1", [2]]])] },
      b: { ...result.groups.b, n: 3, definition: { controller: null, trials: [trial("t1", [6]), trial("t2", [7, 8])] },
        speed_bins: [bin(1, [["t2", [7]]]), bin(1.2, [["t1", [6]], ["t2", [8]]])] },
    } } as Comparison;
    expect(comparisonReplay(spread, null)).toMatchObject({ trial_id: "t2", strides: [4, 5], comparison_strides: [7, 8] });
    expect(comparisonReplay(spread, 1)).toEqual({ trial_id: "t2", trial_name: "t2.mcap", strides: [4, 5],
      comparison_strides: [7], speed_bin_m_s: 1, left_out: { a: 2, b: 0 } });
    expect(comparisonReplay(spread, 1.2)).toEqual({ trial_id: "t1", trial_name: "t1.mcap", strides: [2],
      comparison_strides: [6], speed_bin_m_s: 1.2, left_out: { a: 0, b: 1 } });
  });

  it("says which speed is replayed and what is left out", () => {
    const base = { trial_id: "t1", trial_name: "walk.mcap", strides: [0, 1], comparison_strides: [2] };
    expect(replayCaption({ ...base, speed_bin_m_s: null, left_out: { a: 0, b: 0 } }, 0.1)).toBe(
      ": the average of A's 2 strides of walk.mcap at all speeds, B's 1 as the translucent leg (a replay is of one trial)");
    expect(replayCaption({ ...base, speed_bin_m_s: 1, left_out: { a: 3, b: 1 } }, 0.1)).toBe(
      ": the average of A's 2 strides of walk.mcap at 1.0 m/s, B's 1 as the translucent leg (a replay is of one trial, " +
      "3 of A's strides at 1.0 m/s (in other trials) left out, 1 of B's strides at 1.0 m/s (in other trials) left out)");
    expect(replayCaption({ ...base, comparison_strides: null, speed_bin_m_s: 0.75, left_out: { a: 0, b: 2 } }, 0.25))
      .toContain("B has no strides at 0.75 m/s in that trial, so no comparison leg");
    expect([noReplayText(null, 0.1), noReplayText(1.2, 0.1)]).toEqual(["Group A has no strides to replay.",
      "Group A has no strides at 1.2 m/s to replay."]);
  });

  it("takes a group's included strides by index", () => {
    expect(includedStrides(result.groups.a, strides).map((s) => s.index)).toEqual([0, 1]);
    expect(includedStrides(result.groups.b, strides).map((s) => s.index)).toEqual([2]);
  });
  it("plots shown values against speed and the trend over the speeds' range", () => {
    const points = speedPoints(includedStrides(result.groups.a, strides), "peak_flexion_rad");
    expect(points.map((p) => [p.x, Math.round(p.y * 1e9) / 1e9])).toEqual([[0.8, 60], [1.2, 60]]);
    const energy = speedPoints(includedStrides(result.groups.a, strides), "electrical_j");
    expect(trendLine(result.groups.a, "electrical_j", energy)).toEqual([{ x: 0.8, y: 1 - 3 * 0.8 }, { x: 1.2, y: 1 - 3 * 1.2 }]);
    expect(trendLine(result.groups.b, "electrical_j", energy)).toEqual([]);
  });
  it("splits the battery energy per group and speed bin, bins side by side", () => {
    const bars = batterySplit(result);
    expect(bars.map((bar) => bar.label)).toEqual(["A all speeds", "B all speeds", "A 0.8 m/s", "B 1.0 m/s", "A 1.2 m/s"]);
    expect(bars[0]).toMatchObject({ motor_j: -2, clutch_j: 7.5, embedded_j: 1.5, battery_j: 7, n: 2 });
  });
  it("writes bin centres with the width's decimals", () => {
    expect([speedText(1, 0.1), speedText(0.75, 0.25), speedText(1, 0.5)]).toEqual(["1.0", "0.75", "1.0"]);
  });
});

describe("CSV", () => {
  it("quotes what needs quoting", () => expect(toCsv(["a", "b"], [["x,y", 'say "hi"'], [1.5, null]])).toBe(
    'a,b\r\n"x,y","say ""hi"""\r\n1.5,\r\n'));
  it("writes the differences with the API's numbers", () => {
    const lines = differencesCsv(result).trim().split("\r\n");
    expect(lines[0]).toBe("speed_bin_m_s,field,label,unit,mean_a,mean_b,mean_diff,ci95_low,ci95_high,welch_p,n_a,n_b");
    expect(lines[1]).toBe(",electrical_j,electrical energy,J,-2,-3,-1,-1.5,-0.5,0.001,2,2");
    expect(lines[2]).toBe("0.8,swing_extension.electrical_j,swing extension electrical energy,J,-0.5,,,,,,1,0");
  });
  it("writes every group's statistics", () => {
    const lines = groupStatsCsv(result).trim().split("\r\n");
    expect(lines.length).toBe(1 + (3 + 2) * 4);
    expect(lines[1]).toBe("A,,electrical_j,electrical energy,J,2,-2,0.1,-2,-1");
  });
  it("formats p-values and file names", () => {
    expect([pValue(0.0123), pValue(2.5e-7), pValue(null)]).toEqual(["0.0123", "2.5e-7", "–"]);
    expect(fileSafe("optimized swing/stance")).toBe("optimized_swing_stance");
  });
});

describe("the route", () => {
  it("routes /compare with its search", async () => {
    const { parseRoute } = await import("./route");
    expect(parseRoute("/compare", "?a=t1&b=t2")).toEqual({ page: "compare", search: "?a=t1&b=t2" });
  });
});
