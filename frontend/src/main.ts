// The single-page app: history-API routing, session check, navigation bar.

import "./style.css";
import { api, setUnauthorizedHandler } from "./api/client";
import { clear, el } from "./lib/dom";
import { loginUrl, parseRoute } from "./lib/route";
import { renderActuator } from "./pages/actuator";
import { renderCompare } from "./pages/compare";
import { renderDrive } from "./pages/drive";
import { renderFidelity } from "./pages/fidelity";
import { renderOptimal } from "./pages/optimal";
import { renderLogin } from "./pages/login";
import type { Cleanup, PageContext } from "./pages/page";
import { renderSuggest } from "./pages/suggest";
import { renderTrial } from "./pages/trial";
import { renderTrials } from "./pages/trials";
import { renderTuning } from "./pages/tuning";

const app = document.getElementById("app") as HTMLElement;
const nav = document.getElementById("nav") as HTMLElement;
let cleanup: Cleanup = () => undefined;
let userEmail: string | null = null;

function renderNav(): void {
  clear(nav);
  if (!userEmail) return;
  const out = el("button", { type: "button", class: "link", "data-testid": "logout" }, "Log out");
  out.addEventListener("click", () => {
    void api.post("/api/auth/logout", { allowUnauthorized: true }).finally(() => {
      userEmail = null;
      navigate("/login");
    });
  });
  nav.append(el("a", { href: "/trials", "data-link": true }, "Trials"),
    el("a", { href: "/compare", "data-link": true, "data-testid": "nav-compare" }, "Compare"),
    el("a", { href: "/drive", "data-link": true, "data-testid": "nav-drive" }, "Drive designer"),
    el("a", { href: "/actuator", "data-link": true, "data-testid": "nav-actuator" }, "Actuator designer"),
    el("a", { href: "/optimal", "data-link": true, "data-testid": "nav-optimal" }, "Optimal"),
    el("a", { href: "/fidelity", "data-link": true, "data-testid": "nav-fidelity" }, "Fidelity"), el("span", { class: "muted", "data-testid": "user-email" }, userEmail), out);
}

const ctx: PageContext = {
  navigate: (path) => navigate(path),
  setUser: (email) => {
    userEmail = email;
    renderNav();
  },
};

async function ensureUser(): Promise<boolean> {
  if (userEmail) return true;
  try {
    ctx.setUser((await api.get("/api/auth/me")).email);
    return true;
  } catch {
    return false; // a 401 has already sent the browser to /login
  }
}

async function render(): Promise<void> {
  cleanup();
  cleanup = () => undefined;
  clear(app);
  const route = parseRoute(location.pathname, location.search);
  if (route.page === "login") {
    cleanup = renderLogin(app, route.next, ctx);
    return;
  }
  if (!(await ensureUser())) return;
  if (route.page === "trials") cleanup = renderTrials(app);
  else if (route.page === "trial") cleanup = renderTrial(app, route.id);
  else if (route.page === "drive") cleanup = renderDrive(app, route.search);
  else if (route.page === "actuator") cleanup = renderActuator(app);
  else if (route.page === "compare") cleanup = renderCompare(app, route.search, ctx.navigate);
  else if (route.page === "fidelity") cleanup = renderFidelity(app);
  else if (route.page === "optimal") cleanup = renderOptimal(app, route.search);
  else if (route.page === "tuning") cleanup = renderTuning(app, route.patientId, route.search);
  else if (route.page === "suggestions") cleanup = renderSuggest(app, route.patientId);
  else app.append(el("h1", {}, "Not found"), el("p", {}, `No page at ${route.path}. `, el("a", { href: "/trials", "data-link": true }, "Go to the trials.")));
}

function navigate(path: string, replace = false): void {
  if (replace) history.replaceState(null, "", path);
  else history.pushState(null, "", path);
  void render();
}

setUnauthorizedHandler(() => {
  userEmail = null;
  renderNav();
  if (location.pathname !== "/login") navigate(loginUrl(location.pathname + location.search), true);
});

document.addEventListener("click", (event) => {
  const target = event.target instanceof Element ? event.target.closest("a[data-link]") : null;
  if (!(target instanceof HTMLAnchorElement) || event.defaultPrevented || event.button !== 0) return;
  if (event.metaKey || event.ctrlKey || event.shiftKey || event.altKey || target.origin !== location.origin) return;
  event.preventDefault();
  navigate(target.pathname + target.search);
});
window.addEventListener("popstate", () => void render());
void render();
