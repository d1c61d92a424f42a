// The drive designer's API shapes, taken from the generated OpenAPI types (never written by hand).

import type { components } from "../api/schema";

type Schemas = components["schemas"];
/** A request body: fields with a server default may be left out (the generator marks them required). */
type Body<T> = Partial<T>;

export type PwmDriveParams = Schemas["PwmDriveParams"];
export type DrivePresets = Schemas["DrivePresetsOut"];
export type DrivePreset = Schemas["DrivePresetOut"];
export type EmulationCase = Schemas["EmulationCaseOut"];
export type ControllerGains = Schemas["ControllerIn"];
export type Scenario = Schemas["ScenarioIn"];
export type Rig = Schemas["RigIn"];

export type SurfaceRequest = Body<Schemas["SurfaceIn"]>;
export type SurfaceResult = Schemas["SurfaceOut"];
export type DampingSurface = Schemas["DampingSurfaceOut"];
export type TorqueVelocity = Schemas["TorqueVelocityOut"];

export type MetricsRequest = Body<Schemas["MetricsIn"]>;
export type MetricsResult = Schemas["MetricsOut"];
export type MetricSweep = Schemas["MetricSweepOut"];

export type EmulationRequest = Body<Schemas["EmulationIn"]>;
export type EmulationResult = Schemas["EmulationOut"];
export type EmulationRun = Schemas["EmulationRunOut"];
export type EmulationTrace = Schemas["EmulationTraceOut"];
export type EmulationSummary = Schemas["EmulationSummaryOut"];
export type RootLocus = Schemas["RootLocusOut"];

export type LookupRequest = Body<Schemas["LookupTableIn"]>;
export type LookupTable = Schemas["LookupTableOut"];
export type TableResolution = Schemas["TableResolutionIn"];
export type ErrorReport = Schemas["ErrorReportOut"];

export type LookupFormat = "json" | "c";
