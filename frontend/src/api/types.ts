// The API's JSON shapes under the names the UI uses: every one is a schema of the generated
// OpenAPI types (schema.d.ts), never written by hand.

import type { components } from "./schema";

type Schemas = components["schemas"];

export type { Problem } from "./client";

export type Me = Schemas["MeOut"];
export type Patient = Schemas["PatientOut"];
export type TrialStatus = Schemas["TrialStatus"];
export type TrialSummary = Schemas["TrialSummaryOut"];
export type TrialDetail = Schemas["TrialDetailOut"];
export type TrialAnalysisSummary = Schemas["AnalysisSummary"];
export type ControllerSummary = Schemas["ControllerSummary"];
export type StatGroup = Schemas["SummaryGroup"];
export type StrideRecord = Schemas["StrideRecord"];
export type PhaseEnergy = Schemas["PhaseEnergyRecord"];
export type StridesResponse = Schemas["StridesOut"];
export type TimeSeries = Schemas["TimeseriesOut"];
export type JobState = Schemas["JobState"];
export type Job = Schemas["JobOut"];
export type UploadAccepted = Schemas["UploadOut"];
/** A job's or trial's error: the problem-like record the worker stored ({code, detail, ...}). */
export type ErrorRecord = NonNullable<Job["error"]>;

export const TERMINAL_JOB_STATES: readonly JobState[] = ["succeeded", "failed", "cancelled"];

export type ComparisonRequest = Schemas["ComparisonIn"];
export type Comparison = Schemas["ComparisonRecord"];
export type ComparisonGroup = Schemas["ComparisonGroup"];
export type ComparisonDifference = Schemas["Difference"];
export type ComparisonFieldStats = Schemas["FieldStats"];
export type ComparisonTrend = Schemas["Trend"];
export type AverageStride = Schemas["AverageStride"];
export type TimeBase = Schemas["ComparisonSettings"]["time_base"];

export type FidelityReport = Schemas["FidelityReportOut"];
export type FidelityFigure = Schemas["FidelityFigureOut"];
export type FidelityTarget = Schemas["FidelityTargetOut"];

export type Identification = Schemas["IdentificationOut"];
export type IdentificationRecord = Schemas["IdentificationRecord"];
export type Device = Schemas["DeviceOut"];

export type Suggestion = Schemas["SuggestionOut"];
export type SuggestionRecord = Schemas["SuggestionRecord"];
export type SwingFigures = Schemas["SwingFigures"];
export type OptimalPhaseTrace = Schemas["OptimalPhaseTrace"];
export type ViewerSession = Schemas["ViewerOut"];
export type ViewerCursor = Schemas["CursorOut"];
