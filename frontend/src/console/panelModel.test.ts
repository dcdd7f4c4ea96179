import { describe, expect, it } from "vitest";
import { assignShortcuts, buttonForKey, rankOf, shortcutMap } from "./panelModel";
import { timelineRows } from "./timelineModel";
import { openDialog, suggestion } from "./fixtures.test-helpers";
import type { DomainView } from "./types";

const domain: DomainView = {
  name: "test",
  systemActs: [],
  userActs: [],
  variables: [],
  endAct: "end",
  panel: [
    { title: "Present", summary: 1, buttons: [
      { id: "p1", act: "present", text: "Tell about the painter", shortcut: "P" },
      { id: "p2", act: "present", text: "Tell about the year", shortcut: "p" },
    ] },
    { title: "End", summary: 6, buttons: [{ id: "e1", act: "end", text: "Move on", shortcut: "e" }] },
  ],
};
const key = (k: string, extra: Partial<Parameters<typeof buttonForKey>[1]> = {}) => ({
  key: k, ctrlKey: false, metaKey: false, altKey: false, inTextField: false, ...extra,
});

describe("shortcuts", () => {
  it("map keys case-insensitively to the first button bound to them", () => {
    const map = shortcutMap(domain);
    expect(buttonForKey(map, key("p"))?.id).toBe("p1");
    expect(buttonForKey(map, key("E"))?.act).toBe("end");
    expect(buttonForKey(map, key("x"))).toBeNull();
  });
  it("are not shortcuts with a modifier or while typing", () => {
    const map = shortcutMap(domain);
    expect(buttonForKey(map, key("e", { ctrlKey: true }))).toBeNull();
    expect(buttonForKey(map, key("e", { inTextField: true }))).toBeNull();
  });
});

describe("assignShortcuts", () => {
  it("keeps the domain's keys, frees duplicates and gives every button a distinct key", () => {
    const assigned = assignShortcuts(domain);
    const keys = assigned.panel.flatMap((g) => g.buttons.map((b) => b.shortcut));
    expect(keys[0]).toBe("p");
    expect(keys[2]).toBe("e");
    expect(keys[1]).toBe("1");
    expect(new Set(keys).size).toBe(keys.length);
    expect(keys.every((k) => k.length === 1)).toBe(true);
  });
});

describe("rankOf", () => {
  it("marks the suggested act and the two best alternatives only", () => {
    const s = suggestion("present", 0.7);
    expect(rankOf("present", s)).toEqual({ rank: "suggested", p: 0.7 });
    expect(rankOf("offer_more", s).rank).toBe("alternative");
    expect(rankOf("end", s).rank).toBe("alternative");
    expect(rankOf("ask_repeat", s).rank).toBeNull();
    expect(rankOf("present", null).rank).toBeNull();
  });
});

describe("timelineRows", () => {
  it("says who acted and whether the suggestion was accepted or overridden", () => {
    const d = openDialog({ turn: 3 });
    d.turns = [
      { ...d.turns[0]!, turn: 1, action: "present", source: "wizard", suggestion: suggestion("present"),
        observation: { userActs: [{ action: "silence", p: 0.3 }, { action: "affirm", p: 0.7 }], attention: 0.9 } },
      { ...d.turns[0]!, turn: 2, action: "end", source: "wizard", suggestion: suggestion("offer_more"), labelReason: "wrong_act" },
      { ...d.turns[0]!, turn: 3 },
    ];
    const rows = timelineRows(d);
    expect(rows.map((r) => r.verdict)).toEqual(["accepted", "overridden", null]);
    expect(rows[0]?.heard).toBe("affirm");
    expect(rows[1]?.reason).toBe("wrong_act");
    expect(rows.map((r) => r.current)).toEqual([false, false, true]);
  });
});
