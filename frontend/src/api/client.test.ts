import { afterEach, describe, expect, it, vi } from "vitest";
import { ApiError, api, buildUrl, CSRF_HEADER, CSRF_VALUE, isAbort, setUnauthorizedHandler } from "./client";

interface Sent {
  url: string;
  init: RequestInit;
}

function answer(status: number, body: unknown, statusText = ""): Sent[] {
  const sent: Sent[] = [];
  vi.stubGlobal("fetch", (url: string, init: RequestInit) => {
    sent.push({ url, init });
    const text = typeof body === "string" ? body : JSON.stringify(body);
    return Promise.resolve(new Response(status === 204 ? null : text, { status, statusText }));
  });
  return sent;
}

const headers = (sent: Sent | undefined): Record<string, string> => (sent?.init.headers ?? {}) as Record<string, string>;

afterEach(() => {
  vi.unstubAllGlobals();
  setUnauthorizedHandler(() => undefined);
});

describe("the typed client", () => {
  it("hands a call's AbortSignal to fetch, and an aborted call rejects as an abort", async () => {
    const sent: Sent[] = [];
    vi.stubGlobal("fetch", (url: string, init: RequestInit) => {
      sent.push({ url, init });
      return new Promise((_, reject) => init.signal?.addEventListener("abort", () =>
        reject(new DOMException("The operation was aborted.", "AbortError"))));
    });
    const controller = new AbortController();
    const call = api.post("/api/trials/{trial_id}/predict", { path: { trial_id: "t1" }, body: {}, signal: controller.signal });
    expect(sent[0]?.init.signal).toBe(controller.signal);
    controller.abort();
    const error: unknown = await call.catch((caught: unknown) => caught);
    expect(isAbort(error)).toBe(true);
    expect(isAbort(new ApiError({ type: "about:blank", title: "x", status: 422, detail: "x" }))).toBe(false);
  });

  it("fills in path parameters, encoded, and leaves out absent query parameters", () => {
    expect(buildUrl("/api/trials/{trial_id}/strides", { path: { trial_id: "a/b c" }, query: { format: "csv", x: null } }))
      .toBe("/api/trials/a%2Fb%20c/strides?format=csv");
    expect(() => buildUrl("/api/jobs/{job_id}", {})).toThrow("no value for {job_id}");
    expect(api.url("/api/jobs/{job_id}/events", { path: { job_id: "j1" } })).toBe("/api/jobs/j1/events");
  });

  it("GETs JSON with the session cookie and without the CSRF header", async () => {
    const sent = answer(200, { strides: [] });
    const body = await api.get("/api/trials/{trial_id}/strides", { path: { trial_id: "t1" } });
    expect(body.strides).toEqual([]);
    expect(sent[0]?.url).toBe("/api/trials/t1/strides");
    expect(sent[0]?.init.method).toBe("GET");
    expect(sent[0]?.init.credentials).toBe("same-origin");
    expect(headers(sent[0])[CSRF_HEADER]).toBeUndefined();
  });

  it("POSTs a JSON body with the CSRF header", async () => {
    const sent = answer(200, { surface: {}, torque_velocity: {} });
    await api.post("/api/drive/surface", { body: { omega_points: 11 } });
    expect(sent[0]?.init.method).toBe("POST");
    expect(sent[0]?.init.body).toBe('{"omega_points":11}');
    expect(headers(sent[0])[CSRF_HEADER]).toBe(CSRF_VALUE);
    expect(headers(sent[0])["Content-Type"]).toBe("application/json");
  });

  it("answers undefined for 204 No Content", async () => {
    answer(204, null);
    await expect(api.post("/api/auth/logout", { allowUnauthorized: true })).resolves.toBeUndefined();
  });

  it("turns problem+json into an ApiError and sends a 401 to the login page", async () => {
    let redirected = 0;
    setUnauthorizedHandler(() => (redirected += 1));
    answer(422, { type: "about:blank", title: "Invalid", status: 422, detail: "drive.inductance_h: too small" });
    const error = await api.post("/api/drive/metrics", { body: {} }).catch((caught: unknown) => caught);
    expect(error).toBeInstanceOf(ApiError);
    expect((error as ApiError).problem.detail).toBe("drive.inductance_h: too small");
    answer(401, { detail: "Not authenticated" }, "Unauthorized");
    await expect(api.get("/api/auth/me")).rejects.toThrow("Not authenticated");
    expect(redirected).toBe(1);
    await expect(api.post("/api/auth/login", { body: { email: "a@b.c", password: "x" }, allowUnauthorized: true }))
      .rejects.toBeInstanceOf(ApiError);
    expect(redirected).toBe(1);
  });

  it("hands downloads over as the raw response", async () => {
    answer(200, "/* header */");
    const response = await api.response("post", "/api/drive/lookup-table", { body: {}, query: { format: "c" } });
    expect(await response.text()).toBe("/* header */");
  });
});

// Compile-time: a route, a parameter or a field the API does not have is a type error (tsc runs
// over this file; each @ts-expect-error fails the build if the line compiles).
export async function typeChecks(): Promise<void> {
  // @ts-expect-error: no such route
  await api.get("/api/trial/{trial_id}", { path: { trial_id: "1" } });
  // @ts-expect-error: the route has no GET
  await api.get("/api/drive/surface");
  // @ts-expect-error: the path parameter is required
  await api.get("/api/trials/{trial_id}");
  // @ts-expect-error: the body is required
  await api.post("/api/drive/surface");
  // @ts-expect-error: no such field in the request body
  await api.post("/api/drive/surface", { body: { omega_pionts: 11 } });
  // @ts-expect-error: a field of the wrong type
  await api.post("/api/drive/metrics", { body: { omega_design_rad_s: "700" } });
  // @ts-expect-error: no such query parameter value
  await api.response("post", "/api/drive/lookup-table", { body: {}, query: { format: "pdf" } });
  const trial = await api.get("/api/trials/{trial_id}", { path: { trial_id: "1" } });
  // @ts-expect-error: the answer's fields are typed too
  const strides: string = trial.n_strides;
  void strides;
}
