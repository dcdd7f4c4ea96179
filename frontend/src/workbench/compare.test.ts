import { describe, expect, it } from "vitest";
import { actDifferences, defaultPair, signed } from "./compare";

const act = (precision: number, recall: number, support: number) => ({ precision, recall, support });

describe("two Table 3s side by side", () => {
  it("lists every act of either table with b − a", () => {
    const a = { labels: ["present", "end"], per_act: { present: act(0.5, 1, 4), end: act(1, 0.5, 2) } };
    const b = { labels: ["present", "offer_more", "end"], per_act: { present: act(0.75, 1, 4), offer_more: act(0, 0, 0), end: act(1, 1, 2) } };
    const rows = actDifferences(a, b);
    expect(rows.map((r) => r.act)).toEqual(["present", "end", "offer_more"]);
    expect(rows[0]).toMatchObject({ support: 4, precision: [0.5, 0.75], precisionDelta: 0.25, recallDelta: 0 });
    expect(rows[1]).toMatchObject({ recall: [0.5, 1], recallDelta: 0.5 });
    expect(rows[2]).toMatchObject({ support: 0, precision: [null, 0], precisionDelta: null });
  });
  it("signs differences", () => {
    expect(signed(0.125)).toBe("+0.13");
    expect(signed(-0.05)).toBe("−0.05");
    expect(signed(0.0001)).toBe("±0.00");
    expect(signed(null)).toBe("–");
  });
  it("compares the two newest trained versions by default", () => {
    expect(defaultPair([5, 2, 9])).toEqual([5, 9]);
    expect(defaultPair([2])).toEqual([2, 2]);
    expect(defaultPair([])).toBeNull();
  });
});
