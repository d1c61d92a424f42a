// The API's JSON shapes as the UI uses them (see the service's OpenAPI; the generated
// schema.d.ts beside this file is checked against these in schema-check.ts).

export interface Problem {
  type: string;
  title: string;
  status: number;
  detail: string;
  code?: string;
  [extra: string]: unknown;
}

/** A job's or trial's error: the problem-like record the worker stored ({code, detail, ...}). */
export type ErrorRecord = Record<string, unknown>;

export interface Me {
  id: string | number;
  email: string;
  role: string;
  clinic: { id: string | number; name: string };
}

export interface Patient {
  id: string | number;
  code: string;
  body_mass_kg: number;
  side: "left" | "right";
  created_at: string;
}

export type TrialStatus = "queued" | "analyzing" | "analyzed" | "failed";
export type JobState = "queued" | "running" | "succeeded" | "failed" | "cancelled";
export const TERMINAL_JOB_STATES: readonly JobState[] = ["succeeded", "failed", "cancelled"];

export interface TrialSummary {
  id: string | number;
  filename: string;
  status: TrialStatus;
  uploaded_at: string;
  patient_id: string | number | null;
  device_id: string | number | null;
  n_strides: number | null;
  job_id: string | number | null;
}

export interface StatGroup {
  n: number;
  mean: Record<string, number | null>;
  sd: Record<string, number | null>;
}

export interface ControllerSummary {
  overall: StatGroup;
  speed_bins: Record<string, StatGroup>;
}

export interface TrialAnalysisSummary {
  bin_width_m_s: number;
  n_strides: number;
  n_included: number;
  n_excluded: number;
  excluded_by_flag: Record<string, number>;
  controllers: Record<string, ControllerSummary>;
}

export interface TrialDetail extends TrialSummary {
  summary: TrialAnalysisSummary | null;
  warnings: string[] | null;
  error: ErrorRecord | null;
  blob_sha256: string;
  size_bytes: number;
}

/** Stride records are the core's contract, generated from schema/regenlab_schema/stride_record.schema.json. */
export type { PhaseEnergyRecord as PhaseEnergy, StrideRecord } from "../../../schema/ts/regenlab";
import type { StrideRecord } from "../../../schema/ts/regenlab";

export interface StridesResponse {
  strides: StrideRecord[];
}

export interface TimeSeries {
  t_s: number[];
  signals: Record<string, number[]>;
  t0: number;
  t1: number;
  n_total: number;
  decimation: number;
}

export interface Job {
  id: string | number;
  kind: string;
  trial_id: string | number | null;
  state: JobState;
  attempts: number;
  progress: number;
  message: string | null;
  created_at: string;
  started_at: string | null;
  finished_at: string | null;
  error: ErrorRecord | null;
}

export interface UploadAccepted {
  trial_id: string | number;
  job_id: string | number;
  blob_sha256: string;
  duplicate: boolean;
}
