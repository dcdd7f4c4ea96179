/**
 * The state of one watched dialog as a pure reducer: the dialog as the service last described
 * it, plus the wizard's click on the current turn (optimistic: it shows at once, before the
 * service has answered), plus the override that may still be given a reason.
 */
import type {
  Belief,
  ConsoleEvent,
  DialogView,
  ObservationView,
  Source,
  SuggestionView,
  TurnView,
} from "./types";
import { withProposal } from "./supervisionModel";

/** pending: sent, unanswered; queued: offline, will be sent on reconnect; executed: the act
 * of the turn; labelled: the policy acted (dagger) and the click became the turn's label. */
export type ClickStatus = "pending" | "queued" | "executed" | "labelled" | "failed";

export interface Click {
  key: string;
  dialogId: string;
  turn: number;
  action: string;
  speechAct: string | null;
  /** The suggestion's act when the wizard clicked; a different act is an override. */
  suggested: string | null;
  status: ClickStatus;
  error: string | null;
}

export interface DialogConsoleState {
  dialog: DialogView | null;
  click: Click | null;
  /** The last override of a suggestion, so the wizard can still say why. */
  override: { turn: number; action: string; suggested: string; reason: string | null } | null;
}

export type DialogAction =
  | { type: "loaded"; dialog: DialogView }
  | { type: "closed" }
  | { type: "clicked"; click: Omit<Click, "status" | "error" | "dialogId"> }
  | { type: "clickQueued"; key: string }
  | { type: "clickAccepted"; key: string; executed: boolean }
  | { type: "clickFailed"; key: string; error: string }
  | { type: "reasonGiven"; turn: number; reason: string }
  | { type: "event"; event: ConsoleEvent };

export const initialDialogState: DialogConsoleState = { dialog: null, click: null, override: null };

function emptyTurn(turn: number): TurnView {
  return {
    turn,
    action: null,
    speechAct: null,
    source: null,
    suggestion: null,
    label: null,
    labelReason: null,
    observation: null,
    belief: null,
    teacherTurn: null,
  };
}

function withTurn(turns: TurnView[], turn: number, change: Partial<TurnView>): TurnView[] {
  const index = turns.findIndex((t) => t.turn === turn);
  if (index < 0) {
    return [...turns, { ...emptyTurn(turn), ...change }].sort((a, b) => a.turn - b.turn);
  }
  const next = turns.slice();
  next[index] = { ...(turns[index] as TurnView), ...change };
  return next;
}

export function currentTurn(dialog: DialogView): TurnView {
  return dialog.turns.find((t) => t.turn === dialog.turn) ?? emptyTurn(dialog.turn);
}

/** Whether the wizard may click now: a live dialog whose current turn has not been observed. */
export function canDecide(state: DialogConsoleState): boolean {
  const { dialog, click } = state;
  if (!dialog || dialog.done) return false;
  if (click && click.turn === dialog.turn && click.status !== "failed") return false;
  return true;
}

/** Reconcile the click with what the service says happened to its turn. */
function reconcileClick(click: Click | null, dialog: DialogView): Click | null {
  if (!click || click.dialogId !== dialog.id) return null;
  const turn = dialog.turns.find((t) => t.turn === click.turn);
  if (click.turn < dialog.turn) {
    // The turn is over; keep the click only until its outcome is known to the timeline.
    return null;
  }
  if (turn?.action && (click.status === "pending" || click.status === "queued")) {
    if (turn.action === click.action && turn.source === "wizard") {
      return { ...click, status: "executed" };
    }
  }
  return click;
}

function applyDecision(
  dialog: DialogView,
  turn: number,
  action: string,
  speechAct: string | null,
  source: Source,
): DialogView {
  return { ...dialog, turns: withTurn(dialog.turns, turn, { action, speechAct, source }) };
}

function applyObservation(
  dialog: DialogView,
  turn: number,
  observation: ObservationView,
  belief: Belief,
  suggestion: SuggestionView | null,
  done: boolean,
): DialogView {
  const turns = withTurn(dialog.turns, turn, { observation, belief });
  const nextTurn = done ? turn : turn + 1;
  const known = turns.find((t) => t.turn === nextTurn)?.suggestion ?? null;
  suggestion = suggestion ?? known;
  return {
    ...dialog,
    turns: done ? turns : withTurn(turns, nextTurn, { suggestion }),
    turn: Math.max(dialog.turn, nextTurn),
    belief,
    suggestion: done ? null : suggestion,
    done: dialog.done || done,
    stale: false, // the robot was just heard from
  };
}

function reduceEvent(state: DialogConsoleState, event: ConsoleEvent): DialogConsoleState {
  const dialog = state.dialog;
  if (!dialog || !("dialogId" in event) || event.dialogId !== dialog.id) return state;
  let next: DialogView = dialog;
  switch (event.type) {
    case "decision":
      next = applyDecision(dialog, event.turn, event.action, event.speechAct, event.source);
      if (next.pending?.turn === event.turn) next = { ...next, pending: null };
      if (event.label) next = { ...next, turns: withTurn(next.turns, event.turn, { label: event.label }) };
      break;
    case "label":
      next = { ...dialog, turns: withTurn(dialog.turns, event.turn, { label: event.label }) };
      break;
    case "observation":
      // The observation of an already finished turn is a replay (e.g. after a reconnect).
      if (event.turn < dialog.turn) return state;
      next = applyObservation(dialog, event.turn, event.observation, event.belief, event.suggestion, event.done);
      break;
    case "suggestion":
      // The next turn's suggestion may arrive before the observation that opens that turn.
      if (event.turn < dialog.turn) return state;
      next = {
        ...dialog,
        suggestion: event.turn === dialog.turn ? event.suggestion : dialog.suggestion,
        turns: withTurn(dialog.turns, event.turn, {
          suggestion: event.suggestion,
          ...(event.teacherTurn !== undefined ? { teacherTurn: event.teacherTurn } : {}),
        }),
      };
      break;
    case "proposal":
      next = withProposal(dialog, event.pending);
      break;
    case "mode":
      next = { ...dialog, mode: event.mode, beta: event.beta };
      break;
    case "dialog.ended":
      next = { ...dialog, done: true, suggestion: null };
      break;
    default:
      return state;
  }
  return { ...state, dialog: next, click: reconcileClick(state.click, next) };
}

function updateClick(state: DialogConsoleState, key: string, change: Partial<Click>): DialogConsoleState {
  if (!state.click || state.click.key !== key) return state;
  return { ...state, click: { ...state.click, ...change } };
}

export function dialogReducer(state: DialogConsoleState, action: DialogAction): DialogConsoleState {
  switch (action.type) {
    case "loaded": {
      const keep = state.dialog?.id === action.dialog.id;
      return {
        dialog: action.dialog,
        click: keep ? reconcileClick(state.click, action.dialog) : null,
        override: keep ? state.override : null,
      };
    }
    case "closed":
      return initialDialogState;
    case "clicked": {
      if (!canDecide(state) || !state.dialog || action.click.turn !== state.dialog.turn) return state;
      const click: Click = { ...action.click, dialogId: state.dialog.id, status: "pending", error: null };
      const suggested = action.click.suggested;
      const override =
        suggested && suggested !== action.click.action
          ? { turn: action.click.turn, action: action.click.action, suggested, reason: null }
          : null;
      return { ...state, click, override };
    }
    case "clickQueued":
      return updateClick(state, action.key, { status: "queued" });
    case "clickAccepted":
      return updateClick(state, action.key, { status: action.executed ? "executed" : "labelled" });
    case "clickFailed":
      return updateClick(state, action.key, { status: "failed", error: action.error });
    case "reasonGiven":
      if (!state.override || state.override.turn !== action.turn) return state;
      return { ...state, override: { ...state.override, reason: action.reason } };
    case "event":
      return reduceEvent(state, action.event);
  }
}
