/**
 * Supervised mode is the server's: it proposes the policy's act with a stored deadline and
 * commits it there, whether or not a console watches. The console only shows what the
 * server said (`pending` of the dialog, `proposal` events) and can hold the clock; it runs
 * no timer that decides anything.
 */
import type { DialogView, PendingView } from "./types";

/** The current turn's proposal, while it is still undecided. */
export function currentPending(dialog: DialogView | null): PendingView | null {
  if (!dialog || dialog.done || dialog.mode !== "supervised") return null;
  const pending = dialog.pending ?? null;
  if (!pending || pending.turn !== dialog.turn) return null;
  const turn = dialog.turns.find((t) => t.turn === dialog.turn);
  return turn?.action ? null : pending;
}

/** Milliseconds left on the server's clock, as this browser's clock reads it. */
export function remainingMs(pending: PendingView, now: number): number | null {
  if (pending.deadline === null || pending.held) return null;
  return Math.max(0, pending.deadline - now);
}

/** What the turn waits for, in the wizard's words. */
export function pendingText(pending: PendingView): string {
  if (pending.action === null) return "no learned policy yet: this dialog waits for your decision";
  if (pending.held) return `held: ${pending.action} waits for your decision`;
  if (pending.waitingFor === "confirmation") return `${pending.action} needs your confirmation (Enter)`;
  return `${pending.action} executes at the server's deadline`;
}

/** The pending state after the server announced a proposal for `turn`. */
export function withProposal(dialog: DialogView, pending: PendingView): DialogView {
  if (pending.turn < dialog.turn) return dialog;
  return { ...dialog, pending };
}
