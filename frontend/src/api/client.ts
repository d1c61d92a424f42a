// One way to talk to the API: cookie session, CSRF header on unsafe methods, problem+json
// errors as ApiError, and any 401 sends the browser to /login.

import type { Problem } from "./types";

export const CSRF_HEADER = "X-Requested-With";
export const CSRF_VALUE = "regenlab";
const UNSAFE_METHODS = new Set(["POST", "PUT", "PATCH", "DELETE"]);

export class ApiError extends Error {
  readonly status: number;
  readonly problem: Problem;

  constructor(problem: Problem) {
    super(problem.detail || problem.title || `HTTP ${problem.status}`);
    this.status = problem.status;
    this.problem = problem;
  }
}

export function isUnsafe(method: string): boolean {
  return UNSAFE_METHODS.has(method.toUpperCase());
}

/** A problem object from any error body: problem+json, FastAPI's {detail}, or plain text. */
export function toProblem(status: number, statusText: string, body: string): Problem {
  try {
    const parsed: unknown = JSON.parse(body);
    if (parsed && typeof parsed === "object") {
      const record = parsed as Record<string, unknown>;
      const detail = typeof record.detail === "string" ? record.detail : JSON.stringify(record.detail ?? "");
      return {
        ...record,
        type: typeof record.type === "string" ? record.type : "about:blank",
        title: typeof record.title === "string" ? record.title : statusText,
        status: typeof record.status === "number" ? record.status : status,
        detail,
      };
    }
  } catch {
    // not JSON: fall through to the text body
  }
  return { type: "about:blank", title: statusText, status, detail: body.trim() || `HTTP ${status} ${statusText}` };
}

let onUnauthorized: () => void = () => undefined;

/** What to do when the session is gone (set by the router: go to /login). */
export function setUnauthorizedHandler(handler: () => void): void {
  onUnauthorized = handler;
}

export function handleUnauthorized(): void {
  onUnauthorized();
}

export interface RequestOptions {
  method?: string;
  json?: unknown;
  body?: BodyInit;
  /** Do not redirect on 401 (the login form shows the problem instead). */
  allowUnauthorized?: boolean;
}

export async function request(path: string, options: RequestOptions = {}): Promise<Response> {
  const method = (options.method ?? "GET").toUpperCase();
  const headers: Record<string, string> = { Accept: "application/json" };
  if (isUnsafe(method)) headers[CSRF_HEADER] = CSRF_VALUE;
  let body = options.body;
  if (options.json !== undefined) {
    headers["Content-Type"] = "application/json";
    body = JSON.stringify(options.json);
  }
  const response = await fetch(path, { method, headers, body, credentials: "same-origin" });
  if (response.ok) return response;
  const problem = toProblem(response.status, response.statusText, await response.text());
  if (response.status === 401 && !options.allowUnauthorized) handleUnauthorized();
  throw new ApiError(problem);
}

export async function getJson<T>(path: string): Promise<T> {
  return (await request(path)).json() as Promise<T>;
}

export async function sendJson<T>(method: string, path: string, json: unknown, allowUnauthorized = false): Promise<T> {
  const response = await request(path, { method, json, allowUnauthorized });
  if (response.status === 204) return undefined as T;
  return response.json() as Promise<T>;
}

export function errorMessage(error: unknown): string {
  if (error instanceof ApiError) return error.problem.detail || error.message;
  if (error instanceof Error) return error.message;
  return String(error);
}
