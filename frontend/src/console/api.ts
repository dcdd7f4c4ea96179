/** What the console needs from the service, in the console's own vocabulary. */
import type { QueuedDecision, SendOutcome } from "./outbox";
import type { DialogSummary, DialogView, DomainView, Mode, PendingView, UnlabeledTurnView } from "./types";

export interface Me {
  name: string;
  role: string;
}

export const DEMO_USER_TYPES = ["interested", "passive", "chatter", "mixture", "model"] as const;
export type DemoUserType = (typeof DEMO_USER_TYPES)[number];
/** What each demo visitor is, as the launcher names it. */
export const DEMO_USER_LABELS: Record<DemoUserType, string> = {
  interested: "interested",
  passive: "passive",
  chatter: "chatter",
  mixture: "mixture",
  // Paper, section 4 step 3: dialogs sampled from θ reinforce the teacher policy.
  model: "teaching: sampled from θ",
};

export interface DemoVisitor {
  dialogId: string;
  robot: string;
  userType: string;
}

export interface ConsoleApi {
  me(): Promise<Me | null>;
  login(username: string, password: string): Promise<Me>;
  logout(): Promise<void>;
  domain(): Promise<DomainView>;
  listDialogs(): Promise<DialogSummary[]>;
  getDialog(id: string): Promise<DialogView>;
  sendDecision(decision: QueuedDecision): Promise<SendOutcome>;
  /** The wizard's label (and why) for a turn the console did not decide itself. */
  labelTurn(dialogId: string, turn: number, action: string, reason: string | null): Promise<void>;
  setMode(dialogId: string, mode: Mode, beta: number | null): Promise<void>;
  /** supervised: stop the server's clock of the turn's proposal; what the turn waits for now. */
  holdProposal(dialogId: string, turn: number): Promise<PendingView | null>;
  /** The label queue of a dialog: its policy turns nobody has labelled yet. */
  unlabeledTurns(dialogId: string): Promise<UnlabeledTurnView[]>;
  endDialog(dialogId: string, reason: string): Promise<void>;
  /** Stop the demo robot driving this dialog (false: no demo of this server drives it). */
  stopDemoOf(dialogId: string): Promise<boolean>;
  startDemoVisitor(userType: DemoUserType): Promise<DemoVisitor>;
  eventsUrl(): string;
}
