import { describe, expect, it } from "vitest";
import { figureUnit, scalePositions, shownValue, targetText } from "./fidelity";

const band = (low: number | null, high: number | null) => ({ value: null, tolerance: null, low, high });

describe("fidelity figures as shown", () => {
  it("shows angles in degrees and other units as they are", () => {
    const deg = figureUnit({ unit: "rad" });
    expect(deg.unit).toBe("deg");
    expect(shownValue(Math.PI / 3, deg)).toBe("60.0");
    expect(targetText(band((55 * Math.PI) / 180, (70 * Math.PI) / 180), deg)).toBe("55.0–70.0");
    expect(figureUnit({ unit: "rad/s" }).unit).toBe("deg/s");
    const joules = figureUnit({ unit: "J" });
    expect(shownValue(1.23456, joules)).toBe("1.235");
    expect(targetText({ value: 1.93, tolerance: 0.005, low: 1.925, high: 1.935 }, figureUnit({ unit: "N·m·s/rad" })))
      .toBe("1.930 ± 0.005");
    expect(targetText(band(0.04, null), figureUnit({ unit: "1" }))).toBe("≥ 0.040");
    expect(targetText(band(null, 0.0873), deg)).toBe("≤ 5.0");
    expect(shownValue(null, joules)).toBe("–");
  });

  it("places the value and the band on one scale with a margin", () => {
    const inside = scalePositions({ dissertation: band(0.28, 0.42), regenlab: 0.35 });
    expect(inside.bandStart).toBeCloseTo(0.25 / 1.5);
    expect(inside.bandEnd).toBeCloseTo(1.25 / 1.5);
    expect(inside.value).toBeCloseTo(0.75 / 1.5);
    const outside = scalePositions({ dissertation: band(0.28, 0.42), regenlab: 0.91 });
    expect(outside.value).toBeGreaterThan(outside.bandEnd);
    const open = scalePositions({ dissertation: band(0.04, null), regenlab: 0.08 });
    expect(open.bandEnd).toBe(1);
    expect(open.value).toBeGreaterThan(open.bandStart);
    expect(scalePositions({ dissertation: band(null, 1), regenlab: null }).value).toBeNull();
  });
});
