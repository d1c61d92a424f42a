// /drive: the passive-drive designer.  A parameter form (preset + every PwmDriveParams field)
// drives four requests: Figs 3.4 and 4.12, Fig 3.5, Figs 4.3–4.5 and the lookup table.  Edits
// re-query after a pause; the URL carries the preset and the edited values.

import { ApiError, api, errorMessage } from "../api/client";
import { debounce, Latest, type Debounced } from "../lib/debounce";
import { clear, el, errorBox } from "../lib/dom";
import { dispositionFilename, driveQuery, parseDriveQuery, problemFields } from "../lib/drive-fields";
import type { DrivePresets, LookupFormat, LookupRequest } from "../lib/drive-types";
import { DriveForm } from "./drive-form";
import { EmulationSection } from "./drive-emulation";
import { MetricsSection, SurfaceSections } from "./drive-figures";
import { LookupSection } from "./drive-lookup";
import type { Section } from "./drive-section";
import type { Cleanup } from "./page";

export const REQUERY_DELAY_MS = 400;

interface Download {
  blob: Blob;
  filename: string;
}

/** The feedforward table as the server's download (JSON or C header) and its filename. */
async function lookupDownload(body: LookupRequest, format: LookupFormat): Promise<Download> {
  const response = await api.response("post", "/api/drive/lookup-table", { body, query: { format } });
  const fallback = `regenlab-feedforward.${format === "c" ? "h" : "json"}`;
  return { blob: await response.blob(), filename: dispositionFilename(response.headers.get("content-disposition"), fallback) };
}

const PARTS = ["surface", "metrics", "emulation", "lookup"] as const;
type Part = (typeof PARTS)[number];

interface Job<T> {
  sections: Section[];
  fetch: () => Promise<T>;
  render: (value: T) => void;
  markInvalid?: (fields: readonly string[]) => void;
  pending?: () => void;
}

class DrivePage {
  private readonly latest: Record<Part, Latest> = {
    surface: new Latest(), metrics: new Latest(), emulation: new Latest(), lookup: new Latest(),
  };
  private readonly debounced: Debounced[] = [];
  private stopped = false;
  private form!: DriveForm;
  private surface!: SurfaceSections;
  private metrics!: MetricsSection;
  private emulation!: EmulationSection;
  private lookup!: LookupSection;

  constructor(private readonly root: HTMLElement, private readonly search: string) {}

  async load(): Promise<void> {
    document.title = "Drive designer – RegenLab";
    clear(this.root);
    this.root.append(el("h1", {}, "Drive designer"), el("p", { class: "muted", "data-testid": "drive-loading" }, "loading parameter sets…"));
    try {
      const presets = await api.get("/api/drive/presets");
      if (!this.stopped) this.build(presets);
    } catch (error) {
      if (this.stopped) return;
      this.root.replaceChildren(el("h1", {}, "Drive designer"), errorBox(errorMessage(error), "drive-error"));
    }
  }

  /** A change handler: the parts' answers in flight no longer count, and `fn` runs once edits settle. */
  private onEdit(parts: readonly Part[], fn: () => void): () => void {
    const call = debounce(fn, REQUERY_DELAY_MS);
    this.debounced.push(call);
    return () => {
      for (const part of parts) this.markStale(part);
      call();
    };
  }

  private markStale(part: Part): void {
    this.latest[part].invalidate();
    for (const section of this.sectionsOf(part)) section.setState("loading", "waiting for the inputs to settle…");
    if (part === "surface") this.surface.pending();
    else if (part === "metrics") this.metrics.pending();
    else if (part === "emulation") this.emulation.pending();
  }

  private sectionsOf(part: Part): Section[] {
    if (part === "surface") return this.surface.sections();
    return [{ metrics: this.metrics, emulation: this.emulation, lookup: this.lookup }[part].section];
  }

  private build(presets: DrivePresets): void {
    const start = parseDriveQuery(this.search, presets.drives.map((drive) => drive.id));
    const all = this.onEdit(PARTS, () => this.refreshAll());
    this.form = new DriveForm(presets.drives, start, (query) => {
      history.replaceState(null, "", `/drive${driveQuery(query)}`);
      all();
    });
    this.surface = new SurfaceSections();
    this.metrics = new MetricsSection(this.onEdit(["metrics"], () => this.refresh("metrics")));
    this.emulation = new EmulationSection(presets, this.onEdit(["emulation"], () => this.refresh("emulation")));
    this.lookup = new LookupSection(this.onEdit(["lookup"], () => this.refresh("lookup")), (format) => this.download(format));
    const results = el("div", { class: "drive-results" },
      el("section", { class: "card" }, el("h2", {}, "Key figures"), this.surface.keyFigures()),
      this.surface.damping.root, this.metrics.section.root, this.surface.region.root, this.emulation.section.root,
      this.lookup.section.root);
    this.root.replaceChildren(
      el("h1", {}, "Drive designer"),
      el("p", { class: "muted" }, "Choose a motor, supply and PWM frequency for passive, regenerating braking by PWM " +
        "shorting of the motor leads (dissertation chapters 3–4).  Every plot follows the parameters on the left."),
      el("div", { class: "drive-layout" }, el("aside", { class: "card drive-aside" }, this.form.root), results));
    this.root.dataset.ready = "true";
    history.replaceState(null, "", `/drive${driveQuery(this.form.query())}`);
    this.refreshAll();
  }

  private allSections(): Section[] {
    return [...this.surface.sections(), this.metrics.section, this.emulation.section, this.lookup.section];
  }

  private refreshAll(): void {
    this.form.clearErrors();
    for (const part of PARTS) this.refresh(part);
  }

  private refresh(part: Part): void {
    const drive = this.form.params();
    if (part === "surface") {
      void this.run(part, { sections: this.surface.sections(), fetch: () => api.post("/api/drive/surface", { body: { drive } }),
        render: (result) => this.surface.render(result, drive), pending: () => this.surface.pending() });
    } else if (part === "metrics") {
      void this.run(part, { sections: [this.metrics.section],
        fetch: () => api.post("/api/drive/metrics", { body: { drive, omega_design_rad_s: this.metrics.omegaDesign() } }),
        render: (result) => this.metrics.render(result, drive), markInvalid: (f) => this.metrics.markInvalid(f),
        pending: () => this.metrics.pending() });
    } else if (part === "emulation") {
      const request = this.emulation.request(drive);
      void this.run(part, { sections: [this.emulation.section], fetch: () => api.post("/api/drive/emulation", { body: request }),
        render: (result) => this.emulation.render(result, request), markInvalid: (f) => this.emulation.markInvalid(f),
        pending: () => this.emulation.pending() });
    } else {
      const request = this.lookup.request(drive);
      void this.run(part, { sections: [this.lookup.section],
        fetch: () => api.post("/api/drive/lookup-table", { body: request, query: { format: "json" } }),
        render: (table) => this.lookup.render(table), markInvalid: (f) => this.lookup.markInvalid(f) });
    }
  }

  private async run<T>(part: Part, job: Job<T>): Promise<void> {
    const ticket = this.latest[part].next();
    for (const section of job.sections) section.setState("loading", "computing…");
    job.pending?.();
    try {
      const value = await job.fetch();
      if (this.stopped || !this.latest[part].isCurrent(ticket)) return;
      job.markInvalid?.([]);
      job.render(value);
      for (const section of job.sections) section.setState("done", "up to date");
    } catch (error) {
      if (this.stopped || !this.latest[part].isCurrent(ticket)) return;
      const message = errorMessage(error);
      const fields = error instanceof ApiError ? problemFields(error.problem) : [];
      for (const section of job.sections) section.setState("error", message);
      job.markInvalid?.(fields);
      if (fields.some((field) => field === "drive" || field.startsWith("drive."))) this.form.showError(message, fields);
    }
  }

  private async download(format: LookupFormat): Promise<void> {
    const file = await lookupDownload(this.lookup.request(this.form.params()), format);
    const url = URL.createObjectURL(file.blob);
    const link = el("a", { href: url, download: file.filename, hidden: true });
    document.body.appendChild(link);
    link.click();
    link.remove();
    setTimeout(() => URL.revokeObjectURL(url), 60_000);
  }

  stop(): void {
    this.stopped = true;
    this.debounced.forEach((call) => call.cancel());
    Object.values(this.latest).forEach((latest) => latest.invalidate());
    if (this.surface) this.allSections().forEach((section) => section.release());
  }
}

export function renderDrive(root: HTMLElement, search: string): Cleanup {
  const page = new DrivePage(root, search);
  void page.load();
  return () => page.stop();
}
