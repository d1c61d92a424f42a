// The actuator designer's pure parts: the design's fields as the API schema describes them, the
// request the form makes, and the mechanism of Fig 2 placed for drawing at one sampled knee angle.

import { FIELDS, type FieldMeta } from "../api/fields";
import type { components } from "../api/schema";

type Schemas = components["schemas"];
export type CrankSliderDesign = Schemas["CrankSliderDesign-Output"];
export type ActuatorEvaluateIn = Schemas["ActuatorEvaluateIn"];
export type ActuatorEvaluation = Schemas["ActuatorEvaluateOut"];
export type MechanismGeometry = Schemas["MechanismGeometryOut"];
export type ActuatorOptimization = Schemas["ActuatorOptimizationOut"];
export type ActuatorOptimizeParams = Schemas["ActuatorOptimizeParams-Input"];
export type ActuatorModelName = NonNullable<ActuatorEvaluateIn["model"]>;
export type Cadence = NonNullable<ActuatorEvaluateIn["cadence"]>;

export const ACTUATOR_MODELS: readonly { id: ActuatorModelName; label: string }[] = [
  { id: "basic", label: "basic (W4)–(W6)" },
  { id: "coulomb", label: "Coulomb friction (W7)–(W9)" },
  { id: "efficiency", label: "efficiency friction (W10)–(W12)" },
];
export const CADENCES: readonly Cadence[] = ["slow", "natural", "fast"];

export type DesignField = keyof CrankSliderDesign & keyof typeof FIELDS.CrankSliderDesign;

/** Every design variable of Table II in the schema's order, with its label, symbol, unit and range. */
export const DESIGN_FIELDS: readonly { key: DesignField; meta: FieldMeta }[] =
  (Object.keys(FIELDS.CrankSliderDesign) as DesignField[]).map((key) => ({ key, meta: FIELDS.CrankSliderDesign[key] }));

/** Table IV, the schema's defaults. */
export function defaultDesign(): CrankSliderDesign {
  const design: Record<string, number> = {};
  for (const { key, meta } of DESIGN_FIELDS) design[key] = Number(meta.default);
  return design as unknown as CrankSliderDesign;
}

/** Energy elements of the breakdown in the order of the paper's Figs 5–6, with their labels. */
export const ENERGY_ELEMENTS: readonly { key: string; label: string }[] = [
  { key: "human_j", label: "human input" },
  { key: "spring_j", label: "spring" },
  { key: "inertia_j", label: "inertia" },
  { key: "resistance_j", label: "motor resistance" },
  { key: "friction_j", label: "friction" },
  { key: "capacitor_j", label: "capacitor" },
];

export type Point = readonly [number, number];

export interface MechanismPose {
  knee_angle_rad: number;
  feasible: boolean;
  /** points [m], x forward, y up, knee at the origin */
  knee: Point;
  thigh_mount: Point;
  offset_end: Point | null;
  crank_end: Point;
  /** the shank's direction from the knee: flexion turns it backwards from straight down */
  shank_direction: Point;
}

/** The mechanism at sample `index` of the API's geometry (clamped into range). */
export function poseAt(geometry: MechanismGeometry, index: number): MechanismPose {
  const i = Math.min(Math.max(Math.round(index), 0), geometry.knee_angle_rad.length - 1);
  const knee = geometry.knee_angle_rad[i] ?? 0;
  const point = (value: readonly number[] | null | undefined): Point | null =>
    value ? [value[0] ?? Number.NaN, value[1] ?? Number.NaN] : null;
  return {
    knee_angle_rad: knee,
    feasible: geometry.feasible[i] ?? false,
    knee: [0, 0],
    thigh_mount: point(geometry.thigh_mount_m[i]) ?? [0, 0],
    offset_end: point(geometry.offset_end_m[i]),
    crank_end: point(geometry.crank_end_m[i]) ?? [0, 0],
    shank_direction: [-Math.sin(knee), -Math.cos(knee)],
  };
}
