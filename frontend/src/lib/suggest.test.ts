import { describe, expect, it } from "vitest";
import { parseRoute, suggestionsUrl } from "./route";
import { DEFAULT_SPEEDS, parseSpeeds } from "./suggest";

describe("the suggestion page", () => {
  it("has a URL per patient that routes back to it", () => {
    expect(suggestionsUrl("p 1")).toBe("/patients/p%201/suggestions");
    expect(parseRoute(suggestionsUrl("p 1"))).toEqual({ page: "suggestions", patientId: "p 1" });
    expect(parseRoute("/patients/p1/suggestions/")).toEqual({ page: "suggestions", patientId: "p1" });
    expect(parseRoute("/patients/p1/tuning", "?revision=r2")).toEqual({ page: "tuning", patientId: "p1", search: "?revision=r2" });
  });

  it("reads speeds separated by commas, semicolons or spaces, and keeps what is not a number for the server", () => {
    expect(parseSpeeds(DEFAULT_SPEEDS)).toEqual([0.8, 1.0, 1.2]);
    expect(parseSpeeds(" 0.9;1.1  1.3 ")).toEqual([0.9, 1.1, 1.3]);
    expect(parseSpeeds("")).toEqual([]);
    expect(parseSpeeds("1, fast")[1]).toBeNaN();
  });
});
