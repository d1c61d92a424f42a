// The routes the UI calls, one function each (paths and shapes per the API contract).

import { getJson, request, sendJson } from "./client";
import type { Job, Me, Patient, StridesResponse, TimeSeries, TrialDetail, TrialSummary } from "./types";
import { dispositionFilename } from "../lib/drive-fields";
import type {
  DrivePresets, EmulationRequest, EmulationResult, LookupFormat, LookupRequest, MetricsRequest, MetricsResult,
  SurfaceRequest, SurfaceResult,
} from "../lib/drive-types";

type Id = string | number;
const enc = (id: Id): string => encodeURIComponent(String(id));

export const me = (): Promise<Me> => getJson<Me>("/api/auth/me");

export const login = (email: string, password: string): Promise<Me> =>
  sendJson<Me>("POST", "/api/auth/login", { email, password }, true);

export async function logout(): Promise<void> {
  await request("/api/auth/logout", { method: "POST", allowUnauthorized: true });
}

export const listTrials = (): Promise<TrialSummary[]> => getJson<TrialSummary[]>("/api/trials");
export const getTrial = (id: Id): Promise<TrialDetail> => getJson<TrialDetail>(`/api/trials/${enc(id)}`);
export const getStrides = (id: Id): Promise<StridesResponse> =>
  getJson<StridesResponse>(`/api/trials/${enc(id)}/strides`);
export const stridesCsvUrl = (id: Id): string => `/api/trials/${enc(id)}/strides?format=csv`;
export const getJob = (id: Id): Promise<Job> => getJson<Job>(`/api/jobs/${enc(id)}`);
export const jobEventsUrl = (id: Id): string => `/api/jobs/${enc(id)}/events`;
export const listPatients = (): Promise<Patient[]> => getJson<Patient[]>("/api/patients");

export interface TimeSeriesQuery {
  t0_s: number;
  t1_s: number;
  max_points: number;
  fields: readonly string[];
}

export function timeseriesUrl(id: Id, query: TimeSeriesQuery): string {
  const params = new URLSearchParams({
    t0: String(query.t0_s),
    t1: String(query.t1_s),
    max_points: String(query.max_points),
    fields: query.fields.join(","),
  });
  return `/api/trials/${enc(id)}/timeseries?${params.toString()}`;
}

export const getTimeseries = (id: Id, query: TimeSeriesQuery): Promise<TimeSeries> =>
  getJson<TimeSeries>(timeseriesUrl(id, query));

// --- drive designer (passive PWM braking, dissertation chapters 3–4) ---------------------

export const getDrivePresets = (): Promise<DrivePresets> => getJson<DrivePresets>("/api/drive/presets");
export const driveSurface = (body: SurfaceRequest): Promise<SurfaceResult> =>
  sendJson<SurfaceResult>("POST", "/api/drive/surface", body);
export const driveMetrics = (body: MetricsRequest): Promise<MetricsResult> =>
  sendJson<MetricsResult>("POST", "/api/drive/metrics", body);
export const driveEmulation = (body: EmulationRequest): Promise<EmulationResult> =>
  sendJson<EmulationResult>("POST", "/api/drive/emulation", body);
export const lookupTableUrl = (format: LookupFormat): string => `/api/drive/lookup-table?format=${format}`;

export interface Download {
  blob: Blob;
  filename: string;
}

/** The feedforward table as the server's download (JSON or C header) and its filename. */
export async function driveLookupTable(body: LookupRequest, format: LookupFormat): Promise<Download> {
  const response = await request(lookupTableUrl(format), { method: "POST", json: body });
  const fallback = `regenlab-feedforward.${format === "c" ? "h" : "json"}`;
  return { blob: await response.blob(), filename: dispositionFilename(response.headers.get("content-disposition"), fallback) };
}
