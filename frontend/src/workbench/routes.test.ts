import { describe, expect, it } from "vitest";
import { isWorkbenchHash, parseWorkbenchHash, workbenchHash } from "./routes";

describe("workbench routes", () => {
  it("round-trips every page through the hash", () => {
    for (const route of [{ page: "browse" }, { page: "dashboard" }, { page: "replay", dialogId: 42 }] as const) {
      expect(parseWorkbenchHash(workbenchHash(route))).toEqual(route);
    }
  });
  it("tells workbench hashes from the console's", () => {
    expect(isWorkbenchHash("#/workbench/dialogs/3")).toBe(true);
    expect(isWorkbenchHash("#/dialogs/3")).toBe(false);
    expect(isWorkbenchHash("#/workbenchx")).toBe(false);
  });
  it("falls back to the browser for unknown workbench paths", () => {
    expect(parseWorkbenchHash("#/workbench/dialogs/abc")).toEqual({ page: "browse" });
  });
});
