/**
 * The console's own view of the service's data. The API adapter (adapt.ts) maps the
 * generated OpenAPI types onto these, so the state logic and the components depend on one
 * small vocabulary instead of on every detail of the wire format.
 */

export type Mode = "wizard" | "dagger" | "supervised" | "autonomous";
export const MODES: readonly Mode[] = ["wizard", "dagger", "supervised", "autonomous"];

export type Distribution = Record<string, number>;
export type Belief = Record<string, Distribution>;

export interface SystemActView {
  name: string;
  label: string;
  summary: number;
  shortcut: string;
  description: string;
}

export interface PanelButtonView {
  id: string;
  act: string;
  text: string;
  shortcut: string;
}

export interface PanelGroupView {
  title: string;
  summary: number;
  buttons: PanelButtonView[];
}

export interface VariableView {
  name: string;
  kind: string;
  states: string[];
}

export interface DomainView {
  name: string;
  systemActs: SystemActView[];
  userActs: string[];
  panel: PanelGroupView[];
  variables: VariableView[];
  endAct: string;
}

export interface RankedAct {
  action: string;
  p: number;
}

export interface SuggestionView {
  action: string;
  confidence: number;
  ranking: RankedAct[];
}

/** What the robot reported for one turn: the recogniser's n-best list and the attention cue. */
export interface ObservationView {
  userActs: RankedAct[];
  attention: number | null;
  /** What the recogniser heard, as text (context for the wizard, never evidence). */
  transcript?: string | null;
}

export type Source = "wizard" | "policy";
export type OverrideReason = "wrong_act" | "wrong_time" | "never_here";
export const OVERRIDE_REASONS: readonly { reason: OverrideReason; text: string }[] = [
  { reason: "wrong_act", text: "wrong act" },
  { reason: "wrong_time", text: "wrong time" },
  { reason: "never_here", text: "never here" },
];

export interface TurnView {
  turn: number;
  action: string | null;
  speechAct: string | null;
  source: Source | null;
  suggestion: SuggestionView | null;
  label: string | null;
  labelReason: string | null;
  observation: ObservationView | null;
  /** Belief after this turn's observation (b_t), when reported. */
  belief: Belief | null;
  /** dagger: true when the wizard's click runs this turn, false when the policy's act runs
   * and a click only labels it; null in the other modes or when unknown. */
  teacherTurn: boolean | null;
}

/** supervised: what the server's current turn waits for (`pending` of the dialog). */
export interface PendingView {
  turn: number;
  /** The proposed act (null: no learned policy yet, the wizard decides). */
  action: string | null;
  confidence: number | null;
  /** When the server commits the proposal (epoch ms; null: no clock runs). */
  deadline: number | null;
  held: boolean;
  waitingFor: "deadline" | "confirmation" | "wizard";
}

export interface DialogView {
  id: string;
  robot: string;
  mode: Mode;
  beta: number | null;
  /** The current turn: its act is decided from the latest belief. */
  turn: number;
  belief: Belief;
  suggestion: SuggestionView | null;
  turns: TurnView[];
  done: boolean;
  /** Where the robot stands (the dialog's `exhibit`), when it said. */
  exhibit?: string | null;
  /** Its robot has been silent longer than the server's stale time. */
  stale?: boolean;
  /** Started by a demo visitor (metadata.demo): the console can stop it. */
  demo?: boolean;
  /** supervised: the server's proposal for the current turn. */
  pending?: PendingView | null;
}

export interface DialogSummary {
  id: string;
  robot: string;
  mode: Mode;
  turn: number;
  done: boolean;
  stale?: boolean;
}

/** A turn the policy decided that nobody has labelled yet (the "to label" queue). */
export interface UnlabeledTurnView {
  dialogId: string;
  robot: string;
  turn: number;
  action: string;
  confidence: number | null;
  /** b_{turn-1}, the belief the policy decided from (null: the initial belief). */
  belief: Belief | null;
}

/** A live event from the service's stream, already reduced to the fields the console uses. */
export type ConsoleEvent =
  | { type: "dialog.opened"; dialogId: string; summary: DialogSummary }
  | { type: "dialog.ended"; dialogId: string }
  | { type: "dialog.stale"; dialogId: string }
  | {
      type: "decision";
      dialogId: string;
      turn: number;
      action: string;
      speechAct: string | null;
      source: Source;
      /** The teacher's label of the turn, when this decision carried one. */
      label?: string | null;
      /** False when the act that runs is the policy's and the wizard's choice is only a label. */
      executed?: boolean;
    }
  | { type: "label"; dialogId: string; turn: number; label: string | null }
  | {
      type: "observation";
      dialogId: string;
      turn: number;
      observation: ObservationView;
      belief: Belief;
      suggestion: SuggestionView | null;
      done: boolean;
    }
  | {
      type: "suggestion";
      dialogId: string;
      turn: number;
      suggestion: SuggestionView | null;
      teacherTurn?: boolean | null;
    }
  | { type: "proposal"; dialogId: string; turn: number; pending: PendingView }
  | { type: "mode"; dialogId: string; mode: Mode; beta: number | null }
  | { type: "model.activated"; version: number | string };
