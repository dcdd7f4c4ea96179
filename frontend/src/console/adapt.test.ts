import { describe, expect, it } from "vitest";
import { adaptEvent, adaptObservation } from "./adapt";

describe("adaptObservation", () => {
  it("reads a hard act, an n-best list, and boolean or soft attention", () => {
    expect(adaptObservation({ user_act: "affirm", attention: true })).toEqual({
      userActs: [{ action: "affirm", p: 1 }],
      attention: 1,
    });
    expect(
      adaptObservation({ user_act: [{ act: "negate", p: 0.6 }, { act: "silence", p: 0.4 }], attention: 0.25 }),
    ).toEqual({ userActs: [{ action: "negate", p: 0.6 }, { action: "silence", p: 0.4 }], attention: 0.25 });
    expect(adaptObservation({})).toEqual({ userActs: [], attention: null });
    expect(adaptObservation(null)).toBeNull();
  });

  it("keeps the transcript (what the recogniser heard) beside the n-best list", () => {
    expect(adaptObservation({ user_act: "ask_on-topic", transcript: "How old is it?" })).toEqual({
      userActs: [{ action: "ask_on-topic", p: 1 }],
      attention: null,
      transcript: "How old is it?",
    });
  });
});

describe("adaptEvent", () => {
  // Shapes as the service's EventBus.to_json() sends them.
  const base = { id: "1-1", dialog_id: 7, turn: 3, robot: "robot-1", at: 0 };

  it("maps a stale dialog's announcement", () => {
    const event = adaptEvent({ ...base, type: "dialog.stale", payload: { silent_seconds: 601 } });
    expect(event).toEqual({ type: "dialog.stale", dialogId: "7" });
  });

  it("maps a decision, keeping whether it executed and its label", () => {
    const event = adaptEvent({
      ...base,
      type: "decision",
      payload: { action: "present", speech_act: "present_history", source: "policy", executed: false, label: "end" },
    });
    expect(event).toEqual({
      type: "decision",
      dialogId: "7",
      turn: 3,
      action: "present",
      speechAct: "present_history",
      source: "policy",
      label: "end",
      executed: false,
    });
  });

  it("maps an observation with its belief, and a suggestion with the dagger coin", () => {
    const observation = adaptEvent({
      ...base,
      type: "observation",
      payload: { observation: { user_act: "silence" }, belief: { g_more: { true: 0.4, false: 0.6 } }, done: false },
    });
    expect(observation).toMatchObject({ type: "observation", turn: 3, done: false, suggestion: null });
    const suggestion = adaptEvent({
      ...base,
      turn: 4,
      type: "suggestion",
      payload: { suggestion: { action: "end", confidence: 0.9, ranking: [{ action: "end", p: 0.9 }] }, teacher_turn: true },
    });
    expect(suggestion).toMatchObject({ type: "suggestion", turn: 4, teacherTurn: true, suggestion: { action: "end" } });
  });

  it("reads the opened dialog from the payload, and ignores unknown or malformed events", () => {
    const opened = adaptEvent({ ...base, type: "dialog.opened", payload: { dialog: { robot: "robot-1", mode: "dagger", turn: 1 } } });
    expect(opened).toEqual({
      type: "dialog.opened",
      dialogId: "7",
      summary: { id: "7", robot: "robot-1", mode: "dagger", turn: 1, done: false },
    });
    expect(adaptEvent({ ...base, type: "something.else", payload: {} })).toBeNull();
    expect(adaptEvent(null)).toBeNull();
    expect(adaptEvent({ payload: {} })).toBeNull();
  });

  it("reads the activated version from version_id, and takes a truncated payload as empty", () => {
    const activated = adaptEvent({ id: "1-2", type: "model.activated", dialog_id: null, turn: null, robot: null, at: 0, payload: { version_id: 4, previous: 3 } });
    expect(activated).toEqual({ type: "model.activated", version: "4" });
    const truncated = adaptEvent({ ...base, type: "observation", payload: { truncated: true } });
    expect(truncated).toEqual({ type: "observation", dialogId: "7", turn: 3, observation: { userActs: [], attention: null }, belief: {}, suggestion: null, done: false });
    expect(adaptEvent({ ...base, type: "mode", payload: { truncated: true } })).toBeNull();
    expect(adaptEvent({ ...base, type: "proposal", payload: { truncated: true } })).toBeNull();
  });

  it("reads a mode switch (β only in dagger) and a proposal's deadline as epoch ms", () => {
    const mode = adaptEvent({ ...base, type: "mode", payload: { mode: "supervised", beta: 0.5, previous_mode: "wizard" } });
    expect(mode).toEqual({ type: "mode", dialogId: "7", mode: "supervised", beta: null });
    const proposal = adaptEvent({
      ...base,
      type: "proposal",
      payload: { action: "present", confidence: 0.8, deadline: "2026-12-24T10:00:03.500000+00:00", held: false, waiting_for: "deadline" },
    });
    expect(proposal).toEqual({
      type: "proposal",
      dialogId: "7",
      turn: 3,
      pending: { turn: 3, action: "present", confidence: 0.8, deadline: Date.UTC(2026, 11, 24, 10, 0, 3, 500), held: false, waitingFor: "deadline" },
    });
  });
});
