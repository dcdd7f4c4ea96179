/** One compact row per turn for the dialog timeline. */
import type { DialogView, TurnView } from "./types";

export interface TimelineRow {
  turn: number;
  action: string | null;
  who: "wizard" | "policy" | null;
  verdict: "accepted" | "overridden" | null;
  heard: string | null;
  heardP: number | null;
  attention: number | null;
  current: boolean;
  reason: string | null;
}

function verdictOf(turn: TurnView): TimelineRow["verdict"] {
  const suggested = turn.suggestion?.action;
  const chosen = turn.label ?? (turn.source === "wizard" ? turn.action : null);
  if (!suggested || !chosen) return null;
  return chosen === suggested ? "accepted" : "overridden";
}

export function timelineRows(dialog: DialogView): TimelineRow[] {
  return dialog.turns.map((turn) => {
    const best = turn.observation?.userActs.slice().sort((a, b) => b.p - a.p)[0] ?? null;
    return {
      turn: turn.turn,
      action: turn.action,
      who: turn.source,
      verdict: verdictOf(turn),
      heard: best?.action ?? null,
      heardP: best?.p ?? null,
      attention: turn.observation?.attention ?? null,
      current: turn.turn === dialog.turn && !dialog.done,
      reason: turn.labelReason,
    };
  });
}

/** The last thing the visitor said: the observation of the latest reported turn. */
export function lastHeard(dialog: DialogView): TurnView | null {
  const reported = dialog.turns.filter((t) => t.observation);
  return reported[reported.length - 1] ?? null;
}
