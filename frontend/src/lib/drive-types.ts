// The drive designer's API shapes, taken from the generated OpenAPI types (never written by hand).
// Where a model is both sent and answered, the API has two schemas: `-Input` (fields with a
// server default may be left out) and `-Output` (every field present).

import type { components } from "../api/schema";

type Schemas = components["schemas"];

/** A parameter set as the server answers it (presets, the table's `params`): every field present. */
export type PwmDriveParams = Schemas["PwmDriveParams-Output"];
export type DrivePresets = Schemas["DrivePresetsOut"];
export type DrivePreset = Schemas["DrivePresetOut"];
export type EmulationCase = Schemas["EmulationCaseOut"];
export type ControllerGains = Schemas["ControllerIn-Output"];
export type Scenario = Schemas["ScenarioIn-Output"];
export type ScenarioRequest = Schemas["ScenarioIn-Input"];
export type Rig = Schemas["RigIn-Output"];

export type SurfaceRequest = Schemas["SurfaceIn"];
export type SurfaceResult = Schemas["SurfaceOut"];
export type DampingSurface = Schemas["DampingSurfaceOut"];
export type TorqueVelocity = Schemas["TorqueVelocityOut"];

export type MetricsRequest = Schemas["MetricsIn"];
export type MetricsResult = Schemas["MetricsOut"];
export type MetricSweep = Schemas["MetricSweepOut"];

export type EmulationRequest = Schemas["EmulationIn"];
export type EmulationResult = Schemas["EmulationOut"];
export type EmulationRun = Schemas["EmulationRunOut"];
export type EmulationTrace = Schemas["EmulationTraceOut"];
export type EmulationSummary = Schemas["EmulationSummaryOut"];
export type RootLocus = Schemas["RootLocusOut"];

export type LookupRequest = Schemas["LookupTableIn"];
export type LookupTable = Schemas["LookupTableOut"];
export type TableResolution = Schemas["TableResolutionIn"];
export type ErrorReport = Schemas["ErrorReportOut"];

export type LookupFormat = "json" | "c";
