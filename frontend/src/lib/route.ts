// URL -> page.  Every page has a URL; anything unknown is a "not found" page.

export type Route =
  | { page: "login"; next: string }
  | { page: "trials" }
  | { page: "trial"; id: string }
  | { page: "drive"; search: string }
  | { page: "actuator" }
  | { page: "compare"; search: string }
  | { page: "fidelity" }
  | { page: "optimal"; search: string }
  | { page: "tuning"; patientId: string; search: string }
  | { page: "suggestions"; patientId: string }
  | { page: "not_found"; path: string };

export function parseRoute(pathname: string, search = ""): Route {
  const path = pathname.replace(/\/+$/, "") || "/";
  if (path === "/login") {
    const next = new URLSearchParams(search).get("next");
    return { page: "login", next: safeNext(next) };
  }
  if (path === "/" || path === "/trials") return { page: "trials" };
  if (path === "/drive") return { page: "drive", search };
  if (path === "/actuator") return { page: "actuator" };
  if (path === "/compare") return { page: "compare", search };
  if (path === "/fidelity") return { page: "fidelity" };
  if (path === "/optimal") return { page: "optimal", search };
  const tuning = /^\/patients\/([^/]+)\/tuning$/.exec(path);
  if (tuning?.[1]) return { page: "tuning", patientId: decodeURIComponent(tuning[1]), search };
  const suggestions = /^\/patients\/([^/]+)\/suggestions$/.exec(path);
  if (suggestions?.[1]) return { page: "suggestions", patientId: decodeURIComponent(suggestions[1]) };
  const trial = /^\/trials\/([^/]+)$/.exec(path);
  if (trial?.[1]) return { page: "trial", id: decodeURIComponent(trial[1]) };
  return { page: "not_found", path };
}

/** Only same-site paths may follow a login (no open redirect to another origin). */
export function safeNext(next: string | null): string {
  if (!next || !next.startsWith("/") || next.startsWith("//") || next.startsWith("/login")) return "/trials";
  return next;
}

export function loginUrl(currentPath: string): string {
  const next = safeNext(currentPath);
  return next === "/trials" ? "/login" : `/login?next=${encodeURIComponent(next)}`;
}

export const trialUrl = (id: string | number): string => `/trials/${encodeURIComponent(String(id))}`;

/** The tuning page of a patient, with the trial to predict on when one is named. */
export const tuningUrl = (patientId: string | number, trialId?: string | number): string =>
  `/patients/${encodeURIComponent(String(patientId))}/tuning${trialId === undefined ? "" : `?trial=${encodeURIComponent(String(trialId))}`}`;

/** The suggestion page of a patient. */
export const suggestionsUrl = (patientId: string | number): string =>
  `/patients/${encodeURIComponent(String(patientId))}/suggestions`;
