import { describe, expect, it } from "vitest";
import { FIELDS, type FieldMeta } from "../api/fields";
import { DRIVE_FIELDS } from "./drive-fields";
import { ENERGY_LABELS, PHASE_LABELS, PHASES } from "./strides";
import { DRIVE_UNITS, fieldLabel, fieldTitle, rangeText, shownUnit, toShown, TRIAL_UNITS } from "./units";

describe("field labels from the schema's metadata", () => {
  it("labels with symbol and shown unit, counts without a unit", () => {
    const k = FIELDS.PwmDriveParams.torque_constant_nm_per_a;
    expect(fieldLabel(k, DRIVE_UNITS, { symbol: true })).toBe("k torque constant [mN·m/A]");
    expect(fieldLabel(k, {})).toBe("torque constant [N·m/A]");
    expect(fieldLabel(FIELDS.TableResolutionIn.n_current, {})).toBe("current rows");
    expect(fieldLabel(FIELDS.StrideRecord.regen_efficiency, TRIAL_UNITS)).toBe("regeneration efficiency [–]");
  });
  it("converts SI values to the shown unit", () => {
    expect(toShown(45e3, shownUnit(FIELDS.PwmDriveParams.pwm_frequency_hz, DRIVE_UNITS))).toBe(45);
    expect(toShown(Math.PI / 2, shownUnit(FIELDS.StrideRecord.peak_flexion_rad, TRIAL_UNITS))).toBeCloseTo(90, 12);
    expect(toShown(null, shownUnit(FIELDS.StrideRecord.peak_flexion_rad, TRIAL_UNITS))).toBeNull();
  });
  it("states the allowed range in the shown unit", () => {
    expect(rangeText(FIELDS.PwmDriveParams.inductance_h, DRIVE_UNITS)).toBe("0.1–1000000 µH");
    expect(rangeText(FIELDS.LegParams.com_distance_m, {})).toBe("(0–1 m");
    expect(fieldTitle(FIELDS.MetricsIn.omega_design_rad_s, {})).toBe("ω_D, design speed [rad/s]; allowed: 0.01–100000 rad/s");
  });
  it("builds the drive form from every PwmDriveParams number, design choices first", () => {
    const keys = DRIVE_FIELDS.map((field) => field.key);
    const schema = Object.keys(FIELDS.PwmDriveParams).filter((key) => key !== "schema_version");
    expect([...keys].sort()).toEqual([...schema].sort());
    expect(keys.slice(0, 2)).toEqual(["supply_voltage_v", "pwm_frequency_hz"]);
    const inductance = DRIVE_FIELDS.find((field) => field.key === "inductance_h");
    expect(inductance).toMatchObject({ symbol: "L", label: "winding inductance", unit: "µH", exponent: -6 });
  });
  it("names the phases and energy columns as the schema does", () => {
    expect(PHASES).toEqual(["stance_support", "stance_flexion", "swing_flexion", "swing_extension"]);
    expect(PHASE_LABELS.swing_flexion).toBe("swing flexion");
    expect(ENERGY_LABELS.electrical_j).toBe("electrical energy [J]");
  });
  it("gives every controller parameter the label, unit and range a tuning form needs", () => {
    const fields: [string, FieldMeta][] = Object.entries(FIELDS.ControllerParams);
    expect(fields.length).toBe(12);
    for (const [name, meta] of fields) {
      expect(meta.label, name).not.toBe("");
      expect(meta.unit, name).not.toBe("");
      expect(meta.maximum, name).toBeTypeOf("number");
      expect(meta.minimum ?? meta.exclusiveMinimum, name).toBeTypeOf("number");
      expect(meta.default, name).toBeTypeOf("number");
    }
  });
});
