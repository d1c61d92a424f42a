// The 3D replay of the trial, tuning and comparison pages: a viewer session framed from
// /viewer/{id}/, and one time cursor shared with the page's plots.  The page seeks the viewer
// through the API; the viewer's own slider and playback move the page's cursor, read back
// every POLL_MS.  A cursor the page set itself is never sent back (no echo): the value read
// back only moves the page when it differs from what the page last knew.
//
// What is replayed is the page's `ViewerRequest` (a trial's strides, or the actuator page's
// crank-slider design); a page whose request changes (the tuning page's prediction, the comparison
// page's speed bin, the actuator page's design) hands over the new one and, once the replay is open,
// a new session opens REOPEN_AFTER_MS after the last change, at the same cursor.  A page with
// nothing to replay for a while (no strides in a speed bin) says so: the open replay ends and
// opens again on the next request.  A replaced session (and one a newer request overtook before
// it was shown, and the page's own when the page goes) is ended at once
// (DELETE /api/viewer-sessions/{id}) rather than left to the viewer's reaping.  The panel's root
// carries what is asked for (data-requested-*) and what the shown session replays (data-trial,
// data-strides, data-comparison-strides: stride indices, comma-separated; empty: the default or
// a design).

import type { Chart } from "chart.js";
import { api, errorMessage } from "../api/client";
import type { components } from "../api/schema";
import type { ViewerCursor, ViewerSession } from "../api/types";
import { setTimeCursor } from "../lib/charts";
import { debounce, Latest } from "../lib/debounce";
import { el, errorBox } from "../lib/dom";

const POLL_MS = 250;
const SAME_PERCENT = 0.05;
export const REOPEN_AFTER_MS = 600;

export type ViewerBody = components["schemas"]["ViewerIn"];
export type ActuatorViewerBody = components["schemas"]["ActuatorViewerIn"];

/** What to replay: a trial and the POST /api/trials/{trial_id}/viewer body, or a crank-slider
 * design (the POST /api/actuator/viewer body). */
export type ViewerRequest = { trial_id: string; body: ViewerBody } | { actuator: ActuatorViewerBody };

function openSession(request: ViewerRequest): Promise<ViewerSession> {
  if ("actuator" in request) return api.post("/api/actuator/viewer", { body: request.actuator });
  return api.post("/api/trials/{trial_id}/viewer", { path: { trial_id: request.trial_id }, body: request.body });
}

/** A chart's x value for the viewer's time into the stride [s] (null: off the chart's axis). */
export type ChartX = (time_s: number, duration_s: number) => number | null;

/** The trial page's and the comparison page's plots: x in % of the stride. */
export const percentOfStrideX: ChartX = (time_s, duration_s) => (100 * time_s) / duration_s;

export interface ViewerPanelText {
  open: string;
  caption: string;
  /** What the actuator is and what its colours say (default: the ECT's lead screw and P_E of (5.3)). */
  actuator?: string;
}

const ECT_ACTUATOR = "The leg, its housing and the lead-screw actuator (green while regenerating, orange while drawing power)";
const indexList = (strides: number[] | null | undefined): string => (strides ?? []).join(",");

/** The trial and strides a request replays, as the panel's data attributes carry them. */
function described(request: ViewerRequest): { trial: string; strides: string; comparison: string } {
  if ("actuator" in request) return { trial: "", strides: "", comparison: "" };
  return { trial: request.trial_id, strides: indexList(request.body.strides),
    comparison: indexList(request.body.comparison_strides) };
}

/** Whether two requests ask for the same replay. */
function sameRequest(x: ViewerRequest | null, y: ViewerRequest): boolean {
  return x !== null && JSON.stringify(x) === JSON.stringify(y);
}

function command(session: ViewerSession, body: { action: "seek" | "play" | "pause" | "speed"; time_s?: number; speed?: number }):
    Promise<ViewerCursor> {
  return api.post("/api/viewer-sessions/{session_id}/cursor", { path: { session_id: session.session_id }, body });
}

/** End a session the page no longer shows; if that fails (gone already, offline) the viewer reaps it. */
function end(session: ViewerSession): void {
  void api.delete("/api/viewer-sessions/{session_id}", { path: { session_id: session.session_id } }).catch(() => null);
}

export class ViewerPanel {
  readonly root: HTMLElement;
  private request: ViewerRequest | null = null;
  private session: ViewerSession | null = null;
  /** The user opened the replay: it opens again on a new request, also after a spell of nothing to replay. */
  private wanted = false;
  private charts: Chart[] = [];
  private chartX: ChartX = percentOfStrideX;
  private known_percent = 0;
  private seeking = 0;
  private polling = false;
  private timer: number | null = null;
  private readonly opening = new Latest();
  private readonly reopen = debounce(() => void this.start(), REOPEN_AFTER_MS);
  private readonly cursor: HTMLInputElement;
  private readonly readout: HTMLElement;
  private readonly frame: HTMLIFrameElement;
  private readonly open: HTMLButtonElement;
  private readonly problem = el("div", { "data-testid": "viewer-error-box" });
  private readonly captionText: HTMLElement;
  private readonly note = el("p", { class: "muted", "data-testid": "viewer-note", hidden: true });

  constructor(text: ViewerPanelText) {
    this.open = el("button", { type: "button", "data-testid": "viewer-open", disabled: true }, text.open);
    this.open.addEventListener("click", () => void this.start());
    this.cursor = el("input", { type: "range", min: 0, max: 100, step: 0.1, value: 0, "data-testid": "plot-cursor",
      "aria-label": "time cursor [% of stride]", disabled: true });
    this.cursor.addEventListener("input", () => void this.seek(Number(this.cursor.value)));
    this.readout = el("span", { "data-testid": "plot-cursor-value" }, "0.0 % of stride");
    this.frame = el("iframe", { class: "viewer-frame", title: "3D replay of the leg and its actuator",
      "data-testid": "viewer-frame" });
    this.captionText = el("span", { "data-testid": "viewer-caption" }, text.caption);
    this.root = el("section", { class: "card", "data-testid": "viewer" }, el("h2", {}, "3D replay"),
      el("p", { class: "muted" }, text.actuator ?? ECT_ACTUATOR, this.captionText,
        "; the cursor below moves the replay and the plots together."),
      this.note, this.open, this.problem,
      el("label", { class: "viewer-cursor" }, "time cursor [% of stride]", this.cursor, this.readout));
  }

  /** What to replay from now on; an open replay re-opens on it once the changes settle (not for
   * the request it has already). */
  replay(request: ViewerRequest): void {
    const same = sameRequest(this.request, request);
    this.request = request;
    this.note.hidden = true;
    this.note.textContent = "";
    const asked = described(request);
    this.root.dataset.requestedTrial = asked.trial;
    this.root.dataset.requestedStrides = asked.strides;
    this.root.dataset.requestedComparisonStrides = asked.comparison;
    this.open.disabled = this.wanted;
    if (this.wanted && !same) this.reopen();
  }

  /** Nothing to replay for now, `message` says why: the open button is disabled and an open replay
   * ends (it opens again on the next `replay`). */
  nothing(message: string): void {
    this.request = null;
    this.close();
    this.open.disabled = true;
    this.note.textContent = message;
    this.note.hidden = false;
    for (const key of ["requestedTrial", "requestedStrides", "requestedComparisonStrides"]) delete this.root.dataset[key];
  }

  /** The caption's part that says what is replayed (it follows "The leg, … drawing power)"). */
  caption(text: string): void {
    this.captionText.textContent = text;
  }

  /** The charts that draw the shared cursor (replacing those followed so far), at `chartX`. */
  follow(charts: Chart[], chartX: ChartX = percentOfStrideX): void {
    this.charts = charts;
    this.chartX = chartX;
    this.show(this.known_percent);
  }

  private async start(): Promise<void> {
    const request = this.request;
    if (!request) return;
    const ticket = this.opening.next();
    this.wanted = true;
    this.open.disabled = true;
    this.problem.replaceChildren();
    let session: ViewerSession;
    try {
      session = await openSession(request);
    } catch (error) {
      if (!this.opening.isCurrent(ticket)) return;
      this.wanted = this.session !== null;
      this.open.disabled = this.wanted;
      this.problem.replaceChildren(errorBox(errorMessage(error), "viewer-error"));
      return;
    }
    if (!this.opening.isCurrent(ticket)) return end(session);  // a newer request is opening
    await command(session, { action: "seek", time_s: (this.known_percent / 100) * session.duration_s }).catch(() => null);
    if (!this.opening.isCurrent(ticket)) return end(session);
    this.stopPolling();
    const replaced = this.session;
    this.session = session;
    this.frame.src = session.viewer_url;
    if (!this.frame.isConnected) this.problem.after(this.frame);  // no frame in the page until there is a replay
    this.cursor.disabled = false;
    this.root.dataset.durationS = String(session.duration_s);
    this.root.dataset.session = session.session_id;
    const shown = described(request);
    this.root.dataset.trial = shown.trial;
    this.root.dataset.strides = shown.strides;
    this.root.dataset.comparisonStrides = shown.comparison;
    this.show(this.known_percent);
    this.timer = window.setInterval(() => void this.poll(), POLL_MS);
    if (replaced) end(replaced);
  }

  private show(percent: number): void {
    this.known_percent = percent;
    this.readout.textContent = `${percent.toFixed(1)} % of stride`;
    this.root.dataset.cursorPercent = percent.toFixed(1);
    const duration_s = this.session?.duration_s ?? 1;
    const x = this.chartX((percent / 100) * duration_s, duration_s);
    this.root.dataset.chartX = x === null ? "" : String(x);
    for (const chart of this.charts) setTimeCursor(chart, x);
  }

  private async seek(percent: number): Promise<void> {
    this.show(percent);
    if (!this.session) return;
    this.seeking += 1;
    try {
      await command(this.session, { action: "seek", time_s: (percent / 100) * this.session.duration_s });
    } finally {
      this.seeking -= 1;
    }
  }

  private async poll(): Promise<void> {
    const session = this.session;
    if (!session || this.polling || this.seeking > 0) return;
    this.polling = true;
    try {
      const state = await api.get("/api/viewer-sessions/{session_id}/cursor", { path: { session_id: session.session_id } });
      const percent = (100 * state.cursor_s) / session.duration_s;
      if (this.session === session && this.seeking === 0 && Math.abs(percent - this.known_percent) > SAME_PERCENT) {
        this.cursor.value = percent.toFixed(1);
        this.show(percent);
      }
    } catch {
      if (this.session === session) this.stopPolling();  // the session ended (reaped, logged out): the frame says so itself
    } finally {
      this.polling = false;
    }
  }

  private stopPolling(): void {
    if (this.timer !== null) window.clearInterval(this.timer);
    this.timer = null;
  }

  /** End the replay: the session, its frame and any replay still opening. */
  private close(): void {
    this.opening.invalidate();
    this.reopen.cancel();
    this.stopPolling();
    if (this.session) end(this.session);
    this.session = null;
    this.frame.remove();
    this.frame.removeAttribute("src");
    this.cursor.disabled = true;
    for (const key of ["session", "durationS", "trial", "strides", "comparisonStrides"]) delete this.root.dataset[key];
  }

  stop(): void {
    this.wanted = false;
    this.close();
  }
}
