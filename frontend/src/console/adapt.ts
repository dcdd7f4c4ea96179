/** Wire format (generated from the service's OpenAPI schema) → the console's view types. */
import type { components } from "../shared/api/schema";
import type {
  Belief,
  ConsoleEvent,
  DialogSummary,
  DialogView,
  DomainView,
  Mode,
  ObservationView,
  PendingView,
  RankedAct,
  Source,
  SuggestionView,
  TurnView,
  UnlabeledTurnView,
} from "./types";

type Schemas = components["schemas"];
export type WireDialog = Schemas["DialogOut"];
export type WireDialogDetail = Schemas["DialogDetail"];
export type WireTurn = Schemas["TurnOut"];
export type WireSuggestion = Schemas["Suggestion"];
export type WireDomain = Schemas["DomainInfo"];
export type WireUnlabeledTurn = Schemas["UnlabeledTurn"];

export function adaptUnlabeled(t: WireUnlabeledTurn): UnlabeledTurnView {
  return {
    dialogId: String(t.dialog_id),
    robot: t.robot,
    turn: t.turn,
    action: t.act,
    confidence: t.confidence ?? null,
    belief: (t.belief ?? null) as Belief | null,
  };
}

export function adaptSuggestion(s: WireSuggestion | null | undefined): SuggestionView | null {
  if (!s) return null;
  return { action: s.action, confidence: s.confidence, ranking: s.ranking.map((r) => ({ action: r.action, p: r.p })) };
}

const asNumber = (v: unknown): number | null => (typeof v === "number" && Number.isFinite(v) ? v : null);

/** The robot's raw observation JSON ({user_act, attention, …}) as an n-best list + attention. */
export function adaptObservation(raw: Record<string, unknown> | null | undefined): ObservationView | null {
  if (!raw) return null;
  const userAct = raw["user_act"];
  let userActs: RankedAct[] = [];
  if (typeof userAct === "string") userActs = [{ action: userAct, p: 1 }];
  else if (Array.isArray(userAct)) {
    userActs = userAct
      .map((item: unknown) => {
        const o = item as { act?: unknown; p?: unknown };
        return typeof o.act === "string" ? { action: o.act, p: asNumber(o.p) ?? 0 } : null;
      })
      .filter((x): x is RankedAct => x !== null);
  }
  const attention = raw["attention"];
  const transcript = raw["transcript"];
  return {
    userActs,
    attention: typeof attention === "boolean" ? (attention ? 1 : 0) : asNumber(attention),
    ...(typeof transcript === "string" ? { transcript } : {}),
  };
}

export function adaptTurn(t: WireTurn): TurnView {
  return {
    turn: t.turn,
    action: t.act ?? null,
    speechAct: t.speech_act ?? null,
    source: (t.source ?? null) as Source | null,
    suggestion: adaptSuggestion(t.suggestion),
    label: t.label ?? null,
    labelReason: t.label_reason ?? null,
    observation: adaptObservation(t.observation as Record<string, unknown> | null),
    belief: (t.belief ?? null) as Belief | null,
    teacherTurn: t.teacher_turn ?? null,
  };
}

const instant = (v: unknown): number | null => {
  if (typeof v !== "string") return null;
  const at = Date.parse(v);
  return Number.isFinite(at) ? at : null;
};

const WAITING_FOR: readonly PendingView["waitingFor"][] = ["deadline", "confirmation", "wizard"];

/** The server's proposal (`pending` of a dialog or a `proposal` event's payload). */
export function adaptPending(
  turn: number,
  p: { action?: string | null; confidence?: number | null; deadline?: string | null; held?: boolean; waiting_for?: string },
): PendingView {
  const waitingFor = WAITING_FOR.find((w) => w === p.waiting_for) ?? "wizard";
  return {
    turn,
    action: typeof p.action === "string" ? p.action : null,
    confidence: asNumber(p.confidence),
    deadline: instant(p.deadline),
    held: p.held === true,
    waitingFor,
  };
}

export function adaptDialog(d: WireDialogDetail): DialogView {
  return {
    id: String(d.id),
    robot: d.robot,
    mode: d.mode as Mode,
    beta: d.mode === "dagger" ? d.beta : null,
    turn: d.turn,
    belief: d.belief as Belief,
    suggestion: adaptSuggestion(d.suggestion),
    turns: d.turns.map(adaptTurn),
    done: d.status === "ended",
    exhibit: d.exhibit ?? null,
    stale: d.stale === true,
    demo: (d.metadata as Record<string, unknown> | undefined)?.["demo"] === true,
    pending: d.pending ? adaptPending(d.pending.turn, d.pending) : null,
  };
}

export function adaptSummary(d: WireDialog): DialogSummary {
  return {
    id: String(d.id),
    robot: d.robot,
    mode: d.mode as Mode,
    turn: d.turn,
    done: d.status === "ended",
    stale: d.stale === true,
  };
}

export function adaptDomain(d: WireDomain): DomainView {
  return {
    name: d.name,
    systemActs: d.system_acts.map((a) => ({
      name: a.name,
      label: a.label,
      summary: a.summary,
      shortcut: a.shortcut ?? "",
      description: a.description ?? "",
    })),
    userActs: d.user_acts.map((a) => a.name),
    panel: d.panel.map((g) => ({
      title: g.title,
      summary: g.summary ?? 0,
      buttons: g.buttons.map((b) => ({ id: b.id, act: b.act, text: b.text, shortcut: b.shortcut ?? "" })),
    })),
    variables: d.variables.map((v) => ({ name: v.name, kind: v.kind, states: [...v.states] })),
    endAct: d.end_act,
  };
}

/** One message of the live stream, as the service's OpenAPI document types it. */
export type WireEvent = Schemas["LiveEventOut"];
export type WireEventType = WireEvent["type"];
type Truncated = Schemas["TruncatedPayload"];

/** A payload, or nothing of it when a relay between replicas had to truncate it (the
 * console reloads what it missed on the next reconnect). Fields stay optional: the stream
 * may come from a newer or older server. */
function full<P extends object>(payload: P | Truncated | undefined): Partial<P> {
  if (!payload || "truncated" in payload) return {};
  return payload;
}

const text = (v: unknown): string | null => (typeof v === "string" ? v : null);

/** A stream event → ConsoleEvent, or null for events the console does not use. */
export function adaptEvent(raw: unknown): ConsoleEvent | null {
  const e = raw as WireEvent | null;
  if (!e || typeof e.type !== "string") return null;
  const dialogId = e.dialog_id === null || e.dialog_id === undefined ? "" : String(e.dialog_id);
  const turn = asNumber(e.turn) ?? 0;
  switch (e.type) {
    case "dialog.opened": {
      const opened: Partial<WireDialog> = full(e.payload).dialog ?? {};
      return {
        type: "dialog.opened",
        dialogId,
        summary: {
          id: dialogId,
          robot: String(e.robot ?? opened.robot ?? ""),
          mode: (opened.mode as Mode) ?? "wizard",
          turn: asNumber(opened.turn) ?? 1,
          done: false,
        },
      };
    }
    case "dialog.ended":
      return { type: "dialog.ended", dialogId };
    case "dialog.stale":
      return { type: "dialog.stale", dialogId };
    case "decision": {
      const payload = full(e.payload);
      return {
        type: "decision",
        dialogId,
        turn,
        action: String(payload.action ?? ""),
        speechAct: text(payload.speech_act),
        source: (payload.source as Source) ?? "wizard",
        label: text(payload.label),
        executed: payload.executed !== false,
      };
    }
    case "observation": {
      const payload = full(e.payload);
      return {
        type: "observation",
        dialogId,
        turn,
        observation: adaptObservation(payload.observation) ?? { userActs: [], attention: null },
        belief: (payload.belief ?? {}) as Belief,
        // The next turn's suggestion comes as its own "suggestion" event.
        suggestion: null,
        done: payload.done === true,
      };
    }
    case "label":
      return { type: "label", dialogId, turn, label: text(full(e.payload).label) };
    case "suggestion": {
      const payload = full(e.payload);
      return {
        type: "suggestion",
        dialogId,
        turn,
        suggestion: adaptSuggestion(payload.suggestion),
        teacherTurn: typeof payload.teacher_turn === "boolean" ? payload.teacher_turn : null,
      };
    }
    case "proposal": {
      const payload = full(e.payload);
      // A truncated proposal says nothing usable: the next reload shows the pending turn.
      if (!("waiting_for" in payload)) return null;
      return { type: "proposal", dialogId, turn, pending: adaptPending(turn, payload) };
    }
    case "mode": {
      const payload = full(e.payload);
      if (!payload.mode) return null;
      const mode = payload.mode as Mode;
      return { type: "mode", dialogId, mode, beta: mode === "dagger" ? (asNumber(payload.beta) ?? null) : null };
    }
    case "model.activated":
      return { type: "model.activated", version: String(full(e.payload).version_id ?? "") };
    default:
      return null;
  }
}

// Every type the service publishes: the compiler refuses a missing or an unknown one.
const WIRE_EVENT_NAMES: Record<WireEventType, true> = {
  "dialog.opened": true,
  observation: true,
  suggestion: true,
  decision: true,
  label: true,
  "dialog.ended": true,
  "dialog.stale": true,
  proposal: true,
  mode: true,
  "model.activated": true,
};
export const WIRE_EVENT_TYPES = Object.keys(WIRE_EVENT_NAMES) as WireEventType[];
