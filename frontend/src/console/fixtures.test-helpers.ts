import type { DialogView, SuggestionView } from "./types";

export const suggestion = (action: string, confidence = 0.7): SuggestionView => ({
  action,
  confidence,
  ranking: [
    { action, p: confidence },
    { action: action === "present" ? "offer_more" : "present", p: (1 - confidence) * 0.6 },
    { action: "end", p: (1 - confidence) * 0.3 },
    { action: "ask_repeat", p: (1 - confidence) * 0.1 },
  ],
});

export const belief = (pMore: number) => ({
  g_more: { false: 1 - pMore, true: pMore },
  g_quest: { false: 0.9, true: 0.1 },
});

export function openDialog(overrides: Partial<DialogView> = {}): DialogView {
  return {
    id: "d1",
    robot: "robot-1",
    mode: "wizard",
    beta: null,
    turn: 1,
    belief: belief(0.5),
    suggestion: suggestion("present"),
    turns: [
      {
        turn: 1,
        action: null,
        speechAct: null,
        source: null,
        suggestion: suggestion("present"),
        label: null,
        labelReason: null,
        observation: null,
        belief: null,
        teacherTurn: null,
      },
    ],
    done: false,
    ...overrides,
  };
}
