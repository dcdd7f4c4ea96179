import { describe, expect, it } from "vitest";
import { defaultAutonomySettings, loadAutonomySettings, planCountdown, remainingMs } from "./autonomy";
import { openDialog, suggestion } from "./fixtures.test-helpers";

const on = { ...defaultAutonomySettings("end"), supervised: true, countdownMs: 2000 };

describe("planCountdown", () => {
  it("counts down to the suggested act when supervised", () => {
    const plan = planCountdown(openDialog(), null, on, 1000, null);
    expect(plan).toEqual({ dialogId: "d1", turn: 1, action: "present", deadline: 3000 });
    if ("deadline" in plan) expect(remainingMs(plan, 2500)).toBe(500);
  });

  it("never auto-executes an act listed as risky", () => {
    const dialog = openDialog({ suggestion: suggestion("end") });
    expect(planCountdown(dialog, null, on, 0, null)).toEqual({ none: "never-auto" });
  });

  it("does nothing when off, cancelled, already clicked, decided, or without a suggestion", () => {
    expect(planCountdown(openDialog(), null, defaultAutonomySettings(), 0, null)).toEqual({ none: "off" });
    expect(planCountdown(openDialog(), null, on, 0, 1)).toEqual({ none: "cancelled" });
    const clicked = { key: "k", dialogId: "d1", turn: 1, action: "end", speechAct: null, suggested: "present", status: "pending" as const, error: null };
    expect(planCountdown(openDialog(), clicked, on, 0, null)).toEqual({ none: "decided" });
    const decided = openDialog();
    decided.turns[0] = { ...decided.turns[0]!, action: "present", source: "policy" };
    expect(planCountdown(decided, null, on, 0, null)).toEqual({ none: "decided" });
    expect(planCountdown(openDialog({ suggestion: null }), null, on, 0, null)).toEqual({ none: "no-suggestion" });
  });
});

describe("loadAutonomySettings", () => {
  it("falls back to safe defaults on garbage and keeps valid fields", () => {
    expect(loadAutonomySettings("{not json", "end")).toEqual(defaultAutonomySettings("end"));
    const s = loadAutonomySettings(JSON.stringify({ supervised: true, countdownMs: 10, neverAuto: ["end", 3] }), "end");
    expect(s).toEqual({ supervised: true, countdownMs: 3000, neverAuto: ["end"] });
  });
});
