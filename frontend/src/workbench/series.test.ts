import { describe, expect, it } from "vitest";
import { beliefColumns, beliefSpecs, versionColumns } from "./series";

const b0 = { g_more: { false: 0.5, true: 0.5 }, g_quest: { false: 0.9, true: 0.1 } };

describe("chart columns", () => {
  it("puts b_0 at x = 0 and leaves gaps for unobserved turns", () => {
    const specs = beliefSpecs("goals", b0);
    const data = beliefColumns(b0, [{ turn: 1, belief: { g_more: { true: 0.7, false: 0.3 }, g_quest: { true: 0.2, false: 0.8 } } }, { turn: 2, belief: null }], specs);
    expect(data[0]).toEqual([0, 1, 2]);
    expect(data[1]).toEqual([0.5, 0.7, null]);
    expect(data[2]).toEqual([0.1, 0.2, null]);
  });
  it("lists every state of a chosen variable", () => {
    expect(beliefSpecs("g_more", b0).map((s) => s.state)).toEqual(["false", "true"]);
  });
  it("puts version series at the versions' ids, as the rest of the workbench names them", () => {
    expect(versionColumns([2, 5, 9], [{ values: [0.1, null, 0.3] }])).toEqual([[2, 5, 9], [0.1, null, 0.3]]);
  });
});
