/**
 * Supervised autonomy: when the service waits for the wizard on a turn and a suggestion is
 * there, the console accepts the suggestion by itself after a visible countdown unless the
 * wizard clicks something else or cancels. Risky acts (by default the end of a presentation)
 * are never accepted without a click.
 */
import type { Click } from "./dialogState";
import type { DialogView } from "./types";

export interface AutonomySettings {
  supervised: boolean;
  countdownMs: number;
  neverAuto: string[];
}

export const defaultAutonomySettings = (endAct = "end"): AutonomySettings => ({
  supervised: false,
  countdownMs: 3000,
  neverAuto: [endAct],
});

export interface CountdownPlan {
  dialogId: string;
  turn: number;
  action: string;
  deadline: number;
}

export type NoCountdownReason = "off" | "no-dialog" | "decided" | "no-suggestion" | "never-auto" | "cancelled";

/** Why the countdown does or does not run for the current turn (shown beside the panel). */
export function planCountdown(
  dialog: DialogView | null,
  click: Click | null,
  settings: AutonomySettings,
  startedAt: number,
  cancelledTurn: number | null,
): CountdownPlan | { none: NoCountdownReason } {
  if (!settings.supervised) return { none: "off" };
  if (!dialog || dialog.done) return { none: "no-dialog" };
  const turn = dialog.turns.find((t) => t.turn === dialog.turn);
  if (turn?.action || (click && click.turn === dialog.turn && click.status !== "failed")) {
    return { none: "decided" };
  }
  if (cancelledTurn === dialog.turn) return { none: "cancelled" };
  const suggestion = dialog.suggestion;
  if (!suggestion) return { none: "no-suggestion" };
  if (settings.neverAuto.includes(suggestion.action)) return { none: "never-auto" };
  return { dialogId: dialog.id, turn: dialog.turn, action: suggestion.action, deadline: startedAt + settings.countdownMs };
}

export function remainingMs(plan: CountdownPlan, now: number): number {
  return Math.max(0, plan.deadline - now);
}

const STORAGE_KEY = "ozmimic.autonomy.v1";

export function loadAutonomySettings(raw: string | null, endAct: string): AutonomySettings {
  const fallback = defaultAutonomySettings(endAct);
  if (!raw) return fallback;
  try {
    const value = JSON.parse(raw) as Partial<AutonomySettings>;
    return {
      supervised: typeof value.supervised === "boolean" ? value.supervised : fallback.supervised,
      countdownMs:
        typeof value.countdownMs === "number" && value.countdownMs >= 500 ? value.countdownMs : fallback.countdownMs,
      neverAuto: Array.isArray(value.neverAuto) ? value.neverAuto.filter((a) => typeof a === "string") : fallback.neverAuto,
    };
  } catch {
    return fallback;
  }
}

export const autonomyStorageKey = STORAGE_KEY;
