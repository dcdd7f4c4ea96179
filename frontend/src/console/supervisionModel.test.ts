import { describe, expect, it } from "vitest";
import { currentPending, pendingText, remainingMs, withProposal } from "./supervisionModel";
import { openDialog } from "./fixtures.test-helpers";
import type { PendingView } from "./types";

const proposal = (change: Partial<PendingView> = {}): PendingView => ({
  turn: 1,
  action: "present",
  confidence: 0.8,
  deadline: 10_000,
  held: false,
  waitingFor: "deadline",
  ...change,
});

describe("currentPending", () => {
  it("shows the server's proposal of the current, undecided turn in supervised mode", () => {
    const dialog = openDialog({ mode: "supervised", pending: proposal() });
    expect(currentPending(dialog)).toEqual(proposal());
  });

  it("shows nothing in other modes, for another turn, or once the turn is decided", () => {
    expect(currentPending(openDialog({ mode: "wizard", pending: proposal() }))).toBeNull();
    expect(currentPending(openDialog({ mode: "supervised", pending: proposal({ turn: 2 }) }))).toBeNull();
    const decided = openDialog({ mode: "supervised", pending: proposal() });
    decided.turns[0] = { ...decided.turns[0]!, action: "present", source: "policy" };
    expect(currentPending(decided)).toBeNull();
    expect(currentPending(openDialog({ mode: "supervised", pending: proposal(), done: true }))).toBeNull();
  });
});

describe("remainingMs", () => {
  it("counts to the server's deadline and stops when held or without a deadline", () => {
    expect(remainingMs(proposal(), 7_500)).toBe(2_500);
    expect(remainingMs(proposal(), 12_000)).toBe(0);
    expect(remainingMs(proposal({ held: true }), 7_500)).toBeNull();
    expect(remainingMs(proposal({ deadline: null, waitingFor: "confirmation" }), 7_500)).toBeNull();
  });
});

describe("pendingText", () => {
  it("says what the turn waits for", () => {
    expect(pendingText(proposal({ action: null, deadline: null, waitingFor: "wizard" }))).toMatch(/no learned policy/);
    expect(pendingText(proposal({ held: true }))).toMatch(/^held/);
    expect(pendingText(proposal({ action: "end", deadline: null, waitingFor: "confirmation" }))).toMatch(/confirmation/);
  });
});

describe("withProposal", () => {
  it("keeps a proposal for the current or a later turn and ignores a stale one", () => {
    const dialog = openDialog({ mode: "supervised", turn: 2 });
    expect(withProposal(dialog, proposal({ turn: 1 }))).toBe(dialog);
    expect(withProposal(dialog, proposal({ turn: 2 })).pending?.turn).toBe(2);
  });
});
