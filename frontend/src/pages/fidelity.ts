// /fidelity: every dissertation figure RegenLab recomputes (GET /api/fidelity): the
// dissertation's value or band, RegenLab's value and residual in the shown unit, pass/fail, the
// inputs used, and a small scale placing the value against the band.

import { api, errorMessage } from "../api/client";
import type { FidelityFigure, FidelityReport } from "../api/types";
import { clear, el, errorBox } from "../lib/dom";
import { figureUnit, scalePositions, shownValue, targetText } from "../lib/fidelity";
import { exactValue } from "../lib/format";
import type { Cleanup } from "./page";

const SVG = "http://www.w3.org/2000/svg";
const SCALE_WIDTH = 120;
const SCALE_HEIGHT = 14;

function svg(tag: string, attrs: Record<string, string | number>): SVGElement {
  const node = document.createElementNS(SVG, tag);
  for (const [name, value] of Object.entries(attrs)) node.setAttribute(name, String(value));
  return node;
}

/** The band as a bar and RegenLab's value as a dot, on a scale holding both. */
function scale(figure: FidelityFigure): SVGElement {
  const at = scalePositions(figure);
  const root = svg("svg", { width: SCALE_WIDTH, height: SCALE_HEIGHT, class: "fidelity-scale", role: "img",
    "aria-label": `${figure.id}: value against the source's band` });
  const start = at.bandStart * SCALE_WIDTH;
  root.append(svg("line", { x1: 0, x2: SCALE_WIDTH, y1: SCALE_HEIGHT / 2, y2: SCALE_HEIGHT / 2, class: "axis" }),
    svg("rect", { x: start, y: 3, width: Math.max(1, at.bandEnd * SCALE_WIDTH - start), height: SCALE_HEIGHT - 6, class: "band" }));
  if (at.value !== null) {
    root.append(svg("circle", { cx: at.value * SCALE_WIDTH, cy: SCALE_HEIGHT / 2, r: 4, class: figure.ok ? "dot ok" : "dot fail" }));
  }
  return root;
}

function inputsText(inputs: FidelityFigure["inputs"]): string {
  return Object.entries(inputs).map(([name, value]) => `${name}: ${Array.isArray(value) ? value.join(", ") : String(value)}`).join("; ");
}

function figureRow(figure: FidelityFigure): HTMLElement {
  const shown = figureUnit(figure);
  return el("tr", { "data-testid": `fidelity-row-${figure.id}`, "data-ok": String(figure.ok), class: figure.ok ? "" : "flagged" },
    el("td", { title: figure.description }, figure.id),
    el("td", {}, figure.source === "dissertation" ? figure.reference : `${figure.source}, ${figure.reference}`),
    el("td", { class: "num", title: figure.tolerance_reason, "data-testid": "dissertation" }, targetText(figure.dissertation, shown)),
    el("td", { class: "num", "data-testid": "regenlab", "data-value": exactValue(figure.regenlab) }, shownValue(figure.regenlab, shown)),
    el("td", { class: "num", "data-testid": "residual", "data-value": exactValue(figure.residual) }, shownValue(figure.residual, shown)),
    el("td", {}, shown.unit),
    el("td", { "data-testid": "ok" }, el("span", { class: `status ${figure.ok ? "status-analyzed" : "status-failed"}` }, figure.ok ? "ok" : "outside")),
    el("td", {}, scale(figure)),
    el("td", { class: "muted", title: figure.tolerance_reason }, inputsText(figure.inputs)),
  );
}

function reportView(report: FidelityReport): HTMLElement {
  const within = report.figures.filter((figure) => figure.ok).length;
  const head = el("tr", {}, ...["figure", "reference", "source's value", "RegenLab", "residual", "unit", "", "value against band", "inputs"]
    .map((name) => el("th", {}, name)));
  const profile = `device profile ${inputsText(report.profile)}; controller parameters ${inputsText(report.params)}`;
  return el("section", { class: "card" },
    el("p", { "data-testid": "fidelity-summary", "data-passed": String(report.passed) },
      `${within} of ${report.figures.length} figures within tolerance`),
    el("p", { class: "muted", "data-testid": "fidelity-inputs" }, profile),
    el("div", { class: "scroll" }, el("table", { class: "data", "data-testid": "fidelity-table" },
      el("thead", {}, head), el("tbody", {}, ...report.figures.map(figureRow)),
      el("caption", {}, "Hover a source's value for the reason of its tolerance; angles are shown in degrees."))));
}

export function renderFidelity(root: HTMLElement): Cleanup {
  let stopped = false;
  document.title = "Fidelity – RegenLab";
  const status = el("p", { class: "muted", "data-testid": "fidelity-loading" }, "computing the report (a few seconds the first time)…");
  root.append(el("h1", {}, "Fidelity to the sources"),
    el("p", {}, "Every figure of the dissertation (chapters 3–5 and the optimal-regeneration appendices) and of the " +
      "crank-slider paper that RegenLab recomputes, with the default device profile and controller parameters."),
    status);
  api.get("/api/fidelity").then((report) => {
    if (stopped) return;
    status.remove();
    root.append(reportView(report));
  }).catch((error: unknown) => {
    if (stopped) return;
    clear(status);
    status.replaceWith(errorBox(errorMessage(error), "fidelity-error"));
  });
  return () => {
    stopped = true;
  };
}
