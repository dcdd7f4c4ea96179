import { describe, expect, it } from "vitest";
import { REASON_TEXT_MAX, composeReason, splitReason } from "./reasons";

describe("override reasons", () => {
  it("stores a typed reason, free text, or both with the code as a prefix", () => {
    expect(composeReason("wrong_time", "")).toBe("wrong_time");
    expect(composeReason(null, "  visitor was leaving ")).toBe("visitor was leaving");
    expect(composeReason("wrong_time", "visitor was leaving")).toBe("wrong_time: visitor was leaving");
    expect(composeReason(null, "   ")).toBeNull();
    expect(composeReason(null, "x".repeat(1000))?.length).toBe(REASON_TEXT_MAX);
  });
  it("reads back what it stored", () => {
    for (const [code, text] of [["wrong_act", ""], [null, "too loud: said twice"], ["never_here", "a: b"]] as const) {
      expect(splitReason(composeReason(code, text))).toEqual({ code, text });
    }
    expect(splitReason("something: else")).toEqual({ code: null, text: "something: else" });
  });
});
