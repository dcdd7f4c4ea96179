import { describe, expect, it } from "vitest";
import { defaultButton, saidSentences } from "./panelModel";

const groups = [
  {
    buttons: [
      { id: "p1", act: "present", text: "First", shortcut: "p" },
      { id: "p2", act: "present", text: "Second", shortcut: "1" },
      { id: "p3", act: "present", text: "Third", shortcut: "2" },
      { id: "e1", act: "end", text: "Bye", shortcut: "e" },
    ],
  },
];

describe("the default sentence", () => {
  it("is the first sentence of the act when nothing was said", () => {
    expect(defaultButton(groups, "present", new Map())?.id).toBe("p1");
  });

  it("rotates through the unsaid sentences of the act", () => {
    const said = saidSentences([
      { turn: 1, speechAct: "p1", action: "present" },
      { turn: 2, speechAct: "p3", action: "present" },
    ]);
    expect(defaultButton(groups, "present", said)?.id).toBe("p2");
  });

  it("falls back to the sentence said longest ago once all were said", () => {
    const said = saidSentences([
      { turn: 1, speechAct: "p2", action: "present" },
      { turn: 2, speechAct: "p1", action: "present" },
      { turn: 3, speechAct: "p3", action: "present" },
    ]);
    expect(defaultButton(groups, "present", said)?.id).toBe("p2");
  });

  it("ignores turns that were not decided and acts without buttons", () => {
    const said = saidSentences([{ turn: 1, speechAct: "p1", action: null }]);
    expect(defaultButton(groups, "present", said)?.id).toBe("p1");
    expect(defaultButton(groups, "unknown", said)).toBeNull();
  });
});
