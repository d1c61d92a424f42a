// One way to talk to the API: a small client typed on the OpenAPI document's paths
// (`schema.d.ts`, generated).  The path, its path and query parameters, the JSON request body
// and the JSON answer of every call are the generated types, so a route or a field that
// changes on the server stops the UI from compiling.  Cookie session, the CSRF header on
// unsafe methods, problem+json errors as ApiError, and any 401 sends the browser to /login.
//
//   const trial = await api.get("/api/trials/{trial_id}", { path: { trial_id: id } });
//   const result = await api.post("/api/drive/surface", { body: { drive } });

import type { paths } from "./schema";

export const CSRF_HEADER = "X-Requested-With";
export const CSRF_VALUE = "regenlab";
const UNSAFE_METHODS = new Set(["POST", "PUT", "PATCH", "DELETE"]);

/** An RFC 9457 problem: what every API error answers with. */
export interface Problem {
  type: string;
  title: string;
  status: number;
  detail: string;
  code?: string;
  [extra: string]: unknown;
}

// --- types from the generated paths ---------------------------------------------------

export type Method = "get" | "post" | "put" | "patch" | "delete";
type Path = keyof paths;
/** The operation of `method` on `path` (never where the path has none). */
export type Operation<P extends Path, M extends Method> = Exclude<paths[P][M], undefined>;
/** The paths that answer `method`. */
export type PathOf<M extends Method> = { [P in Path]: [Operation<P, M>] extends [never] ? never : P }[Path];

type ParametersOf<O> = O extends { parameters: infer X } ? X : never;
type PathParams<O> = ParametersOf<O> extends { path: infer X } ? { path: X } : { path?: never };
type QueryParams<O> = ParametersOf<O> extends { query: infer X }
  ? { query: X }
  : ParametersOf<O> extends { query?: infer X }
    ? [Exclude<X, undefined>] extends [never] ? { query?: never } : { query?: Exclude<X, undefined> }
    : { query?: never };
type JsonContent<C> = C extends { content: { "application/json": infer B } } ? B : never;
type BodyParam<O> = O extends { requestBody: infer R }
  ? { body: JsonContent<R> }
  : O extends { requestBody?: infer R }
    ? [JsonContent<Exclude<R, undefined>>] extends [never] ? { body?: never } : { body?: JsonContent<Exclude<R, undefined>> }
    : { body?: never };

/** What a call takes besides its path: the path and query parameters and the JSON body the
 * operation declares (each required when the API requires it). */
export type Options<O> = PathParams<O> & QueryParams<O> & BodyParam<O> & {
  /** Do not redirect on 401 (the login form shows the problem instead). */
  allowUnauthorized?: boolean;
  /** Aborts the request (a superseded one): the call rejects with the signal's AbortError. */
  signal?: AbortSignal;
};
/** The options argument, optional when nothing in it is required. */
type Args<O> = object extends Options<O> ? [options?: Options<O>] : [options: Options<O>];

type Responses<O> = O extends { responses: infer R } ? R : never;
type Success<R> = R[Extract<keyof R, 200 | 201 | 202 | 204>];
type SuccessJson<S> = S extends { content: { "application/json": infer T } } ? T : undefined;
/** The JSON an operation answers with on success (undefined for 204 No Content). */
export type JsonOf<O> = SuccessJson<Success<Responses<O>>>;
/** The JSON `method` on `path` answers with. */
export type ResponseOf<P extends Path, M extends Method> = JsonOf<Operation<P, M>>;

// --- errors ---------------------------------------------------------------------------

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

/** The rejection of a request its AbortSignal aborted (not an error to show). */
export function isAbort(error: unknown): boolean {
  return error instanceof DOMException && error.name === "AbortError";
}

export function errorMessage(error: unknown): string {
  if (error instanceof ApiError) return error.problem.detail || error.message;
  if (error instanceof Error) return error.message;
  return String(error);
}

// --- the calls ------------------------------------------------------------------------

interface RawOptions {
  path?: Record<string, string | number>;
  query?: Record<string, string | number | boolean | null | undefined>;
  body?: unknown;
  allowUnauthorized?: boolean;
  signal?: AbortSignal;
}

/** `path` with its `{name}` placeholders filled in (URL-encoded) and the query appended
 * (parameters that are null or absent are left out). */
export function buildUrl(path: string, options: Pick<RawOptions, "path" | "query"> = {}): string {
  const filled = path.replace(/\{(\w+)\}/g, (_, name: string) => {
    const value = options.path?.[name];
    if (value === undefined) throw new Error(`${path}: no value for {${name}}`);
    return encodeURIComponent(String(value));
  });
  const query = new URLSearchParams();
  for (const [name, value] of Object.entries(options.query ?? {})) {
    if (value !== null && value !== undefined) query.set(name, String(value));
  }
  const search = query.toString();
  return search ? `${filled}?${search}` : filled;
}

async function send(method: Method, path: string, options: RawOptions = {}): Promise<Response> {
  const verb = method.toUpperCase();
  const headers: Record<string, string> = { Accept: "application/json" };
  if (isUnsafe(verb)) headers[CSRF_HEADER] = CSRF_VALUE;
  let body: string | undefined;
  if (options.body !== undefined) {
    headers["Content-Type"] = "application/json";
    body = JSON.stringify(options.body);
  }
  const response = await fetch(buildUrl(path, options), { method: verb, headers, body, credentials: "same-origin",
    signal: options.signal });
  if (response.ok) return response;
  const problem = toProblem(response.status, response.statusText, await response.text());
  if (response.status === 401 && !options.allowUnauthorized) handleUnauthorized();
  throw new ApiError(problem);
}

async function json(method: Method, path: string, options?: RawOptions): Promise<never> {
  const response = await send(method, path, options);
  return (response.status === 204 ? undefined : await response.json()) as never;
}

type Call<M extends Method> = <P extends PathOf<M>>(path: P, ...args: Args<Operation<P, M>>) =>
  Promise<JsonOf<Operation<P, M>>>;

function call<M extends Method>(method: M): Call<M> {
  return (path, ...args) => json(method, path, args[0] as RawOptions | undefined);
}

/** The API, one method per HTTP verb; each answers the operation's JSON. */
export const api = {
  get: call("get"),
  post: call("post"),
  put: call("put"),
  patch: call("patch"),
  delete: call("delete"),
  /** The raw Response of a call, for the answers that are downloads (blob, text, headers). */
  response<M extends Method, P extends PathOf<M>>(method: M, path: P, ...args: Args<Operation<P, M>>): Promise<Response> {
    return send(method, path, args[0] as RawOptions | undefined);
  },
  /** The URL of a GET, for what the browser fetches itself (links, EventSource). */
  url<P extends PathOf<"get">>(path: P, ...args: Args<Operation<P, "get">>): string {
    return buildUrl(path, args[0] as RawOptions | undefined);
  },
};
