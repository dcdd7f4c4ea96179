import { describe, expect, it } from "vitest";
import { commandForKey, keyMapEntries, type KeyPress } from "./keys";
import { shortcutMap } from "./panelModel";
import type { PanelGroupView } from "./types";

const groups: PanelGroupView[] = [
  { title: "Present", summary: 1, buttons: [{ id: "p1", act: "present", text: "Tell about the painter", shortcut: "p" }] },
  { title: "End", summary: 6, buttons: [{ id: "e1", act: "end", text: "Move on", shortcut: "e" }] },
];
const map = shortcutMap({ name: "t", systemActs: [], userActs: [], variables: [], endAct: "end", panel: groups });
const press = (key: string, extra: Partial<KeyPress> = {}): KeyPress => ({
  key, ctrlKey: false, metaKey: false, altKey: false, repeat: false, target: "other", keysShown: false, ...extra,
});

describe("the keyboard model", () => {
  it("accepts the suggestion on Enter wherever the focus is, but in a text field or the header", () => {
    expect(commandForKey(map, press("Enter"))).toEqual({ kind: "accept" });
    expect(commandForKey(map, press("Enter", { target: "text" }))).toBeNull();
    expect(commandForKey(map, press("Enter", { target: "native" }))).toBeNull();
    expect(commandForKey(map, press("Enter", { ctrlKey: true }))).toBeNull();
  });
  it("acts once for a held-down key", () => {
    expect(commandForKey(map, press("Enter", { repeat: true }))).toEqual({ kind: "swallow" });
    expect(commandForKey(map, press("p", { repeat: true }))).toEqual({ kind: "swallow" });
  });
  it("keeps the buttons' keys and Esc", () => {
    expect(commandForKey(map, press("P"))).toEqual({ kind: "button", button: groups[0]!.buttons[0] });
    expect(commandForKey(map, press("p", { target: "text" }))).toBeNull();
    expect(commandForKey(map, press("x"))).toBeNull();
    expect(commandForKey(map, press("Escape", { target: "text" }))).toEqual({ kind: "hold" });
  });
  it("opens the key map on ? and lets it take Esc, ? and Enter only", () => {
    expect(commandForKey(map, press("?"))).toEqual({ kind: "showKeys" });
    expect(commandForKey(map, press("?", { target: "text" }))).toBeNull();
    for (const key of ["Escape", "?", "Enter"]) expect(commandForKey(map, press(key, { keysShown: true }))).toEqual({ kind: "closeKeys" });
    expect(commandForKey(map, press("p", { keysShown: true }))).toBeNull();
  });
  it("lists every key in the key map", () => {
    const entries = keyMapEntries(groups);
    expect(entries.map((g) => g.title)).toEqual(["Console", "Present", "End"]);
    expect(entries.flatMap((g) => g.entries.map((e) => e.keys))).toEqual(["Enter", "Esc", "?", "p", "e"]);
  });
});
