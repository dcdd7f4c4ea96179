import { describe, expect, it } from "vitest";
import { canDecide, dialogReducer, initialDialogState, type DialogConsoleState } from "./dialogState";
import { belief, openDialog, suggestion } from "./fixtures.test-helpers";

const loaded = (): DialogConsoleState => dialogReducer(initialDialogState, { type: "loaded", dialog: openDialog() });
const click = (action: string, turn = 1, key = "k1", suggested: string | null = "present") => ({
  type: "clicked" as const,
  click: { key, turn, action, speechAct: null, suggested },
});

describe("dialogReducer", () => {
  it("shows a click as pending at once, and refuses a second click on the same turn", () => {
    const s1 = dialogReducer(loaded(), click("present"));
    expect(s1.click?.status).toBe("pending");
    expect(canDecide(s1)).toBe(false);
    const s2 = dialogReducer(s1, click("end", 1, "k2"));
    expect(s2).toBe(s1);
  });

  it("marks the click executed when the service's decision event names the same act", () => {
    const s1 = dialogReducer(loaded(), click("present"));
    const s2 = dialogReducer(s1, {
      type: "event",
      event: { type: "decision", dialogId: "d1", turn: 1, action: "present", speechAct: null, source: "wizard" },
    });
    expect(s2.click?.status).toBe("executed");
    expect(s2.dialog?.turns[0]?.action).toBe("present");
  });

  it("labels instead of executing when the policy acted on a dagger turn", () => {
    const s1 = dialogReducer(loaded(), click("offer_more"));
    const s2 = dialogReducer(s1, { type: "clickAccepted", key: "k1", executed: false });
    expect(s2.click?.status).toBe("labelled");
  });

  it("ignores answers for another click", () => {
    const s1 = dialogReducer(loaded(), click("present"));
    expect(dialogReducer(s1, { type: "clickAccepted", key: "other", executed: true })).toBe(s1);
  });

  it("records an override of the suggestion so a reason can be attached", () => {
    const s1 = dialogReducer(loaded(), click("end"));
    expect(s1.override).toEqual({ turn: 1, action: "end", suggested: "present", reason: null });
    const s2 = dialogReducer(s1, { type: "reasonGiven", turn: 1, reason: "wrong_time" });
    expect(s2.override?.reason).toBe("wrong_time");
    expect(dialogReducer(loaded(), click("present")).override).toBeNull();
  });

  it("advances the turn on an observation, with the new belief and suggestion, and frees the panel", () => {
    let s = dialogReducer(loaded(), click("present"));
    s = dialogReducer(s, { type: "clickAccepted", key: "k1", executed: true });
    s = dialogReducer(s, {
      type: "event",
      event: {
        type: "observation",
        dialogId: "d1",
        turn: 1,
        observation: { userActs: [{ action: "silence", p: 0.9 }], attention: 1 },
        belief: belief(0.8),
        suggestion: suggestion("offer_more", 0.6),
        done: false,
      },
    });
    expect(s.dialog?.turn).toBe(2);
    expect(s.dialog?.belief.g_more?.true).toBeCloseTo(0.8);
    expect(s.dialog?.suggestion?.action).toBe("offer_more");
    expect(s.dialog?.turns.map((t) => t.turn)).toEqual([1, 2]);
    expect(s.click).toBeNull();
    expect(canDecide(s)).toBe(true);
  });

  it("ignores a replayed observation of a finished turn", () => {
    const observation = {
      type: "observation" as const,
      dialogId: "d1",
      turn: 1,
      observation: { userActs: [{ action: "affirm", p: 1 }], attention: 1 },
      belief: belief(0.8),
      suggestion: suggestion("offer_more"),
      done: false,
    };
    const s1 = dialogReducer(loaded(), { type: "event", event: observation });
    const s2 = dialogReducer(s1, { type: "event", event: { ...observation, belief: belief(0.1) } });
    expect(s2).toBe(s1);
  });

  it("ignores events of other dialogs", () => {
    const s = loaded();
    const next = dialogReducer(s, {
      type: "event",
      event: { type: "decision", dialogId: "other", turn: 1, action: "end", speechAct: null, source: "wizard" },
    });
    expect(next).toBe(s);
  });

  it("closes the panel when the dialog ends", () => {
    const s = dialogReducer(loaded(), { type: "event", event: { type: "dialog.ended", dialogId: "d1" } });
    expect(s.dialog?.done).toBe(true);
    expect(canDecide(s)).toBe(false);
    expect(dialogReducer(s, click("present"))).toBe(s);
  });

  it("keeps a queued click across a reload of the same dialog, drops it for another dialog", () => {
    let s = dialogReducer(loaded(), click("present"));
    s = dialogReducer(s, { type: "clickQueued", key: "k1" });
    const reloaded = dialogReducer(s, { type: "loaded", dialog: openDialog() });
    expect(reloaded.click?.status).toBe("queued");
    const other = dialogReducer(s, { type: "loaded", dialog: openDialog({ id: "d2" }) });
    expect(other.click).toBeNull();
  });

  it("a failed click frees the turn for another try", () => {
    let s = dialogReducer(loaded(), click("present"));
    s = dialogReducer(s, { type: "clickFailed", key: "k1", error: "403" });
    expect(canDecide(s)).toBe(true);
    expect(dialogReducer(s, click("end", 1, "k2")).click?.action).toBe("end");
  });

  it("keeps the dagger coin of a turn whose suggestion arrives before its observation", () => {
    let s = loaded();
    s = dialogReducer(s, {
      type: "event",
      event: { type: "suggestion", dialogId: "d1", turn: 2, suggestion: suggestion("offer_more"), teacherTurn: false },
    });
    expect(s.dialog?.suggestion?.action).toBe("present");
    s = dialogReducer(s, {
      type: "event",
      event: {
        type: "observation",
        dialogId: "d1",
        turn: 1,
        observation: { userActs: [], attention: null },
        belief: belief(0.6),
        suggestion: null,
        done: false,
      },
    });
    expect(s.dialog?.turn).toBe(2);
    expect(s.dialog?.suggestion?.action).toBe("offer_more");
    expect(s.dialog?.turns.find((t) => t.turn === 2)?.teacherTurn).toBe(false);
  });

  it("switches the mode on a mode event", () => {
    const s = dialogReducer(loaded(), { type: "event", event: { type: "mode", dialogId: "d1", mode: "dagger", beta: 0.5 } });
    expect(s.dialog?.mode).toBe("dagger");
    expect(s.dialog?.beta).toBe(0.5);
  });
});
