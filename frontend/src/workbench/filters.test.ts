import { describe, expect, it } from "vitest";
import { EMPTY_FILTERS, apiQuery, browseStateFromQuery, queryOfBrowseState, resultCount } from "./filters";

describe("browser filters", () => {
  it("round-trip through the URL with their page trail", () => {
    const state = { filters: { ...EMPTY_FILTERS, mode: "wizard", version: "2", tag: "gt:demo", unlabeled: true }, trail: [120, 70] };
    const query = queryOfBrowseState(state);
    expect(query).toEqual({ mode: "wizard", model_version: "2", tag: "gt:demo", unlabeled: "1", cursor: "120,70" });
    expect(browseStateFromQuery(query)).toEqual(state);
    expect(browseStateFromQuery({ cursor: "x,5,-1" }).trail).toEqual([5]);
  });
  it("ask the service for the last cursor of the trail", () => {
    const q = apiQuery({ filters: { ...EMPTY_FILTERS, version: "3", excluded: "no" }, trail: [120, 70] });
    expect(q).toEqual({ limit: 50, model_version: 3, excluded: false, cursor: 70 });
    expect(apiQuery({ filters: EMPTY_FILTERS, trail: [] })).toEqual({ limit: 50 });
  });
  it("count what is known: a full page says 'more than', the last page the total", () => {
    expect(resultCount(1, 50, true)).toBe("Dialogs 1–50 of more than 50 (page 1)");
    expect(resultCount(1, 12, false)).toBe("12 dialogs match");
    expect(resultCount(1, 1, false)).toBe("1 dialog matches");
    expect(resultCount(3, 5, false)).toBe("Dialogs 101–105 of 105 (page 3) · 105 dialogs match");
    expect(resultCount(1, 0, false)).toBe("No dialog matches.");
  });
});
