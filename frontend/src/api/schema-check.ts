// Compile-time only: the generated OpenAPI types (schema.d.ts) must fit the shapes in
// types.ts, so a changed route breaks `tsc` instead of the page.  Fields the OpenAPI
// document types more loosely (free-form objects, plain strings for enums) are left out.

import type { paths } from "./schema";
import type { Job, Me, Patient, StrideRecord, TimeSeries, TrialDetail, TrialSummary, UploadAccepted } from "./types";

type JsonOf<R> = R extends { content: { "application/json": infer T } } ? T : never;
type Ok<P extends keyof paths, M extends keyof paths[P]> = paths[P][M] extends { responses: infer R }
  ? JsonOf<R[Extract<keyof R, 200 | 201 | 202>]>
  : never;
type Fits<Generated extends Shape, Shape> = Generated;
// `never` (a path or status that is gone) would fit anything: each check also asserts presence.
type Present<T> = [T] extends [never] ? false : true;
type Assert<T extends true> = T;

export type CheckMe = Fits<Ok<"/api/auth/me", "get">, Me>;
export type CheckLogin = Fits<Ok<"/api/auth/login", "post">, Me>;
export type CheckPatients = Fits<Ok<"/api/patients", "get">[number], Omit<Patient, "side">>;
export type CheckTrials = Fits<Ok<"/api/trials", "get">[number], Omit<TrialSummary, "status">>;
export type CheckTrial = Fits<Ok<"/api/trials/{trial_id}", "get">, Omit<TrialDetail, "status" | "summary" | "warnings">>;
export type CheckUpload = Fits<Ok<"/api/trials", "post">, UploadAccepted>;
export type CheckStrides = Fits<NonNullable<Ok<"/api/trials/{trial_id}/strides", "get">["strides"]>[number], StrideRecord>;
export type CheckTimeseries = Fits<Ok<"/api/trials/{trial_id}/timeseries", "get">, TimeSeries>;
export type CheckJob = Fits<Ok<"/api/jobs/{job_id}", "get">, Omit<Job, "state">>;
export type AllPresent = Assert<
  Present<CheckMe> & Present<CheckLogin> & Present<CheckPatients> & Present<CheckTrials> & Present<CheckTrial> &
  Present<CheckUpload> & Present<CheckStrides> & Present<CheckTimeseries> & Present<CheckJob>
>;
