import { describe, expect, it } from "vitest";
import { defaultDesign, DESIGN_FIELDS, poseAt, type MechanismGeometry } from "./actuator";
import { parseRoute } from "./route";

const GEOMETRY: MechanismGeometry = {
  knee_angle_rad: [0, 0.5, 1.0],
  crank_angle_rad: [1.97, 1.47, 0.97],
  screw_length_m: [0.27, 0.26, null],
  feasible: [true, true, false],
  thigh_mount_m: [[0, 0.25], [0, 0.25], [0, 0.25]],
  offset_end_m: [[0, 0.25], [0, 0.25], null],
  crank_end_m: [[-0.05, -0.02], [-0.04, 0.01], [-0.02, 0.05]],
};

describe("actuator designer", () => {
  it("starts from Table IV, the schema's defaults, in the schema's field order", () => {
    expect(DESIGN_FIELDS.map((field) => field.key)).toEqual(["capacitance_f", "spring_nm_rad", "a_m", "d_m", "gamma_rad",
      "phi_l_rad", "lead_mm_per_rev", "charge0_c"]);
    expect(defaultDesign()).toEqual({ capacitance_f: 221.54, spring_nm_rad: 47.64, a_m: 0.055, d_m: 0.25, gamma_rad: 1.32,
      phi_l_rad: 1.17, lead_mm_per_rev: 5.08, charge0_c: 6726 });
  });

  it("places the mechanism at a sample, clamped into range, the shank turned back by the knee angle", () => {
    const middle = poseAt(GEOMETRY, 1);
    expect(middle.crank_end).toEqual([-0.04, 0.01]);
    expect(middle.shank_direction[0]).toBeCloseTo(-Math.sin(0.5), 15);
    expect(middle.shank_direction[1]).toBeCloseTo(-Math.cos(0.5), 15);
    const last = poseAt(GEOMETRY, 7);
    expect(last.knee_angle_rad).toBe(1.0);
    expect(last.feasible).toBe(false);
    expect(last.offset_end).toBeNull();
    expect(poseAt(GEOMETRY, -3).knee_angle_rad).toBe(0);
  });

  it("has its route", () => {
    expect(parseRoute("/actuator")).toEqual({ page: "actuator" });
    expect(parseRoute("/actuator/")).toEqual({ page: "actuator" });
  });
});
