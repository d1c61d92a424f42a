// The tuning page's revisions: the patient's history (newest first), the diff of a revision
// against its parent or any other, and "save as new revision" (label, comment; the clinician
// role saves, anyone else sees why not).  A revision is never changed: a save is a new one
// whose parent is the revision the controls were loaded from.

import { ApiError, api, errorMessage } from "../api/client";
import { FIELDS } from "../api/fields";
import { el, errorBox } from "../lib/dom";
import { dateTime } from "../lib/format";
import { parameterMessages, type Revision, type RevisionDiff } from "../lib/tuning";

export interface RevisionHooks {
  /** The controls' values now. */
  parameters(): Record<string, number>;
  /** Put a revision's values on the controls. */
  load(values: Record<string, number>): void;
  /** The server's messages by parameter, shown beside their controls. */
  showErrors(messages: ReadonlyMap<string, string>): void;
}

function parameterLabel(name: string): string {
  const meta = (FIELDS.ControllerParams as Record<string, { label: string; symbol: string; unit: string } | undefined>)[name];
  return meta ? `${meta.symbol} ${meta.label} [${meta.unit}]` : name;
}

export class RevisionPanel {
  readonly root = el("section", { class: "card", "data-testid": "revisions" });
  private readonly list = el("ol", { class: "revision-history", "data-testid": "revision-history", reversed: true });
  private readonly against = el("select", { "data-testid": "diff-against" });
  private readonly diffBox = el("div", { "data-testid": "revision-diff-box" });
  private readonly label = el("input", { type: "text", maxlength: 200, "data-testid": "revision-label", placeholder: "label" });
  private readonly comment = el("textarea", { rows: 2, maxlength: 2000, "data-testid": "revision-comment",
    placeholder: "why this change" });
  private readonly save = el("button", { type: "button", "data-testid": "revision-save" }, "Save as new revision");
  private readonly saveStatus = el("div", { "data-testid": "revision-save-status" });
  private readonly basedOnText = el("span", { class: "muted", "data-testid": "revision-based-on" });
  private basedOn: Revision | null;
  private shownDiff: Revision | null = null;

  constructor(private readonly patientId: string, role: string, private readonly canSave: boolean, private history: Revision[],
              private readonly hooks: RevisionHooks, start: Revision | null = history[0] ?? null) {
    this.basedOn = start;
    this.save.disabled = !canSave;
    const reason = canSave ? null
      : el("p", { class: "muted", "data-testid": "revision-save-reason" },
        `Saving a revision needs the clinician role: you are signed in as a ${role}, who may read and predict but not save.`);
    this.save.addEventListener("click", () => void this.saveRevision());
    this.against.addEventListener("change", () => { if (this.shownDiff) void this.showDiff(this.shownDiff); });
    this.root.append(el("h2", {}, "Revisions"),
      el("div", { class: "revision-save" }, el("h3", {}, "Save the controls' values as a new revision"), this.basedOnText,
        el("label", { class: "field" }, el("span", {}, "label"), this.label),
        el("label", { class: "field" }, el("span", {}, "comment"), this.comment), this.save, reason, this.saveStatus),
      el("h3", {}, "History, newest first"), this.list,
      el("label", { class: "field" }, el("span", {}, "diff against"), this.against), this.diffBox);
    this.renderHistory();
  }

  private renderHistory(): void {
    this.basedOnText.textContent = this.basedOn
      ? `changes revision ${this.basedOn.revision} (${this.basedOn.label})` : "the patient's first revision";
    const chosen = this.against.value;
    this.against.replaceChildren(el("option", { value: "" }, "its parent"),
      ...this.history.map((row) => el("option", { value: row.id, selected: row.id === chosen }, `revision ${row.revision}: ${row.label}`)));
    if (this.history.length === 0) {
      this.list.replaceChildren(el("li", { class: "muted", "data-testid": "revision-none" }, "no revision saved yet"));
      return;
    }
    this.list.replaceChildren(...this.history.map((row) => {
      const load = el("button", { type: "button", class: "small-button", "data-testid": `revision-load-${row.revision}` }, "load");
      load.addEventListener("click", () => {
        this.basedOn = row;
        this.hooks.load(row.parameters as Record<string, number>);
        this.renderHistory();
      });
      const diff = el("button", { type: "button", class: "small-button", "data-testid": `revision-diff-${row.revision}` }, "diff");
      diff.addEventListener("click", () => void this.showDiff(row));
      return el("li", { "data-testid": `revision-${row.revision}`, "data-id": row.id, "data-status": row.status },
        el("strong", {}, `revision ${row.revision}: ${row.label}`), ` — ${row.status}, by ${row.author?.email ?? "a removed account"}, `,
        dateTime(row.created_at), row.comment ? el("span", { class: "muted" }, ` — ${row.comment}`) : null, " ", load, " ", diff);
    }));
  }

  private async showDiff(row: Revision): Promise<void> {
    this.shownDiff = row;
    const against = this.against.value || row.parent_id;
    const title = el("h3", {}, `Revision ${row.revision} against `,
      against ? `revision ${this.history.find((other) => other.id === against)?.revision ?? against}` : "nothing");
    if (!against) {
      this.diffBox.replaceChildren(title, el("p", { class: "muted", "data-testid": "revision-diff-none" },
        "the patient's first revision has no parent: choose a revision to compare it with"));
      return;
    }
    try {
      const diff = await api.get("/api/parameter-sets/{parameter_set_id}/diff",
        { path: { parameter_set_id: row.id }, query: { against } });
      if (this.shownDiff === row) this.diffBox.replaceChildren(title, this.diffTable(diff));
    } catch (error) {
      this.diffBox.replaceChildren(title, errorBox(errorMessage(error), "revision-diff-error"));
    }
  }

  private diffTable(diff: RevisionDiff): HTMLElement {
    const names = Object.keys(diff.changed);
    if (names.length === 0) return el("p", { class: "muted", "data-testid": "revision-diff", "data-changed": 0 }, "no parameter changed");
    return el("table", { class: "data", "data-testid": "revision-diff", "data-changed": names.length, "data-id": diff.id,
      "data-against": diff.against },
      el("thead", {}, el("tr", {}, el("th", {}, "parameter"), el("th", {}, "from"), el("th", {}, "to"))),
      el("tbody", {}, ...names.map((name) => {
        const change = diff.changed[name];
        return el("tr", { "data-testid": `diff-row-${name}`, "data-from": String(change?.from), "data-to": String(change?.to) },
          el("td", {}, parameterLabel(name)), el("td", { class: "num" }, String(change?.from)),
          el("td", { class: "num" }, String(change?.to)));
      })));
  }

  private async saveRevision(): Promise<void> {
    this.save.disabled = true;
    this.saveStatus.replaceChildren(el("p", { class: "muted" }, "saving…"));
    try {
      const created = await api.post("/api/patients/{patient_id}/parameter-sets", { path: { patient_id: this.patientId },
        body: { label: this.label.value, comment: this.comment.value, parameters: this.hooks.parameters(),
          parent_id: this.basedOn?.id ?? null } });
      this.hooks.showErrors(new Map());
      this.history = [created, ...this.history];
      this.basedOn = created;
      this.against.value = "";
      this.renderHistory();
      this.saveStatus.replaceChildren(el("p", { "data-testid": "revision-saved", "data-id": created.id },
        `saved as revision ${created.revision} (${created.status})`));
      await this.showDiff(created);
    } catch (error) {
      if (error instanceof ApiError) this.hooks.showErrors(parameterMessages(error.problem));
      this.saveStatus.replaceChildren(errorBox(errorMessage(error), "revision-save-error"));
    } finally {
      this.save.disabled = !this.canSave;
    }
  }
}
