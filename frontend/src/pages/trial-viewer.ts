// The trial page's 3D replay: a viewer session (the average stride) framed from /viewer/{id}/,
// and one time cursor shared with the overlaid-stride plots.  The page seeks the viewer
// through the API; the viewer's own slider and playback move the page's cursor, read back
// every POLL_MS.  A cursor the page set itself is never sent back (no echo): the value read
// back only moves the page when it differs from what the page last knew.

import type { Chart } from "chart.js";
import { api, errorMessage } from "../api/client";
import type { ViewerCursor, ViewerSession } from "../api/types";
import { setTimeCursor } from "../lib/charts";
import { el, errorBox } from "../lib/dom";

const POLL_MS = 250;
const SAME_PERCENT = 0.05;

export class ViewerPanel {
  readonly root: HTMLElement;
  private session: ViewerSession | null = null;
  private charts: Chart[] = [];
  private known_percent = 0;
  private seeking = 0;
  private polling = false;
  private timer: number | null = null;
  private readonly cursor: HTMLInputElement;
  private readonly readout: HTMLElement;
  private readonly frame: HTMLIFrameElement;
  private readonly open: HTMLButtonElement;

  constructor(private readonly trial_id: string) {
    this.open = el("button", { type: "button", "data-testid": "viewer-open" }, "Open 3D replay of the average stride");
    this.open.addEventListener("click", () => void this.start());
    this.cursor = el("input", { type: "range", min: 0, max: 100, step: 0.1, value: 0, "data-testid": "plot-cursor",
      "aria-label": "time cursor [% of stride]", disabled: true });
    this.cursor.addEventListener("input", () => void this.seek(Number(this.cursor.value)));
    this.readout = el("span", { "data-testid": "plot-cursor-value" }, "0.0 % of stride");
    this.frame = el("iframe", { class: "viewer-frame", title: "3D replay of the leg and its actuator",
      "data-testid": "viewer-frame", hidden: true });
    this.root = el("section", { class: "card", "data-testid": "viewer" }, el("h2", {}, "3D replay"),
      el("p", { class: "muted" }, "The leg, its housing and the lead-screw actuator (green while regenerating, orange " +
        "while drawing power); the cursor below moves the replay and the overlaid plots together."),
      this.open, this.frame,
      el("label", { class: "viewer-cursor" }, "time cursor [% of stride]", this.cursor, this.readout));
  }

  /** The charts whose x axis is % of stride: they draw the shared cursor. */
  follow(charts: Chart[]): void {
    this.charts.push(...charts);
    this.show(this.known_percent);
  }

  private async start(): Promise<void> {
    this.open.disabled = true;
    try {
      this.session = await api.post("/api/trials/{trial_id}/viewer", { path: { trial_id: this.trial_id }, body: {} });
    } catch (error) {
      this.open.disabled = false;
      this.root.appendChild(errorBox(errorMessage(error), "viewer-error"));
      return;
    }
    this.frame.src = this.session.viewer_url;
    this.frame.hidden = false;
    this.cursor.disabled = false;
    this.root.dataset.durationS = String(this.session.duration_s);
    this.root.dataset.session = this.session.session_id;
    this.timer = window.setInterval(() => void this.poll(), POLL_MS);
  }

  private show(percent: number): void {
    this.known_percent = percent;
    this.readout.textContent = `${percent.toFixed(1)} % of stride`;
    this.root.dataset.cursorPercent = percent.toFixed(1);
    for (const chart of this.charts) setTimeCursor(chart, percent);
  }

  private async seek(percent: number): Promise<void> {
    this.show(percent);
    if (!this.session) return;
    this.seeking += 1;
    try {
      await this.command({ action: "seek", time_s: (percent / 100) * this.session.duration_s });
    } finally {
      this.seeking -= 1;
    }
  }

  private command(body: { action: "seek" | "play" | "pause" | "speed"; time_s?: number; speed?: number }): Promise<ViewerCursor> {
    const session_id = this.session?.session_id ?? "";
    return api.post("/api/viewer-sessions/{session_id}/cursor", { path: { session_id }, body });
  }

  private async poll(): Promise<void> {
    if (!this.session || this.polling || this.seeking > 0) return;
    this.polling = true;
    try {
      const state = await api.get("/api/viewer-sessions/{session_id}/cursor", { path: { session_id: this.session.session_id } });
      const percent = (100 * state.cursor_s) / this.session.duration_s;
      if (this.seeking === 0 && Math.abs(percent - this.known_percent) > SAME_PERCENT) {
        this.cursor.value = percent.toFixed(1);
        this.show(percent);
      }
    } catch {
      this.stop();  // the session ended (reaped, logged out): the frame says so itself
    } finally {
      this.polling = false;
    }
  }

  stop(): void {
    if (this.timer !== null) window.clearInterval(this.timer);
    this.timer = null;
  }
}
