import { describe, expect, it } from "vitest";
import { kappaSummary, kappaUndefinedBecause } from "./agreement";
import type { Agreement } from "./reviewApi";

const base: Agreement = { reviewer_a: "a", reviewer_b: "b", kappa: null, n_turns: 1, observed_agreement: 1, labels: ["end"], confusion_matrix: [[1]] };

describe("κ", () => {
  it("says why it is undefined", () => {
    expect(kappaSummary(base)).toBe("κ = n/a on 1 common turn (observed agreement 1.000)");
    expect(kappaUndefinedBecause(base)).toContain("at least 2 turns");
    expect(kappaUndefinedBecause({ ...base, n_turns: 0, observed_agreement: null })).toContain("no turn");
    expect(kappaUndefinedBecause({ ...base, n_turns: 5 })).toContain("chance");
    expect(kappaUndefinedBecause({ ...base, n_turns: 5, kappa: 0.4 })).toBeNull();
  });
});
