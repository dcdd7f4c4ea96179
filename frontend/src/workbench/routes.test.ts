import { describe, expect, it } from "vitest";
import { isWorkbenchHash, parseWorkbenchHash, workbenchHash, type WorkbenchRoute } from "./routes";

describe("workbench routes", () => {
  it("round-trips every page through the hash", () => {
    const routes: WorkbenchRoute[] = [
      { page: "browse", query: {} },
      { page: "browse", query: { mode: "wizard", model_version: "2", cursor: "120,70", tag: "gt:a b" } },
      { page: "dashboard" },
      { page: "replay", dialogId: 42 },
    ];
    for (const route of routes) {
      expect(parseWorkbenchHash(workbenchHash(route))).toEqual(route);
    }
  });
  it("writes one hash per query whatever the order, and no empty values", () => {
    expect(workbenchHash({ page: "browse", query: { b: "2", a: "1", c: "" } })).toBe("#/workbench?a=1&b=2");
    expect(workbenchHash({ page: "browse", query: {} })).toBe("#/workbench");
  });
  it("tells workbench hashes from the console's", () => {
    expect(isWorkbenchHash("#/workbench/dialogs/3")).toBe(true);
    expect(isWorkbenchHash("#/workbench?mode=wizard")).toBe(true);
    expect(isWorkbenchHash("#/dialogs/3")).toBe(false);
    expect(isWorkbenchHash("#/workbenchx")).toBe(false);
  });
  it("falls back to the browser for unknown workbench paths", () => {
    expect(parseWorkbenchHash("#/workbench/dialogs/abc")).toEqual({ page: "browse", query: {} });
  });
});
