import { afterEach, describe, expect, it, vi } from "vitest";
import { optionValue } from "../pages/drive-section";
import { debounce, Latest } from "./debounce";
import { curveRows, locusPoints, logTickLabel, nearestIndex, regimeLabelPositions, sig, torqueLimit, vline, xy } from "./drive-data";
import {
  applyOverrides,
  dispositionFilename,
  driveQuery,
  effectiveOverrides,
  fromDisplay,
  parseDriveQuery,
  problemFields,
  toDisplay,
} from "./drive-fields";
import type { DampingSurface, PwmDriveParams, TorqueVelocity } from "./drive-types";
import { cellEdges, extent, linearMap, niceCeil, niceTicks, siScale, viridis } from "./plot-scale";
import { parseRoute } from "./route";

const TABLE_4_1: PwmDriveParams = {
  schema_version: 1, name: "table4.1", winding_resistance_ohm: 0.527, torque_constant_nm_per_a: 0.014,
  inductance_h: 0.0503e-3, supply_voltage_v: 16, supply_resistance_ohm: 0.1, switch_on_resistance_ohm: 8.1e-3,
  diode_forward_voltage_v: 0.65, diode_resistance_ohm: 18.2e-3, pwm_frequency_hz: 45e3, gear_ratio: 72.1,
};
const PRESETS = ["table3.2", "table4.1"];

describe("drive form values", () => {
  it("shows SI values in display units without rounding noise", () => {
    expect(toDisplay(28.3e-6, -6)).toBe("28.3");
    expect(toDisplay(0.0105, -3)).toBe("10.5");
    expect(toDisplay(45e3, 3)).toBe("45");
    expect(toDisplay(Number.NaN, 0)).toBe("");
  });
  it("reads typed values back exactly", () => {
    expect(fromDisplay("28.3", -6)).toBe(0.0000283);
    expect(fromDisplay(" 10.5 ", -3)).toBe(0.0105);
    expect(fromDisplay("45", 3)).toBe(45000);
    expect(fromDisplay("1e3", 3)).toBe(1e6);
    expect(fromDisplay("-1", 0)).toBe(-1);
    expect(fromDisplay("", 0)).toBeNull();
    expect(fromDisplay("fast", 0)).toBeNull();
  });
  it("round-trips display and SI for every preset value", () => {
    for (const value of [0.527, 0.014, 0.0503e-3, 16, 8.1e-3, 18.2e-3, 45e3, 72.1]) {
      for (const exponent of [-6, -3, 0, 3]) expect(fromDisplay(toDisplay(value, exponent), exponent)).toBe(value);
    }
  });
  it("applies overrides and names a modified set", () => {
    expect(applyOverrides(TABLE_4_1, "table4.1", {})).toEqual(TABLE_4_1);
    const changed = applyOverrides(TABLE_4_1, "table4.1", { supply_voltage_v: 20, inductance_h: null });
    expect(changed.supply_voltage_v).toBe(20);
    expect(changed.inductance_h).toBeNull();
    expect(changed.name).toBe("table4.1-custom");
    expect(effectiveOverrides(TABLE_4_1, { supply_voltage_v: 16, gear_ratio: 50 })).toEqual({ gear_ratio: 50 });
  });
});

describe("drive URL", () => {
  it("reads the preset and SI overrides", () => {
    expect(parseDriveQuery("?preset=table4.1&supply_voltage_v=20", PRESETS)).toEqual({ preset: "table4.1", overrides: { supply_voltage_v: 20 } });
    expect(parseDriveQuery("", PRESETS)).toEqual({ preset: "table3.2", overrides: {} });
    expect(parseDriveQuery("?preset=nope&colour=red&gear_ratio=abc&name=x", PRESETS)).toEqual({ preset: "table3.2", overrides: {} });
  });
  it("writes the preset first and overrides in form order, exactly", () => {
    const query = { preset: "table4.1", overrides: { inductance_h: 2.83e-5, supply_voltage_v: 0.1 + 0.2 } };
    const text = driveQuery(query);
    expect(text).toBe("?preset=table4.1&supply_voltage_v=0.30000000000000004&inductance_h=0.0000283");
    expect(parseDriveQuery(text, PRESETS)).toEqual(query);
    expect(driveQuery({ preset: "table3.2", overrides: { gear_ratio: null } })).toBe("?preset=table3.2");
  });
  it("routes /drive with its query", () => {
    expect(parseRoute("/drive", "?preset=table4.1")).toEqual({ page: "drive", search: "?preset=table4.1" });
    expect(parseRoute("/drive/")).toEqual({ page: "drive", search: "" });
  });
});

describe("server problems and downloads", () => {
  it("finds the fields a problem names", () => {
    expect(problemFields({ errors: [{ field: "drive.inductance_h", message: "x" }, { field: "" }] })).toEqual(["drive.inductance_h"]);
    expect(problemFields({ field: "scenario.step_time_s" })).toEqual(["scenario.step_time_s"]);
    expect(problemFields({ detail: "no field" })).toEqual([]);
  });
  it("takes the download name from Content-Disposition", () => {
    expect(dispositionFilename('attachment; filename="regenlab-feedforward-table4.1.h"', "x")).toBe("regenlab-feedforward-table4.1.h");
    expect(dispositionFilename("attachment; filename=plain.json", "x")).toBe("plain.json");
    expect(dispositionFilename(null, "fallback.json")).toBe("fallback.json");
  });
  it("keeps option text the server should name", () => {
    expect(optionValue(" 2.5 ")).toBe(2.5);
    expect(optionValue("")).toBeNull();
    expect(optionValue("soon")).toBe("soon");
  });
});

describe("plot scales", () => {
  it("picks round ticks", () => {
    expect(niceTicks(0, 1, 5)).toEqual([0, 0.2, 0.4, 0.6, 0.8, 1]);
    expect(niceTicks(0, 3012, 6)).toEqual([0, 500, 1000, 1500, 2000, 2500, 3000]);
    expect(niceTicks(-0.3, 0.3, 3)).toEqual([-0.2, 0, 0.2]);
    expect(niceTicks(2, 2)).toEqual([2]);
  });
  it("rounds axis limits up to round numbers", () => {
    expect(niceCeil(42.2)).toBe(50);
    expect(niceCeil(2.1)).toBe(2.5);
    expect(niceCeil(0.3)).toBe(0.5);
    expect(niceCeil(100)).toBe(100);
    expect(niceCeil(0)).toBe(0);
  });
  it("labels log-axis ticks at 1, 2 and 5 per decade", () => {
    expect([50, 60, 100, 200, 300, 500, 1000, 2000, 20000, 200000, 3e6].map(logTickLabel))
      .toEqual(["50", "", "100", "200", "", "500", "1k", "2k", "20k", "200k", ""]);
  });
  it("chooses an SI prefix", () => {
    expect(siScale(3.4e-4)).toEqual({ factor: 1e6, prefix: "µ" });
    expect(siScale(3.4e-3)).toEqual({ factor: 1e3, prefix: "m" });
    expect(siScale(1.93)).toEqual({ factor: 1, prefix: "" });
    expect(siScale(0)).toEqual({ factor: 1, prefix: "" });
  });
  it("maps values to viridis, clamped", () => {
    expect(viridis(0)).toEqual([68, 1, 84]);
    expect(viridis(1)).toEqual([253, 231, 37]);
    expect(viridis(2)).toEqual(viridis(1));
    expect(viridis(Number.NaN)).toEqual(viridis(0));
  });
  it("finds cell edges, extents and linear maps", () => {
    expect(cellEdges([0, 1, 2])).toEqual([-0.5, 0.5, 1.5, 2.5]);
    expect(cellEdges([5])).toEqual([4.5, 5.5]);
    expect(extent([[3, Number.NaN, -1], [7]])).toEqual([-1, 7]);
    expect(extent([])).toEqual([0, 1]);
    expect(linearMap(0, 10, 100, 0)(2.5)).toBe(75);
  });
});

describe("drive plot data", () => {
  it("pairs values, skipping missing ones", () => {
    expect(xy([0, 1, 2, 3], [1, Number.NaN, 3, 4], 2)).toEqual([{ x: 0, y: 2 }, { x: 2, y: 6 }, { x: 3, y: 8 }]);
    expect(vline(2, -1, 1)).toEqual([{ x: 2, y: -1 }, { x: 2, y: 1 }]);
    expect(nearestIndex([0, 10, 20], 14)).toBe(1);
  });
  it("picks z-vs-u curves at fractions of ω_MAX inside the grid", () => {
    const omega = Array.from({ length: 126 }, (_, k) => k * 10);
    expect(curveRows(omega, 1000).map((row) => omega[row])).toEqual([200, 400, 600, 800, 1000, 1200]);
    expect(curveRows(omega, 2000).map((row) => omega[row])).toEqual([400, 800, 1200]);
  });
  it("places the regime names either side of the boundary", () => {
    const surface = { boundary_omega_rad_s: [0, 300, 600, 900], boundary_duty: [0.9, 0.6, 0.3, 0], max_speed_rad_s: 900 } as DampingSurface;
    expect(regimeLabelPositions(surface)).toEqual({ discontinuous: { x: 0.3, y: 300 }, continuous: { x: 0.8, y: 300 } });
  });
  it("splits the root locus at B_crit", () => {
    const locus = { damping_nms_rad: [0, 1, 2], pole_real_per_s: [[-1, -2], [0.5, -2], [1, -3]],
      pole_imag_rad_s: [[0, 0], [3, 0], [4, 0]], max_real_part_per_s: [-1, 0.5, 1] };
    const points = locusPoints(locus, 1);
    expect(points.stable).toEqual([{ x: -1, y: 0 }, { x: -2, y: 0 }]);
    expect(points.unstable).toHaveLength(4);
    expect(locusPoints(locus, null).unstable).toEqual([]);
  });
  it("bounds the torque axis by the band", () => {
    const region = { open_torque_nm: [0, -1], shorted_torque_nm: [3, -4], contour_torque_nm: [[2, -2]] } as TorqueVelocity;
    expect(torqueLimit(region)).toBe(4);
  });
  it("formats significant digits", () => {
    expect(sig(1235.7142857, 4)).toBe("1236");
    expect(sig(0.000367, 3)).toBe("3.67e-4");
    expect(sig(null)).toBe("–");
    expect(sig(0)).toBe("0");
  });
});

describe("re-query timing", () => {
  afterEach(() => vi.useRealTimers());
  it("debounces to one call after the last", () => {
    vi.useFakeTimers();
    const fn = vi.fn();
    const call = debounce(fn, 400);
    call();
    vi.advanceTimersByTime(300);
    call();
    vi.advanceTimersByTime(399);
    expect(fn).not.toHaveBeenCalled();
    vi.advanceTimersByTime(1);
    expect(fn).toHaveBeenCalledTimes(1);
    call();
    call.cancel();
    vi.advanceTimersByTime(1000);
    expect(fn).toHaveBeenCalledTimes(1);
  });
  it("keeps only the newest ticket current", () => {
    const latest = new Latest();
    const first = latest.next();
    const second = latest.next();
    expect(latest.isCurrent(first)).toBe(false);
    expect(latest.isCurrent(second)).toBe(true);
    latest.invalidate();
    expect(latest.isCurrent(second)).toBe(false);
  });
});
