/** What the console needs from the service, in the console's own vocabulary. */
import type { QueuedDecision, SendOutcome } from "../state/outbox";
import type { DialogSummary, DialogView, DomainView, Mode } from "../state/types";

export interface Me {
  name: string;
  role: string;
}

export const DEMO_USER_TYPES = ["interested", "passive", "chatter", "mixture"] as const;
export type DemoUserType = (typeof DEMO_USER_TYPES)[number];

export interface DemoVisitor {
  dialogId: string;
  robot: string;
  userType: string;
}

export class ApiError extends Error {
  constructor(
    readonly status: number,
    message: string,
  ) {
    super(message);
  }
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
  startDemoVisitor(userType: DemoUserType): Promise<DemoVisitor>;
  eventsUrl(): string;
}
